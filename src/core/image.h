// core/image.h — pixel buffers.
//
// Frame: pixels, x right, y down, origin at the top-left corner of the top-left pixel, so the
// centre of pixel (i, j) is at (i + 0.5, j + 0.5). Rows are contiguous, `stride` elements apart.
// ImageU8 owns interleaved 8-bit channels (RGB8 frames, grey); ImageF owns float planes or
// interleaved floats (flow, network inputs). Both allocate only in reset()/reserve(), so a
// buffer sized at start-up is reused frame after frame without touching the heap:
// reset(w, h, c) reuses the capacity when w*h*c fits. Storage comes zero-filled from
// ZeroPageAllocator (core/zero_pages.h): a buffer reserved for the largest frame and used over a
// smaller region adds to the resident set only the pages written.
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/status.h"
#include "core/zero_pages.h"

namespace mtc {

// Caps on any image mtc accepts (documented in README "Limits"): larger inputs are refused
// with a message before any allocation.
constexpr int kMaxImageSide = 16384;
constexpr uint64_t kMaxImagePixels = 8192ull * 8192ull;  // 67 Mpx

template <class T>
class ImageT {
 public:
  ImageT() = default;
  ImageT(int w, int h, int c) { reset(w, h, c); }
  // Sets the size; reuses storage when it fits. Contents are unspecified afterwards.
  void reset(int w, int h, int c) {
    width_ = w;
    height_ = h;
    channels_ = c;
    const size_t n = size_t(w) * size_t(h) * size_t(c);
    if (n > data_.size()) data_.resize(n);
  }
  // Grows capacity ahead of time (start-up), so later resets up to this size do not allocate.
  void reserve(int w, int h, int c) {
    const size_t n = size_t(w) * size_t(h) * size_t(c);
    if (n > data_.size()) data_.resize(n);
  }
  int width() const { return width_; }
  int height() const { return height_; }
  int channels() const { return channels_; }
  size_t stride() const { return size_t(width_) * size_t(channels_); }  // elements per row
  bool empty() const { return width_ <= 0 || height_ <= 0; }
  T* data() { return data_.data(); }
  const T* data() const { return data_.data(); }
  T* row(int y) { return data_.data() + size_t(y) * stride(); }
  const T* row(int y) const { return data_.data() + size_t(y) * stride(); }
  T& at(int x, int y, int c = 0) { return data_[(size_t(y) * size_t(width_) + size_t(x)) * size_t(channels_) + size_t(c)]; }
  const T& at(int x, int y, int c = 0) const { return data_[(size_t(y) * size_t(width_) + size_t(x)) * size_t(channels_) + size_t(c)]; }
  size_t size() const { return size_t(width_) * size_t(height_) * size_t(channels_); }

 private:
  int width_ = 0, height_ = 0, channels_ = 0;
  std::vector<T, ZeroPageAllocator<T>> data_;
};

using ImageU8 = ImageT<uint8_t>;
using ImageF = ImageT<float>;

// Checks W x H against the caps above; the message names LABEL (a file, a frame).
inline Status check_image_size(const char* label, long long w, long long h) {
  if (w <= 0 || h <= 0) return Status::Errorf("%s: image has no pixels (%lldx%lld)", label, w, h);
  if (w > kMaxImageSide || h > kMaxImageSide || uint64_t(w) * uint64_t(h) > kMaxImagePixels)
    return Status::Errorf("%s: image is %lldx%lld, over mtc's limit (%d px a side, %llu Mpx)", label, w, h,
                          kMaxImageSide, (unsigned long long)(kMaxImagePixels / 1000000));
  return Status::Ok();
}

}  // namespace mtc
