// tools/track_eval/track_eval.cpp — evaluation of stage 3 (paper Sec. 3.4, src/track) against
// ground truth, and its effect on real video. Not part of mtc; `make eval` (mk/track.mk) runs it.
//
//   track_eval synth [--bvh 01_03.bvh] [--background IMG] [--models DIR] [--frames N] [--step K]
//                    [--size WxH] [--seed S] [--mode gt|net|oracle|bench] [--threads T] [--yaw DEG]
//                    [--write DIR] [--verbose]
//     (--write DIR: the rendered frames as DIR/frame_NNNN.png and the truth as DIR/gt_joints.csv)
//     A synthetic video with ground truth: the body model (models/body.mtcmodel), its UV atlas
//     painted with a procedural pattern (skin on head and hands, a checked shirt, striped
//     trousers, value noise everywhere so the flow has texture), moves through the CMU clip
//     (every K-th frame of the 120 Hz BVH, retargeted as weights_tool/body_priors.cpp does for the
//     pose prior: global bone rotations through the rest-pose bone alignment) in front of a real
//     photo. Then capture::Capture runs twice on the rendered frames, with and without stage 3:
//       --mode net  stages 1-3 (the body, hand and face nets on the rendered frames);
//       --mode gt   stage 1 replaced by measurements made from the ground-truth model with noise:
//                   2D keypoints 2 px (sd per coordinate) plus a per-frame shift of all keypoints
//                   (2 px sd), part orientations 5 deg (sd, about a random perpendicular axis)
//                   plus a per-frame rotation of all of them (2 deg sd); stages 2-3 as in mtc
//                   capture (Capture::process_measured).
//       --mode oracle / bench  the tracker alone from the truth of the previous frame: per-frame
//                   diagnostics (flow destination error) / per-phase times (make bench).
//     XT_* environment variables override stage-3 options for experiments (options_from_env).
//     Metrics over the 22 body joints, camera frame: MPJPE (mean |x_pred − x_gt|) and the
//     acceleration error mean |a_pred − a_gt|, a_t = x_{t+1} − 2 x_t + x_{t−1}, both after
//     subtracting the pelvis (root-aligned, as the temporal-smoothness literature reports them)
//     and also absolute. Prints a RESULT line for tests/test_track.cpp.
//
//   track_eval video A/joints.csv B/joints.csv [--size WxH]
//     Mean joint acceleration |x_{t+1} − 2 x_t + x_{t−1}| (mm / frame², camera frame, joints
//     0..21 present in both files on three consecutive frames) of two mtc capture runs
//     (with and without --no-track), and its change; with --size also over the joints whose
//     projection is inside the frame.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <sys/resource.h>
#include <time.h>

#include "render/value_noise.h"
#include "body_assets.h"  // weights_tool: BVH reader
#include "cmu_retarget.h"
#include "capture/capture.h"
#include "core/prng.h"
#include "core/rotation.h"
#include "core/thread_pool.h"
#include "fit/model_source.h"
#include "io/frame_source.h"
#include "io/image_codec.h"
#include "model/body_model.h"
#include "render/raster.h"
#include "render/texture.h"
#include "track/tracker.h"

using namespace mtc;
namespace M = mtc::model;
using cmu::Motion;
using cmu::retarget;

namespace {

int fail(const std::string& msg) {
  std::fprintf(stderr, "track_eval: %s\n", msg.c_str());
  return 1;
}

// ------------------------------------------------------------------ procedural texture

// Region of a vertex by its main skinning joint: 0 skin (head, neck, hands), 1 shirt, 2 trousers.
int region_of_joint(int j) {
  if (j == M::kHead || j == M::kNeck || j >= M::kWristL) return 0;
  if (j == M::kHipL || j == M::kHipR || j == M::kKneeL || j == M::kKneeR || j == M::kAnkleL || j == M::kAnkleR ||
      j == M::kToeL || j == M::kToeR || j == M::kPelvis)
    return 2;
  return 1;
}

// Paints ATLAS (all texels valid): each UV triangle of the model is filled in its region's
// pattern; texels outside every triangle get the shirt pattern.
void paint_atlas(const M::BodyModel& m, const std::vector<float>& uv_down, render::TextureAtlas* atlas) {
  const int W = atlas->color.width(), H = atlas->color.height();
  std::vector<int8_t> region(size_t(W) * H, 1);
  const int T = m.num_triangles();
  for (int t = 0; t < T; ++t) {
    int votes[3] = {0, 0, 0};
    for (int k = 0; k < 3; ++k) {
      const int v = m.triangles()[3 * t + k];
      const int32_t* js = m.skin_joints() + M::kMaxInfluences * size_t(v);
      const float* ws = m.skin_weights() + M::kMaxInfluences * size_t(v);
      int best = 0;
      for (int q = 1; q < M::kMaxInfluences; ++q)
        if (ws[q] > ws[best]) best = q;
      ++votes[region_of_joint(js[best])];
    }
    const int r = votes[0] >= 2 ? 0 : (votes[2] >= 2 ? 2 : 1);
    double p[3][2];
    for (int k = 0; k < 3; ++k) {
      const int u = m.triangle_uvs()[3 * t + k];
      p[k][0] = uv_down[2 * u] * W, p[k][1] = uv_down[2 * u + 1] * H;
    }
    const int x0 = std::max(0, int(std::floor(std::min({p[0][0], p[1][0], p[2][0]}))) - 1);
    const int x1 = std::min(W - 1, int(std::ceil(std::max({p[0][0], p[1][0], p[2][0]}))) + 1);
    const int y0 = std::max(0, int(std::floor(std::min({p[0][1], p[1][1], p[2][1]}))) - 1);
    const int y1 = std::min(H - 1, int(std::ceil(std::max({p[0][1], p[1][1], p[2][1]}))) + 1);
    const double area = (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[2][0] - p[0][0]) * (p[1][1] - p[0][1]);
    if (std::fabs(area) < 1e-12) continue;
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const double px = x + 0.5, py = y + 0.5;
        const double b1 = ((px - p[0][0]) * (p[2][1] - p[0][1]) - (p[2][0] - p[0][0]) * (py - p[0][1])) / area;
        const double b2 = ((p[1][0] - p[0][0]) * (py - p[0][1]) - (px - p[0][0]) * (p[1][1] - p[0][1])) / area;
        const double tol = 1.0 / std::max(W, H);  // a texel of margin so seams are covered
        if (b1 < -tol || b2 < -tol || b1 + b2 > 1 + tol) continue;
        region[size_t(y) * W + x] = int8_t(r);
      }
  }
  const render::ValueNoise n1(101, 23, 61, 151), n2(202, 23, 61, 151), n3(303, 23, 61, 151);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const double u = (x + 0.5) / W, v = (y + 0.5) / H;
      const double a = n1.at(u, v), b = n2.at(u, v), c = n3.at(u, v);
      double rgb[3];
      switch (region[size_t(y) * W + x]) {
        case 0: {  // skin: warm tone with blotches
          rgb[0] = 200 + 60 * (a - 0.5), rgb[1] = 150 + 50 * (b - 0.5), rgb[2] = 120 + 40 * (c - 0.5);
          break;
        }
        case 2: {  // trousers: dark denim with stripes
          const double stripe = ((x / 6) % 3 == 0) ? 35 : 0;
          rgb[0] = 40 + 80 * a + stripe, rgb[1] = 55 + 80 * b + stripe, rgb[2] = 110 + 90 * c + stripe;
          break;
        }
        default: {  // shirt: checked red / cream with noise
          const double check = (((x / 12) + (y / 12)) & 1) ? 60 : -60;
          rgb[0] = 170 + 120 * (a - 0.5) + check, rgb[1] = 110 + 120 * (b - 0.5) - 0.5 * check,
          rgb[2] = 90 + 120 * (c - 0.5) - 0.5 * check;
        }
      }
      for (int k = 0; k < 3; ++k) atlas->color.at(x, y, k) = float(std::clamp(rgb[k], 0.0, 255.0));
      atlas->valid.at(x, y) = 1;
    }
  atlas->num_valid = W * H;
}

// ------------------------------------------------------------------ scene setup (track_eval and people_eval)

// The body model of MODELS/body.mtcmodel and the BVH clip BVH_PATH.
Status load_scene(const std::string& models, const std::string& bvh_path, M::BodyModel* model, wt::Bvh* bvh) {
  MTC_TRY(M::BodyModel::load_file(models + "/body.mtcmodel", model));
  std::ifstream bf(bvh_path);
  if (!bf) return Status::Error(bvh_path + ": cannot open");
  std::stringstream ss;
  ss << bf.rdbuf();
  return wt::bvh_read(ss.str(), bvh_path, bvh);
}

// The photo BG_PATH resampled (bilinear) to W x H RGB.
Status scene_background(const std::string& bg_path, int W, int H, ImageU8* bg) {
  ImageU8 photo;
  MTC_TRY(io::read_image(bg_path, &photo));
  bg->reset(W, H, 3);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      float c[3];
      render::sample_bilinear(photo, (x + 0.5) * photo.width() / W, (y + 0.5) * photo.height() / H, c);
      for (int k = 0; k < 3; ++k) bg->at(x, y, k) = uint8_t(std::clamp(c[std::min(k, photo.channels() - 1)], 0.f, 255.f));
    }
  return Status::Ok();
}

// K copies of the textured body in one mesh (copy k's vertices at k * V, one shared painted
// atlas, so the copies look alike): triangles, UV triangles and V-flipped UVs, the mapper over
// them and the atlas.
struct SceneMesh {
  std::vector<int32_t> tris, tuv;
  std::vector<float> uvd;
};
Status scene_texture(const M::BodyModel& model, int K, SceneMesh* mesh, render::TextureMapper* mapper,
                     render::TextureAtlas* atlas) {
  const int V = model.num_vertices(), T = model.num_triangles(), U = model.num_uvs();
  mesh->tris.assign(size_t(K) * T * 3, 0);
  mesh->tuv.assign(size_t(K) * T * 3, 0);
  mesh->uvd.assign(2 * size_t(U) * K, 0.f);
  for (int k = 0; k < K; ++k) {
    for (int i = 0; i < 3 * T; ++i) {
      mesh->tris[size_t(k) * 3 * T + i] = model.triangles()[i] + k * V;
      mesh->tuv[size_t(k) * 3 * T + i] = model.triangle_uvs()[i] + k * U;
    }
    for (int i = 0; i < U; ++i) {
      mesh->uvd[2 * (size_t(k) * U + i)] = model.uvs()[2 * i];
      mesh->uvd[2 * (size_t(k) * U + i) + 1] = 1.0f - model.uvs()[2 * i + 1];
    }
  }
  MTC_TRY(mapper->init(1024, 1024, 3, K * T, mesh->tris.data(), K * V,
                       render::UvView{mesh->uvd.data(), K * U, mesh->tuv.data()}));
  mapper->make_atlas(atlas);
  paint_atlas(model, std::vector<float>(mesh->uvd.begin(), mesh->uvd.begin() + 2 * size_t(U)), atlas);
  return Status::Ok();
}

// ------------------------------------------------------------------ synthetic measurements
// Noisy stage-2 measurements of Ψ in LAYOUT (see the header comment for the noise model).
void measure_gt(fit::ModelSource& src, const PinholeCamera& cam, const M::Params& p, Prng& rng, fit::FitFrame* f) {
  const fit::Layout& L = src.layout();
  static std::vector<double> flat, X;
  static std::vector<int> ids;
  flat.assign(L.num_params(), 0.0);
  X.assign(3 * size_t(L.num_keypoints), 0.0);
  ids.resize(L.num_keypoints);
  for (int j = 0; j < M::kNumJoints; ++j)
    for (int a = 0; a < 3; ++a) flat[3 * j + a] = p.theta[j][a];
  for (int k = 0; k < L.num_shape; ++k) flat[L.col_phi(k)] = p.phi[k];
  for (int k = 0; k < L.num_expr; ++k) flat[L.col_sigma(k)] = p.sigma[k];
  for (int a = 0; a < 3; ++a) flat[L.col_t() + a] = p.t[a];
  for (int k = 0; k < L.num_keypoints; ++k) ids[k] = k;
  src.keypoints(flat.data(), ids.data(), L.num_keypoints, X.data(), nullptr);
  *f = fit::FitFrame();
  const double shift[2] = {2.0 * rng.normal(), 2.0 * rng.normal()};
  for (int k = 0; k < L.num_keypoints; ++k) {
    if (!(X[3 * k + 2] > 0.1)) continue;
    double uv[2];
    cam.project(&X[3 * k], uv);
    f->kp[k][0] = uv[0] + shift[0] + 2.0 * rng.normal();
    f->kp[k][1] = uv[1] + shift[1] + 2.0 * rng.normal();
    f->kp_conf[k] = 1;
  }
  // per-frame rotation of all orientations (2 deg sd per axis), then 5 deg per part
  const double deg = M_PI / 180;
  const double wf[3] = {2 * deg * rng.normal(), 2 * deg * rng.normal(), 2 * deg * rng.normal()};
  double Rf[9];
  rodrigues(wf, Rf, nullptr);
  for (int q = 0; q < L.num_parts; ++q) {
    const int a = L.parts[q].parent_kp, b = L.parts[q].child_kp;
    double d[3], n = 0;
    for (int k = 0; k < 3; ++k) d[k] = X[3 * b + k] - X[3 * a + k], n += d[k] * d[k];
    n = std::sqrt(n);
    if (n < 1e-6) continue;
    for (int k = 0; k < 3; ++k) d[k] /= n;
    // random axis perpendicular to d, angle ~ N(0, 5 deg)
    double r[3] = {rng.normal(), rng.normal(), rng.normal()}, ax[3];
    cross(d, r, ax);
    const double an = std::sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2]);
    const double ang = 5 * deg * rng.normal();
    double w[3] = {ax[0] / an * ang, ax[1] / an * ang, ax[2] / an * ang}, R[9], e[3], g[3];
    rodrigues(w, R, nullptr);
    mat_vec(R, d, e);
    mat_vec(Rf, e, g);
    for (int k = 0; k < 3; ++k) f->dir[q][k] = g[k];
    f->dir_conf[q] = 1;
  }
}

// ------------------------------------------------------------------ metrics
struct Metrics {
  double mpjpe_aligned = 0, mpjpe_abs = 0, accel_aligned = 0, accel_abs = 0;
  double err_2d = 0, accel_2d = 0;  // projections: mean px error, mean |a_pred − a_gt| px/frame²
  int frames = 0;
};

// X[f][22][3] predicted and ground truth joints (metres); all frames valid.
Metrics metrics(const std::vector<double>& pred, const std::vector<double>& gt, int N, const PinholeCamera& cam) {
  Metrics m;
  const int K = M::kNumBodyJoints;
  {
    std::vector<double> P(size_t(N) * K * 2), G(size_t(N) * K * 2);
    for (size_t i = 0; i < size_t(N) * K; ++i) {
      cam.project(&pred[3 * i], &P[2 * i]);
      cam.project(&gt[3 * i], &G[2 * i]);
    }
    double s = 0, sa = 0;
    for (size_t i = 0; i < size_t(N) * K; ++i) s += std::hypot(P[2 * i] - G[2 * i], P[2 * i + 1] - G[2 * i + 1]);
    for (int f = 1; f + 1 < N; ++f)
      for (int j = 0; j < K; ++j) {
        double d2 = 0;
        for (int k = 0; k < 2; ++k) {
          auto at = [&](const std::vector<double>& X, int ff) { return X[(size_t(ff) * K + j) * 2 + k]; };
          const double a = at(P, f + 1) - 2 * at(P, f) + at(P, f - 1) - (at(G, f + 1) - 2 * at(G, f) + at(G, f - 1));
          d2 += a * a;
        }
        sa += std::sqrt(d2);
      }
    m.err_2d = s / (double(N) * K);
    m.accel_2d = sa / (double(N - 2) * K);
  }
  auto at = [&](const std::vector<double>& X, int f, int j, int k, bool aligned) {
    return X[(size_t(f) * K + j) * 3 + k] - (aligned ? X[(size_t(f) * K + 0) * 3 + k] : 0.0);
  };
  for (int al = 0; al < 2; ++al) {
    double s = 0, sa = 0;
    for (int f = 0; f < N; ++f)
      for (int j = 0; j < K; ++j) {
        double d2 = 0;
        for (int k = 0; k < 3; ++k) d2 += std::pow(at(pred, f, j, k, al) - at(gt, f, j, k, al), 2);
        s += std::sqrt(d2);
      }
    for (int f = 1; f + 1 < N; ++f)
      for (int j = 0; j < K; ++j) {
        double d2 = 0;
        for (int k = 0; k < 3; ++k) {
          const double ap = at(pred, f + 1, j, k, al) - 2 * at(pred, f, j, k, al) + at(pred, f - 1, j, k, al);
          const double ag = at(gt, f + 1, j, k, al) - 2 * at(gt, f, j, k, al) + at(gt, f - 1, j, k, al);
          d2 += (ap - ag) * (ap - ag);
        }
        sa += std::sqrt(d2);
      }
    const double mp = 1000 * s / (double(N) * K), ac = 1000 * sa / (double(N - 2) * K);
    if (al) m.mpjpe_aligned = mp, m.accel_aligned = ac;
    else m.mpjpe_abs = mp, m.accel_abs = ac;
  }
  m.frames = N;
  return m;
}

// --breakdown: per body joint, the pelvis-aligned acceleration error of both runs (no tracking /
// tracking) and its mean per camera axis |a_pred − a_gt|_x, _y, _z (mm / frame²), to see where
// the error comes from (limb depth z vs image-plane x, y).
void print_breakdown(const std::vector<double>* preds, const std::vector<double>& gt, int N) {
  const int K = M::kNumBodyJoints;
  auto at = [&](const std::vector<double>& X, int f, int j, int k) {
    return X[(size_t(f) * K + j) * 3 + k] - X[(size_t(f) * K) * 3 + k];
  };
  std::printf("  per-joint pelvis-aligned accel error, mm/frame^2: joint  no-track [x y z]  track [x y z]\n");
  double tot[2][4] = {};
  for (int j = 1; j < K; ++j) {
    double s[2][4] = {};
    for (int run = 0; run < 2; ++run)
      for (int f = 1; f + 1 < N; ++f) {
        double d2 = 0;
        for (int k = 0; k < 3; ++k) {
          const double e = at(preds[run], f + 1, j, k) - 2 * at(preds[run], f, j, k) + at(preds[run], f - 1, j, k) -
                           (at(gt, f + 1, j, k) - 2 * at(gt, f, j, k) + at(gt, f - 1, j, k));
          s[run][1 + k] += std::fabs(e);
          d2 += e * e;
        }
        s[run][0] += std::sqrt(d2);
      }
    std::printf("    %2d %-12s %6.1f [%5.1f %5.1f %5.1f]  %6.1f [%5.1f %5.1f %5.1f]\n", j, M::kJointNames[j],
                1000 * s[0][0] / (N - 2), 1000 * s[0][1] / (N - 2), 1000 * s[0][2] / (N - 2), 1000 * s[0][3] / (N - 2),
                1000 * s[1][0] / (N - 2), 1000 * s[1][1] / (N - 2), 1000 * s[1][2] / (N - 2), 1000 * s[1][3] / (N - 2));
    for (int run = 0; run < 2; ++run)
      for (int q = 0; q < 4; ++q) tot[run][q] += s[run][q] / (N - 2) / K;
  }
  std::printf("    all (22, pelvis 0)  %6.1f [%5.1f %5.1f %5.1f]  %6.1f [%5.1f %5.1f %5.1f]\n", 1000 * tot[0][0],
              1000 * tot[0][1], 1000 * tot[0][2], 1000 * tot[0][3], 1000 * tot[1][0], 1000 * tot[1][1], 1000 * tot[1][2],
              1000 * tot[1][3]);
}

bool parse_size(const char* s, int* w, int* h) { return std::sscanf(s, "%dx%d", w, h) == 2 && *w > 16 && *h > 16; }

// Stage-3 options, overridable for experiments by XT_* environment variables (printed when set).
track::TrackOptions options_from_env() {
  track::TrackOptions to;
  auto num = [](const char* name, double* v) {
    if (const char* e = std::getenv(name)) {
      *v = std::atof(e);
      std::fprintf(stderr, "track_eval: %s=%s\n", name, e);
    }
  };
  double v;
  if (v = to.rounds, num("XT_ROUNDS", &v), true) to.rounds = int(v);
  if (v = to.lm.max_iterations, num("XT_ITS", &v), true) to.lm.max_iterations = int(v);
  if (v = to.round1_max_iterations, num("XT_ITS1", &v), true) to.round1_max_iterations = int(v);
  if (v = to.vertex_stride, num("XT_STRIDE", &v), true) to.vertex_stride = int(v);
  if (v = to.flow.params.levels, num("XT_LEVELS", &v), true) to.flow.params.levels = int(v);
  if (v = to.flow.params.winsize, num("XT_WIN", &v), true) to.flow.params.winsize = int(v);
  if (v = to.flow.params.iterations, num("XT_FITS", &v), true) to.flow.params.iterations = int(v);
  if (v = to.atlas_size, num("XT_ATLAS", &v), true) to.atlas_size = int(v);
  if (v = to.flow.downscale, num("XT_DOWN", &v), true) to.flow.downscale = int(v);
  if (v = to.round1_half_resolution, num("XT_R1HALF", &v), true) to.round1_half_resolution = v != 0;
  if (v = to.flow.half_resolution_min_roi_px, num("XT_HALF_ROI", &v), true) to.flow.half_resolution_min_roi_px = int(v);
  num("XT_DZ", &to.w_dz);
  num("XT_POF", &to.w_pof_body);
  num("XT_HAND", &to.w_pof_hand);
  num("XT_TEX", &to.w_tex);
  num("XT_ROBUST", &to.tex_robust_px);
  num("XT_W2D", &to.w_2d_body);
  num("XT_FTOL", &to.lm.function_tolerance);
  num("XT_DZREL", &to.w_dz_rel);
  num("XT_FACE", &to.w_face);
  num("XT_S2", &to.w_stage2);
  num("XT_UNSEEN", &to.w_dxy_unseen);
  num("XT_THETA", &to.w_theta_prior);
  if (v = to.min_joint_evidence, num("XT_EVID", &v), true) to.min_joint_evidence = int(v);
  if (v = to.flow.params.gaussian_window, num("XT_GAUSS", &v), true) to.flow.params.gaussian_window = v != 0;
  num("XT_FB", &to.flow.fb_max_error_px);
  if (v = to.free_hands, num("XT_HANDS", &v), true) to.free_hands = v != 0;
  if (v = to.tex_irls, num("XT_IRLS", &v), true) to.tex_irls = v != 0;
  return to;
}

int run_synth(int argc, char** argv) {
  std::string bvh_path, bg_path, models = "models", mode = "gt", write_dir;
  int frames = 150, step = 4, W = 640, H = 480, threads = 2;
  double yaw = 60;
  bool verbose = false, breakdown = false;
  uint64_t seed = 1;
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--verbose") {
      verbose = true;
      continue;
    }
    if (a == "--breakdown") {
      breakdown = true;
      continue;
    }
    const char* v = i + 1 < argc ? argv[i + 1] : nullptr;
    if (!v) return fail("option " + a + " needs a value");
    ++i;
    if (a == "--bvh") bvh_path = v;
    else if (a == "--background") bg_path = v;
    else if (a == "--models") models = v;
    else if (a == "--mode") mode = v;
    else if (a == "--write") write_dir = v;
    else if (a == "--frames") frames = std::atoi(v);
    else if (a == "--step") step = std::atoi(v);
    else if (a == "--threads") threads = std::atoi(v);
    else if (a == "--yaw") yaw = std::atof(v);
    else if (a == "--seed") seed = std::strtoull(v, nullptr, 10);
    else if (a == "--size") {
      if (!parse_size(v, &W, &H)) return fail(std::string("--size ") + v + ": expected WxH");
    } else return fail("unknown option " + a);
  }
  if (bvh_path.empty() || bg_path.empty()) return fail("synth needs --bvh and --background");
  if (mode != "gt" && mode != "net" && mode != "oracle" && mode != "bench") return fail("--mode " + mode + ": expected gt or net");
  if (frames < 3 || step < 1 || threads < 1) return fail("bad --frames / --step / --threads");

  M::BodyModel model;
  wt::Bvh bvh;
  Status st = load_scene(models, bvh_path, &model, &bvh);
  if (!st.ok()) return fail(st.message());
  Motion motion;
  if (!(st = retarget(bvh, model, step, frames, yaw, &motion)).ok()) return fail(st.message());
  const int N = int(motion.frames.size());

  // renderer: atlas, background, camera (the capture's default: f = max(W, H))
  const PinholeCamera cam = PinholeCamera::default_for(W, H);
  SceneMesh mesh;
  render::TextureMapper mapper;
  render::TextureAtlas atlas;
  if (!(st = scene_texture(model, 1, &mesh, &mapper, &atlas)).ok()) return fail(st.message());
  ImageU8 bg;
  if (!(st = scene_background(bg_path, W, H, &bg)).ok()) return fail(st.message());
  M::Evaluator ev;
  render::Rasterizer raster;
  if (!(st = ev.init(&model)).ok() || !(st = raster.init(W, H, model.num_vertices())).ok()) return fail(st.message());
  std::vector<double> verts(3 * size_t(model.num_vertices())), gt(size_t(N) * 22 * 3), joints(62 * 3);
  std::vector<ImageU8> images(N);
  for (int f = 0; f < N; ++f) {
    const M::Params& p = motion.frames[f];
    ev.vertices(p, verts.data(), nullptr, 0, nullptr);
    render::MeshView mv{verts.data(), model.num_vertices(), model.triangles(), model.num_triangles()};
    if (!(st = raster.rasterize(cam, mv)).ok()) return fail(st.message());
    if (!(st = mapper.render(raster, atlas, &bg, &images[f], nullptr)).ok()) return fail(st.message());
    ev.joints(p, joints.data(), nullptr);
    std::copy(joints.begin(), joints.begin() + 66, gt.begin() + size_t(f) * 66);
    if (!write_dir.empty()) {
      char name[512];
      std::snprintf(name, sizeof name, "%s/frame_%04d.png", write_dir.c_str(), f);
      if (!(st = io::write_png(name, images[f])).ok()) return fail(st.message());
    }
  }

  if (!write_dir.empty()) {  // the ground truth beside the frames (tools/anim/foot_sliding.sh)
    std::ofstream g(write_dir + "/gt_joints.csv");
    g << "# fps " << 1.0 / (bvh.frame_time * step) << "; frame, then the 22 body joints x, y, z (camera frame, metres)\n";
    for (int f = 0; f < N; ++f) {
      g << f;
      for (int i = 0; i < 66; ++i) g << ',' << gt[size_t(f) * 66 + size_t(i)];
      g << '\n';
    }
    if (!g) return fail(write_dir + "/gt_joints.csv: cannot write");
  }
  // stages (1-)2-3 with and without tracking
  fit::ModelSource msrc;
  if (!(st = msrc.init(&model)).ok()) return fail(st.message());
  if (mode == "oracle" || mode == "bench") {
    // The tracker alone, from the truth of the previous frame and a stage-2 estimate = truth with
    // 0.03 rad noise on the body θ. oracle: per-frame diagnostics; bench: per-phase times.
    ThreadPool bpool(threads);
    track::Tracker tr;
    const track::TrackOptions to = options_from_env();
    if (!(st = tr.init(&model, msrc.layout(), cam, W, H, to, &bpool)).ok()) return fail(st.message());
    double sum[6] = {0, 0, 0, 0, 0, 0};
    int evals = 0, res_evals = 0;
    double cpu_lm = 0;
    double roi_w = 0, roi_h = 0;
    int its = 0;
    std::vector<double> all_ms;
    double oracle_mp[2] = {0, 0}, oracle_med[2] = {0, 0}, reg_n[5] = {}, reg_e0[5] = {}, reg_e[5] = {};
    const double oracle_tnoise = std::getenv("XT_ORACLE_TNOISE") ? std::atof(std::getenv("XT_ORACLE_TNOISE")) : 0.0;
    const double oracle_noise = std::getenv("XT_ORACLE_NOISE") ? std::atof(std::getenv("XT_ORACLE_NOISE")) : 0.03;
    int oracle_n = 0;
    Prng rng(seed);
    std::vector<double> V(3 * size_t(model.num_vertices()));
    // CPU time of refine() alone: the process's (all threads, getrusage) and the calling thread's
    // (CLOCK_THREAD_CPUTIME_ID); the machine is shared, so wall time alone says little.
    auto proc_cpu_ms = [] {
      rusage ru{};
      getrusage(RUSAGE_SELF, &ru);
      return 1e3 * (ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) + 1e-3 * (ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
    };
    auto thread_cpu_ms = [] {
      timespec ts{};
      clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
      return 1e3 * ts.tv_sec + 1e-6 * ts.tv_nsec;
    };
    double cpu_proc = 0, cpu_thread = 0, tex_v = 0, free_p = 0, cpu_flow = 0, cpu_flow_all = 0;
    for (int f = 1; f < N; ++f) {
      fit::FitFrame ff;
      measure_gt(msrc, cam, motion.frames[f], rng, &ff);
      M::Params s2 = motion.frames[f], plus;
      for (int j = 0; j < 22; ++j)
        for (int a = 0; a < 3; ++a) s2.theta[j][a] += oracle_noise * rng.normal();
      for (int a = 0; a < 2; ++a) s2.t[a] += oracle_tnoise * rng.normal();
      track::TrackReport rep;
      const double p0 = proc_cpu_ms(), q0 = thread_cpu_ms();
      const auto c0 = std::chrono::steady_clock::now();
      if (!(st = tr.refine(images[f - 1], motion.frames[f - 1], images[f], s2, &ff, &plus, &rep)).ok()) return fail(st.message());
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - c0).count();
      cpu_proc += proc_cpu_ms() - p0, cpu_thread += thread_cpu_ms() - q0;
      tex_v += rep.tex_vertices, free_p += rep.free_params;
      sum[0] += ms, sum[1] += rep.ms_texture, sum[2] += rep.ms_synth, sum[3] += rep.ms_flow, sum[4] += rep.ms_lm;
      its += rep.lm_iterations;
      roi_w += tr.flow_targets().roi().width, roi_h += tr.flow_targets().roi().height;
      sum[5] += rep.ms_lm_eval;
      evals += rep.lm_evaluations;
      res_evals += rep.lm_residual_evaluations, cpu_lm += rep.cpu_ms_lm;
      cpu_flow += rep.cpu_ms_flow, cpu_flow_all += rep.cpu_ms_flow_all;
      all_ms.push_back(ms);
      if (mode == "bench") continue;
      ev.vertices(motion.frames[f], V.data(), nullptr, 0, nullptr);
      std::vector<double> e, e0, V2(V.size());
      ev.vertices(s2, V2.data(), nullptr, 0, nullptr);
      for (int i = 0; i < tr.num_tex_vertices(); ++i) {
        double uv[2], uv2[2];
        cam.project(&V[3 * size_t(tr.tex_vertex_ids()[i])], uv);
        cam.project(&V2[3 * size_t(tr.tex_vertex_ids()[i])], uv2);
        e.push_back(std::hypot(uv[0] - tr.tex_destinations()[2 * i], uv[1] - tr.tex_destinations()[2 * i + 1]));
        e0.push_back(std::hypot(uv[0] - uv2[0], uv[1] - uv2[1]));
        const int v = tr.tex_vertex_ids()[i];
        const int32_t* js = model.skin_joints() + M::kMaxInfluences * size_t(v);
        const float* ws = model.skin_weights() + M::kMaxInfluences * size_t(v);
        int best = 0;
        for (int q = 1; q < M::kMaxInfluences; ++q)
          if (ws[q] > ws[best]) best = q;
        const int j = js[best];
        const int g = j >= 22 ? 4 : (j == M::kHead || j == M::kNeck) ? 3 : (j >= M::kCollarL && j != M::kHead) ? 2
                      : (j == M::kKneeL || j == M::kKneeR || j == M::kAnkleL || j == M::kAnkleR || j == M::kToeL || j == M::kToeR) ? 1 : 0;
        reg_n[g] += 1, reg_e0[g] += e0.back(), reg_e[g] += e.back();
      }
      std::sort(e.begin(), e.end());
      std::sort(e0.begin(), e0.end());
      if (!e.empty()) oracle_med[0] += e0[e0.size() / 2], oracle_med[1] += e[e.size() / 2], ++oracle_n;
      auto jerr = [&](const M::Params& p) {
        std::vector<double> a(186), b(186);
        ev.joints(p, a.data(), nullptr);
        ev.joints(motion.frames[f], b.data(), nullptr);
        double s = 0;
        for (int j = 0; j < 22; ++j) s += std::sqrt(std::pow(a[3*j]-a[0]-b[3*j]+b[0],2)+std::pow(a[3*j+1]-a[1]-b[3*j+1]+b[1],2)+std::pow(a[3*j+2]-a[2]-b[3*j+2]+b[2],2));
        return 1000 * s / 22;
      };
      oracle_mp[0] += jerr(s2), oracle_mp[1] += jerr(plus);
      std::printf("frame %d: stage-2 err median %.2f px; dest err median %.2f px p90 %.2f px (%d verts), LM %s its %d; aligned MPJPE stage2 %.1f -> %.1f mm\n", f, e0.empty() ? 0 : e0[e0.size() / 2],
                  e.empty() ? 0 : e[e.size() / 2], e.empty() ? 0 : e[e.size() * 9 / 10], int(e.size()),
                  fit::termination_name(rep.lm.termination), rep.lm.iterations, jerr(s2), jerr(plus));
    }
    const int n = N - 1;
    if (oracle_n > 0)
      std::printf("oracle: mean over frames of the median vertex error: stage 2 %.2f px, flow destinations %.2f px; "
                  "aligned MPJPE %.1f -> %.1f mm\n",
                  oracle_med[0] / oracle_n, oracle_med[1] / oracle_n, oracle_mp[0] / oracle_n, oracle_mp[1] / oracle_n);
    const char* rn[5] = {"torso+hips", "legs", "arms", "head+neck", "hands"};
    for (int g = 0; g < 5; ++g)
      if (reg_n[g] > 0)
        std::printf("oracle region %-10s: %5.1f vertices/frame, mean err stage 2 %.2f px, flow destinations %.2f px\n", rn[g],
                    reg_n[g] / n, reg_e0[g] / reg_n[g], reg_e[g] / reg_n[g]);
    std::sort(all_ms.begin(), all_ms.end());
    std::printf("track_eval bench: stage 3 (track::Tracker::refine) at %dx%d, %d threads, %d rounds, %d frames of the "
                "synthetic 01_03 video (shared machine: noisy)\n",
                W, H, threads, to.rounds, n);
    std::printf("  per frame: mean %.1f ms, median %.1f ms (texture %.1f, synthetic image %.1f, flow %.1f, LM %.1f; %.1f "
                "LM iterations, %.1f full + %.1f residual-only evaluations taking %.1f ms; LM CPU %.1f ms the calling thread)\n",
                sum[0] / n, all_ms[all_ms.size() / 2], sum[1] / n, sum[2] / n, sum[3] / n, sum[4] / n, double(its) / n,
                double(evals) / n, double(res_evals) / n, sum[5] / n, cpu_lm / n);
    std::printf("  CPU time per frame: %.1f ms all threads (getrusage), %.1f ms the calling thread; LM problem %.0f F_tex "
                "vertices, %.0f unknowns on average\n",
                cpu_proc / n, cpu_thread / n, tex_v / n, free_p / n);
    std::printf("  flow: person ROI %.0fx%.0f px on average, computed at 1/%d resolution (%.0fx%.0f), both directions; "
                "CPU %.1f ms all threads, %.1f ms the calling thread\n",
                roi_w / n, roi_h / n, to.flow.downscale, roi_w / n / to.flow.downscale, roi_h / n / to.flow.downscale,
                cpu_flow_all / n, cpu_flow / n);
    std::printf("RESULT stage3_ms=%.3f flow_ms=%.3f lm_ms=%.3f flow_w=%.0f flow_h=%.0f cpu_ms=%.3f\n", sum[0] / n,
                sum[3] / n, sum[4] / n, roi_w / n / to.flow.downscale, roi_h / n / to.flow.downscale, cpu_proc / n);
    return 0;
  }
  ThreadPool pool(threads);
  Metrics res[2];
  std::vector<double> preds[2];
  int found[2] = {0, 0}, tracked = 0, half_flows = 0;
  double ms3 = 0;
  for (int run = 0; run < 2; ++run) {
    capture::CaptureOptions co;
    co.models_dir = models;
    co.track = run == 1;
    co.track_options = options_from_env();
    co.video = true;
    co.landmark_weights = mode != "gt";  // gt: measurements with the synthetic checks' noise
    capture::Capture cap;
    if (!(st = cap.init(co, W, H, &pool)).ok()) return fail(st.message());
    Prng rng(seed);  // same measurement noise in both runs
    std::vector<double> pred(size_t(N) * 66, 0.0);
    capture::FrameResult* r = new capture::FrameResult;
    for (int f = 0; f < N; ++f) {
      if (mode == "gt") {
        fit::FitFrame ff;
        measure_gt(msrc, cam, motion.frames[f], rng, &ff);
        st = cap.process_measured(images[f], f, ff, r);
      } else {
        st = cap.process(images[f], f, r);
      }
      if (!st.ok()) return fail(st.message());
      found[run] += r->person;
      if (run == 1) tracked += r->tracked, ms3 += r->ms_stage3, half_flows += r->track_half_res_flows;
      if (verbose) {
        double e = 0;
        for (int j = 0; j < 22; ++j) {
          double d2 = 0;
          for (int k = 0; k < 3; ++k)
            d2 += std::pow(r->joints3d[j][k] - r->joints3d[0][k] - gt[size_t(f) * 66 + 3 * j + k] + gt[size_t(f) * 66 + k], 2);
          e += std::sqrt(d2) / 22;
        }
        std::fprintf(stderr, "run %d frame %d: person %d tracked %d tex %d, aligned MPJPE %.1f mm, stage 3 %.1f ms, "
                     "facing swapped %d (BlazePose facing %.3f m2)\n", run, f, int(r->person), int(r->tracked), r->track_vertices,
                     1000 * e, r->ms_stage3, int(r->facing_swapped),
                     (r->facing_swapped ? -1 : 1) * measure::world_facing(cap.measurements()));
      }
      if (r->person)
        for (int j = 0; j < 22; ++j)
          for (int k = 0; k < 3; ++k) pred[size_t(f) * 66 + 3 * j + k] = r->joints3d[j][k];
      else if (f > 0)  // nobody found: hold the previous estimate (counted in the metrics)
        std::copy(pred.begin() + size_t(f - 1) * 66, pred.begin() + size_t(f) * 66, pred.begin() + size_t(f) * 66);
    }
    delete r;
    // frames before the first detection take its estimate (held, counted in the metrics)
    int first = -1;
    for (int f = 0; f < N && first < 0; ++f)
      if (pred[size_t(f) * 66 + 2] > 0) first = f;
    if (first < 0) return fail("nobody found in any rendered frame");
    for (int f = 0; f < first; ++f)
      std::copy(pred.begin() + size_t(first) * 66, pred.begin() + size_t(first + 1) * 66, pred.begin() + size_t(f) * 66);
    res[run] = metrics(pred, gt, N, cam);
    preds[run] = pred;
  }
  if (breakdown) print_breakdown(preds, gt, N);
  std::printf("track_eval synth: %s, %d frames (every %d-th of %s, %d Hz), %dx%d, seed %llu, %d threads\n",
              mode == "gt" ? "stage 1 replaced by ground-truth measurements with noise (2 px + 2 px per-frame shift, "
                             "5 deg + 2 deg per-frame rotation)"
                           : "stages 1-3 on the rendered frames",
              N, step, bvh_path.c_str(), int(std::lround(1.0 / (bvh.frame_time * step))), W, H,
              (unsigned long long)seed, threads);
  std::printf("  person found: %d / %d frames without tracking, %d / %d with; stage 3 refined %d frames, %.1f ms/frame, "
              "%d flows at half resolution\n",
              found[0], N, found[1], N, tracked, ms3 / N, half_flows);
  const char* label[2] = {"stages 1-2 (no tracking)", "stages 1-3 (tracking)   "};
  for (int run = 0; run < 2; ++run)
    std::printf("  %s: MPJPE %.1f mm, accel error %.2f mm/frame^2 (pelvis-aligned); absolute: MPJPE %.1f mm, accel "
                "error %.2f mm/frame^2\n",
                label[run], res[run].mpjpe_aligned, res[run].accel_aligned, res[run].mpjpe_abs, res[run].accel_abs);
  for (int run = 0; run < 2; ++run)
    std::printf("  %s: 2D (projected joints): error %.2f px, accel error %.2f px/frame^2\n", label[run], res[run].err_2d,
                res[run].accel_2d);
  const double dacc = 100 * (res[1].accel_aligned / res[0].accel_aligned - 1);
  const double dmp = res[1].mpjpe_aligned - res[0].mpjpe_aligned;
  std::printf("  tracking: accel error %+.1f %% (issue: <= -30 %%), MPJPE %+.1f mm (issue: <= 0)  -> %s\n", dacc, dmp,
              (dacc <= -30 && dmp <= 0) ? "meets the issue's bar" : "DOES NOT meet the issue's bar");
  std::printf("RESULT found0=%d found1=%d frames=%d mpjpe0=%.4f mpjpe1=%.4f accel0=%.4f accel1=%.4f absaccel0=%.4f "
              "absaccel1=%.4f absmpjpe0=%.4f absmpjpe1=%.4f accel2d0=%.4f accel2d1=%.4f err2d0=%.4f err2d1=%.4f\n",
              found[0], found[1], N, res[0].mpjpe_aligned, res[1].mpjpe_aligned, res[0].accel_aligned,
              res[1].accel_aligned, res[0].accel_abs, res[1].accel_abs, res[0].mpjpe_abs, res[1].mpjpe_abs, res[0].accel_2d,
              res[1].accel_2d, res[0].err_2d, res[1].err_2d);
  return 0;
}

// joints.csv of mtc capture (io/joints_csv.h): frame,time,joint,name,x,y,z,u,v
Status read_joints_csv(const std::string& path, std::map<int, std::vector<double>>* out) {
  std::ifstream f(path);
  if (!f) return Status::Error(path + ": cannot open");
  std::string line;
  std::getline(f, line);
  if (line.rfind("frame,", 0) != 0) return Status::Error(path + ": not a joints.csv (header '" + line + "')");
  while (std::getline(f, line)) {
    int fr = 0, j = 0;
    double tm = 0, x = 0, y = 0, z = 0, u = NAN, v = NAN;
    char name[64];
    if (std::sscanf(line.c_str(), "%d,%lf,%d,%63[^,],%lf,%lf,%lf,%lf,%lf", &fr, &tm, &j, name, &x, &y, &z, &u, &v) < 7)
      return Status::Error(path + ": bad row '" + line + "'");
    if (j < 0 || j >= M::kNumBodyJoints) continue;
    std::vector<double>& vals = (*out)[fr];
    if (vals.empty()) vals.assign(5 * M::kNumBodyJoints, NAN);
    vals[5 * j] = x, vals[5 * j + 1] = y, vals[5 * j + 2] = z, vals[5 * j + 3] = u, vals[5 * j + 4] = v;
  }
  return Status::Ok();
}

int run_video(int argc, char** argv) {
  if (argc < 4) return fail("video needs TRACKED/joints.csv UNTRACKED/joints.csv [--size WxH]");
  int W = 0, H = 0;
  for (int i = 4; i + 1 < argc; ++i)
    if (std::string(argv[i]) == "--size" && !parse_size(argv[i + 1], &W, &H)) return fail("--size: expected WxH");
  std::map<int, std::vector<double>> A, B;
  Status st = read_joints_csv(argv[2], &A);
  if (st.ok()) st = read_joints_csv(argv[3], &B);
  if (!st.ok()) return fail(st.message());
  // all: joints 0..21 on three consecutive frames of both runs; seen: of those, the joint-frames
  // whose projection lies inside the W x H image on all three frames of both runs (the joints the
  // video shows; arms and legs below the frame edge have no image evidence for either run).
  double sum[2][2] = {{0, 0}, {0, 0}};
  long n[2] = {0, 0};
  const std::map<int, std::vector<double>>* S[2] = {&A, &B};
  for (const auto& kv : A) {
    const int f = kv.first;
    bool ok = true;
    for (int s = 0; s < 2 && ok; ++s)
      for (int d = -1; d <= 1 && ok; ++d) ok = S[s]->count(f + d) > 0;
    if (!ok) continue;
    for (int j = 0; j < M::kNumBodyJoints; ++j) {
      double acc[2];
      bool fin = true, seen = W > 0;
      for (int s = 0; s < 2; ++s) {
        double d2 = 0;
        for (int k = 0; k < 3; ++k) {
          const double a = S[s]->at(f + 1)[5 * j + k] - 2 * S[s]->at(f)[5 * j + k] + S[s]->at(f - 1)[5 * j + k];
          d2 += a * a;
        }
        acc[s] = std::sqrt(d2);
        fin = fin && std::isfinite(acc[s]);
        for (int d = -1; d <= 1; ++d) {
          const double u = S[s]->at(f + d)[5 * j + 3], v = S[s]->at(f + d)[5 * j + 4];
          seen = seen && u >= 0 && v >= 0 && u < W && v < H;
        }
      }
      if (!fin) continue;
      for (int g = 0; g < 2; ++g) {
        if (g == 1 && !seen) continue;
        sum[g][0] += acc[0], sum[g][1] += acc[1];
        ++n[g];
      }
    }
  }
  if (n[0] == 0) return fail("no joint seen on three consecutive frames in both runs");
  std::printf("track_eval video: %s (tracking) vs %s (--no-track)\n", argv[2], argv[3]);
  const char* what[2] = {"all body joints 0..21        ", "joints inside the frame      "};
  double a[2] = {0, 0}, b[2] = {0, 0};
  for (int g = 0; g < 2; ++g) {
    if (n[g] == 0) continue;
    a[g] = 1000 * sum[g][0] / n[g], b[g] = 1000 * sum[g][1] / n[g];
    std::printf("  %s: mean joint acceleration %.2f mm/frame^2 with tracking, %.2f without: %+.1f %% (issue: <= -30 %%; "
                "%ld joint-frames)\n",
                what[g], a[g], b[g], 100 * (a[g] / b[g] - 1), n[g]);
  }
  std::printf("RESULT accel_track=%.4f accel_notrack=%.4f seen_accel_track=%.4f seen_accel_notrack=%.4f\n", a[0], b[0],
              a[1], b[1]);
  return 0;
}

// track_eval capture Y4M [--frames N] [--upper-body] [--threads T]: capture::Capture in-process
// on a video, without and with stage 3 (options from XT_*), and the mean joint acceleration of
// both (all joints 0..21; joints inside the frame) — the experiment loop behind franck.sh.
int run_capture(int argc, char** argv) {
  if (argc < 3) return fail("capture needs a video");
  int frames = 100, threads = 2;
  bool upper = false;
  std::string models = "models";
  for (int i = 3; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--upper-body") upper = true;
    else if (a == "--frames" && i + 1 < argc) frames = std::atoi(argv[++i]);
    else if (a == "--threads" && i + 1 < argc) threads = std::atoi(argv[++i]);
    else if (a == "--models" && i + 1 < argc) models = argv[++i];
    else return fail("unknown option " + a);
  }
  std::vector<std::vector<double>> X[2];  // per run, per frame: [22][5] x, y, z, u, v (empty: nobody)
  ThreadPool pool(threads);
  int W = 0, H = 0;
  for (int run = 0; run < 2; ++run) {
    io::FrameSourceOptions so;
    so.max_frames = frames;
    std::unique_ptr<io::FrameSource> src;
    Status st = io::open_frame_source(argv[2], so, &src);
    if (!st.ok()) return fail(st.message());
    W = src->width(), H = src->height();
    capture::CaptureOptions co;
    co.models_dir = models;
    co.upper_body = upper;
    co.track = run == 1;
    co.track_options = options_from_env();
    // As mtc capture: the source's frame rate times stage 1's ROI smoothing (franck.mp4 is 24 fps;
    // the default 30 gave different stage-1 ROIs, so this loop disagreed with bars.sh before).
    if (src->fps() > 0) co.fps = src->fps();
    capture::Capture cap;
    if (!(st = cap.init(co, W, H, &pool)).ok()) return fail(st.message());
    ImageU8 frame;
    frame.reserve(W, H, 3);
    capture::FrameResult* r = new capture::FrameResult;
    for (int f = 0;; ++f) {
      bool end = false;
      if (!(st = src->next(&frame, &end)).ok()) return fail(st.message());
      if (end) break;
      if (!(st = cap.process(frame, f, r)).ok()) return fail(st.message());
      std::vector<double> v;
      if (r->person)
        for (int j = 0; j < 22; ++j)
          v.insert(v.end(), {r->joints3d[j][0], r->joints3d[j][1], r->joints3d[j][2], r->joints2d[j][0], r->joints2d[j][1]});
      X[run].push_back(v);
    }
    delete r;
  }
  double sum[2][2] = {{0, 0}, {0, 0}};
  long n[2] = {0, 0};
  const int N = int(std::min(X[0].size(), X[1].size()));
  for (int f = 1; f + 1 < N; ++f) {
    bool ok = true;
    for (int s = 0; s < 2; ++s)
      for (int d = -1; d <= 1; ++d) ok = ok && !X[s][f + d].empty();
    if (!ok) continue;
    for (int j = 0; j < 22; ++j) {
      double acc[2];
      bool seen = true;
      for (int s = 0; s < 2; ++s) {
        double d2 = 0;
        for (int k = 0; k < 3; ++k) {
          const double a = X[s][f + 1][5 * j + k] - 2 * X[s][f][5 * j + k] + X[s][f - 1][5 * j + k];
          d2 += a * a;
        }
        acc[s] = std::sqrt(d2);
        for (int d = -1; d <= 1; ++d) {
          const double u = X[s][f + d][5 * j + 3], v = X[s][f + d][5 * j + 4];
          seen = seen && u >= 0 && v >= 0 && u < W && v < H;
        }
      }
      for (int g = 0; g < 2; ++g) {
        if (g == 1 && !seen) continue;
        sum[g][0] += acc[1], sum[g][1] += acc[0];
        ++n[g];
      }
    }
  }
  if (std::getenv("XT_BREAKDOWN")) {  // per joint and axis: mean |a| of both runs (camera frame, mm/frame²)
    for (int j = 0; j < 22; ++j) {
      double a[2][4] = {};
      int cnt = 0;
      for (int f = 1; f + 1 < N; ++f) {
        bool ok = true;
        for (int s = 0; s < 2; ++s)
          for (int d = -1; d <= 1; ++d) ok = ok && !X[s][f + d].empty();
        if (!ok) continue;
        ++cnt;
        for (int s = 0; s < 2; ++s) {
          double d2 = 0;
          for (int k = 0; k < 3; ++k) {
            const double e = X[s][f + 1][5 * j + k] - 2 * X[s][f][5 * j + k] + X[s][f - 1][5 * j + k];
            a[s][1 + k] += std::fabs(e), d2 += e * e;
          }
          a[s][0] += std::sqrt(d2);
        }
      }
      if (cnt)
        std::printf("    %2d %-12s no-track %6.1f [%5.1f %5.1f %5.1f]  track %6.1f [%5.1f %5.1f %5.1f]\n", j, M::kJointNames[j],
                    1000 * a[0][0] / cnt, 1000 * a[0][1] / cnt, 1000 * a[0][2] / cnt, 1000 * a[0][3] / cnt,
                    1000 * a[1][0] / cnt, 1000 * a[1][1] / cnt, 1000 * a[1][2] / cnt, 1000 * a[1][3] / cnt);
    }
  }
  for (int g = 0; g < 2; ++g)
    if (n[g] > 0)
      std::printf("  %s: %.2f mm/frame^2 with tracking, %.2f without: %+.1f %% (%ld joint-frames)\n",
                  g == 0 ? "all joints 0..21     " : "joints inside frame  ", 1000 * sum[g][0] / n[g], 1000 * sum[g][1] / n[g],
                  100 * (sum[g][0] / sum[g][1] - 1), n[g]);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 2 && std::string(argv[1]) == "synth") return run_synth(argc, argv);
  if (argc >= 2 && std::string(argv[1]) == "video") return run_video(argc, argv);
  if (argc >= 2 && std::string(argv[1]) == "capture") return run_capture(argc, argv);
  std::fprintf(stderr, "usage: track_eval synth --bvh CLIP.bvh --background IMG [options] | track_eval video A.csv B.csv\n");
  return 2;
}
