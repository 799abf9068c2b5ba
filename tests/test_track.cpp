// tests/test_track.cpp — stage 3 refinement (track/refine.h) on synthetic frames with ground truth:
// the body model, its UV atlas painted with a procedural pattern (value noise + checker), is
// rendered over a real photo at known poses; the tracker gets a jittered stage-2 estimate and
// must bring the mesh back towards the truth.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

#include "core/prng.h"
#include <doctest/doctest.h>
#include "io/image_codec.h"
#include "model/body_model.h"
#include "render/raster.h"
#include "render/texture.h"
#include "support.h"
#include "track/refine.h"

using namespace mtc;

namespace {

constexpr int kW = 240, kH = 320, kAtlas = 512;

struct Noise2 {  // smooth value noise, 3 octaves, deterministic
  std::vector<double> g[3];
  int n[3] = {0, 0, 0};
  explicit Noise2(uint64_t seed) {
    Prng rng(seed);
    const int sizes[3] = {17, 41, 97};
    for (int o = 0; o < 3; ++o) {
      n[o] = sizes[o];
      g[o].resize(size_t(n[o]) * n[o]);
      for (double& v : g[o]) v = rng.uniform();
    }
  }
  double at(double u, double v) const {
    double s = 0, amp = 0.5, tot = 0;
    for (int o = 0; o < 3; ++o, amp *= 0.7) {
      const double x = std::clamp(u, 0.0, 1.0) * (n[o] - 1), y = std::clamp(v, 0.0, 1.0) * (n[o] - 1);
      const int x0 = std::min(int(x), n[o] - 2), y0 = std::min(int(y), n[o] - 2);
      const double ax = x - x0, ay = y - y0;
      const double* G = g[o].data();
      const double top = (1 - ax) * G[y0 * n[o] + x0] + ax * G[y0 * n[o] + x0 + 1];
      const double bot = (1 - ax) * G[(y0 + 1) * n[o] + x0] + ax * G[(y0 + 1) * n[o] + x0 + 1];
      s += amp * ((1 - ay) * top + ay * bot);
      tot += amp;
    }
    return s / tot;
  }
};

// The scene: model, texture mapper with the procedural atlas, background photo.
struct Scene {
  model::BodyModel model;
  model::Evaluator ev;
  render::Rasterizer raster;
  render::TextureMapper mapper;
  render::TextureAtlas atlas;
  ImageU8 background;
  std::vector<float> uv;
  std::vector<double> verts;
  PinholeCamera cam = PinholeCamera::default_for(kW, kH);

  bool init() {
    const std::string path = mtc_test::model_path("body.mtcmodel");
    if (path.empty()) return false;
    Status st = model::BodyModel::load_file(path, &model);
    if (!st.ok()) {
      FAIL(st.message());
      return false;
    }
    REQUIRE(ev.init(&model).ok());
    REQUIRE(raster.init(kW, kH, model.num_vertices()).ok());
    uv.resize(2 * size_t(model.num_uvs()));
    for (int i = 0; i < model.num_uvs(); ++i) {
      uv[2 * i] = model.uvs()[2 * i];
      uv[2 * i + 1] = 1.0f - model.uvs()[2 * i + 1];
    }
    REQUIRE(mapper.init(kAtlas, kAtlas, 3, model.num_triangles(), model.triangles(), model.num_vertices(),
                        render::UvView{uv.data(), model.num_uvs(), model.triangle_uvs()})
                .ok());
    mapper.make_atlas(&atlas);
    const Noise2 nr(21), ng(22), nb(23);
    for (int y = 0; y < kAtlas; ++y)
      for (int x = 0; x < kAtlas; ++x) {
        const double u = (x + 0.5) / kAtlas, v = (y + 0.5) / kAtlas;
        const double check = (((x / 16) + (y / 16)) & 1) ? 40.0 : -40.0;  // clothing checker
        atlas.color.at(x, y, 0) = float(std::clamp(200 * nr.at(u, v) + check, 0.0, 255.0));
        atlas.color.at(x, y, 1) = float(std::clamp(200 * ng.at(u, v) + check, 0.0, 255.0));
        atlas.color.at(x, y, 2) = float(std::clamp(200 * nb.at(u, v) - check, 0.0, 255.0));
        atlas.valid.at(x, y) = 1;
      }
    // Background: a real photo (fixtures/images/astronaut.png), resampled to kW x kH.
    ImageU8 photo;
    st = io::read_image(mtc_test::repo_path("fixtures/images/astronaut.png"), &photo);
    if (!st.ok()) {
      FAIL(st.message());
      return false;
    }
    background.reset(kW, kH, 3);
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) {
        const int sx = std::min(photo.width() - 1, x * photo.width() / kW);
        const int sy = std::min(photo.height() - 1, y * photo.height() / kH);
        for (int c = 0; c < 3; ++c) background.at(x, y, c) = photo.at(sx, sy, std::min(c, photo.channels() - 1));
      }
    verts.resize(3 * size_t(model.num_vertices()));
    return true;
  }
  render::MeshView mesh() const {
    return render::MeshView{verts.data(), model.num_vertices(), model.triangles(), model.num_triangles()};
  }
  void render_frame(const model::Params& p, ImageU8* out) {
    ev.vertices(p, verts.data(), nullptr, 0, nullptr);
    REQUIRE(raster.rasterize(cam, mesh()).ok());
    REQUIRE(mapper.render(raster, atlas, &background, out, nullptr).ok());
  }
  // Mean / max distance (px) between the projections of the vertices at EST and at TRUTH, over
  // the vertices visible at TRUTH; also the mean 3D vertex distance (mm).
  void compare(const model::Params& est, const model::Params& truth, double* mean_px, double* mean_mm) {
    std::vector<double> vt(verts.size()), ve(verts.size());
    ev.vertices(truth, vt.data(), nullptr, 0, nullptr);
    verts = vt;
    REQUIRE(raster.rasterize(cam, mesh()).ok());
    ev.vertices(est, ve.data(), nullptr, 0, nullptr);
    double s = 0, s3 = 0;
    int n = 0;
    for (int i = 0; i < model.num_vertices(); ++i) {
      if (!raster.vertex_visible()[i]) continue;
      double a[2], b[2];
      cam.project(&vt[3 * i], a);
      cam.project(&ve[3 * i], b);
      s += std::hypot(a[0] - b[0], a[1] - b[1]);
      s3 += std::sqrt((vt[3 * i] - ve[3 * i]) * (vt[3 * i] - ve[3 * i]) +
                      (vt[3 * i + 1] - ve[3 * i + 1]) * (vt[3 * i + 1] - ve[3 * i + 1]) +
                      (vt[3 * i + 2] - ve[3 * i + 2]) * (vt[3 * i + 2] - ve[3 * i + 2]));
      ++n;
    }
    REQUIRE(n > 100);
    *mean_px = s / n;
    *mean_mm = 1000 * s3 / n;
  }
};

// Ground-truth pose of frame k: standing, arms lowered a bit, elbows bent, moving slowly.
model::Params truth_pose(int k) {
  model::Params p;
  p.t[0] = 0.0 + 0.008 * k;
  p.t[1] = 0.05 - 0.004 * k;
  p.t[2] = 3.0;
  p.theta[0][1] = 0.15 + 0.03 * k;  // turn about the vertical axis
  p.theta[model::kShoulderL][2] = -0.4 - 0.03 * k;
  p.theta[model::kShoulderR][2] = 0.4 + 0.02 * k;
  p.theta[model::kElbowL][1] = 0.5 + 0.04 * k;
  p.theta[model::kElbowR][1] = -0.4 - 0.03 * k;
  p.theta[model::kKneeL][0] = 0.1 + 0.02 * k;
  p.theta[model::kSpine2][0] = 0.05 * k;
  return p;
}

// Stage 2's estimate: the truth with t offset by ~1.5 cm and 1.5 degree noise on the body θ.
model::Params jittered(const model::Params& truth, uint64_t seed) {
  Prng rng(seed);
  model::Params p = truth;
  const double dt[3] = {0.015, -0.012, 0.01};
  for (int a = 0; a < 3; ++a) p.t[a] += dt[a] * (rng.uniform() < 0.5 ? -1 : 1);
  const double sd = 1.5 * M_PI / 180;
  for (int j = 0; j < model::kNumBodyJoints; ++j)
    for (int a = 0; a < 3; ++a) p.theta[j][a] += sd * rng.normal();
  return p;
}

}  // namespace

TEST_SUITE("track") {

TEST_CASE("refinement pulls a jittered stage-2 estimate towards the rendered truth") {
  Scene sc;
  if (!sc.init()) return;
  track::Tracker tracker;
  REQUIRE(tracker.init(&sc.model, sc.cam, kW, kH).ok());

  // Recursion over 4 frames: frame 0 is known exactly (Ψ_0^+ = truth), frames 1..3 start from a
  // jittered stage-2 estimate and are refined against the previous refined frame.
  constexpr int kFrames = 4;
  ImageU8 frames[kFrames];
  for (int k = 0; k < kFrames; ++k) sc.render_frame(truth_pose(k), &frames[k]);
  model::Params prev_plus = truth_pose(0);
  double sum_before = 0, sum_after = 0;
  for (int k = 1; k < kFrames; ++k) {
    const model::Params gt = truth_pose(k), stage2 = jittered(gt, 100 + k);
    model::Params plus;
    track::TrackReport rep;
    REQUIRE(tracker.refine(frames[k - 1], prev_plus, frames[k], stage2, nullptr, &plus, &rep).ok());
    double b_px, b_mm, a_px, a_mm;
    sc.compare(stage2, gt, &b_px, &b_mm);
    sc.compare(plus, gt, &a_px, &a_mm);
    // Where the limit lies: the flow destinations of the last round against the true projections.
    std::vector<double> vt(3 * size_t(sc.model.num_vertices())), derr;
    sc.ev.vertices(gt, vt.data(), nullptr, 0, nullptr);
    for (int i = 0; i < tracker.num_tex_vertices(); ++i) {
      double uv[2];
      sc.cam.project(&vt[3 * size_t(tracker.tex_vertex_ids()[i])], uv);
      derr.push_back(std::hypot(uv[0] - tracker.tex_destinations()[2 * i], uv[1] - tracker.tex_destinations()[2 * i + 1]));
    }
    std::sort(derr.begin(), derr.end());
    MESSAGE("frame " << k << ": flow destinations vs true projections: median " << derr[derr.size() / 2] << " px, 90th pct "
                     << derr[derr.size() * 9 / 10] << " px");
    MESSAGE("frame " << k << ": visible " << rep.visible << ", flow kept " << rep.flow_kept << ", F_tex vertices "
                     << rep.tex_vertices << ", LM " << std::string(fit::termination_name(rep.lm.termination)) << " after "
                     << rep.lm.iterations << " its, cost " << rep.lm.initial_cost << " -> " << rep.lm.final_cost
                     << "; mean vertex reprojection error vs truth " << b_px << " px (" << b_mm << " mm 3D) jittered -> "
                     << a_px << " px (" << a_mm << " mm) refined");
    CHECK(rep.refined);
    CHECK(rep.tex_vertices > 200);
    CHECK(a_px < b_px);  // the brief's criterion: closer to the truth than the jittered input
    sum_before += b_px;
    sum_after += a_px;
    prev_plus = plus;
  }
  MESSAGE("mean over frames 1.." << kFrames - 1 << ": " << sum_before / (kFrames - 1) << " px jittered, "
                                 << sum_after / (kFrames - 1) << " px refined");
}

TEST_CASE("refinement with body POF observations; no allocation per frame") {
  Scene sc;
  if (!sc.init()) return;
  track::Tracker tracker;
  REQUIRE(tracker.init(&sc.model, sc.cam, kW, kH).ok());
  ImageU8 f0, f1;
  const model::Params g0 = truth_pose(0), g1 = truth_pose(1), stage2 = jittered(g1, 7);
  sc.render_frame(g0, &f0);
  sc.render_frame(g1, &f1);

  // Part orientations measured on the truth with 3 degree noise.
  const std::vector<model::Part>& bp = sc.model.body_parts();
  const int np = int(bp.size());
  REQUIRE(np > 0);
  std::vector<int> ids(2 * np);
  for (int q = 0; q < np; ++q) {
    ids[2 * q] = bp[q].parent_kp;
    ids[2 * q + 1] = bp[q].child_kp;
  }
  std::vector<double> kp(3 * ids.size());
  sc.ev.keypoints(g1, ids.data(), int(ids.size()), kp.data(), nullptr);
  std::vector<double> dir(3 * np), conf(np, 1.0);
  Prng rng(5);
  for (int q = 0; q < np; ++q) {
    double d[3], L = 0;
    for (int k = 0; k < 3; ++k) {
      d[k] = kp[3 * (2 * q + 1) + k] - kp[3 * (2 * q) + k];
      L += d[k] * d[k];
    }
    L = std::sqrt(L);
    for (int k = 0; k < 3; ++k) dir[3 * q + k] = d[k] / L + 0.05 * rng.normal();
  }
  track::PartObservations parts;
  parts.dir = reinterpret_cast<const double(*)[3]>(dir.data());
  parts.conf = conf.data();
  parts.num_parts = np;

  model::Params plus;
  track::TrackReport rep;
  REQUIRE(tracker.refine(f0, g0, f1, stage2, &parts, &plus, &rep).ok());  // warm-up
  double ms = 0;
  {
    mtc_test::AllocCounter alloc;
    const auto t0 = std::chrono::steady_clock::now();
    const Status st = tracker.refine(f0, g0, f1, stage2, &parts, &plus, &rep);
    ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const uint64_t allocs = alloc.count();
    REQUIRE(st.ok());
    // Status::prepend(const char*) builds its message only on failure, so nothing allocates.
    CHECK(allocs == 0);
  }
  MESSAGE("one refine() at " << kW << "x" << kH << ", 1 thread, " << track::TrackOptions().rounds << " rounds: " << ms
                             << " ms (shared, loaded machine)");
  double b_px, b_mm, a_px, a_mm;
  sc.compare(stage2, g1, &b_px, &b_mm);
  sc.compare(plus, g1, &a_px, &a_mm);
  MESSAGE("with " << rep.pof_parts << " POF parts: LM " << std::string(fit::termination_name(rep.lm.termination)) << ", "
                  << b_px << " px (" << b_mm << " mm) jittered -> " << a_px << " px (" << a_mm << " mm) refined");
  CHECK(rep.pof_parts == np);
  CHECK(rep.refined);
  CHECK(a_px < b_px);

  // Bad input: a frame of the wrong size is refused with a message naming it.
  ImageU8 small(kW / 2, kH / 2, 3);
  Status st = tracker.refine(f0, g0, small, stage2, nullptr, &plus, nullptr);
  CHECK(!st.ok());
  CHECK(st.message().find("current frame") != std::string::npos);
}

}  // TEST_SUITE
