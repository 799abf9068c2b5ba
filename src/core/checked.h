// core/checked.h — overflow-checked size arithmetic. Every size computed from file contents
// (image dimensions, tensor shapes, frame counts) goes through these before any allocation.
#pragma once
#include <cstdint>

namespace mtc {

// *out = a * b; false (and *out untouched) when the product overflows uint64.
inline bool checked_mul(uint64_t a, uint64_t b, uint64_t* out) {
  uint64_t r;
  if (__builtin_mul_overflow(a, b, &r)) return false;
  *out = r;
  return true;
}
inline bool checked_add(uint64_t a, uint64_t b, uint64_t* out) {
  uint64_t r;
  if (__builtin_add_overflow(a, b, &r)) return false;
  *out = r;
  return true;
}
// Rounds up to a multiple of ALIGN (a power of two); false on overflow.
inline bool checked_align(uint64_t v, uint64_t align, uint64_t* out) {
  uint64_t r;
  if (!checked_add(v, align - 1, &r)) return false;
  *out = r & ~(align - 1);
  return true;
}

}  // namespace mtc
