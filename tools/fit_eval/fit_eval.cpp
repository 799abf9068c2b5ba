// tools/fit_eval — seeded synthetic-ground-truth evaluation of stage 2 (`make eval`).
// For each trial: sample Ψ (fit/synth.h: pose from the prior, random shape, camera 2–5 m),
// make measurements with noise, fit from the neutral pose (cold start, staged), score
// root-aligned body MPJPE and wrist-aligned hand MPJPE. Prints one row per condition.
// Usage: fit_eval [--trials N] [--seed S] [--verbose]
#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "fit/synth.h"

using namespace mtc;
using namespace mtc::fit;

namespace {
// A square 1280 px frame, f = 1280 px by DESIGN.md's default: at 2 m it sees 2 m x 2 m, so the
// whole person is usually in view (hands out of view are not scored, see JointErrors).
constexpr int kWidth = 1280, kHeight = 1280;
struct Cond {
  const char* name;
  double noise_px, noise_deg, outliers;
  bool upper;
  bool true_shape;  // start from (and keep) the true φ: isolates the pose error
  bool matched;     // FitWeights::matched_to_noise(1 crop px, 5 deg) instead of the defaults
};
double pct(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[std::min(v.size() - 1, size_t(q * v.size()))];
}
}  // namespace

int main(int argc, char** argv) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // rows appear as they finish
  int trials = 500;
  uint64_t seed = 1;
  bool verbose = false;
  FitOptions base;
  const char* only = nullptr;
  const char* model_file = nullptr;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--trials") && i + 1 < argc) trials = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--seed") && i + 1 < argc) seed = std::strtoull(argv[++i], nullptr, 10);
    else if (!std::strcmp(argv[i], "--verbose")) verbose = true;
    else if (!std::strcmp(argv[i], "--prior-body") && i + 1 < argc) base.weights.prior_body = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--prior-hand") && i + 1 < argc) base.weights.prior_hand = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--w-phi") && i + 1 < argc) base.weights.phi = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--pof-body") && i + 1 < argc) base.weights.pof_body = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--pof-hand") && i + 1 < argc) base.weights.pof_hand = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--w2d") && i + 1 < argc) {
      const double w = std::atof(argv[++i]);
      for (double& x : base.weights.w2d) x = w;
    }
    else if (!std::strcmp(argv[i], "--only") && i + 1 < argc) only = argv[++i];
    else if (!std::strcmp(argv[i], "--model") && i + 1 < argc) model_file = argv[++i];
    else if (!std::strcmp(argv[i], "--max-it") && i + 1 < argc) {
      const int it = std::atoi(argv[++i]);
      for (LmOptions& l : base.lm_stage) l.max_iterations = it;
    }
    else { std::fprintf(stderr, "usage: %s [--trials N] [--seed S] [--verbose]\n", argv[0]); return 2; }
  }
  const Cond conds[] = {
      {"noise 2px/5deg", 2, 5, 0, false, false, false},
      {"noise 2px/5deg, true shape", 2, 5, 0, false, true, false},
      {"zero noise", 0, 0, 0, false, false, false},
      {"zero noise, true shape", 0, 0, 0, false, true, false},
      {"noise + 10% outliers", 2, 5, 0.1, false, false, false},
      {"upper body, noise", 2, 5, 0, true, false, false},
      {"matched w: noise", 2, 5, 0, false, false, true},
      {"matched w: noise, true shape", 2, 5, 0, false, true, true},
  };
  SkeletonSource skeleton;
  model::BodyModel body;
  ModelSource msrc;
  KeypointSource* srcp = &skeleton;
  if (model_file) {
    Status s = model::BodyModel::load_file(model_file, &body);
    if (s.ok()) s = msrc.init(&body);
    if (!s.ok()) { std::fprintf(stderr, "%s\n", s.message().c_str()); return 1; }
    srcp = &msrc;
  }
  KeypointSource& skel = *srcp;
  const PinholeCamera cam = PinholeCamera::default_for(kWidth, kHeight);
  Fitter fitter;
  if (Status s = fitter.init(&skel, cam); !s.ok()) { std::fprintf(stderr, "%s\n", s.message().c_str()); return 1; }
  std::printf("stage 2 synthetic eval: %d seeded trials per row (seed %llu), %s, %dx%d, "
              "f = %.0f px, camera 2-5 m, cold start from neutral\n",
              trials, (unsigned long long)seed,
              model_file ? "body model (model/, CMU held-out body poses)" : "synthetic skeleton (fit/skeleton.h)",
              kWidth, kHeight, cam.fx);
  std::printf("body_mm: root(mid-hip)-aligned MPJPE of 13 body joints (hips, knees, ankles, head, shoulders, elbows, wrists); bodyS: after the best "
              "uniform scale; upper: head/shoulders/elbows/wrists; hand: wrist-aligned, hands in "
              "view; conv: solver stopped on a tolerance and error < 60 mm; basin: error < 60 mm; ms: thread CPU per cold fit; reproj: rms px\n");
  std::printf("%-28s %9s %9s %9s %9s %9s %9s %7s %7s %8s %8s\n", "condition", "body_mm", "body_p90",
              "bodyS_mm", "upper_mm", "hand_mm", "hand_p90", "conv_%", "basin_%", "ms_mean", "reproj");
  const int P = skel.layout().num_params();
  for (const Cond& c : conds) {
    if (only && !std::strstr(c.name, only)) continue;
    SynthOptions so;
    so.noise_px = c.noise_px;
    so.noise_deg = c.noise_deg;
    so.outlier_frac = c.outliers;
    so.upper_body = c.upper;
    std::vector<double> body, hand, bodys, ms, upper;
    int conv = 0, basin = 0;
    double reproj = 0;
    for (int t = 0; t < trials; ++t) {
      Prng rng(seed * 1000003ull + uint64_t(t));
      double truth[kMaxParams], psi[kMaxParams];
      if (model_file) synth_sample_model(msrc, cam, so, rng, truth);
      else synth_sample(skeleton, cam, so, rng, truth);
      FitFrame f;
      synth_measure(skel, cam, truth, so, rng, &f);
      std::fill(psi, psi + P, 0.0);
      FitOptions fo = base;
      // 2 px image noise is ~1 px of the 368 crop at the middle distance (3.5 m, f = 1280 px).
      if (c.matched) fo.weights = FitWeights::matched_to_noise(1.0, 5.0);
      if (c.true_shape) {
        for (int k = 0; k < skel.layout().num_shape; ++k) psi[skel.layout().col_phi(k)] = truth[skel.layout().col_phi(k)];
        fo.estimate_shape = false;
      }
      FitReport rep;
      timespec ta, tb;  // thread CPU time (the machine is shared; wall time mostly measures waiting)
      clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ta);
      if (Status s = fitter.fit_cold(f, fo, psi, &rep); !s.ok()) { std::fprintf(stderr, "%s\n", s.message().c_str()); return 1; }
      clock_gettime(CLOCK_THREAD_CPUTIME_ID, &tb);
      ms.push_back((tb.tv_sec - ta.tv_sec) * 1e3 + (tb.tv_nsec - ta.tv_nsec) * 1e-6);
      const JointErrors e = joint_errors(skel, psi, truth, f);
      body.push_back(e.body_mm);
      bodys.push_back(e.body_scaled_mm);
      upper.push_back(e.upper_mm);
      if (e.hands_scored) hand.push_back(e.hand_mm);
      // Converged: the solver stopped on a tolerance and the pose is not a wrong local minimum
      // (body error below 3x the noise-free bound of the issue, 60 mm).
      const bool ok = rep.converged && (c.upper ? e.upper_mm : e.body_mm) < 60;
      conv += ok;
      basin += (c.upper ? e.upper_mm : e.body_mm) < 60;
      reproj += rep.rms_reproj_px;
      if (verbose)
        std::printf("  trial %d: body %.1f mm (scaled %.1f) hand %.1f mm, %s, it %d/%d/%d, %.1f ms, reproj %.2f px\n",
                    t, e.body_mm, e.body_scaled_mm, e.hand_mm, termination_name(rep.stage[2].termination),
                    rep.stage[0].iterations, rep.stage[1].iterations, rep.stage[2].iterations, ms.back(), rep.rms_reproj_px);
    }
    double mb = 0, mh = 0, mbs = 0, mt = 0, mu = 0;
    for (double u : upper) mu += u;
    for (int t = 0; t < trials; ++t) { mb += body[t]; mbs += bodys[t]; mt += ms[t]; }
    for (double h : hand) mh += h;
    std::printf("%-28s %9.2f %9.2f %9.2f %9.2f %9.2f %9.2f %7.1f %7.1f %8.2f %8.2f\n", c.name, mb / trials,
                pct(body, 0.9), mbs / trials, mu / trials, hand.empty() ? 0.0 : mh / hand.size(), pct(hand, 0.9), 100.0 * conv / trials,
                100.0 * basin / trials,
                mt / trials, reproj / trials);
  }
  return 0;
}
