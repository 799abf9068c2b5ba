// fuzz/fuzz_image.cpp — libFuzzer target: the still-image decode path (io/image_codec.h: magic
// sniffing, header probe and size caps, stb_image JPEG/PNG/BMP decode through the arena).
// Built and run by `make fuzz` (mk/fuzz.mk); seeds in fuzz/corpus/image/.
#include <cstddef>
#include <cstdint>

#include "io/image_codec.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  mtc::io::ImageDecoder dec;
  dec.set_max_pixels(512u * 512u);  // keeps each run fast; the cap logic is the same code
  mtc::io::ImageInfo info;
  mtc::Status s = dec.probe(data, size, "fuzz", &info);
  mtc::ImageU8 img;
  mtc::Status d = dec.decode(data, size, "fuzz", &img);
  if (d.ok() && (img.width() != info.width || img.height() != info.height || img.channels() != 3)) __builtin_trap();
  if (d.ok() && !s.ok()) __builtin_trap();  // decode must not accept what probe refused
  // Decoding twice with the re-planned arena must give the same pixels.
  if (d.ok()) {
    mtc::ImageU8 again;
    if (!dec.decode(data, size, "fuzz", &again).ok()) __builtin_trap();
    for (size_t i = 0; i < img.size(); ++i)
      if (img.data()[i] != again.data()[i]) __builtin_trap();
  }
  return 0;
}
