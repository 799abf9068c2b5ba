// io/avi_reader.cpp — MJPEG AVI reader, RIFF parsed by hand; frames decoded by stb_image.
//
// ============================================ FORMAT =============================================
// RIFF chunks: fourcc id, u32 little-endian size, payload, one pad byte when size is odd.
// LIST chunks carry a fourcc type after the size, then sub-chunks. An AVI file is
//   RIFF 'AVI '
//     LIST 'hdrl'  avih (main header: +0 u32 microseconds/frame, +16 u32 total frames,
//                        +32 u32 width, +36 u32 height)
//                  LIST 'strl' per stream: strh (+0 fccType 'vids', +4 fccHandler, +20 u32 scale,
//                                          +24 u32 rate, +32 u32 length in frames)
//                                          strf (video: BITMAPINFOHEADER, +4 i32 width,
//                                          +8 i32 height, +16 fourcc compression)
//                  [LIST 'odml' dmlh (+0 u32 total frames of an OpenDML file)]
//     [LIST 'INFO', JUNK ...]
//     LIST 'movi'  'NNdc' / 'NNdb' chunks (NN = stream number in decimal), each one JPEG frame;
//                  other streams' chunks ('01wb' audio), 'ix##' indexes, JUNK and LIST 'rec '
//                  groupings are skipped
//     [idx1]       optional; not needed, frames are read in file order
//   [RIFF 'AVIX' LIST 'movi' ...]  OpenDML continuation (files over 1 GiB), read the same way
// The first 'vids' stream is read; its compression (or handler) must be MJPG. fps = rate/scale
// (else 1e6 / microseconds per frame). A zero-length frame chunk repeats the previous frame (as
// players do). Every frame must decode to the size in strf.
// A movi list whose size field is 0 (a writer that never finished) is read to the end of file.
//
// Limits: width/height through check_image_size; frame counts in avih/strh/dmlh over kMaxFrames
// are refused at open; one frame chunk at most min(kMaxEncodedBytes, 16 bytes/px + 1 MiB); the
// hdrl list at most 1 MiB. All offsets are 64-bit and overflow-checked.
// ================================================================================================
#include <cstdio>
#include <cstring>

#include "core/checked.h"
#include "io/frame_source.h"
#include "io/image_codec.h"

namespace mtc {
namespace io {
namespace {

constexpr uint32_t kMaxHdrl = 1u << 20;
constexpr uint64_t kUnbounded = ~uint64_t(0);

uint32_t rd32(const uint8_t* p) { return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24; }
bool is4(const uint8_t* p, const char* s) { return std::memcmp(p, s, 4) == 0; }
std::string fourcc_str(const uint8_t* p) {
  std::string s;
  for (int i = 0; i < 4; ++i) s += (p[i] >= 32 && p[i] < 127) ? char(p[i]) : '?';
  return s;
}

class AviSource : public FrameSource {
 public:
  ~AviSource() override {
    if (own_ && f_) std::fclose(f_);
  }
  const char* kind() const override { return "avi"; }

  Status open(std::FILE* f, bool own, const std::string& label, const FrameSourceOptions& opt) {
    f_ = f;
    own_ = own;
    label_ = label;
    opt_ = &opt;
    dec_.set_max_pixels(opt.max_pixels);
    uint8_t h[12];
    if (!read_exact(h, 12)) return Status::Error(label_ + ": too short for an AVI header");
    if (!is4(h, "RIFF") || !is4(h + 8, "AVI ")) return Status::Error(label_ + ": not a RIFF AVI file");
    riff_end_ = 8 + uint64_t(rd32(h + 4));
    bool have_hdrl = false;
    for (;;) {
      uint8_t c[8];
      if (!read_exact(c, 8)) return Status::Error(label_ + (have_hdrl ? ": no 'movi' list (no frames)" : ": no 'hdrl' header list"));
      const uint32_t size = rd32(c + 4);
      if (is4(c, "LIST")) {
        uint8_t type[4];
        // A LIST size of 0 is only valid for the movi list of a writer that never finished.
        if ((size < 4 && size != 0) || !read_exact(type, 4)) return Status::Error(label_ + ": truncated LIST chunk in the header");
        if (size == 0 && !is4(type, "movi")) return Status::Error(label_ + ": LIST chunk of size 0 in the header");
        if (is4(type, "hdrl")) {
          if (size - 4 > kMaxHdrl)
            return Status::Errorf("%s: hdrl list of %u bytes, over the limit of %u", label_.c_str(), size, kMaxHdrl);
          std::vector<uint8_t> hdrl(size - 4);
          if (!read_exact(hdrl.data(), hdrl.size())) return Status::Error(label_ + ": truncated hdrl list");
          if (size & 1) skip(1);
          MTC_TRY(parse_hdrl(hdrl.data(), hdrl.size()));
          have_hdrl = true;
          continue;
        }
        if (is4(type, "movi")) {
          if (!have_hdrl) return Status::Error(label_ + ": 'movi' list before the 'hdrl' header");
          movi_end_ = size <= 4 ? kUnbounded : pos_ + (size - 4);
          break;
        }
        if (!skip(uint64_t(size - 4) + (size & 1))) return Status::Error(label_ + ": truncated LIST in the header");
        continue;
      }
      if (!skip(uint64_t(size) + (size & 1))) return Status::Errorf("%s: truncated '%s' chunk in the header", label_.c_str(), fourcc_str(c).c_str());
    }
    dec_.reserve(width_, height_, 0);
    // Frame buffer: the header's suggested buffer size (largest chunk), within the cap.
    const uint64_t want = suggested_ > 0 ? suggested_ : uint64_t(width_) * uint64_t(height_) / 2 + 4096;
    chunk_.reserve(size_t(want < max_chunk_ ? want : max_chunk_));
    MTC_TRY(finish_open(this, opt));
    return Status::Ok();
  }

 protected:
  Status read_frame(ImageU8* out, bool decode, bool* end) override {
    for (;;) {
      if (movi_end_ != kUnbounded && pos_ >= movi_end_) {
        bool more = false;
        MTC_TRY(next_riff(&more));
        if (!more) {
          *end = true;
          return Status::Ok();
        }
        continue;
      }
      uint8_t c[8];
      const size_t got = read_some(c, 8);
      if (got == 0 && movi_end_ == kUnbounded) {  // unfinished writer: frames end at EOF
        *end = true;
        return Status::Ok();
      }
      if (got < 8)
        return Status::Errorf("%s: the file ends inside the movi list (%s frame header)", frame_label().c_str(),
                              got ? "in a" : "before the");
      const uint32_t size = rd32(c + 4);
      uint64_t chunk_end;
      if (!checked_add(pos_, uint64_t(size), &chunk_end) || (movi_end_ != kUnbounded && chunk_end > movi_end_))
        return Status::Errorf("%s: '%s' chunk of %u bytes runs past the end of the movi list (corrupt file)",
                              frame_label().c_str(), fourcc_str(c).c_str(), size);
      if (is4(c, "LIST")) {  // 'rec ' groups: descend (its chunks follow); others skipped
        uint8_t type[4];
        if (size < 4 || !read_exact(type, 4)) return Status::Error(frame_label() + ": truncated LIST in the movi list");
        if (!is4(type, "rec ") && !skip(uint64_t(size - 4) + (size & 1)))
          return Status::Error(frame_label() + ": truncated LIST in the movi list");
        continue;
      }
      if (!is4(c, dc_) && !is4(c, db_)) {
        if (!skip(uint64_t(size) + (size & 1)))
          return Status::Errorf("%s: the file ends inside a '%s' chunk", frame_label().c_str(), fourcc_str(c).c_str());
        continue;
      }
      // A frame of the video stream.
      if (size > max_chunk_)
        return Status::Errorf("%s: frame chunk of %u bytes, over the limit of %llu for a %dx%d frame",
                              frame_label().c_str(), size, (unsigned long long)max_chunk_, width_, height_);
      if (size == 0) {  // repeat the previous frame
        if (!decode) return Status::Ok();
        if (!have_prev_) return Status::Error(frame_label() + ": empty frame chunk with no earlier frame to repeat");
        out->reset(width_, height_, 3);
        std::memcpy(out->data(), prev_.data(), prev_.size());
        return Status::Ok();
      }
      if (!decode) {
        if (!skip(uint64_t(size) + (size & 1)))
          return Status::Errorf("%s: truncated, the file ends inside the frame's %u bytes", frame_label().c_str(), size);
        have_prev_ = false;
        return Status::Ok();
      }
      if (chunk_.capacity() < size) {  // a frame bigger than planned: grow with headroom
        const uint64_t grow = uint64_t(size) + size / 4;
        chunk_.reserve(size_t(grow < max_chunk_ ? grow : max_chunk_));
      }
      if (chunk_.size() < size) chunk_.resize(size);
      const size_t n = read_some(chunk_.data(), size);
      if (n != size)
        return Status::Errorf("%s: truncated, the file ends after %zu of the frame's %u bytes", frame_label().c_str(), n,
                              size);
      if (size & 1) skip(1);
      MTC_TRY(dec_.decode(chunk_.data(), size, frame_label(), out));
      if (out->width() != width_ || out->height() != height_)
        return Status::Errorf("%s: JPEG is %dx%d, the AVI header says %dx%d", frame_label().c_str(), out->width(),
                              out->height(), width_, height_);
      if (prev_.size() != out->size()) prev_.resize(out->size());
      std::memcpy(prev_.data(), out->data(), out->size());
      have_prev_ = true;
      return Status::Ok();
    }
  }

 private:
  bool read_exact(void* p, size_t n) { return read_some(p, n) == n; }
  size_t read_some(void* p, size_t n) {
    const size_t got = n ? std::fread(p, 1, n, f_) : 0;
    pos_ += got;
    return got;
  }
  bool skip(uint64_t n) {
    if (n == 0) return true;
    if (n < (uint64_t(1) << 62) && std::fseek(f_, long(n), SEEK_CUR) == 0) {
      // fseek past the end succeeds on regular files; check it with the real position.
      const long now = std::ftell(f_);
      if (now >= 0) {
        long end_pos;
        if (std::fseek(f_, 0, SEEK_END) == 0 && (end_pos = std::ftell(f_)) >= 0) {
          if (now > end_pos) {
            pos_ = uint64_t(end_pos);
            return false;
          }
          std::fseek(f_, now, SEEK_SET);
        }
        pos_ = uint64_t(now);
        return true;
      }
    }
    uint8_t tmp[4096];  // pipes: read and drop
    while (n > 0) {
      const size_t k = n < sizeof tmp ? size_t(n) : sizeof tmp;
      const size_t got = read_some(tmp, k);
      if (got != k) return false;
      n -= k;
    }
    return true;
  }

  // After a movi list: skip to the end of this RIFF and look for an OpenDML 'AVIX' one.
  Status next_riff(bool* more) {
    *more = false;
    for (;;) {
      uint8_t c[12];
      const size_t got = read_some(c, 8);
      if (got < 8) return Status::Ok();  // end of file (idx1 may be cut; frames are complete)
      const uint32_t size = rd32(c + 4);
      if (is4(c, "RIFF")) {
        if (!read_exact(c + 8, 4)) return Status::Ok();
        if (!is4(c + 8, "AVIX")) return Status::Ok();
        continue;  // its chunks follow
      }
      if (is4(c, "LIST")) {
        uint8_t type[4];
        if (size < 4 || !read_exact(type, 4)) return Status::Ok();
        if (is4(type, "movi")) {
          movi_end_ = pos_ + (size - 4);
          *more = true;
          return Status::Ok();
        }
        if (!skip(uint64_t(size - 4) + (size & 1))) return Status::Ok();
        continue;
      }
      if (!skip(uint64_t(size) + (size & 1))) return Status::Ok();
    }
  }

  Status parse_hdrl(const uint8_t* p, size_t n) {
    uint32_t avih_frames = 0;
    int stream = 0;
    bool found = false;
    uint32_t usec = 0;
    for (size_t i = 0; i + 8 <= n;) {
      const uint32_t size = rd32(p + i + 4);
      if (size > n - i - 8) return Status::Errorf("%s: '%s' chunk overruns the hdrl list", label_.c_str(), fourcc_str(p + i).c_str());
      const uint8_t* d = p + i + 8;
      if (is4(p + i, "avih") && size >= 40) {
        usec = rd32(d);
        avih_frames = rd32(d + 16);
        suggested_ = rd32(d + 28);
      } else if (is4(p + i, "LIST") && size >= 4 && is4(d, "strl")) {
        MTC_TRY(parse_strl(d + 4, size - 4, stream, &found));
        ++stream;
      } else if (is4(p + i, "LIST") && size >= 4 && is4(d, "odml")) {
        if (size >= 16 && is4(d + 4, "dmlh")) {
          const uint32_t total = rd32(d + 12);
          if (total > uint64_t(kMaxFrames))
            return Status::Errorf("%s: header claims %u frames, over the limit of %lld", label_.c_str(), total,
                                  (long long)kMaxFrames);
          if (total > 0) frame_count_ = total;
        }
      }
      uint64_t next = uint64_t(i) + 8 + size + (size & 1);
      if (next > n) break;
      i = size_t(next);
    }
    if (avih_frames > uint64_t(kMaxFrames))
      return Status::Errorf("%s: header claims %u frames, over the limit of %lld", label_.c_str(), avih_frames,
                            (long long)kMaxFrames);
    if (!found) return Status::Error(label_ + ": no video stream in the AVI header");
    if (frame_count_ < 0 && strh_length_ > 0) frame_count_ = strh_length_;
    if (frame_count_ < 0 && avih_frames > 0) frame_count_ = avih_frames;
    if (fps_ <= 0 && usec > 0) {
      fps_ = 1e6 / double(usec);
      if (opt_->fps <= 0) {
        char what[80];
        std::snprintf(what, sizeof what, "the frame rate of the avih header (%u us per frame)", usec);
        MTC_TRY(check_header_fps(label_, what, fps_));
      }
    }
    uint64_t px = uint64_t(width_) * uint64_t(height_);  // both capped, no overflow
    uint64_t cap = px * 16 + (1u << 20);
    max_chunk_ = cap < kMaxEncodedBytes ? cap : kMaxEncodedBytes;
    return Status::Ok();
  }

  Status parse_strl(const uint8_t* p, size_t n, int stream, bool* found) {
    bool vids = false;
    uint8_t handler[4] = {0, 0, 0, 0};
    uint32_t scale = 0, rate = 0, length = 0;
    for (size_t i = 0; i + 8 <= n;) {
      const uint32_t size = rd32(p + i + 4);
      if (size > n - i - 8) return Status::Errorf("%s: stream %d: '%s' chunk overruns its strl list", label_.c_str(), stream, fourcc_str(p + i).c_str());
      const uint8_t* d = p + i + 8;
      if (is4(p + i, "strh") && size >= 36) {
        vids = is4(d, "vids");
        std::memcpy(handler, d + 4, 4);
        scale = rd32(d + 20);
        rate = rd32(d + 24);
        length = rd32(d + 32);
      } else if (is4(p + i, "strf") && vids && !*found) {
        if (size < 20) return Status::Errorf("%s: stream %d: video format chunk of %u bytes is too short", label_.c_str(), stream, size);
        const int32_t w = int32_t(rd32(d + 4));
        const int32_t h = int32_t(rd32(d + 8));
        const uint8_t* comp = d + 16;
        auto is_mjpg = [](const uint8_t* q) {
          char s[4];
          for (int k = 0; k < 4; ++k) s[k] = char((q[k] >= 'a' && q[k] <= 'z') ? q[k] - 32 : q[k]);
          return std::memcmp(s, "MJPG", 4) == 0;
        };
        if (!is_mjpg(comp) && !is_mjpg(handler))
          return Status::Errorf("%s: video stream %d uses codec '%s', only MJPEG AVI is read (transcode with ffmpeg "
                                "-c:v mjpeg, or pipe it as Y4M: ffmpeg -i IN -f yuv4mpegpipe -)",
                                label_.c_str(), stream, fourcc_str(comp).c_str());
        const long long hh = h < 0 ? -(long long)h : (long long)h;
        MTC_TRY(check_frame_size(label_, w, hh, *opt_));
        if (length > uint64_t(kMaxFrames))
          return Status::Errorf("%s: stream %d header claims %u frames, over the limit of %lld", label_.c_str(),
                                stream, length, (long long)kMaxFrames);
        width_ = w;
        height_ = int(hh);
        if (scale > 0 && rate > 0) {
          fps_ = double(rate) / double(scale);
          if (opt_->fps <= 0) {
            char what[96];
            std::snprintf(what, sizeof what, "stream %d's frame rate (strh rate %u / scale %u)", stream, rate, scale);
            MTC_TRY(check_header_fps(label_, what, fps_));
          }
        }
        strh_length_ = length;
        *found = true;
        std::snprintf(dc_, sizeof dc_, "%02ddc", stream % 100);
        std::snprintf(db_, sizeof db_, "%02ddb", stream % 100);
      }
      uint64_t next = uint64_t(i) + 8 + size + (size & 1);
      if (next > n) break;
      i = size_t(next);
    }
    return Status::Ok();
  }

  std::FILE* f_ = nullptr;
  bool own_ = false;
  uint64_t pos_ = 0, riff_end_ = 0, movi_end_ = 0;
  uint64_t max_chunk_ = 0;
  uint32_t strh_length_ = 0;
  uint32_t suggested_ = 0;
  const FrameSourceOptions* opt_ = nullptr;  // valid during open() only
  char dc_[5] = "00dc", db_[5] = "00db";
  std::vector<uint8_t> chunk_, prev_;
  bool have_prev_ = false;
  ImageDecoder dec_;
};

}  // namespace

Status open_avi(std::FILE* f, bool own, const std::string& label, const FrameSourceOptions& opt,
                std::unique_ptr<FrameSource>* out) {
  std::unique_ptr<AviSource> s(new AviSource);
  Status st = s->open(f, own, label, opt);
  if (!st.ok()) return st;
  *out = std::move(s);
  return Status::Ok();
}

}  // namespace io
}  // namespace mtc
