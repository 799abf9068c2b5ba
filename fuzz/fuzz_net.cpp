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

#include "fuzz_support.h"
#include "nn/net.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  mtc_fuzz::AlignedInput in(data, size);
  if (!in.ok()) return 0;
  in.fix_container_crc();
  uint8_t* buf = in.data();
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
  return 0;
}
