// track/normal_equations.h — JᵀJ and Jᵀr of Eq. 3.16 from per-joint moments, at a cost linear in
// the tree depth per point instead of quadratic in its columns (the LM, fit::LmSolver, takes the
// lower triangle of A = JᵀJ and g = Jᵀr, never the dense J).
//
// Every row of stage 3 is G dP/dx for a posed point P (camera frame): an F_tex vertex, a joint, the
// difference K_b − K_a of a POF part, a face keypoint. Write Q = GᵀG, b = Gᵀr and P = Σ_c w_c y_c
// over point terms c (a posed joint, or one skinning influence y_q = Rg_j (x − J_j) + T_j), with
// W = Σ_c w_c. For a joint k that moves every term ("common": an ancestor of the terms' lowest
// common ancestor c, or c itself) dP/dθ_k = −[P − W T_k]× Ω_k (Ω_k: columns ω_{k,a}), so for two
// common joints l (an ancestor of k) Σ D_lᵀ Q D_k = Ω_lᵀ (S2 − S1ᵀ[T_k]× − [T_l]×ᵀ S1 +
// [T_l]×ᵀ S0 [T_k]×) Ω_k needs only the moments S0 = Σ W² Q, S1 = Σ W Q [P]×, S2 = Σ [P]×ᵀ Q [P]×,
// b0 = Σ W b, b1 = Σ P × b (P and every T_k about the pelvis T_0) summed over the points whose c
// lies in k's subtree: each point adds to the bucket of its c, the buckets are summed up the tree,
// then every (ancestor, joint) pair is formed once (finish()). Likewise (t, k) = −(S1 − S0 [T_k]×)
// Ω_k, (t, t) = S0, g_k = Ω_kᵀ (b1 − T_k × b0), g_t = b0. Joints below c that move only some of the
// terms ("partial": LBS blends across a joint) get their blocks with each other, with t and g
// explicitly from their D_k, and with the common joints through per-(partial joint, c) sums
// U = Σ [P]× Q D_k, V = Σ W Q D_k formed once in finish(). The same sums as from the dense J up to
// rounding (tests/test_track.cpp).
//
// Threads: the F_tex vertices go to kBlocks fixed blocks, each into its own moments and partial
// (A, g); sum() adds the partials in block order, so the result is independent of the thread count.
#pragma once
#include <cstdint>
#include <cstring>
#include <vector>

#include "core/rotation.h"
#include "core/zero_pages.h"
#include "track/kinematics.h"

namespace mtc {
namespace track {

constexpr int kMomentsPerJoint = 33;  // S0, S1, S2 (3 x 3), b0, b1 of a bucket
constexpr int kPartialPerPair = 18;   // U, V (3 x 3) per (partial joint, c)
constexpr int kS0 = 0, kS1 = 9, kS2 = 18, kB0 = 27, kB1 = 30;  // offsets in a bucket

// One block's accumulators: the buckets (cleared when first used, btouched), the (partial joint,
// c) sums, and the lower triangle of A with g (row stride nf, t's columns from tc on).
struct MomentSink {
  double* mom;
  bool btouched[model::kNumJoints];
  double* pacc;
  uint8_t* ptouched;
  double *A, *g;
  int nf, tc;
  double* bucket(int c);                    // joint C's bucket, cleared on first use
  double* partial(int k, int c);            // the U, V slot (K, C), cleared on first use
};

// The fixed blocks' buffers, planned once.
class NormalEquations {
 public:
  static constexpr int kBlocks = 2;
  void init();
  // Block K's sink with its A, g cleared (lower triangle), for NF unknowns.
  MomentSink block(int k, int nf, int tc);
  // A = Σ_k A_k (lower triangle), g = Σ_k g_k, in block order.
  void sum(int nf, double* A, double* g) const;

 private:
  // The two largest on zero pages (core/zero_pages.h), resident only where a problem writes them:
  // A, g for the problem's n unknowns (n x n of the planned kMaxFree x kMaxFree), and the (partial
  // joint, c) slots the terms touch (each cleared on first use, MomentSink::partial).
  std::vector<double, ZeroPageAllocator<double>> part_;     // kBlocks x (A [n x n], g [n])
  std::vector<double> moments_;   // kBlocks x joints x kMomentsPerJoint
  std::vector<double, ZeroPageAllocator<double>> partial_;  // kBlocks x joints x joints x kPartialPerPair
  std::vector<uint8_t> touched_;  // kBlocks x joints x joints
};

// The point P = Σ PA's terms − Σ PB's terms with row factor Q = GᵀG, b = Gᵀr into S.
void add_point(const Kinematics& kin, const PointTerm* pa, int na, const PointTerm* pb, int nb, const double Q[9],
               const double b[3], MomentSink& S);

// Rows on the 22 body joints T_m, folded into one diagonal Q, b per joint before they enter the
// buckets (F_Δz, F_Δz,rel, the pull to stage 2, the unseen joints' smoothness): add_* in the terms'
// order, then flush(). T_m (m > 0) is one term at c = parent(m) with W = 1; T_0 = t goes to (t, t)
// and g_t. The relative rows' d = T_m − T_0 has the θ-Jacobian of T_m and no t dependence: it is
// added as part of T_m, then its t blocks are taken out again ((t, t) −= q, g_t −= b, (t_z, k) −=
// q (dT_m/dθ_k)_z along m's chain; z only).
struct JointMoments {
  double q[model::kNumBodyJoints][3] = {}, b[model::kNumBodyJoints][3] = {};
  double qrel[model::kNumBodyJoints] = {}, brel[model::kNumBodyJoints] = {};  // relative rows (z)
  void flush(const Kinematics& kin, MomentSink& S) const;
};

// After every point of a block: the (common, partial) blocks from U, V, the buckets summed up the
// tree, and the common blocks with t and g.
void finish(const Kinematics& kin, MomentSink& S);

// ---- 3 x 3 helpers, row-major, written out ----
// The products with a skew matrix [v]× skip its zeros: each entry is the same two products and one
// subtraction the full product with [v]× formed gives (x·0 added to a nonzero sum leaves it as it is).
inline void mul33(const double* A, const double* B, double* C) {  // A B
  for (int i = 0; i < 3; ++i) {
    const double a0 = A[3 * i], a1 = A[3 * i + 1], a2 = A[3 * i + 2];
    C[3 * i] = a0 * B[0] + a1 * B[3] + a2 * B[6];
    C[3 * i + 1] = a0 * B[1] + a1 * B[4] + a2 * B[7];
    C[3 * i + 2] = a0 * B[2] + a1 * B[5] + a2 * B[8];
  }
}
inline void mul33_nt(const double* A, const double (*B)[3], double* C) {  // A Bᵀ, B given by rows
  for (int i = 0; i < 3; ++i) {
    const double a0 = A[3 * i], a1 = A[3 * i + 1], a2 = A[3 * i + 2];
    for (int j = 0; j < 3; ++j) C[3 * i + j] = a0 * B[j][0] + a1 * B[j][1] + a2 * B[j][2];
  }
}
inline void mul33_tn(const double (*A)[3], const double* B, double* C) {  // Aᵀ B, A given by columns
  for (int i = 0; i < 3; ++i) {
    const double a0 = A[i][0], a1 = A[i][1], a2 = A[i][2];
    C[3 * i] = a0 * B[0] + a1 * B[3] + a2 * B[6];
    C[3 * i + 1] = a0 * B[1] + a1 * B[4] + a2 * B[7];
    C[3 * i + 2] = a0 * B[2] + a1 * B[5] + a2 * B[8];
  }
}
inline void mul33_tn_lower(const double (*A)[3], const double* B, double* C) {  // lower triangle of Aᵀ B
  for (int i = 0; i < 3; ++i) {
    const double a0 = A[i][0], a1 = A[i][1], a2 = A[i][2];
    for (int j = 0; j <= i; ++j) C[3 * i + j] = a0 * B[j] + a1 * B[3 + j] + a2 * B[6 + j];
  }
}
inline void mul_skew_right(const double* A, const double v[3], double* C) {  // A [v]×: row i = A_i × v
  for (int i = 0; i < 3; ++i) {
    const double a0 = A[3 * i], a1 = A[3 * i + 1], a2 = A[3 * i + 2];
    C[3 * i] = a1 * v[2] - a2 * v[1];
    C[3 * i + 1] = a2 * v[0] - a0 * v[2];
    C[3 * i + 2] = a0 * v[1] - a1 * v[0];
  }
}
inline void mul_skew_left(const double v[3], const double* B, double* C) {  // [v]× B: column j = v × B_j
  for (int j = 0; j < 3; ++j) {
    const double b0 = B[j], b1 = B[3 + j], b2 = B[6 + j];
    C[j] = v[1] * b2 - v[2] * b1;
    C[3 + j] = v[2] * b0 - v[0] * b2;
    C[6 + j] = v[0] * b1 - v[1] * b0;
  }
}
inline void mul_skew_left_t(const double v[3], const double* B, double* C) {  // [v]×ᵀ B: column j = B_j × v
  for (int j = 0; j < 3; ++j) {
    const double b0 = B[j], b1 = B[3 + j], b2 = B[6 + j];
    C[j] = v[2] * b1 - v[1] * b2;
    C[3 + j] = v[0] * b2 - v[2] * b0;
    C[6 + j] = v[1] * b0 - v[0] * b1;
  }
}
inline void mul_t_skew_right(const double* A, const double v[3], double* C) {  // Aᵀ [v]×: row i = A's column i × v
  for (int i = 0; i < 3; ++i) {
    const double a0 = A[i], a1 = A[3 + i], a2 = A[6 + i];
    C[3 * i] = a1 * v[2] - a2 * v[1];
    C[3 * i + 1] = a2 * v[0] - a0 * v[2];
    C[3 * i + 2] = a0 * v[1] - a1 * v[0];
  }
}
// DST[e] += SRC[e], e < N, two at a time (GCC vector extension; the same addition per element).
inline void add_to(double* dst, const double* src, int n) {
  typedef double V2 __attribute__((vector_size(16)));
  int e = 0;
  for (; e + 2 <= n; e += 2) {
    V2 a, b;
    std::memcpy(&a, dst + e, sizeof(a));
    std::memcpy(&b, src + e, sizeof(b));
    a += b;
    std::memcpy(dst + e, &a, sizeof(a));
  }
  for (; e < n; ++e) dst[e] += src[e];
}
// Adds the 3 x 3 block B to A at rows R.., columns C.. (row stride NF).
inline void add_block(double* A, int nf, int r, int c, const double* B) {
  double* Ar = A + size_t(r) * nf + c;
  for (int a = 0; a < 3; ++a, Ar += nf) Ar[0] += B[3 * a], Ar[1] += B[3 * a + 1], Ar[2] += B[3 * a + 2];
}
// Adds the lower triangle of the symmetric 3 x 3 block B to A's diagonal block at R.
inline void add_diagonal_block(double* A, int nf, int r, const double* B) {
  for (int a = 0; a < 3; ++a)
    for (int c = 0; c <= a; ++c) A[size_t(r + a) * nf + r + c] += B[3 * a + c];
}

}  // namespace track
}  // namespace mtc
