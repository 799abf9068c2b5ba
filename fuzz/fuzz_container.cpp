// fuzz/fuzz_container.cpp — libFuzzer target: core/container.h Container::open_memory (header,
// tensor table, metadata, bounds, checksum). Every tensor a successful open hands out is read
// end to end, so an out-of-bounds view is caught by ASan. Seeds in fuzz/corpus/container/.
// Note: the checksum makes random mutations fail early; the corpus holds files whose checksum
// is right, and the fuzzer's CMP tracing finds its way through the rest.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>

#include "core/container.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // open_memory wants 64-byte aligned bytes; give it an exact-size aligned copy so reads past
  // the end hit ASan's redzone.
  const size_t cap = (size + 63) / 64 * 64;
  uint8_t* buf = static_cast<uint8_t*>(std::aligned_alloc(64, cap ? cap : 64));
  if (!buf) return 0;
  if (size) std::memcpy(buf, data, size);
  mtc::Container c;
  mtc::Status s = mtc::Container::open_memory(buf, size, "fuzz.mtcnet", &c);
  if (s.ok()) {
    volatile uint8_t sink = 0;
    for (const auto& t : c.tensors()) {
      if (t.byte_size && (t.data < buf || t.data + t.byte_size > buf + size)) __builtin_trap();
      for (uint64_t i = 0; i < t.byte_size; ++i) sink = sink ^ t.data[i];
      (void)t.element_count();
      const mtc::TensorView* v = nullptr;
      (void)c.get(t.name, t.dtype, t.shape, &v);
    }
    (void)c.metadata().size();
  }
  std::free(buf);
  return 0;
}
