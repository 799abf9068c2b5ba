// fuzz/fuzz_lies.cpp — libFuzzer target: headers whose sizes pass mtc's caps but lie about the
// data behind them. Input: byte 0 picks the format (mod 4: PNG, JPEG, BMP, Y4M), bytes 1-4 a
// claimed width and height (u16 little-endian each, taken into 1..16384 and at most 67 Mpx: the
// real caps, core/image.h), the rest is a file of that format (seeds: fuzz/corpus/lies/, real
// small files with such a prefix). The harness writes the claimed size into the file's header
// (PNG IHDR, JPEG SOF, BMP info header, Y4M W/H tags) and decodes it with the real caps, so a file
// of a few KB claims up to 67 Mpx. What is checked: no crash or sanitizer report, a decoded frame
// has the size its header claims, and (fuzz/lies.flags: -malloc_limit_mb) no single allocation
// is larger than the data can justify: a decoder that sized its buffers from the header alone
// would ask for up to 800 MB and fail the run.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "fuzz_support.h"
#include "io/frame_source.h"
#include "io/image_codec.h"

namespace {

void put_be32(uint8_t* p, uint32_t v) {
  for (int k = 0; k < 4; ++k) p[k] = uint8_t(v >> (24 - 8 * k));
}
void put_le32(uint8_t* p, uint32_t v) {
  for (int k = 0; k < 4; ++k) p[k] = uint8_t(v >> (8 * k));
}

// Writes W x H into the header of the file in B (its format FMT); false when B is not a file of
// that format (its magic bytes, the ones io::sniff_image_format reads) or has no such header. A
// file of another format would be decoded by its own header and differ from the claim without
// any decoder being wrong.
bool claim(int fmt, uint32_t w, uint32_t h, std::vector<uint8_t>* b) {
  std::vector<uint8_t>& d = *b;
  static const mtc::io::ImageFormat kImage[3] = {mtc::io::ImageFormat::Png, mtc::io::ImageFormat::Jpeg,
                                                 mtc::io::ImageFormat::Bmp};
  if (fmt < 3 && mtc::io::sniff_image_format(d.data(), d.size()) != kImage[fmt]) return false;
  switch (fmt) {
    case 0:  // PNG: IHDR right after the signature
      if (d.size() < 24 || std::memcmp(&d[12], "IHDR", 4) != 0) return false;
      put_be32(&d[16], w);
      put_be32(&d[20], h);
      return true;
    case 1:  // JPEG: the first SOF0..SOF2 segment's height and width (big-endian u16), found by
             // walking the marker segments from SOI up to the first scan the way stb_image does:
             // a byte other than 0xFF between segments is skipped, and so are 0xFF fill bytes
             // before a marker code
      for (size_t i = 2; i + 9 < d.size();) {
        if (d[i] != 0xFF) {
          ++i;
          continue;
        }
        if (d[i + 1] == 0xFF) {
          ++i;
          continue;
        }
        const uint8_t m = d[i + 1];
        if (m == 0xDA || m == 0xD9) return false;
        if (m >= 0xC0 && m <= 0xC2) {
          d[i + 5] = uint8_t(h >> 8), d[i + 6] = uint8_t(h), d[i + 7] = uint8_t(w >> 8), d[i + 8] = uint8_t(w);
          return true;
        }
        i += 2 + (size_t(d[i + 2]) << 8 | d[i + 3]);
      }
      return false;
    case 2:  // BMP: BITMAPINFOHEADER width, height (signed: keep the file's row order)
      if (d.size() < 26 || d[14] < 40) return false;
      {
        const bool top_down = (d[25] & 0x80) != 0;
        put_le32(&d[18], w);
        put_le32(&d[22], top_down ? uint32_t(-int64_t(h)) : h);
      }
      return true;
    default: {  // Y4M: the stream header line's W and H tags, rewritten
      const size_t nl = std::string(d.begin(), d.end()).find('\n');
      if (nl == std::string::npos || d.size() < 10 || std::memcmp(d.data(), "YUV4MPEG2", 9) != 0) return false;
      std::string head(d.begin(), d.begin() + long(nl)), out = "YUV4MPEG2";
      for (size_t a = 9; a < head.size();) {
        size_t e = head.find(' ', a + 1);
        if (e == std::string::npos) e = head.size();
        const std::string tok = head.substr(a, e - a);  // " Xvalue"
        if (tok.size() > 1 && tok[1] == 'W') out += " W" + std::to_string(w);
        else if (tok.size() > 1 && tok[1] == 'H') out += " H" + std::to_string(h);
        else out += tok;
        a = e;
      }
      std::vector<uint8_t> r(out.begin(), out.end());
      r.insert(r.end(), d.begin() + long(nl), d.end());
      d.swap(r);
      return true;
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 6) return 0;
  const int fmt = data[0] % 4;
  uint32_t w = 1 + (uint32_t(data[1]) | uint32_t(data[2]) << 8) % 16384;
  uint32_t h = 1 + (uint32_t(data[3]) | uint32_t(data[4]) << 8) % 16384;
  if (uint64_t(w) * h > mtc::kMaxImagePixels) h = uint32_t(mtc::kMaxImagePixels / w);
  std::vector<uint8_t> file(data + 5, data + size);
  if (!claim(fmt, w, h, &file)) return 0;
  if (fmt < 3) {
    mtc::io::ImageDecoder dec;  // the real caps: no set_max_pixels
    mtc::ImageU8 img;
    const mtc::Status s = dec.decode(file.data(), file.size(), "fuzz", &img);
    if (s.ok() && (uint32_t(img.width()) != w || uint32_t(img.height()) != h)) __builtin_trap();
    return 0;
  }
  std::FILE* f = fmemopen(file.data(), file.size(), "rb");
  if (!f) return 0;
  std::unique_ptr<mtc::io::FrameSource> src;
  if (!mtc::io::open_y4m(f, true, "fuzz.y4m", {}, &src).ok()) return 0;
  mtc_fuzz::drain_frames(src.get());
  return 0;
}
