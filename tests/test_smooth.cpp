// tests/test_smooth.cpp — the fixed-lag motion smoother (capture/smooth.h) on synthetic
// parameter sequences (a constant sequence is unchanged, a linear one too, independent noise
// shrinks by the weights' factor, a restart or a gap is never crossed, quaternion signs are
// aligned), and `mtc capture --smooth L` on franck frames (every frame written, --threads 1 and
// 2 byte-identical, every frame smoothed: the ends on cut windows).
#include <sys/stat.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "capture/capture.h"
#include "capture/smooth.h"
#include "core/prng.h"
#include "core/rotation.h"
#include <doctest/doctest.h>
#include "support.h"

namespace {

using namespace mtc;
using namespace mtc::capture;
using mtc_test::mtc_bin;
using mtc_test::run_sh;
using mtc_test::TmpDir;

std::string models_dir() {
  const std::string p = mtc_test::model_path("body.mtcmodel");
  mtc_test::model_path("blazepose-detector-holistic.mtcnet");
  mtc_test::model_path("blazepose-full.mtcnet");
  return p.substr(0, p.rfind('/'));
}

// One Capture with the body model for the smoother's forward kinematics (nets loaded, no frame run).
Capture& body_capture() {
  static Capture* cap = nullptr;
  if (!cap) {
    cap = new Capture;
    CaptureOptions co;
    co.models_dir = models_dir();
    co.hands = co.face = false;
    co.track = false;
    const Status st = cap->init(co, 320, 240, nullptr);
    REQUIRE_MESSAGE(st.ok(), st.message());
  }
  return *cap;
}

// A person frame with θ of every joint from TH (62 x 3), root T, σ from SG (num_expr of the model).
void make_frame(int index, const double* th, const double t[3], const double* sg, int num_expr, FrameResult* r) {
  *r = FrameResult();
  r->frame = index;
  r->person = true;
  for (int j = 0; j < kJoints; ++j)
    for (int a = 0; a < 3; ++a) r->theta[j][a] = th[3 * j + a];
  for (int a = 0; a < 3; ++a) r->t[a] = t[a];
  r->num_expr = num_expr;
  for (int e = 0; e < num_expr; ++e) r->sigma[e] = sg[e];
}

// Pushes SEQ (one person, id 0) through a smoother of lag L, sigma S; returns the frames popped.
std::vector<FrameResult> run_smoother(Capture& cap, const std::vector<FrameResult>& seq, int L, double S,
                                      bool truncate_ends = false, bool linear_ends = false) {
  MotionSmoother sm;
  SmoothOptions so;
  so.lag = L;
  so.sigma = S;
  so.truncate_ends = truncate_ends;
  so.linear_ends = linear_ends;
  REQUIRE(sm.init(cap, so, 1, false, 320, 240).ok());
  std::unique_ptr<PersonFrame> in(new PersonFrame), out(new PersonFrame);
  in->person_id = 0;
  std::vector<FrameResult> res;
  auto drain = [&] {
    int n = 0, idx = 0;
    const ImageU8* im = nullptr;
    while (sm.pop(out.get(), &n, &idx, &im)) {
      CHECK(n == 1);
      CHECK(idx == int(res.size()));
      res.push_back(out->r);
    }
  };
  for (const FrameResult& r : seq) {
    in->r = r;
    sm.push(r.frame, in.get(), 1, nullptr);
    drain();
    CHECK(sm.pending() <= L);  // delayed by L frames, no more
  }
  sm.finish();
  drain();
  REQUIRE(res.size() == seq.size());
  return res;
}

double rotation_angle_between(const double a[3], const double b[3]) {
  double Ra[9], Rb[9], Rt[9], D[9], w[3];
  rodrigues(a, Ra, nullptr);
  rodrigues(b, Rb, nullptr);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) Rt[3 * i + j] = Ra[3 * j + i];
  mat_mul(Rt, Rb, D);
  log_rotation(D, w);
  return std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
}

}  // namespace

TEST_SUITE("smooth") {

TEST_CASE("smoother: a constant sequence and a constant-rate one come back unchanged, joints by forward kinematics") {
  Capture& cap = body_capture();
  const int E = cap.layout().num_expr;
  Prng rng(7);
  double th[kJoints * 3], sg[model::kMaxExpr] = {};
  for (double& v : th) v = rng.uniform(-0.9, 0.9);
  for (int e = 0; e < E; ++e) sg[e] = rng.uniform(0, 1);
  FramePoser poser;
  REQUIRE(poser.init(cap).ok());
  std::vector<FrameResult> seq(12), lin(12);
  for (int f = 0; f < 12; ++f) {
    const double t[3] = {0.1, -0.2, 3.0};
    make_frame(f, th, t, sg, E, &seq[size_t(f)]);
    poser.pose(&seq[size_t(f)]);
    // constant velocity: t linear in f, one joint turning about a fixed axis at a constant rate
    const double tl[3] = {0.1 + 0.02 * f, -0.2, 3.0 - 0.05 * f};
    double thl[kJoints * 3];
    for (int d = 0; d < 3 * kJoints; ++d) thl[d] = th[d];
    for (int a = 0; a < 3; ++a) thl[3 * 18 + a] = (0.2 + 0.1 * f) * (a == 1 ? 0.6 : 0.8 * (a == 0));
    make_frame(f, thl, tl, sg, E, &lin[size_t(f)]);
  }
  const std::vector<FrameResult> out = run_smoother(cap, seq, 3, 1.5);
  for (int f = 0; f < 12; ++f) {
    const FrameResult& a = seq[size_t(f)];
    const FrameResult& b = out[size_t(f)];
    double dth = 0, dj = 0, dt = 0, ds = 0;
    for (int j = 0; j < kJoints; ++j)
      for (int c = 0; c < 3; ++c) {
        dth = std::fmax(dth, std::fabs(a.theta[j][c] - b.theta[j][c]));
        dj = std::fmax(dj, std::fabs(a.joints3d[j][c] - b.joints3d[j][c]));
      }
    for (int c = 0; c < 3; ++c) dt = std::fmax(dt, std::fabs(a.t[c] - b.t[c]));
    for (int e = 0; e < E; ++e) ds = std::fmax(ds, std::fabs(a.sigma[e] - b.sigma[e]));
    CHECK(dth < 1e-12);
    CHECK(dj < 1e-12);
    CHECK(dt < 1e-12);
    CHECK(ds < 1e-12);
  }
  const std::vector<FrameResult> lo = run_smoother(cap, lin, 3, 1.5);
  for (int f = 0; f < 12; ++f) {
    for (int c = 0; c < 3; ++c) CHECK(lo[size_t(f)].t[c] == doctest::Approx(lin[size_t(f)].t[c]).epsilon(1e-12));
    CHECK(rotation_angle_between(lo[size_t(f)].theta[18], lin[size_t(f)].theta[18]) < 1e-9);
  }
  // cut windows (truncate_ends): inside exact; at the ends the one-sided mean pulls the root and
  // the turning joint towards the inside; with linear_ends both stay on their constant-rate path
  const std::vector<FrameResult> lt = run_smoother(cap, lin, 3, 1.5, true);
  const std::vector<FrameResult> ll = run_smoother(cap, lin, 3, 1.5, true, true);
  for (int f = 0; f < 12; ++f) {
    const double e = rotation_angle_between(lt[size_t(f)].theta[18], lin[size_t(f)].theta[18]);
    const double dz = std::fabs(lt[size_t(f)].t[2] - lin[size_t(f)].t[2]);
    if (f >= 3 && f < 9) CHECK(e < 1e-9);
    if (f >= 3 && f < 9) CHECK(dz < 1e-12);
    if (f == 0 || f == 11) CHECK(e > 0.01);  // 0.1 rad per frame, about 0.09 rad behind
    if (f == 0 || f == 11) CHECK(dz > 0.02);  // 0.05 m per frame, about 0.043 m behind
    for (int c = 0; c < 3; ++c)
      CHECK_MESSAGE(std::fabs(ll[size_t(f)].t[c] - lin[size_t(f)].t[c]) < 1e-12, "frame " << f);
    // the line through the quaternions is chordal, the turn's path a great circle: within 1e-4 rad
    CHECK(rotation_angle_between(ll[size_t(f)].theta[18], lin[size_t(f)].theta[18]) < 2e-4);
  }
}

TEST_CASE("smoother: independent noise on t and on a joint angle shrinks by the weights' variance factor") {
  Capture& cap = body_capture();
  const int N = 3000, L = 3;
  const double S = 1.5, noise = 0.01;
  Prng rng(11);
  std::vector<FrameResult> seq(N);
  std::vector<double> truth_t(N), truth_a(N);
  double th[kJoints * 3] = {};
  for (int f = 0; f < N; ++f) {
    truth_t[size_t(f)] = 2 + 0.001 * f;              // root depth, metres, constant velocity
    truth_a[size_t(f)] = 0.5 + 0.3 * std::sin(0.002 * f);  // elbow angle, slow
    for (double& v : th) v = 0;
    th[3 * 18 + 2] = truth_a[size_t(f)] + noise * rng.normal();
    const double t[3] = {0, 0, truth_t[size_t(f)] + noise * rng.normal()};
    make_frame(f, th, t, nullptr, 0, &seq[size_t(f)]);
  }
  const std::vector<FrameResult> out = run_smoother(cap, seq, L, S);
  double v_in_t = 0, v_out_t = 0, v_in_a = 0, v_out_a = 0;
  int n = 0;
  for (int f = L; f < N - L; ++f, ++n) {
    v_in_t += std::pow(seq[size_t(f)].t[2] - truth_t[size_t(f)], 2);
    v_out_t += std::pow(out[size_t(f)].t[2] - truth_t[size_t(f)], 2);
    v_in_a += std::pow(seq[size_t(f)].theta[18][2] - truth_a[size_t(f)], 2);
    v_out_a += std::pow(out[size_t(f)].theta[18][2] - truth_a[size_t(f)], 2);
  }
  // Σw² / (Σw)² of w_k = exp(-k² / 4.5), k = -3..3: 2.6568 / 3.6942² = 0.1947
  const double expected = smooth_noise_factor(L, S);
  // (relative bounds: doctest's Approx adds its scale 1 to small values)
  CHECK(std::fabs(expected / 0.1947 - 1) < 0.002);
  INFO("variance ratios t " << v_out_t / v_in_t << ", angle " << v_out_a / v_in_a << ", expected " << expected);
  CHECK(std::fabs(v_out_t / v_in_t / expected - 1) < 0.08);  // 2994 frames: about 3 % sampling error (1 sd)
  CHECK(std::fabs(v_out_a / v_in_a / expected - 1) < 0.08);
  // the two ends of the segment are written as fitted (the window shrinks to one frame)
  CHECK(out[0].t[2] == seq[0].t[2]);
  CHECK(out[size_t(N - 1)].t[2] == seq[size_t(N - 1)].t[2]);
  (void)n;
  // SmoothOptions::truncate_ends: the inside as before, the first frame from frames 0..L (its
  // noise shrinks too: the first frames of 300 segments of 10 frames); with linear_ends less
  double v_in0 = 0, v_out0 = 0, v_in0a = 0, v_out0a = 0;
  for (int s = 0; s < N / 10; ++s) {
    std::vector<FrameResult> seg(seq.begin() + 10 * s, seq.begin() + 10 * s + 10);
    for (int i = 0; i < 10; ++i) seg[size_t(i)].frame = i;
    const std::vector<FrameResult> o = run_smoother(cap, seg, L, S, true);
    const std::vector<FrameResult> ol = run_smoother(cap, seg, L, S, true, true);
    const int f = 10 * s;
    v_in0 += std::pow(seg[0].t[2] - truth_t[size_t(f)], 2);
    v_out0 += std::pow(ol[0].t[2] - truth_t[size_t(f)], 2);
    v_in0a += std::pow(seg[0].theta[18][2] - truth_a[size_t(f)], 2);
    v_out0a += std::pow(o[0].theta[18][2] - truth_a[size_t(f)], 2);
    CHECK(o[5].t[2] == doctest::Approx(out[size_t(f + 5)].t[2]).epsilon(1e-12));  // frame 5 of 10: the whole window either way
    CHECK(o[5].theta[18][2] == out[size_t(f + 5)].theta[18][2]);
  }
  // one-sided w_0..w_3 = 1, 0.8007, 0.4111, 0.1353: the mean's Σw² / (Σw)² = 1.8285 / 2.3472² =
  // 0.332; the line's weights at frame 0, w_k (S2 - k S1) / (S0 S2 - S1²) with S0 2.3472, S1
  // 2.0290, S2 3.6632: 0.8174, 0.2920, -0.0362, -0.0732, Σl² = 0.760 (300 segment starts: about
  // 8 % sampling error), against 1 with symmetric shrinking
  double l[4], sl2 = 0, sl = 0;
  smooth_weights(0, L, S, true, l);
  for (double v : l) sl2 += v * v, sl += v;
  CHECK(sl == doctest::Approx(1).epsilon(1e-12));
  CHECK(l[0] == doctest::Approx(0.8174).epsilon(1e-3));
  CHECK(l[3] == doctest::Approx(-0.0732).epsilon(2e-3));
  CHECK(std::fabs(sl2 / 0.760 - 1) < 0.002);
  INFO("first-frame variance ratios t (line) " << v_out0 / v_in0 << ", angle (mean) " << v_out0a / v_in0a);
  CHECK(std::fabs(v_out0 / v_in0 / sl2 - 1) < 0.2);
  CHECK(std::fabs(v_out0a / v_in0a / 0.332 - 1) < 0.2);
}

TEST_CASE("smoother: a window never crosses a cold fit, a gap or another person") {
  Capture& cap = body_capture();
  const double th[kJoints * 3] = {};
  const double ta[3] = {0, 0, 2}, tb[3] = {1, 0, 2};
  // one person: frames 0-9 at A, 10-19 at B starting cold, frame 15 without the person
  std::vector<FrameResult> seq(20);
  for (int f = 0; f < 20; ++f) {
    make_frame(f, th, f < 10 ? ta : tb, nullptr, 0, &seq[size_t(f)]);
    seq[size_t(f)].cold = f == 0 || f == 10 || f == 16;
  }
  seq[15].person = false;
  const std::vector<FrameResult> out = run_smoother(cap, seq, 4, 2);
  for (int f = 0; f < 20; ++f) {
    CHECK(out[size_t(f)].person == seq[size_t(f)].person);
    for (int c = 0; c < 3; ++c) CHECK_MESSAGE(out[size_t(f)].t[c] == seq[size_t(f)].t[c], "frame " << f);
  }
  // several people: id 3 moves at a constant rate except one jump when slot 0 follows id 5
  MotionSmoother sm;
  SmoothOptions so;
  so.lag = 2;
  so.truncate_ends = false;  // shrunk windows: the constant rate passes exactly at the ends too
  REQUIRE(sm.init(cap, so, kMaxPeopleSlots, false, 320, 240).ok());
  std::unique_ptr<PersonFrame[]> in(new PersonFrame[kMaxPeopleSlots]), out2(new PersonFrame[kMaxPeopleSlots]);
  int popped = 0;
  for (int f = 0; f < 10; ++f) {
    const double t1[3] = {0.1 * f, 0, 3};
    const double t2[3] = {f < 5 ? 5.0 : -5.0, 0, 4};
    make_frame(f, th, t1, nullptr, 0, &in[0].r);
    in[0].person_id = 3;
    make_frame(f, th, t2, nullptr, 0, &in[1].r);
    in[1].person_id = f < 5 ? 4 : 5;  // another person from frame 5 on (capture/people.h restarts the slot)
    in[1].r.cold = f == 5;
    sm.push(f, in.get(), 2, nullptr);
    if (f == 9) sm.finish();
    int n = 0, idx = 0;
    const ImageU8* im = nullptr;
    while (sm.pop(out2.get(), &n, &idx, &im)) {
      REQUIRE(n == 2);
      CHECK(idx == popped);
      CHECK(out2[0].person_id == 3);
      CHECK(out2[0].r.t[0] == doctest::Approx(0.1 * idx).epsilon(1e-12));
      CHECK(std::fabs(out2[1].r.t[0] - (idx < 5 ? 5.0 : -5.0)) < 1e-12);  // never averaged across the jump
      ++popped;
    }
  }
  CHECK(popped == 10);
}

TEST_CASE("smoother: quaternion signs are aligned (rotations near pi about +n and -n average to pi about n)") {
  // theta = (pi - e) n and -(pi - e) n are rotations 2e apart whose quaternions are nearly
  // opposite: a mean without the hemisphere alignment would collapse to the identity
  const double e = 0.02, n[3] = {0, 0.6, 0.8};
  std::vector<FrameResult> win(5);
  for (int k = 0; k < 5; ++k) {
    const double s = (k % 2 ? -1 : 1) * (M_PI - e);
    for (int a = 0; a < 3; ++a) win[size_t(k)].theta[5][a] = s * n[a];
    win[size_t(k)].person = true;
  }
  const FrameResult* w[5] = {&win[0], &win[1], &win[2], &win[3], &win[4]};
  FrameResult out;
  smooth_window(w, 2, 1.0, &out);
  const double pi_n[3] = {M_PI * n[0], M_PI * n[1], M_PI * n[2]};
  CHECK(rotation_angle_between(out.theta[5], pi_n) < e);
  // the other joints (identity everywhere) stay the identity
  for (int a = 0; a < 3; ++a) CHECK(out.theta[0][a] == 0);
}

TEST_CASE("mtc capture --smooth: every frame written, threads 1 and 2 identical, segment ends smoothed on cut windows, L = 3 by default in video, causal with --vmc") {
  const int N = 6;
  const std::string mp4 = mtc_test::asset_path("franck.mp4");
  REQUIRE(!mp4.empty());
  TmpDir d;
  const std::string y4m = d / "franck.y4m";
  int rc = 0;
  std::string msg = run_sh("ffmpeg -loglevel error -nostdin -y -i '" + mp4 + "' -frames:v " + std::to_string(N) +
                               " -f yuv4mpegpipe -pix_fmt yuv420p '" + y4m + "'",
                           &rc);
  REQUIRE_MESSAGE(rc == 0, "ffmpeg failed (tools/deps.sh installs it): " << msg);
  auto slurp = [](const std::string& p) {
    std::ifstream f(p, std::ios::binary);
    std::stringstream ss;
    ss << f.rdbuf();
    return ss.str();
  };
  auto lines = [&](const std::string& p) {
    std::vector<std::string> v;
    std::istringstream in(slurp(p));
    for (std::string l; std::getline(in, l);) v.push_back(l);
    return v;
  };
  const char* runs[8][2] = {{"off", "--max-people 1 --threads 2 --overlay --smooth 0"},
                            {"t1", "--max-people 1 --threads 1 --smooth 2 --overlay"},
                            {"t2", "--max-people 1 --threads 2 --smooth 2 --overlay"},
                            {"people_off", "--threads 2 --smooth 0"},
                            {"people", "--threads 2 --smooth 2"},
                            {"default", "--max-people 1 --threads 2"},
                            {"l3", "--max-people 1 --threads 2 --smooth 3"},
                            {"vmc", "--max-people 1 --threads 2 --vmc 127.0.0.1:39598"}};
  for (auto& r : runs) {
    msg = run_sh(mtc_bin() + " capture '" + y4m + "' -o '" + d / r[0] + "' --upper-body --quiet --frame camera " + r[1] +
                     " --models '" + models_dir() + "'",
                 &rc);
    REQUIRE_MESSAGE(rc == 0, r[0] << ": " << msg);
  }
  for (const char* r : {"off", "t1", "t2"}) CHECK_MESSAGE(lines(d / (std::string(r) + "/params.jsonl")).size() == size_t(N), r);
  // video is smoothed by default (kDefaultSmoothLag); a VMC stream stays causal unless --smooth is given
  CHECK(slurp(d / "default/joints.csv") == slurp(d / "l3/joints.csv"));
  CHECK(slurp(d / "default/joints.csv") != slurp(d / "off/joints.csv"));
  CHECK(slurp(d / "vmc/joints.csv") == slurp(d / "off/joints.csv"));
  for (const char* f : {"params.jsonl", "joints.csv", "motion.bvh", "motion.glb", "overlay.avi"})
    CHECK_MESSAGE(slurp(d / (std::string("t1/") + f)) == slurp(d / (std::string("t2/") + f)), f);
  // the overlays draw each frame's own image under its smoothed fit: every frame differs from
  // the causal run's, the first and the last too (their windows are cut, not shrunk to one frame)
  auto png = [&](const char* run, int f) {
    char n[64];
    std::snprintf(n, sizeof n, "/overlay/frame_%06d.png", f);
    return slurp(d / (std::string(run) + n));
  };
  for (int f = 0; f < N; ++f) CHECK_MESSAGE(!png("t2", f).empty(), "overlay frame " << f);
  CHECK(png("off", 0) != png("t2", 0));
  CHECK(png("off", N - 1) != png("t2", N - 1));
  CHECK(png("off", 2) != png("t2", 2));
  // joints.csv rows, frame by frame: every frame smoothed
  const std::vector<std::string> a = lines(d / "off/joints.csv"), b = lines(d / "t2/joints.csv");
  REQUIRE(a.size() == b.size());
  REQUIRE(a.size() == size_t(1 + 62 * N));  // franck in every frame
  auto frame_rows = [](const std::vector<std::string>& v, int f) {
    std::string s;
    for (int j = 0; j < 62; ++j) s += v[size_t(1 + 62 * f + j)] + "\n";
    return s;
  };
  for (int f = 0; f < N; ++f) CHECK_MESSAGE(frame_rows(a, f) != frame_rows(b, f), "frame " << f);
  // the several-people path (one params.jsonl line per person and frame, one per frame) writes
  // every line it writes without smoothing, smoothed
  const std::vector<std::string> po = lines(d / "people_off/params.jsonl"), ps = lines(d / "people/params.jsonl");
  CHECK(po.size() == ps.size());
  CHECK(po.size() >= size_t(N));
  const std::vector<std::string> pa = lines(d / "people_off/joints.csv"), pb = lines(d / "people/joints.csv");
  REQUIRE(pa.size() == a.size());
  REQUIRE(pb.size() == a.size());
  CHECK(frame_rows(pa, 0) != frame_rows(pb, 0));
  CHECK(frame_rows(pa, 2) != frame_rows(pb, 2));
}

}  // TEST_SUITE
