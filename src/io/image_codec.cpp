// io/image_codec.cpp — see image_codec.h.
#include "io/image_codec.h"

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
  // Planning (stb_image 2.27): baseline JPEG keeps one plane per component plus line buffers and
  // the output (~7 bytes/px), progressive JPEG adds 2 bytes/coefficient per component
  // (+6 bytes/px); PNG holds the compressed stream, the inflated rows (4 bytes/px + 1 per row,
  // grown by doubling in place) and the converted output. 16 bytes/px covers all of them.
  uint64_t px = 0, bytes = 0;
  if (w <= 0 || h <= 0 || !checked_mul(uint64_t(w), uint64_t(h), &px)) return;
  if (!checked_mul(px, 16, &bytes) || !checked_add(bytes, encoded_bytes, &bytes) ||
      !checked_add(bytes, 1u << 20, &bytes))
    return;
  if (bytes > (2ull << 30)) return;  // the caller's size caps should have stopped this already
  arena_.reserve(size_t(bytes));
}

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
    return Status::Errorf("%s: cannot read the %s header (%s)", label.c_str(), image_format_name(fmt),
                          why ? why : "corrupt");
  }
  MTC_TRY(check_image_size(label.c_str(), w, h));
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
  StbArenaScope scope(&arena_);
  uint8_t* px = stbi_load_from_memory(data, int(n), &w, &h, &c, 3);
  if (!px) {
    const char* why = stbi_failure_reason();
    return Status::Errorf("%s: corrupt or unsupported %s data (%s)", label.c_str(), image_format_name(info.format),
                          why ? why : "decode failed");
  }
  if (w != info.width || h != info.height) {
    stbi_image_free(px);
    return Status::Errorf("%s: decoded size %dx%d differs from its header %dx%d", label.c_str(), w, h, info.width,
                          info.height);
  }
  out->reset(w, h, 3);
  std::memcpy(out->data(), px, size_t(w) * size_t(h) * 3);
  stbi_image_free(px);
  return Status::Ok();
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
  MTC_TRY(check_writable(path.c_str(), img));
  OutFile f;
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
