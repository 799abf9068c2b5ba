// io/joints_csv.h — joints.csv: 3D joints per frame and their 2D projections.
//
// Columns (header row first, comma-separated, '\n' line ends, flushed per frame):
//   frame,time,joint,name,x,y,z,u,v
// one row per joint per frame; x,y,z in the camera frame (core/camera.h: x right, y down,
// z forward), metres; u,v the projection in image pixels (x right, y down, origin at the
// top-left pixel corner). Frames without a person write no rows. Numbers as in io/text.h.
// With the contact column (header "...,u,v,contact"): 1 / 0 on the ankle (heel) and toe rows,
// whether that sole point touches the floor this frame (capture/world_frame.h,
// FootContactDetector), empty on the other joints.
// A value that is not finite is written as an empty field: u,v of a joint at or behind the
// camera's plane (z <= 0, no projection) read "...,z,," ; x,y,z are finite in every fitted frame,
// and would be empty the same way otherwise. No row holds "nan" or "inf".
// Several people (open_people): frame,time,person_id,joint,name,x,y,z,u,v (then contact, with the
// contact column), one block of rows per fitted person per frame, in ascending person_id
// (io/params_jsonl.h).
#pragma once
#include <string>
#include <vector>

#include "core/status.h"
#include "io/file.h"

namespace mtc {
namespace io {

class JointsCsvWriter {
 public:
  // CONTACT_COLUMN: a tenth column "contact" (the world-frame output of mtc capture).
  Status open(const std::string& path, const std::vector<std::string>& joint_names, bool contact_column = false);
  // XYZ: joint_count x 3 metres; UV: joint_count x 2 pixels; CONTACT (with the contact column):
  // joint_count values, 1 = that joint's sole point touches the floor, 0 = not, −1 = the joint
  // has no contact test (written empty).
  Status write(int64_t frame, double time, const float* xyz, const float* uv, const int8_t* contact = nullptr);
  // The same file with a person_id column after time (several people).
  Status open_people(const std::string& path, const std::vector<std::string>& joint_names, bool contact_column = false);
  Status write_person(int64_t frame, double time, int person_id, const float* xyz, const float* uv,
                      const int8_t* contact = nullptr);
  Status close();

 private:
  OutFile f_;
  std::vector<std::string> names_;
  std::string buf_;
  bool contact_ = false;
  int person_id_ = -1;  // write()'s rows carry this id when >= 0 (open_people)
  bool person_column_ = false;
};

}  // namespace io
}  // namespace mtc
