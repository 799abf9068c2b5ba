// tools/ceres_compare — solves the same least-squares problems with mtc's LmSolver and with
// Ceres 2.1 (Debian libceres-dev) and prints a table: problem, our ms, Ceres ms, ratio, our
// final cost, Ceres final cost. A tools-only program: Ceres is never linked into `mtc`.
//
// Both solvers see the very same residual/Jacobian code (an mtc::fit::LmProblem wrapped as one
// ceres::CostFunction with a single parameter block), the same start and the same
// tolerances, LM with a dense Cholesky-type linear solver, one thread. Times are the median of
// repeated solves from the start (wall clock, this machine is shared: noisy).
//
// Usage: ceres_compare [--reps N] [--fit-trials N]   (run by `make bench`, mk/fit.mk)
#include <ceres/ceres.h>
#include <glog/logging.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "fit/lm.h"
#include "fit/nist_problems.h"
#include "fit/synth.h"

using namespace mtc::fit;

namespace {

using NistLm = nist::LmAdapter;

// An LmProblem seen by Ceres: one parameter block of n, m residuals, same row-major Jacobian.
class Adapter : public ceres::CostFunction {
 public:
  explicit Adapter(LmProblem* p) : p_(p) {
    set_num_residuals(p->num_residuals());
    mutable_parameter_block_sizes()->push_back(p->num_parameters());
  }
  bool Evaluate(double const* const* x, double* r, double** J) const override {
    return p_->evaluate(x[0], r, J ? J[0] : nullptr);
  }

 private:
  LmProblem* p_;
};

// Thread CPU time: the machine is shared by many jobs, so wall time mostly measures waiting;
// CPU time of this (single) thread is what the 1-thread budget is about.
double now_ms() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

struct Row {
  std::string name;
  double ours_ms, ceres_ms, ours_cost, ceres_cost;
  int ours_it, ceres_it;
};

Row compare(const std::string& name, LmProblem& prob, const std::vector<double>& x0,
            const LmOptions& o, int reps) {
  Row row{name, 0, 0, 0, 0, 0, 0};
  const int n = prob.num_parameters();
  LmSolver s;
  if (!s.init(prob.num_residuals(), n).ok()) std::exit(1);
  std::vector<double> t1, t2, x(n);
  for (int k = 0; k < reps; ++k) {
    x = x0;
    LmSummary sum;
    const double a = now_ms();
    s.solve(prob, o, x.data(), &sum);
    t1.push_back(now_ms() - a);
    row.ours_cost = sum.final_cost;
    row.ours_it = sum.iterations;
  }
  for (int k = 0; k < reps; ++k) {
    x = x0;
    ceres::Problem::Options po;
    po.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    Adapter cost(&prob);
    ceres::Solver::Options co;
    co.minimizer_type = ceres::TRUST_REGION;
    co.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
    co.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
    co.max_num_iterations = o.max_iterations;
    co.function_tolerance = o.function_tolerance;
    co.gradient_tolerance = o.gradient_tolerance;
    co.parameter_tolerance = o.parameter_tolerance;
    co.num_threads = 1;
    co.logging_type = ceres::SILENT;
    co.minimizer_progress_to_stdout = false;
    const double a = now_ms();
    ceres::Problem cp(po);
    cp.AddResidualBlock(&cost, nullptr, x.data());
    ceres::Solver::Summary cs;
    ceres::Solve(co, &cp, &cs);
    t2.push_back(now_ms() - a);
    row.ceres_cost = cs.final_cost;
    row.ceres_it = int(cs.iterations.size()) - 1;
  }
  row.ours_ms = median(t1);
  row.ceres_ms = median(t2);
  return row;
}

void print(const Row& r) {
  const double rel = std::abs(r.ours_cost - r.ceres_cost) / std::max(1e-300, std::abs(r.ceres_cost));
  std::printf("%-26s %9.3f %9.3f %7.2f %15.8g %15.8g %8.1e %5d %5d\n", r.name.c_str(), r.ours_ms,
              r.ceres_ms, r.ceres_ms > 0 ? r.ours_ms / r.ceres_ms : 0.0, r.ours_cost, r.ceres_cost,
              rel, r.ours_it, r.ceres_it);
}

}  // namespace

int main(int argc, char** argv) {
  google::InitGoogleLogging(argv[0]);
  FLAGS_minloglevel = 3;  // Ceres logs every non-finite trial step; the table says enough
  int reps = 21, fit_trials = 5;
  const char* model_file = nullptr;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--reps") && i + 1 < argc) reps = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--fit-trials") && i + 1 < argc) fit_trials = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--model") && i + 1 < argc) model_file = argv[++i];
    else { std::fprintf(stderr, "usage: %s [--reps N] [--fit-trials N] [--model body.mtcmodel]\n", argv[0]); return 2; }
  }
  std::printf("LM: mtc::fit::LmSolver vs Ceres %s (LEVENBERG_MARQUARDT, DENSE_NORMAL_CHOLESKY, 1 "
              "thread); median of %d solves; times are thread CPU ms (shared machine)\n",
              CERES_VERSION_STRING, reps);
  std::printf("%-26s %9s %9s %7s %15s %15s %8s %5s %5s\n", "problem", "ours_ms", "ceres_ms",
              "ratio", "our_cost", "ceres_cost", "rel_diff", "it", "c_it");
  int count = 0;
  const nist::Problem* all = nist::problems(&count);
  LmOptions o;
  o.max_iterations = 1000;
  o.function_tolerance = 1e-15;
  o.parameter_tolerance = 1e-15;
  o.gradient_tolerance = 1e-30;
  for (int k = 0; k < count; ++k)
    for (int st = 1; st <= 2; ++st) {
      NistLm prob(all[k]);
      std::vector<double> x0(all[k].start1, all[k].start1 + all[k].n_params);
      if (st == 2) x0.assign(all[k].start2, all[k].start2 + all[k].n_params);
      print(compare(std::string("NIST ") + all[k].name + " s" + std::to_string(st), prob, x0, o,
                    reps));
    }

  // Stage 2 fitting problems (synthetic skeleton, fit/synth.h, noise 2 px / 5 deg): the full
  // objective (Eq. 3.11) from the point the limbs stage reaches, i.e. the last and largest solve
  // of a cold fit; and a warm-start solve (the next frame, small motion, from the fit of this
  // one). Same LmOptions for both solvers.
  const mtc::PinholeCamera cam = mtc::PinholeCamera::default_for(1280, 1280);
  SkeletonSource skeleton;
  mtc::model::BodyModel body;
  ModelSource msrc;
  if (model_file) {
    mtc::Status st = mtc::model::BodyModel::load_file(model_file, &body);
    if (st.ok()) st = msrc.init(&body);
    if (!st.ok()) { std::fprintf(stderr, "%s\n", st.message().c_str()); return 1; }
  }
  for (int which = model_file ? 0 : 1; which < 2; ++which) {
  KeypointSource& skel = which == 0 ? static_cast<KeypointSource&>(msrc) : skeleton;
  const char* tag = which == 0 ? "body " : "skel ";
  auto sample = [&](mtc::Prng& rng, const SynthOptions& so, double* psi) {
    if (which == 0) synth_sample_model(msrc, cam, so, rng, psi);
    else synth_sample(skeleton, cam, so, rng, psi);
  };
  Fitter fitter;
  if (!fitter.init(&skel, cam).ok()) return 1;
  const int P = skel.layout().num_params();
  double cold_ours = 0, cold_n = 0;
  std::vector<double> warm_ms;
  for (int t = 0; t < fit_trials; ++t) {
    mtc::Prng rng(1000003ull + uint64_t(t));
    std::vector<double> truth(P), psi(P, 0.0), x(kMaxParams);
    SynthOptions so;
    sample(rng, so, truth.data());
    FitFrame f;
    synth_measure(skel, cam, truth.data(), so, rng, &f);
    FitOptions fo;
    // Our whole cold fit (closed-form init + 3 stages), timed on its own.
    std::vector<double> tc;
    for (int k = 0; k < reps; ++k) {
      std::fill(psi.begin(), psi.end(), 0.0);
      FitReport rep;
      const double a = now_ms();
      fitter.fit_cold(f, fo, psi.data(), &rep);
      tc.push_back(now_ms() - a);
    }
    cold_ours += median(tc);
    cold_n += 1;
    // The full-stage problem from the limbs-stage result.
    std::fill(psi.begin(), psi.end(), 0.0);
    FitOptions fo2 = fo;
    fo2.lm_stage[2].max_iterations = 0;  // run init + stages 0, 1 only (stage 2 stops at once)
    FitReport rep;
    fitter.fit_cold(f, fo2, psi.data(), &rep);
    fitter.init_hands(f, psi.data());
    std::vector<double> psi_start = psi;
    LmProblem* pr = fitter.prepare_stage(2, f, fo, psi.data(), x.data());
    std::vector<double> x0(x.begin(), x.begin() + pr->num_parameters());
    print(compare(std::string(tag) + "full stage t" + std::to_string(t), *pr, x0, fo.lm_stage[2], reps));
    // Warm: solve the full stage to convergence, move the truth a little, re-measure.
    {
      std::vector<double> xs = x0;
      LmSolver s;
      s.init(pr->num_residuals(), pr->num_parameters());
      LmSummary sum;
      LmOptions lo = fo.lm_stage[2];
      lo.max_iterations = 200;
      s.solve(*pr, lo, xs.data(), &sum);
      (void)psi_start;
      std::vector<double> prev(P, 0.0);
      // scatter xs into prev via the problem's own evaluation point
      prev = psi;
      LmProblem* p2 = fitter.prepare_stage(2, f, fo, prev.data(), x.data());
      for (int a = 0; a < p2->num_parameters(); ++a) x[a] = xs[a];
      // (the columns of stage 2 are the same set for both frames)
      std::vector<double> truth2 = truth;
      for (int d = 3; d < 3 * skel.layout().num_joints; ++d) truth2[d] += 0.02 * rng.normal();
      truth2[skel.layout().col_t()] += 0.01;
      FitFrame f2;
      synth_measure(skel, cam, truth2.data(), so, rng, &f2);
      std::vector<double> prev_full = prev;
      LmProblem* p3 = fitter.prepare_stage(2, f2, fo, prev_full.data(), x.data());
      for (int a = 0; a < p3->num_parameters(); ++a) x[a] = xs[a];
      std::vector<double> xw(x.begin(), x.begin() + p3->num_parameters());
      print(compare(std::string(tag) + "warm t" + std::to_string(t), *p3, xw, fo.lm_warm, reps));
    }
  }
  if (cold_n > 0)
    std::printf("%s: our whole cold fit (closed-form init + torso, limbs, full stages): %.3f ms mean "
                "of per-trial medians over %d trials\n", tag, cold_ours / cold_n, int(cold_n));

  // Sequences: SequenceFitter over 30 frames of a smoothly moving synthetic person (θ drifts by
  // N(0, 0.02 rad) per frame, t by 1 cm): frame 0 cold, then warm; φ estimated over 5 frames.
  {
    SequenceFitter seq;
    if (!seq.init(&skel, cam, 5).ok()) return 1;
    std::vector<double> cold_t, warm_t, warm_fixed_t;
    for (int s = 0; s < fit_trials; ++s) {
      mtc::Prng rng(777 + uint64_t(s));
      std::vector<double> truth(P), psi(P);
      SynthOptions so;
      sample(rng, so, truth.data());
      seq.reset();
      for (int fr = 0; fr < 30; ++fr) {
        FitFrame f;
        synth_measure(skel, cam, truth.data(), so, rng, &f);
        FitReport rep;
        const double a = now_ms();
        seq.fit(f, FitOptions(), psi.data(), &rep);
        const double dt = now_ms() - a;
        (fr == 0 ? cold_t : (fr < 5 ? warm_t : warm_fixed_t)).push_back(dt);
        for (int d = 3; d < 3 * skel.layout().num_joints; ++d) truth[d] += 0.02 * rng.normal();
        truth[skel.layout().col_t()] += 0.01;
      }
    }
    auto mean = [](const std::vector<double>& v) {
      double s = 0;
      for (double x : v) s += x;
      return v.empty() ? 0.0 : s / v.size();
    };
    std::printf("%s: sequence (%d x 30 frames): cold frame %.3f ms, warm frames 1-4 (shape free) %.3f ms, "
                "warm frames 5-29 (shape fixed) %.3f ms mean, median %.3f ms\n",
                tag, fit_trials, mean(cold_t), mean(warm_t), mean(warm_fixed_t), median(warm_fixed_t));
  }
  }
  return 0;
}
