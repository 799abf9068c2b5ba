// Tests of nn/kernels.h: the reference kernels against hand-computed cases and an analytic
// identity (conv2d_transpose is the adjoint of conv2d); every optimized path (portable, AVX2,
// AVX-512, as far as this CPU has them) against the reference on seeded random inputs over
// many shapes, strides, paddings, dilations, multipliers and activations; bit-identical
// output for 1..4 threads; no allocation inside the kernels.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "core/prng.h"
#include "doctest/doctest.h"
#include "nn/kernels.h"
#include "support.h"

using namespace mtc;
using namespace mtc::nn;

namespace {

// Optimized kernels accumulate in float (FMA order differs from the double reference): with
// weights scaled to keep outputs O(1), the error stays far below these.
constexpr double kAbsTol = 2e-5;
constexpr double kRelTol = 2e-5;
// Random weights/biases are scaled so outputs spread over about +-8: every activation's
// thresholds (0, Relu6's 6, saturation of sigmoid/tanh) are crossed.
constexpr double kOutScale = 5.0;
// Hand-computed cases are exact small integers / dyadic fractions.
constexpr double kExactTol = 1e-6;

std::vector<float> random_vec(Prng& rng, size_t n, double lo, double hi) {
  std::vector<float> v(n);
  for (float& x : v) x = float(rng.uniform(lo, hi));
  return v;
}

// Max over i of |a - b| / (abs + rel * |b|); <= 1 means within tolerance.
double worst(const std::vector<float>& got, const std::vector<float>& want) {
  REQUIRE(got.size() == want.size());
  double w = 0;
  for (size_t i = 0; i < got.size(); ++i) {
    const double e = std::fabs(double(got[i]) - double(want[i])) /
                     (kAbsTol + kRelTol * std::fabs(double(want[i])));
    if (!(e <= w)) w = std::isnan(e) ? 1e30 : e;
  }
  return w;
}

void check_exact(const std::vector<float>& got, const std::vector<float>& want) {
  REQUIRE(got.size() == want.size());
  for (size_t i = 0; i < got.size(); ++i) {
    INFO("element " << i);
    CHECK(got[i] == doctest::Approx(want[i]).epsilon(kExactTol));
  }
}

// Every optimised path; a level this build or CPU lacks runs the best one it has (cap_simd_level).
const SimdLevel kLevels[] = {SimdLevel::Scalar, SimdLevel::Avx2, SimdLevel::Avx512, SimdLevel::Neon};

// TF SAME padding: out = ceil(in / s); total pad = max((out-1)*s + (k-1)*d + 1 - in, 0), top half
// rounded down.
void same_pad(int in, int k, int s, int d, int* out, int* pad_before) {
  *out = (in + s - 1) / s;
  const int total = std::max((*out - 1) * s + (k - 1) * d + 1 - in, 0);
  *pad_before = total / 2;
}
void valid_out(int in, int k, int s, int d, int* out) { *out = (in - (k - 1) * d - 1) / s + 1; }

Conv2DParams conv_params(int h, int w, int ci, int co, int k, int s, int d, bool same,
                         Activation act = Activation::None) {
  Conv2DParams p;
  p.in_h = h; p.in_w = w; p.in_c = ci; p.out_c = co;
  p.kernel_h = p.kernel_w = k;
  p.stride_h = p.stride_w = s;
  p.dilation_h = p.dilation_w = d;
  if (same) {
    same_pad(h, k, s, d, &p.out_h, &p.pad_top);
    same_pad(w, k, s, d, &p.out_w, &p.pad_left);
  } else {
    valid_out(h, k, s, d, &p.out_h);
    valid_out(w, k, s, d, &p.out_w);
  }
  p.act = act;
  return p;
}

std::string describe(const Conv2DParams& p) {
  return std::to_string(p.in_h) + "x" + std::to_string(p.in_w) + "x" + std::to_string(p.in_c) +
         " -> " + std::to_string(p.out_h) + "x" + std::to_string(p.out_w) + "x" +
         std::to_string(p.out_c) + " k" + std::to_string(p.kernel_h) + "x" +
         std::to_string(p.kernel_w) + " s" + std::to_string(p.stride_h) + " d" +
         std::to_string(p.dilation_h) + " pad" + std::to_string(p.pad_top) + "," +
         std::to_string(p.pad_left) + " act" + std::to_string(int(p.act));
}

}  // namespace

TEST_SUITE("nn_kernels") {

// ---------------------------------------------------------------- reference, by hand --------

TEST_CASE("ref conv2d: 3x3 ones on a 4x4 ramp, stride 2, SAME (pad 1)") {
  Conv2DParams p = conv_params(4, 4, 1, 1, 3, 2, 1, true);
  REQUIRE(p.out_h == 2);
  REQUIRE(p.pad_top == 0);  // TF SAME: total pad 1 goes to the bottom/right
  // in[y][x] = 4y + x + 1; windows rows/cols {0,1,2} and {2,3}:
  std::vector<float> in(16), w(9, 1.f), out(4);
  for (int i = 0; i < 16; ++i) in[i] = float(i + 1);
  ref::conv2d(p, in.data(), w.data(), nullptr, out.data());
  // (0,0): 1+2+3+5+6+7+9+10+11 = 54; (0,1): 3+4+7+8+11+12 = 45;
  // (1,0): 9+10+11+13+14+15 = 72; (1,1): 11+12+15+16 = 54.
  check_exact(out, {54, 45, 72, 54});
  // Explicit padding 1 on the top/left instead: windows rows/cols {-1,0,1} and {1,2,3}.
  p.pad_top = p.pad_left = 1;
  ref::conv2d(p, in.data(), w.data(), nullptr, out.data());
  check_exact(out, {14, 30, 57, 99});
}

TEST_CASE("ref conv2d: identity kernel, channel mixing, bias, dilation") {
  // 3x3 SAME with a centre-only identity: output == input (2 channels).
  Conv2DParams p = conv_params(3, 4, 2, 2, 3, 1, 1, true);
  std::vector<float> w(9 * 4, 0.f);
  w[(4 * 2 + 0) * 2 + 0] = 1.f;  // centre tap, ic 0 -> oc 0
  w[(4 * 2 + 1) * 2 + 1] = 1.f;  // centre tap, ic 1 -> oc 1
  Prng rng(7);
  const std::vector<float> in = random_vec(rng, 3 * 4 * 2, -1, 1);
  std::vector<float> out(in.size());
  ref::conv2d(p, in.data(), w.data(), nullptr, out.data());
  check_exact(out, in);
  // 1x1 mixing [[1, 2], [3, 4]] (ic x oc) + bias {10, 20}: out0 = x0 + 3 x1 + 10, out1 = 2 x0 + 4 x1 + 20.
  Conv2DParams q = conv_params(1, 1, 2, 2, 1, 1, 1, false);
  const std::vector<float> w2 = {1, 2, 3, 4}, b2 = {10, 20}, x = {1, -1};
  std::vector<float> y(2);
  ref::conv2d(q, x.data(), w2.data(), b2.data(), y.data());
  check_exact(y, {1 - 3 + 10, 2 - 4 + 20});
  // Dilation 2: a 2x2 kernel {1, 0; 0, -1} on in[y][x] = 5y + x reads in(y,x) - in(y+2,x+2) = -12.
  Conv2DParams r = conv_params(5, 5, 1, 1, 2, 1, 2, false);
  REQUIRE(r.out_h == 3);
  std::vector<float> ramp(25), w3 = {1, 0, 0, -1}, o3(9);
  for (int i = 0; i < 25; ++i) ramp[i] = float(i);
  ref::conv2d(r, ramp.data(), w3.data(), nullptr, o3.data());
  check_exact(o3, std::vector<float>(9, -12.f));
}

TEST_CASE("ref depthwise: multiplier 2 and a 3x3 box") {
  DepthwiseParams p;
  p.in_h = p.in_w = p.out_h = p.out_w = 1;
  p.in_c = 2; p.multiplier = 2; p.kernel_h = p.kernel_w = 1;
  const std::vector<float> w = {1, 2, 3, 4}, x = {5, 7};  // [c][m]
  std::vector<float> y(4);
  ref::depthwise_conv2d(p, x.data(), w.data(), nullptr, y.data());
  check_exact(y, {5, 10, 21, 28});
  // 3x3 box (all ones) stride 1 SAME on a 3x3 ramp 1..9, one channel: neighbourhood sums.
  DepthwiseParams q;
  q.in_h = q.in_w = q.out_h = q.out_w = 3;
  q.in_c = 1; q.pad_top = q.pad_left = 1;
  std::vector<float> in(9), ones(9, 1.f), out(9);
  for (int i = 0; i < 9; ++i) in[i] = float(i + 1);
  ref::depthwise_conv2d(q, in.data(), ones.data(), nullptr, out.data());
  check_exact(out, {12, 21, 16, 27, 45, 33, 24, 39, 28});
}

TEST_CASE("ref conv2d_transpose: 2x2 stride 2 spreads each input cell into a block") {
  // Forward conv: 4x4x1 -> 2x2x1, kernel 2x2 stride 2 VALID, filter [[1,2],[3,4]].
  Conv2DParams p = conv_params(4, 4, 1, 1, 2, 2, 1, false);
  REQUIRE(p.out_h == 2);
  const std::vector<float> w = {1, 2, 3, 4}, g = {1, 2, 3, 4};
  std::vector<float> out(16);
  ref::conv2d_transpose(p, g.data(), w.data(), nullptr, out.data());
  check_exact(out, {1, 2, 2, 4, 3, 4, 6, 8, 3, 6, 4, 8, 9, 12, 12, 16});
}

TEST_CASE("ref conv2d_transpose is the adjoint of ref conv2d: <conv(x), y> == <x, convT(y)>") {
  struct Case { int h, w, ci, co, k, s, d; bool same; };
  const Case cases[] = {{7, 6, 3, 4, 3, 2, 1, true}, {8, 8, 2, 5, 2, 2, 1, false},
                        {9, 7, 4, 3, 4, 2, 1, true}, {6, 9, 3, 2, 3, 1, 2, true},
                        {10, 10, 2, 3, 5, 3, 1, true}};
  Prng rng(11);
  for (const Case& c : cases) {
    const Conv2DParams p = conv_params(c.h, c.w, c.ci, c.co, c.k, c.s, c.d, c.same);
    INFO(describe(p));
    const std::vector<float> x = random_vec(rng, size_t(p.in_h) * p.in_w * p.in_c, -1, 1);
    const std::vector<float> y = random_vec(rng, size_t(p.out_h) * p.out_w * p.out_c, -1, 1);
    const std::vector<float> w = random_vec(rng, size_t(c.k) * c.k * c.ci * c.co, -1, 1);
    std::vector<float> cx(y.size()), ty(x.size());
    ref::conv2d(p, x.data(), w.data(), nullptr, cx.data());
    ref::conv2d_transpose(p, y.data(), w.data(), nullptr, ty.data());
    double lhs = 0, rhs = 0, mag = 0;
    for (size_t i = 0; i < y.size(); ++i) lhs += double(cx[i]) * y[i], mag += std::fabs(cx[i] * y[i]);
    for (size_t i = 0; i < x.size(); ++i) rhs += double(x[i]) * ty[i];
    CHECK(std::fabs(lhs - rhs) <= 1e-6 * (1 + mag));
    CHECK(mag > 0.1);  // the identity is not vacuous
  }
}

TEST_CASE("ref matmul, max_pool, resize_bilinear, activations by hand") {
  MatMulParams m;
  m.rows = 2; m.inner = 3; m.cols = 2;
  const std::vector<float> a = {1, 2, 3, 4, 5, 6}, b = {1, 0, 0, 1, 1, 1}, bias = {0.5f, -1};
  std::vector<float> c(4);
  ref::matmul(m, a.data(), b.data(), bias.data(), c.data());
  check_exact(c, {1 + 3 + 0.5f, 2 + 3 - 1, 4 + 6 + 0.5f, 5 + 6 - 1});

  // MaxPool 2x2 stride 2 SAME on 3x3: out 2x2, TF pads bottom/right only (pad_top = 0).
  PoolParams pp;
  pp.in_h = pp.in_w = 3; pp.channels = 1; pp.out_h = pp.out_w = 2;
  std::vector<float> in(9), out(4);
  for (int i = 0; i < 9; ++i) in[i] = float(i + 1);
  ref::max_pool(pp, in.data(), out.data());
  check_exact(out, {5, 6, 8, 9});
  // Negative values: padded cells are ignored, not zeros.
  for (float& v : in) v = -v;
  ref::max_pool(pp, in.data(), out.data());
  check_exact(out, {-1, -3, -7, -9});

  // ResizeBilinear 2x2 -> 4x4 of {0, 1; 2, 3}.
  ResizeParams rp;
  rp.in_h = rp.in_w = 2; rp.channels = 1; rp.out_h = rp.out_w = 4;
  const std::vector<float> img = {0, 1, 2, 3};
  std::vector<float> up(16);
  ref::resize_bilinear(rp, img.data(), up.data());  // scale 1/2, src = o/2
  check_exact(up, {0, 0.5f, 1, 1, 1, 1.5f, 2, 2, 2, 2.5f, 3, 3, 2, 2.5f, 3, 3});
  rp.align_corners = true;  // scale 1/3
  ref::resize_bilinear(rp, img.data(), up.data());
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x)
      CHECK(up[y * 4 + x] == doctest::Approx(2.0 * y / 3.0 + x / 3.0).epsilon(kExactTol));
  rp.align_corners = false;
  rp.half_pixel_centers = true;  // src = (o + 0.5)/2 - 0.5 = -0.25, 0.25, 0.75, 1.25 (clamped)
  ref::resize_bilinear(rp, img.data(), up.data());
  const float t[4] = {0, 0.25f, 0.75f, 1};
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x)
      CHECK(up[y * 4 + x] == doctest::Approx(2 * t[y] + t[x]).epsilon(kExactTol));

  std::vector<float> v = {-2, -0.5f, 0, 3, 7, -4};
  const std::vector<float> alpha = {0.1f, 0.2f, 0.3f};
  std::vector<float> r6 = v, pr = v, sg = {0, 1}, th = {0, 1};
  ref::activate(Activation::Relu6, nullptr, 1, r6.data(), r6.size());
  check_exact(r6, {0, 0, 0, 3, 6, 0});
  ref::activate(Activation::Prelu, alpha.data(), 3, pr.data(), pr.size());
  check_exact(pr, {-0.2f, -0.1f, 0, 3, 7, -1.2f});
  ref::activate(Activation::Sigmoid, nullptr, 1, sg.data(), 2);
  check_exact(sg, {0.5f, float(1 / (1 + std::exp(-1.0)))});
  ref::activate(Activation::Tanh, nullptr, 1, th.data(), 2);
  check_exact(th, {0, float(std::tanh(1.0))});
}

// ---------------------------------------------------------------- optimized vs reference ----

namespace {
Activation kActs[] = {Activation::None, Activation::Relu, Activation::Relu6, Activation::Prelu,
                      Activation::Sigmoid, Activation::Tanh};

void check_conv(Conv2DParams p, uint64_t seed) {
  Prng rng(seed);
  const size_t taps = size_t(p.kernel_h) * p.kernel_w;
  const double ws = kOutScale / std::sqrt(double(taps * p.in_c));
  const std::vector<float> in = random_vec(rng, size_t(p.in_h) * p.in_w * p.in_c, -1, 1);
  const std::vector<float> w = random_vec(rng, taps * p.in_c * p.out_c, -ws, ws);
  const std::vector<float> bias = random_vec(rng, size_t(p.out_c), -kOutScale, kOutScale);
  const std::vector<float> alpha = random_vec(rng, size_t(p.out_c), 0, 0.5);
  if (p.act == Activation::Prelu) p.prelu_alpha = alpha.data();
  const bool use_bias = seed % 3 != 0;
  std::vector<float> want(size_t(p.out_h) * p.out_w * p.out_c);
  ref::conv2d(p, in.data(), w.data(), use_bias ? bias.data() : nullptr, want.data());
  if (p.act == Activation::Relu6 && want.size() >= 500)  // the clamp at 6 is exercised
    CHECK(std::count(want.begin(), want.end(), 6.f) > 0);
  std::vector<float> packed(conv2d_packed_floats(p));
  conv2d_pack_weights(p, w.data(), packed.data());
  ThreadPool pool(2);
  for (SimdLevel lv : kLevels) {
    std::vector<float> got(want.size(), 12345.f), got2(want.size(), -1.f);
    conv2d(p, in.data(), packed.data(), use_bias ? bias.data() : nullptr, got.data(), nullptr, lv);
    conv2d(p, in.data(), packed.data(), use_bias ? bias.data() : nullptr, got2.data(), &pool, lv);
    INFO(describe(p) << " level " << simd_level_name(clamp_simd_level(lv)));
    CHECK(worst(got, want) <= 1.0);
    CHECK(std::memcmp(got.data(), got2.data(), got.size() * sizeof(float)) == 0);
  }
}
}  // namespace

TEST_CASE("conv2d: optimized paths match the reference") {
  struct Case { int h, w, ci, co, k, s, d; bool same; };
  const Case cases[] = {
      {8, 8, 16, 24, 1, 1, 1, false},   {5, 7, 33, 40, 1, 1, 1, true},  // 1x1 = GEMM
      {9, 11, 24, 144, 1, 1, 1, false}, {4, 4, 144, 8, 1, 1, 1, false},
      {3, 5, 7, 1, 1, 1, 1, false},     {6, 6, 16, 17, 1, 2, 1, true},  // 1x1 stride 2
      {17, 19, 3, 24, 3, 2, 1, true},   {16, 16, 3, 16, 3, 2, 1, false},  // first layers
      {12, 10, 8, 1, 3, 1, 1, true},    {6, 6, 32, 266, 3, 3, 1, false},  // facemesh heads
      {5, 5, 40, 39, 2, 1, 1, false},   {9, 8, 6, 20, 5, 1, 2, true},     // dilated 5x5
      {10, 9, 5, 33, 7, 2, 1, true},    // 49 taps: two tap passes
      {2, 3, 4100, 17, 1, 1, 1, false},  // more input channels than the zero row: two k passes
      {3, 3, 4100, 5, 3, 1, 1, true},
      {9, 8, 6, 1, 5, 1, 2, true},      {16, 16, 3, 1, 3, 2, 1, false},   // one output channel
      {20, 20, 8, 1, 3, 1, 1, true},
  };
  uint64_t seed = 100;
  for (const Case& c : cases)
    for (Activation act : kActs) {
      if (c.ci > 1000 && act != Activation::Relu6) continue;  // keep the slow ones few
      check_conv(conv_params(c.h, c.w, c.ci, c.co, c.k, c.s, c.d, c.same, act), ++seed);
    }
  // Asymmetric kernel, stride and explicit padding.
  Conv2DParams p = conv_params(11, 13, 6, 19, 1, 1, 1, false);
  p.kernel_h = 3; p.kernel_w = 2; p.stride_h = 2; p.stride_w = 1; p.pad_top = 2; p.pad_left = 0;
  p.out_h = 7; p.out_w = 12;
  check_conv(p, 999);
}

TEST_CASE("matmul: optimized paths match the reference") {
  struct Case { int rows, inner, cols; };
  const Case cases[] = {{1, 1152, 63}, {1, 1152, 1}, {3, 37, 5}, {20, 16, 33}};
  uint64_t seed = 500;
  for (const Case& c : cases)
    for (Activation act : {Activation::None, Activation::Relu6, Activation::Sigmoid}) {
      Prng rng(++seed);
      MatMulParams p;
      p.rows = c.rows; p.inner = c.inner; p.cols = c.cols; p.act = act;
      const double ws = kOutScale / std::sqrt(double(c.inner));
      const std::vector<float> in = random_vec(rng, size_t(c.rows) * c.inner, -1, 1);
      const std::vector<float> w = random_vec(rng, size_t(c.inner) * c.cols, -ws, ws);
      const std::vector<float> bias = random_vec(rng, size_t(c.cols), -kOutScale, kOutScale);
      std::vector<float> want(size_t(c.rows) * c.cols), packed(matmul_packed_floats(p));
      ref::matmul(p, in.data(), w.data(), bias.data(), want.data());
      matmul_pack_weights(p, w.data(), packed.data());
      for (SimdLevel lv : kLevels) {
        std::vector<float> got(want.size());
        matmul(p, in.data(), packed.data(), bias.data(), got.data(), nullptr, lv);
        INFO(c.rows << "x" << c.inner << "x" << c.cols << " level " << simd_level_name(clamp_simd_level(lv)));
        CHECK(worst(got, want) <= 1.0);
      }
    }
}

namespace {
DepthwiseParams dw_params(int h, int w, int c, int m, int k, int s, int d, bool same,
                          Activation act) {
  const Conv2DParams q = conv_params(h, w, c, c * m, k, s, d, same);
  DepthwiseParams p;
  p.in_h = h; p.in_w = w; p.in_c = c; p.multiplier = m;
  p.out_h = q.out_h; p.out_w = q.out_w;
  p.kernel_h = p.kernel_w = k; p.stride_h = p.stride_w = s; p.dilation_h = p.dilation_w = d;
  p.pad_top = q.pad_top; p.pad_left = q.pad_left;
  p.act = act;
  return p;
}

void check_dw(DepthwiseParams p, uint64_t seed) {
  Prng rng(seed);
  const int oc = p.in_c * p.multiplier;
  const size_t taps = size_t(p.kernel_h) * p.kernel_w;
  const std::vector<float> in = random_vec(rng, size_t(p.in_h) * p.in_w * p.in_c, -1, 1);
  const double ws = kOutScale / std::sqrt(double(taps));
  const std::vector<float> w = random_vec(rng, taps * oc, -ws, ws);
  const std::vector<float> bias = random_vec(rng, size_t(oc), -kOutScale, kOutScale);
  const std::vector<float> alpha = random_vec(rng, size_t(oc), 0, 0.5);
  if (p.act == Activation::Prelu) p.prelu_alpha = alpha.data();
  const float* b = seed % 4 == 0 ? nullptr : bias.data();
  std::vector<float> want(size_t(p.out_h) * p.out_w * oc);
  ref::depthwise_conv2d(p, in.data(), w.data(), b, want.data());
  if (p.act == Activation::Relu6 && want.size() >= 500)
    CHECK(std::count(want.begin(), want.end(), 6.f) > 0);
  std::vector<float> packed(depthwise_packed_floats(p));
  depthwise_pack_weights(p, w.data(), packed.data());
  ThreadPool pool(2);
  for (SimdLevel lv : kLevels) {
    std::vector<float> got(want.size(), 777.f), got2(want.size(), -3.f);
    depthwise_conv2d(p, in.data(), packed.data(), b, got.data(), nullptr, lv);
    depthwise_conv2d(p, in.data(), packed.data(), b, got2.data(), &pool, lv);
    INFO(p.in_h << "x" << p.in_w << "x" << p.in_c << " m" << p.multiplier << " k" << p.kernel_h
              << " s" << p.stride_h << " d" << p.dilation_h << " pad" << p.pad_top << ","
              << p.pad_left << " act" << int(p.act) << " level "
              << simd_level_name(clamp_simd_level(lv)));
    CHECK(worst(got, want) <= 1.0);
    CHECK(std::memcmp(got.data(), got2.data(), got.size() * sizeof(float)) == 0);
  }
}
}  // namespace

TEST_CASE("depthwise: optimized paths match the reference") {
  struct Case { int h, w, c, m, k, s, d; bool same; };
  const Case cases[] = {
      {16, 16, 24, 1, 3, 1, 1, true},  {15, 17, 88, 1, 3, 1, 1, true},
      {16, 16, 32, 1, 3, 2, 1, true},  {17, 16, 144, 1, 3, 2, 1, false},
      {12, 12, 48, 1, 5, 1, 1, true},  {13, 11, 40, 1, 5, 2, 1, false},
      {9, 9, 8, 1, 3, 1, 2, true},     {4, 4, 1, 1, 3, 1, 1, true},
      {2, 3, 16, 1, 5, 1, 1, true},    // image smaller than the kernel
      {8, 8, 5, 2, 3, 1, 1, true},     {7, 6, 3, 3, 3, 2, 1, false},  // multipliers
      {32, 32, 16, 1, 3, 1, 1, true},
  };
  uint64_t seed = 300;
  for (const Case& c : cases)
    for (Activation act : kActs) check_dw(dw_params(c.h, c.w, c.c, c.m, c.k, c.s, c.d, c.same, act), ++seed);
  DepthwiseParams p = dw_params(10, 12, 20, 1, 3, 1, 1, false, Activation::Relu6);
  p.kernel_w = 5; p.pad_top = 1; p.pad_left = 3; p.out_h = 9; p.out_w = 13;  // asymmetric
  check_dw(p, 301);
}

TEST_CASE("conv2d_transpose: optimized paths match the reference") {
  struct Case { int h, w, ci, co, k, s, d; bool same; };
  // (h, w, ci) is the transpose's output; co its input channels.
  const Case cases[] = {{16, 16, 24, 32, 2, 2, 1, true},   {12, 14, 17, 20, 3, 2, 1, true},
                        {9, 9, 16, 8, 4, 2, 1, false},     {8, 7, 5, 6, 3, 1, 1, true},
                        {11, 10, 4, 3, 3, 1, 2, true},     {12, 12, 3, 40, 5, 3, 1, true}};
  uint64_t seed = 700;
  for (const Case& c : cases)
    for (Activation act : {Activation::None, Activation::Relu, Activation::Prelu}) {
      Conv2DParams p = conv_params(c.h, c.w, c.ci, c.co, c.k, c.s, c.d, c.same, act);
      Prng rng(++seed);
      const size_t taps = size_t(c.k) * c.k;
      const double ws = kOutScale / std::sqrt(double(taps * c.co));
      const std::vector<float> g = random_vec(rng, size_t(p.out_h) * p.out_w * p.out_c, -1, 1);
      const std::vector<float> w = random_vec(rng, taps * c.ci * c.co, -ws, ws);
      const std::vector<float> bias = random_vec(rng, size_t(c.ci), -kOutScale, kOutScale);
      const std::vector<float> alpha = random_vec(rng, size_t(c.ci), 0, 0.5);
      if (act == Activation::Prelu) p.prelu_alpha = alpha.data();
      std::vector<float> want(size_t(p.in_h) * p.in_w * p.in_c);
      ref::conv2d_transpose(p, g.data(), w.data(), bias.data(), want.data());
      std::vector<float> packed(conv2d_transpose_packed_floats(p));
      conv2d_transpose_pack_weights(p, w.data(), packed.data());
      ThreadPool pool(2);
      for (SimdLevel lv : kLevels) {
        std::vector<float> got(want.size(), 5.f), got2(want.size(), 6.f);
        conv2d_transpose(p, g.data(), packed.data(), bias.data(), got.data(), nullptr, lv);
        conv2d_transpose(p, g.data(), packed.data(), bias.data(), got2.data(), &pool, lv);
        INFO(describe(p) << " level " << simd_level_name(clamp_simd_level(lv)));
        CHECK(worst(got, want) <= 1.0);
        CHECK(std::memcmp(got.data(), got2.data(), got.size() * sizeof(float)) == 0);
      }
    }
}

TEST_CASE("max_pool and resize_bilinear: equal to the reference") {
  Prng rng(900);
  struct PCase { int h, w, c, k, s; bool same; };
  for (const PCase& c : {PCase{16, 16, 24, 2, 2, false}, PCase{15, 13, 7, 3, 2, true},
                         PCase{9, 9, 40, 3, 1, true}, PCase{64, 64, 32, 2, 2, true}}) {
    PoolParams p;
    p.in_h = c.h; p.in_w = c.w; p.channels = c.c;
    p.kernel_h = p.kernel_w = c.k; p.stride_h = p.stride_w = c.s;
    if (c.same) {
      same_pad(c.h, c.k, c.s, 1, &p.out_h, &p.pad_top);
      same_pad(c.w, c.k, c.s, 1, &p.out_w, &p.pad_left);
    } else {
      valid_out(c.h, c.k, c.s, 1, &p.out_h);
      valid_out(c.w, c.k, c.s, 1, &p.out_w);
    }
    const std::vector<float> in = random_vec(rng, size_t(c.h) * c.w * c.c, -3, 1);
    std::vector<float> want(size_t(p.out_h) * p.out_w * c.c), got(want.size());
    ref::max_pool(p, in.data(), want.data());
    ThreadPool pool(2);
    max_pool(p, in.data(), got.data(), &pool);
    CHECK(std::memcmp(got.data(), want.data(), got.size() * sizeof(float)) == 0);
  }
  struct RCase { int ih, iw, oh, ow, c; };
  for (const RCase& c : {RCase{8, 8, 16, 16, 24}, RCase{7, 5, 32, 9, 3}, RCase{33, 20, 8, 8, 5},
                         RCase{1, 4, 3, 1, 2}, RCase{3, 300, 5, 600, 2}})
    for (int flags = 0; flags < 3; ++flags) {
      ResizeParams p;
      p.in_h = c.ih; p.in_w = c.iw; p.out_h = c.oh; p.out_w = c.ow; p.channels = c.c;
      p.align_corners = flags == 1;
      p.half_pixel_centers = flags == 2;
      const std::vector<float> in = random_vec(rng, size_t(c.ih) * c.iw * c.c, -1, 1);
      std::vector<float> want(size_t(c.oh) * c.ow * c.c), got(want.size());
      ref::resize_bilinear(p, in.data(), want.data());
      ThreadPool pool(2);
      resize_bilinear(p, in.data(), got.data(), &pool);
      CHECK(std::memcmp(got.data(), want.data(), got.size() * sizeof(float)) == 0);
    }
}

TEST_CASE("activation: optimized paths match the reference, in place and out of place") {
  Prng rng(1000);
  for (int channels : {1, 3, 16, 24, 88, 40000})
    for (Activation act : kActs) {
      const size_t n = size_t(channels) * (channels > 1000 ? 1 : 37);
      const std::vector<float> x = random_vec(rng, n, -8, 8);
      const std::vector<float> alpha = random_vec(rng, size_t(channels), 0, 0.5);
      std::vector<float> want = x;
      ref::activate(act, alpha.data(), channels, want.data(), n);
      ThreadPool pool(2);
      for (SimdLevel lv : kLevels) {
        std::vector<float> got(n, 9.f), inplace = x;
        activation(act, alpha.data(), channels, x.data(), got.data(), n, nullptr, lv);
        activation(act, alpha.data(), channels, inplace.data(), inplace.data(), n, &pool, lv);
        INFO("channels " << channels << " act " << int(act) << " level " << simd_level_name(clamp_simd_level(lv)));
        CHECK(worst(got, want) <= 1.0);
        CHECK(std::memcmp(got.data(), inplace.data(), n * sizeof(float)) == 0);
      }
    }
}

// ---------------------------------------------------------------- threads and allocation ----

TEST_CASE("kernels: bit-identical output for 1..4 threads, and no allocation") {
  // Shapes of real layers: blazepose-full's first conv, a 1x1 expansion, a 5x5 depthwise.
  Prng rng(42);
  const Conv2DParams c1 = conv_params(64, 64, 3, 24, 3, 2, 1, false, Activation::Relu6);
  const Conv2DParams c2 = conv_params(32, 32, 24, 144, 1, 1, 1, true, Activation::Relu6);
  const DepthwiseParams d1 = dw_params(32, 32, 144, 1, 5, 2, 1, true, Activation::Relu6);
  Conv2DParams t1 = conv_params(32, 32, 16, 24, 2, 2, 1, true, Activation::Relu);
  const std::vector<float> x1 = random_vec(rng, 64 * 64 * 3, -1, 1);
  const std::vector<float> x2 = random_vec(rng, 32 * 32 * 24, -1, 1);
  const std::vector<float> x3 = random_vec(rng, 32 * 32 * 144, -1, 1);
  const std::vector<float> x4 = random_vec(rng, 16 * 16 * 24, -1, 1);
  const std::vector<float> w1 = random_vec(rng, 27 * 24, -0.2, 0.2);
  const std::vector<float> w2 = random_vec(rng, 24 * 144, -0.2, 0.2);
  const std::vector<float> w3 = random_vec(rng, 25 * 144, -0.2, 0.2);
  const std::vector<float> w4 = random_vec(rng, 4 * 16 * 24, -0.2, 0.2);
  const std::vector<float> b = random_vec(rng, 144, -0.1, 0.1);
  std::vector<float> p1(conv2d_packed_floats(c1)), p2(conv2d_packed_floats(c2)),
      p3(depthwise_packed_floats(d1)), p4(conv2d_transpose_packed_floats(t1));
  conv2d_pack_weights(c1, w1.data(), p1.data());
  conv2d_pack_weights(c2, w2.data(), p2.data());
  depthwise_pack_weights(d1, w3.data(), p3.data());
  conv2d_transpose_pack_weights(t1, w4.data(), p4.data());
  const size_t n1 = size_t(c1.out_h) * c1.out_w * 24, n2 = 32 * 32 * 144,
               n3 = size_t(d1.out_h) * d1.out_w * 144, n4 = 32 * 32 * 16;
  for (SimdLevel lv : kLevels) {
    std::vector<float> base;
    for (int threads = 1; threads <= 4; ++threads) {
      ThreadPool pool(threads);
      std::vector<float> out(n1 + n2 + n3 + n4, 0.f);
      {
        mtc_test::AllocCounter allocs;
        conv2d(c1, x1.data(), p1.data(), b.data(), out.data(), &pool, lv);
        conv2d(c2, x2.data(), p2.data(), b.data(), out.data() + n1, &pool, lv);
        depthwise_conv2d(d1, x3.data(), p3.data(), b.data(), out.data() + n1 + n2, &pool, lv);
        conv2d_transpose(t1, x4.data(), p4.data(), b.data(), out.data() + n1 + n2 + n3, &pool, lv);
        CHECK(allocs.count() == 0);
      }
      if (threads == 1) {
        base = out;
      } else {
        INFO("threads " << threads << " level " << simd_level_name(clamp_simd_level(lv)));
        CHECK(std::memcmp(base.data(), out.data(), out.size() * sizeof(float)) == 0);
      }
    }
  }
}

}  // TEST_SUITE
