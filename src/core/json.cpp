#include "core/json.h"

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace mtc {

const char* Json::type_name(Type t) {
  switch (t) {
    case Type::Null: return "null";
    case Type::Bool: return "bool";
    case Type::Number: return "number";
    case Type::String: return "string";
    case Type::Array: return "array";
    case Type::Object: return "object";
  }
  return "?";
}

bool Json::as_int64(int64_t* out) const {
  if (type_ != Type::Number && type_ != Type::String) return false;
  const std::string& s = str_;
  if (s.empty() || s.size() > 20) return false;
  size_t i = 0;
  bool neg = false;
  if (s[0] == '-') {
    neg = true;
    i = 1;
  }
  if (i >= s.size()) return false;
  uint64_t v = 0;
  for (; i < s.size(); ++i) {
    if (s[i] < '0' || s[i] > '9') return false;
    const uint64_t d = uint64_t(s[i] - '0');
    if (v > (UINT64_MAX - d) / 10) return false;
    v = v * 10 + d;
  }
  if (neg) {
    if (v > uint64_t(INT64_MAX) + 1) return false;
    *out = v == uint64_t(INT64_MAX) + 1 ? INT64_MIN : -int64_t(v);
  } else {
    if (v > uint64_t(INT64_MAX)) return false;
    *out = int64_t(v);
  }
  return true;
}

const Json* Json::find(const std::string& key) const {
  if (type_ != Type::Object) return nullptr;
  for (const auto& m : members_)
    if (m.first == key) return &m.second;
  return nullptr;
}

class JsonParser {
 public:
  JsonParser(const std::string& text, const std::string& label, const JsonLimits& limits)
      : s_(text.data()), n_(text.size()), label_(label), lim_(limits) {}

  Status run(Json* out) {
    if (n_ > lim_.max_bytes)
      return Status::Errorf("%s: JSON is %zu bytes, over the limit of %zu", label_.c_str(), n_, lim_.max_bytes);
    skip_ws();
    MTC_TRY(value(out, 0));
    skip_ws();
    if (p_ != n_) return error("unexpected text after the JSON value");
    return Status::Ok();
  }

 private:
  Status error(const char* what) const {
    int line = 1, col = 1;
    for (size_t i = 0; i < p_ && i < n_; ++i) {
      if (s_[i] == '\n') {
        ++line;
        col = 1;
      } else {
        ++col;
      }
    }
    return Status::Errorf("%s:%d:%d: %s", label_.c_str(), line, col, what);
  }
  void skip_ws() {
    while (p_ < n_ && (s_[p_] == ' ' || s_[p_] == '\t' || s_[p_] == '\n' || s_[p_] == '\r')) ++p_;
  }
  bool literal(const char* w) {
    const size_t len = std::strlen(w);
    if (n_ - p_ < len || std::memcmp(s_ + p_, w, len) != 0) return false;
    p_ += len;
    return true;
  }

  Status value(Json* out, int depth) {
    if (++count_ > lim_.max_values) return error("too many JSON values (limit reached)");
    if (p_ >= n_) return error("unexpected end of input, expected a value");
    const char c = s_[p_];
    if (c == '{') return object(out, depth + 1);
    if (c == '[') return array(out, depth + 1);
    if (c == '"') {
      out->type_ = Json::Type::String;
      return string(&out->str_);
    }
    if (c == '-' || (c >= '0' && c <= '9')) return number(out);
    if (literal("true")) {
      out->type_ = Json::Type::Bool;
      out->b_ = true;
      return Status::Ok();
    }
    if (literal("false")) {
      out->type_ = Json::Type::Bool;
      out->b_ = false;
      return Status::Ok();
    }
    if (literal("null")) {
      out->type_ = Json::Type::Null;
      return Status::Ok();
    }
    return error("invalid value (expected object, array, string, number, true, false or null)");
  }

  Status object(Json* out, int depth) {
    if (depth > lim_.max_depth) return error("JSON nesting too deep");
    out->type_ = Json::Type::Object;
    ++p_;  // '{'
    skip_ws();
    if (p_ < n_ && s_[p_] == '}') {
      ++p_;
      return Status::Ok();
    }
    for (;;) {
      skip_ws();
      if (p_ >= n_ || s_[p_] != '"') return error("expected a string key");
      std::string key;
      MTC_TRY(string(&key));
      for (const auto& m : out->members_)
        if (m.first == key) return error(("duplicate key \"" + key + "\"").c_str());
      skip_ws();
      if (p_ >= n_ || s_[p_] != ':') return error("expected ':' after the key");
      ++p_;
      skip_ws();
      out->members_.emplace_back(std::move(key), Json());
      MTC_TRY(value(&out->members_.back().second, depth));
      skip_ws();
      if (p_ < n_ && s_[p_] == ',') {
        ++p_;
        continue;
      }
      if (p_ < n_ && s_[p_] == '}') {
        ++p_;
        return Status::Ok();
      }
      return error("expected ',' or '}'");
    }
  }

  Status array(Json* out, int depth) {
    if (depth > lim_.max_depth) return error("JSON nesting too deep");
    out->type_ = Json::Type::Array;
    ++p_;  // '['
    skip_ws();
    if (p_ < n_ && s_[p_] == ']') {
      ++p_;
      return Status::Ok();
    }
    for (;;) {
      skip_ws();
      out->items_.emplace_back();
      MTC_TRY(value(&out->items_.back(), depth));
      skip_ws();
      if (p_ < n_ && s_[p_] == ',') {
        ++p_;
        continue;
      }
      if (p_ < n_ && s_[p_] == ']') {
        ++p_;
        return Status::Ok();
      }
      return error("expected ',' or ']'");
    }
  }

  static int hexval(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
  }
  bool hex4(uint32_t* v) {
    if (n_ - p_ < 4) return false;
    uint32_t r = 0;
    for (int i = 0; i < 4; ++i) {
      const int h = hexval(s_[p_ + i]);
      if (h < 0) return false;
      r = r * 16 + uint32_t(h);
    }
    p_ += 4;
    *v = r;
    return true;
  }
  static void put_utf8(uint32_t cp, std::string* o) {
    if (cp < 0x80) {
      o->push_back(char(cp));
    } else if (cp < 0x800) {
      o->push_back(char(0xC0 | (cp >> 6)));
      o->push_back(char(0x80 | (cp & 0x3F)));
    } else if (cp < 0x10000) {
      o->push_back(char(0xE0 | (cp >> 12)));
      o->push_back(char(0x80 | ((cp >> 6) & 0x3F)));
      o->push_back(char(0x80 | (cp & 0x3F)));
    } else {
      o->push_back(char(0xF0 | (cp >> 18)));
      o->push_back(char(0x80 | ((cp >> 12) & 0x3F)));
      o->push_back(char(0x80 | ((cp >> 6) & 0x3F)));
      o->push_back(char(0x80 | (cp & 0x3F)));
    }
  }

  Status string(std::string* o) {
    ++p_;  // opening quote
    for (;;) {
      if (p_ >= n_) return error("unterminated string");
      if (o->size() > lim_.max_string) return error("string too long (limit reached)");
      const unsigned char c = static_cast<unsigned char>(s_[p_]);
      if (c == '"') {
        ++p_;
        return Status::Ok();
      }
      if (c < 0x20) return error("control character inside a string");
      if (c != '\\') {
        o->push_back(char(c));
        ++p_;
        continue;
      }
      ++p_;
      if (p_ >= n_) return error("unterminated escape");
      const char e = s_[p_++];
      switch (e) {
        case '"': o->push_back('"'); break;
        case '\\': o->push_back('\\'); break;
        case '/': o->push_back('/'); break;
        case 'b': o->push_back('\b'); break;
        case 'f': o->push_back('\f'); break;
        case 'n': o->push_back('\n'); break;
        case 'r': o->push_back('\r'); break;
        case 't': o->push_back('\t'); break;
        case 'u': {
          uint32_t cp;
          if (!hex4(&cp)) return error("bad \\u escape (expected 4 hex digits)");
          if (cp >= 0xDC00 && cp <= 0xDFFF) return error("lone low surrogate in \\u escape");
          if (cp >= 0xD800 && cp <= 0xDBFF) {
            uint32_t lo;
            if (n_ - p_ < 2 || s_[p_] != '\\' || s_[p_ + 1] != 'u') return error("high surrogate without its pair");
            p_ += 2;
            if (!hex4(&lo) || lo < 0xDC00 || lo > 0xDFFF) return error("bad low surrogate in \\u escape");
            cp = 0x10000 + ((cp - 0xD800) << 10) + (lo - 0xDC00);
          }
          put_utf8(cp, o);
          break;
        }
        default: return error("invalid escape character");
      }
    }
  }

  Status number(Json* out) {
    const size_t start = p_;
    if (s_[p_] == '-') ++p_;
    if (p_ >= n_) return error("bad number");
    if (s_[p_] == '0') {
      ++p_;
      if (p_ < n_ && s_[p_] >= '0' && s_[p_] <= '9') return error("leading zero in number");
    } else if (s_[p_] >= '1' && s_[p_] <= '9') {
      while (p_ < n_ && s_[p_] >= '0' && s_[p_] <= '9') ++p_;
    } else {
      return error("bad number (expected a digit)");
    }
    if (p_ < n_ && s_[p_] == '.') {
      ++p_;
      if (p_ >= n_ || s_[p_] < '0' || s_[p_] > '9') return error("bad number (expected a digit after '.')");
      while (p_ < n_ && s_[p_] >= '0' && s_[p_] <= '9') ++p_;
    }
    if (p_ < n_ && (s_[p_] == 'e' || s_[p_] == 'E')) {
      ++p_;
      if (p_ < n_ && (s_[p_] == '+' || s_[p_] == '-')) ++p_;
      if (p_ >= n_ || s_[p_] < '0' || s_[p_] > '9') return error("bad number (expected exponent digits)");
      while (p_ < n_ && s_[p_] >= '0' && s_[p_] <= '9') ++p_;
    }
    if (p_ - start > 400) return error("number literal too long");
    out->type_ = Json::Type::Number;
    out->str_.assign(s_ + start, p_ - start);
    out->num_ = std::strtod(out->str_.c_str(), nullptr);  // may be +-inf for huge literals
    return Status::Ok();
  }

  const char* s_;
  size_t n_;
  size_t p_ = 0;
  size_t count_ = 0;
  const std::string& label_;
  const JsonLimits& lim_;
};

Status Json::parse(const std::string& text, const std::string& label, Json* out, const JsonLimits& limits) {
  *out = Json();
  JsonParser p(text, label, limits);
  Status s = p.run(out);
  if (!s.ok()) *out = Json();
  return s;
}

Status Json::parse_file(const std::string& path, Json* out, const JsonLimits& limits) {
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return Status::Errorf("%s: cannot open: %s", path.c_str(), std::strerror(errno));
  std::string text;
  char buf[65536];
  size_t got;
  while ((got = std::fread(buf, 1, sizeof buf, f)) > 0) {
    if (text.size() + got > limits.max_bytes) {
      std::fclose(f);
      return Status::Errorf("%s: file is over the JSON size limit of %zu bytes", path.c_str(), limits.max_bytes);
    }
    text.append(buf, got);
  }
  const bool err = std::ferror(f) != 0;
  std::fclose(f);
  if (err) return Status::Errorf("%s: read error", path.c_str());
  return parse(text, path, out, limits);
}

}  // namespace mtc
