// io/joints_csv.cpp — see joints_csv.h.
#include "io/joints_csv.h"

#include <cmath>

#include "io/text.h"

namespace mtc {
namespace io {

Status JointsCsvWriter::open(const std::string& path, const std::vector<std::string>& joint_names, bool contact_column) {
  contact_ = contact_column;
  if (joint_names.empty()) return Status::Error(path + ": no joint names");
  for (const auto& n : joint_names)
    if (n.find_first_of(",\"\n\r") != std::string::npos)
      return Status::Error(path + ": joint name '" + n + "' contains a comma, quote or newline");
  names_ = joint_names;
  size_t len = 0;
  for (const auto& n : names_) len += n.size() + 120;
  buf_.reserve(len);
  MTC_TRY(f_.open(path));
  MTC_TRY(f_.write(std::string(person_column_ ? (contact_ ? "frame,time,person_id,joint,name,x,y,z,u,v,contact\n"
                                                          : "frame,time,person_id,joint,name,x,y,z,u,v\n")
                                : contact_    ? "frame,time,joint,name,x,y,z,u,v,contact\n"
                                              : "frame,time,joint,name,x,y,z,u,v\n")));
  return f_.flush();
}

Status JointsCsvWriter::write(int64_t frame, double time, const float* xyz, const float* uv, const int8_t* contact) {
  buf_.clear();
  for (size_t j = 0; j < names_.size(); ++j) {
    append_int(&buf_, frame);
    buf_.push_back(',');
    append_double(&buf_, time);
    buf_.push_back(',');
    if (person_column_) {
      append_int(&buf_, person_id_);
      buf_.push_back(',');
    }
    append_int(&buf_, (long long)j);
    buf_.push_back(',');
    buf_.append(names_[j]);
    for (int k = 0; k < 3; ++k) {
      buf_.push_back(',');
      const float v = xyz[3 * j + size_t(k)];
      if (std::isfinite(v)) append_float(&buf_, v);  // else an empty field (header comment)
    }
    for (int k = 0; k < 2; ++k) {
      buf_.push_back(',');
      const float v = uv[2 * j + size_t(k)];
      if (std::isfinite(v)) append_float(&buf_, v);
    }
    if (contact_) {
      buf_.push_back(',');
      if (contact && contact[j] >= 0) buf_.push_back(contact[j] ? '1' : '0');
    }
    buf_.push_back('\n');
  }
  const uint64_t start = f_.position();  // earlier rows are flushed: the file ends here
  Status s = f_.write(buf_);
  if (s.ok()) s = f_.flush();
  if (!s.ok()) (void)f_.truncate_to(start);  // disk full halfway: keep whole frames only
  return s;
}

Status JointsCsvWriter::open_people(const std::string& path, const std::vector<std::string>& joint_names,
                                    bool contact_column) {
  person_column_ = true;
  return open(path, joint_names, contact_column);
}

Status JointsCsvWriter::write_person(int64_t frame, double time, int person_id, const float* xyz, const float* uv,
                                     const int8_t* contact) {
  person_id_ = person_id;
  return write(frame, time, xyz, uv, contact);
}

Status JointsCsvWriter::close() { return f_.close(); }

}  // namespace io
}  // namespace mtc
