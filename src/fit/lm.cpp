// fit/lm.cpp — see lm.h for the method, the stop criteria and the memory plan.
//
// EIGEN_RUNTIME_NO_MALLOC is defined here and in tests/test_fit.cpp so that the test's
// Eigen::internal::set_is_malloc_allowed(false) also guards the Eigen expressions below.
#define EIGEN_RUNTIME_NO_MALLOC
#include "fit/lm.h"

#include "core/thread_pool.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>

namespace mtc {
namespace fit {

namespace {
typedef double V2 __attribute__((vector_size(16)));  // two doubles (SSE2 on x86-64)
inline V2 ld2(const double* p) {
  V2 v;
  std::memcpy(&v, p, sizeof(v));
  return v;
}
using Vec = Eigen::Map<Eigen::VectorXd>;
using CVec = Eigen::Map<const Eigen::VectorXd>;
bool finite_all(const double* v, int64_t k) {
  for (int64_t i = 0; i < k; ++i)
    if (!std::isfinite(v[i])) return false;
  return true;
}
}  // namespace

const char* termination_name(LmTermination t) {
  switch (t) {
    case LmTermination::kGradientTolerance: return "gradient_tolerance";
    case LmTermination::kParameterTolerance: return "parameter_tolerance";
    case LmTermination::kFunctionTolerance: return "function_tolerance";
    case LmTermination::kMaxIterations: return "max_iterations";
    case LmTermination::kDampingLimit: return "damping_limit";
    case LmTermination::kInvalidStart: return "invalid_start";
    case LmTermination::kNumericalFailure: return "numerical_failure";
  }
  return "?";
}

LmSolver::~LmSolver() { release(); }

void LmSolver::release() {
  std::free(mem_);
  std::free(nz_);
  mem_ = nullptr;
  nz_ = nullptr;
  max_m_ = max_n_ = 0;
}

Status LmSolver::init(int max_residuals, int max_parameters, bool dense_jacobian) {
  if (max_residuals < 1 || max_parameters < 1 || max_residuals > (1 << 20) ||
      max_parameters > 4096)
    return Status::Errorf("LmSolver::init: sizes %d x %d outside [1, 2^20] x [1, 4096]",
                          max_residuals, max_parameters);
  release();
  const int64_t m = max_residuals, n = max_parameters;
  const int64_t jac = dense_jacobian ? m * n : 0;  // doubles per Jacobian buffer (J, J_try)
  const int64_t total = 2 * m + 2 * jac + 3 * n * n + 7 * n;
  mem_ = static_cast<double*>(std::malloc(sizeof(double) * size_t(total)));
  nz_ = static_cast<int*>(std::malloc(sizeof(int) * size_t(n)));
  if (!mem_ || !nz_) {
    release();
    return Status::Errorf("LmSolver::init: cannot allocate %lld doubles", (long long)total);
  }
  std::memset(mem_, 0, sizeof(double) * size_t(total));
  double* p = mem_;
  r_ = p; p += m;
  r_try_ = p; p += m;
  J_ = jac ? p : nullptr; p += jac;
  J_try_ = jac ? p : nullptr; p += jac;
  A_ = p; p += n * n;
  M_ = p; p += n * n;
  g_ = p; p += n;
  gs_ = p; p += n;
  d_ = p; p += n;
  h_ = p; p += n;
  x_try_ = p; p += n;
  A_try_ = p; p += n * n;
  g_try_ = p; p += n;
  max_m_ = max_residuals;
  max_n_ = max_parameters;
  dense_jacobian_ = dense_jacobian;
  return Status::Ok();
}

void LmSolver::normal_equations(const double* J, const double* r, int m, int n) {
  std::memset(A_, 0, sizeof(double) * size_t(n) * size_t(n));
  std::memset(g_, 0, sizeof(double) * size_t(n));
  accumulate_rows(J, r, 0, m, n, A_, g_, nz_, h_);  // scratch: h_ is free here
}

void LmSolver::accumulate_rows(const double* J, const double* r, int i0, int i1, int n, double* A, double* g,
                               int* nz, double* val) {
  for (int i = i0; i < i1; ++i) {
    const double* row = J + int64_t(i) * n;
    int k = 0;
    for (int j = 0; j < n; ++j)
      if (row[j] != 0.0) {
        nz[k] = j;
        val[k++] = row[j];
      }
    accumulate_sparse_row(nz, val, k, r[i], n, A, g);
  }
}

namespace {

// NR rows (2 or 3) sharing the nonzero columns NZ (values VAL + t * STRIDE): two adjacent columns
// (nz[b + 1] = nz[b] + 1: a joint's 3 unknowns, chains in post-order) go together (GCC vector
// extension); per cell the same products and additions as accumulate_sparse_row, in row order.
template <int NR>
void accumulate_row_group(const int* nz, const double* val, int k, int64_t stride, const double* r, int n, double* A,
                          double* g) {
  const double* v[NR];
  for (int t = 0; t < NR; ++t) v[t] = val + t * stride;
  for (int a = 0; a < k; ++a) {
    const int ja = nz[a];
    double* Arow = A + int64_t(ja) * n;  // lower triangle: A(ja, jb), jb <= ja
    double at[NR];
    V2 atv[NR];
    for (int t = 0; t < NR; ++t) at[t] = v[t][a], atv[t] = V2{at[t], at[t]};
    for (int t = 0; t < NR; ++t) g[ja] += at[t] * r[t];
    int b = 0;
    while (b < a) {
      double* c = Arow + nz[b];
      if (nz[b + 1] == nz[b] + 1) {
        V2 cv = ld2(c);
        for (int t = 0; t < NR; ++t) cv += atv[t] * ld2(v[t] + b);
        std::memcpy(c, &cv, sizeof(cv));
        b += 2;
      } else {
        for (int t = 0; t < NR; ++t) *c += at[t] * v[t][b];
        ++b;
      }
    }
    if (b == a) {
      double& c = Arow[nz[b]];
      for (int t = 0; t < NR; ++t) c += at[t] * v[t][b];
    }
  }
}

}  // namespace

void LmSolver::accumulate_sparse_rows(const int* nz, const double* val, int k, int nr, int stride, const double* r,
                                      int n, double* A, double* g) {
  if (nr == 2) return accumulate_row_group<2>(nz, val, k, stride, r, n, A, g);
  if (nr == 3) return accumulate_row_group<3>(nz, val, k, stride, r, n, A, g);
  for (int t = 0; t < nr; ++t) accumulate_sparse_row(nz, val + int64_t(t) * stride, k, r[t], n, A, g);
}

void LmSolver::accumulate_sparse_row(const int* nz, const double* val, int k, double ri, int n, double* A, double* g) {
  for (int a = 0; a < k; ++a) {
    const int ja = nz[a];
    const double va = val[a];
    g[ja] += va * ri;
    double* Arow = A + int64_t(ja) * n;  // lower triangle: A(ja, jb), jb <= ja
    for (int b = 0; b <= a; ++b) Arow[nz[b]] += va * val[b];
  }
}

// With f_i the first nonzero column of row i (lower triangle), L_ij = 0 for j < f_i (the factor
// stays inside the envelope), so the dot products run over [max(f_i, f_j), j). Row by row (row i
// needs rows f_i..i-1 only): every entry is the same expression as in the column-by-column loop,
// without its scan over the rows that do not reach column j.
// With POOL: the trailing rows whose envelope spans half the matrix or more (stage 3: the spine,
// root and t, most of the work) are formed left of the first of them (column T) on the pool, two
// halves of those rows as two tasks (each entry needs rows < T and its own row's earlier entries
// only), then their T.. part and pivots in order. Every entry is the same expression either way.
bool cholesky_envelope_inplace(double* M, int n, int* first, double* inv, ThreadPool* pool) {
  for (int i = 0; i < n; ++i) {
    const double* Mi = M + int64_t(i) * n;
    int f = 0;
    while (f < i && Mi[f] == 0.0) ++f;
    first[i] = f;
  }
  int T = n;  // the trailing rows [T, n) with i − f_i >= n / 2 (so f_i < T)
  while (T > 1 && (T - 1) - first[T - 1] >= n / 2) --T;
  const bool split = pool && pool->size() > 1 && n - T >= 4;
  // Row i's entries [max(f_i, j0), j1), then (PIVOT) its diagonal.
  const auto row = [M, n, first, inv](int i, int j0, int j1, bool pivot) {
    double* Mi = M + int64_t(i) * n;
    const int fi = first[i];
    for (int j = std::max(fi, j0); j < j1; ++j) {
      const double* Mj = M + int64_t(j) * n;
      const int f = std::max(fi, first[j]);
      Mi[j] = (Mi[j] - CVec(Mi + f, j - f).dot(CVec(Mj + f, j - f))) * inv[j];
    }
    if (!pivot) return true;
    const double d = Mi[i] - CVec(Mi + fi, i - fi).squaredNorm();
    if (!(d > 0.0) || !std::isfinite(d)) return false;
    const double lii = std::sqrt(d);
    Mi[i] = lii;
    inv[i] = 1.0 / lii;
    return true;
  };
  if (!split) {
    for (int i = 0; i < n; ++i) {
      double* Mi = M + int64_t(i) * n;
      const int fi = first[i];
      for (int j = fi; j < i; ++j) {
        const double* Mj = M + int64_t(j) * n;
        const int f = std::max(fi, first[j]);
        Mi[j] = (Mi[j] - CVec(Mi + f, j - f).dot(CVec(Mj + f, j - f))) * inv[j];
      }
      const double d = Mi[i] - CVec(Mi + fi, i - fi).squaredNorm();
      if (!(d > 0.0) || !std::isfinite(d)) return false;
      const double lii = std::sqrt(d);
      Mi[i] = lii;
      inv[i] = 1.0 / lii;
    }
    return true;
  }
  for (int i = 0; i < T; ++i)
    if (!row(i, 0, i, true)) return false;
  const int mid = T + (n - T) / 2;
  pool->parallel_for(2, [&](int t) {
    for (int i = t == 0 ? T : mid; i < (t == 0 ? mid : n); ++i) row(i, 0, T, false);
  });
  for (int i = T; i < n; ++i)  // entries [T, i) and the pivot
    if (!row(i, T, i, true)) return false;
  return true;
}

bool cholesky_inplace(double* M, int n) {
  // Row-oriented (Cholesky–Crout): L_ij = (M_ij − L_i,0:j · L_j,0:j) / L_jj; the dot products run
  // over contiguous row prefixes (Eigen's vectorised reductions on mapped memory, no temporaries).
  for (int j = 0; j < n; ++j) {
    double* Mj = M + int64_t(j) * n;
    const CVec lj(Mj, j);
    const double d = Mj[j] - lj.squaredNorm();
    if (!(d > 0.0) || !std::isfinite(d)) return false;
    const double ljj = std::sqrt(d);
    Mj[j] = ljj;
    const double inv = 1.0 / ljj;
    for (int i = j + 1; i < n; ++i) {
      double* Mi = M + int64_t(i) * n;
      Mi[j] = (Mi[j] - CVec(Mi, j).dot(lj)) * inv;
    }
  }
  return true;
}

void cholesky_solve(const double* L, int n, double* b) {
  for (int i = 0; i < n; ++i) {  // L y = b
    const double* Li = L + int64_t(i) * n;
    double s = b[i];
    for (int k = 0; k < i; ++k) s -= Li[k] * b[k];
    b[i] = s / Li[i];
  }
  for (int i = n - 1; i >= 0; --i) {  // L^T x = y
    double s = b[i];
    for (int k = i + 1; k < n; ++k) s -= L[int64_t(k) * n + i] * b[k];
    b[i] = s / L[int64_t(i) * n + i];
  }
}

void cholesky_envelope_solve(const double* L, int n, const int* first, double* b) {
  for (int i = 0; i < n; ++i) {  // L y = b over row i's envelope [first_i, i)
    const double* Li = L + int64_t(i) * n;
    double s = b[i];
    for (int k = first[i]; k < i; ++k) s -= Li[k] * b[k];
    b[i] = s / Li[i];
  }
  for (int i = n - 1; i >= 0; --i) {  // L^T x = y: column i below the diagonal, rows whose envelope reaches i
    double s = b[i];
    for (int k = i + 1; k < n; ++k)
      if (first[k] <= i) s -= L[int64_t(k) * n + i] * b[k];
    b[i] = s / L[int64_t(i) * n + i];
  }
}

Status LmSolver::solve(LmProblem& problem, const LmOptions& o, double* x, LmSummary* summary) {
  const int m = problem.num_residuals(), n = problem.num_parameters();
  if (m < 1 || n < 1 || m > max_m_ || n > max_n_)
    return Status::Errorf("LmSolver::solve: problem is %d residuals x %d parameters, planned "
                          "for at most %d x %d (LmSolver::init)", m, n, max_m_, max_n_);
  LmSummary s;
  Vec xv(x, n), h(h_, n), xt(x_try_, n), gs(gs_, n), d(d_, n), g(g_, n);
  auto sq = [m](const double* v) { return CVec(v, m).squaredNorm(); };
  double* J = J_;
  double* Jt = J_try_;
  auto finish = [&](LmTermination t) {
    s.termination = t;
    *summary = s;
    return Status::Ok();
  };

  const bool normal = problem.has_normal_equations();
  const bool residuals_first = normal && problem.has_residuals();
  if (!normal && !dense_jacobian_)
    return Status::Error("LmSolver::solve: the problem gives no normal equations and the solver was "
                         "planned without Jacobian storage (LmSolver::init dense_jacobian = false)");
  // diag(A) and g finite <=> every J entry finite (A_jj = Σ_i J_ij²) for evaluate_normal.
  auto normal_finite = [n](const double* A, const double* gv) {
    for (int j = 0; j < n; ++j)
      if (!std::isfinite(A[int64_t(j) * n + j]) || !std::isfinite(gv[j])) return false;
    return true;
  };
  ++s.evaluations;
  if (normal ? (!problem.evaluate_normal(x, r_, A_, g_) || !finite_all(r_, m) || !normal_finite(A_, g_))
             : (!problem.evaluate(x, r_, J) || !finite_all(r_, m) || !finite_all(J, int64_t(m) * n))) {
    s.initial_cost = s.final_cost = 0.5 * sq(r_);
    return finish(LmTermination::kInvalidStart);
  }
  double cost = 0.5 * sq(r_);
  s.initial_cost = s.final_cost = cost;
  double mu = o.initial_damping, nu = 2.0;
  bool fresh = true;  // A, g must be rebuilt from J at x

  while (true) {
    if (fresh) {
      if (!normal) normal_equations(J, r_, m, n);  // evaluate_normal wrote A_, g_ at x
      s.gradient_max_norm = g.lpNorm<Eigen::Infinity>();
      if (!std::isfinite(s.gradient_max_norm)) return finish(LmTermination::kNumericalFailure);
      // Stop: ||g||_inf <= gradient_tolerance.
      if (s.gradient_max_norm <= o.gradient_tolerance)
        return finish(LmTermination::kGradientTolerance);
      for (int j = 0; j < n; ++j) {
        const double a = A_[int64_t(j) * n + j];
        const double dj =
            o.jacobi_scaling ? std::sqrt(std::min(std::max(a, o.min_diagonal), o.max_diagonal))
                             : 1.0;
        // Moré's rule: the scale of a parameter never shrinks during one solve.
        d_[j] = (s.accepted_steps == 0 || !o.jacobi_scaling) ? dj : std::max(d_[j], dj);
      }
      fresh = false;
    }
    // Stop: max_iterations steps tried.
    if (s.iterations >= o.max_iterations) return finish(LmTermination::kMaxIterations);
    // Stop: no step can be found with damping below max_damping.
    if (mu > o.max_damping) return finish(LmTermination::kDampingLimit);
    ++s.iterations;

    // (D^-1 A D^-1 + mu I) h~ = -D^-1 g, lower triangle.
    for (int i = 0; i < n; ++i) {
      const double* Ai = A_ + int64_t(i) * n;
      double* Mi = M_ + int64_t(i) * n;
      const double di = 1.0 / d_[i];
      int j = 0;
      for (; j + 2 <= i; j += 2) {  // two at a time (GCC vector extension), the same two operations each
        const V2 v = (ld2(Ai + j) * V2{di, di}) / ld2(d_ + j);
        std::memcpy(Mi + j, &v, sizeof(v));
      }
      for (; j < i; ++j) Mi[j] = Ai[j] * di / d_[j];
      Mi[i] = Ai[i] * di * di + mu;
      gs_[i] = g_[i] * di;
    }
    if (!(o.envelope_cholesky ? cholesky_envelope_inplace(M_, n, nz_, x_try_, pool_)  // x_try_: scratch until the step
                              : cholesky_inplace(M_, n))) {
      mu *= nu;
      nu *= 2.0;
      continue;
    }
    h = -gs;
    if (o.envelope_cholesky) cholesky_envelope_solve(M_, n, nz_, h_);  // nz_: the envelope's first columns
    else cholesky_solve(M_, n, h_);
    const double model_decrease = 0.5 * (mu * h.squaredNorm() - h.dot(gs));
    h.array() /= d.array();  // h = D^-1 h~ (h~ kept implicit below via D h)
    // Stop: ||h|| <= parameter_tolerance (||x|| + parameter_tolerance).
    if (h.norm() <= o.parameter_tolerance * (xv.norm() + o.parameter_tolerance))
      return finish(LmTermination::kParameterTolerance);
    xt = xv + h;
    bool ok;
    if (residuals_first) {  // r only; A, g below if the step is accepted
      ++s.residual_evaluations;
      ok = problem.evaluate_residuals(x_try_, r_try_) && finite_all(r_try_, m);
    } else {
      ++s.evaluations;
      ok = (normal ? problem.evaluate_normal(x_try_, r_try_, A_try_, g_try_) : problem.evaluate(x_try_, r_try_, Jt)) &&
           finite_all(r_try_, m);
    }
    const double new_cost = ok ? 0.5 * sq(r_try_) : HUGE_VAL;
    const double rho = (ok && model_decrease > 0) ? (cost - new_cost) / model_decrease : -1.0;
    if (rho > 0 && residuals_first) {
      ++s.evaluations;
      if (!problem.evaluate_normal(x_try_, r_try_, A_try_, g_try_)) return finish(LmTermination::kNumericalFailure);
    }
    if (rho > 0 && (normal ? normal_finite(A_try_, g_try_) : finite_all(Jt, int64_t(m) * n))) {
      const double decrease = cost - new_cost;
      xv = xt;
      if (normal) {
        std::swap(A_, A_try_);
        std::memcpy(g_, g_try_, sizeof(double) * size_t(n));  // g stays mapped on g_
      }
      std::swap(J, Jt);
      std::swap(r_, r_try_);
      cost = new_cost;
      s.final_cost = cost;
      ++s.accepted_steps;
      fresh = true;
      const double t = 2.0 * rho - 1.0;
      mu *= std::max(1.0 / 3.0, 1.0 - t * t * t);
      nu = 2.0;
      // Stop: F(x) - F(x+h) <= function_tolerance F(x) on an accepted step.
      if (decrease <= o.function_tolerance * (cost + decrease)) {
        if (!normal) {  // g = Jᵀ r at the returned x (for the summary; evaluate_normal gave it)
          g.setZero();
          for (int i = 0; i < m; ++i) g += CVec(J + int64_t(i) * n, n) * r_[i];
        }
        s.gradient_max_norm = g.lpNorm<Eigen::Infinity>();
        s.final_damping = mu;
        J_ = J;
        J_try_ = Jt;
        return finish(LmTermination::kFunctionTolerance);
      }
    } else {
      mu *= nu;
      nu *= 2.0;
    }
    s.final_damping = mu;
    // Keep the member pointers in step with the swaps for the next solve().
    J_ = J;
    J_try_ = Jt;
  }
}

}  // namespace fit
}  // namespace mtc
