// tests/test_mem.cpp — the memory levers keep results: f16 weights widened per op (nn/widen.h,
// nn/net.h), nets sharing one arena (nn::Net::share_buffers), the flow planned for its largest
// ROI rather than the frame (flow::max_flow_pixels, Farneback's max_pixels), and the run's
// memory estimate (capture/pipeline.h), images reserved on zero pages (core/image.h).
#include <doctest/doctest.h>

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "capture/pipeline.h"
#include "core/cpu.h"
#include "core/fp16.h"
#include "core/image.h"
#include "core/prng.h"
#include "flow/farneback.h"
#include "flow/vertex_targets.h"
#include "nn/net.h"
#include "nn/widen.h"
#include "core/thread_pool.h"
#include "render/raster.h"
#include "support.h"

using namespace mtc;

TEST_CASE("widen_f16: every level gives half_to_float's bits for all 65536 halves (signaling NaNs: a NaN)") {
  std::vector<uint16_t> h(65536 + 3);  // + 3: a tail the vector loops leave to the scalar path
  for (size_t i = 0; i < h.size(); ++i) h[i] = uint16_t(i);
  std::vector<float> want(h.size()), got(h.size());
  for (size_t i = 0; i < h.size(); ++i) want[i] = half_to_float(h[i]);
  for (const SimdLevel lv : {SimdLevel::Scalar, SimdLevel::Avx2, SimdLevel::Avx512, SimdLevel::Neon}) {
    CAPTURE(simd_level_name(lv));
    std::fill(got.begin(), got.end(), 12345.f);
    nn::widen_f16(h.data(), got.data(), h.size(), lv);
    int differ = 0;
    for (size_t i = 0; i < h.size(); ++i) {
      const bool snan = (h[i] & 0x7C00u) == 0x7C00u && (h[i] & 0x3FFu) != 0 && (h[i] & 0x200u) == 0;
      if (snan) {
        CHECK(std::isnan(got[i]));
        continue;
      }
      differ += std::memcmp(&got[i], &want[i], 4) != 0;
    }
    CHECK(differ == 0);
  }
}

TEST_CASE("float_to_half_exact: the inverse of half_to_float for all 65536 halves, false elsewhere") {
  int wrong = 0;
  for (uint32_t i = 0; i < 65536; ++i) {
    uint16_t h = 0;
    const bool ok = nn::float_to_half_exact(half_to_float(uint16_t(i)), &h);
    wrong += !ok || h != i;
  }
  CHECK(wrong == 0);
  uint16_t h = 0;
  for (const float f : {0.1f, 1.0f + 0x1p-12f, 65536.f, 0x1p-25f, 1e-30f})
    CHECK_MESSAGE(!nn::float_to_half_exact(f, &h), f);
}

namespace {
long file_size(const std::string& p) {
  std::ifstream f(p, std::ios::binary | std::ios::ate);
  return f ? long(f.tellg()) : -1;
}
void fill_input(nn::Net* n, uint64_t seed) {
  Prng rng(seed);
  const size_t k = size_t(n->input_shape(0)[1]) * n->input_shape(0)[2] * n->input_shape(0)[3];
  for (size_t i = 0; i < k; ++i) n->input_data(0)[i] = float(rng.uniform());
}
std::vector<float> outputs(const nn::Net& n) {
  std::vector<float> v;
  for (int o = 0; o < n.output_count(); ++o) v.insert(v.end(), n.output_data(o), n.output_data(o) + n.output_size(o));
  return v;
}
}  // namespace

TEST_CASE("f16 weights stay f16 in memory: fewer resident bytes than the file's f32 packing would take") {
  // The shipped .mtcnet files hold f16 tensors; packed as f32 they took twice the file (12.9 MB
  // for blazepose-full's 6.4 MB); kept as f16 they take about the file's size.
  for (const char* name : {"blazepose-full.mtcnet", "handlandmark-full.mtcnet"}) {
    CAPTURE(name);
    const std::string p = mtc_test::model_path(name);
    REQUIRE(!p.empty());
    nn::Net n;
    REQUIRE(nn::Net::load_file(p, nullptr, &n).ok());
    const long fs = file_size(p);
    REQUIRE(fs > 0);
    MESSAGE(std::string(name) << ": file " << fs << " B, weights kept " << n.weight_bytes() << " B, scratch " << n.scratch_bytes()
                 << " B");
    CHECK(double(n.weight_bytes()) < 1.1 * double(fs));
    CHECK(n.scratch_bytes() > 0);
    CHECK(n.scratch_bytes() < n.weight_bytes() / 4);
  }
}

TEST_CASE("share_buffers: nets run one at a time on one arena give the bytes they give alone") {
  const std::string pb = mtc_test::model_path("blazepose-full.mtcnet");
  const std::string ph = mtc_test::model_path("handlandmark-full.mtcnet");
  REQUIRE(!pb.empty());
  REQUIRE(!ph.empty());
  nn::Net body, hand, body_s, hand_s;
  REQUIRE(nn::Net::load_file(pb, nullptr, &body).ok());
  REQUIRE(nn::Net::load_file(ph, nullptr, &hand).ok());
  REQUIRE(nn::Net::load_file(pb, nullptr, &body_s).ok());
  REQUIRE(nn::Net::load_file(ph, nullptr, &hand_s).ok());
  nn::Net unloaded;
  nn::Net* bad[2] = {&body_s, &unloaded};
  CHECK(!nn::Net::share_buffers(bad, 2).ok());
  nn::Net* both[2] = {&body_s, &hand_s};
  REQUIRE(nn::Net::share_buffers(both, 2).ok());
  // alone
  fill_input(&body, 1);
  REQUIRE(body.forward().ok());
  fill_input(&hand, 2);
  REQUIRE(hand.forward().ok());
  const std::vector<float> want_body = outputs(body), want_hand = outputs(hand);
  // interleaved on the shared arena, each read before the other runs
  for (int round = 0; round < 2; ++round) {
    fill_input(&hand_s, 2);
    REQUIRE(hand_s.forward().ok());
    CHECK(outputs(hand_s) == want_hand);
    fill_input(&body_s, 1);
    uint64_t allocs = 0;
    {
      mtc_test::AllocCounter count;
      REQUIRE(body_s.forward().ok());
      allocs = count.count();
    }
    CHECK(allocs == 0);
    CHECK(outputs(body_s) == want_body);
    CHECK(outputs(hand_s) != want_hand);  // one arena: the body net's pass overwrote the hand's outputs
  }
}

TEST_CASE("use_buffers: replicas taking turns on one borrowed set give the bytes they give alone") {
  const std::string pb = mtc_test::model_path("blazepose-full.mtcnet");
  const std::string ph = mtc_test::model_path("handlandmark-full.mtcnet");
  REQUIRE(!pb.empty());
  REQUIRE(!ph.empty());
  nn::Net body, hand, a, b;
  REQUIRE(nn::Net::load_file(pb, nullptr, &body).ok());
  REQUIRE(nn::Net::load_file(ph, nullptr, &hand).ok());
  REQUIRE(body.replicate(nullptr, &a).ok());
  REQUIRE(body.replicate(nullptr, &b).ok());
  REQUIRE(hand.arena_bytes() < body.arena_bytes());
  CHECK(!b.use_buffers(hand.buffers()).ok());  // a set smaller than the body net's plan
  CHECK(!b.use_buffers(nn::Net::Buffers()).ok());
  fill_input(&body, 1);
  REQUIRE(body.forward().ok());
  const std::vector<float> want1 = outputs(body);
  fill_input(&body, 2);
  REQUIRE(body.forward().ok());
  const std::vector<float> want2 = outputs(body);
  uint64_t allocs = 0;
  {
    mtc_test::AllocCounter count;
    REQUIRE(b.use_buffers(a.buffers()).ok());
    allocs = count.count();
  }
  CHECK(allocs == 0);
  CHECK(b.buffers().arena == a.buffers().arena);
  for (int round = 0; round < 2; ++round) {
    fill_input(&a, 1);
    REQUIRE(a.forward().ok());
    CHECK(outputs(a) == want1);
    fill_input(&b, 2);
    REQUIRE(b.forward().ok());
    CHECK(outputs(b) == want2);
    CHECK(outputs(a) != want1);  // one set: b's pass overwrote a's outputs
  }
}

namespace {
// A smooth RGB pattern (sum of sines) shifted by (DX, DY) px.
ImageU8 pattern(int w, int h, double dx, double dy) {
  ImageU8 im(w, h, 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double u = x - dx, v = y - dy;
      const double g = 128 + 50 * std::sin(0.21 * u) * std::cos(0.17 * v) + 40 * std::sin(0.05 * u + 0.09 * v);
      for (int c = 0; c < 3; ++c) im.row(y)[3 * x + c] = uint8_t(std::lround(std::min(255.0, std::max(0.0, g + 8 * c))));
    }
  return im;
}
}  // namespace

TEST_CASE("Farneback planned for a ROI area: the same bytes as planned for the frame, a larger ROI refused") {
  constexpr int kW = 320, kH = 240;
  const ImageU8 f0 = pattern(kW, kH, 0, 0), f1 = pattern(kW, kH, 1.6, -0.9);
  const flow::Roi roi{70, 40, 150, 120};  // 18000 px
  std::vector<double> pts;
  Prng rng(4);
  for (int i = 0; i < 120; ++i) {
    pts.push_back(rng.uniform(0, roi.width));
    pts.push_back(rng.uniform(0, roi.height));
  }
  flow::FarnebackParams p;
  p.gaussian_window = true;
  p.winsize = 7;
  flow::Farneback frame_sized, roi_sized;
  REQUIRE(frame_sized.init(kW, kH, p).ok());
  REQUIRE(roi_sized.init(kW, kH, p, nullptr, int64_t(roi.width) * roi.height).ok());
  ImageF fa, ba, fb, bb;
  REQUIRE(frame_sized.compute_pair_at(f0, f1, pts.data(), 120, &fa, &ba, roi).ok());
  REQUIRE(roi_sized.compute_pair_at(f0, f1, pts.data(), 120, &fb, &bb, roi).ok());
  REQUIRE(fa.size() == fb.size());
  CHECK(std::memcmp(fa.data(), fb.data(), sizeof(float) * fa.size()) == 0);
  CHECK(std::memcmp(ba.data(), bb.data(), sizeof(float) * ba.size()) == 0);
  double mag = 0;
  for (size_t i = 0; i < fa.size(); ++i) mag = std::max(mag, double(std::fabs(fa.data()[i])));
  CHECK(mag > 0.5);  // the flow is there
  const flow::Roi big{60, 40, 160, 120};
  const Status st = roi_sized.compute_pair_at(f0, f1, pts.data(), 120, &fb, &bb, big);
  CHECK(!st.ok());
  CHECK(st.message().find("exceeds the planned 18000 px") != std::string::npos);
}

TEST_CASE("max_flow_pixels: under the half-resolution switch at full resolution, a quarter frame at half") {
  flow::TargetOptions o;
  o.downscale = 1;
  o.half_resolution_min_roi_px = 150000;
  CHECK(flow::max_flow_pixels(640, 480, o) == 149999);
  CHECK(flow::max_flow_pixels(1920, 1080, o) == 960 * 540);
  CHECK(flow::max_flow_pixels(320, 240, o) == 320 * 240);  // the frame itself is smaller
  o.half_resolution_min_roi_px = 0;
  CHECK(flow::max_flow_pixels(1920, 1080, o) == 1920 * 1080);
  o.downscale = 2;
  CHECK(flow::max_flow_pixels(1920, 1080, o) == 960 * 540);
}

TEST_CASE("Rasterizer planned for the depth alone: the same z-buffer as a full plan, other passes refused") {
  // Two overlapping quads at different depths (camera frame, metres), drawn twice so the second
  // pass clears the first one's rectangle.
  const double V[8][3] = {{-0.3, -0.2, 2.0}, {0.3, -0.2, 2.0}, {0.3, 0.25, 2.1}, {-0.3, 0.25, 2.1},
                          {-0.1, -0.4, 1.5}, {0.4, -0.3, 1.6}, {0.4, 0.1, 2.6},  {-0.1, 0.1, 2.5}};
  const int32_t T[4][3] = {{0, 1, 2}, {0, 2, 3}, {4, 5, 6}, {4, 6, 7}};
  render::MeshView mv;
  mv.vertices = &V[0][0];
  mv.num_vertices = 8;
  mv.triangles = &T[0][0];
  mv.num_triangles = 4;
  const PinholeCamera cam = PinholeCamera::default_for(160, 120);
  render::Rasterizer full, depth;
  REQUIRE(full.init(160, 120, 8).ok());
  REQUIRE(depth.init(160, 120, 8, true).ok());
  render::RasterOptions o;
  o.depth_only = true;
  for (int pass = 0; pass < 2; ++pass) {
    REQUIRE(full.rasterize(cam, mv, o).ok());
    REQUIRE(depth.rasterize(cam, mv, o).ok());
    CHECK(full.num_covered() > 1000);
    CHECK(depth.num_covered() == full.num_covered());
    CHECK(std::memcmp(full.depth(), depth.depth(), sizeof(float) * 160 * 120) == 0);
  }
  CHECK(depth.triangle_ids() == nullptr);
  CHECK(depth.barycentrics() == nullptr);
  CHECK(!depth.rasterize(cam, mv, render::RasterOptions()).ok());
}

namespace {
// A bumpy sheet of NX x NY quads (camera frame, metres) centred at (CX, CY, CZ), half-size SX x SY.
void sheet(int nx, int ny, double cx, double cy, double cz, double sx, double sy, std::vector<double>* v,
           std::vector<int32_t>* t) {
  v->clear(), t->clear();
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) {
      const double u = 2.0 * i / nx - 1, w = 2.0 * j / ny - 1;
      v->insert(v->end(), {cx + sx * u, cy + sy * w, cz + 0.15 * std::sin(3 * u) * std::cos(2 * w)});
    }
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const int a = j * (nx + 1) + i, b = a + 1, c = a + nx + 1, d = c + 1;
      t->insert(t->end(), {a, b, d, a, d, c});
    }
}
}  // namespace

TEST_CASE("Rasterizer planned for the mesh viewport: every pixel as the whole-image plan, the viewport bounds the mesh") {
  constexpr int kW = 200, kH = 150;
  const PinholeCamera cam = PinholeCamera::default_for(kW, kH);
  render::Rasterizer full, vp, vp_depth;
  REQUIRE(full.init(kW, kH, 2000).ok());
  REQUIRE(vp.init(kW, kH, 2000, false, true).ok());
  REQUIRE(vp_depth.init(kW, kH, 2000, true, true).ok());
  ThreadPool pool(2);
  std::vector<double> V;
  std::vector<int32_t> T;
  // small, large, off the left edge, small again (each pass resets a viewport of another shape)
  const double place[4][5] = {{0.0, 0.0, 3.0, 0.2, 0.15}, {0.1, 0.05, 2.0, 0.9, 0.7}, {-0.8, 0.1, 2.5, 0.5, 0.3},
                              {0.2, -0.1, 4.0, 0.15, 0.2}};
  for (int pass = 0; pass < 8; ++pass) {
    CAPTURE(pass);
    const double* q = place[pass % 4];
    sheet(20, 16, q[0], q[1], q[2], q[3], q[4], &V, &T);
    if (pass % 2 == 1)  // culled passes: the other winding (front faces towards the camera)
      for (size_t k = 0; k < T.size(); k += 3) std::swap(T[k + 1], T[k + 2]);
    render::MeshView mv;
    mv.vertices = V.data(), mv.num_vertices = int(V.size() / 3), mv.triangles = T.data(), mv.num_triangles = int(T.size() / 3);
    render::RasterOptions o;
    o.cull_back_faces = pass % 2 == 1;
    ThreadPool* pl = pass >= 4 ? &pool : nullptr;
    REQUIRE(full.rasterize(cam, mv, o, pl).ok());
    REQUIRE(vp.rasterize(cam, mv, o, pl).ok());
    render::RasterOptions od = o;
    od.depth_only = true;
    REQUIRE(vp_depth.rasterize(cam, mv, od, pl).ok());
    CHECK(full.num_covered() > 100);
    CHECK(vp.num_covered() == full.num_covered());
    CHECK(vp_depth.num_covered() == full.num_covered());
    const render::Rasterizer::Viewport w = vp.viewport();
    CHECK(w.width > 0);
    CHECK(w.height > 0);
    if (pass % 4 != 1) CHECK(int64_t(w.width) * w.height < int64_t(kW) * kH / 2);  // only the large sheet fills the image
    int differ = 0, covered_outside = 0;
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) {
        const size_t p = size_t(y) * kW + x;
        const bool in = w.contains(x, y);
        const int32_t id = in ? vp.triangle_ids()[w.index(x, y)] : -1;
        covered_outside += !in && full.triangle_ids()[p] >= 0;
        differ += id != full.triangle_ids()[p];
        const float dv = vp.depth_at(x, y), dd = vp_depth.depth_at(x, y);
        differ += std::memcmp(&full.depth()[p], &dv, 4) != 0;
        differ += std::memcmp(&full.depth()[p], &dd, 4) != 0;
        if (in) differ += std::memcmp(full.barycentrics() + 3 * p, vp.barycentrics() + 3 * w.index(x, y), 12) != 0;
      }
    CHECK(covered_outside == 0);
    CHECK(differ == 0);
    CHECK(std::memcmp(full.vertex_visible(), vp.vertex_visible(), V.size() / 3) == 0);
    int a[4], b[4];
    full.covered_bounds(&a[0], &a[1], &a[2], &a[3]);
    vp.covered_bounds(&b[0], &b[1], &b[2], &b[3]);
    CHECK(std::memcmp(a, b, sizeof a) == 0);
  }
}

namespace {
// Resident bytes of this process now (/proc/self/statm, second field in pages).
int64_t resident_bytes() {
  std::ifstream f("/proc/self/statm");
  long long size = 0, res = 0;
  f >> size >> res;
  return f ? int64_t(res) * sysconf(_SC_PAGESIZE) : -1;
}
}  // namespace

TEST_CASE("ImageT::reserve: a 48 MB plan reads as zeros and becomes resident only where written") {
  const int64_t before = resident_bytes();
  REQUIRE(before > 0);
  ImageU8 img;
  img.reserve(4096, 4096, 3);  // 48 MiB planned
  const int64_t planned = resident_bytes();
  MESSAGE("resident after reserving 48 MiB: +" << (planned - before) / 1e6 << " MB");
#ifndef MTC_TEST_ASAN  // under ASan images come from calloc (core/zero_pages.h)
  CHECK(planned - before < (4 << 20));
#endif
  img.reset(512, 512, 3);  // a region's worth: 768 KiB written
  bool zero = true;
  for (size_t i = 0; i < img.size(); ++i) zero &= img.data()[i] == 0;
  CHECK(zero);
  for (size_t i = 0; i < img.size(); ++i) img.data()[i] = uint8_t(i * 7 + 1);
#ifndef MTC_TEST_ASAN
  const int64_t used = resident_bytes();
  CHECK(used - before >= int64_t(img.size()) - 4096);
  CHECK(used - before < int64_t(img.size()) + (4 << 20));
#endif
  const ImageU8 copy = img;  // copies keep the contents
  REQUIRE(copy.width() == 512);
  CHECK(std::memcmp(copy.data(), img.data(), img.size()) == 0);
  ImageF small(3, 2, 2);  // under the mmap size: calloc, zero as well
  bool small_zero = true;
  for (size_t i = 0; i < small.size(); ++i) small_zero &= small.data()[i] == 0.f;
  CHECK(small_zero);
}

namespace {
// Peak RSS (bytes) of one process running ARGS; -1 when it could not run or did not exit 0.
// A child forked from this test binary starts with the binary's resident pages counted in its
// high-water mark (Linux keeps the larger of the pre-exec and post-exec peaks), and after other
// test cases that is more than a capture's own peak. So a small python3 process (tools/deps.sh)
// forks the run and reports wait4's ru_maxrss of that grandchild, whose pre-exec copy is python's.
int64_t child_peak_rss(const std::vector<std::string>& args) {
  std::string cmd =
      "python3 -c 'import os, sys\n"
      "pid = os.fork()\n"
      "if pid == 0:\n"
      "    fd = os.open(os.devnull, os.O_WRONLY); os.dup2(fd, 1); os.dup2(fd, 2)\n"
      "    os.execv(sys.argv[1], sys.argv[1:])\n"
      "_, st, ru = os.wait4(pid, 0)\n"
      "print(ru.ru_maxrss if os.WIFEXITED(st) and os.WEXITSTATUS(st) == 0 else -1)'";
  for (const std::string& a : args) cmd += " '" + a + "'";
  int rc = -1;
  const std::string out = mtc_test::run_sh(cmd + " 2>&1", &rc);
  if (rc != 0) return -1;
  const long long kb = std::atoll(out.c_str());
  return kb > 0 ? int64_t(kb) * 1024 : -1;
}
}  // namespace

#ifndef MTC_TEST_ASAN
TEST_CASE("estimate_run_memory: above the measured peak RSS of a 640x480 capture (with and without stage 3, with --texture), and within 40 % of it") {
  // 3 frames of franck.mp4 scaled to 640x480 (ffmpeg, tools/deps.sh), one-person capture with
  // and without stage 3, each in its own child process. Stage 3's estimate bounds a person's
  // region of 150000 working px (113 B each); franck's is about 88000 at 640x480 (working scale
  // 2), so the estimate is about 7 MB over its peak by construction.
  const std::string mp4 = mtc_test::asset_path("franck.mp4");
  REQUIRE(!mp4.empty());
  char tmpl[] = "/tmp/mtc_test_mem_XXXXXX";
  REQUIRE(mkdtemp(tmpl) != nullptr);
  const std::string dir = tmpl, y4m = dir + "/f.y4m";
  int rc = 0;
  const std::string msg = mtc_test::run_sh("ffmpeg -loglevel error -nostdin -y -i '" + mp4 +
                                               "' -frames:v 3 -vf scale=640:480 -f yuv4mpegpipe -pix_fmt yuv420p '" +
                                               y4m + "'",
                                           &rc);
  REQUIRE_MESSAGE(rc == 0, "ffmpeg failed (tools/deps.sh installs it): " << msg);
  const std::string p = mtc_test::model_path("blazepose-full.mtcnet");
  REQUIRE(!p.empty());
  const std::string models = p.substr(0, p.rfind('/'));
  for (const int run : {0, 1, 2}) {  // stage 3; --no-track; stage 3 and --texture
    const bool track = run != 1, texture = run == 2;
    CAPTURE(track);
    CAPTURE(texture);
    // the one-person path, whose memory the estimate is (several people: docs/people.md)
    std::vector<std::string> args = {mtc_test::mtc_bin(), "capture", "--max-people", "1", y4m, "-o", dir + "/o", "--quiet",
                                     "--models", models};
    if (!track) args.push_back("--no-track");
    if (texture) args.push_back("--texture");
    const int64_t rss = child_peak_rss(args);
    REQUIRE(rss > 0);
    const capture::MemoryEstimate e = capture::estimate_run_memory(640, 480, false, track, true, false, texture);
    MESSAGE(std::string(texture ? "--texture" : track ? "stage 3" : "--no-track")
            << ": peak RSS " << rss / 1000000.0 << " MB, estimate " << e.total() / 1000000.0 << " MB");
    CHECK(uint64_t(rss) <= e.total());
    CHECK(double(e.total()) <= 1.4 * double(rss));
  }
  mtc_test::run_sh("rm -rf '" + dir + "'");
}
#endif

#ifndef MTC_TEST_ASAN
TEST_CASE("estimate_people_memory: above the measured peak RSS of --max-people 2 and 3 with that many people in view, and within 40 % of it") {
  // 3 frames at 640x480 of basketball1.png's left man (whole, head to feet) side by side with his
  // mirror image (2 people), or in three columns of 213 px (3 people), by ffmpeg's filters; stage
  // 3 on, 2 threads pipelined, as mtc capture runs them
  const std::string png = mtc_test::asset_path("basketball1.png");
  REQUIRE(!png.empty());
  const std::string p = mtc_test::model_path("body.mtcmodel");
  REQUIRE(!p.empty());
  const std::string models = p.substr(0, p.rfind('/'));
  mtc_test::TmpDir tmp;
  const struct {
    const char* filter;
    int people;
    bool texture;
  } clips[] = {{"crop=320:480:0:0,split[a][b];[b]hflip[c];[a][c]hstack", 2, false},
               {"crop=213:480:0:0,split=3[a][b][d];[b]hflip[c];[a][c][d]hstack=3,pad=640:480:0:0:0x808080", 3, false},
               {"crop=320:480:0:0,split[a][b];[b]hflip[c];[a][c]hstack", 2, true}};
  for (const auto& c : clips) {
    CAPTURE(c.people);
    CAPTURE(c.texture);
    const std::string y4m = tmp / ("p" + std::to_string(c.people) + ".y4m");
    int rc = 0;
    const std::string msg = mtc_test::run_sh("ffmpeg -loglevel error -nostdin -y -loop 1 -i '" + png +
                                                 "' -frames:v 3 -filter_complex '[0]format=rgb24," + c.filter +
                                                 ",format=yuv420p' -f yuv4mpegpipe '" + y4m + "'",
                                             &rc);
    REQUIRE_MESSAGE(rc == 0, "ffmpeg failed (tools/deps.sh installs it): " << msg);
    std::vector<std::string> args = {mtc_test::mtc_bin(), "capture", y4m, "-o", tmp / "o", "--quiet", "--max-people",
                                     std::to_string(c.people), "--models", models};
    if (c.texture) args.push_back("--texture");
    const int64_t rss = child_peak_rss(args);
    REQUIRE(rss > 0);
    {  // that the clip holds that many people: the run's "people" lines
      std::ifstream f(tmp / "o/params.jsonl");
      size_t most = 0;
      for (std::string l; std::getline(f, l);)
        if (l.find("\"people\":[") != std::string::npos) {
          const std::string ids = l.substr(l.find("\"people\":["));
          most = std::max<size_t>(most, ids.find(']') > 10 ? std::count(ids.begin(), ids.end(), ',') + 1 : 0);
        }
      REQUIRE(most == size_t(c.people));
    }
    const capture::MemoryEstimate e =
        capture::estimate_people_memory(640, 480, false, true, true, false, c.texture, c.people, 2);
    MESSAGE(c.people << " people" << std::string(c.texture ? " --texture" : "") << ": peak RSS " << rss / 1000000.0
                     << " MB, estimate " << e.total() / 1000000.0 << " MB");
    CHECK(uint64_t(rss) <= e.total());
    CHECK(double(e.total()) <= 1.4 * double(rss));
  }
}
#endif

TEST_CASE("estimate_people_memory: the one-person estimate plus MoveNet, and a person's part and a task's net buffers per extra person") {
  const capture::MemoryEstimate one = capture::estimate_run_memory(640, 480, false, true, true, false);
  const capture::MemoryEstimate p1 = capture::estimate_people_memory(640, 480, false, true, true, false, false, 1, 2);
  const capture::MemoryEstimate p2 = capture::estimate_people_memory(640, 480, false, true, true, false, false, 2, 2);
  const capture::MemoryEstimate p3 = capture::estimate_people_memory(640, 480, false, true, true, false, false, 3, 2);
  const capture::MemoryEstimate p3t1 = capture::estimate_people_memory(640, 480, false, true, false, false, false, 3, 1);
  const capture::MemoryEstimate p3x = capture::estimate_people_memory(640, 480, false, true, true, false, true, 3, 2);
  CHECK(p1.total() - p1.people == one.total());
  CHECK(p1.people > 0);
  // 2 threads pipelined: 2 concurrent stage-1 tasks, so the second person brings the second set
  CHECK(p2.people - p1.people > p3.people - p2.people);
  CHECK(p3t1.people - p1.people == 2 * (p3.people - p2.people));  // one task: the people's parts alone
  CHECK(p3x.texture > 0);
  CHECK(p3x.people > p3.people);
  // 1920x1080: a person's previous frame grows with the frame
  const capture::MemoryEstimate b3 = capture::estimate_people_memory(1920, 1080, false, true, true, false, false, 3, 2);
  CHECK(b3.people > p3.people);
}

TEST_CASE("estimate_run_memory: stage 3's region part stops growing with the frame at the working-resolution bound") {
  const capture::MemoryEstimate a = capture::estimate_run_memory(640, 480, false, true, true, false);
  const capture::MemoryEstimate b = capture::estimate_run_memory(1920, 1080, false, true, true, false);
  const capture::MemoryEstimate n = capture::estimate_run_memory(1920, 1080, false, false, true, false);
  CHECK(n.stage3 == 0);
  CHECK(b.fixed == a.fixed);
  // 6.75x the pixels; the rasterizers and the flow are bounded by work_max_roi_px (150000 working
  // px) at both sizes, so only the frame-sized images (7.5 B/px with the previous frame) grow.
  const double grow = double(b.stage3) - double(a.stage3), px = 1920.0 * 1080 - 640.0 * 480;
  CHECK(grow > 7 * px);
  CHECK(grow < 9 * px);
  CHECK(double(b.stage3) < 1.5 * double(a.stage3));
}
