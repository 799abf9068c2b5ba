// io/text.h — deterministic number and string formatting for the text outputs (JSONL, CSV,
// OBJ, BVH, glTF JSON).
//
// Numbers are written with std::to_chars in its shortest round-trip form for the value's own
// type (a float prints the fewest digits that read back to the same float), locale-independent,
// identical on every run and thread count. -0 is written as 0. NaN and infinities have no JSON
// form: append_json_number writes null for them (the params schema documents that), the other
// formats refuse them at a higher level.
#pragma once
#include <cstdint>
#include <string>

namespace mtc {
namespace io {

void append_float(std::string* s, float v);    // shortest float repr, e.g. 0.1f -> "0.1"
void append_double(std::string* s, double v);  // shortest double repr
void append_int(std::string* s, long long v);
// Fixed decimals (BVH/OBJ, which some readers parse with sscanf): "%.*f", -0 -> 0.
void append_fixed(std::string* s, double v, int decimals);
void append_json_float(std::string* s, float v);  // null for NaN/Inf
void append_json_double(std::string* s, double v);
void append_json_string(std::string* s, const std::string& v);  // quoted, escaped

}  // namespace io
}  // namespace mtc
