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
// A square 1280 px frame, f = 1280 px by core/camera.h's default: at 2 m it sees 2 m x 2 m, so the
// whole person is usually in view (hands out of view are not scored, see JointErrors).
constexpr int kWidth = 1280, kHeight = 1280;
struct Cond {
  const char* name;
  double noise_px, noise_deg, outliers;
  bool upper;
  bool true_shape;  // start from (and keep) the true φ: isolates the pose error
  bool matched;     // FitWeights::matched_to_noise(1 crop px, 5 deg) instead of the defaults
  int shape_frames = 0;  // > 0: φ = mean of the cold fits of this many frames of the same person
                         // (frame 0 and others with fresh poses, root, distance and noise), then
                         // frame 0 refitted with φ fixed (SequenceFitter's shape sharing)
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
    else if (!std::strcmp(argv[i], "--w-sigma") && i + 1 < argc) base.weights.sigma = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--w-face") && i + 1 < argc) base.weights.w2d[5] = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--prior-boost") && i + 1 < argc) base.weights.limb_stage_prior_boost = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--adapt") && i + 1 < argc) base.adapt_rounds = std::atoi(argv[++i]);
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
      {"noise, shape from 5 frames", 2, 5, 0, false, false, false, 5},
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
  std::printf("body_da: MPJPE of 13 body joints (hips, knees, ankles, head, shoulders, elbows, wrists) "
              "root(mid-hip)-aligned after the paper's depth alignment (Section 4.3: the fit scaled "
              "along the camera rays so the root depth matches the truth; size is not observable "
              "from one view); body_raw: root-aligned only; bodyS: after the best uniform scale; "
              "upper_da: head/shoulders/elbows/wrists, depth-aligned; hand: wrist-aligned after the same "
              "depth alignment, hands in view (hand_raw: without it); conv: the cold fit reached an objective no higher than (1 + 1e-3) x that of "
              "the same solve started at the ground truth (the minimum nearest the truth); "
              "ms: thread CPU per cold fit; reproj: rms px; sigma: RMS error of the expression "
              "coefficients (truth uniform in [0, 0.5]), faces in view\n");
  std::printf("%-28s %8s %8s %8s %8s %8s %8s %8s %8s %7s %8s %7s %6s\n", "condition", "body_da", "da_p90",
              "body_raw", "bodyS", "upper_da", "hand_mm", "hand_p90", "hand_raw", "conv_%", "ms_mean", "reproj", "sigma");
  const int P = skel.layout().num_params();
  for (const Cond& c : conds) {
    if (only && !std::strstr(c.name, only)) continue;
    SynthOptions so;
    so.noise_px = c.noise_px;
    so.noise_deg = c.noise_deg;
    so.outlier_frac = c.outliers;
    so.upper_body = c.upper;
    std::vector<double> body, hand, bodys, ms, upper, bda, expr, hand_raw;
    int conv = 0;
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
      if (c.shape_frames > 0) {
        const Layout& L = skel.layout();
        double phi_sum[kMaxParams] = {}, tr2[kMaxParams], p2[kMaxParams];
        for (int i = 0; i < c.shape_frames; ++i) {
          FitFrame fi;
          if (i == 0) {
            std::copy(truth, truth + P, tr2);
            fi = f;
          } else {  // same person, another frame: its own stream of draws
            Prng r2(seed * 7919ull + uint64_t(t) * 131ull + uint64_t(i));
            if (model_file) synth_sample_model(msrc, cam, so, r2, tr2);
            else synth_sample(skeleton, cam, so, r2, tr2);
            for (int k = 0; k < L.num_shape; ++k) tr2[L.col_phi(k)] = truth[L.col_phi(k)];
            synth_measure(skel, cam, tr2, so, r2, &fi);
          }
          std::fill(p2, p2 + P, 0.0);
          FitReport r2rep;
          if (Status s = fitter.fit_cold(fi, fo, p2, &r2rep); !s.ok()) { std::fprintf(stderr, "%s\n", s.message().c_str()); return 1; }
          for (int k = 0; k < L.num_shape; ++k) phi_sum[k] += p2[L.col_phi(k)];
        }
        for (int k = 0; k < L.num_shape; ++k) psi[L.col_phi(k)] = phi_sum[k] / c.shape_frames;
        fo.estimate_shape = false;
      }
      FitReport rep;
      timespec ta, tb;  // thread CPU time (the machine is shared; wall time mostly measures waiting)
      clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ta);
      if (Status s = fitter.fit_cold(f, fo, psi, &rep); !s.ok()) { std::fprintf(stderr, "%s\n", s.message().c_str()); return 1; }
      clock_gettime(CLOCK_THREAD_CPUTIME_ID, &tb);
      ms.push_back((tb.tv_sec - ta.tv_sec) * 1e3 + (tb.tv_nsec - ta.tv_nsec) * 1e-6);
      bool ok = false;
      double ref_cost = 0;
      if (Status s = reached_reference(fitter, f, fo, rep, truth, psi, &ok, &ref_cost); !s.ok()) { std::fprintf(stderr, "%s\n", s.message().c_str()); return 1; }
      const JointErrors e = joint_errors(skel, psi, truth, f);
      body.push_back(e.body_mm);
      bodys.push_back(e.body_scaled_mm);
      bda.push_back(e.body_da_mm);
      upper.push_back(e.upper_da_mm);
      if (e.hands_scored) hand.push_back(e.hand_da_mm);
      if (e.hands_scored) hand_raw.push_back(e.hand_mm);
      if (e.face_scored) expr.push_back(e.expr_rmse);
      conv += ok;
      reproj += rep.rms_reproj_px;
      if (verbose)
        std::printf("  trial %d: body_da %.1f raw %.1f (scaled %.1f, depth %.3f) hand %.1f mm, %s, it %d/%d/%d, cost %.4g ref %.4g, %.1f ms, reproj %.2f px\n",
                    t, e.body_da_mm, e.body_mm, e.body_scaled_mm, e.depth_scale, e.hand_mm, termination_name(rep.stage[2].termination),
                    rep.stage[0].iterations, rep.stage[1].iterations, rep.stage[2].iterations, rep.cost, ref_cost, ms.back(), rep.rms_reproj_px);
    }
    auto mean = [](const std::vector<double>& v) {
      double m = 0;
      for (double x : v) m += x;
      return v.empty() ? 0.0 : m / v.size();
    };
    std::printf("%-28s %8.2f %8.2f %8.2f %8.2f %8.2f %8.2f %8.2f %8.2f %7.1f %8.2f %7.2f %6.3f\n", c.name, mean(bda),
                pct(bda, 0.9), mean(body), mean(bodys), mean(upper), mean(hand), pct(hand, 0.9), mean(hand_raw),
                100.0 * conv / trials, mean(ms), reproj / trials, mean(expr));
  }
  return 0;
}
