// io/y4m.cpp — YUV4MPEG2 reader (the stream `ffmpeg -f yuv4mpegpipe` writes).
//
// ============================================ FORMAT =============================================
// Stream header: "YUV4MPEG2" then space-separated tags, ended by '\n' (at most kMaxHeaderLine
// bytes): W<width> H<height> F<num>:<den> (frame rate) I<p|t|b|m> (interlace: read as
// progressive) A<num>:<den> (pixel aspect, ignored) C<colourspace> X<extension>.
// Each frame: "FRAME" [tags] '\n', then the planes Y, U, V (8 bits, no padding, rows top to
// bottom). Colourspaces read: 420jpeg (the default when C is absent), 420 (= 420jpeg siting),
// 420paldv (upsampled as 420jpeg), 420mpeg2, 422, 444, 444alpha (alpha plane skipped), mono.
// High bit depths (420p10, mono16, ...) are refused by name.
//
// Colour (documented conversion, what ffmpeg writes): BT.601 YCbCr. ffmpeg tags the range with
// the extension XCOLORRANGE=LIMITED|FULL. LIMITED (also the default when untagged, matching
// ffmpeg's rgb -> yuv420p) is studio swing: Y in 16..235, C in 16..240:
//   R = 1.164383 (Y-16) + 1.596027 (V-128)
//   G = 1.164383 (Y-16) - 0.391762 (U-128) - 0.812968 (V-128)
//   B = 1.164383 (Y-16) + 2.017232 (U-128)
// FULL (JPEG, yuvj420p) is: R = Y + 1.402 (V-128), G = Y - 0.344136 (U-128) - 0.714136 (V-128),
// B = Y + 1.772 (U-128). Integer arithmetic with 16 fractional bits, rounded, clamped to 0..255.
// Chroma upsampling of 4:2:0/4:2:2 is bilinear with the format's siting: 420jpeg chroma sits
// between luma samples (weights 3/4, 1/4 in each direction, edges clamped); 420mpeg2 is
// co-sited with even luma columns horizontally (weights 1 or 1/2, 1/2) and centred vertically;
// 4:2:2 is co-sited horizontally like 420mpeg2 (ffmpeg's default chroma location for it).
// ================================================================================================
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "core/checked.h"
#include "io/frame_source.h"
#include "io/yuv_rgb.h"

namespace mtc {
namespace io {
namespace {

constexpr size_t kMaxHeaderLine = 4096;
constexpr size_t kFirstChunk = size_t(1) << 20;  // the frame buffer at open; doubled as bytes arrive

enum class Chroma { C420jpeg, C420mpeg2, C422, C444, Mono };

class Y4mSource : public FrameSource {
 public:
  ~Y4mSource() override {
    if (own_ && f_) std::fclose(f_);
  }
  const char* kind() const override { return "y4m"; }

  Status open(std::FILE* f, bool own, const std::string& label, const FrameSourceOptions& opt) {
    f_ = f;
    own_ = own;
    label_ = label;
    char line[kMaxHeaderLine + 1];
    size_t len = 0;
    MTC_TRY(read_line(line, &len, "stream header"));
    if (len < 9 || std::memcmp(line, "YUV4MPEG2", 9) != 0) return Status::Error(label_ + ": not a Y4M stream (no YUV4MPEG2 magic)");
    long long w = -1, h = -1;
    long long fn = 0, fd = 0;
    std::string cs = "420jpeg";
    bool alpha = false;
    full_range_ = false;
    // Tokenise the rest of the line.
    size_t i = 9;
    while (i < len) {
      while (i < len && line[i] == ' ') ++i;
      if (i >= len) break;
      size_t j = i;
      while (j < len && line[j] != ' ') ++j;
      const std::string tok(line + i, j - i);
      i = j;
      const char tag = tok[0];
      const std::string val = tok.substr(1);
      if (tag == 'W') {
        if (!parse_int(val, &w)) return Status::Error(label_ + ": Y4M header has a bad width '" + tok + "'");
      } else if (tag == 'H') {
        if (!parse_int(val, &h)) return Status::Error(label_ + ": Y4M header has a bad height '" + tok + "'");
      } else if (tag == 'F') {
        const size_t colon = val.find(':');
        if (colon == std::string::npos || !parse_int(val.substr(0, colon), &fn) ||
            !parse_int(val.substr(colon + 1), &fd))
          return Status::Error(label_ + ": Y4M header has a bad frame rate '" + tok + "'");
      } else if (tag == 'C') {
        cs = val;
      } else if (tag == 'X') {
        if (val == "COLORRANGE=FULL") full_range_ = true;
        if (val == "COLORRANGE=LIMITED") full_range_ = false;
      }
      // I (interlace), A (aspect) and unknown tags are ignored, as the format asks.
    }
    if (w < 0 || h < 0) return Status::Error(label_ + ": Y4M header lacks W or H");
    MTC_TRY(check_frame_size(label_, w, h, opt));
    if (cs == "420jpeg" || cs == "420" || cs == "420paldv") chroma_ = Chroma::C420jpeg;
    else if (cs == "420mpeg2") chroma_ = Chroma::C420mpeg2;
    else if (cs == "422") chroma_ = Chroma::C422;
    else if (cs == "444") chroma_ = Chroma::C444;
    else if (cs == "444alpha") { chroma_ = Chroma::C444; alpha = true; }
    else if (cs == "mono") chroma_ = Chroma::Mono;
    else
      return Status::Error(label_ + ": Y4M colourspace C" + cs +
                           " is not supported (8-bit 420jpeg/420mpeg2/420paldv/422/444/mono; convert with ffmpeg "
                           "-pix_fmt yuv420p)");
    width_ = int(w);
    height_ = int(h);
    if (fn > 0 && fd > 0) {
      fps_ = double(fn) / double(fd);
      if (opt.fps <= 0) {
        char what[64];
        std::snprintf(what, sizeof what, "the Y4M frame rate F%lld:%lld", (long long)fn, (long long)fd);
        MTC_TRY(check_header_fps(label_, what, fps_));
      }
    }
    cw_ = chroma_ == Chroma::C444 ? width_ : (width_ + 1) / 2;
    ch_ = (chroma_ == Chroma::C420jpeg || chroma_ == Chroma::C420mpeg2) ? (height_ + 1) / 2 : height_;
    if (chroma_ == Chroma::Mono) cw_ = ch_ = 0;
    uint64_t ysz, csz, total;
    if (!checked_mul(uint64_t(width_), uint64_t(height_), &ysz) || !checked_mul(uint64_t(cw_), uint64_t(ch_), &csz) ||
        !checked_mul(csz, 2, &total) || !checked_add(total, ysz, &total) || (alpha && !checked_add(total, ysz, &total)))
      return Status::Error(label_ + ": Y4M frame size overflows");
    ysize_ = size_t(ysz);
    csize_ = size_t(csz);
    frame_bytes_ = size_t(total);
    // One frame of planes, reused for every frame. It grows while the first frame's bytes arrive
    // (read_frame), so a header claiming a large frame costs memory only for the bytes that come.
    buf_.resize(std::min(frame_bytes_, kFirstChunk));
    row_u_.assign(size_t(width_), 0);
    row_v_.assign(size_t(width_), 0);
    col_u_.assign(size_t(std::max(cw_, 1)), 0);
    col_v_.assign(size_t(std::max(cw_, 1)), 0);
    MTC_TRY(finish_open(this, opt));
    return Status::Ok();
  }

 protected:
  Status read_frame(ImageU8* out, bool decode, bool* end) override {
    char line[kMaxHeaderLine + 1];
    size_t len = 0;
    // A clean end of stream is EOF exactly where the next FRAME header would start.
    const int c = std::fgetc(f_);
    if (c == EOF) {
      if (std::ferror(f_)) return Status::Error(frame_label() + ": read error");
      *end = true;
      return Status::Ok();
    }
    std::ungetc(c, f_);
    MTC_TRY(read_line(line, &len, "FRAME header"));
    if (len < 5 || std::memcmp(line, "FRAME", 5) != 0 || (len > 5 && line[5] != ' '))
      return Status::Error(frame_label() + ": expected a FRAME header, found something else (corrupt stream?)");
    size_t got = 0;
    while (got < frame_bytes_) {
      if (got == buf_.size()) buf_.resize(std::min(frame_bytes_, std::max(buf_.size() * 2, kFirstChunk)));
      const size_t want = buf_.size() - got, r = std::fread(buf_.data() + got, 1, want, f_);
      got += r;
      if (r < want) break;
    }
    if (got != frame_bytes_)
      return Status::Errorf("%s: truncated, the stream ends after %zu of the frame's %zu bytes", frame_label().c_str(),
                            got, frame_bytes_);
    if (!decode) return Status::Ok();
    out->reset(width_, height_, 3);
    convert(out);
    return Status::Ok();
  }
  bool decodes_later() const override { return true; }
  void decode_frame(ImageU8* out) override {  // the planes read_frame(out, false, end) kept
    out->reset(width_, height_, 3);
    convert(out);
  }

 private:
  static bool parse_int(const std::string& s, long long* v) {
    if (s.empty() || s.size() > 9) return false;
    long long r = 0;
    for (char c : s) {
      if (c < '0' || c > '9') return false;
      r = r * 10 + (c - '0');
    }
    *v = r;
    return true;
  }

  Status read_line(char* line, size_t* len, const char* what) {
    size_t n = 0;
    for (;;) {
      const int c = std::fgetc(f_);
      if (c == EOF) {
        if (n == 0 && std::string(what) == "stream header") return Status::Error(label_ + ": empty Y4M stream");
        return Status::Errorf("%s: the stream ends inside the %s", index_ >= 0 || std::string(what) != "stream header"
                                                                        ? frame_label().c_str()
                                                                        : label_.c_str(),
                              what);
      }
      if (c == '\n') break;
      if (n >= kMaxHeaderLine)
        return Status::Errorf("%s: %s longer than %zu bytes (corrupt stream?)", label_.c_str(), what, kMaxHeaderLine);
      line[n++] = char(c);
    }
    line[n] = 0;
    *len = n;
    return Status::Ok();
  }

  // Planes -> RGB8 row by row: each row's chroma upsampled to W samples carrying 4 fractional bits
  // (value * 16: the vertical weights times the horizontal ones, out of 4 each), then
  // io/yuv_rgb.h's conversion (SIMD where the CPU has it; the same bytes at every level).
  void convert(ImageU8* out) {
    const uint8_t* Y = buf_.data();
    const uint8_t* U = Y + ysize_;
    const uint8_t* V = U + csize_;
    const int W = width_, H = height_;
    int16_t* ru = row_u_.data();
    int16_t* rv = row_v_.data();
    if (chroma_ == Chroma::Mono) {
      std::fill(ru, ru + W, int16_t(128 * 16));
      std::fill(rv, rv + W, int16_t(128 * 16));
      for (int y = 0; y < H; ++y) ycc_row_to_rgb(Y + size_t(y) * W, ru, rv, W, full_range_, out->row(y));
      return;
    }
    int16_t* cu = col_u_.data();
    int16_t* cv = col_v_.data();
    for (int y = 0; y < H; ++y) {
      // Vertical: the two chroma rows and weights (out of 4) for luma row y.
      int r0, r1, w0;
      if (ch_ == H) {
        r0 = r1 = y;
        w0 = 4;
      } else {  // 4:2:0, chroma rows centred between luma rows (jpeg and mpeg2 alike)
        const int k = y >> 1;
        r0 = k;
        r1 = (y & 1) ? (k + 1 < ch_ ? k + 1 : ch_ - 1) : (k > 0 ? k - 1 : 0);
        w0 = 3;
      }
      const uint8_t* u0 = U + size_t(r0) * cw_;
      const uint8_t* u1 = U + size_t(r1) * cw_;
      const uint8_t* v0 = V + size_t(r0) * cw_;
      const uint8_t* v1 = V + size_t(r1) * cw_;
      // the vertical blend (* 4) into cu, cv, and for 4:2:0 / 4:2:2 the horizontal upsampling
      // (* 16) into ru, rv: centred for 420jpeg, co-sited for 420mpeg2 and 422
      const bool full = cw_ == W, cosited = chroma_ == Chroma::C420mpeg2 || chroma_ == Chroma::C422;
      chroma_row(u0, u1, w0, cw_, W, cosited, cu, full ? nullptr : ru);
      chroma_row(v0, v1, w0, cw_, W, cosited, cv, full ? nullptr : rv);
      if (full) {  // 4:4:4
        for (int x = 0; x < W; ++x) {
          ru[x] = int16_t(cu[x] * 4);
          rv[x] = int16_t(cv[x] * 4);
        }
      }
      ycc_row_to_rgb(Y + size_t(y) * W, ru, rv, W, full_range_, out->row(y));
    }
  }

  std::FILE* f_ = nullptr;
  bool own_ = false;
  bool full_range_ = false;
  Chroma chroma_ = Chroma::C420jpeg;
  int cw_ = 0, ch_ = 0;
  size_t ysize_ = 0, csize_ = 0, frame_bytes_ = 0;
  std::vector<uint8_t> buf_;
  std::vector<int16_t> row_u_, row_v_;  // one row's upsampled chroma (W), planned at open
  std::vector<int16_t> col_u_, col_v_;  // one row's vertically blended chroma (cw)
};

}  // namespace

Status open_y4m(std::FILE* f, bool own, const std::string& label, const FrameSourceOptions& opt,
                std::unique_ptr<FrameSource>* out) {
  std::unique_ptr<Y4mSource> s(new Y4mSource);
  Status st = s->open(f, own, label, opt);  // the source closes F if owned, also on failure
  if (!st.ok()) return st;
  *out = std::move(s);
  return Status::Ok();
}

}  // namespace io
}  // namespace mtc
