// fuzz/fuzz_avi.cpp — libFuzzer target: the MJPEG AVI reader (io/avi_reader.cpp: RIFF walk,
// hdrl parsing, movi/AVIX chunks, frame decode) over an in-memory file.
// Seeds in fuzz/corpus/avi/ (ffmpeg -c:v mjpeg and io::AviWriter output), dictionary fuzz/avi.dict.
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
  if (!mtc::io::open_avi(f, true, "fuzz.avi", opt, &src).ok()) return 0;
  mtc_fuzz::drain_frames(src.get());
  return 0;
}
