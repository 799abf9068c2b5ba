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
// The number of leading entries of V[0..n) that are ±0 (== 0.0), four at a time: a double is ±0
// iff its bits without the sign are all zero.
int leading_zeros(const double* v, int n) {
  int f = 0;
  for (; f + 4 <= n; f += 4) {
    uint64_t u[4];
    std::memcpy(u, v + f, sizeof(u));
    if (((u[0] | u[1] | u[2] | u[3]) << 1) != 0) break;
  }
  while (f < n && v[f] == 0.0) ++f;
  return f;
}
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
  mem_pages_.release();
  std::free(nz_);
  jac_mem_.release();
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
  const int64_t total = 2 * m + 3 * n * n + 7 * n;
  // zero pages (core/zero_pages.h): a problem with fewer unknowns than planned writes, and so
  // maps, only the part of A, M and the vectors its n uses
  mem_ = mem_pages_.allocate(size_t(total)) ? mem_pages_.data() : nullptr;
  if (mem_ && !jac_mem_.allocate(size_t(2 * jac))) {
    mem_pages_.release();
    mem_ = nullptr;
  }
  // nz_: scratch / the envelope's first columns (n), then envelope_columns' start (n + 1) and rows
  // (the first columns of a dense-Jacobian problem after them: nz_ is normal_equations' scratch)
  nz_ = static_cast<int*>(std::malloc(sizeof(int) * size_t(3 * n + 1 + n * (n - 1) / 2)));
  if (!mem_ || !nz_) {
    release();
    return Status::Errorf("LmSolver::init: cannot allocate %lld doubles", (long long)total);
  }
  double* p = mem_;
  r_ = p; p += m;
  r_try_ = p; p += m;
  J_ = jac ? jac_mem_.data() : nullptr;
  J_try_ = jac ? jac_mem_.data() + jac : nullptr;
  A_ = p; p += n * n;
  M_ = p; p += n * n;
  g_ = p; p += n;
  gs_ = p; p += n;
  d_ = p; p += n;
  h_ = p; p += n;
  x_try_ = p; p += n;
  A_try_ = p; p += n * n;
  g_try_ = p; p += n;
  col_start_ = nz_ + n;
  col_rows_ = col_start_ + n + 1;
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

namespace {

// The pivot of row j from D = M_jj − |L_j,0:j|² (the squared norm summed by the caller, in Eigen's
// order): L_jj = sqrt(D) into *LJJ and 1 / L_jj into *INV; false, nothing written, when D is not
// positive and finite (M is not positive definite). Every factorisation below takes its pivots here.
inline bool store_pivot(double d, double* ljj, double* inv) {
  if (!(d > 0.0) || !std::isfinite(d)) return false;
  const double l = std::sqrt(d);
  *ljj = l;
  *inv = 1.0 / l;
  return true;
}

#define LM_UNROLL _Pragma("GCC unroll 4")  // the loops over a row group's R <= 3 rows, written out

// Eigen 3.4's dot product of two unaligned maps (CVec(a, len).dot(CVec(b, len)), squaredNorm with
// a = b), written out for R rows against the same B so that they share its loads: its redux over
// SSE2 packets of two (lm.cpp is compiled without -mavx) adds the products in this order —
// len < 2: the one product (0 when empty); else two packet sums s0 (elements 4k, 4k+1) and s1
// (4k+2, 4k+3) while four fit, s0 + s1, s0 + the packet at (len & ~3) when len & 2, the two halves
// of s0, then the odd last product. tests/test_fit.cpp compares it with Eigen's bit for bit.
template <int R>
__attribute__((always_inline)) inline void dots_eigen_order(const double* const* a, const double* b, int len, double* out) {
  if (len < 2) {
    LM_UNROLL for (int r = 0; r < R; ++r) out[r] = len == 0 ? 0.0 : a[r][0] * b[0];
    return;
  }
  const int e1 = len & ~1, e2 = len & ~3;
  V2 s0[R];
  const V2 b0 = ld2(b);
  LM_UNROLL for (int r = 0; r < R; ++r) s0[r] = ld2(a[r]) * b0;
  if (e1 > 2) {
    V2 s1[R];
    const V2 b1 = ld2(b + 2);
    LM_UNROLL for (int r = 0; r < R; ++r) s1[r] = ld2(a[r] + 2) * b1;
    for (int k = 4; k < e2; k += 4) {
      const V2 bk = ld2(b + k), bk2 = ld2(b + k + 2);
      LM_UNROLL for (int r = 0; r < R; ++r) {
        s0[r] += ld2(a[r] + k) * bk;
        s1[r] += ld2(a[r] + k + 2) * bk2;
      }
    }
    LM_UNROLL for (int r = 0; r < R; ++r) s0[r] += s1[r];
    if (e1 > e2) {
      const V2 bk = ld2(b + e2);
      LM_UNROLL for (int r = 0; r < R; ++r) s0[r] += ld2(a[r] + e2) * bk;
    }
  }
  LM_UNROLL for (int r = 0; r < R; ++r) {
    double s = s0[r][0] + s0[r][1];
    if (len & 1) s += a[r][len - 1] * b[len - 1];
    out[r] = s;
  }
}

// Rows [i0, i0 + R) of the factor (all with first column FI) at the columns [j0, j1), j1 <= i0:
// L_ij = (M_ij − L_i,f:j · L_j,f:j) / L_jj, f = max(FI, f_j), the R rows in step (each entry the
// expression of the row-by-row loop).
template <int R>
inline void envelope_rows(double* M, int n, const int* first, const double* inv, int i0, int fi, int j0, int j1) {
  double* Mi[R];
  LM_UNROLL for (int r = 0; r < R; ++r) Mi[r] = M + int64_t(i0 + r) * n;
  for (int j = std::max(fi, j0); j < j1; ++j) {
    const double* Mj = M + int64_t(j) * n;
    const int f = std::max(fi, first[j]);
    const double* a[R];
    LM_UNROLL for (int r = 0; r < R; ++r) a[r] = Mi[r] + f;
    double d[R];
    dots_eigen_order<R>(a, Mj + f, j - f, d);
    LM_UNROLL for (int r = 0; r < R; ++r) Mi[r][j] = (Mi[r][j] - d[r]) * inv[j];
  }
}

// Rows [r0, r1) of the factorisation from column J0 on (the entries left of J0 already formed), up
// to column JEND (JEND < 0: each row complete, with its pivot; false when a pivot is not positive).
// Rows go in groups of up to 3 with the same first
// column (a joint's 3 unknowns in stage 3): the group's columns left of its first row in step
// (one load of row j for the 3), then its rows one by one (the entries between the group's rows
// in step for the rows below), each entry and pivot the expression of the plain row-by-row loop.
bool envelope_range(double* M, int n, const int* first, double* inv, int r0, int r1, int j0, int jend) {
  const auto block = [&](int i, int g, int j0, int j1) {
    const int fi = first[i];
    if (g == 3) envelope_rows<3>(M, n, first, inv, i, fi, j0, j1);
    else if (g == 2) envelope_rows<2>(M, n, first, inv, i, fi, j0, j1);
    else envelope_rows<1>(M, n, first, inv, i, fi, j0, j1);
  };
  int i = r0;
  while (i < r1) {
    int g = 1;
    while (g < 3 && i + g < r1 && first[i + g] == first[i]) ++g;
    if (jend >= 0) {
      block(i, g, j0, jend);
      i += g;
      continue;
    }
    block(i, g, j0, i);
    for (int r = 0; r < g; ++r) {
      const int ii = i + r;
      double* Mi = M + int64_t(ii) * n;
      const int fi = first[ii];
      const double* a[1] = {Mi + fi};
      double d;
      dots_eigen_order<1>(a, Mi + fi, ii - fi, &d);
      if (!store_pivot(Mi[ii] - d, Mi + ii, inv + ii)) return false;
      if (r + 1 < g) block(ii + 1, g - r - 1, ii, ii + 1);  // column ii of the group's rows below
    }
    i += g;
  }
  return true;
}

#undef LM_UNROLL

// dots_eigen_order<1>(A, B, LEN) when every product below K0 (a multiple of 4) is an exact zero
// (A or B zero there): Eigen's two packet sums start at K0's chunk of four instead of 0. Each
// lane then holds the same additions less some of ±0, and x + ±0 = x for x != 0, so the result
// has the same bits, but for the sign a zero result may take.
inline double dot_eigen_order_from(const double* a, const double* b, int len, int k0) {
  const int e1 = len & ~1, e2 = len & ~3;
  if (k0 < 4 || e1 <= 2) {
    double d;
    const double* aa[1] = {a};
    dots_eigen_order<1>(aa, b, len, &d);
    return d;
  }
  V2 s0;
  if (k0 < e2) {
    s0 = ld2(a + k0) * ld2(b + k0);
    V2 s1 = ld2(a + k0 + 2) * ld2(b + k0 + 2);
    for (int k = k0 + 4; k < e2; k += 4) {
      s0 += ld2(a + k) * ld2(b + k);
      s1 += ld2(a + k + 2) * ld2(b + k + 2);
    }
    s0 += s1;
  } else {
    s0 = V2{0.0, 0.0};
  }
  if (e1 > e2) s0 += ld2(a + e2) * ld2(b + e2);
  double d = s0[0] + s0[1];
  if (len & 1) d += a[len - 1] * b[len - 1];
  return d;
}

// The row-oriented (Cholesky–Crout) loop of both cholesky_inplace: column by column, the pivot
// (store_pivot, its squared norm |L_j,0:j|² as Eigen's squaredNorm) and then L_ij = (M_ij −
// DOT(Mi, Mj, i, j)) / L_jj below it, DOT(Mi, Mj, i, j) being L_i,0:j · L_j,0:j (Mi, Mj: rows i, j).
template <class Dot>
inline bool crout_inplace(double* M, int n, Dot dot) {
  for (int j = 0; j < n; ++j) {
    double* Mj = M + int64_t(j) * n;
    double inv;
    if (!store_pivot(Mj[j] - CVec(Mj, j).squaredNorm(), Mj + j, &inv)) return false;
    for (int i = j + 1; i < n; ++i) {
      double* Mi = M + int64_t(i) * n;
      Mi[j] = (Mi[j] - dot(Mi, Mj, i, j)) * inv;
    }
  }
  return true;
}

// A row S in (0, T) such that every row in [S, T) has its first column >= S (rows [S, T) then
// need nothing of rows [0, S), nor do the trailing rows' columns [S, T) need columns < S: stage 3's
// envelope, its joints in post-order, splits between subtrees), the one that balances the two
// sides' estimated work best; 0 when there is none or the better side would still carry more
// than 3/4 of it. Row k is estimated at w_k = (k − f_k)(k − f_k) / 2 + (n − T)(k − f_k) (its own
// dot products plus those of the trailing rows in column k). Depends on FIRST, n and T only.
int independent_split(const int* first, int n, int T) {
  if (T < 2) return 0;
  double total = 0;
  for (int k = 0; k < T; ++k) {
    const double e = k - first[k];
    total += e * (0.5 * e + (n - T)) + 1.0;
  }
  int best = 0;
  double best_gap = 0.5 * total;  // accepted: |left − right| < total / 2 (each side <= 3/4)
  int min_first = T;  // min first[k] over k in [S, T), built from the top down below
  // Walk S from T − 1 down to 1, with the work above S: right = total − left(S).
  double right = 0;
  for (int S = T - 1; S >= 1; --S) {
    const double e = S - first[S];
    right += e * (0.5 * e + (n - T)) + 1.0;
    min_first = std::min(min_first, first[S]);
    if (min_first < S) continue;
    const double gap = std::abs((total - right) - right);
    if (gap < best_gap) best_gap = gap, best = S;
  }
  return best;
}

}  // namespace

// With f_i the first nonzero column of row i (lower triangle), L_ij = 0 for j < f_i (the factor
// stays inside the envelope), so the dot products run over [max(f_i, f_j), j). Row by row (row i
// needs rows f_i..i-1 only): every entry is the same expression as in the column-by-column loop,
// without its scan over the rows that do not reach column j; rows with the same first column go
// in step (envelope_range).
// With POOL: the trailing rows whose envelope spans half the matrix or more (stage 3: the spine,
// root and t, most of the work) are formed left of the first of them (column T) on the pool, two
// halves of those rows as two tasks (each entry needs rows < T and its own row's earlier entries
// only), then their T.. part and pivots in order. When rows [0, T) split at a row S that no row
// of [S, T) reaches left of (independent_split; stage 3: between two subtrees of the skeleton),
// the one job's two tasks are instead rows [0, S) + the trailing rows' columns [0, S), and rows
// [S, T) + their columns [S, T): the rows before T are formed side by side too (24.4
// vs 27.7 us per factorisation on 2 threads, mean of 3 alternated bench runs). Every entry is the
// same expression either way.
bool cholesky_envelope_inplace(double* M, int n, int* first, double* inv, ThreadPool* pool, bool first_known) {
  if (!first_known)
    for (int i = 0; i < n; ++i) first[i] = leading_zeros(M + int64_t(i) * n, i);
  int T = n;  // the trailing rows [T, n) with i − f_i >= n / 2 (so f_i < T)
  while (T > 1 && (T - 1) - first[T - 1] >= n / 2) --T;
  const bool split = pool && pool->size() > 1 && n - T >= 4;
  if (!split) return envelope_range(M, n, first, inv, 0, n, 0, -1);
  const int S = independent_split(first, n, T);
  if (S > 0) {
    // Rows [S, T) reach no column left of S: rows [0, S) with the trailing rows' columns [0, S)
    // (task 0) and rows [S, T) with the trailing rows' columns [S, T) (task 1) read disjoint
    // entries, so they are formed side by side; then the trailing rows' T.. part and pivots.
    int ok[2] = {1, 1};
    pool->parallel_for(2, [&](int t) {
      const int r0 = t == 0 ? 0 : S, r1 = t == 0 ? S : T;
      ok[t] = envelope_range(M, n, first, inv, r0, r1, 0, -1) ? 1 : 0;
      if (ok[t]) envelope_range(M, n, first, inv, T, n, r0, r1);
    });
    if (!ok[0] || !ok[1]) return false;
    return envelope_range(M, n, first, inv, T, n, T, -1);
  }
  if (!envelope_range(M, n, first, inv, 0, T, 0, -1)) return false;
  const int mid = T + (n - T) / 2;
  pool->parallel_for(2, [&](int t) {
    if (t == 0) envelope_range(M, n, first, inv, T, mid, 0, T);
    else envelope_range(M, n, first, inv, mid, n, 0, T);
  });
  return envelope_range(M, n, first, inv, T, n, T, -1);  // entries [T, i) and the pivots
}

int envelope_columns(const int* first, int n, int* start, int* rows) {
  // Column i's count = #{k : first[k] <= i < k}: +1 at first[k], −1 at k, summed up.
  for (int i = 0; i <= n; ++i) start[i] = 0;
  for (int k = 0; k < n; ++k) ++start[first[k] + 1], --start[k + 1];
  for (int i = 0; i < n; ++i) start[i + 1] += start[i];
  for (int i = 0; i < n; ++i) start[i + 1] += start[i];  // counts -> offsets
  for (int k = 0; k < n; ++k)  // k ascending: each column's rows ascending
    for (int i = first[k]; i < k; ++i) rows[start[i]++] = k;
  for (int i = n; i > 0; --i) start[i] = start[i - 1];  // start[i] was advanced to start[i + 1]
  start[0] = 0;
  return start[n];
}

bool cholesky_inplace(double* M, int n) {
  // Row-oriented (Cholesky–Crout): L_ij = (M_ij − L_i,0:j · L_j,0:j) / L_jj; the dot products run
  // over contiguous row prefixes (Eigen's vectorised reductions on mapped memory, no temporaries).
  return crout_inplace(M, n, [](const double* Mi, const double* Mj, int, int j) {
    return CVec(Mi, j).dot(CVec(Mj, j));
  });
}

bool cholesky_inplace(double* M, int n, int* first) {
  // cholesky_inplace's loop, each dot product L_i,0:j . L_j,0:j started at the chunk of four
  // holding max(f_i, f_j) (f: the rows' leading zeros, which the factor keeps as exact zeros);
  // the pivots' squared norms as there.
  for (int i = 0; i < n; ++i) first[i] = leading_zeros(M + int64_t(i) * n, i);
#if !defined(__SSE2__) && !defined(__aarch64__)
  // Eigen's dot products add in dots_eigen_order's two-lane order only with packets of two
  // doubles (SSE2, AArch64 NEON); elsewhere (ARMv7) this is the dense loop itself.
  return cholesky_inplace(M, n);
#endif
  return crout_inplace(M, n, [first](const double* Mi, const double* Mj, int i, int j) {
    return dot_eigen_order_from(Mi, Mj, j, std::min(std::max(first[i], first[j]), j) & ~3);
  });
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

void cholesky_envelope_solve(const double* L, int n, const int* first, double* b, const int* start, const int* rows) {
  for (int i = 0; i < n; ++i) {  // L y = b over row i's envelope [first_i, i)
    const double* Li = L + int64_t(i) * n;
    double s = b[i];
    for (int k = first[i]; k < i; ++k) s -= Li[k] * b[k];
    b[i] = s / Li[i];
  }
  // L^T x = y: column i below the diagonal, the rows whose envelope reaches i, ascending (from
  // envelope_columns when given; else a scan over every row below).
  for (int i = n - 1; i >= 0; --i) {
    double s = b[i];
    if (start) {
      for (int e = start[i]; e < start[i + 1]; ++e) {
        const int k = rows[e];
        s -= L[int64_t(k) * n + i] * b[k];
      }
    } else {
      for (int k = i + 1; k < n; ++k)
        if (first[k] <= i) s -= L[int64_t(k) * n + i] * b[k];
    }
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
  const bool residuals_first = problem.has_residuals();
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
  // The envelope's first columns: in nz_, or for a dense-Jacobian problem (normal_equations uses nz_
  // as scratch) behind the column lists.
  int* first = normal ? nz_ : col_rows_ + max_n_ * (max_n_ - 1) / 2;
  bool columns_valid = false;  // col_start_, col_rows_ are envelope_columns(first) (this solve)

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
      // A's lower triangle -> D^-1 A D^-1 in place (A is not read again until it is replaced at
      // the next accepted step): rejected steps reuse it, only mu changes.
      for (int i = 0; i < n; ++i) {
        double* Ai = A_ + int64_t(i) * n;
        const double di = 1.0 / d_[i];
        int j = 0;
        for (; j + 2 <= i; j += 2) {  // two at a time (GCC vector extension), the same two operations each
          const V2 v = (ld2(Ai + j) * V2{di, di}) / ld2(d_ + j);
          std::memcpy(Ai + j, &v, sizeof(v));
        }
        for (; j < i; ++j) Ai[j] = Ai[j] * di / d_[j];
        Ai[i] = Ai[i] * di * di;
        gs_[i] = g_[i] * di;
      }
      if (o.envelope_cholesky) {  // the envelope of every M until the next accepted step
        bool same = columns_valid;
        for (int i = 0; i < n; ++i) {
          const double* Ai = A_ + int64_t(i) * n;
          const int f = leading_zeros(Ai, i);
          same = same && first[i] == f;
          first[i] = f;
        }
        if (!same) envelope_columns(first, n, col_start_, col_rows_);  // the same envelope: the same columns
        columns_valid = true;
      }
      fresh = false;
    }
    // Stop: max_iterations steps tried.
    if (s.iterations >= o.max_iterations) return finish(LmTermination::kMaxIterations);
    // Stop: no step can be found with damping below max_damping.
    if (mu > o.max_damping) return finish(LmTermination::kDampingLimit);
    ++s.iterations;

    // (D^-1 A D^-1 + mu I) h~ = -D^-1 g, lower triangle (A_ holds D^-1 A D^-1, gs_ = D^-1 g).
    for (int i = 0; i < n; ++i) {
      const double* Ai = A_ + int64_t(i) * n;
      double* Mi = M_ + int64_t(i) * n;
      std::memcpy(Mi, Ai, sizeof(double) * size_t(i));
      Mi[i] = Ai[i] + mu;
    }
    if (!(o.envelope_cholesky ? cholesky_envelope_inplace(M_, n, first, x_try_, pool_, true)  // x_try_: scratch until the step
                              : cholesky_inplace(M_, n, first))) {
      mu *= nu;
      nu *= 2.0;
      continue;
    }
    h = -gs;
    if (o.envelope_cholesky) cholesky_envelope_solve(M_, n, first, h_, col_start_, col_rows_);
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
    if (rho > 0 && residuals_first) {  // accepted on r alone: A, g (or J) there
      ++s.evaluations;
      if (!(normal ? problem.evaluate_normal(x_try_, r_try_, A_try_, g_try_) : problem.evaluate(x_try_, r_try_, Jt)))
        return finish(LmTermination::kNumericalFailure);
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
