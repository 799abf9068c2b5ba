// io/image_codec.h — still images in and out: JPEG, PNG, BMP decode (stb_image), PNG and JPEG
// encode (stb_image_write).
//
// Frame: decoded images are RGB8, interleaved, rows top to bottom (core/image.h frame: x right,
// y down). Grey, grey+alpha and RGBA inputs are converted to RGB (alpha is dropped, not
// composited). 16-bit PNGs are reduced to 8 bits by stb.
//
// Limits (README "Limits"): the header is read first (stbi_info) and its size checked with
// core/image.h check_image_size, so a 20000x20000 PNG is refused before any pixel buffer
// exists; encoded inputs over kMaxEncodedBytes are refused before reading. Formats other than
// JPEG/PNG/BMP (by magic bytes) are refused by name.
//
// Heap: ImageDecoder routes stb's allocations into its own arena (io/stb_arena.h) sized by
// reserve() at start-up (8 bytes/px estimate, at most kMaxDecodeArena); when a decode needed
// more, the arena is re-planned once to what that decode used, so a stream of same-sized frames
// stops touching the heap after its first frame; heap_fallbacks() counts requests that did not
// fit. PNG encoding allocates inside stb (its
// zlib); JPEG encoding into a reserved buffer does not.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "core/image.h"
#include "core/status.h"
#include "io/file.h"
#include "io/stb_arena.h"

namespace mtc {
namespace io {

constexpr uint64_t kMaxEncodedBytes = 256ull << 20;  // one encoded still or video frame
constexpr uint64_t kMaxDecodeArena = 128ull << 20;   // stb scratch kept between frames

enum class ImageFormat { Unknown, Jpeg, Png, Bmp };
ImageFormat sniff_image_format(const uint8_t* data, size_t n);
const char* image_format_name(ImageFormat f);

struct ImageInfo {
  int width = 0, height = 0;
  int channels = 0;  // as stored (1..4)
  ImageFormat format = ImageFormat::Unknown;
};

class ImageDecoder {
 public:
  // Plans the scratch arena for frames up to W x H (and encoded size ENCODED_BYTES).
  void reserve(int w, int h, size_t encoded_bytes);
  // A tighter pixel cap than core/image.h's (embedders, fuzzing); 0 = the core cap.
  void set_max_pixels(uint64_t px) { max_pixels_ = px; }
  // Reads the header only: format, size (checked against the caps), channels. LABEL names the
  // file/frame in messages.
  Status probe(const uint8_t* data, size_t n, const std::string& label, ImageInfo* info);
  // Decodes to RGB8 into *out (reset to w x h x 3). The size is checked before decoding.
  Status decode(const uint8_t* data, size_t n, const std::string& label, ImageU8* out);
  uint64_t heap_fallbacks() const { return arena_.heap_fallbacks(); }
  size_t arena_capacity() const { return arena_.capacity(); }

 private:
  StbArena arena_;
  uint64_t max_pixels_ = 0;
};

// Reads and decodes the file at PATH (capped at kMaxEncodedBytes).
Status read_image(const std::string& path, ImageU8* out);

// Writes IMG (1, 3 or 4 channels) as PNG to PATH (atomically: PATH.tmp then rename).
Status write_png(const std::string& path, const ImageU8& img);
// The same through a caller-kept, closed OutFile (its path strings keep their capacity, so a writer
// of one PNG per frame allocates nothing once warm; see capture/outputs.cpp).
Status write_png(const std::string& path, const ImageU8& img, OutFile* file);
// Writes IMG as baseline JPEG (quality 1..100) to PATH, atomically.
Status write_jpeg(const std::string& path, const ImageU8& img, int quality);
// Encodes IMG as baseline JPEG, replacing the contents of *out (capacity reused: reserve it).
Status encode_jpeg(const ImageU8& img, int quality, std::vector<uint8_t>* out);

}  // namespace io
}  // namespace mtc
