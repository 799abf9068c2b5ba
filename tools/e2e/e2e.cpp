// tools/e2e/e2e.cpp — the rendered end-to-end benchmark (make eval-e2e, mk/e2e.mk). Not part of mtc.
//
//   e2e gen --out DIR [--full | --fixture] [--tuning-extra] [--bvh-dir DIR | --bvh FILE] [--models DIR]
//     Scenes for Blender and their ground truth: DIR/mesh.bin (topology, UVs, clothing part per
//     triangle), and per clip DIR/<clip>/{verts.bin, scene.json, gt.txt}. The subset is the fixed
//     table of gen.h; --full adds the full set (40 clips of 40 frames drawn from a fixed seed).
//     --tuning-extra adds 6 tuning clips to choose settings on (gen.h tuning_extra_clips).
//     --fixture: only the clip of tests/test_e2e.cpp's fixture (tools/e2e/make_fixture.sh).
//     --bvh FILE makes clips of any CMU-named clip instead (held-out part, the conditions of the
//     subset). Formats: tools/e2e/README.md.
//   e2e score --data DIR --frames DIR [--holistic DIR] [--json OUT] [--models DIR] [--threads T]
//             [--per-frame] [--no-track] [--body-net lite|full|heavy] [--part tuning|heldout]
//     Runs mtc in-process on the rendered frames (stage 2 per frame without stage 3, and with
//     stage 3), takes stage 1's BlazePose world landmarks and, with --holistic, MediaPipe
//     Holistic's (tools/e2e/holistic.sh), and prints the metrics table (tools/e2e/metrics.h),
//     also written as JSON.
#include <algorithm>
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

#include <Eigen/Dense>
#include <sys/stat.h>

#include "capture/capture.h"
#include "cmu_retarget.h"
#include "core/prng.h"
#include "core/rotation.h"
#include "core/thread_pool.h"
#include "gen.h"
#include "gt.h"
#include "io/image_codec.h"
#include "metrics.h"
#include "model/body_model.h"

using namespace mtc;
using namespace mtc::e2e;
namespace M = mtc::model;

namespace {

int fail(const std::string& msg) {
  std::fprintf(stderr, "e2e: %s\n", msg.c_str());
  return 1;
}

Status read_file(const std::string& path, std::string* out) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return Status::Error(path + ": cannot open");
  std::stringstream ss;
  ss << f.rdbuf();
  *out = ss.str();
  return Status::Ok();
}

Status write_bytes(const std::string& path, const void* data, size_t n) {
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return Status::Error(path + ": cannot write");
  const bool ok = std::fwrite(data, 1, n, f) == n;
  return std::fclose(f) == 0 && ok ? Status::Ok() : Status::Error(path + ": write failed");
}

// ------------------------------------------------------------------ clothing parts
// Part of a triangle by the main skinning joint of its vertices (majority): 0 head and neck,
// 1 hands, 2 torso, 3 upper arms, 4 forearms, 5 hips and thighs, 6 shins, 7 feet, 8 hair
// (head vertices above the forehead or behind the head's joint), 9 eyes, 10 brows, 11 lips.
int part_of_joint(int j) {
  if (j == M::kWristL || j == M::kWristR || j >= M::kHandL) return 1;
  switch (j) {
    case M::kHead: case M::kNeck: return 0;
    case M::kShoulderL: case M::kShoulderR: return 3;
    case M::kElbowL: case M::kElbowR: return 4;
    case M::kPelvis: case M::kHipL: case M::kHipR: return 5;
    case M::kKneeL: case M::kKneeR: return 6;
    case M::kAnkleL: case M::kAnkleR: case M::kToeL: case M::kToeR: return 7;
    default: return 2;
  }
}

struct V3d {
  double x, y, z;
};
double dist(V3d a, V3d b) { return std::sqrt((a.x - b.x) * (a.x - b.x) + (a.y - b.y) * (a.y - b.y) + (a.z - b.z) * (a.z - b.z)); }

std::vector<uint8_t> triangle_parts(const M::BodyModel& m) {
  const int V = m.num_vertices(), T = m.num_triangles();
  std::vector<int> vp(V);
  const double* J = m.rest_joints();
  const double hy = J[3 * M::kHead + 1], hz = J[3 * M::kHead + 2];
  for (int v = 0; v < V; ++v) {
    const int32_t* js = m.skin_joints() + M::kMaxInfluences * size_t(v);
    const float* ws = m.skin_weights() + M::kMaxInfluences * size_t(v);
    int best = 0;
    for (int q = 1; q < M::kMaxInfluences; ++q)
      if (ws[q] > ws[best]) best = q;
    vp[v] = part_of_joint(js[best]);
    const float* r = m.rest_vertices() + 3 * size_t(v);
    if (vp[v] == 0 && (r[1] > hy + 0.085 || (r[2] < hz - 0.02 && r[1] > hy - 0.02))) vp[v] = 8;
  }
  // face features on the head (the body net's detector looks for a face): eyes (9) around
  // BlazePose's eye keypoints, brows (10) above them, lips (11) along the mouth corners; the
  // keypoints at rest come from the model's keypoint map (camera axes, pelvis at 0 -> model frame)
  M::Evaluator ev;
  if (ev.init(&m).ok()) {
    const int ids[4] = {2, 5, 9, 10};  // left eye, right eye, mouth left, mouth right
    double K[12];
    ev.keypoints(M::Params(), ids, 4, K, nullptr);
    V3d kp[4];
    for (int i = 0; i < 4; ++i) kp[i] = {K[3 * i] + J[0], -K[3 * i + 1] + J[1], -K[3 * i + 2] + J[2]};
    for (int v = 0; v < V; ++v) {
      if (vp[v] != 0) continue;
      const float* r = m.rest_vertices() + 3 * size_t(v);
      const V3d x{r[0], r[1], r[2]};
      if (x.z < hz) continue;  // front half of the head only
      for (int e = 0; e < 2; ++e) {
        if (dist(x, kp[e]) < 0.013) vp[v] = 9;
        const V3d brow{kp[e].x, kp[e].y + 0.022, kp[e].z};
        if (dist(x, brow) < 0.009 || dist(x, V3d{brow.x + (e ? -0.009 : 0.009), brow.y, brow.z}) < 0.008) vp[v] = 10;
      }
      // lips: near the segment between the mouth corners
      const V3d a = kp[2], b = kp[3];
      const V3d ab{b.x - a.x, b.y - a.y, b.z - a.z};
      const double L2 = ab.x * ab.x + ab.y * ab.y + ab.z * ab.z;
      const double t = std::clamp(((x.x - a.x) * ab.x + (x.y - a.y) * ab.y + (x.z - a.z) * ab.z) / L2, 0.0, 1.0);
      if (dist(x, V3d{a.x + t * ab.x, a.y + t * ab.y, a.z + t * ab.z}) < 0.006) vp[v] = 11;
    }
  }
  std::vector<uint8_t> tp(T);
  for (int t = 0; t < T; ++t) {
    int votes[12] = {};
    for (int k = 0; k < 3; ++k) ++votes[vp[m.triangles()[3 * t + k]]];
    int best = 0;
    for (int p = 1; p < 12; ++p)
      if (votes[p] > votes[best]) best = p;
    tp[t] = uint8_t(best);
  }
  return tp;
}

// mesh.bin: int32 V, T; int32 triangles [T][3]; float32 corner UVs [T][3][2] (v up);
// uint8 part [T] (triangle_parts).
Status write_mesh(const std::string& path, const M::BodyModel& m) {
  const int V = m.num_vertices(), T = m.num_triangles();
  std::string b;
  auto put = [&](const void* p, size_t n) { b.append(static_cast<const char*>(p), n); };
  const int32_t hdr[2] = {V, T};
  put(hdr, sizeof hdr);
  put(m.triangles(), sizeof(int32_t) * 3 * size_t(T));
  std::vector<float> uv(6 * size_t(T));
  for (int t = 0; t < T; ++t)
    for (int k = 0; k < 3; ++k) {
      const int u = m.triangle_uvs()[3 * t + k];
      uv[6 * t + 2 * k] = m.uvs()[2 * u], uv[6 * t + 2 * k + 1] = m.uvs()[2 * u + 1];
    }
  put(uv.data(), sizeof(float) * uv.size());
  const std::vector<uint8_t> tp = triangle_parts(m);
  put(tp.data(), tp.size());
  return write_bytes(path, b.data(), b.size());
}

// ------------------------------------------------------------------ small vector helpers
struct V3 {
  double x = 0, y = 0, z = 0;
};
V3 sub(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
V3 add(V3 a, V3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
V3 mul(V3 a, double s) { return {a.x * s, a.y * s, a.z * s}; }
double dot(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
V3 crs(V3 a, V3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
V3 unit(V3 a) { return mul(a, 1.0 / std::sqrt(dot(a, a))); }

// Camera of a clip: X_cam = R (X_world − C); rows of R are the camera's x, y, z in the world.
struct Cam {
  double R[9];
  V3 C;
  V3 to_cam(V3 w) const {
    const V3 d = sub(w, C);
    return {R[0] * d.x + R[1] * d.y + R[2] * d.z, R[3] * d.x + R[4] * d.y + R[5] * d.z, R[6] * d.x + R[7] * d.y + R[8] * d.z};
  }
  V3 dir_to_cam(V3 w) const {
    return {R[0] * w.x + R[1] * w.y + R[2] * w.z, R[3] * w.x + R[4] * w.y + R[5] * w.z, R[6] * w.x + R[7] * w.y + R[8] * w.z};
  }
};

Cam look_at(V3 C, V3 target) {
  Cam c;
  c.C = C;
  const V3 z = unit(sub(target, C)), down{0, 1, 0};
  const V3 x = unit(crs(down, z)), y = crs(z, x);
  const double R[9] = {x.x, x.y, x.z, y.x, y.y, y.z, z.x, z.y, z.z};
  std::memcpy(c.R, R, sizeof R);
  return c;
}

// Ψ of the world frame -> Ψ of the camera frame: the pelvis moves as a point, the root rotation
// turns by R (Rg_0 = C R(θ_0) with C = diag(1, −1, −1), model -> camera axes: body_model.cpp).
M::Params to_camera(const M::Params& w, const Cam& c) {
  M::Params p = w;
  double R0[9], A[9], B[9];
  rodrigues(w.theta[0], R0, nullptr);
  const double C[9] = {1, 0, 0, 0, -1, 0, 0, 0, -1};
  mat_mul(C, c.R, A);
  mat_mul(A, C, B);
  mat_mul(B, R0, A);
  log_rotation(A, p.theta[0]);
  const V3 t = c.to_cam({w.t[0], w.t[1], w.t[2]});
  p.t[0] = t.x, p.t[1] = t.y, p.t[2] = t.z;
  return p;
}

V3 to_blender(V3 c) { return {c.x, -c.y, -c.z}; }  // camera frame -> Blender's camera at the origin

std::string jv(V3 v) {
  char b[96];
  std::snprintf(b, sizeof b, "[%.6f, %.6f, %.6f]", v.x, v.y, v.z);
  return b;
}

// Segment from the camera (origin) to P hits the box (centre, half sizes, axes = rows of Rb), all
// in the camera frame.
bool hidden_by_box(V3 P, V3 centre, V3 half, const V3 axes[3]) {
  double t0 = 0, t1 = 0.999;
  const V3 o = mul(centre, -1.0);  // origin relative to the centre
  const double hs[3] = {half.x, half.y, half.z};
  for (int a = 0; a < 3; ++a) {
    const double oo = dot(o, axes[a]), dd = dot(P, axes[a]);
    if (std::fabs(dd) < 1e-12) {
      if (std::fabs(oo) > hs[a]) return false;
      continue;
    }
    double ta = (-hs[a] - oo) / dd, tb = (hs[a] - oo) / dd;
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta), t1 = std::min(t1, tb);
    if (t0 > t1) return false;
  }
  return true;
}

// θ of one hand drawn from the hand prior: μ + A⁻¹ z, z ~ N(0, s² I), clamped to the limits.
void draw_hand(const M::BodyModel& m, M::Side side, Prng& rng, double s, double* theta_flat) {
  const M::GaussianPrior pr = m.hand_prior(side);
  Eigen::MatrixXd A(pr.dim, pr.dim);
  for (int r = 0; r < pr.dim; ++r)
    for (int c = 0; c < pr.dim; ++c) A(r, c) = pr.A[r * pr.dim + c];
  Eigen::VectorXd z(pr.dim);
  for (int k = 0; k < pr.dim; ++k) z[k] = s * rng.normal();
  const Eigen::VectorXd d = A.colPivHouseholderQr().solve(z);
  for (int k = 0; k < pr.dim; ++k) {
    const int q = pr.first_dof + k;
    theta_flat[q] = std::clamp(pr.mean[k] + d[k], m.limit_lo()[q], m.limit_hi()[q]);
  }
}

struct Palette {
  double skin[3], shirt[3], shirt2[3], trousers[3], shoes[3], hair[3];
  std::string pattern;  // plain | stripes | checks | noise
  bool short_sleeves, shorts;
};

Palette draw_palette(Prng& rng) {
  static const double skins[6][3] = {{0.93, 0.76, 0.65}, {0.85, 0.64, 0.50}, {0.72, 0.52, 0.38},
                                     {0.55, 0.37, 0.25}, {0.38, 0.25, 0.17}, {0.26, 0.17, 0.12}};
  static const double cloth[10][3] = {{0.70, 0.08, 0.08}, {0.10, 0.20, 0.55}, {0.90, 0.90, 0.88}, {0.08, 0.08, 0.09},
                                      {0.15, 0.45, 0.20}, {0.85, 0.70, 0.15}, {0.45, 0.45, 0.48}, {0.55, 0.30, 0.60},
                                      {0.95, 0.45, 0.10}, {0.30, 0.60, 0.80}};
  static const double pants[5][3] = {{0.10, 0.15, 0.35}, {0.06, 0.06, 0.07}, {0.55, 0.45, 0.30}, {0.30, 0.30, 0.32}, {0.20, 0.28, 0.18}};
  static const double hairs[4][3] = {{0.05, 0.04, 0.03}, {0.25, 0.15, 0.08}, {0.60, 0.45, 0.25}, {0.45, 0.45, 0.45}};
  static const char* patterns[4] = {"plain", "stripes", "checks", "noise"};
  Palette p;
  std::memcpy(p.skin, skins[rng.below(6)], sizeof p.skin);
  const int a = int(rng.below(10));
  int b = int(rng.below(10));
  if (b == a) b = (a + 3) % 10;
  std::memcpy(p.shirt, cloth[a], sizeof p.shirt);
  std::memcpy(p.shirt2, cloth[b], sizeof p.shirt2);
  std::memcpy(p.trousers, pants[rng.below(5)], sizeof p.trousers);
  const double shoe = rng.uniform(0.03, 0.6);
  p.shoes[0] = p.shoes[1] = p.shoes[2] = shoe;
  std::memcpy(p.hair, hairs[rng.below(4)], sizeof p.hair);
  p.pattern = patterns[rng.below(4)];
  p.short_sleeves = rng.uniform() < 0.4;
  p.shorts = rng.uniform() < 0.3;
  return p;
}

std::string rgb(const double* c) {
  char b[64];
  std::snprintf(b, sizeof b, "[%.3f, %.3f, %.3f]", c[0], c[1], c[2]);
  return b;
}

// The full set: 40 clips of 40 frames, every condition, from a fixed seed.
std::vector<ClipSpec> full_clips() {
  std::vector<ClipSpec> v;
  Prng rng(424242);
  const char* bg_t[3] = {"building.jpg", "leuvenA.jpg", "aero1.jpg"};
  const char* bg_h[3] = {"home.jpg", "leuvenB.jpg", "aero3.jpg"};
  for (int i = 0; i < 40; ++i) {
    ClipSpec c;
    char name[16];
    std::snprintf(name, sizeof name, "f%02d", i);
    c.name = name;
    const bool tune = i % 2 == 0;
    c.part = tune ? "tuning" : "heldout";
    c.bvh = tune ? "01_01.bvh" : "01_03.bvh";
    const int maxf = tune ? 2752 : 4511;
    c.frames = 40;
    c.first = int(rng.below(uint64_t(maxf - 4 * c.frames - 1)));
    c.azimuth = rng.uniform(0, 360);
    const double er = rng.uniform();
    c.elevation = er < 0.5 ? rng.uniform(-10, 15) : er < 0.8 ? rng.uniform(15, 30) : rng.uniform(30, 55);
    const bool hd = rng.uniform() < 0.5;
    c.width = hd ? 1280 : 640, c.height = hd ? 720 : 480;
    c.focal_factor = rng.uniform(0.8, 1.6);
    const double cr = rng.uniform();
    c.cut = cr < 0.75 ? 0 : cr < 0.9 ? 1 : 2;
    c.occluder = rng.uniform() < 0.2;
    c.light = rng.uniform() < 0.5 ? "sun" : "indoor";
    c.background = (tune ? bg_t : bg_h)[rng.below(3)];
    c.seed = (tune ? 11000 : 12000) + uint64_t(i);
    // distance: full body from 1.15 x the distance at which the person fills the frame height
    // (person 80-900 px tall) up to 8 m; cut views 1.5-2.5 m
    const double f = c.focal_factor * std::max(c.width, c.height);
    const double dmin = std::max(1.5, 1.15 * 1.9 * f / c.height);
    c.distance = c.cut ? rng.uniform(1.5, 2.5) : rng.uniform(std::min(dmin, 7.5), 8.0);
    v.push_back(c);
  }
  return v;
}

int cmd_gen(int argc, char** argv) {
  std::string out, models = "models", bvh_dir, bvh_file;
  bool full = false, fixture = false, tuning_extra = false;
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--full") { full = true; continue; }
    if (a == "--fixture") { fixture = true; continue; }
    if (a == "--tuning-extra") { tuning_extra = true; continue; }
    if (i + 1 >= argc) return fail("option " + a + " needs a value");
    const std::string v = argv[++i];
    if (a == "--out") out = v;
    else if (a == "--models") models = v;
    else if (a == "--bvh-dir") bvh_dir = v;
    else if (a == "--bvh") bvh_file = v;
    else return fail("gen: unknown option " + a);
  }
  if (out.empty()) return fail("gen needs --out DIR");
  mkdir(out.c_str(), 0755);
  M::BodyModel model;
  Status st = M::BodyModel::load_file(models + "/body.mtcmodel", &model);
  if (!st.ok()) return fail(st.message());
  if (!(st = write_mesh(out + "/mesh.bin", model)).ok()) return fail(st.message());
  std::vector<ClipSpec> clips = subset_clips();
  if (full) {
    const std::vector<ClipSpec> f = full_clips();
    clips.insert(clips.end(), f.begin(), f.end());
  }
  if (tuning_extra) {
    const std::vector<ClipSpec> t = tuning_extra_clips();
    clips.insert(clips.end(), t.begin(), t.end());
  }
  if (fixture) clips = fixture_clips();
  if (!bvh_file.empty()) {  // any CMU-named clip: the held-out conditions of the subset, from its start
    std::vector<ClipSpec> c = subset_clips();
    clips.clear();
    int n = 0;
    for (ClipSpec s : c) {
      if (s.part != "heldout") continue;
      s.bvh = bvh_file, s.first = 40 * n++, s.name = "b" + s.name.substr(1);
      clips.push_back(s);
    }
  }
  M::Evaluator ev;
  if (!(st = ev.init(&model)).ok()) return fail(st.message());
  const int V = model.num_vertices();
  std::map<std::string, wt::Bvh> bvhs;
  std::string list;
  for (const ClipSpec& cs : clips) {
    const std::string path = cs.bvh.find('/') != std::string::npos ? cs.bvh : bvh_dir + "/" + cs.bvh;
    if (!bvhs.count(path)) {
      std::string text;
      if (!(st = read_file(path, &text)).ok()) return fail(st.message());
      wt::Bvh b;
      if (!(st = wt::bvh_read(text, path, &b)).ok()) return fail(st.message());
      bvhs[path] = b;
    }
    const wt::Bvh& whole = bvhs[path];
    const int step = 4;
    if (cs.first + step * (cs.frames - 1) >= whole.num_frames)
      return fail(path + ": clip " + cs.name + " needs frames up to " + std::to_string(cs.first + step * (cs.frames - 1)));
    wt::Bvh seg = whole;
    seg.num_frames = step * (cs.frames - 1) + 1;
    seg.values.assign(whole.values.begin() + size_t(cs.first) * whole.num_channels,
                      whole.values.begin() + size_t(cs.first + seg.num_frames) * whole.num_channels);
    cmu::Motion motion;
    if (!(st = cmu::retarget(seg, model, step, cs.frames, 0.0, &motion)).ok()) return fail(cs.name + ": " + st.message());
    const int N = int(motion.frames.size());
    Prng rng(cs.seed);
    // shape, hands, expressions: two draws interpolated over the clip
    double phi[M::kMaxShape] = {};
    for (int k = 0; k < model.num_shape(); ++k) phi[k] = std::clamp(0.8 * rng.normal(), -2.0, 2.0);
    std::vector<double> hand0(M::kNumDof, 0.0), hand1(M::kNumDof, 0.0);
    for (M::Side s : {M::kLeft, M::kRight}) draw_hand(model, s, rng, 0.7, hand0.data()), draw_hand(model, s, rng, 0.7, hand1.data());
    const int NE = std::min(model.num_expr(), int(fit::ModelSource::kExprFit));
    double sig0[M::kMaxExpr] = {}, sig1[M::kMaxExpr] = {};
    for (int q = 0; q < 3; ++q) sig0[rng.below(NE)] = rng.uniform(0.2, 0.7), sig1[rng.below(NE)] = rng.uniform(0.2, 0.7);
    // world frame: pelvis mean at the origin
    V3 mean;
    for (const M::Params& p : motion.frames) mean = add(mean, mul(V3{p.t[0], p.t[1], p.t[2]}, 1.0 / N));
    std::vector<M::Params> world(N);
    std::vector<double> verts(3 * size_t(V)), joints(3 * M::kNumJoints);
    double floor_y = -1e9, top_y = 1e9;
    for (int f = 0; f < N; ++f) {
      M::Params p = motion.frames[f];
      const double a = N > 1 ? double(f) / (N - 1) : 0.0;
      p.t[0] -= mean.x, p.t[1] -= mean.y, p.t[2] -= mean.z;
      std::memcpy(p.phi, phi, sizeof phi);
      for (int q = 3 * M::kHandL; q < M::kNumDof; ++q) (&p.theta[0][0])[q] = (1 - a) * hand0[q] + a * hand1[q];
      for (int q = 0; q < NE; ++q) p.sigma[q] = (1 - a) * sig0[q] + a * sig1[q];
      world[f] = p;
      ev.vertices(p, verts.data(), nullptr, 0, nullptr);
      double lo = -1e9, hi = 1e9;
      for (int v = 0; v < V; ++v) lo = std::max(lo, verts[3 * v + 1]), hi = std::min(hi, verts[3 * v + 1]);
      floor_y = std::max(floor_y, lo), top_y = std::min(top_y, hi);
    }
    // camera: aim at the body's middle (full), or so that the lower image edge cuts at the knees / waist
    const double height = floor_y - top_y;
    const double f_px = cs.focal_factor * std::max(cs.width, cs.height);
    const double extent = cs.height / f_px * cs.distance;  // metres seen vertically at the aim distance
    double aim_h = 0.5 * height;                            // above the floor
    if (cs.cut == 1) aim_h = 0.28 * height + 0.5 * extent;
    if (cs.cut == 2) aim_h = 0.55 * height + 0.5 * extent;
    const V3 aim{0, floor_y - aim_h, 0};
    const double az = cs.azimuth * M_PI / 180, el = cs.elevation * M_PI / 180;
    // azimuth 0: in front (−z); 90: on the subject's left (+x: the retarget puts the left hip on +x)
    const V3 C = add(aim, mul(V3{std::sin(az) * std::cos(el), -std::sin(el), -std::cos(az) * std::cos(el)}, cs.distance));
    const Cam cam = look_at(C, aim);
    const PinholeCamera pin = PinholeCamera::default_for(cs.width, cs.height, f_px);
    // occluder: an upright box standing on the floor 45 % of the way to the subject, facing the camera
    V3 occ_c, occ_half, occ_ax[3];
    const V3 toward = unit(V3{C.x, 0, C.z});
    if (cs.occluder) {
      const V3 pos = mul(V3{C.x, 0, C.z}, 0.45);
      const double side = (rng.uniform() - 0.5) * 0.4;
      const V3 right = crs(V3{0, 1, 0}, toward);
      occ_half = {0.35, 0.5 * 0.55 * height, 0.15};
      occ_c = add(add(V3{pos.x, floor_y - occ_half.y, pos.z}, mul(right, side)), V3{});
      occ_ax[0] = unit(crs(V3{0, 1, 0}, toward)), occ_ax[1] = {0, 1, 0}, occ_ax[2] = toward;
    }
    V3 occ_cc = cam.to_cam(occ_c), occ_axc[3];
    for (int a = 0; a < 3; ++a) occ_axc[a] = cam.dir_to_cam(occ_ax[a]);
    // clothing, skin, light
    const Palette pal = draw_palette(rng);
    const double sun_el = rng.uniform(40, 70) * M_PI / 180, sun_az = rng.uniform(0, 2 * M_PI);
    const V3 sun_dir_w{std::cos(sun_el) * std::sin(sun_az), std::sin(sun_el), std::cos(sun_el) * std::cos(sun_az)};  // light travels along
    const double sun_energy = rng.uniform(2.0, 5.0), world_strength = rng.uniform(0.3, 0.9);
    const double la = rng.uniform(-1.2, 1.2);
    const V3 key_w = add(V3{0, floor_y - height - 0.8, 0}, mul(unit(V3{C.x * std::cos(la) - C.z * std::sin(la), 0, C.x * std::sin(la) + C.z * std::cos(la)}), 2.5));
    const V3 fill_w = add(V3{0, floor_y - 1.2, 0}, mul(unit(V3{-C.z, 0, C.x}), 3.0));
    const double key_energy = rng.uniform(250, 700), fill_energy = rng.uniform(60, 200);
    // files
    const std::string dir = out + "/" + cs.name;
    mkdir(dir.c_str(), 0755);
    GtClip gt;
    gt.name = cs.name, gt.part = cs.part, gt.motion = cs.bvh + ":" + std::to_string(cs.first) + ":" + std::to_string(step);
    gt.background = cs.background, gt.light = cs.light, gt.width = cs.width, gt.height = cs.height, gt.focal_px = f_px;
    gt.fps = 1.0 / (whole.frame_time * step), gt.num_shape = model.num_shape(), gt.num_expr = NE;
    std::vector<float> vb(size_t(N) * 3 * V);
    for (int f = 0; f < N; ++f) {
      const M::Params pc = to_camera(world[f], cam);
      ev.vertices(pc, verts.data(), nullptr, 0, nullptr);
      ev.joints(pc, joints.data(), nullptr);
      GtFrame g;
      g.index = f;
      char nm[32];
      std::snprintf(nm, sizeof nm, "frame_%04d.jpg", f);
      g.image = nm;
      g.psi = pc;
      for (int q = NE; q < M::kMaxExpr; ++q) g.psi.sigma[q] = 0;
      double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
      for (int v = 0; v < V; ++v) {
        double uv[2];
        pin.project(&verts[3 * v], uv);
        x0 = std::min(x0, uv[0]), x1 = std::max(x1, uv[0]), y0 = std::min(y0, uv[1]), y1 = std::max(y1, uv[1]);
        const V3 b = to_blender({verts[3 * v], verts[3 * v + 1], verts[3 * v + 2]});
        float* o = &vb[(size_t(f) * V + v) * 3];
        o[0] = float(b.x), o[1] = float(b.y), o[2] = float(b.z);
      }
      g.person_px = y1 - y0;
      g.box[0] = std::clamp(x0, 0.0, double(cs.width)), g.box[1] = std::clamp(y0, 0.0, double(cs.height));
      g.box[2] = std::clamp(x1, 0.0, double(cs.width)), g.box[3] = std::clamp(y1, 0.0, double(cs.height));
      for (int j = 0; j < M::kNumJoints; ++j) {
        for (int k = 0; k < 3; ++k) g.joints[j][k] = joints[3 * j + k];
        pin.project(g.joints[j], g.uv[j]);
        const bool in = g.joints[j][2] > 0.05 && g.uv[j][0] >= 0 && g.uv[j][1] >= 0 && g.uv[j][0] < cs.width && g.uv[j][1] < cs.height;
        const bool hid = cs.occluder && hidden_by_box({g.joints[j][0], g.joints[j][1], g.joints[j][2]}, occ_cc, occ_half, occ_axc);
        g.vis[j] = in && !hid;
        if (j < M::kNumBodyJoints) g.partial |= !in, g.occluded |= hid;
      }
      // viewpoint of this frame: the camera seen from the pelvis, in the subject's heading frame
      const V3 pel_w{world[f].t[0], world[f].t[1], world[f].t[2]};
      double R0[9];
      rodrigues(world[f].theta[0], R0, nullptr);
      // forward of the model (+z model) in the world: C · R0 · e_z  (C = diag(1, −1, −1))
      const V3 fwd{R0[2], -R0[5], -R0[8]};
      const V3 to_c = sub(C, pel_w);
      const double fl = std::hypot(fwd.x, fwd.z), tl = std::hypot(to_c.x, to_c.z);
      const double cosa = (fwd.x * to_c.x + fwd.z * to_c.z) / (fl * tl), sina = (fwd.x * to_c.z - fwd.z * to_c.x) / (fl * tl);
      g.azimuth_deg = std::atan2(sina, cosa) * 180 / M_PI;
      g.elevation_deg = std::atan2(-to_c.y, tl) * 180 / M_PI;
      g.distance_m = std::sqrt(dot(to_c, to_c));
      gt.frames.push_back(g);
    }
    if (!(st = write_gt(dir + "/gt.txt", gt)).ok()) return fail(st.message());
    if (!(st = write_bytes(dir + "/verts.bin", vb.data(), sizeof(float) * vb.size())).ok()) return fail(st.message());
    // scene.json (Blender coordinates: the camera at the origin looking along −z, y up)
    std::ostringstream js;
    js << "{\n  \"name\": \"" << cs.name << "\", \"frames\": " << N << ", \"vertices\": " << V << ",\n";
    js << "  \"width\": " << cs.width << ", \"height\": " << cs.height << ", \"focal_px\": " << f_px << ",\n";
    js << "  \"background\": \"" << cs.background << "\", \"light\": \"" << cs.light << "\", \"seed\": " << cs.seed << ",\n";
    js << "  \"skin\": " << rgb(pal.skin) << ", \"shirt\": " << rgb(pal.shirt) << ", \"shirt2\": " << rgb(pal.shirt2)
       << ", \"trousers\": " << rgb(pal.trousers) << ", \"shoes\": " << rgb(pal.shoes) << ", \"hair\": " << rgb(pal.hair) << ",\n";
    js << "  \"pattern\": \"" << pal.pattern << "\", \"short_sleeves\": " << (pal.short_sleeves ? "true" : "false")
       << ", \"shorts\": " << (pal.shorts ? "true" : "false") << ",\n";
    js << "  \"sun_dir\": " << jv(to_blender(cam.dir_to_cam(sun_dir_w))) << ", \"sun_energy\": " << sun_energy
       << ", \"world_strength\": " << world_strength << ",\n";
    js << "  \"key_light\": " << jv(to_blender(cam.to_cam(key_w))) << ", \"key_energy\": " << key_energy
       << ", \"fill_light\": " << jv(to_blender(cam.to_cam(fill_w))) << ", \"fill_energy\": " << fill_energy << ",\n";
    js << "  \"light_target\": " << jv(to_blender(cam.to_cam(V3{0, floor_y - 0.5 * height, 0}))) << ",\n";
    // floor: a 4 m square around the subject on y = floor_y (a shadow catcher)
    js << "  \"floor\": [";
    const double s = 2;
    const V3 fc[4] = {{-s, floor_y, -s}, {s, floor_y, -s}, {s, floor_y, s}, {-s, floor_y, s}};
    for (int k = 0; k < 4; ++k) js << (k ? ", " : "") << jv(to_blender(cam.to_cam(fc[k])));
    js << "],\n  \"occluder\": ";
    if (cs.occluder) {
      js << "[";
      int n = 0;
      for (int sx : {-1, 1})
        for (int sy : {-1, 1})
          for (int sz : {-1, 1}) {
            const V3 p = add(occ_c, add(add(mul(occ_ax[0], sx * occ_half.x), mul(occ_ax[1], sy * occ_half.y)), mul(occ_ax[2], sz * occ_half.z)));
            js << (n++ ? ", " : "") << jv(to_blender(cam.to_cam(p)));
          }
      js << "]";
    } else {
      js << "null";
    }
    js << "\n}\n";
    const std::string jtext = js.str();
    if (!(st = write_bytes(dir + "/scene.json", jtext.data(), jtext.size())).ok()) return fail(st.message());
    char line[256];
    std::snprintf(line, sizeof line, "%s %s %s:%d %dx%d f=%.0f az=%.0f el=%.0f d=%.1f cut=%d occ=%d %s %s person %.0f px\n",
                  cs.name.c_str(), cs.part.c_str(), cs.bvh.c_str(), cs.first, cs.width, cs.height, f_px, cs.azimuth,
                  cs.elevation, cs.distance, cs.cut, int(cs.occluder), cs.light.c_str(), cs.background.c_str(),
                  gt.frames[0].person_px);
    list += line;
  }
  const std::string lp = out + "/clips.txt";
  if (!(st = write_bytes(lp, list.data(), list.size())).ok()) return fail(st.message());
  std::fputs(list.c_str(), stdout);
  return 0;
}

}  // namespace

int cmd_score(int argc, char** argv);

int main(int argc, char** argv) {
  if (argc >= 2 && std::string(argv[1]) == "gen") return cmd_gen(argc, argv);
  if (argc >= 2 && std::string(argv[1]) == "score") return cmd_score(argc, argv);
  std::fprintf(stderr, "usage: e2e gen --out DIR [--full] --bvh-dir DIR | e2e score --data DIR --frames DIR [...]\n");
  return 2;
}
