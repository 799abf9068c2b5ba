// fuzz/fuzz_y4m.cpp — libFuzzer target: the Y4M reader (io/y4m.cpp) over an in-memory stream.
// Seeds in fuzz/corpus/y4m/ (ffmpeg -f yuv4mpegpipe output), dictionary fuzz/y4m.dict.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <memory>

#include "fuzz_support.h"
#include "io/frame_source.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  std::FILE* f = fmemopen(const_cast<uint8_t*>(data), size, "rb");
  if (!f) return 0;
  mtc::io::FrameSourceOptions opt;
  opt.max_pixels = 1u << 20;
  std::unique_ptr<mtc::io::FrameSource> src;
  if (!mtc::io::open_y4m(f, true, "fuzz.y4m", opt, &src).ok()) return 0;  // F closed by open_y4m
  mtc_fuzz::drain_frames(src.get());
  return 0;
}
