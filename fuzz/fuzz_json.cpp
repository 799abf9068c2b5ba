// fuzz/fuzz_json.cpp — libFuzzer target: core/json.h Json::parse (the reader of TFJS model.json
// and of params.jsonl lines in the tests) under small limits, then a walk of the whole tree
// (as_int64 on every number, find on every object). Seeds in fuzz/corpus/json/: a real TFJS
// model.json (antispoof) and real params.jsonl lines written by mtc capture.
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/json.h"

namespace {
size_t walk(const mtc::Json& j, int depth) {
  size_t n = 1;
  int64_t v;
  if (j.is_number() || j.is_string()) (void)j.as_int64(&v);
  for (size_t i = 0; i < j.size(); ++i) n += walk(j[i], depth + 1);
  for (const auto& m : j.members()) {
    if (j.find(m.first) == nullptr) __builtin_trap();  // every member is findable
    n += walk(m.second, depth + 1);
  }
  return n;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  mtc::JsonLimits lim;
  lim.max_bytes = 1 << 20;
  lim.max_depth = 32;
  lim.max_string = 64 << 10;
  lim.max_values = 1 << 16;
  mtc::Json j;
  const std::string text(reinterpret_cast<const char*>(data), size);
  if (mtc::Json::parse(text, "fuzz.json", &j, lim).ok()) {
    const size_t n = walk(j, 0);
    if (n > lim.max_values) __builtin_trap();  // the value cap held
  }
  return 0;
}
