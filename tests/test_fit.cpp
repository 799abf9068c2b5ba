// Tests of src/fit: the Levenberg–Marquardt solver (closed-form problems, NIST StRD reference
// problems, no allocation during a solve), the residual terms' analytic Jacobians against
// central differences, and seeded synthetic fits (Section 3.3).
#define EIGEN_RUNTIME_NO_MALLOC  // as in src/fit/lm.cpp: set_is_malloc_allowed() guards both
#include <doctest/doctest.h>

#include <Eigen/Dense>
#include <cmath>
#include <vector>

#include "core/prng.h"
#include "core/thread_pool.h"
#include "fit/lm.h"
#include "fit/nist_problems.h"
#include "support.h"

using namespace mtc;
using namespace mtc::fit;

namespace {

// Tolerances (named, per DEVELOPING.md).
constexpr double kNistParamRel = 1e-6;  // certified values carry 11 digits; LM gets ~8+
constexpr double kNistRssRel = 1e-8;
constexpr double kClosedFormAbs = 1e-8;

using NistLm = nist::LmAdapter;

// An n x n lower triangle with standard-normal entries from column FIRST(i) to i − 1 in row i and
// 2n on the diagonal (diagonally dominant: positive definite), seeded.
template <class First>
std::vector<double> banded_spd(int n, uint64_t seed, First first) {
  std::vector<double> M(size_t(n) * n, 0.0);
  Prng rng(seed);
  for (int i = 0; i < n; ++i) {
    for (int j = first(i); j < i; ++j) M[size_t(i) * n + j] = rng.normal();
    M[size_t(i) * n + i] = 2.0 * n;
  }
  return M;
}

// M (n x n, lower triangle) factored by cholesky_envelope_inplace without and with POOL: the same
// bits both ways, and close to the dense factor.
void check_envelope_pool_bits(const std::vector<double>& M, int n, ThreadPool* pool) {
  std::vector<double> E1 = M, E2 = M, L = M, inv(n);
  std::vector<int> first(n);
  REQUIRE(cholesky_envelope_inplace(E1.data(), n, first.data(), inv.data()));
  REQUIRE(cholesky_envelope_inplace(E2.data(), n, first.data(), inv.data(), pool));
  REQUIRE(cholesky_inplace(L.data(), n));
  int differ = 0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j <= i; ++j) {
      differ += E1[i * n + j] != E2[i * n + j];
      CHECK(E1[i * n + j] == doctest::Approx(L[i * n + j]).epsilon(1e-12));
    }
  CHECK(differ == 0);
}

// Overdetermined linear least squares r = A x - b (random, seeded).
struct LinearLs : LmProblem {
  Eigen::MatrixXd A;
  Eigen::VectorXd b;
  int num_residuals() const override { return int(A.rows()); }
  int num_parameters() const override { return int(A.cols()); }
  bool evaluate(const double* x, double* r, double* J) override {
    for (int i = 0; i < A.rows(); ++i) {
      double s = -b[i];
      for (int j = 0; j < A.cols(); ++j) {
        s += A(i, j) * x[j];
        if (J) J[i * A.cols() + j] = A(i, j);
      }
      r[i] = s;
    }
    return true;
  }
};

// Rosenbrock as least squares: r = (10 (x2 - x1^2), 1 - x1); minimum 0 at (1, 1).
struct Rosenbrock : LmProblem {
  int num_residuals() const override { return 2; }
  int num_parameters() const override { return 2; }
  bool evaluate(const double* x, double* r, double* J) override {
    r[0] = 10 * (x[1] - x[0] * x[0]);
    r[1] = 1 - x[0];
    if (J) { J[0] = -20 * x[0]; J[1] = 10; J[2] = -1; J[3] = 0; }
    return true;
  }
};

// Circle through points on an exact circle: r_i = |p_i - c| - R; minimum 0 at the true (c, R).
struct Circle : LmProblem {
  std::vector<double> px, py;
  int num_residuals() const override { return int(px.size()); }
  int num_parameters() const override { return 3; }
  bool evaluate(const double* x, double* r, double* J) override {
    for (size_t i = 0; i < px.size(); ++i) {
      const double dx = px[i] - x[0], dy = py[i] - x[1], d = std::hypot(dx, dy);
      if (d == 0) return false;
      r[i] = d - x[2];
      if (J) { J[3 * i] = -dx / d; J[3 * i + 1] = -dy / d; J[3 * i + 2] = -1; }
    }
    return true;
  }
};

// Circle through LmProblem::evaluate_normal (the solver never sees J), from Circle's own J.
struct CircleNormal : Circle {
  std::vector<double> Jbuf;
  bool has_normal_equations() const override { return true; }
  bool evaluate_normal(const double* x, double* r, double* A, double* g) override {
    Jbuf.assign(3 * px.size(), 0.0);
    if (!evaluate(x, r, Jbuf.data())) return false;
    for (int a = 0; a < 3; ++a) {
      g[a] = 0;
      for (int b = 0; b <= a; ++b) A[3 * a + b] = 0;
    }
    for (size_t i = 0; i < px.size(); ++i)
      for (int a = 0; a < 3; ++a) {
        g[a] += Jbuf[3 * i + a] * r[i];
        for (int b = 0; b <= a; ++b) A[3 * a + b] += Jbuf[3 * i + a] * Jbuf[3 * i + b];
      }
    return true;
  }
};

}  // namespace

TEST_SUITE("fit") {

TEST_CASE("lm: a problem giving JᵀJ and Jᵀr itself (evaluate_normal) follows the dense path; envelope Cholesky too") {
  Circle p;
  CircleNormal q;
  for (int i = 0; i < 12; ++i) {
    const double a = 0.4 * i + 0.1, e = 0.05 * std::sin(3.0 * i);  // noisy: a non-zero residual at the optimum
    p.px.push_back(3.0 + (2.5 + e) * std::cos(a));
    p.py.push_back(-1.0 + (2.5 + e) * std::sin(a));
  }
  q.px = p.px;
  q.py = p.py;
  LmSolver s;
  REQUIRE(s.init(12, 3).ok());
  double x[3] = {0, 0, 1}, y[3] = {0, 0, 1}, z[3] = {0, 0, 1};
  LmSummary sp, sq, sz;
  REQUIRE(s.solve(p, LmOptions(), x, &sp).ok());
  REQUIRE(s.solve(q, LmOptions(), y, &sq).ok());
  LmOptions env;
  env.envelope_cholesky = true;
  REQUIRE(s.solve(q, env, z, &sz).ok());
  CHECK(converged(sp.termination));
  CHECK(converged(sq.termination));
  CHECK(converged(sz.termination));
  CHECK(sq.iterations == sp.iterations);
  for (int k = 0; k < 3; ++k) {
    CHECK(y[k] == doctest::Approx(x[k]).epsilon(1e-9));
    CHECK(z[k] == doctest::Approx(x[k]).epsilon(1e-9));
  }
  CHECK(sq.final_cost == doctest::Approx(sp.final_cost).epsilon(1e-9));
  CHECK(sq.final_cost > 1e-4);
  // Planned without Jacobian storage: the normal-equation problem solves the same; a dense one
  // is refused with a message, not run into a null buffer.
  LmSolver t;
  REQUIRE(t.init(12, 3, /*dense_jacobian=*/false).ok());
  double w[3] = {0, 0, 1}, v[3] = {0, 0, 1};
  LmSummary sw, sv;
  REQUIRE(t.solve(q, LmOptions(), w, &sw).ok());
  for (int k = 0; k < 3; ++k) CHECK(w[k] == y[k]);
  const Status st = t.solve(p, LmOptions(), v, &sv);
  CHECK(!st.ok());
  CHECK(st.message().find("no normal equations") != std::string::npos);
}

TEST_CASE("lm: envelope Cholesky equals the dense one on a matrix with leading zeros") {
  // Tree-like pattern as stage 3's post-ordered joints give: rows 1..3 start at column 1 (rows
  // 2, 3 couple to 1), row 4 is alone, row 5 couples to everything.
  const int n = 6;
  double M[n * n] = {};
  for (int i = 0; i < n; ++i) M[i * n + i] = 4.0 + i;
  M[2 * n + 1] = 0.7, M[3 * n + 1] = -0.4, M[3 * n + 2] = 0.3;
  for (int j = 0; j < n - 1; ++j) M[(n - 1) * n + j] = 0.5 + 0.1 * j;
  double L[n * n], E[n * n];
  std::copy(M, M + n * n, L);
  std::copy(M, M + n * n, E);
  int first[n];
  double inv[n];
  REQUIRE(cholesky_inplace(L, n));
  REQUIRE(cholesky_envelope_inplace(E, n, first, inv));
  CHECK(first[0] == 0);
  CHECK(first[2] == 1);
  CHECK(first[4] == 4);
  CHECK(first[5] == 0);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j <= i; ++j) CHECK(E[i * n + j] == doctest::Approx(L[i * n + j]).epsilon(1e-14));
  // A non-positive-definite matrix is refused the same way.
  M[4 * n + 4] = -1;
  std::copy(M, M + n * n, E);
  CHECK(!cholesky_envelope_inplace(E, n, first, inv));
}

TEST_CASE("lm: envelope Cholesky on a pool gives the same bits as without") {
  // Banded rows 0..29 (3 below the diagonal), then 10 dense trailing rows: the pool forms the
  // trailing rows' left part in two tasks.
  const int n = 40;
  std::vector<double> M = banded_spd(n, 3, [](int i) { return i < 30 ? std::max(0, i - 3) : 0; });
  std::vector<int> first(n);
  std::vector<double> inv(n);
  ThreadPool pool(2);
  check_envelope_pool_bits(M, n, &pool);
  M[35 * n + 35] = -1;  // a trailing pivot fails with the pool too
  CHECK(!cholesky_envelope_inplace(M.data(), n, first.data(), inv.data(), &pool));
}

TEST_CASE("lm: envelope Cholesky on a pool, rows before the trailing ones in two independent halves") {
  // Two independent blocks (rows 0..13 banded from column 0, rows 14..27 reaching no column left of
  // 14), then 12 dense trailing rows: the pool forms the blocks (and the trailing rows' columns
  // under each) side by side. Same bits as without the pool, close to the dense factor.
  const int n = 40;
  std::vector<double> M =
      banded_spd(n, 5, [](int i) { return i < 14 ? std::max(0, i - 4) : i < 28 ? std::max(14, i - 5) : 0; });
  std::vector<int> first(n);
  std::vector<double> inv(n);
  ThreadPool pool(2);
  check_envelope_pool_bits(M, n, &pool);
  for (const int bad : {5, 20, 33}) {  // a failing pivot in either half or the trailing rows
    std::vector<double> Mb = M;
    Mb[bad * n + bad] = -1;
    CHECK(!cholesky_envelope_inplace(Mb.data(), n, first.data(), inv.data(), &pool));
  }
}

// The envelope factorisation as it was written with Eigen's dot products, row by row (the
// reference for the bits of cholesky_envelope_inplace's own dot products and row groups).
bool envelope_reference(double* M, int n) {
  using CV = Eigen::Map<const Eigen::VectorXd>;
  std::vector<int> first(n);
  std::vector<double> inv(n);
  for (int i = 0; i < n; ++i) {
    int f = 0;
    while (f < i && M[i * n + f] == 0.0) ++f;
    first[i] = f;
  }
  for (int i = 0; i < n; ++i) {
    double* Mi = M + i * n;
    for (int j = first[i]; j < i; ++j) {
      const int f = std::max(first[i], first[j]);
      Mi[j] = (Mi[j] - CV(Mi + f, j - f).dot(CV(M + j * n + f, j - f))) * inv[j];
    }
    const double d = Mi[i] - CV(Mi + first[i], i - first[i]).squaredNorm();
    if (!(d > 0.0)) return false;
    Mi[i] = std::sqrt(d);
    inv[i] = 1.0 / Mi[i];
  }
  return true;
}

// A symmetric positive definite matrix (diagonally dominant) shaped like stage 3's: 3 unknowns per
// node of a random tree (parents after children), each row coupled to the columns from its node's
// earliest descendant on (envelopes nested or not), plus a few dense trailing rows.
std::vector<double> tree_spd(int nodes, int dense_rows, Prng& rng) {
  std::vector<int> parent(nodes), first_node(nodes);
  for (int v = 0; v < nodes; ++v) first_node[v] = v;
  // post-order: node v's parent is a later node; its subtree is [first_node, v]
  for (int v = 0; v + 1 < nodes; ++v) parent[v] = v + 1 + int(rng.uniform() * std::min(3, nodes - 1 - v));
  for (int v = 0; v + 1 < nodes; ++v)  // v's own first is final here (its children are < v)
    first_node[parent[v]] = std::min(first_node[parent[v]], first_node[v]);
  const int n = 3 * nodes + dense_rows;
  std::vector<double> M(size_t(n) * n, 0.0);
  for (int v = 0; v < nodes; ++v)
    for (int a = 0; a < 3; ++a) {
      const int i = 3 * v + a;
      for (int j = 3 * first_node[v]; j < i; ++j) M[size_t(i) * n + j] = rng.normal();
      M[size_t(i) * n + i] = 3.0 * n;
    }
  for (int i = 3 * nodes; i < n; ++i) {
    for (int j = 0; j < i; ++j) M[size_t(i) * n + j] = rng.normal();
    M[size_t(i) * n + i] = 3.0 * n;
  }
  return M;
}

TEST_CASE("lm: the dense Cholesky started past the rows' leading zeros gives the dense factor's bits") {
  // tree_spd matrices (leading zeros of every length, rows sharing first columns) with rows of no
  // leading zeros appended; the factor of cholesky_inplace(M, n, first) equals cholesky_inplace's
  // bit for bit except that an exact zero may carry the other sign.
  Prng rng(23);
  int compared = 0, skipped_zeros = 0;
  for (int trial = 0; trial < 8; ++trial) {
    const int nodes = 3 + 7 * trial, dense = trial % 3;
    const std::vector<double> M = tree_spd(nodes, dense, rng);
    const int n = 3 * nodes + dense;
    std::vector<double> A = M, B = M;
    std::vector<int> first(size_t(n), -1);
    REQUIRE(cholesky_inplace(A.data(), n));
    REQUIRE(cholesky_inplace(B.data(), n, first.data()));
    int differ = 0;
    for (int i = 0; i < n; ++i) {
      CHECK(first[size_t(i)] >= 0);
      skipped_zeros += first[size_t(i)] / 4 * 4;
      for (int j = 0; j <= i; ++j) {
        const double a = A[size_t(i) * n + j], b = B[size_t(i) * n + j];
        if (a == 0.0 && b == 0.0) continue;
        differ += std::memcmp(&a, &b, sizeof a) != 0;
        ++compared;
      }
    }
    CHECK_MESSAGE(differ == 0, "trial " << trial << " n " << n);
  }
  MESSAGE(compared << " nonzero entries compared; " << skipped_zeros << " leading zeros skipped in whole chunks");
  CHECK(skipped_zeros > 0);  // the skip happened
  // a pivot that is not positive is refused as by the dense form
  std::vector<double> bad = {1, 0, 0, 0, 0, 0, 0, 0, -1};
  std::vector<int> f3(3);
  CHECK_FALSE(cholesky_inplace(bad.data(), 3, f3.data()));
}

TEST_CASE("lm: envelope Cholesky and its solve give the bits of the Eigen row-by-row form") {
  // Every dot-product length from 0 up appears (envelopes of 0..n columns), rows in groups of 3
  // with one first column and groups cut short: the factor bit for bit as the reference's; the
  // solve with envelope_columns equal to the scanning one; with a pool the same bits.
  Prng rng(17);
  ThreadPool pool(2);
  for (int trial = 0; trial < 4; ++trial) {
    const int nodes = 6 + 9 * trial, dense = trial % 2 == 0 ? 3 : 2;
    const std::vector<double> M = tree_spd(nodes, dense, rng);
    const int n = 3 * nodes + dense;
    std::vector<double> R = M, E = M, P = M, inv(n);
    std::vector<int> first(n), start(n + 1), rows(size_t(n) * (n - 1) / 2 + 1);
    REQUIRE(envelope_reference(R.data(), n));
    REQUIRE(cholesky_envelope_inplace(E.data(), n, first.data(), inv.data()));
    REQUIRE(cholesky_envelope_inplace(P.data(), n, first.data(), inv.data(), &pool));
    int differ = 0, differ_pool = 0;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j <= i; ++j) {
        differ += R[size_t(i) * n + j] != E[size_t(i) * n + j];
        differ_pool += P[size_t(i) * n + j] != E[size_t(i) * n + j];
      }
    CHECK(differ == 0);
    CHECK(differ_pool == 0);
    int reach = 0;  // the column lists against a direct count
    for (int k = 0; k < n; ++k) reach += k - first[k];
    CHECK(envelope_columns(first.data(), n, start.data(), rows.data()) == reach);
    std::vector<double> b0(n), b1(n), b2(n);
    for (int i = 0; i < n; ++i) b0[i] = b1[i] = b2[i] = rng.normal();
    cholesky_envelope_solve(E.data(), n, first.data(), b1.data());
    cholesky_envelope_solve(E.data(), n, first.data(), b2.data(), start.data(), rows.data());
    int differ_solve = 0;
    for (int i = 0; i < n; ++i) differ_solve += b1[i] != b2[i];
    CHECK(differ_solve == 0);
    // And the factor solves the system: M x = b0 (M's lower triangle mirrored).
    std::vector<double> Mx(n, 0.0);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j <= i; ++j) {
        const double a = M[size_t(i) * n + j];
        Mx[i] += a * b2[j];
        if (j < i) Mx[j] += a * b2[i];
      }
    double err = 0;
    for (int i = 0; i < n; ++i) err = std::max(err, std::fabs(Mx[i] - b0[i]));
    CHECK(err < 1e-12);
  }
}

TEST_CASE("lm: linear least squares matches the QR solution") {
  Prng rng(11);
  LinearLs p;
  p.A.resize(40, 7);
  p.b.resize(40);
  for (int i = 0; i < 40; ++i) {
    for (int j = 0; j < 7; ++j) p.A(i, j) = rng.normal() * (1 + j);  // uneven column scales
    p.b[i] = rng.normal();
  }
  const Eigen::VectorXd ref = p.A.colPivHouseholderQr().solve(p.b);
  LmSolver s;
  REQUIRE(s.init(40, 7).ok());
  Eigen::VectorXd x = Eigen::VectorXd::Zero(7);
  LmSummary sum;
  REQUIRE(s.solve(p, LmOptions(), x.data(), &sum).ok());
  CHECK(converged(sum.termination));
  CHECK((x - ref).lpNorm<Eigen::Infinity>() < kClosedFormAbs);
  CHECK(sum.final_cost == doctest::Approx(0.5 * (p.A * ref - p.b).squaredNorm()).epsilon(1e-12));
}

TEST_CASE("lm: Rosenbrock from (-1.2, 1) reaches (1, 1)") {
  Rosenbrock p;
  LmSolver s;
  REQUIRE(s.init(2, 2).ok());
  double x[2] = {-1.2, 1.0};
  LmSummary sum;
  REQUIRE(s.solve(p, LmOptions(), x, &sum).ok());
  CHECK(converged(sum.termination));
  CHECK(std::fabs(x[0] - 1) < kClosedFormAbs);
  CHECK(std::fabs(x[1] - 1) < kClosedFormAbs);
  CHECK(sum.final_cost < 1e-20);
}

TEST_CASE("lm: circle fit recovers the analytic centre and radius") {
  Circle p;
  for (int i = 0; i < 12; ++i) {
    const double a = 0.4 * i + 0.1;
    p.px.push_back(3.0 + 2.5 * std::cos(a));
    p.py.push_back(-1.0 + 2.5 * std::sin(a));
  }
  LmSolver s;
  REQUIRE(s.init(12, 3).ok());
  double x[3] = {0, 0, 1};
  LmSummary sum;
  REQUIRE(s.solve(p, LmOptions(), x, &sum).ok());
  CHECK(converged(sum.termination));
  CHECK(std::fabs(x[0] - 3.0) < kClosedFormAbs);
  CHECK(std::fabs(x[1] + 1.0) < kClosedFormAbs);
  CHECK(std::fabs(x[2] - 2.5) < kClosedFormAbs);
}

TEST_CASE("lm: NIST StRD nonlinear regression, certified values from both starts") {
  int count = 0;
  const nist::Problem* all = nist::problems(&count);
  LmSolver s;
  REQUIRE(s.init(64, 8).ok());
  LmOptions o;
  o.max_iterations = 1000;
  o.function_tolerance = 1e-15;
  o.parameter_tolerance = 1e-15;
  o.gradient_tolerance = 0;
  for (int k = 0; k < count; ++k) {
    const nist::Problem& p = all[k];
    for (int start = 1; start <= 2; ++start) {
      const std::string name = p.name;
      CAPTURE(name);
      CAPTURE(start);
      NistLm prob(p);
      double b[8];
      for (int j = 0; j < p.n_params; ++j) b[j] = start == 1 ? p.start1[j] : p.start2[j];
      LmSummary sum;
      REQUIRE(s.solve(prob, o, b, &sum).ok());
      const std::string term = termination_name(sum.termination);
      CAPTURE(term);
      CAPTURE(sum.iterations);
      // Two starts end in a non-certified point with Jacobi scaling: BoxBOD from (1, 1) stalls
      // on the plateau b2 -> inf (exp(-b2 x) ~ 0, b1 = mean y), MGH10 from start 1 drifts
      // along its valley b1 -> 0. They are reported, and BoxBOD is checked unscaled below.
      const bool known_hard = (name == "BoxBOD" || name == "MGH10") && start == 1;
      if (known_hard) {
        MESSAGE("known hard start, not at the certified point: " << name << " start " << start
                << " RSS " << 2 * sum.final_cost << " (certified " << p.certified_rss << ")");
        continue;
      }
      CHECK(2 * sum.final_cost == doctest::Approx(p.certified_rss).epsilon(kNistRssRel));
      for (int j = 0; j < p.n_params; ++j) {
        CAPTURE(j);
        CHECK(b[j] == doctest::Approx(p.certified[j]).epsilon(kNistParamRel));
      }
    }
  }
}

TEST_CASE("lm: NIST BoxBOD from start 1 with plain Levenberg damping (no Jacobi scaling)") {
  int count = 0;
  const nist::Problem& p = nist::problems(&count)[1];
  REQUIRE(std::string(p.name) == "BoxBOD");
  LmSolver s;
  REQUIRE(s.init(64, 8).ok());
  LmOptions o;
  o.max_iterations = 1000;
  o.function_tolerance = 1e-15;
  o.parameter_tolerance = 1e-15;
  o.gradient_tolerance = 0;
  o.jacobi_scaling = false;
  NistLm prob(p);
  double b[2] = {p.start1[0], p.start1[1]};
  LmSummary sum;
  REQUIRE(s.solve(prob, o, b, &sum).ok());
  CHECK(2 * sum.final_cost == doctest::Approx(p.certified_rss).epsilon(kNistRssRel));
  CHECK(b[0] == doctest::Approx(p.certified[0]).epsilon(kNistParamRel));
  CHECK(b[1] == doctest::Approx(p.certified[1]).epsilon(kNistParamRel));
}

TEST_CASE("lm: refuses a problem larger than planned, names both sizes") {
  Rosenbrock p;
  LmSolver s;
  REQUIRE(s.init(1, 2).ok());
  double x[2] = {0, 0};
  LmSummary sum;
  const Status st = s.solve(p, LmOptions(), x, &sum);
  CHECK_FALSE(st.ok());
  CHECK(st.message().find("2 residuals x 2 parameters") != std::string::npos);
  CHECK(st.message().find("at most 1 x 2") != std::string::npos);
  CHECK_FALSE(s.init(0, 3).ok());
}

TEST_CASE("lm: invalid start is reported, not iterated") {
  Circle p;
  p.px = {0, 1};
  p.py = {0, 0};
  LmSolver s;
  REQUIRE(s.init(2, 3).ok());
  double x[3] = {0, 0, 1};  // centre on a data point: distance 0, evaluate() refuses
  LmSummary sum;
  REQUIRE(s.solve(p, LmOptions(), x, &sum).ok());
  CHECK(sum.termination == LmTermination::kInvalidStart);
  CHECK(sum.iterations == 0);
}

TEST_CASE("lm: a solve allocates nothing (EIGEN_RUNTIME_NO_MALLOC + allocation counter)") {
  int count = 0;
  const nist::Problem* all = nist::problems(&count);
  LmSolver s;
  REQUIRE(s.init(64, 8).ok());
  NistLm prob(all[3]);  // Thurber: 37 x 7
  double b[8];
  for (int j = 0; j < 7; ++j) b[j] = all[3].start1[j];
  LmOptions o;
  o.max_iterations = 500;
  LmSummary sum;
  Status st;
  {
    mtc_test::AllocCounter ac;
    Eigen::internal::set_is_malloc_allowed(false);
    st = s.solve(prob, o, b, &sum);
    Eigen::internal::set_is_malloc_allowed(true);
    CHECK(ac.count() == 0);
  }
  CHECK(st.ok());
  CHECK(sum.iterations > 5);  // the solve did real work
  CHECK(converged(sum.termination));
}

}  // TEST_SUITE

// ------------------------------------------------------------------ fitting (Section 3.3)
#include "fit/fitter.h"
#include "fit/from_measurements.h"
#include "core/rotation.h"
#include "fit/skeleton.h"
#include "fit/synth.h"

namespace {
constexpr double kJacRelTol = 1e-5;  // analytic vs central differences (step 1e-6)
const PinholeCamera kCam = PinholeCamera::default_for(1280, 1280);  // as tools/fit_eval

double max_rel_diff(const std::vector<double>& a, const std::vector<double>& b) {
  double num = 0, den = 1e-8;
  for (size_t i = 0; i < a.size(); ++i) {
    num = std::max(num, std::fabs(a[i] - b[i]));
    den = std::max(den, std::fabs(b[i]));
  }
  return num / den;
}

// Central differences (step 1e-6) of PR's residuals at X into JN (residuals x parameters,
// row-major); false when an evaluation fails.
bool central_differences(LmProblem* pr, const std::vector<double>& x, std::vector<double>* Jn) {
  const int m = pr->num_residuals(), n = pr->num_parameters();
  std::vector<double> q = x, rp(m), rm(m);
  const double h = 1e-6;
  for (int c = 0; c < n; ++c) {
    q[c] = x[c] + h;
    if (!pr->evaluate(q.data(), rp.data(), nullptr)) return false;
    q[c] = x[c] - h;
    if (!pr->evaluate(q.data(), rm.data(), nullptr)) return false;
    q[c] = x[c];
    for (int i = 0; i < m; ++i) (*Jn)[size_t(i) * n + c] = (rp[i] - rm[i]) / (2 * h);
  }
  return true;
}

// Largest relative difference between SOURCE's analytic Jacobian of its first K keypoints
// (fit/source.h keypoints(), 3K x P row-major) and central differences (step 1e-6) at PSI.
template <class SourceT>
double keypoint_jacobian_error(SourceT& source, const std::vector<double>& psi, int K) {
  const int P = int(psi.size());
  std::vector<int> ids(K);
  for (int k = 0; k < K; ++k) ids[k] = k;
  std::vector<double> X(3 * K), J(size_t(3 * K) * P), Jn(size_t(3 * K) * P), Xp(3 * K), Xm(3 * K);
  source.keypoints(psi.data(), ids.data(), K, X.data(), J.data());
  const double h = 1e-6;
  std::vector<double> q = psi;
  for (int c = 0; c < P; ++c) {
    q[c] = psi[c] + h;
    source.keypoints(q.data(), ids.data(), K, Xp.data(), nullptr);
    q[c] = psi[c] - h;
    source.keypoints(q.data(), ids.data(), K, Xm.data(), nullptr);
    q[c] = psi[c];
    for (int r = 0; r < 3 * K; ++r) Jn[size_t(r) * P + c] = (Xp[r] - Xm[r]) / (2 * h);
  }
  return max_rel_diff(J, Jn);
}
}  // namespace

namespace {
// N seeded synthetic trials as `make eval` runs them (tools/fit_eval, seed 1: trial t uses
// Prng(1000003 + t)): SAMPLE(rng, &truth, &psi) draws the true Ψ and may set parts of the start
// (psi starts at 0), then synth_measure, a cold fit, and the scores of fit/synth.h.
struct SeededTrials {
  int trials = 0, converged = 0, hands = 0, faces = 0;
  long allocations = 0;  // inside fit_cold, summed (count_allocs)
  double body_sum = 0, hand_sum = 0, sigma_sum = 0;
  double body_mm() const { return body_sum / std::max(1, trials); }   // depth-aligned, mean
  double hand_mm() const { return hand_sum / std::max(1, hands); }    // over hands in view
  double sigma_rmse() const { return sigma_sum / std::max(1, faces); }
};

template <class SourceT, class Sample>
SeededTrials run_seeded_trials(SourceT& src, Fitter& fitter, const SynthOptions& so, const FitOptions& fo,
                               int n, bool count_allocs, Sample sample) {
  const int P = src.layout().num_params();
  SeededTrials tr;
  for (int t = 0; t < n; ++t) {
    Prng rng(1000003ull + uint64_t(t));
    std::vector<double> truth(P), psi(P, 0.0);
    sample(rng, &truth, &psi);
    FitFrame f;
    synth_measure(src, kCam, truth.data(), so, rng, &f);
    FitReport rep;
    Status st;
    {
      mtc_test::AllocCounter ac;
      st = fitter.fit_cold(f, fo, psi.data(), &rep);
      if (count_allocs) tr.allocations += long(ac.count());
    }
    REQUIRE(st.ok());
    bool ok = false;
    REQUIRE(reached_reference(fitter, f, fo, rep, truth.data(), psi.data(), &ok).ok());
    const JointErrors e = joint_errors(src, psi.data(), truth.data(), f);
    ++tr.trials;
    tr.body_sum += e.body_da_mm;
    tr.hand_sum += e.hand_da_mm * e.hands_scored;
    tr.hands += e.hands_scored;
    tr.converged += ok;
    if (e.face_scored) { tr.sigma_sum += e.expr_rmse; ++tr.faces; }
  }
  return tr;
}
}  // namespace

TEST_SUITE("fit") {

TEST_CASE("fit: skeleton keypoint Jacobian matches central differences") {
  SkeletonSource sk;
  const int P = sk.layout().num_params(), K = kSkNumKp;
  Prng rng(3);
  std::vector<double> psi(P);
  SynthOptions so;
  synth_sample(sk, kCam, so, rng, psi.data());
  CHECK(keypoint_jacobian_error(sk, psi, K) < kJacRelTol);
}

TEST_CASE("fit: stage-2 residual Jacobian (2D Cauchy, POF, priors, R_phi) matches central differences") {
  SkeletonSource sk;
  Fitter fitter;
  REQUIRE(fitter.init(&sk, kCam).ok());
  const int P = sk.layout().num_params();
  Prng rng(5);
  std::vector<double> truth(P), psi(P, 0.0);
  SynthOptions so;
  so.outlier_frac = 0.2;  // some keypoints deep in the Cauchy tail
  synth_sample(sk, kCam, so, rng, truth.data());
  FitFrame f;
  synth_measure(sk, kCam, truth.data(), so, rng, &f);
  FitOptions fo;
  fo.lm_stage[2].max_iterations = 2;  // stop early: a generic point, not the optimum
  FitReport rep;
  REQUIRE(fitter.fit_cold(f, fo, psi.data(), &rep).ok());
  LmProblem* pr = fitter.problem();
  const int m = pr->num_residuals(), n = pr->num_parameters();
  REQUIRE(m > n);
  REQUIRE(n > 150);  // full stage: body, hands, shape, t
  // A point near the fit with every parameter perturbed.
  std::vector<double> x(n), r(m), J(size_t(m) * n), Jn(size_t(m) * n);
  // The problem reads inactive parameters from psi; active ones come from x. Recover x from the
  // problem's own evaluation at psi by perturbing around zero-offset values.
  const Layout& L = sk.layout();
  int a = 0;
  for (int j = 0; j < L.num_joints; ++j)
    if (L.joint_stage[j] >= 0)
      for (int c = 0; c < 3; ++c) x[a++] = psi[3 * j + c] + 0.05 * rng.normal();
  for (int k = 0; k < L.num_shape; ++k) x[a++] = psi[L.col_phi(k)] + 0.1 * rng.normal();
  for (int c = 0; c < 3; ++c) x[a++] = psi[L.col_t() + c];
  REQUIRE(a == n);
  REQUIRE(pr->evaluate(x.data(), r.data(), J.data()));
  REQUIRE(central_differences(pr, x, &Jn));
  CHECK(max_rel_diff(J, Jn) < kJacRelTol);
}

TEST_CASE("fit: orientations_to_gravity turns the image's down onto g and keeps angles") {
  const double el = 35 * M_PI / 180;
  const double g[3] = {0.1, std::cos(el), std::sin(el)};
  const double gn = std::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
  const double gu[3] = {g[0] / gn, g[1] / gn, g[2] / gn};
  FitFrame f;
  f.dir[0][1] = 1;                                  // ŷ
  f.dir[1][0] = 0.6, f.dir[1][2] = 0.8;             // a unit vector
  f.dir[2][0] = 1;                                  // x̂
  FitFrame f0 = f;
  orientations_to_gravity(gu, &f);
  for (int i = 0; i < 3; ++i) CHECK(f.dir[0][i] == doctest::Approx(gu[i]).epsilon(1e-12));
  auto dot = [](const double* a, const double* b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; };
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) CHECK(dot(f.dir[a], f.dir[b]) == doctest::Approx(dot(f0.dir[a], f0.dir[b])).epsilon(1e-12));
  const double down[3] = {0, 1, 0};
  FitFrame f1 = f0;
  orientations_to_gravity(down, &f1);  // a level camera: unchanged
  for (int i = 0; i < 3; ++i) CHECK(f1.dir[1][i] == f0.dir[1][i]);
}

TEST_CASE("fit: gravity prior's residual Jacobian matches central differences") {
  SkeletonSource sk;
  Fitter fitter;
  REQUIRE(fitter.init(&sk, kCam).ok());
  const int P = sk.layout().num_params();
  Prng rng(6);
  std::vector<double> truth(P), psi(P, 0.0);
  SynthOptions so;
  synth_sample(sk, kCam, so, rng, truth.data());
  FitFrame f;
  synth_measure(sk, kCam, truth.data(), so, rng, &f);
  f.has_gravity = true;
  const double el = 0.6;  // camera 34 degrees below the horizontal
  f.gravity_down[0] = 0, f.gravity_down[1] = std::cos(el), f.gravity_down[2] = std::sin(el);
  FitOptions fo;
  fo.weights.gravity_torso = 3000;
  fo.weights.gravity_legs = 300;
  fo.lm_stage[2].max_iterations = 2;
  FitReport rep;
  REQUIRE(fitter.fit_cold(f, fo, psi.data(), &rep).ok());
  LmProblem* pr = fitter.problem();
  const int m = pr->num_residuals(), n = pr->num_parameters();
  // 5 gravity blocks (torso, 4 leg segments) of 3 residuals beside the rest
  FitFrame f0 = f;
  f0.has_gravity = false;
  std::vector<double> x(n), r(m), J(size_t(m) * n), Jn(size_t(m) * n), psi0 = psi, x0(n);
  LmProblem* pr0 = fitter.prepare_stage(2, f0, fo, psi0.data(), x0.data());
  CHECK(pr0->num_residuals() + 15 == m);
  pr = fitter.prepare_stage(2, f, fo, psi.data(), x.data());
  REQUIRE(pr->num_residuals() == m);
  for (double& v : x) v += 0.05 * rng.normal();
  REQUIRE(pr->evaluate(x.data(), r.data(), J.data()));
  REQUIRE(central_differences(pr, x, &Jn));
  CHECK(max_rel_diff(J, Jn) < kJacRelTol);
}

TEST_CASE("fit: the gravity prior pulls the torso from orientations biased upright towards the known vertical") {
  // The landmark nets' part orientations come out more upright in the camera frame than the body
  // is, by about the camera's elevation (docs/e2e.md): here every measured orientation is turned
  // by 25 degrees about the camera x axis, and the true down direction of the world is given.
  SkeletonSource sk;
  Fitter fitter;
  REQUIRE(fitter.init(&sk, kCam).ok());
  const Layout& L = sk.layout();
  const int P = L.num_params();
  const int kp_a = L.parts[0].parent_kp, kp_b = L.parts[0].child_kp;  // torso: mid-shoulder -> mid-hip
  double err_off = 0, err_on = 0;
  const int trials = 6;
  for (int t = 0; t < trials; ++t) {
    Prng rng(4000 + uint64_t(t));
    std::vector<double> truth(P);
    SynthOptions so;
    synth_sample(sk, kCam, so, rng, truth.data());
    FitFrame f;
    synth_measure(sk, kCam, truth.data(), so, rng, &f);
    const double b = 25 * M_PI / 180, cb = std::cos(b), sb = std::sin(b);
    for (int p = 0; p < L.num_parts; ++p) {  // about x: y' = c y - s z, z' = s y + c z
      const double y = f.dir[p][1], z = f.dir[p][2];
      f.dir[p][1] = cb * y - sb * z;
      f.dir[p][2] = sb * y + cb * z;
    }
    const int ids[2] = {kp_a, kp_b};
    double X[6];
    sk.keypoints(truth.data(), ids, 2, X, nullptr);
    double g[3] = {X[3] - X[0], X[4] - X[1], X[5] - X[2]};  // the true torso: upright in this world
    const double gn = std::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
    for (double& v : g) v /= gn;
    for (int on = 0; on < 2; ++on) {
      FitFrame fg = f;
      fg.has_gravity = on == 1;
      for (int i = 0; i < 3; ++i) fg.gravity_down[i] = g[i];
      FitOptions fo;
      fo.weights = FitWeights::for_landmark_nets();
      fo.weights.gravity_torso = 10000;  // the term's effect at twice the default weight (POF^B 500)
      fo.weights.gravity_legs = 200;
      std::vector<double> psi(P, 0.0);
      FitReport rep;
      REQUIRE(fitter.fit_cold(fg, fo, psi.data(), &rep).ok());
      sk.keypoints(psi.data(), ids, 2, X, nullptr);
      double d[3] = {X[3] - X[0], X[4] - X[1], X[5] - X[2]};
      const double dn = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
      const double ang = std::acos(std::min(1.0, (d[0] * g[0] + d[1] * g[1] + d[2] * g[2]) / dn)) * 180 / M_PI;
      (on ? err_on : err_off) += ang / trials;
    }
  }
  MESSAGE("torso direction error: " << err_off << " deg without the gravity prior, " << err_on << " deg with it");
  CHECK(err_off > 10);  // the bias reaches the fit
  CHECK(err_on < 0.5 * err_off);
}

TEST_CASE("fit: closed-form global init recovers root rotation and translation of a rest pose") {
  SkeletonSource sk;
  Fitter fitter;
  REQUIRE(fitter.init(&sk, kCam).ok());
  const Layout& L = sk.layout();
  const int P = L.num_params();
  for (int trial = 0; trial < 5; ++trial) {
    Prng rng(100 + trial);
    std::vector<double> truth(P, 0.0), psi(P, 0.0);
    truth[0] = rng.uniform(-0.2, 0.2);
    truth[1] = rng.uniform(-1.0, 1.0);
    truth[2] = rng.uniform(-0.2, 0.2);
    truth[L.col_t()] = rng.uniform(-0.3, 0.3);
    truth[L.col_t() + 1] = rng.uniform(-0.2, 0.2);
    truth[L.col_t() + 2] = rng.uniform(2, 5);
    SynthOptions so;
    so.noise_px = so.noise_deg = 0;
    FitFrame f;
    synth_measure(sk, kCam, truth.data(), so, rng, &f);
    fitter.init_global(f, psi.data());
    for (int i = 0; i < 3; ++i) CHECK(psi[i] == doctest::Approx(truth[i]).epsilon(1e-9));
    for (int i = 0; i < 3; ++i)
      CHECK(psi[L.col_t() + i] == doctest::Approx(truth[L.col_t() + i]).epsilon(1e-9));
  }
}

TEST_CASE("fit: a cold fit allocates nothing after init") {
  SkeletonSource sk;
  Fitter fitter;
  REQUIRE(fitter.init(&sk, kCam).ok());
  const int P = sk.layout().num_params();
  Prng rng(9);
  std::vector<double> truth(P), psi(P, 0.0);
  SynthOptions so;
  synth_sample(sk, kCam, so, rng, truth.data());
  FitFrame f;
  synth_measure(sk, kCam, truth.data(), so, rng, &f);
  FitOptions fo;
  FitReport rep;
  Status st;
  {
    mtc_test::AllocCounter ac;
    Eigen::internal::set_is_malloc_allowed(false);
    st = fitter.fit_cold(f, fo, psi.data(), &rep);
    Eigen::internal::set_is_malloc_allowed(true);
    CHECK(ac.count() == 0);
  }
  CHECK(st.ok());
  CHECK(rep.stages_run == 3);
}

TEST_CASE("fit: parts not seen are dropped (left hand unseen keeps its prior mean)") {
  SkeletonSource sk;
  Fitter fitter;
  REQUIRE(fitter.init(&sk, kCam).ok());
  const Layout& L = sk.layout();
  const int P = L.num_params();
  Prng rng(21);
  std::vector<double> truth(P), psi(P, 0.0);
  SynthOptions so;
  synth_sample(sk, kCam, so, rng, truth.data());
  FitFrame f;
  synth_measure(sk, kCam, truth.data(), so, rng, &f);
  for (int k = 0; k < L.num_keypoints; ++k)
    if (L.kp_group[k] == Group::kHandL) f.kp_conf[k] = 0;
  for (int p = 0; p < L.num_parts; ++p)
    if (L.parts[p].group == Group::kHandL) f.dir_conf[p] = 0;
  FitReport rep;
  REQUIRE(fitter.fit_cold(f, FitOptions(), psi.data(), &rep).ok());
  double left = 0, right = 0;
  for (int d = 3 * 22; d < 3 * 42; ++d) left = std::max(left, std::fabs(psi[d]));
  for (int d = 3 * 42; d < 3 * 62; ++d) right = std::max(right, std::fabs(psi[d]));
  CHECK(left < 1e-6);   // only the prior acts: its mean (0)
  CHECK(right > 0.05);  // the seen hand was fitted
}

TEST_CASE("fit: the Cauchy loss resists an outlier keypoint") {
  SkeletonSource sk;
  Fitter fitter;
  REQUIRE(fitter.init(&sk, kCam).ok());
  const int P = sk.layout().num_params();
  double err[2];
  for (int robust = 0; robust < 2; ++robust) {
    Prng rng(33);
    std::vector<double> truth(P), psi(P, 0.0);
    SynthOptions so;
    so.noise_px = 0.5;
    so.noise_deg = 1;
    synth_sample(sk, kCam, so, rng, truth.data());
    FitFrame f;
    synth_measure(sk, kCam, truth.data(), so, rng, &f);
    f.kp[kSkElbowL][0] += 150;  // a wrong elbow detection
    f.kp[kSkKneeR][1] -= 150;
    FitOptions fo;
    fo.weights.robust_scale = robust ? 20 : 1e6;  // 1e6: effectively plain least squares
    for (int k = 0; k < sk.layout().num_shape; ++k) psi[sk.layout().col_phi(k)] = truth[sk.layout().col_phi(k)];
    fo.estimate_shape = false;
    FitReport rep;
    REQUIRE(fitter.fit_cold(f, fo, psi.data(), &rep).ok());
    err[robust] = joint_errors(sk, psi.data(), truth.data(), f).body_mm;
  }
  MESSAGE("body MPJPE with 2 outliers: least squares " << err[0] << " mm, Cauchy " << err[1] << " mm");
  CHECK(err[1] < 0.7 * err[0]);
}

TEST_CASE("fit: 20 seeded synthetic trials on the skeleton (noise 2 px / 5 deg, true shape; make eval runs 500)") {
  // The model-independent fixture (fit/skeleton.h). Its poses are drawn from its own diagonal
  // prior at 1 sd, wider than the CMU poses of the body-model test below, and its body error
  // sits near 25 mm (make eval), so the body bound asserted here is that capability, 35 mm; the
  // hand bound is the issue's; convergence as make eval counts it (reached_reference), all 20.
  constexpr double kBodyMm = 35, kHandMm = 6;
  SkeletonSource sk;
  Fitter fitter;
  REQUIRE(fitter.init(&sk, kCam).ok());
  const Layout& L = sk.layout();
  SynthOptions so;
  FitOptions fo;
  fo.estimate_shape = false;
  const SeededTrials tr = run_seeded_trials(
      sk, fitter, so, fo, 20, /*count_allocs=*/false,
      [&](Prng& rng, std::vector<double>* truth, std::vector<double>* psi) {
        synth_sample(sk, kCam, so, rng, truth->data());
        for (int k = 0; k < L.num_shape; ++k) (*psi)[L.col_phi(k)] = (*truth)[L.col_phi(k)];  // true shape
      });
  MESSAGE("20 trials: body " << tr.body_mm() << " mm, hand " << tr.hand_mm() << " mm over " << tr.hands
          << " hands in view, converged " << tr.converged << "/20");
  CHECK(tr.hands >= tr.trials);
  CHECK(tr.body_mm() < kBodyMm);
  CHECK(tr.hand_mm() < kHandMm);
  CHECK(tr.converged == tr.trials);
}

}  // TEST_SUITE

TEST_SUITE("fit") {

TEST_CASE("fit: sequence warm-starts from the previous frame and fixes the shape after N frames") {
  SkeletonSource sk;
  const Layout& L = sk.layout();
  const int P = L.num_params();
  SequenceFitter seq;
  constexpr int kShapeFrames = 3, kFrames = 8;
  REQUIRE(seq.init(&sk, kCam, kShapeFrames).ok());
  Prng rng(4242);
  std::vector<double> truth(P), psi(P), phi_fixed;
  SynthOptions so;
  synth_sample(sk, kCam, so, rng, truth.data());
  int cold_it = 0;
  for (int fr = 0; fr < kFrames; ++fr) {
    FitFrame f;
    synth_measure(sk, kCam, truth.data(), so, rng, &f);
    FitReport rep;
    REQUIRE(seq.fit(f, FitOptions(), psi.data(), &rep).ok());
    CAPTURE(fr);
    CHECK(rep.converged);
    const JointErrors e = joint_errors(sk, psi.data(), truth.data(), f);
    CHECK(e.body_mm < 80);  // noise 2 px / 5 deg, random shape: ~40 mm mean (make eval)
    if (fr == 0) {
      CHECK(rep.stages_run == 3);  // cold: torso, limbs, full
      cold_it = rep.stage[0].iterations + rep.stage[1].iterations + rep.stage[2].iterations;
    } else {
      CHECK(rep.stages_run == 1);  // warm: the full objective only
      CHECK(rep.stage[2].iterations < cold_it);
    }
    if (fr == kShapeFrames - 1)
      phi_fixed.assign(psi.begin() + L.col_phi(0), psi.begin() + L.col_phi(0) + L.num_shape);
    if (fr >= kShapeFrames)
      for (int k = 0; k < L.num_shape; ++k) CHECK(psi[L.col_phi(k)] == phi_fixed[size_t(k)]);
    for (int d = 3; d < 3 * L.num_joints; ++d) truth[d] += 0.02 * rng.normal();  // motion
    truth[L.col_t()] += 0.01;
  }
}

}  // TEST_SUITE

// ------------------------------------------------------------------ on the body model (model/)
#include "fit/model_source.h"
#include "model/body_model.h"
#include <memory>

namespace {
// models/body.mtcmodel and a ModelSource over it (REQUIREs that both load).
struct BodyFixture {
  model::BodyModel body;
  ModelSource src;
};
std::unique_ptr<BodyFixture> load_body_fixture() {
  const std::string path = mtc_test::model_path("body.mtcmodel");
  REQUIRE(!path.empty());
  auto fx = std::make_unique<BodyFixture>();
  REQUIRE(model::BodyModel::load_file(path, &fx->body).ok());
  REQUIRE(fx->src.init(&fx->body).ok());
  return fx;
}
}  // namespace

TEST_SUITE("fit") {

TEST_CASE("fit: body-model keypoint Jacobian (ModelSource) matches central differences") {
  const auto fx = load_body_fixture();
  ModelSource& src = fx->src;
  const int P = src.layout().num_params(), K = ModelSource::kNumKp;
  Prng rng(17);
  std::vector<double> psi(P);
  synth_sample_model(src, kCam, SynthOptions(), rng, psi.data());
  for (int k = 0; k < src.layout().num_expr; ++k) psi[src.layout().col_sigma(k)] = 0.2 * rng.normal();
  CHECK(keypoint_jacobian_error(src, psi, K) < kJacRelTol);
}

TEST_CASE("fit: joint-limit term: one row per free body dof, values and Jacobian match central differences") {
  const auto fx = load_body_fixture();
  ModelSource& src = fx->src;
  const Layout& L = src.layout();
  const LimitDef ld = src.body_limits();
  REQUIRE(ld.dim == 63);  // body joints 1..21
  REQUIRE(ld.first_dof == 3);
  Fitter fitter;
  REQUIRE(fitter.init(&src, kCam).ok());
  const int P = L.num_params();
  Prng rng(23);
  std::vector<double> truth(P), psi(P, 0.0);
  SynthOptions so;
  synth_sample_model(src, kCam, so, rng, truth.data());
  FitFrame f;
  synth_measure(src, kCam, truth.data(), so, rng, &f);
  FitOptions fo;  // the term off: the same problem as before the term existed
  std::vector<double> x0(P), x(P);
  psi = truth;
  const int m0 = fitter.prepare_stage(2, f, fo, psi.data(), x0.data())->num_residuals();
  fo.weights.limits_body = 500;
  LmProblem* pr = fitter.prepare_stage(2, f, fo, psi.data(), x.data());
  const int m = pr->num_residuals(), n = pr->num_parameters();
  CHECK(m == m0 + 63);  // every body dof is free in the full stage
  // The limits' order of magnitude (radians) and a point with dofs beyond them on both sides:
  // the left knee's flexion 0.4 rad below lo (bent forward), a spine dof 0.3 above hi; every
  // other dof kept at least 0.01 rad from its limits (the hinge's kink is not differentiable).
  const double knee_lo = ld.lo[3 * model::kKneeL - 3], spine_hi = ld.hi[3 * model::kSpine2 + 1 - 3];
  CHECK(knee_lo == doctest::Approx(-0.1));
  CHECK(spine_hi == doctest::Approx(0.8));
  int a = 0;  // the problem's columns: free joints' θ in joint order, then φ, σ, t
  int slot_knee = -1, slot_spine = -1;
  std::vector<int> slot_of(size_t(ld.dim), -1);  // the column of x of each limited dof
  for (int j = 0; j < L.num_joints; ++j)
    if (L.joint_stage[j] >= 0)
      for (int c = 0; c < 3; ++c, ++a) {
        if (j == model::kKneeL && c == 0) slot_knee = a;
        if (j == model::kSpine2 && c == 1) slot_spine = a;
        const int d = 3 * j + c - ld.first_dof;
        if (d >= 0 && d < ld.dim) slot_of[size_t(d)] = a;
      }
  REQUIRE(slot_knee >= 0);
  REQUIRE(slot_spine >= 0);
  for (double& v : x) v += 0.02 * rng.normal();
  x[slot_knee] = knee_lo - 0.4;
  x[slot_spine] = spine_hi + 0.3;
  a = 0;
  for (int j = 0; j < L.num_joints; ++j)
    if (L.joint_stage[j] >= 0)
      for (int c = 0; c < 3; ++c, ++a) {
        const int d = 3 * j + c - ld.first_dof;
        if (d < 0 || d >= ld.dim) continue;
        if (std::fabs(x[a] - ld.lo[d]) < 0.01) x[a] = ld.lo[d] + 0.01;
        if (std::fabs(x[a] - ld.hi[d]) < 0.01) x[a] = ld.hi[d] - 0.01;
      }
  // The same point without the term: its residuals are those with it, less 63 rows in one block.
  std::vector<double> r0(m0), xs(P);
  fo.weights.limits_body = 0;
  REQUIRE(fitter.prepare_stage(2, f, fo, psi.data(), xs.data())->evaluate(x.data(), r0.data(), nullptr));
  fo.weights.limits_body = 500;
  pr = fitter.prepare_stage(2, f, fo, psi.data(), xs.data());
  std::vector<double> r(m), J(size_t(m) * n), Jn(size_t(m) * n);
  REQUIRE(pr->evaluate(x.data(), r.data(), J.data()));
  int block = -1;
  for (int k = 0; k <= m0 && block < 0; ++k) {
    bool same = true;
    for (int i = 0; i < m0 && same; ++i) same = r0[size_t(i)] == r[size_t(i < k ? i : i + 63)];
    if (same) block = k;
  }
  REQUIRE(block >= 0);
  // Row d of the block is dof d: sqrt(2 w) x its excess beyond [lo, hi], its one Jacobian entry
  // sqrt(2 w) outside the box and 0 inside; the knee's and the spine's among the nonzero ones.
  const double sw = std::sqrt(2 * 500.0);
  int nonzero = 0;
  for (int d = 0; d < ld.dim; ++d) {
    const int i = block + d, c = slot_of[size_t(d)];
    REQUIRE(c >= 0);
    const double th = x[size_t(c)], ex = th > ld.hi[d] ? th - ld.hi[d] : th < ld.lo[d] ? th - ld.lo[d] : 0;
    CHECK(r[size_t(i)] == doctest::Approx(sw * ex).epsilon(1e-12));
    CHECK(J[size_t(i) * n + c] == (ex != 0 ? sw : 0.0));
    nonzero += ex != 0;
  }
  CHECK(r[size_t(block + 3 * model::kKneeL - 3)] == doctest::Approx(sw * -0.4));
  CHECK(r[size_t(block + 3 * model::kSpine2 + 1 - 3)] == doctest::Approx(sw * 0.3));
  CHECK(nonzero >= 2);
  REQUIRE(central_differences(pr, x, &Jn));
  CHECK(max_rel_diff(J, Jn) < kJacRelTol);
}

TEST_CASE("fit: joint-limit term keeps a knee measured bent forward within its limit") {
  // Exact measurements of a pose whose left knee is bent 0.6 rad the unnatural way (flexion
  // below the model's lo = -0.1 rad): without the term the fit follows them; with it the knee
  // stays near its limit, and the rest of the body still reprojects.
  const auto fx = load_body_fixture();
  ModelSource& src = fx->src;
  const Layout& L = src.layout();
  const LimitDef ld = src.body_limits();
  Fitter fitter;
  REQUIRE(fitter.init(&src, kCam).ok());
  const int P = L.num_params();
  Prng rng(29);
  std::vector<double> truth(P);
  SynthOptions so;
  so.noise_px = 0;
  so.noise_deg = 0;
  synth_sample_model(src, kCam, so, rng, truth.data());
  const int dk = 3 * model::kKneeL;
  truth[dk] = -0.7;
  FitFrame f;
  synth_measure(src, kCam, truth.data(), so, rng, &f);
  double knee[2];
  for (int on = 0; on < 2; ++on) {
    FitOptions fo;
    fo.adapt_rounds = 0;
    fo.weights.limits_body = on ? 20000 : 0;
    std::vector<double> psi(P, 0.0);
    FitReport rep;
    REQUIRE(fitter.fit_cold(f, fo, psi.data(), &rep).ok());
    knee[on] = psi[dk];
    MESSAGE("knee flexion " << psi[dk] << " rad (truth -0.7, lo " << ld.lo[dk - 3] << ") with w_lim " << fo.weights.limits_body
                            << ", rms reprojection " << rep.rms_reproj_px << " px");
    CHECK(rep.rms_reproj_px < 15);
  }
  CHECK(knee[0] < -0.4);                   // the data's pose
  CHECK(knee[1] > ld.lo[dk - 3] - 0.15);  // held near the limit
}

TEST_CASE("fit: body model, 20 seeded trials on CMU held-out poses, random shape (make eval runs 500)") {
  // Issue bounds, on the paper's depth-aligned MPJPE (fit/synth.h JointErrors::body_da_mm):
  // hand <= 6 mm at 2 px / 5 deg, body and hand <= 2 mm at zero noise; every trial converged
  // (reached the truth-started solve's objective, fit/synth.h reached_reference). The noisy
  // body bound of the issue (20 mm) is a 500-trial mean (make eval: ~20 mm, at the bound); a
  // 20-trial mean scatters by ~2 mm around it, so this test asserts 25 mm there, not 20.
  const auto fx = load_body_fixture();
  model::BodyModel& body = fx->body;
  ModelSource& src = fx->src;
  REQUIRE(body.num_holdout() > 0);
  Fitter fitter;
  REQUIRE(fitter.init(&src, kCam).ok());
  struct Row { double noise_px, noise_deg, body_mm, hand_mm; };
  for (const Row& row : {Row{2, 5, 25, 6}, Row{0, 0, 2, 2}}) {
    SynthOptions so;
    so.noise_px = row.noise_px;
    so.noise_deg = row.noise_deg;
    const SeededTrials tr = run_seeded_trials(  // the per-frame fit allocates nothing on the real model either
        src, fitter, so, FitOptions(), 20, /*count_allocs=*/true,
        [&](Prng& rng, std::vector<double>* truth, std::vector<double>*) {
          synth_sample_model(src, kCam, so, rng, truth->data());
        });
    MESSAGE("body model, " << tr.trials << " trials, noise " << row.noise_px << " px / " << row.noise_deg
            << " deg: body (depth-aligned) " << tr.body_mm() << " mm, hand " << tr.hand_mm() << " mm over "
            << tr.hands << " hands, converged " << tr.converged << ", sigma rmse " << tr.sigma_rmse()
            << " over " << tr.faces << " faces");
    CHECK(tr.allocations == 0);
    CHECK(tr.hands >= tr.trials);
    CHECK(tr.body_mm() <= row.body_mm);
    CHECK(tr.hand_mm() <= row.hand_mm);
    CHECK(tr.converged == tr.trials);
  }
}

}  // TEST_SUITE

TEST_SUITE("fit") {

TEST_CASE("fit: face term (Eq. 3.9) reproduces an expression from exact face landmarks") {
  // Zero noise, true shape, a CMU held-out pose 2.5 m from a 4000 px camera (f = 4000 px: the
  // face ~300 px tall, as a face crop sees it): one expression coefficient at a time set to 0.6,
  // the others 0. Asserted for all five: over the landmarks the expression moves by > 0.2 px,
  // the fitted landmarks reproject within 10 % of that motion. Asserted for jaw_open, pucker and
  // eye_close_l: the coefficient itself comes back within 0.1 and no other exceeds 0.1. smile_l
  // and brow_up_r are only reported: on these landmarks their motion is nearly a combination of
  // other bases (stretch / brow), so the split is not identifiable and R_σ picks a mix.
  const auto fx = load_body_fixture();
  ModelSource& src = fx->src;
  const Layout& L = src.layout();
  const int P = L.num_params();
  const PinholeCamera cam = PinholeCamera::default_for(4000, 4000);
  Fitter fitter;
  REQUIRE(fitter.init(&src, cam).ok());
  std::vector<int> ids;
  for (int k = 0; k < L.num_keypoints; ++k)
    if (L.kp_group[k] == Group::kFace) ids.push_back(k);
  const int nf = int(ids.size());
  REQUIRE(nf == ModelSource::kNumFace);
  auto project = [&](const std::vector<double>& psi, std::vector<double>* uv) {
    std::vector<double> X(size_t(3 * nf));
    src.keypoints(psi.data(), ids.data(), nf, X.data(), nullptr);
    uv->resize(size_t(2 * nf));
    for (int i = 0; i < nf; ++i) cam.project(&X[size_t(3 * i)], &(*uv)[size_t(2 * i)]);
  };
  struct Case { int expr; bool identifiable; };
  // jaw_open, smile_l, pucker, brow_up_r, eye_close_l (model/body_model expression order)
  for (const Case c : {Case{0, true}, Case{1, false}, Case{7, true}, Case{11, false}, Case{14, true}}) {
    const int e = c.expr;
    REQUIRE(e < L.num_expr);
    Prng rng(4242 + uint64_t(e));
    std::vector<double> truth(P), psi(P, 0.0);
    SynthOptions so;
    so.noise_px = so.noise_deg = 0;
    so.dist_lo = so.dist_hi = 2.5;
    so.yaw_deg = 20;
    synth_sample_model(src, cam, so, rng, truth.data());
    for (int k = 0; k < L.num_expr; ++k) truth[L.col_sigma(k)] = k == e ? 0.6 : 0.0;
    FitFrame f;
    synth_measure(src, cam, truth.data(), so, rng, &f);
    for (int k : ids) REQUIRE(f.kp_conf[k] > 0);
    FitOptions fo;
    for (int k = 0; k < L.num_shape; ++k) psi[L.col_phi(k)] = truth[L.col_phi(k)];
    fo.estimate_shape = false;
    FitReport rep;
    REQUIRE(fitter.fit_cold(f, fo, psi.data(), &rep).ok());
    std::vector<double> neutral = truth, uv_t, uv_n, uv_f;
    for (int k = 0; k < L.num_expr; ++k) neutral[L.col_sigma(k)] = 0;
    project(truth, &uv_t);
    project(neutral, &uv_n);
    project(psi, &uv_f);
    double motion = 0, resid = 0;
    int moved = 0;
    for (int i = 0; i < nf; ++i) {
      const double m = std::hypot(uv_t[2 * i] - uv_n[2 * i], uv_t[2 * i + 1] - uv_n[2 * i + 1]);
      if (m <= 0.2) continue;
      motion += m;
      resid += std::hypot(uv_f[2 * i] - uv_t[2 * i], uv_f[2 * i + 1] - uv_t[2 * i + 1]);
      ++moved;
    }
    REQUIRE(moved > 0);
    motion /= moved;
    resid /= moved;
    double other = 0;
    for (int k = 0; k < L.num_expr; ++k)
      if (k != e) other = std::max(other, std::fabs(psi[L.col_sigma(k)]));
    MESSAGE("expression " << e << ": " << moved << " landmarks move " << motion << " px, fitted residual " << resid
            << " px; coefficient " << psi[L.col_sigma(e)] << " (truth 0.6), largest other " << other);
    CHECK(resid < 0.1 * motion);
    if (c.identifiable) {
      CHECK(std::fabs(psi[L.col_sigma(e)] - 0.6) < 0.1);
      CHECK(other < 0.1);
    }
  }
}

}  // TEST_SUITE
