// fuzz/fuzz_support.h — steps several libFuzzer targets share (header-only, fuzz builds only).
#pragma once
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>

#include "core/crc32.h"
#include "core/image.h"
#include "io/frame_source.h"

namespace mtc_fuzz {

// The fuzz input copied into a 64-byte aligned buffer (the loaders' zero-copy paths expect the
// alignment a file mapping has). fix_container_crc() rewrites the MTCF header checksum (u32 at
// byte 56 = CRC-32 of bytes [64, size), core/container.h) over the mutated bytes, so mutations
// reach the parsers behind the container instead of stopping at "checksum mismatch" (the
// container target covers the checksum itself).
class AlignedInput {
 public:
  AlignedInput(const uint8_t* data, size_t size) : size_(size) {
    const size_t cap = size ? (size + 63) / 64 * 64 : 64;
    buf_ = static_cast<uint8_t*>(std::aligned_alloc(64, cap));
    if (buf_ && size) std::memcpy(buf_, data, size);
  }
  ~AlignedInput() { std::free(buf_); }
  AlignedInput(const AlignedInput&) = delete;
  AlignedInput& operator=(const AlignedInput&) = delete;
  bool ok() const { return buf_ != nullptr; }
  uint8_t* data() { return buf_; }
  size_t size() const { return size_; }
  void fix_container_crc() {
    if (size_ < 64) return;
    const uint32_t crc = mtc::crc32(buf_ + 64, size_ - 64);
    std::memcpy(buf_ + 56, &crc, 4);  // little-endian host
  }

 private:
  uint8_t* buf_ = nullptr;
  size_t size_ = 0;
};

// Decodes up to 16 frames of an opened video source; traps when a frame's size differs from the
// size the header promised (the readers guarantee it).
inline void drain_frames(mtc::io::FrameSource* src) {
  mtc::ImageU8 img;
  for (int i = 0; i < 16; ++i) {
    bool end = false;
    if (!src->next(&img, &end).ok() || end) break;
    if (img.width() != src->width() || img.height() != src->height()) __builtin_trap();
  }
}

}  // namespace mtc_fuzz
