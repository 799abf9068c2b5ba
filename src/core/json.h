// core/json.h — a small, strict, bounded JSON reader (RFC 8259) for configuration and model
// descriptions (TFJS model.json, manifests). Not for per-frame use: it allocates.
//
// Strict: no comments, no trailing commas, no NaN/Infinity, no leading zeros, no control
// characters in strings, exactly one value then only whitespace. Duplicate object keys are
// refused. Strings are returned as UTF-8 (\uXXXX escapes and surrogate pairs are decoded;
// lone surrogates are refused).
// Bounded: the caller's JsonLimits cap input size, nesting depth, string length and the total
// number of values, so a hostile file cannot exhaust memory or the stack. Every error names
// the label (usually the file path), the line and column, and what was expected.
//
// Numbers are kept as double plus their source text (as_int64 re-parses the text, so integers
// up to 2^63 survive exactly).
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "core/status.h"

namespace mtc {

struct JsonLimits {
  size_t max_bytes = 64u << 20;     // whole document
  int max_depth = 64;               // nested arrays/objects
  size_t max_string = 16u << 20;    // bytes of one decoded string
  size_t max_values = 1u << 22;     // values in the document
};

class Json {
 public:
  enum class Type { Null, Bool, Number, String, Array, Object };

  Type type() const { return type_; }
  bool is_null() const { return type_ == Type::Null; }
  bool is_bool() const { return type_ == Type::Bool; }
  bool is_number() const { return type_ == Type::Number; }
  bool is_string() const { return type_ == Type::String; }
  bool is_array() const { return type_ == Type::Array; }
  bool is_object() const { return type_ == Type::Object; }
  static const char* type_name(Type t);

  bool as_bool() const { return b_; }
  double as_double() const { return num_; }
  // Integer value of a Number whose text is an integer, or of a String holding one (TF writes
  // int64 as strings, e.g. "size": "-1"). False when it is neither or out of range.
  bool as_int64(int64_t* out) const;
  const std::string& as_string() const { return str_; }  // String: value; Number: source text

  // Arrays.
  size_t size() const { return items_.size(); }
  const Json& operator[](size_t i) const { return items_[i]; }
  const std::vector<Json>& items() const { return items_; }
  // Objects (members in document order).
  const std::vector<std::pair<std::string, Json>>& members() const { return members_; }
  // nullptr when absent or when this is not an object.
  const Json* find(const std::string& key) const;

  // Parses TEXT; LABEL names it in messages ("model.json:12:5: expected ',' or '}'").
  static Status parse(const std::string& text, const std::string& label, Json* out,
                      const JsonLimits& limits = JsonLimits());
  // Reads PATH (refusing files over limits.max_bytes before reading) and parses it.
  static Status parse_file(const std::string& path, Json* out, const JsonLimits& limits = JsonLimits());

 private:
  friend class JsonParser;
  Type type_ = Type::Null;
  bool b_ = false;
  double num_ = 0;
  std::string str_;
  std::vector<Json> items_;
  std::vector<std::pair<std::string, Json>> members_;
};

}  // namespace mtc
