// fuzz/fuzz_net.cpp — libFuzzer target: the .mtcnet loader nn::Net::load_memory (container, graph
// text in the metadata, per-op shape/weight validation, weight packing, the arena plan), then one
// forward() on a zero input when the planned arena is at most 1 MiB (small graphs the fuzzer
// makes; the real seed's 4 MiB arena would make every run 0.3 s under ASan). Seeds in fuzz/corpus/net/ (real
// nets converted by weights_tool from the pinned TFJS models, fuzz/make_corpus.sh).
// The container checksum is recomputed over the mutated bytes before loading, so mutations reach
// the graph parser and the loader instead of stopping at "checksum mismatch" (the container
// target covers the checksum itself).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>

#include "core/crc32.h"
#include "nn/net.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const size_t cap = (size + 63) / 64 * 64;
  uint8_t* buf = static_cast<uint8_t*>(std::aligned_alloc(64, cap ? cap : 64));
  if (!buf) return 0;
  if (size) std::memcpy(buf, data, size);
  if (size >= 64) {
    const uint32_t crc = mtc::crc32(buf + 64, size - 64);
    std::memcpy(buf + 56, &crc, 4);  // little-endian host
  }
  {
    mtc::nn::Net net;
    const mtc::Status s = mtc::nn::Net::load_memory(buf, size, "fuzz.mtcnet", nullptr, &net);
    if (s.ok() && net.arena_bytes() <= (1u << 20)) {
      for (int i = 0; i < net.input_count(); ++i) {
        size_t n = 1;
        for (int d : net.input_shape(i)) n *= size_t(d);
        std::memset(net.input_data(i), 0, n * sizeof(float));
      }
      (void)net.forward();
      volatile float sink = 0;
      for (int i = 0; i < net.output_count(); ++i)
        if (net.output_size(i)) sink = sink + net.output_data(i)[net.output_size(i) - 1];
    }
  }
  std::free(buf);
  return 0;
}
