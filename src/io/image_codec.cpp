// io/image_codec.cpp — see image_codec.h.
#include "io/image_codec.h"

#include <climits>
#include <cstring>

#include "core/checked.h"
#include "io/file.h"

// Declarations only; the implementation is compiled in io/stb_impl.cpp.
#define STBI_NO_STDIO
#include <stb_image.h>
#define STBI_WRITE_NO_STDIO
#include <stb_image_write.h>

namespace mtc {
namespace io {

ImageFormat sniff_image_format(const uint8_t* d, size_t n) {
  if (n >= 3 && d[0] == 0xFF && d[1] == 0xD8 && d[2] == 0xFF) return ImageFormat::Jpeg;
  static const uint8_t kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  if (n >= 8 && std::memcmp(d, kPng, 8) == 0) return ImageFormat::Png;
  if (n >= 2 && d[0] == 'B' && d[1] == 'M') return ImageFormat::Bmp;
  return ImageFormat::Unknown;
}

const char* image_format_name(ImageFormat f) {
  switch (f) {
    case ImageFormat::Jpeg: return "JPEG";
    case ImageFormat::Png: return "PNG";
    case ImageFormat::Bmp: return "BMP";
    default: return "unknown";
  }
}

void ImageDecoder::reserve(int w, int h, size_t encoded_bytes) {
  // Planning estimate (stb_image 2.27): baseline JPEG keeps one plane per component plus line
  // buffers and the RGB output (~6 bytes/px for 4:2:0); PNG holds the compressed stream, the
  // inflated rows (3-4 bytes/px, grown in place) and the output. decode() re-plans from what a
  // frame really used when this was short. The plan comes from a header, so it is also bounded
  // by the data: at most 64 bytes per encoded byte + 1 MiB (it binds only for files holding more
  // than 8 px per byte). A small file claiming a large image (say a BMP of a compression stb
  // refuses only once it decodes) then reserves no more than its size justifies; a very
  // compressible real frame takes the heap once and the arena is re-planned to what it used.
  uint64_t px = 0, bytes = 0, by_data = 0;
  if (w <= 0 || h <= 0 || !checked_mul(uint64_t(w), uint64_t(h), &px)) return;
  if (!checked_mul(px, 8, &bytes) || !checked_add(bytes, encoded_bytes, &bytes) ||
      !checked_add(bytes, 256u << 10, &bytes))
    return;
  if (checked_mul(uint64_t(encoded_bytes), 64, &by_data) && checked_add(by_data, 1u << 20, &by_data) &&
      bytes > by_data)
    bytes = by_data;
  if (bytes > kMaxDecodeArena) bytes = kMaxDecodeArena;
  arena_.reserve(size_t(bytes));
}

namespace {

// Walks a JPEG's marker segments (also those between scans, skipping entropy-coded data) and
// refuses a first scan with no Huffman table defined (stb would decode garbage), and Huffman
// tables stb_image 2.27 (Debian libstb 0.0~git20220908) would overflow: its
// stbi__build_huffman writes one byte per code into a 257-byte array without checking that the
// 16 code counts sum to at most 256 (found by fuzz/fuzz_image.cpp; regression input
// fixtures/io/fuzz_jpeg_dht_overflow.jpg). Truncated or odd structure is left to stb to judge.
Status check_jpeg_tables(const uint8_t* d, size_t n, const std::string& label) {
  size_t p = 2;  // after SOI
  bool have_dht = false;
  while (p + 1 < n) {
    if (d[p] != 0xFF) {  // stb skips bytes until it finds a marker; so do we
      ++p;
      continue;
    }
    while (p < n && d[p] == 0xFF) ++p;  // fill bytes
    if (p >= n) return Status::Ok();
    const uint8_t m = d[p++];
    if (m == 0x00 || m == 0xD9 || (m >= 0xD0 && m <= 0xD7) || m == 0x01) continue;  // no segment
    if (p + 2 > n) return Status::Ok();
    const size_t len = size_t(d[p]) << 8 | d[p + 1];
    const size_t seg = p + 2;
    if (m == 0xDA && !have_dht)  // stb would decode with all-zero tables and return garbage
      return Status::Errorf("%s: JPEG has no Huffman tables before its first scan (AVI1-style MJPEG from some "
                            "cameras, not supported: transcode with ffmpeg -c:v mjpeg)", label.c_str());
    if (m == 0xC4) {
      have_dht = true;
      // As stb reads it: tables while the segment's byte budget L is positive, each table's 17
      // header bytes and codes taken from the stream even past the segment (bytes past the end of
      // the input read as 0, as stb's get8 returns).
      long long L = (long long)len - 2;
      for (size_t q = seg; L > 0 && q < n;) {
        size_t codes = 0;
        for (size_t i = 1; i <= 16; ++i) codes += q + i < n ? d[q + i] : 0;
        if (codes > 256)
          return Status::Errorf("%s: corrupt JPEG (a Huffman table declares %zu codes, at most 256 exist)",
                                label.c_str(), codes);
        q += 17 + codes;
        L -= 17 + (long long)codes;
      }
    }
    if (len < 2) continue;
    p += len;
    if (m == 0xDA) {  // entropy-coded data up to the next real marker
      while (p + 1 < n && !(d[p] == 0xFF && d[p + 1] != 0x00 && !(d[p + 1] >= 0xD0 && d[p + 1] <= 0xD7))) ++p;
    }
  }
  return Status::Ok();
}

// Walks a PNG's chunks and refuses one whose length runs past the end of the input: stb_image
// grows its IDAT buffer to a chunk's claimed length before reading it, so a 100-byte file
// claiming a 2 GiB chunk would make it allocate 2 GiB (found by fuzz/fuzz_image.cpp as a slow
// unit under ASan; regression input fixtures/io/fuzz_png_chunk_claims_8mb.png).
Status check_png_chunks(const uint8_t* d, size_t n, const std::string& label, uint64_t* idat_bytes) {
  *idat_bytes = 0;
  size_t p = 8;
  bool idat_data = false;
  while (p + 8 <= n) {
    const uint32_t len = uint32_t(d[p]) << 24 | uint32_t(d[p + 1]) << 16 | uint32_t(d[p + 2]) << 8 | d[p + 3];
    char type[5] = {0, 0, 0, 0, 0};
    for (int i = 0; i < 4; ++i) type[i] = (d[p + 4 + size_t(i)] >= 32 && d[p + 4 + size_t(i)] < 127) ? char(d[p + 4 + size_t(i)]) : '?';
    if (uint64_t(len) + 12 > uint64_t(n - p))
      return Status::Errorf("%s: corrupt or truncated PNG (chunk '%s' at byte %zu claims %u bytes, the file has %zu left)",
                            label.c_str(), type, p, len, n - p - 8);
    if (std::memcmp(type, "IEND", 4) == 0) break;
    // An empty IDAT before any image data makes stb_image memcpy 0 bytes into its still-null
    // buffer (undefined behaviour; found by fuzz/fuzz_image.cpp under UBSan, regression input
    // fixtures/io/fuzz_png_empty_idat.png). No encoder writes one; refuse it.
    if (std::memcmp(type, "IDAT", 4) == 0) {
      if (len == 0 && !idat_data)
        return Status::Errorf("%s: corrupt PNG (empty IDAT chunk at byte %zu before any image data)", label.c_str(), p);
      if (len > 0) idat_data = true;
      *idat_bytes += len;
    }
    p += 12 + size_t(len);
  }
  return Status::Ok();
}

// A palettised BMP (1, 4 or 8 bits per pixel) whose pixel indices point past the palette the
// file holds: stb_image reads only the entries present and then looks the rest up in an
// uninitialised stack table, so the same file decodes to different pixels from run to run
// (found by fuzz/fuzz_image.cpp; regression input fixtures/io/fuzz_bmp_index_past_palette.bmp).
// The palette size is computed as stb computes it (from the pixel-data offset); W x H are the
// header's, already capped.
Status check_bmp_palette(const uint8_t* d, size_t n, int w, int h, const std::string& label) {
  if (n < 30) return Status::Ok();  // stb refuses it itself
  auto u16 = [&](size_t o) { return uint32_t(d[o]) | uint32_t(d[o + 1]) << 8; };
  auto u32 = [&](size_t o) { return u16(o) | u16(o + 2) << 16; };
  const int64_t offset = u32(10), hsz = u32(14);
  const uint32_t bpp = hsz == 12 ? u16(24) : u16(28);
  if (bpp != 1 && bpp != 4 && bpp != 8) return Status::Ok();
  const int64_t psize = hsz == 12 ? (offset - 14 - 24) / 3 : (offset - 14 - hsz) / 4;
  if (psize < 1)
    return Status::Errorf("%s: corrupt BMP (%u bits per pixel but no palette before the pixel data at byte %lld)",
                          label.c_str(), bpp, (long long)offset);
  if (psize >= (int64_t(1) << bpp)) return Status::Ok();
  const size_t row_bytes = (size_t(w) * bpp + 7) / 8, stride = (row_bytes + 3) & ~size_t(3);
  for (int y = 0; y < h; ++y) {
    const size_t row = size_t(offset) + size_t(y) * stride;
    for (int x = 0; x < w; ++x) {
      const size_t bit = size_t(x) * bpp, at = row + bit / 8;
      if (at >= n) return Status::Ok();  // stb reads 0 past the end: a valid index
      const uint32_t index = (d[at] >> (8 - bpp - bit % 8)) & ((1u << bpp) - 1);
      if (index >= uint64_t(psize))
        return Status::Errorf("%s: corrupt BMP (pixel %d,%d uses palette entry %u of %lld)", label.c_str(), x, y,
                              index, (long long)psize);
    }
  }
  return Status::Ok();
}

// Pixel data the header promises against the bytes the file holds, so a small file claiming a
// large image is refused before the decoder sizes its buffers from the header (stb allocates the
// whole output, and for PNG the whole inflated stream, up front, then fills what is missing with
// zeros). The bounds only refuse files that cannot be whole:
//   PNG  zlib's deflate codes at most 1032 bytes per compressed byte (258-byte matches in about
//        2 bits), so the IDAT chunks must hold at least raw / 1032 bytes, raw = the filtered rows
//        (1 filter byte + row bytes per row; an interlaced image has more, never fewer);
//   JPEG every 8x8 block of every component costs at least one bit of entropy-coded data (its DC
//        code), and the chroma planes of 4:2:0 cover the image with (W/16) x (H/16) blocks, so the
//        file needs at least that many bits;
//   BMP  a BMP that is not RLE (stb reads every other compression value as plain rows) stores
//        |H| rows of ((W bpp + 31) / 32) * 4 bytes from its pixel-data offset: a shorter file is
//        truncated (stb would fill zeros).
Status check_png_size(const uint8_t* d, size_t n, int w, int h, uint64_t idat_bytes, const std::string& label) {
  if (n < 29 || std::memcmp(d + 12, "IHDR", 4) != 0) return Status::Ok();
  const int depth = d[24], type = d[25];
  const int samples = type == 0 ? 1 : type == 2 ? 3 : type == 3 ? 1 : type == 4 ? 2 : type == 6 ? 4 : 0;
  if (samples == 0 || depth < 1 || depth > 16) return Status::Ok();  // stb names the problem
  const uint64_t row = (uint64_t(w) * uint64_t(samples) * uint64_t(depth) + 7) / 8 + 1;
  const uint64_t raw = row * uint64_t(h);
  if (idat_bytes * 1032 + 1024 < raw)
    return Status::Errorf("%s: truncated PNG: %dx%d needs %llu bytes of filtered rows, its %llu bytes of compressed "
                          "data can hold at most %llu", label.c_str(), w, h, (unsigned long long)raw,
                          (unsigned long long)idat_bytes, (unsigned long long)(idat_bytes * 1032 + 1024));
  return Status::Ok();
}

Status check_jpeg_size(size_t n, int w, int h, const std::string& label) {
  const uint64_t blocks = ((uint64_t(w) + 15) / 16) * ((uint64_t(h) + 15) / 16);
  if (uint64_t(n) * 8 < blocks)
    return Status::Errorf("%s: truncated JPEG: %dx%d has at least %llu 8x8 blocks of at least one bit each, the "
                          "file has %zu bytes", label.c_str(), w, h, (unsigned long long)blocks, n);
  return Status::Ok();
}

Status check_bmp_size(const uint8_t* d, size_t n, int w, int h, const std::string& label) {
  auto u16 = [&](size_t o) { return o + 1 < n ? uint32_t(d[o]) | uint32_t(d[o + 1]) << 8 : 0u; };
  auto u32 = [&](size_t o) { return u16(o) | u16(o + 2) << 16; };
  const uint64_t offset = u32(10), hsz = u32(14);
  if (n < 18 || n < 14 + hsz)  // stb reads missing header bytes as 0 and sizes its output first
    return Status::Errorf("%s: truncated BMP: its header is %llu bytes, the file has %zu", label.c_str(),
                          (unsigned long long)(14 + hsz), n);
  const uint32_t bpp = hsz == 12 ? u16(24) : u16(28);
  const uint32_t compress = hsz == 12 || n < 34 ? 0 : u32(30);
  if (compress == 1 || compress == 2) return Status::Ok();  // RLE: stb refuses it ("BMP RLE")
  // any other value is read by stb as uncompressed rows (BI_RGB, BI_BITFIELDS and the rest)
  // stb sizes its output before it refuses a bit depth it does not read: refuse those first
  if (bpp != 1 && bpp != 4 && bpp != 8 && bpp != 16 && bpp != 24 && bpp != 32)
    return Status::Errorf("%s: corrupt or unsupported BMP (%u bits per pixel; 1, 4, 8, 16, 24 or 32 are read)",
                          label.c_str(), bpp);
  const uint64_t stride = ((uint64_t(w) * bpp + 31) / 32) * 4, need = offset + stride * uint64_t(h);
  if (need > n)
    return Status::Errorf("%s: truncated BMP: %dx%d at %u bits per pixel needs %llu bytes (pixel data from byte "
                          "%llu), the file has %zu", label.c_str(), w, h, bpp, (unsigned long long)need,
                          (unsigned long long)offset, n);
  return Status::Ok();
}

}  // namespace

Status ImageDecoder::probe(const uint8_t* data, size_t n, const std::string& label, ImageInfo* info) {
  *info = ImageInfo();
  if (n == 0) return Status::Error(label + ": empty file, not an image");
  if (n > kMaxEncodedBytes)
    return Status::Errorf("%s: %zu bytes, over the limit of %llu bytes for one encoded image", label.c_str(), n,
                          (unsigned long long)kMaxEncodedBytes);
  if (n > 0x7fffffffu) return Status::Error(label + ": too large for the decoder");
  const ImageFormat fmt = sniff_image_format(data, n);
  if (fmt == ImageFormat::Unknown)
    return Status::Error(label + ": not a JPEG, PNG or BMP file (unrecognised magic bytes)");
  if (fmt == ImageFormat::Jpeg) MTC_TRY(check_jpeg_tables(data, n, label));
  uint64_t idat_bytes = 0;
  if (fmt == ImageFormat::Png) MTC_TRY(check_png_chunks(data, n, label, &idat_bytes));
  if (fmt == ImageFormat::Png && n >= 24 && std::memcmp(data + 12, "IHDR", 4) == 0) {
    // stb refuses PNGs over 2^30 bytes with a vague message; name the size and mtc's cap first.
    const uint32_t pw = uint32_t(data[16]) << 24 | uint32_t(data[17]) << 16 | uint32_t(data[18]) << 8 | data[19];
    const uint32_t ph = uint32_t(data[20]) << 24 | uint32_t(data[21]) << 16 | uint32_t(data[22]) << 8 | data[23];
    MTC_TRY(check_image_size(label.c_str(), (long long)pw, (long long)ph));
  }
  int w = 0, h = 0, c = 0;
  int ok;
  {
    StbArenaScope scope(&arena_);
    ok = stbi_info_from_memory(data, int(n), &w, &h, &c);
  }
  if (!ok) {
    const char* why = stbi_failure_reason();
    const size_t oom = detail::stb_take_failed_alloc();
    if (oom > 0)
      return Status::Errorf("%s: out of memory reading the %s header (%zu bytes could not be had)", label.c_str(),
                            image_format_name(fmt), oom);
    return Status::Errorf("%s: cannot read the %s header (%s)", label.c_str(), image_format_name(fmt),
                          why && *why ? why : "corrupt");
  }
  // A BMP whose height is negative stores its rows top-down; stb's header read reports the signed
  // height and its decoder flips accordingly.
  if (fmt == ImageFormat::Bmp && h < 0 && h != INT_MIN) h = -h;
  MTC_TRY(check_image_size(label.c_str(), w, h));
  if (fmt == ImageFormat::Png) MTC_TRY(check_png_size(data, n, w, h, idat_bytes, label));
  if (fmt == ImageFormat::Jpeg) MTC_TRY(check_jpeg_size(n, w, h, label));
  if (fmt == ImageFormat::Bmp) MTC_TRY(check_bmp_size(data, n, w, h, label));
  if (fmt == ImageFormat::Bmp) MTC_TRY(check_bmp_palette(data, n, w, h, label));
  if (max_pixels_ > 0 && uint64_t(w) * uint64_t(h) > max_pixels_)
    return Status::Errorf("%s: image is %dx%d, over this decoder's limit of %llu pixels", label.c_str(), w, h,
                          (unsigned long long)max_pixels_);
  info->width = w;
  info->height = h;
  info->channels = c;
  info->format = fmt;
  return Status::Ok();
}

Status ImageDecoder::decode(const uint8_t* data, size_t n, const std::string& label, ImageU8* out) {
  ImageInfo info;
  MTC_TRY(probe(data, n, label, &info));
  if (arena_.capacity() == 0) reserve(info.width, info.height, n);
  int w = 0, h = 0, c = 0;
  Status st;
  {
    StbArenaScope scope(&arena_);
    (void)detail::stb_take_failed_alloc();
    uint8_t* px = stbi_load_from_memory(data, int(n), &w, &h, &c, 3);
    const size_t oom = detail::stb_take_failed_alloc();
    if (!px && oom > 0) {
      st = Status::Errorf("%s: out of memory decoding the %dx%d %s image (a request of %zu bytes could not be had)",
                          label.c_str(), info.width, info.height, image_format_name(info.format), oom);
    } else if (!px) {
      const char* why = stbi_failure_reason();
      st = Status::Errorf("%s: corrupt or unsupported %s data (%s)", label.c_str(), image_format_name(info.format),
                          why && *why ? why : "the decoder gave no reason");
    } else if (w != info.width || h != info.height) {
      st = Status::Errorf("%s: decoded size %dx%d differs from its header %dx%d", label.c_str(), w, h, info.width,
                          info.height);
    } else {
      out->reset(w, h, 3);
      std::memcpy(out->data(), px, size_t(w) * size_t(h) * 3);
    }
    if (px) stbi_image_free(px);
  }
  // Re-plan once: the next frame of this size then fits without the heap.
  const size_t demand = arena_.last_demand();
  if (st.ok() && demand > arena_.capacity() && demand <= kMaxDecodeArena) arena_.reserve(demand);
  return st;
}

Status read_image(const std::string& path, ImageU8* out) {
  std::vector<uint8_t> bytes;
  MTC_TRY(read_file(path, kMaxEncodedBytes, &bytes));
  ImageDecoder dec;
  return dec.decode(bytes.data(), bytes.size(), path, out);
}

namespace {

struct FuncSink {
  OutFile* file = nullptr;
  std::vector<uint8_t>* buf = nullptr;
  Status status;
};

void sink_write(void* ctx, void* data, int size) {
  FuncSink* s = static_cast<FuncSink*>(ctx);
  if (!s->status.ok() || size <= 0) return;
  if (s->file) {
    s->status = s->file->write(data, size_t(size));
  } else {
    const uint8_t* p = static_cast<const uint8_t*>(data);
    s->buf->insert(s->buf->end(), p, p + size);
  }
}

Status check_writable(const char* label, const ImageU8& img) {
  if (img.empty()) return Status::Errorf("%s: cannot write an empty image", label);
  if (img.channels() != 1 && img.channels() != 3 && img.channels() != 4)
    return Status::Errorf("%s: cannot write an image with %d channels (1, 3 or 4)", label, img.channels());
  return check_image_size(label, img.width(), img.height());
}

}  // namespace

Status write_png(const std::string& path, const ImageU8& img) {
  OutFile f;
  return write_png(path, img, &f);
}

Status write_png(const std::string& path, const ImageU8& img, OutFile* file) {
  MTC_TRY(check_writable(path.c_str(), img));
  OutFile& f = *file;
  MTC_TRY(f.open_atomic(path));
  FuncSink sink;
  sink.file = &f;
  const int ok = stbi_write_png_to_func(sink_write, &sink, img.width(), img.height(), img.channels(), img.data(),
                                        int(img.stride()));
  MTC_TRY(sink.status);
  if (!ok) return Status::Error(path + ": PNG encoder failed (out of memory?)");
  return f.commit();
}

Status encode_jpeg(const ImageU8& img, int quality, std::vector<uint8_t>* out) {
  MTC_TRY(check_writable("JPEG encoder input", img));
  if (img.channels() == 4) return Status::Error("JPEG encoder input: RGBA is not supported (drop alpha first)");
  if (quality < 1 || quality > 100) return Status::Errorf("JPEG quality %d is outside 1..100", quality);
  out->clear();
  FuncSink sink;
  sink.buf = out;
  const int ok = stbi_write_jpg_to_func(sink_write, &sink, img.width(), img.height(), img.channels(), img.data(),
                                        quality);
  if (!ok) return Status::Error("JPEG encoder failed");
  return Status::Ok();
}

Status write_jpeg(const std::string& path, const ImageU8& img, int quality) {
  std::vector<uint8_t> bytes;
  MTC_TRY(encode_jpeg(img, quality, &bytes).prepend(path));
  return write_file_atomic(path, bytes.data(), bytes.size());
}

}  // namespace io
}  // namespace mtc
