// io/text.cpp — see text.h.
#include "io/text.h"

#include <charconv>
#include <cmath>
#include <cstdio>

namespace mtc {
namespace io {

void append_float(std::string* s, float v) {
  if (v == 0) v = 0;  // -0 -> 0
  char buf[32];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  s->append(buf, r.ptr);
}

void append_double(std::string* s, double v) {
  if (v == 0) v = 0;
  char buf[40];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  s->append(buf, r.ptr);
}

void append_int(std::string* s, long long v) {
  char buf[24];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  s->append(buf, r.ptr);
}

void append_fixed(std::string* s, double v, int decimals) {
  char buf[64];
  auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed, decimals);
  std::string t(buf, r.ptr);
  // "-0.000000" -> "0.000000"
  bool all_zero = true;
  for (char c : t)
    if (c != '-' && c != '0' && c != '.') all_zero = false;
  if (all_zero && !t.empty() && t[0] == '-') t.erase(0, 1);
  s->append(t);
}

void append_json_float(std::string* s, float v) {
  if (!std::isfinite(v)) {
    s->append("null");
    return;
  }
  append_float(s, v);
}

void append_json_double(std::string* s, double v) {
  if (!std::isfinite(v)) {
    s->append("null");
    return;
  }
  append_double(s, v);
}

void append_json_string(std::string* s, const std::string& v) {
  s->push_back('"');
  for (unsigned char c : v) {
    switch (c) {
      case '"': s->append("\\\""); break;
      case '\\': s->append("\\\\"); break;
      case '\n': s->append("\\n"); break;
      case '\r': s->append("\\r"); break;
      case '\t': s->append("\\t"); break;
      default:
        if (c < 0x20) {
          char b[8];
          std::snprintf(b, sizeof b, "\\u%04x", c);
          s->append(b);
        } else {
          s->push_back(char(c));
        }
    }
  }
  s->push_back('"');
}

}  // namespace io
}  // namespace mtc
