// Tests of src/core: container format (round trip and every refusal), CRC-32, fp16, checked
// arithmetic, thread pool determinism.
#include <doctest/doctest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <thread>
#include <vector>

#include "core/checked.h"
#include "core/container.h"
#include "core/crc32.h"
#include "core/fp16.h"
#include "core/prng.h"
#include "core/small_sort.h"
#include "core/thread_pool.h"
#include "support.h"

using namespace mtc;

namespace {

std::vector<uint8_t> sample_container() {
  ContainerWriter w("NET");
  const float a[6] = {1, 2, 3, 4, 5, 6};
  const int32_t b[3] = {7, 8, 9};
  REQUIRE(w.add("a", DType::F32, {2, 3}, a, sizeof a).ok());
  REQUIRE(w.add("layer/b", DType::I32, {3}, b, sizeof b).ok());
  w.set_metadata("graph=test\n");
  return w.serialize();
}

// Re-stamps the checksum after a deliberate edit, so a test reaches the check behind it.
void restamp(std::vector<uint8_t>& f) {
  const uint32_t c = crc32(f.data() + 64, f.size() - 64);
  std::memcpy(f.data() + 56, &c, 4);
}

struct Aligned {
  explicit Aligned(const std::vector<uint8_t>& v) : bytes(v.size() + 64) {
    p = bytes.data() + (64 - reinterpret_cast<uintptr_t>(bytes.data()) % 64) % 64;
    if (!v.empty()) std::memcpy(p, v.data(), v.size());  // memcpy from an empty vector's nullptr is UB
    n = v.size();
  }
  std::vector<uint8_t> bytes;
  uint8_t* p;
  size_t n;
};

}  // namespace

TEST_SUITE("core") {

TEST_CASE("crc32 matches the standard check value") {
  CHECK(crc32("123456789", 9) == 0xCBF43926u);
  CHECK(crc32("", 0) == 0u);
  // Slicing-by-8 and the byte loop agree on unaligned tails.
  std::vector<uint8_t> v(1000);
  Prng r(1);
  for (auto& x : v) x = uint8_t(r.next_u64());
  uint32_t piecewise = 0;
  for (size_t i = 0; i < v.size(); i += 7) piecewise = crc32_update(piecewise, v.data() + i, std::min<size_t>(7, v.size() - i));
  CHECK(piecewise == crc32(v.data(), v.size()));
}

TEST_CASE("fp16 conversion is exact on every half value and rounds to nearest even") {
  int mismatches = 0;
  for (uint32_t h = 0; h < 65536; ++h) {
    const float f = half_to_float(uint16_t(h));
    if (std::isnan(f)) continue;
    if (float_to_half(f) != h) ++mismatches;
  }
  CHECK(mismatches == 0);
  CHECK(half_to_float(0x3C00) == 1.0f);
  CHECK(half_to_float(0xC000) == -2.0f);
  CHECK(half_to_float(0x0001) == doctest::Approx(5.960464477539063e-08).epsilon(1e-12));
  CHECK(half_to_float(0x7BFF) == 65504.0f);
  // 1 + 2^-11 is halfway between 1 and the next half (1 + 2^-10): ties to even -> 1.
  CHECK(float_to_half(1.0f + std::ldexp(1.0f, -11)) == 0x3C00);
  CHECK(float_to_half(1.0f + 3 * std::ldexp(1.0f, -11)) == 0x3C02);
  CHECK(float_to_half(1e6f) == 0x7C00);
  CHECK(std::isnan(half_to_float(float_to_half(NAN))));
}

TEST_CASE("checked arithmetic detects overflow") {
  uint64_t r = 0;
  CHECK(checked_mul(1ull << 32, 1ull << 31, &r));
  CHECK(r == 1ull << 63);
  CHECK_FALSE(checked_mul(1ull << 32, 1ull << 32, &r));
  CHECK_FALSE(checked_add(~0ull, 1, &r));
  CHECK(checked_align(65, 64, &r));
  CHECK(r == 128);
}

TEST_CASE("container round trip keeps names, shapes, data, metadata and alignment") {
  const std::vector<uint8_t> f = sample_container();
  Aligned a(f);
  Container c;
  REQUIRE(Container::open_memory(a.p, a.n, "t", &c).ok());
  CHECK(std::string(c.kind(), 3) == "NET");
  CHECK(c.metadata() == "graph=test\n");
  REQUIRE(c.tensors().size() == 2);
  const TensorView* t = nullptr;
  REQUIRE(c.get("a", DType::F32, {2, 3}, &t).ok());
  CHECK(reinterpret_cast<uintptr_t>(t->data) % 64 == 0);
  CHECK(reinterpret_cast<const float*>(t->data)[5] == 6.0f);
  REQUIRE(c.get("layer/b", DType::I32, {-1}, &t).ok());
  CHECK(reinterpret_cast<const int32_t*>(t->data)[2] == 9);
  // The same input gives the same bytes (deterministic builds).
  CHECK(sample_container() == f);
}

TEST_CASE("container lookups name the tensor and what was expected") {
  Aligned a(sample_container());
  Container c;
  REQUIRE(Container::open_memory(a.p, a.n, "m.mtcnet", &c).ok());
  const TensorView* t = nullptr;
  Status s = c.get("a", DType::F32, {3, 2}, &t);
  CHECK(s.message() == "m.mtcnet: tensor 'a' has shape [2,3], expected [3,2]");
  s = c.get("a", DType::F16, {2, 3}, &t);
  CHECK(s.message() == "m.mtcnet: tensor 'a' has dtype f32, expected f16");
  s = c.get("nope", DType::F32, {1}, &t);
  CHECK(s.message() == "m.mtcnet: tensor 'nope' is missing");
  CHECK(!c.expect_kind("BODY").ok());
  CHECK(c.expect_kind("NET").ok());
}

TEST_CASE("container refuses truncated, corrupt, newer and foreign files") {
  const std::vector<uint8_t> good = sample_container();
  Container c;
  auto msg = [&](std::vector<uint8_t> v) {
    Aligned a(v);
    Status s = Container::open_memory(a.p, a.n, "bad.mtcnet", &c);
    return s.ok() ? std::string("OK") : s.message();
  };
  // every truncation fails with a message, never a crash
  for (size_t n = 0; n < good.size(); n += 13) {
    std::vector<uint8_t> v(good.begin(), good.begin() + long(n));
    CHECK(msg(v) != "OK");
  }
  CHECK(msg(std::vector<uint8_t>(good.begin(), good.begin() + 40)).find("truncated") != std::string::npos);
  std::vector<uint8_t> v = good;
  v[0] = 'X';
  CHECK(msg(v).find("bad magic") != std::string::npos);
  v = good;
  v[4] = 2;  // version 2
  CHECK(msg(v).find("container version 2, this mtc reads versions up to 1") != std::string::npos);
  v = good;
  v[8] = 0x01; v[9] = 0x02; v[10] = 0x03; v[11] = 0x04;  // written big-endian
  CHECK(msg(v).find("big-endian") != std::string::npos);
  v = good;
  v[v.size() - 1] ^= 0xFF;  // flip a data byte
  CHECK(msg(v).find("checksum mismatch") != std::string::npos);
  v = good;
  v.push_back(0);
  CHECK(msg(v).find("trailing bytes") != std::string::npos);
  // a tensor claiming more bytes than its shape needs, checksum re-stamped so the check runs
  v = good;
  // entry 0: u16 len(1) 'a' dtype rank dims(2x4) offset(8) size(8) -> size at 64+2+1+2+8+8
  const size_t size_at = 64 + 2 + 1 + 2 + 8 + 8;
  v[size_at] = 0xF0;
  restamp(v);
  CHECK(msg(v).find("tensor 'a' f32 [2,3] claims 240 bytes, shape needs 24") != std::string::npos);
  // a dimension so large the size overflows
  v = good;
  const size_t dim0 = 64 + 2 + 1 + 2;
  for (int i = 0; i < 4; ++i) v[dim0 + i] = 0xFF;
  for (int i = 0; i < 4; ++i) v[dim0 + 4 + i] = 0xFF;
  restamp(v);
  const std::string m = msg(v);
  CHECK((m.find("overflows") != std::string::npos || m.find("claims") != std::string::npos));
  // unknown dtype
  v = good;
  v[64 + 2 + 1] = 77;
  restamp(v);
  CHECK(msg(v).find("unknown dtype code 77") != std::string::npos);
}

TEST_CASE("container files: missing file and atomic write") {
  Container c;
  Status s = Container::open_file("/nonexistent/x.mtcnet", &c);
  CHECK(s.message().find("/nonexistent/x.mtcnet: cannot open") == 0);
  ContainerWriter w("BODY");
  const double d[2] = {1.5, -2.5};
  REQUIRE(w.add("d", DType::F64, {2}, d, sizeof d).ok());
  const std::string path = "/tmp/mtc_test_core.mtcmodel";
  REQUIRE(w.write_file(path).ok());
  REQUIRE(Container::open_file(path, &c).ok());
  const TensorView* t = nullptr;
  REQUIRE(c.get("d", DType::F64, {2}, &t).ok());
  CHECK(reinterpret_cast<const double*>(t->data)[1] == -2.5);
  std::remove(path.c_str());
  CHECK(!w.add("d", DType::F64, {2}, d, sizeof d).ok());          // duplicate name
  CHECK(!w.add("e", DType::F64, {3}, d, sizeof d).ok());          // size mismatch
}

TEST_CASE("thread pool runs every task once and gives identical results for any size") {
  std::vector<double> ref;
  for (int threads = 1; threads <= 4; ++threads) {
    ThreadPool pool(threads);
    for (int rep = 0; rep < 50; ++rep) {
      std::vector<double> out(257, 0.0);
      std::vector<int> hits(257, 0);
      pool.parallel_for(257, [&](int i) {
        double acc = 0;
        for (int k = 0; k <= i; ++k) acc += std::sin(0.1 * k + rep);
        out[size_t(i)] = acc;
        hits[size_t(i)]++;
      });
      for (int h : hits) REQUIRE(h == 1);
      if (threads == 1 && rep == 49) ref = out;
      if (threads > 1 && rep == 49) CHECK(std::memcmp(out.data(), ref.data(), out.size() * sizeof(double)) == 0);
    }
  }
}

TEST_CASE("thread pool guests: a thread in serve() runs tasks of the pool's jobs, every task once; serve() returns when told") {
  // A pool of 1 (no workers of its own) that allows guests, and one guest thread (as the front
  // thread of capture/pipeline.h serves stage 3's pool). Tasks sleep so that the guest gets some.
  ThreadPool pool(1);
  pool.allow_guests();
  std::atomic<bool> done{false};
  const std::thread::id caller = std::this_thread::get_id();
  std::atomic<int> on_guest{0};
  std::thread guest([&] { pool.serve([&] { return done.load(); }); });
  for (int rep = 0; rep < 200 && on_guest.load() == 0; ++rep) {
    std::vector<int> hits(32, 0);
    pool.parallel_for(32, [&](int i) {
      hits[size_t(i)]++;
      if (std::this_thread::get_id() != caller) on_guest.fetch_add(1);
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    });
    for (int h : hits) REQUIRE(h == 1);
  }
  CHECK_MESSAGE(on_guest.load() > 0, "the guest never ran a task in 200 jobs");
  done.store(true);
  pool.wake_guests();
  guest.join();  // serve() returned
  // after the guest left, jobs still run (on the caller alone)
  std::vector<int> hits(16, 0);
  pool.parallel_for(16, [&](int i) { hits[size_t(i)]++; });
  for (int h : hits) CHECK(h == 1);
}

TEST_CASE("thread pool dispatch does not allocate") {
  ThreadPool pool(2);
  std::vector<int> v(64, 0);
  pool.parallel_for(64, [&](int i) { v[size_t(i)] = i; });  // warm
  mtc_test::AllocCounter counter;
  for (int rep = 0; rep < 10; ++rep) pool.parallel_for(64, [&](int i) { v[size_t(i)] += i; });
  CHECK(counter.count() == 0);
  CHECK(v[63] == 63 * 11);
}

TEST_CASE("small_stable_sort orders as std::stable_sort does (ties keep their order) and allocates nothing") {
  Prng rng(17);
  for (int trial = 0; trial < 200; ++trial) {
    const int n = int(rng.below(40));
    std::pair<int, int> a[40], b[40];  // (key, original index): few keys, so many ties
    for (int i = 0; i < n; ++i) a[i] = b[i] = {int(rng.below(5)), i};
    auto by_key_desc = [](const std::pair<int, int>& x, const std::pair<int, int>& y) { return x.first > y.first; };
    std::stable_sort(b, b + n, by_key_desc);
    mtc_test::AllocCounter counter;
    small_stable_sort(a, a + n, by_key_desc);
    const uint64_t allocs = counter.count();
    CHECK(allocs == 0);
    CHECK(std::equal(a, a + n, b));
  }
}

}  // TEST_SUITE
