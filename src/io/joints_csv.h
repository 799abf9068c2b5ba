// io/joints_csv.h — joints.csv: 3D joints per frame and their 2D projections.
//
// Columns (header row first, comma-separated, '\n' line ends, flushed per frame):
//   frame,time,joint,name,x,y,z,u,v
// one row per joint per frame; x,y,z in the camera frame (core/camera.h: x right, y down,
// z forward), metres; u,v the projection in image pixels (x right, y down, origin at the
// top-left pixel corner). Frames without a person write no rows. Numbers as in io/text.h.
// A value that is not finite is written as an empty field: u,v of a joint at or behind the
// camera's plane (z <= 0, no projection) read "...,z,," ; x,y,z are finite in every fitted frame,
// and would be empty the same way otherwise. No row holds "nan" or "inf".
#pragma once
#include <string>
#include <vector>

#include "core/status.h"
#include "io/file.h"

namespace mtc {
namespace io {

class JointsCsvWriter {
 public:
  Status open(const std::string& path, const std::vector<std::string>& joint_names);
  // XYZ: joint_count x 3 metres; UV: joint_count x 2 pixels.
  Status write(int64_t frame, double time, const float* xyz, const float* uv);
  Status close();

 private:
  OutFile f_;
  std::vector<std::string> names_;
  std::string buf_;
};

}  // namespace io
}  // namespace mtc
