// tests/test_track.cpp — stage 3 refinement (track/tracker.h) on synthetic frames with ground truth:
// the body model, its UV atlas painted with a procedural pattern (value noise + checker), is
// rendered over a real photo at known poses; the tracker gets a jittered stage-2 estimate and
// must bring the mesh back towards the truth.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <map>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>
#include <cmath>
#include <utility>
#include <vector>

#include "render/value_noise.h"
#include "core/prng.h"
#include "fit/model_source.h"
#include <doctest/doctest.h>
#include "io/image_codec.h"
#include "model/body_model.h"
#include "render/raster.h"
#include "render/texture.h"
#include "support.h"
#include "track/tracker.h"

using namespace mtc;

namespace {

constexpr int kW = 240, kH = 320, kAtlas = 512;


// The scene: model, texture mapper with the procedural atlas, background photo.
struct Scene {
  model::BodyModel model;
  model::Evaluator ev;
  fit::ModelSource src;  // the stage-2 layout the tracker's observations use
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
    REQUIRE(src.init(&model).ok());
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
    const render::ValueNoise nr(21, 17, 41, 97), ng(22, 17, 41, 97), nb(23, 17, 41, 97);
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

// Stage-2 style observations of the truth PSI in the ModelSource layout: every part's orientation
// with noise DIR_SD (per component, then renormalised), every face keypoint projected with
// PX_SD pixel noise (every keypoint's 2D position is filled); confidence 1.
void observe(Scene& sc, const model::Params& psi, double dir_sd, double px_sd, uint64_t seed, fit::FitFrame* f) {
  const fit::Layout& L = sc.src.layout();
  std::vector<double> flat(L.num_params(), 0.0), X(3 * size_t(L.num_keypoints));
  for (int j = 0; j < model::kNumJoints; ++j)
    for (int a = 0; a < 3; ++a) flat[3 * j + a] = psi.theta[j][a];
  for (int k = 0; k < L.num_shape; ++k) flat[L.col_phi(k)] = psi.phi[k];
  for (int k = 0; k < L.num_expr; ++k) flat[L.col_sigma(k)] = psi.sigma[k];
  for (int a = 0; a < 3; ++a) flat[L.col_t() + a] = psi.t[a];
  std::vector<int> ids(L.num_keypoints);
  for (int k = 0; k < L.num_keypoints; ++k) ids[k] = k;
  sc.src.keypoints(flat.data(), ids.data(), L.num_keypoints, X.data(), nullptr);
  Prng rng(seed);
  *f = fit::FitFrame();
  for (int p = 0; p < L.num_parts; ++p) {
    const int a = L.parts[p].parent_kp, b = L.parts[p].child_kp;
    double d[3], n = 0;
    for (int k = 0; k < 3; ++k) d[k] = X[3 * b + k] - X[3 * a + k] + 0;
    for (int k = 0; k < 3; ++k) n += d[k] * d[k];
    n = std::sqrt(n);
    if (n < 1e-6) continue;
    for (int k = 0; k < 3; ++k) f->dir[p][k] = d[k] / n + dir_sd * rng.normal();
    f->dir_conf[p] = 1;
  }
  for (int k = 0; k < L.num_keypoints; ++k) {
    double uv[2];
    sc.cam.project(&X[3 * k], uv);
    f->kp[k][0] = uv[0] + px_sd * rng.normal();
    f->kp[k][1] = uv[1] + px_sd * rng.normal();
    f->kp_conf[k] = 1;
  }
}

using mtc_test::run_sh;

// key=value pairs of the RESULT line of tools/track_eval.
std::map<std::string, double> result_line(const std::string& out) {
  std::map<std::string, double> kv;
  const size_t at = out.find("RESULT ");
  if (at == std::string::npos) return kv;
  std::istringstream ss(out.substr(at + 7, out.find('\n', at) - at - 7));
  std::string tok;
  while (ss >> tok) {
    const size_t eq = tok.find('=');
    if (eq != std::string::npos) kv[tok.substr(0, eq)] = std::atof(tok.c_str() + eq + 1);
  }
  return kv;
}

}  // namespace

TEST_SUITE("track") {

TEST_CASE("refinement pulls a jittered stage-2 estimate towards the rendered truth") {
  Scene sc;
  if (!sc.init()) return;
  track::Tracker tracker;
  REQUIRE(tracker.init(&sc.model, sc.src.layout(), sc.cam, kW, kH).ok());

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
  REQUIRE(tracker.init(&sc.model, sc.src.layout(), sc.cam, kW, kH).ok());
  ImageU8 f0, f1;
  const model::Params g0 = truth_pose(0), g1 = truth_pose(1), stage2 = jittered(g1, 7);
  sc.render_frame(g0, &f0);
  sc.render_frame(g1, &f1);

  fit::FitFrame obs;
  observe(sc, g1, 0.05, 1.0, 5, &obs);
  const fit::Layout& L = sc.src.layout();
  model::Params plus;
  track::TrackReport rep;
  REQUIRE(tracker.refine(f0, g0, f1, stage2, &obs, &plus, &rep).ok());  // warm-up
  double ms = 0;
  {
    mtc_test::AllocCounter alloc;
    const auto t0 = std::chrono::steady_clock::now();
    const Status st = tracker.refine(f0, g0, f1, stage2, &obs, &plus, &rep);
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
  MESSAGE("with " << rep.pof_parts << " POF parts, " << rep.face_points << " face points: LM " << std::string(fit::termination_name(rep.lm.termination)) << ", "
                  << b_px << " px (" << b_mm << " mm) jittered -> " << a_px << " px (" << a_mm << " mm) refined");
  int np = 0, nface = 0;
  const bool hands = track::TrackOptions().free_hands;  // false (default): no hand POF, hands' θ fixed
  for (int p = 0; p < L.num_parts; ++p)
    np += obs.dir_conf[p] > 0 && (hands || (L.parts[p].group != fit::Group::kHandL && L.parts[p].group != fit::Group::kHandR));
  for (int k = 0; k < L.num_keypoints; ++k) nface += L.kp_group[k] == fit::Group::kFace && obs.kp_conf[k] > 0;
  CHECK(rep.pof_parts == np);
  CHECK(rep.face_points == nface);
  int nfree = 0;  // body joints, and (free_hands) every hand joint that moves a keypoint (both hands observed)
  for (int j = 0; j < model::kNumJoints; ++j) nfree += j < model::kNumBodyJoints || (hands && L.joint_stage[j] >= 0);
  CHECK(rep.free_params == 3 * nfree + 3);
  CHECK(rep.refined);
  CHECK(a_px < b_px);

  // Threads: the same refine() on a pool of 2 (texture bands, flow bands, LM tasks) gives the same
  // bytes: the task boundaries do not depend on the thread count.
  {
    ThreadPool pool(2);
    track::Tracker tp;
    REQUIRE(tp.init(&sc.model, sc.src.layout(), sc.cam, kW, kH, track::TrackOptions(), &pool).ok());
    model::Params plus2;
    track::TrackReport rep2;
    REQUIRE(tp.refine(f0, g0, f1, stage2, &obs, &plus2, &rep2).ok());
    CHECK(std::memcmp(&plus2, &plus, sizeof(plus)) == 0);
    CHECK(rep2.lm_iterations == rep.lm_iterations);
    CHECK(std::memcmp(tp.synthetic().data(), tracker.synthetic().data(), tracker.synthetic().size()) == 0);
  }

  // round1_max_iterations caps round 1's LM only; round 2 keeps lm.max_iterations.
  {
    track::TrackOptions o;
    o.round1_max_iterations = 2;
    track::Tracker tc;
    REQUIRE(tc.init(&sc.model, sc.src.layout(), sc.cam, kW, kH, o).ok());
    model::Params plus3;
    track::TrackReport rep3;
    REQUIRE(tc.refine(f0, g0, f1, stage2, &obs, &plus3, &rep3).ok());
    MESSAGE("LM iterations over " << o.rounds << " rounds: " << rep.lm_iterations << " (default), " << rep3.lm_iterations
                                  << " (round 1 capped at 2; last round " << rep3.lm.iterations << ")");
    REQUIRE(o.rounds == 2);
    CHECK(rep3.lm_iterations - rep3.lm.iterations <= 2);  // o.rounds == 2: the difference is round 1's
    CHECK(rep3.lm_iterations < rep.lm_iterations);
  }

  // Bad input: a frame of the wrong size is refused with a message naming it.
  ImageU8 small(kW / 2, kH / 2, 3);
  Status st = tracker.refine(f0, g0, small, stage2, nullptr, &plus, nullptr);
  CHECK(!st.ok());
  CHECK(st.message().find("current frame") != std::string::npos);
}

namespace {
// The Jacobian test's problem, built once for all its subcases (doctest runs a test case once per
// subcase): one refine() with every term on, the dense J at an x off the optimum, and its central
// differences (step 1e-6 rad / m).
struct JacobianFixture {
  Scene sc;
  track::TrackOptions to;
  track::Tracker tracker;
  ImageU8 f0, f1;
  model::Params g0, g1, plus;
  fit::FitFrame obs;
  track::TrackReport rep;
  int m = 0, n = 0;
  std::vector<double> x, r, J, Jn;
  bool built = false, ok = false;

  bool build() {
    if (!sc.init()) return false;
    to.rounds = 1;
    to.w_2d_body = 0.5;  // the optional anchor follows the F^F rows
    to.w_dz_rel = 2.5;   // the optional pelvis-relative depth rows follow the F_dz rows
    to.w_stage2 = 3;     // then the stage-2 joint anchor rows
    to.w_dxy_unseen = 50, to.min_joint_evidence = 1 << 20;  // every joint "unseen": all smoothness rows
    to.free_hands = true;    // the hands' joints free too: their blocks are checked as well
    to.w_theta_prior = 700;  // the θ prior rows last (a weight other than the default's)
    REQUIRE(tracker.init(&sc.model, sc.src.layout(), sc.cam, kW, kH, to).ok());
    g0 = truth_pose(0), g1 = truth_pose(1);
    // Fingers bent, a non-zero shape and expression, so every term has non-trivial derivatives.
    for (int j = model::kNumBodyJoints; j < model::kNumJoints; ++j) g1.theta[j][0] = 0.2 + 0.01 * j, g1.theta[j][2] = 0.1;
    g0.phi[0] = g1.phi[0] = 0.5;
    g1.sigma[0] = 0.3;
    sc.render_frame(g0, &f0);
    sc.render_frame(g1, &f1);
    observe(sc, g1, 0.05, 1.0, 9, &obs);
    REQUIRE(tracker.refine(f0, g0, f1, jittered(g1, 3), &obs, &plus, &rep).ok());
    REQUIRE(rep.refined);
    m = tracker.last_num_residuals(), n = tracker.last_num_parameters();
    REQUIRE(n == rep.free_params);
    REQUIRE(n > 3 * model::kNumBodyJoints + 3);  // the hand joints are free
    x.resize(n), r.resize(m), J.resize(size_t(m) * n), Jn.resize(size_t(m) * n);
    tracker.pack(plus, x.data());
    for (int c = 0; c < n; ++c) x[c] += 0.01 * std::sin(1.3 * c);  // off the optimum
    REQUIRE(tracker.evaluate_last(x.data(), r.data(), J.data()));
    const double h = 1e-6;
    std::vector<double> rp(m), rm(m);
    for (int c = 0; c < n; ++c) {
      std::vector<double> xp = x, xm = x;
      xp[c] += h, xm[c] -= h;
      REQUIRE(tracker.evaluate_last(xp.data(), rp.data(), nullptr));
      REQUIRE(tracker.evaluate_last(xm.data(), rm.data(), nullptr));
      for (int i = 0; i < m; ++i) Jn[size_t(i) * n + c] = (rp[i] - rm[i]) / (2 * h);
    }
    return true;
  }
  // The rows each term must have, from the report (independent of the tracker's row list).
  int expected_rows(track::Term t) const {
    switch (t) {
      case track::Term::kTexture: return 2 * rep.tex_vertices;
      case track::Term::kDepth: return model::kNumBodyJoints;
      case track::Term::kDepthRelative: return model::kNumBodyJoints - 1;
      case track::Term::kStage2Pull: return 3 * model::kNumBodyJoints;
      case track::Term::kUnseen: return 3 * rep.unseen_joints;
      case track::Term::kPof: return 3 * rep.pof_parts;
      case track::Term::kFace: return 2 * rep.face_points;
      case track::Term::kBody2d: return 2 * rep.body_points;
      case track::Term::kThetaPrior: return 3 * tracker.num_free_joints();
    }
    return -1;
  }
};
}  // namespace

// The working resolution (TrackOptions::work_max_roi_px): the scene's frames with every pixel
// repeated 2 x 2 and the camera's intrinsics doubled are, area-averaged by 2 with the intrinsics
// halved, exactly the original frames and camera. So a tracker on the doubled frames that picks
// working scale 2 must draw the original run's synthetic image and find its flow destinations,
// times 2 in the doubled frame's pixels (fb_max_error_px doubled too: it is in frame pixels).
TEST_CASE("working resolution: a 2x2-repeated frame at scale 2 gives the frame's own synthetic image and flow") {
  Scene sc;
  if (!sc.init()) return;
  ImageU8 f0, f1, d0, d1;
  const model::Params g0 = truth_pose(0), g1 = truth_pose(1), stage2 = jittered(g1, 7);
  sc.render_frame(g0, &f0);
  sc.render_frame(g1, &f1);
  for (auto [src, dst] : {std::pair<ImageU8*, ImageU8*>{&f0, &d0}, {&f1, &d1}}) {
    dst->reset(2 * kW, 2 * kH, 3);
    for (int y = 0; y < 2 * kH; ++y)
      for (int x = 0; x < 2 * kW; ++x)
        for (int c = 0; c < 3; ++c) dst->at(x, y, c) = src->at(x / 2, y / 2, c);
  }
  const PinholeCamera cam2 = PinholeCamera::default_for(2 * kW, 2 * kH);
  track::TrackOptions o;
  o.rounds = 1;
  o.work_max_roi_px = 40000;  // the person's region: about 25000 px in the scene, 69000 doubled
  track::TrackOptions o2 = o;
  o2.flow.fb_max_error_px = 2 * o.flow.fb_max_error_px;
  track::Tracker t1, t2;
  REQUIRE(t1.init(&sc.model, sc.src.layout(), sc.cam, kW, kH, o).ok());
  REQUIRE(t2.init(&sc.model, sc.src.layout(), cam2, 2 * kW, 2 * kH, o2).ok());
  model::Params p1, p2;
  track::TrackReport r1, r2;
  REQUIRE(t1.refine(f0, g0, f1, stage2, nullptr, &p1, &r1).ok());
  REQUIRE(t2.refine(d0, g0, d1, stage2, nullptr, &p2, &r2).ok());
  REQUIRE(r1.work_scale == 1);
  REQUIRE(r2.work_scale == 2);
  CHECK(r2.half_res_flows == 1);
  CHECK(r1.half_res_flows == 0);
  REQUIRE(t2.synthetic().width() == kW);
  REQUIRE(t2.synthetic().height() == kH);
  CHECK(std::memcmp(t2.synthetic().data(), t1.synthetic().data(), t1.synthetic().size()) == 0);
  CHECK(r2.visible == r1.visible);
  CHECK(r2.flow_kept == r1.flow_kept);
  REQUIRE(t2.num_tex_vertices() == t1.num_tex_vertices());
  REQUIRE(t1.num_tex_vertices() > 200);
  int same_ids = 0, doubled = 0;
  for (int i = 0; i < t1.num_tex_vertices(); ++i) {
    same_ids += t2.tex_vertex_ids()[i] == t1.tex_vertex_ids()[i];
    doubled += t2.tex_destinations()[2 * i] == 2 * t1.tex_destinations()[2 * i] &&
               t2.tex_destinations()[2 * i + 1] == 2 * t1.tex_destinations()[2 * i + 1];
  }
  CHECK(same_ids == t1.num_tex_vertices());
  CHECK(doubled == t1.num_tex_vertices());
  // The refit at scale 2 (F_tex in the doubled frame's pixels) still moves towards the truth.
  double b_px, b_mm, a_px, a_mm;
  sc.compare(stage2, g1, &b_px, &b_mm);
  sc.compare(p2, g1, &a_px, &a_mm);
  MESSAGE("scale 2 on the doubled frame: " << b_px << " px jittered -> " << a_px << " px refined (original frame px)");
  CHECK(r2.refined);
  CHECK(a_px < b_px);
  // At scale 2: no allocation in refine(), and the same bytes on a pool of 2 (the working images
  // are made in two fixed tasks).
  {
    mtc_test::AllocCounter alloc;
    const Status st = t2.refine(d0, g0, d1, stage2, nullptr, &p2, &r2);
    const uint64_t allocs = alloc.count();
    REQUIRE(st.ok());
    CHECK(allocs == 0);
  }
  // The previous frame kept at the working resolution (Tracker::keep, what mtc capture holds): at
  // the scale the current frame takes, or finer, refine() gives the same bytes as from the whole
  // previous frame; kept coarser, it works at the kept scale.
  {
    track::KeptFrame kept;
    kept.reserve(2 * kW, 2 * kH);
    REQUIRE(t2.keep(d0, &g0, &kept).ok());
    CHECK(kept.scale == 2);
    CHECK(kept.image.width() == kW);
    model::Params pk;
    track::TrackReport rk;
    {
      mtc_test::AllocCounter alloc;
      const Status st = t2.refine(kept, g0, d1, stage2, nullptr, &pk, &rk);
      const Status st2 = t2.keep(d1, nullptr, &kept);  // the working copy of d1 from this refine()
      const uint64_t allocs = alloc.count();
      REQUIRE(st.ok());
      REQUIRE(st2.ok());
      CHECK(allocs == 0);
    }
    CHECK(rk.work_scale == 2);
    CHECK(std::memcmp(&pk, &p2, sizeof(pk)) == 0);
    // keep() of d1 is its area average by 2, i.e. f1
    CHECK(kept.scale == 2);
    CHECK(kept.image.size() == f1.size());
    CHECK(std::memcmp(kept.image.data(), f1.data(), f1.size()) == 0);
    model::Params far = g0;  // 3 m further: a small region, kept whole
    far.t[2] += 3;
    REQUIRE(t2.keep(d0, &far, &kept).ok());
    CHECK(kept.scale == 1);
    REQUIRE(t2.refine(kept, g0, d1, stage2, nullptr, &pk, &rk).ok());
    CHECK(rk.work_scale == 2);
    CHECK(std::memcmp(&pk, &p2, sizeof(pk)) == 0);
    model::Params near = g0;  // 1.5 m closer: a region over the bound even at scale 2
    near.t[2] -= 1.5;
    REQUIRE(t2.keep(d0, &near, &kept).ok());
    CHECK(kept.scale == 4);
    REQUIRE(t2.refine(kept, g0, d1, stage2, nullptr, &pk, &rk).ok());
    CHECK(rk.work_scale == 4);
    CHECK(t2.synthetic().width() == kW / 2);
    kept.scale = 3;
    CHECK_FALSE(t2.refine(kept, g0, d1, stage2, nullptr, &pk, &rk).ok());
  }
  ThreadPool pool(2);
  track::Tracker tp;
  REQUIRE(tp.init(&sc.model, sc.src.layout(), cam2, 2 * kW, 2 * kH, o2, &pool).ok());
  model::Params pp;
  track::TrackReport rp;
  REQUIRE(tp.refine(d0, g0, d1, stage2, nullptr, &pp, &rp).ok());
  CHECK(rp.work_scale == 2);
  CHECK(std::memcmp(&pp, &p2, sizeof(pp)) == 0);
}

TEST_CASE("every analytic Jacobian block of Eq. 3.16 matches central finite differences") {
  static JacobianFixture fx;
  if (!fx.built) {
    fx.built = true;
    fx.ok = fx.build();
  }
  if (!fx.ok) return;  // no model (or the build failed above, reported there)
  Scene& sc = fx.sc;
  const track::TrackOptions& to = fx.to;
  track::Tracker& tracker = fx.tracker;
  const track::TrackReport& rep = fx.rep;
  const int m = fx.m, n = fx.n;
  const std::vector<double>& x = fx.x;
  const std::vector<double>& r = fx.r;
  const std::vector<double>& J = fx.J;

  // The term list's rows: each term where the report says, in the list's order, covering r.
  {
    int row = 0;
    for (int t = 0; t < track::kNumTerms; ++t) {
      CHECK(tracker.term_first_row(track::Term(t)) == row);
      CHECK(tracker.term_rows(track::Term(t)) == fx.expected_rows(track::Term(t)));
      row += fx.expected_rows(track::Term(t));
    }
    REQUIRE(row == m);
    REQUIRE(rep.unseen_joints == model::kNumBodyJoints - 1);
    REQUIRE(rep.pof_parts > 40);  // body + both hands
    REQUIRE(rep.face_points > 0);
    REQUIRE(rep.body_points > 0);
  }

  // One subcase per term: its rows of J against the central differences, relative to the block's
  // largest entry.
  for (int t = 0; t < track::kNumTerms; ++t) {
    const track::Term term = track::Term(t);
    SUBCASE(track::term_name(term)) {
      const int first = tracker.term_first_row(term), rows = tracker.term_rows(term);
      REQUIRE(rows > 0);
      double err = 0, big = 0;
      for (int i = first; i < first + rows; ++i)
        for (int c = 0; c < n; ++c) {
          const double a = J[size_t(i) * n + c], d = fx.Jn[size_t(i) * n + c];
          err = std::max(err, std::fabs(a - d));
          big = std::max(big, std::fabs(d));
        }
      MESSAGE(std::string(track::term_name(term)) << ": rows " << rows << ", max |J - J_fd| " << err << " (largest entry " << big << ")");
      CHECK(big > 0);
      CHECK(err <= 1e-5 * std::max(1.0, big));

      if (term == track::Term::kTexture) {
        // Residual values: F_tex rows are sqrt(2 w stride) g (Π(v) − v') with v from model::Evaluator.
        model::Params p = fx.plus;
        p.phi[0] = fx.g0.phi[0];  // φ_{i+1}^+ = φ_i^+
        // x = (θ of the free joints in the tracker's order, t); free: the body and the hands' joints.
        int s = 0;
        for (int j = 0; j < model::kNumJoints; ++j) {
          const bool body = j < model::kNumBodyJoints, hand = sc.src.layout().joint_stage[j] >= 0;
          if (body || hand) ++s;
        }
        REQUIRE(tracker.num_free_joints() == s);
        for (s = 0; s < tracker.num_free_joints(); ++s)
          for (int a = 0; a < 3; ++a) p.theta[tracker.free_joint(s)][a] = x[3 * s + a];
        for (int a = 0; a < 3; ++a) p.t[a] = x[3 * s + a];
        std::vector<double> V(3 * size_t(sc.model.num_vertices()));
        sc.ev.vertices(p, V.data(), nullptr, 0, nullptr);
        const double st = std::sqrt(2.0 * to.w_tex * to.vertex_stride);
        double worst = 0;
        for (int i = 0; i < tracker.num_tex_vertices(); ++i) {
          double uv[2];
          sc.cam.project(&V[3 * size_t(tracker.tex_vertex_ids()[i])], uv);
          // robust F_tex: r = st g e, g = sqrt(ρ(|e|²) / |e|²), ρ(s) = c² log(1 + s / c²)
          const double e[2] = {uv[0] - tracker.tex_destinations()[2 * i], uv[1] - tracker.tex_destinations()[2 * i + 1]};
          const double sq = e[0] * e[0] + e[1] * e[1], c2 = to.tex_robust_px * to.tex_robust_px;
          const double g = sq > 1e-12 ? std::sqrt(c2 * std::log1p(sq / c2) / sq) : 1.0;
          for (int a = 0; a < 2; ++a) worst = std::max(worst, std::fabs(r[2 * i + a] - st * g * e[a]));
        }
        MESSAGE("F_tex residuals vs the robust residual of model::Evaluator projections: max difference " << worst);
        REQUIRE(to.tex_robust_px > 0);
        CHECK(worst < 1e-9);
      }
      if (term == track::Term::kThetaPrior) {
        // Residuals: sqrt(2 w) (θ_k − θ_k of stage 2's input), in the free joints' order.
        const model::Params s2 = jittered(fx.g1, 3);
        double worst = 0;
        for (int q = 0; q < tracker.num_free_joints(); ++q)
          for (int a = 0; a < 3; ++a)
            worst = std::max(worst, std::fabs(r[first + 3 * q + a] - std::sqrt(2.0 * to.w_theta_prior) *
                                                                        (x[3 * q + a] - s2.theta[tracker.free_joint(q)][a])));
        CHECK(worst < 1e-12);
      }
    }
  }
  // What the LM uses: g = Jᵀr from the compact F_tex Jacobians must be that of the dense J checked
  // above, the residuals the same, and A (lower triangle) = JᵀJ, except that with tex_irls (the default)
  // each F_tex vertex's 2 rows J_v = W_v K_v (K_v = dΠ/dx, W_v = dr̃/de, the 2 x 2 robust factor)
  // enter as 2 w_tex stride ρ'(s_v) K_vᵀ K_v (IRLS curvature): K_v recovered here as W_v⁻¹ J_v with
  // W_v from the vertex's own residual (track/term_texture.h: W = s_tex (g I + 2 g'(s) e eᵀ)).
  // Both forms: this tracker (tex_irls false, the default) and a second one with tex_irls, set up by
  // the same refine() (one round: the F_tex vertices and flow destinations come before the LM).
  SUBCASE("normal equations, Gauss-Newton and IRLS curvature of F_tex") {
    REQUIRE(!to.tex_irls);
    track::TrackOptions to_irls = to;
    to_irls.tex_irls = true;
    track::Tracker tracker_irls;
    REQUIRE(tracker_irls.init(&sc.model, sc.src.layout(), sc.cam, kW, kH, to_irls).ok());
    {
      model::Params plus_irls;
      REQUIRE(tracker_irls.refine(fx.f0, fx.g0, fx.f1, jittered(fx.g1, 3), &fx.obs, &plus_irls, nullptr).ok());
      REQUIRE(tracker_irls.num_tex_vertices() == tracker.num_tex_vertices());
      REQUIRE(tracker_irls.last_num_residuals() == m);
      REQUIRE(std::memcmp(tracker_irls.tex_destinations(), tracker.tex_destinations(),
                          sizeof(double) * 2 * size_t(tracker.num_tex_vertices())) == 0);
    }
    for (const bool irls : {false, true}) {
      std::vector<double> A(size_t(n) * n, 0.0), g(n, 0.0), r2(m);
      REQUIRE((irls ? tracker_irls : tracker).evaluate_last_normal(x.data(), r2.data(), A.data(), g.data()));
      // Reference rows: the dense J; with IRLS the F_tex pairs replaced by sqrt(2 w_tex stride ρ') K_v.
      std::vector<double> Jh = J;
      const double st = std::sqrt(2.0 * to.w_tex * to.vertex_stride), c2 = to.tex_robust_px * to.tex_robust_px;
      for (int i = 0; irls && i < tracker.num_tex_vertices(); ++i) {
        const double gi = r[2 * i] / st, gj = r[2 * i + 1] / st;  // g e
        const double ge = std::hypot(gi, gj);                     // g |e| = sqrt(ρ(s))
        // s from ρ(s) = c² log(1 + s/c²) = ge²
        const double sq = c2 * std::expm1(ge * ge / c2);
        const double rho = ge * ge, drho = 1 / (1 + sq / c2);
        const double gv = sq > 1e-12 ? std::sqrt(rho / sq) : 1.0;
        const double dg = sq > 1e-12 ? (drho / sq - rho / (sq * sq)) / (2 * gv) : -1 / (4 * c2);
        const double e0 = gi / gv, e1 = gj / gv;
        const double w00 = st * (gv + 2 * dg * e0 * e0), w01 = st * 2 * dg * e0 * e1, w11 = st * (gv + 2 * dg * e1 * e1);
        const double det = w00 * w11 - w01 * w01, k = st * std::sqrt(drho);
        for (int c = 0; c < n; ++c) {
          const double j0 = J[size_t(2 * i) * n + c], j1 = J[size_t(2 * i + 1) * n + c];
          Jh[size_t(2 * i) * n + c] = k * (w11 * j0 - w01 * j1) / det;
          Jh[size_t(2 * i + 1) * n + c] = k * (-w01 * j0 + w00 * j1) / det;
        }
      }
      // Each entry against its own scale: |A_ab| <= sqrt(A_aa A_bb), |(Jᵀr)_a| <= |J_a| |r|.
      std::vector<double> diag(n, 0.0), diagh(n, 0.0);
      double rr = 0;
      for (int i = 0; i < m; ++i) rr += r[i] * r[i];
      for (int a = 0; a < n; ++a)
        for (int i = 0; i < m; ++i)
          diag[a] += J[size_t(i) * n + a] * J[size_t(i) * n + a], diagh[a] += Jh[size_t(i) * n + a] * Jh[size_t(i) * n + a];
      double rerr = 0, aerr = 0, gerr = 0, abig = 0, adiff = 0;
      for (int i = 0; i < m; ++i) rerr = std::max(rerr, std::fabs(r2[i] - r[i]) / (1 + std::fabs(r[i])));
      for (int a = 0; a < n; ++a) {
        double ga = 0;
        for (int i = 0; i < m; ++i) ga += J[size_t(i) * n + a] * r[i];
        gerr = std::max(gerr, std::fabs(g[a] - ga) / (std::sqrt(diag[a] * rr) + 1e-300));
        for (int b = 0; b <= a; ++b) {
          double s = 0, s_gn = 0;
          for (int i = 0; i < m; ++i) s += Jh[size_t(i) * n + a] * Jh[size_t(i) * n + b], s_gn += J[size_t(i) * n + a] * J[size_t(i) * n + b];
          aerr = std::max(aerr, std::fabs(A[size_t(a) * n + b] - s) / (std::sqrt(diagh[a] * diagh[b]) + 1e-300));
          adiff = std::max(adiff, std::fabs(s - s_gn) / (std::sqrt(diagh[a] * diagh[b]) + 1e-300));
          abig = std::max(abig, std::fabs(s));
        }
      }
      MESSAGE(std::string(irls ? "IRLS" : "Gauss-Newton") << " curvature vs JᵀJ: max relative difference " << adiff);
      if (irls) CHECK(adiff > 1e-3);  // the robust F_tex makes them differ (the check below tells them apart)
      else CHECK(adiff == 0);
      MESSAGE("normal equations from the F_tex moments (term_texture.h) and the other rows: max relative |r - r_dense| " << rerr
              << ", |A - A_ref| " << aerr << ", |g - Jᵀr| " << gerr << " (each entry over its Cauchy-Schwarz scale)");
      CHECK(rerr < 1e-12);
      CHECK(abig > 0);
      CHECK(aerr <= 1e-11);
      CHECK(gerr <= 1e-11);
    }
  }

  // The other rows alone (F_Δz, F_Δz,rel, F_s2, unseen, F_POF with the hands, F^F, the body 2D
  // anchor; Tracker::other_normal_), where F_tex's larger entries cannot hide their errors: a
  // tracker with w_tex = 0 (its F_tex rows are zeros), set up by the same refine() (one round: the
  // same vertices and rows before the LM), against JᵀJ, Jᵀr of its dense rows, each entry over the
  // Cauchy-Schwarz scale of the other rows.
  SUBCASE("normal equations of the rows after F_tex alone") {
    const int nt = tracker.term_rows(track::Term::kTexture);
    track::TrackOptions to_rows = to;
    to_rows.w_tex = 0;
    track::Tracker tracker_rows;
    REQUIRE(tracker_rows.init(&sc.model, sc.src.layout(), sc.cam, kW, kH, to_rows).ok());
    {
      model::Params plus_rows;
      track::TrackReport rep_rows;
      REQUIRE(tracker_rows.refine(fx.f0, fx.g0, fx.f1, jittered(fx.g1, 3), &fx.obs, &plus_rows, &rep_rows).ok());
      REQUIRE(tracker_rows.last_num_residuals() == m);
      REQUIRE(tracker_rows.last_num_parameters() == n);
      REQUIRE(rep_rows.unseen_joints == rep.unseen_joints);
      REQUIRE(rep_rows.pof_parts == rep.pof_parts);
      REQUIRE(rep_rows.face_points == rep.face_points);
    }
    {
      std::vector<double> Jo(size_t(m) * n), ro(m), A(size_t(n) * n, 0.0), g(n, 0.0), r2(m);
      REQUIRE(tracker_rows.evaluate_last(x.data(), ro.data(), Jo.data()));
      REQUIRE(tracker_rows.evaluate_last_normal(x.data(), r2.data(), A.data(), g.data()));
      double tex_abs = 0, rerr = 0;
      for (int i = 0; i < nt; ++i)
        for (int c = 0; c < n; ++c) tex_abs = std::max(tex_abs, std::fabs(Jo[size_t(i) * n + c]));
      for (int i = 0; i < m; ++i) rerr = std::max(rerr, std::fabs(r2[i] - ro[i]));
      CHECK(tex_abs == 0);  // only the other rows are left
      CHECK(rerr == 0);     // the same residuals (Tracker::other_residuals_)
      std::vector<double> diag(n, 0.0);
      double rr = 0;
      for (int i = nt; i < m; ++i) rr += ro[i] * ro[i];
      for (int a = 0; a < n; ++a)
        for (int i = nt; i < m; ++i) diag[a] += Jo[size_t(i) * n + a] * Jo[size_t(i) * n + a];
      double aerr = 0, gerr = 0;
      int zero_cols = 0;
      for (int a = 0; a < n; ++a) {
        zero_cols += diag[a] == 0;
        double ga = 0;
        for (int i = nt; i < m; ++i) ga += Jo[size_t(i) * n + a] * ro[i];
        gerr = std::max(gerr, std::fabs(g[a] - ga) / (std::sqrt(diag[a] * rr) + 1e-300));
        for (int b = 0; b <= a; ++b) {
          double s = 0;
          for (int i = nt; i < m; ++i) s += Jo[size_t(i) * n + a] * Jo[size_t(i) * n + b];
          aerr = std::max(aerr, std::fabs(A[size_t(a) * n + b] - s) / (std::sqrt(diag[a] * diag[b]) + 1e-300));
        }
      }
      MESSAGE("normal equations of the other rows alone: " << m - nt << " rows, max relative |A - JᵀJ| "
              << aerr << ", |g - Jᵀr| " << gerr << " (each entry over its Cauchy-Schwarz scale; " << zero_cols
              << " columns no other row touches)");
      CHECK(aerr <= 1e-9);
      CHECK(gerr <= 1e-9);
    }
  }
}

TEST_CASE("synthetic 01_03 video, stages 2-3 on noisy ground-truth measurements (short make-test version of make eval-track)") {
  const std::string tool = mtc_test::bin_dir() + "/track_eval";
  REQUIRE_MESSAGE(access(tool.c_str(), X_OK) == 0, tool << " is missing: make " << tool << " (make test does)");
  const std::string model = mtc_test::model_path("body.mtcmodel");
  REQUIRE(!model.empty());
  const std::string models = model.substr(0, model.rfind('/'));
  const std::string bvh = mtc_test::asset_path("01_03.bvh");
  int rc = 0;
  const std::string out =
      run_sh("'" + tool + "' synth --bvh '" + bvh + "' --background '" + mtc_test::repo_path("fixtures/images/astronaut.png") +
                 "' --models '" + models + "' --mode gt --frames 12 --size 320x240 --seed 3 --threads 2",
             &rc);
  REQUIRE_MESSAGE(rc == 0, out);
  MESSAGE(out);
  std::map<std::string, double> r = result_line(out);
  REQUIRE(r.count("accel1"));
  CHECK(r["found0"] == r["frames"]);
  CHECK(r["found1"] == r["frames"]);
  // What stage 3 achieves here: camera-frame joint acceleration error lower than stage 2's alone.
  CHECK(r["absaccel1"] < r["absaccel0"]);
  // The bar (pelvis-aligned acceleration error -30 %, MPJPE not worse) is met by the
  // 150-frame `make eval-track` (docs/track.md "Results": seed 1 -46.9 %, MPJPE -2.0 mm) but NOT
  // by these first 12 frames of the recursion at 320x240 (-8 %, MPJPE +7 mm): printed, not asserted.
  const bool met = r["accel1"] <= 0.7 * r["accel0"] && r["mpjpe1"] <= r["mpjpe0"];
  MESSAGE("pelvis-aligned accel error " << r["accel0"] << " -> " << r["accel1"] << " mm/frame^2, MPJPE " << r["mpjpe0"]
                                        << " -> " << r["mpjpe1"] << " mm (issue: accel -30 %, MPJPE not worse: "
                                        << std::string(met ? "met" : "not met on this short run") << ")");
}

}  // TEST_SUITE
