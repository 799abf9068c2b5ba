// fit/lm.h — dense Levenberg–Marquardt for small nonlinear least-squares problems (stage 2).
//
// Minimises F(x) = 1/2 ||r(x)||^2 over x in R^n, r: R^n -> R^m, given r and its Jacobian
// J = dr/dx (m x n, dense, ROW-major: J[i * n + j] = d r_i / d x_j). Units are whatever the
// problem uses; the solver is unit-free except through the tolerances below.
//
// Memory: LmSolver::init(max_residuals, max_parameters) allocates every buffer once; solve()
// never allocates (tests/test_fit.cpp runs it under Eigen's EIGEN_RUNTIME_NO_MALLOC check and
// the allocation counter). A problem larger than the planned sizes is refused with a Status
// that names both sizes.
//
// Method (Madsen, Nielsen, Tingleff, "Methods for non-linear least squares problems", 2nd ed.
// 2004, Algorithm 3.16; Nielsen's damping update):
//   A = J^T J, g = J^T r, D = diag(sqrt(clamp(A_jj, min_diagonal, max_diagonal)))  (Jacobi
//   scaling; Marquardt's choice of damping matrix). In the scaled variable h~ = D h solve
//       (D^-1 A D^-1 + mu I) h~ = -D^-1 g       (dense Cholesky, in place)
//   Gain ratio rho = (F(x) - F(x+h)) / (L(0) - L(h)), with the model decrease
//       L(0) - L(h) = 1/2 (mu ||h~||^2 - h~ . g~).
//   rho > 0: accept, mu *= max(1/3, 1 - (2 rho - 1)^3), nu = 2;  else: mu *= nu, nu *= 2.
//   D^-1 A D^-1 and D^-1 g are formed once per accepted step (in A's buffer; with
//   envelope_cholesky also the envelope and its column lists): a rejected step only changes mu.
//   mu starts at initial_damping (the scaled diagonal is ~1, so this is Nielsen's tau).
//   A problem with residuals (has_residuals) is evaluated at a trial point x + h for r only; A
//   and g (or J) there only when the step is accepted (same iterates, same bytes).
//
// Stop criteria (LmTermination), checked in this order each iteration:
//   kGradientTolerance : ||g||_inf <= gradient_tolerance                  (at the current x)
//   kParameterTolerance: ||h||_2 <= parameter_tolerance (||x||_2 + parameter_tolerance)
//   kFunctionTolerance : an accepted step with F(x) - F(x+h) <= function_tolerance F(x)
//   kMaxIterations     : max_iterations steps (accepted or rejected) were tried
//   kDampingLimit      : mu > max_damping (no descent step found; x is a stationary point to
//                        working precision, or the Jacobian is wrong)
//   kInvalidStart      : the problem could not be evaluated at the starting x
//   kNumericalFailure  : a non-finite cost or Jacobian was produced at the current x
// Converged (usable) results: gradient, parameter, function tolerance.
#pragma once
#include <cstdint>

#include "core/status.h"
#include "core/zero_pages.h"

namespace mtc {
class ThreadPool;
namespace fit {

// The problem: fills r (m values) and, when J is non-null, the dense row-major Jacobian
// (m x n). Sizes may change between solves (staged fitting) but not during one. evaluate()
// returns false when x is outside the problem's domain; the solver then rejects that step.
class LmProblem {
 public:
  virtual ~LmProblem() = default;
  virtual int num_residuals() const = 0;
  virtual int num_parameters() const = 0;
  virtual bool evaluate(const double* x, double* r, double* J) = 0;
  // Optional: when has_normal_equations(), the solver never asks for J; evaluate_normal writes r
  // (m values), the lower triangle of A = JᵀJ (n x n, row-major, row stride n) and g = Jᵀr at x
  // (a problem with a sparse J forms them cheaper than from a dense J). Same domain rule as
  // evaluate(); the solver's results equal those from evaluate()'s J up to rounding.
  virtual bool has_normal_equations() const { return false; }
  virtual bool evaluate_normal(const double* /*x*/, double* /*r*/, double* /*A*/, double* /*g*/) { return false; }
  // Optional: when has_residuals(), the solver first evaluates only r at a trial point
  // (evaluate_residuals, the same values evaluate_normal or evaluate writes) and forms A, g
  // (evaluate_normal) or J (evaluate) there only if the step is accepted: a rejected step costs
  // residuals only.
  virtual bool has_residuals() const { return false; }
  virtual bool evaluate_residuals(const double* /*x*/, double* /*r*/) { return false; }
};

struct LmOptions {
  int max_iterations = 100;
  double function_tolerance = 1e-10;   // relative decrease of F on an accepted step
  double gradient_tolerance = 1e-12;   // max-norm of J^T r
  double parameter_tolerance = 1e-10;  // relative step length
  double initial_damping = 1e-4;       // mu_0 (Nielsen's tau on the Jacobi-scaled system)
  double max_damping = 1e32;
  double min_diagonal = 1e-12;         // clamp of diag(J^T J) used for the scaling D
  double max_diagonal = 1e32;
  bool jacobi_scaling = true;          // false: D = I (plain Levenberg damping)
  // Cholesky skipping each row's leading zeros (the envelope of D^-1 A D^-1 + mu I, where the
  // factor's nonzeros stay): same maths, fewer operations when the parameters are ordered so
  // that A has a small envelope (stage 3 orders joints children-first); rounding differs from the
  // dense factorisation, so it is opt-in.
  bool envelope_cholesky = false;
};

enum class LmTermination {
  kGradientTolerance,
  kParameterTolerance,
  kFunctionTolerance,
  kMaxIterations,
  kDampingLimit,
  kInvalidStart,
  kNumericalFailure,
};
const char* termination_name(LmTermination t);
inline bool converged(LmTermination t) {
  return t == LmTermination::kGradientTolerance || t == LmTermination::kParameterTolerance ||
         t == LmTermination::kFunctionTolerance;
}

struct LmSummary {
  double initial_cost = 0;    // F at the start, 1/2 ||r||^2
  double final_cost = 0;      // F at the returned x
  double gradient_max_norm = 0;  // ||J^T r||_inf at the returned x
  int iterations = 0;         // steps tried (accepted + rejected)
  int accepted_steps = 0;
  int evaluations = 0;        // calls of LmProblem::evaluate (or evaluate_normal)
  int residual_evaluations = 0;  // calls of LmProblem::evaluate_residuals (trial points)
  double final_damping = 0;
  LmTermination termination = LmTermination::kMaxIterations;
};

class LmSolver {
 public:
  LmSolver() = default;
  ~LmSolver();
  LmSolver(const LmSolver&) = delete;
  LmSolver& operator=(const LmSolver&) = delete;

  // Allocates every buffer for problems of up to max_residuals x max_parameters.
  // DENSE_JACOBIAN false: no storage for J (2 x m x n doubles); solve() then takes only problems
  // that give their normal equations (LmProblem::has_normal_equations), as stage 3's does.
  Status init(int max_residuals, int max_parameters, bool dense_jacobian = true);
  // POOL (optional, not owned): the envelope Cholesky forms its long trailing rows partly on it
  // (cholesky_envelope_inplace; the same values with or without).
  void set_pool(ThreadPool* pool) { pool_ = pool; }
  int max_residuals() const { return max_m_; }
  int max_parameters() const { return max_n_; }

  // Minimises from x (n values, updated in place to the best point found). Returns an error
  // Status only for a problem that does not fit the planned sizes; the outcome of the
  // minimisation itself is summary->termination.
  Status solve(LmProblem& problem, const LmOptions& options, double* x, LmSummary* summary);


  // Adds rows [i0, i1) of the dense row-major J (m x n) and r to the lower triangle of A (n x n)
  // and to g, skipping each row's zeros; NZ, VAL: scratch of n entries.
  static void accumulate_rows(const double* J, const double* r, int i0, int i1, int n, double* A, double* g, int* nz,
                              double* val);
  // Adds one row given by its K nonzeros (columns NZ, ascending; values VAL) and residual RI to the lower
  // triangle of A (n x n) and to g: the same sums, in the same order, as accumulate_rows on the dense row.
  static void accumulate_sparse_row(const int* nz, const double* val, int k, double ri, int n, double* A, double* g);
  // NR rows with the same K columns NZ (values VAL[t * stride + a], residuals R[t]), added cell by cell in
  // row order: the same sums as NR accumulate_sparse_row calls (a zero value adds a zero product).
  static void accumulate_sparse_rows(const int* nz, const double* val, int k, int nr, int stride, const double* r,
                                     int n, double* A, double* g);

 private:
  void release();
  // Lower triangle of A = J^T J and g = J^T r, skipping the zero entries of each row.
  void normal_equations(const double* J, const double* r, int m, int n);
  // Rows [i0, i1) of the same sums into A, g (not cleared); NZ, VAL: scratch of n entries.

  int max_m_ = 0, max_n_ = 0;
  ThreadPool* pool_ = nullptr;
  bool dense_jacobian_ = true;
  double* mem_ = nullptr;   // one block holding every buffer below but J_, J_try_ (mem_pages_, zeros)
  ZeroPages<double> mem_pages_;
  // J_, J_try_ (max_m x max_n each): zero pages, resident only for the rows a problem writes
  // (stage 2 plans for its largest stage and uses fewer rows on most frames)
  ZeroPages<double> jac_mem_;
  int* nz_ = nullptr;       // per-row nonzero column indices (n); the envelope's first columns
  int *col_start_ = nullptr, *col_rows_ = nullptr;  // envelope_columns of the envelope (in nz_'s block)
  double *r_ = nullptr, *J_ = nullptr, *r_try_ = nullptr, *J_try_ = nullptr;
  double *A_ = nullptr, *M_ = nullptr, *g_ = nullptr, *gs_ = nullptr, *d_ = nullptr;
  double *h_ = nullptr, *x_try_ = nullptr;
  double *A_try_ = nullptr, *g_try_ = nullptr;  // evaluate_normal at the trial point
};

// In-place Cholesky of the symmetric positive definite n x n matrix M (row-major, lower
// triangle read, L written to the lower triangle); false when a pivot is not positive.
bool cholesky_inplace(double* M, int n);
// The same factor, bit for bit but for the sign of zero entries, each dot product started past
// the leading zeros of its two rows (in whole chunks of four: Eigen's order of additions kept);
// FIRST: scratch of n ints (gets each row's first nonzero column). Stage 2's solver uses it.
// Where Eigen has no two-double packets (ARMv7) it is cholesky_inplace itself.
bool cholesky_inplace(double* M, int n, int* first);
// The same factorisation skipping each row's leading zeros (its envelope, where L's nonzeros
// stay); FIRST (n ints) gets each row's first column (FIRST_KNOWN: the caller gives them, the
// leading zeros of M's rows); INV: scratch of n doubles (1 / L_ii). Equal to cholesky_inplace up to
// rounding; the dot products are Eigen's (its order of additions), rows with the same first
// column formed in step.
// POOL (optional): the long trailing rows are formed partly on it; the same values.
bool cholesky_envelope_inplace(double* M, int n, int* first, double* inv, ThreadPool* pool = nullptr,
                               bool first_known = false);
// Solves L L^T y = b in place (b -> y) with the factor from cholesky_inplace.
void cholesky_solve(const double* L, int n, double* b);
// The rows below the diagonal whose envelope [FIRST[k], k) reaches column i, for every column i:
// ROWS[START[i] .. START[i + 1]) ascending (START: n + 1 ints; ROWS: up to n (n − 1) / 2 ints);
// returns START[n].
int envelope_columns(const int* first, int n, int* start, int* rows);
// The same with the factor from cholesky_envelope_inplace and its FIRST columns: the products with
// the zeros outside the envelope skipped, the others in cholesky_solve's order (the same values).
// START, ROWS (optional, from envelope_columns): the back substitution visits only the rows that
// reach each column instead of scanning every row below.
void cholesky_envelope_solve(const double* L, int n, const int* first, double* b, const int* start = nullptr,
                             const int* rows = nullptr);

}  // namespace fit
}  // namespace mtc
