// io/params_jsonl.cpp — see params_jsonl.h.
#include "io/params_jsonl.h"

#include "io/text.h"

namespace mtc {
namespace io {

const char* part_name(int part) {
  static const char* kNames[kPartCount] = {"body", "left_hand", "right_hand", "face", "feet"};
  return (part >= 0 && part < kPartCount) ? kNames[part] : "?";
}

Status ParamsWriter::open(const std::string& path, size_t line_capacity) {
  line_.reserve(line_capacity);
  return f_.open(path);
}

void ParamsWriter::format(const FrameParams& p, std::string* s) {
  s->clear();
  s->append("{\"schema\":\"");
  // several people: 0.2 (params_jsonl.h); "world" and "contact" only in the world frame
  const bool v2 = p.world_R != nullptr;
  s->append(v2 || p.person_id >= 0 ? kParamsSchemaWorld : kParamsSchema);
  s->append("\",\"frame\":");
  append_int(s, p.frame);
  if (p.person_id >= 0) {
    s->append(",\"person_id\":");
    append_int(s, p.person_id);
  }
  s->append(",\"time\":");
  if (p.time_known)
    append_json_double(s, p.time);
  else
    s->append("null");
  s->append(",\"person\":");
  s->append(p.person ? "true" : "false");
  s->append(",\"image\":{\"width\":");
  append_int(s, p.width);
  s->append(",\"height\":");
  append_int(s, p.height);
  s->append("},\"camera\":{\"fx\":");
  append_json_double(s, p.fx);
  s->append(",\"fy\":");
  append_json_double(s, p.fy);
  s->append(",\"cx\":");
  append_json_double(s, p.cx);
  s->append(",\"cy\":");
  append_json_double(s, p.cy);
  s->append("}");
  if (v2) {
    s->append(",\"world\":");
    if (!p.world_known) {
      s->append("null");
    } else {
      s->append("{\"R\":[");
      for (int k = 0; k < 9; ++k) {
        if (k) s->push_back(',');
        append_json_double(s, p.world_R[k]);
      }
      s->append("],\"t\":[");
      for (int k = 0; k < 3; ++k) {
        if (k) s->push_back(',');
        append_json_double(s, p.world_t[k]);
      }
      s->append("]}");
    }
  }
  if (p.person) {
    s->append(",\"theta\":[");
    for (int j = 0; j < p.joint_count; ++j) {
      if (j) s->push_back(',');
      s->push_back('[');
      for (int k = 0; k < 3; ++k) {
        if (k) s->push_back(',');
        append_json_float(s, p.theta[3 * j + k]);
      }
      s->push_back(']');
    }
    s->append("],\"phi\":[");
    for (int i = 0; i < p.phi_count; ++i) {
      if (i) s->push_back(',');
      append_json_float(s, p.phi[i]);
    }
    s->append("],\"sigma\":[");
    for (int i = 0; i < p.sigma_count; ++i) {
      if (i) s->push_back(',');
      append_json_float(s, p.sigma[i]);
    }
    s->append("],\"t\":[");
    for (int k = 0; k < 3; ++k) {
      if (k) s->push_back(',');
      append_json_float(s, p.t[k]);
    }
    const auto part_key = [s](int i) {  // ,"<part>":
      if (i) s->push_back(',');
      s->push_back('"');
      s->append(part_name(i));
      s->append("\":");
    };
    s->append("],\"confidence\":{");
    for (int i = 0; i < kPartCount; ++i) {
      part_key(i);
      append_json_float(s, p.confidence[i]);
    }
    s->append("},\"seen\":{");
    for (int i = 0; i < kPartCount; ++i) {
      part_key(i);
      s->append(p.seen[i] ? "true" : "false");
    }
    s->append("}");
    if (v2) {
      static const char* kContact[4] = {"left_heel", "left_toe", "right_heel", "right_toe"};
      s->append(",\"contact\":{");
      for (int i = 0; i < 4; ++i) {
        if (i) s->push_back(',');
        s->push_back('"');
        s->append(kContact[i]);
        s->append("\":");
        s->append(p.contact[i] ? "true" : "false");
      }
      s->append("}");
    }
  }
  s->append("}");
}

void ParamsWriter::format_people(int64_t frame, bool time_known, double time, const int* ids, int n,
                                 std::string* s) {
  s->clear();
  s->append("{\"schema\":\"");
  s->append(kParamsSchemaWorld);
  s->append("\",\"frame\":");
  append_int(s, frame);
  s->append(",\"time\":");
  if (time_known)
    append_json_double(s, time);
  else
    s->append("null");
  s->append(",\"people\":[");
  for (int i = 0; i < n; ++i) {
    if (i) s->push_back(',');
    append_int(s, ids[i]);
  }
  s->append("]}");
}

Status ParamsWriter::write_people(int64_t frame, bool time_known, double time, const int* ids, int n) {
  format_people(frame, time_known, time, ids, n, &line_);
  return write_line_();
}

Status ParamsWriter::write(const FrameParams& p) {
  format(p, &line_);
  return write_line_();
}

Status ParamsWriter::write_line_() {
  line_.push_back('\n');
  const uint64_t start = f_.position();  // every earlier line is flushed: the file ends here
  Status s = f_.write(line_);
  if (s.ok()) s = f_.flush();
  if (!s.ok()) (void)f_.truncate_to(start);  // disk full halfway: keep whole lines only
  return s;
}

Status ParamsWriter::close() { return f_.close(); }

}  // namespace io
}  // namespace mtc
