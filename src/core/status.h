// core/status.h — the error type every fallible mtc function returns.
//
// A Status is either ok() or carries one human-readable message that names the file, tensor,
// frame or op concerned and what was expected ("models/x.mtcnet: tensor 'w' has shape [3,3],
// expected [3,4]"). No exceptions cross module boundaries; no global "last error" exists.
#pragma once
#include <cstdarg>
#include <cstdio>
#include <string>
#include <utility>

namespace mtc {

class Status {
 public:
  Status() = default;  // ok
  static Status Ok() { return Status(); }
  static Status Error(std::string message) {
    Status s;
    s.failed_ = true;
    s.message_ = std::move(message);
    return s;
  }
  // printf-style constructor for messages with numbers in them. Any length: a message longer
  // than the 1 KiB stack buffer (a long path) is formatted again into a string of its size.
  static Status Errorf(const char* fmt, ...) __attribute__((format(printf, 1, 2))) {
    char buf[1024];
    va_list ap, ap2;
    va_start(ap, fmt);
    va_copy(ap2, ap);
    const int n = std::vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (n < 0) {
      va_end(ap2);
      return Error(std::string("(unformattable message: ") + fmt + ")");
    }
    if (size_t(n) < sizeof buf) {
      va_end(ap2);
      return Error(buf);
    }
    std::string big(size_t(n) + 1, '\0');
    std::vsnprintf(&big[0], big.size(), fmt, ap2);
    va_end(ap2);
    big.resize(size_t(n));
    return Error(std::move(big));
  }
  bool ok() const { return !failed_; }
  explicit operator bool() const { return ok(); }
  const std::string& message() const { return message_; }
  // Prefixes the message with context ("while loading X: ..."); no-op on ok.
  Status& prepend(const std::string& context) {
    if (failed_) message_ = context + ": " + message_;
    return *this;
  }
  // Same for a literal: builds no std::string on the success path (per-frame code calls this).
  Status& prepend(const char* context) {
    if (failed_) message_ = std::string(context) + ": " + message_;
    return *this;
  }

 private:
  bool failed_ = false;
  std::string message_;
};

}  // namespace mtc

// Returns early from the enclosing function when EXPR fails.
#define MTC_TRY(expr)                          \
  do {                                         \
    ::mtc::Status mtc_try_status_ = (expr);    \
    if (!mtc_try_status_.ok()) return mtc_try_status_; \
  } while (0)
