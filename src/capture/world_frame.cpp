// capture/world_frame.cpp — see world_frame.h.
#include "capture/world_frame.h"

#include <Eigen/Dense>
#include <cmath>

namespace mtc {
namespace capture {
namespace {

double dot3(const double* a, const double* b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

bool normalize3(double* v) {
  const double l = std::sqrt(dot3(v, v));
  if (!(l > 1e-12)) return false;
  for (int k = 0; k < 3; ++k) v[k] /= l;
  return true;
}

// unit(neck − mean of the sole points); false when degenerate.
bool body_vertical(const FootSample& s, double v[3]) {
  for (int k = 0; k < 3; ++k) {
    double m = 0;
    for (int p = 0; p < kSolePoints; ++p) m += s.sole[p][k];
    v[k] = s.neck[k] - m / kSolePoints;
  }
  return normalize3(v);
}

// Adds the sole points of S within BAND of its lowest one along U to the sums.
void add_candidates(const FootSample& s, const double u[3], double band, double s1[3], double s2[9], double* w) {
  double h[kSolePoints], lo = 1e300;
  for (int p = 0; p < kSolePoints; ++p) {
    h[p] = dot3(u, s.sole[p]);
    if (h[p] < lo) lo = h[p];
  }
  for (int p = 0; p < kSolePoints; ++p) {
    if (h[p] > lo + band) continue;
    const double* c = s.sole[p];
    for (int a = 0; a < 3; ++a) {
      s1[a] += c[a];
      for (int b = 0; b < 3; ++b) s2[3 * a + b] += c[a] * c[b];
    }
    *w += 1;
  }
}

// Floor normal and height (n·x = d on the floor) from the candidate sums, with the prior to U.
void fit_floor(const double s1[3], const double s2[9], double w, const double u[3], double lambda, double n[3],
               double* d) {
  if (!(w > 0)) {
    for (int k = 0; k < 3; ++k) n[k] = u[k];
    *d = 0;
    return;
  }
  Eigen::Matrix3d M;
  double m[3];
  for (int a = 0; a < 3; ++a) m[a] = s1[a] / w;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) M(a, b) = s2[3 * a + b] / w - m[a] * m[b] + lambda * ((a == b ? 1.0 : 0.0) - u[a] * u[b]);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(M);
  Eigen::Vector3d e = es.eigenvectors().col(0);  // smallest eigenvalue first
  for (int k = 0; k < 3; ++k) n[k] = e[k];
  if (dot3(n, u) < 0)
    for (int k = 0; k < 3; ++k) n[k] = -n[k];
  normalize3(n);
  *d = dot3(n, m);
}

// The frame from the floor (N, D) and the first frame with a person.
WorldFrame build(const double n[3], double d, const FootSample& first) {
  WorldFrame W;
  W.valid = true;
  const double h = dot3(n, first.pelvis) - d;
  for (int k = 0; k < 3; ++k) W.o[k] = first.pelvis[k] - h * n[k];
  double z[3];
  const double fn = dot3(first.forward, n);
  for (int k = 0; k < 3; ++k) z[k] = first.forward[k] - fn * n[k];
  if (!normalize3(z)) {  // facing straight up or down: the camera's forward on the floor instead
    const double cz[3] = {0, 0, 1};
    const double cn = dot3(cz, n);
    for (int k = 0; k < 3; ++k) z[k] = cz[k] - cn * n[k];
    if (!normalize3(z)) z[0] = 1, z[1] = 0, z[2] = 0;
  }
  const double x[3] = {n[1] * z[2] - n[2] * z[1], n[2] * z[0] - n[0] * z[2], n[0] * z[1] - n[1] * z[0]};  // Y × Z
  for (int k = 0; k < 3; ++k) {
    W.R[k] = x[k];
    W.R[3 + k] = n[k];
    W.R[6 + k] = z[k];
  }
  return W;
}

}  // namespace

void WorldFrame::to_world(const double c[3], double w[3]) const {
  const double v[3] = {c[0] - o[0], c[1] - o[1], c[2] - o[2]};
  for (int r = 0; r < 3; ++r) w[r] = R[3 * r] * v[0] + R[3 * r + 1] * v[1] + R[3 * r + 2] * v[2];
}

void WorldFrame::translation(double t[3]) const {
  for (int r = 0; r < 3; ++r) t[r] = -(R[3 * r] * o[0] + R[3 * r + 1] * o[1] + R[3 * r + 2] * o[2]);
}

double WorldFrame::height(const double c[3]) const {
  return R[3] * (c[0] - o[0]) + R[4] * (c[1] - o[1]) + R[5] * (c[2] - o[2]);
}

void WorldFrameEstimator::reset() { *this = WorldFrameEstimator(opt_); }

void WorldFrameEstimator::add(const FootSample& s) {
  if (!s.person) return;
  double v[3];
  if (!body_vertical(s, v)) return;
  for (int k = 0; k < 3; ++k) up_sum_[k] += v[k];
  ++n_up_;
  if (!have_first_) {
    first_ = s;
    have_first_ = true;
  }
  double u[3] = {up_sum_[0], up_sum_[1], up_sum_[2]};
  normalize3(u);
  add_candidates(s, u, opt_.contact_band, s1_, s2_, &w_);
}

WorldFrame WorldFrameEstimator::current() const {
  if (!have_first_) return WorldFrame();
  double u[3] = {up_sum_[0], up_sum_[1], up_sum_[2]}, n[3], d;
  normalize3(u);
  fit_floor(s1_, s2_, w_, u, opt_.prior_m * opt_.prior_m, n, &d);
  return build(n, d, first_);
}

void FootContactDetector::update(const FootSample& s, const WorldFrame& W, double dt, bool contact[kSolePoints]) {
  if (!s.person || !W.valid) {
    for (int p = 0; p < kSolePoints; ++p) contact[p] = false;
    have_prev_ = false;
    return;
  }
  for (int p = 0; p < kSolePoints; ++p) {
    double w[3];
    W.to_world(s.sole[p], w);
    bool c = w[1] < opt_.height_m;
    if (have_prev_ && dt > 0) {
      const double dx = w[0] - prev_[p][0], dz = w[2] - prev_[p][2];
      c = c && std::sqrt(dx * dx + dz * dz) / dt < opt_.speed_mps;
    }
    contact[p] = c;
    for (int k = 0; k < 3; ++k) prev_[p][k] = w[k];
  }
  have_prev_ = true;
}

WorldFrame estimate_world_frame(const std::vector<FootSample>& seq, const WorldFrameOptions& opt) {
  double u[3] = {0, 0, 0};
  const FootSample* first = nullptr;
  for (const FootSample& s : seq) {
    double v[3];
    if (!s.person || !body_vertical(s, v)) continue;
    if (!first) first = &s;
    for (int k = 0; k < 3; ++k) u[k] += v[k];
  }
  if (!first || !normalize3(u)) return WorldFrame();
  const double lambda = opt.prior_m * opt.prior_m;
  double s1[3] = {0, 0, 0}, s2[9] = {}, w = 0, n[3], d;
  for (const FootSample& s : seq) {
    double v[3];
    if (s.person && body_vertical(s, v)) add_candidates(s, u, opt.contact_band, s1, s2, &w);
  }
  fit_floor(s1, s2, w, u, lambda, n, &d);
  // Refit: candidates chosen along the fitted normal, without the points more than 3 RMS off it.
  double r2 = 0;
  int nr = 0;
  for (const FootSample& s : seq) {
    double v[3];
    if (!s.person || !body_vertical(s, v)) continue;
    double lo = 1e300;
    for (int p = 0; p < kSolePoints; ++p) lo = std::fmin(lo, dot3(n, s.sole[p]));
    for (int p = 0; p < kSolePoints; ++p) {
      const double h = dot3(n, s.sole[p]);
      if (h <= lo + opt.contact_band) r2 += (h - d) * (h - d), ++nr;
    }
  }
  const double cut = 3 * std::sqrt(nr ? r2 / nr : 0) + 1e-6;
  double t1[3] = {0, 0, 0}, t2[9] = {}, tw = 0;
  for (const FootSample& s : seq) {
    double v[3];
    if (!s.person || !body_vertical(s, v)) continue;
    double lo = 1e300;
    for (int p = 0; p < kSolePoints; ++p) lo = std::fmin(lo, dot3(n, s.sole[p]));
    for (int p = 0; p < kSolePoints; ++p) {
      const double h = dot3(n, s.sole[p]);
      if (h > lo + opt.contact_band || std::fabs(h - d) > cut) continue;
      for (int a = 0; a < 3; ++a) {
        t1[a] += s.sole[p][a];
        for (int b = 0; b < 3; ++b) t2[3 * a + b] += s.sole[p][a] * s.sole[p][b];
      }
      tw += 1;
    }
  }
  if (tw > 0) fit_floor(t1, t2, tw, u, lambda, n, &d);
  return build(n, d, *first);
}

}  // namespace capture
}  // namespace mtc
