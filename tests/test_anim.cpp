// tests/test_anim.cpp — animation outputs: the world frame (capture/world_frame.h) on synthetic
// walks and stills with a known floor, the T-pose rest (capture/retarget.h) keeping every joint
// where it was, OSC bytes (io/vmc.h), params.jsonl 0.2, the ARKit map (capture/arkit.h), and
// two end-to-end runs of `mtc capture`: the live VMC stream decoded by npm `osc`
// (tools/vmc_check/check.js) and the README's Blender recipe (tools/blender/import_mtc.py).
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "capture/arkit.h"
#include "capture/outputs.h"
#include "capture/pipeline.h"
#include "core/thread_pool.h"
#include "io/frame_source.h"
#include "capture/foot_contact.h"
#include "capture/retarget.h"
#include "capture/world_frame.h"
#include "core/json.h"
#include "doctest/doctest.h"
#include "io/params_jsonl.h"
#include "io/vmc.h"
#include "model/body_model.h"
#include "support.h"

using namespace mtc;
using mtc_test::run_sh;

namespace {

// Camera pose: world -> camera is X_c = Rcw X_w + c, with the camera PITCH down and ROLL (rad),
// HEIGHT m above the floor. World: Y up. Camera: x right, y down, z forward.
struct Cam {
  double Rcw[9], c[3];
  Cam(double pitch, double roll, double height) {
    // camera axes in world coordinates for a level camera looking along +Z_w: x_c = +X_w,
    // y_c = −Y_w, z_c = +Z_w; then pitch about x_c and roll about z_c.
    const double cp = std::cos(pitch), sp = std::sin(pitch), cr = std::cos(roll), sr = std::sin(roll);
    const double L[9] = {1, 0, 0, 0, -1, 0, 0, 0, 1};                 // level: rows = camera axes
    const double P[9] = {1, 0, 0, 0, cp, -sp, 0, sp, cp};              // pitch (about camera x)
    const double Rr[9] = {cr, -sr, 0, sr, cr, 0, 0, 0, 1};             // roll (about camera z)
    double T[9];
    mul(P, L, T);
    mul(Rr, T, Rcw);
    const double eye[3] = {0, height, -3};  // camera position in world
    for (int r = 0; r < 3; ++r) c[r] = -(Rcw[3 * r] * eye[0] + Rcw[3 * r + 1] * eye[1] + Rcw[3 * r + 2] * eye[2]);
  }
  static void mul(const double* A, const double* B, double* C) {
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) C[3 * r + k] = A[3 * r] * B[k] + A[3 * r + 1] * B[3 + k] + A[3 * r + 2] * B[6 + k];
  }
  void to_cam(const double w[3], double* o) const {
    for (int r = 0; r < 3; ++r) o[r] = Rcw[3 * r] * w[0] + Rcw[3 * r + 1] * w[1] + Rcw[3 * r + 2] * w[2] + c[r];
  }
  void dir_to_cam(const double w[3], double* o) const {
    for (int r = 0; r < 3; ++r) o[r] = Rcw[3 * r] * w[0] + Rcw[3 * r + 1] * w[1] + Rcw[3 * r + 2] * w[2];
  }
};

// A walk along +X_w (facing +X_w), LEAN rad forward, sole noise NOISE m. Stance foot on the
// floor, the swing foot up to 12 cm.
std::vector<capture::FootSample> walk(const Cam& cam, int frames, double lean, double noise, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01(0, 1);
  std::vector<capture::FootSample> seq;
  for (int f = 0; f < frames; ++f) {
    const double x = -1.5 + 3.0 * f / frames, phase = 6.2832 * f / 30;
    capture::FootSample s;
    s.person = true;
    const double pel[3] = {x, 0.95, 0.2 * std::sin(0.05 * f)};
    const double neck[3] = {x + 0.5 * std::sin(lean), 0.95 + 0.5 * std::cos(lean), pel[2]};
    cam.to_cam(pel, s.pelvis);
    cam.to_cam(neck, s.neck);
    for (int foot = 0; foot < 2; ++foot) {
      const double lift = std::fmax(0.0, 0.12 * std::sin(phase + 3.1416 * foot));
      const double z = pel[2] + (foot == 0 ? 0.1 : -0.1);
      const double fx = x + 0.25 * std::cos(phase + 3.1416 * foot);
      const double heel[3] = {fx - 0.1, lift + noise * n01(rng), z}, toe[3] = {fx + 0.12, lift + noise * n01(rng), z};
      cam.to_cam(heel, s.sole[foot == 0 ? capture::kHeelL : capture::kHeelR]);
      cam.to_cam(toe, s.sole[foot == 0 ? capture::kToeL : capture::kToeR]);
    }
    const double fwd[3] = {1, 0, 0};
    cam.dir_to_cam(fwd, s.forward);
    seq.push_back(s);
  }
  return seq;
}

double up_error_deg(const capture::WorldFrame& W, const Cam& cam) {
  const double up_w[3] = {0, 1, 0};
  double u[3];
  cam.dir_to_cam(up_w, u);
  const double d = W.R[3] * u[0] + W.R[4] * u[1] + W.R[5] * u[2];
  return std::acos(std::fmin(1.0, d)) * 180 / 3.14159265358979;
}

// Global joint positions of a skeleton (offsets J x 3, local rotations J x 9 row-major).
std::vector<double> fk(const std::vector<float>& off, const float* R, const float root[3]) {
  const int J = model::kNumJoints;
  std::vector<double> G(size_t(J) * 9), P(size_t(J) * 3);
  for (int j = 0; j < J; ++j) {
    const int p = model::kJointParents[j];
    double L[9];
    for (int k = 0; k < 9; ++k) L[k] = R[9 * j + k];
    if (p < 0) {
      for (int k = 0; k < 9; ++k) G[size_t(k)] = L[k];
      for (int k = 0; k < 3; ++k) P[size_t(k)] = root[k];
      continue;
    }
    Cam::mul(&G[9 * size_t(p)], L, &G[9 * size_t(j)]);
    for (int r = 0; r < 3; ++r) {
      double v = 0;
      for (int k = 0; k < 3; ++k) v += G[9 * size_t(p) + 3 * size_t(r) + size_t(k)] * off[3 * size_t(j) + size_t(k)];
      P[3 * size_t(j) + size_t(r)] = P[3 * size_t(p) + size_t(r)] + v;
    }
  }
  return P;
}

// The mtc binary beside this test binary (build/, build-san/, build-embed/).
using mtc_test::mtc_bin;

}  // namespace

TEST_SUITE("anim") {

TEST_CASE("world frame: a walk seen by a pitched, rolled camera gives the floor's up and height") {
  const Cam cam(0.35, 0.09, 1.6);  // 20° down, 5° roll, 1.6 m up
  // upright body: body vertical and floor agree
  auto seq = walk(cam, 90, 0.0, 0.01, 1);
  capture::WorldFrame W = capture::estimate_world_frame(seq);
  REQUIRE(W.valid);
  CHECK(up_error_deg(W, cam) < 1.0);
  // a body leaning 8° forward the whole walk: the vertical alone is 8° off, the floor fit is not
  seq = walk(cam, 90, 0.14, 0.01, 2);
  W = capture::estimate_world_frame(seq);
  CHECK(up_error_deg(W, cam) < 1.5);
  // floor height: a true floor point is at world y ~ 0; the origin is under the first pelvis
  const double floor_w[3] = {0.7, 0.0, 0.4};
  double fc[3], fw[3];
  cam.to_cam(floor_w, fc);
  W.to_world(fc, fw);
  CHECK(std::fabs(fw[1]) < 0.01);
  double p0[3];
  W.to_world(seq[0].pelvis, p0);
  CHECK(std::fabs(p0[0]) < 1e-9);
  CHECK(std::fabs(p0[2]) < 1e-9);
  CHECK(std::fabs(p0[1] - 0.95) < 0.02);
  // +Z is the facing direction (world +X of the simulation), the rows are orthonormal
  const double fwd_w[3] = {1, 0, 0};
  double fwd_c[3];
  cam.dir_to_cam(fwd_w, fwd_c);
  CHECK(W.R[6] * fwd_c[0] + W.R[7] * fwd_c[1] + W.R[8] * fwd_c[2] > 0.999);
  double det = W.R[0] * (W.R[4] * W.R[8] - W.R[5] * W.R[7]) - W.R[1] * (W.R[3] * W.R[8] - W.R[5] * W.R[6]) +
               W.R[2] * (W.R[3] * W.R[7] - W.R[4] * W.R[6]);
  CHECK(det == doctest::Approx(1).epsilon(1e-9));
  // the causal estimator converges to the same floor by the end of the walk
  capture::WorldFrameEstimator est;
  for (const auto& s : seq) est.add(s);
  CHECK(up_error_deg(est.current(), cam) < 2.0);
}

TEST_CASE("world frame: a still keeps the body's vertical and puts the lowest foot on the floor") {
  const Cam cam(0.2, -0.05, 1.4);
  auto seq = walk(cam, 1, 0.0, 0.0, 3);
  const capture::WorldFrame W = capture::estimate_world_frame(seq);
  REQUIRE(W.valid);
  CHECK(up_error_deg(W, cam) < 0.5);  // the vertical (0.4° off: feet not centred) pulled to the soles' plane
  double lo = 1e9;
  for (int p = 0; p < capture::kSolePoints; ++p) lo = std::fmin(lo, W.height(seq[0].sole[p]));
  CHECK(std::fabs(lo) < 0.005);
  // soles within a few cm (one foot raised, the other's heel and toe 4 mm apart): u is kept
  capture::FootSample s = seq[0];
  for (int k = 0; k < 3; ++k) {
    s.sole[capture::kToeL][k] = s.sole[capture::kHeelL][k] + 0.004 * (k == 0);
    s.sole[capture::kHeelR][k] = s.sole[capture::kHeelL][k] + 0.3 * (s.neck[k] - s.pelvis[k]);  // 15 cm up
    s.sole[capture::kToeR][k] = s.sole[capture::kHeelR][k];
  }
  seq.assign(1, s);
  const capture::WorldFrame W2 = capture::estimate_world_frame(seq);
  double v[3], m[3];
  for (int k = 0; k < 3; ++k) m[k] = 0.25 * (s.sole[0][k] + s.sole[1][k] + s.sole[2][k] + s.sole[3][k]), v[k] = s.neck[k] - m[k];
  const double vl = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  CHECK((W2.R[3] * v[0] + W2.R[4] * v[1] + W2.R[5] * v[2]) / vl > 0.99999);
  CHECK(std::fabs(W2.height(s.sole[capture::kHeelL])) < 0.003);  // the lowest foot is on the floor
  // no person: no frame
  std::vector<capture::FootSample> none(3);
  CHECK_FALSE(capture::estimate_world_frame(none).valid);
}

TEST_CASE("T-pose rest: the posed joints stay where they were, the arms point out and the legs down") {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  io::SkeletonDesc sk;
  for (int j = 0; j < model::kNumJoints; ++j) {
    sk.names.push_back(capture::joint_name(capture::SkeletonNames::kMixamo, j));
    sk.parents.push_back(model::kJointParents[j]);
    for (int k = 0; k < 3; ++k) sk.offsets.push_back(j ? float(0.2 * u(rng)) : 0.f);
  }
  io::MotionFrames m;
  m.frame_count = 2;
  m.joint_count = model::kNumJoints;
  m.kind = io::RotationKind::Matrix;
  for (int f = 0; f < 2; ++f)
    for (int j = 0; j < model::kNumJoints; ++j) {
      double w[3] = {u(rng), u(rng), u(rng)};
      const float wf[3] = {float(w[0]), float(w[1]), float(w[2])};
      float R[9];
      io::axis_angle_to_matrix(wf, R);
      m.rotations.insert(m.rotations.end(), R, R + 9);
    }
  m.root_translation = {0.1f, 0.2f, 0.3f, 0.1f, 0.2f, 0.3f};
  std::vector<double> B;
  const double down[3] = {0, 1, 0};
  capture::tpose_rest(sk, down, &B);
  io::SkeletonDesc st;
  capture::tpose_offsets(sk, B, &st);
  io::MotionFrames mt = m;
  capture::tpose_motion(sk, B, &mt);
  for (int f = 0; f < 2; ++f) {
    const auto a = fk(sk.offsets, &m.rotations[size_t(f) * 62 * 9], &m.root_translation[3 * size_t(f)]);
    const auto b = fk(st.offsets, &mt.rotations[size_t(f) * 62 * 9], &mt.root_translation[3 * size_t(f)]);
    double worst = 0;
    for (size_t i = 0; i < a.size(); ++i) worst = std::fmax(worst, std::fabs(a[i] - b[i]));
    CHECK(worst < 1e-5);
  }
  auto dir = [&](int j, int k) {
    const float* o = &st.offsets[3 * size_t(j)];
    return o[k] / std::sqrt(o[0] * o[0] + o[1] * o[1] + o[2] * o[2]);
  };
  CHECK(dir(model::kElbowL, 0) == doctest::Approx(1).epsilon(1e-5));   // left upper arm: +x
  CHECK(dir(model::kWristR, 0) == doctest::Approx(-1).epsilon(1e-5));  // right forearm: −x
  CHECK(dir(model::kKneeL, 1) == doctest::Approx(1).epsilon(1e-5));    // thigh: down (+y, camera axes)
  CHECK(dir(model::kAnkleR, 1) == doctest::Approx(1).epsilon(1e-5));
}

TEST_CASE("skeleton names: Mixamo and Unity HumanBodyBones, unique, and the fingertips marked") {
  CHECK(std::string(capture::joint_name(capture::SkeletonNames::kMixamo, model::kShoulderL)) == "LeftArm");
  CHECK(std::string(capture::joint_name(capture::SkeletonNames::kMixamo, model::kCollarL)) == "LeftShoulder");
  CHECK(std::string(capture::joint_name(capture::SkeletonNames::kMixamo, model::kHipR)) == "RightUpLeg");
  CHECK(std::string(capture::joint_name(capture::SkeletonNames::kMixamo, model::hand_joint(model::kLeft, model::kIndex, 0))) ==
        "LeftHandIndex1");
  CHECK(std::string(capture::joint_name(capture::SkeletonNames::kUnity, model::hand_joint(model::kRight, model::kPinky, 1))) ==
        "RightLittleIntermediate");
  CHECK(std::string(capture::joint_name(capture::SkeletonNames::kUnity, model::kToeL)) == "LeftToes");
  for (auto sch : {capture::SkeletonNames::kMixamo, capture::SkeletonNames::kUnity}) {
    io::SkeletonDesc sk;
    for (int j = 0; j < model::kNumJoints; ++j) {
      sk.names.push_back(capture::joint_name(sch, j));
      sk.parents.push_back(model::kJointParents[j]);
      sk.offsets.insert(sk.offsets.end(), {0.f, 0.f, 0.f});
    }
    CHECK(sk.validate("names").ok());  // unique, no whitespace
  }
  int tips = 0;
  for (int j = 0; j < model::kNumJoints; ++j) tips += capture::is_fingertip(j);
  CHECK(tips == 10);
}

TEST_CASE("OSC bytes of a VMC frame: bundle header, element sizes, big-endian values, message order") {
  io::VmcBone bone{"Hips", {1.f, 2.f, 3.f}, {0.f, 0.f, 0.f, 1.f}};
  const char* names[1] = {"jawOpen"};
  const float vals[1] = {0.5f};
  io::VmcFrame f;
  f.time = 0.25;
  f.bones = &bone;
  f.bone_count = 1;
  f.blend_names = names;
  f.blend_values = vals;
  f.blend_count = 1;
  std::vector<uint8_t> b;
  std::vector<size_t> ends;
  io::VmcSender::encode(f, true, &b, &ends);
  const std::string s(b.begin(), b.end());
  REQUIRE(b.size() > 40);
  CHECK(s.substr(0, 8) == std::string("#bundle\0", 8));
  CHECK(s.substr(8, 8) == std::string("\0\0\0\0\0\0\0\1", 8));
  // first element: size 20 = "/VMC/Ext/OK\0" (12) + ",i\0\0" (4) + int32 1
  CHECK(s.substr(16, 4) == std::string("\0\0\0\x14", 4));
  CHECK(s.substr(20, 12) == std::string("/VMC/Ext/OK\0", 12));
  CHECK(s.substr(32, 4) == std::string(",i\0\0", 4));
  CHECK(s.substr(36, 4) == std::string("\0\0\0\1", 4));
  // second: /VMC/Ext/T ,f 0.25f = 0x3E800000
  CHECK(s.substr(44, 12) == std::string("/VMC/Ext/T\0\0", 12));
  CHECK(s.substr(56, 4) == std::string(",f\0\0", 4));
  CHECK(s.substr(60, 4) == std::string("\x3E\x80\0\0", 4));
  CHECK(ends.size() == 6);  // OK, T, Root/Pos, 1 bone, 1 blend, Apply
  CHECK(s.find(std::string("/VMC/Ext/Blend/Apply\0\0\0\0,\0\0\0", 28)) == b.size() - 28);
  // unbundled: the same messages back to back, no sizes
  io::VmcSender::encode(f, false, &b, &ends);
  CHECK(std::string(b.begin(), b.begin() + 12) == std::string("/VMC/Ext/OK\0", 12));
  CHECK(ends[0] == 20);
  CHECK(b.size() % 4 == 0);
}

TEST_CASE("params.jsonl 0.2: world transform and foot contacts parse; 0.1 lines are unchanged without them") {
  io::FrameParams p;
  p.person = true;
  float theta[3] = {0, 0, 0};
  p.theta = theta;
  p.joint_count = 1;
  std::string l1;
  io::ParamsWriter::format(p, &l1);
  CHECK(l1.find("mtc.params/0.1") != std::string::npos);
  CHECK(l1.find("world") == std::string::npos);
  const double R[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, t[3] = {0, 1.5, 0};
  p.world_R = R;
  p.world_t = t;
  p.world_known = true;
  p.contact[io::kLeftToe] = true;
  std::string l2;
  io::ParamsWriter::format(p, &l2);
  Json j;
  REQUIRE(Json::parse(l2, "line", &j).ok());
  CHECK(j.find("schema")->as_string() == "mtc.params/0.2");
  REQUIRE(j.find("world"));
  CHECK((*j.find("world")->find("t"))[1].as_double() == 1.5);
  CHECK(j.find("contact")->find("left_toe")->as_bool());
  CHECK_FALSE(j.find("contact")->find("right_heel")->as_bool());
  p.world_known = false;
  io::ParamsWriter::format(p, &l2);
  CHECK(l2.find("\"world\":null") != std::string::npos);
}

TEST_CASE("ARKit map: the model's named bases drive 20 of the 52 names, weights clamped to [0, 1]") {
  const std::vector<std::string> expr = {"jaw_open", "smile_l", "smile_r", "frown_l", "frown_r", "stretch_l",
                                         "stretch_r", "pucker", "upper_lip_raise", "lower_lip_depress", "brow_up_l",
                                         "brow_up_r", "brow_down_l", "brow_down_r", "eye_close_l", "eye_close_r",
                                         "cheek_puff_l", "cheek_puff_r"};
  capture::ArkitMap m;
  capture::build_arkit_map(expr, &m);
  int driven = 0;
  for (int a = 0; a < capture::kArkitCount; ++a) driven += m.driven(a);
  CHECK(driven == 20);
  std::vector<double> sigma(expr.size(), 0.0);
  sigma[0] = 1.7;    // jaw beyond its full basis: 1
  sigma[14] = -0.4;  // negative: 0
  sigma[15] = 0.3;
  float w[capture::kArkitCount];
  capture::arkit_weights(m, sigma.data(), int(sigma.size()), w);
  auto at = [&](const char* n) {
    for (int a = 0; a < capture::kArkitCount; ++a)
      if (std::string(capture::kArkitNames[a]) == n) return w[a];
    return -1.f;
  };
  CHECK(at("jawOpen") == 1.f);
  CHECK(at("eyeBlinkLeft") == 0.f);
  CHECK(at("eyeBlinkRight") == doctest::Approx(0.3));
  CHECK(at("tongueOut") == 0.f);
  // glTF targets: a Left/Right pair on one basis gets half of it each
  std::vector<std::vector<float>> deltas(expr.size(), std::vector<float>(3, 0.f));
  deltas[8] = {0.f, 2.f, 0.f};  // upper_lip_raise
  std::vector<int> names;
  std::vector<std::vector<float>> td;
  capture::arkit_targets(m, deltas, &names, &td);
  CHECK(names.size() == 19);  // browInnerUp is stream-only
  for (size_t q = 0; q < names.size(); ++q)
    if (std::string(capture::kArkitNames[names[q]]).rfind("mouthUpperUp", 0) == 0) CHECK(td[q][1] == 1.f);
}

TEST_CASE("mtc capture --vmc: npm osc receives every frame with HumanBodyBones, unit quaternions, ARKit weights") {
  const std::string node_osc = mtc_test::repo_path("tools/vmc_check/node_modules/osc/package.json");
  REQUIRE_MESSAGE(mtc_test::file_exists(node_osc), node_osc << " is missing: `make test` installs it (mk/anim.mk)");
  const std::string mp4 = mtc_test::asset_path("franck.mp4");
  REQUIRE(!mp4.empty());
  char tmpl[] = "/tmp/mtc_anim_XXXXXX";
  REQUIRE(mkdtemp(tmpl));
  const std::string dir = tmpl, y4m = dir + "/f.y4m";
  int rc = 0;
  std::string out = run_sh("ffmpeg -loglevel error -nostdin -y -i '" + mp4 +
                               "' -frames:v 5 -f yuv4mpegpipe -pix_fmt yuv420p '" + y4m + "'",
                           &rc);
  REQUIRE_MESSAGE(rc == 0, out);
  const std::string models = mtc_test::model_path("body.mtcmodel");
  const std::string mdir = models.substr(0, models.rfind('/'));
  const std::string bin = mtc_bin();
  for (const char* mode : {"", " --unbundled"}) {
    out = run_sh("timeout 200 node '" + mtc_test::repo_path("tools/vmc_check/check.js") + "' --mtc '" + bin +
                     "' --input '" + y4m + "' --models '" + mdir + "' --timeout 150" + mode + " -- --upper-body --no-hands",
                 &rc);
    CHECK_MESSAGE(rc == 0, out);
    CHECK_MESSAGE(out.find("frames_received=5 ") != std::string::npos, out);
    CHECK_MESSAGE(out.find(" errors=0") != std::string::npos, out);
  }
  run_sh("rm -rf '" + dir + "'");
}

TEST_CASE("Blender recipe (tools/blender/import_mtc.py): BVH and GLB land on the floor, upright, the whole clip at its fps; Rokoko maps every bone") {
  int rc = 0;
  run_sh("command -v blender", &rc);
  REQUIRE_MESSAGE(rc == 0, "blender is missing: `make test` installs it (tools/deps.sh blender)");
  const std::string mp4 = mtc_test::asset_path("franck.mp4");
  REQUIRE(!mp4.empty());
  char tmpl[] = "/tmp/mtc_anim_XXXXXX";
  REQUIRE(mkdtemp(tmpl));
  const std::string dir = tmpl;
  const std::string models = mtc_test::model_path("body.mtcmodel");
  std::string out = run_sh("ffmpeg -loglevel error -nostdin -i '" + mp4 + "' -frames:v 4 -f yuv4mpegpipe -pix_fmt yuv420p - | '" +
                               mtc_bin() + "' capture --max-people 1 - -o '" + dir + "/o' --quiet --upper-body --no-hands --models '" +
                               models.substr(0, models.rfind('/')) + "'",
                           &rc);
  REQUIRE_MESSAGE(rc == 0, out);
  CHECK_MESSAGE(out.find('\r') == std::string::npos, out);  // stderr is not a terminal: no \r progress
  {  // joints.csv of the world-frame output: the contact column, 0/1 on the ankles and toes only
    FILE* c = std::fopen((dir + "/o/joints.csv").c_str(), "rb");
    REQUIRE(c);
    char line[256];
    REQUIRE(std::fgets(line, sizeof line, c));
    CHECK(std::string(line) == "frame,time,joint,name,x,y,z,u,v,contact\n");
    int flagged = 0, rows = 0;
    while (std::fgets(line, sizeof line, c)) {
      const std::string l(line);
      const std::string last = l.substr(l.rfind(',') + 1);
      const int j = std::atoi(l.substr(l.find(',', l.find(',') + 1) + 1).c_str());
      const bool foot = j == model::kAnkleL || j == model::kAnkleR || j == model::kToeL || j == model::kToeR;
      CHECK_MESSAGE((foot ? (last == "0\n" || last == "1\n") : last == "\n"), l);
      flagged += foot;
      ++rows;
    }
    std::fclose(c);
    CHECK(rows == 4 * 62);
    CHECK(flagged == 4 * 4);
  }
  // --texture: the GLB carries a JPEG base-colour texture and still passes the Khronos validator
  out = run_sh("ffmpeg -loglevel error -nostdin -i '" + mp4 + "' -frames:v 2 -f yuv4mpegpipe -pix_fmt yuv420p - | '" +
                   mtc_bin() + "' capture --max-people 1 - -o '" + dir + "/t' --quiet --upper-body --no-hands --texture --models '" +
                   models.substr(0, models.rfind('/')) + "'",
               &rc);
  REQUIRE_MESSAGE(rc == 0, out);
  {
    const std::string v = run_sh("node '" + mtc_test::repo_path("tools/validate_gltf/validate.js") + "' '" + dir + "/t/motion.glb'", &rc);
    CHECK_MESSAGE(v.find("errors=0") != std::string::npos, v);
    FILE* g = std::fopen((dir + "/t/motion.glb").c_str(), "rb");
    REQUIRE(g);
    std::string head(1 << 16, '\0');  // header and JSON chunk (the JSON comes first)
    head.resize(std::fread(&head[0], 1, head.size(), g));
    std::fclose(g);
    CHECK(head.find("\"baseColorTexture\":{\"index\":0}") != std::string::npos);
    CHECK(head.find("\"mimeType\":\"image/jpeg\"") != std::string::npos);
  }
  // the Mixamo names map fully in the Rokoko add-on's detection (tools/retarget_check)
  const std::string rk = run_sh("python3 '" + mtc_test::repo_path("tools/retarget_check/rokoko_check.py") + "' '" + dir +
                                    "/o/motion.bvh' --expect",
                                &rc);
  CHECK_MESSAGE(rc == 0, rk);
  CHECK_MESSAGE(rk.find("RESULT rokoko joints=52 mapped=52 unmapped=0 wrong=0") != std::string::npos, rk);
  out = run_sh("timeout 300 blender -b --factory-startup --python '" + mtc_test::repo_path("tools/blender/import_mtc.py") +
                   "' -- '" + dir + "/o/motion.bvh' '" + dir + "/o/motion.glb' --check",
               &rc);
  for (const char* f : {"motion.bvh", "motion.glb"}) {
    const size_t at = out.find(std::string("MTC file=") + f);
    REQUIRE_MESSAGE(at != std::string::npos, out);
    const std::string line = out.substr(at, out.find('\n', at) - at);
    int fs = 0, fe = 0, keyed = 0, bones = 0;
    double fps = 0, lowest = 0, highest = 0, upright = 0;
    char name[64];
    REQUIRE(std::sscanf(line.c_str(), "MTC file=%63s frame_start=%d frame_end=%d keyed=%d fps=%lf bones=%d lowest=%lf highest=%lf upright=%lf",
                        name, &fs, &fe, &keyed, &fps, &bones, &lowest, &highest, &upright) == 9);
    CHECK_MESSAGE(fs == 1, line);
    CHECK_MESSAGE(fe == 4, line);
    CHECK_MESSAGE(keyed == 4, line);
    CHECK_MESSAGE(fps == doctest::Approx(24).epsilon(0.01), line);  // franck.mp4 is 24 fps
    CHECK_MESSAGE(lowest > -0.02, line);   // nothing below the floor (bone heads; the soles are at 0)
    CHECK_MESSAGE(lowest < 0.15, line);    // and the feet on it
    CHECK_MESSAGE(highest > 1.2, line);    // metres at scale 1: a standing adult's head
    CHECK_MESSAGE(highest < 2.2, line);
    CHECK_MESSAGE(upright > 0.9, line);
  }
  run_sh("rm -rf '" + dir + "'");
}

}  // TEST_SUITE

TEST_SUITE("anim") {
TEST_CASE("foot planting: a standing skeleton with a jittering root keeps its feet still, bones unchanged") {
  // legs straight down (camera axes: +y down), the pelvis 1.03 m up; the heel sole point 8 cm
  // below the ankle is on the floor (space S of capture/foot_contact.h: world height = −S_y)
  io::SkeletonDesc sk;
  for (int j = 0; j < model::kNumJoints; ++j) {
    sk.names.push_back(capture::joint_name(capture::SkeletonNames::kMixamo, j));
    sk.parents.push_back(model::kJointParents[j]);
    float o[3] = {0, -0.1f, 0};  // everything else: 10 cm up from its parent
    if (j == model::kHipL || j == model::kHipR) o[0] = j == model::kHipL ? 0.1f : -0.1f, o[1] = 0.05f;
    if (j == model::kKneeL || j == model::kKneeR || j == model::kAnkleL || j == model::kAnkleR) o[0] = 0, o[1] = 0.45f;
    if (j == model::kToeL || j == model::kToeR) o[0] = 0, o[1] = 0.05f, o[2] = -0.12f;
    if (j == 0) o[1] = 0;
    sk.offsets.insert(sk.offsets.end(), o, o + 3);
  }
  const int F = 30;
  io::MotionFrames m;
  m.frame_count = F;
  m.joint_count = model::kNumJoints;
  m.fps = 30;
  m.kind = io::RotationKind::Matrix;
  std::mt19937 rng(9);
  std::normal_distribution<double> n01(0, 1);
  for (int f = 0; f < F; ++f) {
    for (int j = 0; j < model::kNumJoints; ++j) m.rotations.insert(m.rotations.end(), {1, 0, 0, 0, 1, 0, 0, 0, 1});
    m.root_translation.insert(m.root_translation.end(), {float(0.03 * n01(rng)), -1.03f, float(2 + 0.03 * n01(rng))});
  }
  const double sole_h[4] = {0.08, 0.02, 0.08, 0.02};
  auto ankle_path = [&](const io::MotionFrames& mm, int side) {
    std::vector<std::vector<double>> P;
    for (int f = 0; f < F; ++f) P.push_back(fk(sk.offsets, &mm.rotations[size_t(f) * 62 * 9], &mm.root_translation[3 * size_t(f)]));
    double slide = 0;
    const int a = side ? model::kAnkleR : model::kAnkleL;
    for (int f = 1; f < F; ++f)
      slide += std::hypot(P[size_t(f)][3 * a] - P[size_t(f - 1)][3 * a], P[size_t(f)][3 * a + 2] - P[size_t(f - 1)][3 * a + 2]);
    return std::make_pair(slide / (F - 1), P);
  };
  const auto before = ankle_path(m, 0);
  io::MotionFrames p = m;
  capture::FootPlantReport rep;
  capture::plant_feet(sk, sole_h, capture::FootPlantOptions(), &p, &rep);
  CHECK(rep.stances == 2);  // both feet, the whole clip
  CHECK(rep.planted_frames[0] == F);
  const auto after = ankle_path(p, 0), after_r = ankle_path(p, 1);
  CHECK(before.first > 0.02);
  CHECK(after.first < 0.1 * before.first);
  CHECK(after_r.first < 0.1 * before.first);
  // bone lengths of the legs are those of the skeleton
  for (int f = 0; f < F; ++f)
    for (int j : {model::kKneeL, model::kAnkleL, model::kToeL, model::kKneeR, model::kAnkleR}) {
      const int q = model::kJointParents[j];
      const auto& P = after.second[size_t(f)];
      const double L = std::sqrt(std::pow(P[3 * j] - P[3 * q], 2) + std::pow(P[3 * j + 1] - P[3 * q + 1], 2) +
                                 std::pow(P[3 * j + 2] - P[3 * q + 2], 2));
      const double L0 = std::sqrt(sk.offsets[3 * j] * sk.offsets[3 * j] + sk.offsets[3 * j + 1] * sk.offsets[3 * j + 1] +
                                  sk.offsets[3 * j + 2] * sk.offsets[3 * j + 2]);
      CHECK(L == doctest::Approx(L0).epsilon(1e-4));
    }
}
}  // TEST_SUITE

TEST_SUITE("anim") {
TEST_CASE("the capture loop with the world frame, contacts, ARKit, --texture and --vmc allocates nothing per frame") {
  const std::string mp4 = mtc_test::asset_path("franck.mp4");
  REQUIRE(!mp4.empty());
  char tmpl[] = "/tmp/mtc_anim_XXXXXX";
  REQUIRE(mkdtemp(tmpl));
  const std::string dir = tmpl, y4m = dir + "/f.y4m";
  int rc = 0;
  const int N = 6;
  std::string out = run_sh("ffmpeg -loglevel error -nostdin -y -i '" + mp4 + "' -frames:v " + std::to_string(N) +
                               " -f yuv4mpegpipe -pix_fmt yuv420p '" + y4m + "'",
                           &rc);
  REQUIRE_MESSAGE(rc == 0, out);
  std::unique_ptr<io::FrameSource> src;
  REQUIRE(io::open_frame_source(y4m, {}, &src).ok());
  const std::string models = mtc_test::model_path("body.mtcmodel");
  capture::CaptureOptions co;
  co.models_dir = models.substr(0, models.rfind('/'));
  co.video = true;
  co.morph_targets = 1000;
  co.bound_sigma = true;
  co.upper_body = true;
  ThreadPool pool1(1), pool23(1);
  capture::Capture cap;
  REQUIRE(cap.init(co, src->width(), src->height(), &pool1, &pool23).ok());
  capture::OutputOptions oo;
  oo.dir = dir + "/o";
  oo.fps = src->fps();
  oo.expected_frames = N;
  oo.world = true;
  oo.names = capture::SkeletonNames::kMixamo;
  oo.tpose = true;
  oo.bvh_scale = 1;
  oo.arkit = true;
  oo.plant_feet = true;
  oo.texture = true;
  oo.vmc = "127.0.0.1:9";  // discard port: nobody listens, sends must still not fail
  capture::Outputs outs;
  REQUIRE(outs.open(oo, &cap).ok());
  struct Counter {
    std::unique_ptr<mtc_test::AllocCounter> ac;
    static void on_frame(void* ctx, const capture::FrameResult& r, const capture::RunStats&) {
      if (r.frame == 1) static_cast<Counter*>(ctx)->ac.reset(new mtc_test::AllocCounter);
    }
  } counter;
  capture::RunOptions ro;
  ro.pipelined = true;
  ro.pool1 = &pool1;
  ro.pool23 = &pool23;
  ro.on_frame = &Counter::on_frame;
  ro.ctx = &counter;
  capture::RunStats rs;
  capture::run(src.get(), &cap, &outs, ro, &rs);
  const uint64_t allocs = counter.ac ? counter.ac->count() : ~uint64_t(0);
  REQUIRE_MESSAGE(rs.fail.ok(), rs.fail.message());
  REQUIRE(outs.close().ok());
  CHECK(rs.frames == N);
  CHECK_MESSAGE(allocs == 0, allocs << " heap allocations in frames 2.." << N - 1);
  run_sh("rm -rf '" + dir + "'");
}
}  // TEST_SUITE
