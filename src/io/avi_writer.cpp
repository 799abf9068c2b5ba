// io/avi_writer.cpp — see avi_writer.h.
#include "io/avi_writer.h"

#include <cmath>
#include <cstring>

#include "io/image_codec.h"

namespace mtc {
namespace io {
namespace {

// Offsets of the patched fields in the header we write (see open()).
constexpr uint64_t kRiffSize = 4;
constexpr uint64_t kAvihTotalFrames = 12 + 12 + 8 + 16;  // RIFF hdr, LIST hdrl hdr, avih hdr
constexpr uint64_t kAvihBufSize = 12 + 12 + 8 + 28;
constexpr uint64_t kStrhBase = 12 + 12 + 8 + 56 + 12 + 8;  // + LIST strl hdr + strh hdr
constexpr uint64_t kStrhLength = kStrhBase + 32;
constexpr uint64_t kStrhBufSize = kStrhBase + 36;

void put32(std::vector<uint8_t>* b, uint32_t v) {
  for (int i = 0; i < 4; ++i) b->push_back(uint8_t(v >> (8 * i)));
}
void put16(std::vector<uint8_t>* b, uint16_t v) {
  b->push_back(uint8_t(v));
  b->push_back(uint8_t(v >> 8));
}
void put4cc(std::vector<uint8_t>* b, const char* s) { b->insert(b->end(), s, s + 4); }
void le32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = uint8_t(v >> (8 * i));
}

}  // namespace

Status AviWriter::open(const std::string& path, int width, int height, double fps, int quality,
                       int64_t expected_frames) {
  if (open_) return Status::Error(path + ": AviWriter already open on " + path_);
  MTC_TRY(check_image_size(path.c_str(), width, height));
  if (!(fps > 0 && fps <= 1000)) return Status::Errorf("%s: frame rate %g is outside (0, 1000]", path.c_str(), fps);
  if (quality < 1 || quality > 100) return Status::Errorf("%s: JPEG quality %d is outside 1..100", path.c_str(), quality);
  path_ = path;
  width_ = width;
  height_ = height;
  quality_ = quality;
  frames_ = 0;
  max_frame_ = 0;
  const uint32_t scale = 1000, rate = uint32_t(std::lround(fps * 1000.0));
  const uint32_t usec = uint32_t(std::lround(1e6 / fps));
  std::vector<uint8_t> h;
  put4cc(&h, "RIFF"); put32(&h, 0); put4cc(&h, "AVI ");
  const uint32_t strl_size = 4 + (8 + 56) + (8 + 40);
  const uint32_t hdrl_size = 4 + (8 + 56) + (8 + strl_size);
  put4cc(&h, "LIST"); put32(&h, hdrl_size); put4cc(&h, "hdrl");
  put4cc(&h, "avih"); put32(&h, 56);
  put32(&h, usec);          // microseconds per frame
  put32(&h, 0);             // max bytes per second (unknown)
  put32(&h, 0);             // padding granularity
  put32(&h, 0x10 | 0x100);  // AVIF_HASINDEX | AVIF_ISINTERLEAVED
  put32(&h, 0);             // total frames (patched)
  put32(&h, 0);             // initial frames
  put32(&h, 1);             // streams
  put32(&h, 0);             // suggested buffer size (patched)
  put32(&h, uint32_t(width));
  put32(&h, uint32_t(height));
  for (int i = 0; i < 4; ++i) put32(&h, 0);
  put4cc(&h, "LIST"); put32(&h, strl_size); put4cc(&h, "strl");
  put4cc(&h, "strh"); put32(&h, 56);
  put4cc(&h, "vids"); put4cc(&h, "MJPG");
  put32(&h, 0);              // flags
  put16(&h, 0); put16(&h, 0);  // priority, language
  put32(&h, 0);              // initial frames
  put32(&h, scale);
  put32(&h, rate);
  put32(&h, 0);              // start
  put32(&h, 0);              // length (patched)
  put32(&h, 0);              // suggested buffer size (patched)
  put32(&h, 0xFFFFFFFFu);    // quality: default
  put32(&h, 0);              // sample size
  put16(&h, 0); put16(&h, 0); put16(&h, uint16_t(width)); put16(&h, uint16_t(height));  // rcFrame
  put4cc(&h, "strf"); put32(&h, 40);
  put32(&h, 40);             // biSize
  put32(&h, uint32_t(width));
  put32(&h, uint32_t(height));
  put16(&h, 1);              // planes
  put16(&h, 24);             // bit count
  put4cc(&h, "MJPG");
  put32(&h, uint32_t(uint64_t(width) * uint64_t(height) * 3 > 0xFFFFFFFFu ? 0 : uint64_t(width) * height * 3));
  put32(&h, 0); put32(&h, 0); put32(&h, 0); put32(&h, 0);
  put4cc(&h, "LIST"); put32(&h, 0);
  movi_pos_ = h.size();
  put4cc(&h, "movi");
  MTC_TRY(f_.open(path));
  MTC_TRY(f_.write(h.data(), h.size()));
  jpeg_.reserve(size_t(width) * size_t(height) * 3 / 2 + 4096);
  index_.clear();
  if (expected_frames > 0 && expected_frames < (int64_t(1) << 24)) index_.reserve(size_t(expected_frames) * 2);
  open_ = true;
  return Status::Ok();
}

Status AviWriter::add(const ImageU8& frame) {
  if (!open_) return Status::Error("AviWriter: add() before open()");
  if (frame.width() != width_ || frame.height() != height_ || frame.channels() != 3)
    return Status::Errorf("%s: frame %lld is %dx%dx%d, the video is %dx%dx3", path_.c_str(), (long long)frames_,
                          frame.width(), frame.height(), frame.channels(), width_, height_);
  MTC_TRY(encode_jpeg(frame, quality_, &jpeg_).prepend(path_));
  return add_jpeg(jpeg_.data(), jpeg_.size());
}

Status AviWriter::add_jpeg(const uint8_t* jpeg, size_t n) {
  if (!open_) return Status::Error("AviWriter: add() before open()");
  const uint64_t padded = n + (n & 1);
  // Room for this chunk plus its idx1 entry and the idx1 header.
  const uint64_t after = f_.position() + 8 + padded + 16 * uint64_t(frames_ + 1) + 8;
  if (n > 0xFFFFFFF0u || after > kMaxAviBytes)
    return Status::Errorf("%s: frame %lld would take the file past the AVI 1.0 limit of %llu bytes", path_.c_str(),
                          (long long)frames_, (unsigned long long)kMaxAviBytes);
  uint8_t hdr[8] = {'0', '0', 'd', 'c', 0, 0, 0, 0};
  le32(hdr + 4, uint32_t(n));
  const uint64_t off = f_.position() - movi_pos_;  // idx1 offsets are relative to 'movi'
  MTC_TRY(f_.write(hdr, 8));
  MTC_TRY(f_.write(jpeg, n));
  if (n & 1) {
    const uint8_t z = 0;
    MTC_TRY(f_.write(&z, 1));
  }
  index_.push_back(uint32_t(off));
  index_.push_back(uint32_t(n));
  if (n > max_frame_) max_frame_ = uint32_t(n);
  ++frames_;
  return Status::Ok();
}

Status AviWriter::close() {
  if (!open_) return Status::Error("AviWriter: close() before open()");
  open_ = false;
  const uint64_t movi_end = f_.position();
  std::vector<uint8_t> idx;
  idx.reserve(8 + index_.size() * 8);
  put4cc(&idx, "idx1");
  put32(&idx, uint32_t(frames_ * 16));
  for (int64_t i = 0; i < frames_; ++i) {
    put4cc(&idx, "00dc");
    put32(&idx, 0x10);  // AVIIF_KEYFRAME
    put32(&idx, index_[size_t(2 * i)]);
    put32(&idx, index_[size_t(2 * i + 1)]);
  }
  Status s = f_.write(idx.data(), idx.size());
  const uint64_t end = f_.position();
  uint8_t v[4];
  if (s.ok()) { le32(v, uint32_t(end - 8)); s = f_.write_at(kRiffSize, v, 4); }
  if (s.ok()) { le32(v, uint32_t(movi_end - movi_pos_)); s = f_.write_at(movi_pos_ - 4, v, 4); }
  if (s.ok()) { le32(v, uint32_t(frames_)); s = f_.write_at(kAvihTotalFrames, v, 4); }
  if (s.ok()) { le32(v, uint32_t(frames_)); s = f_.write_at(kStrhLength, v, 4); }
  if (s.ok()) { le32(v, max_frame_ + 8); s = f_.write_at(kAvihBufSize, v, 4); }
  if (s.ok()) { le32(v, max_frame_ + 8); s = f_.write_at(kStrhBufSize, v, 4); }
  Status c = f_.close();
  if (!s.ok()) return s;
  return c;
}

}  // namespace io
}  // namespace mtc
