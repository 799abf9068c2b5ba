// fit/camera_pitch.cpp — the camera's pitch from stage 1's body measurements (camera_pitch.h).
#include "fit/camera_pitch.h"

#include <algorithm>
#include <cmath>

namespace mtc {
namespace fit {
namespace {

constexpr double kDeg = M_PI / 180;
// BlazePose landmarks compared: nose, shoulders, elbows, wrists, hips, knees, ankles, heels, toes.
constexpr int kLandmarks[] = {0, 11, 12, 13, 14, 15, 16, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32};
constexpr int kNum = int(sizeof kLandmarks / sizeof kLandmarks[0]);
constexpr int kRequired[] = {11, 12, 23, 24};  // shoulders and hips; and a knee and an ankle
constexpr float kMinVisibility = 0.5f;
constexpr int kMinPoints = 8;

struct Points {
  int n = 0;
  double X[kNum][3];  // world landmarks, metres, camera axes, hip-centred
  double uv[kNum][2];  // 2D landmarks relative to the principal point, px
  double w[kNum];      // visibility
};

// Solves the 3x3 system A x = b (A symmetric positive definite here) by Gaussian elimination with
// partial pivoting; false if singular.
bool solve3(double A[3][3], double b[3], double x[3]) {
  for (int c = 0; c < 3; ++c) {
    int p = c;
    for (int r = c + 1; r < 3; ++r)
      if (std::fabs(A[r][c]) > std::fabs(A[p][c])) p = r;
    if (!(std::fabs(A[p][c]) > 1e-12)) return false;
    if (p != c) {
      for (int k = 0; k < 3; ++k) std::swap(A[c][k], A[p][k]);
      std::swap(b[c], b[p]);
    }
    for (int r = c + 1; r < 3; ++r) {
      const double f = A[r][c] / A[c][c];
      for (int k = c; k < 3; ++k) A[r][k] -= f * A[c][k];
      b[r] -= f * b[c];
    }
  }
  for (int r = 2; r >= 0; --r) {
    double s = b[r];
    for (int k = r + 1; k < 3; ++k) s -= A[r][k] * x[k];
    x[r] = s / A[r][r];
  }
  return true;
}

void add_row(const double a[3], double rhs, double w, double A[3][3], double b[3]) {
  for (int i = 0; i < 3; ++i) {
    b[i] += w * a[i] * rhs;
    for (int j = 0; j < 3; ++j) A[i][j] += w * a[i] * a[j];
  }
}

// Weighted mean squared reprojection error (px²) of the points turned by DELTA about the camera x
// axis, at the translation t that minimises it: a linear start (f (X + t_x) = u (Z + t_z), the
// same for y), then three Gauss-Newton steps. +inf when the fit fails or a point is behind the
// camera.
double reprojection_at(const Points& P, double fx, double fy, double delta) {
  const double c = std::cos(delta), s = std::sin(delta);
  double Y[kNum][3];
  for (int i = 0; i < P.n; ++i) {
    Y[i][0] = P.X[i][0];
    Y[i][1] = c * P.X[i][1] - s * P.X[i][2];
    Y[i][2] = s * P.X[i][1] + c * P.X[i][2];
  }
  double A[3][3] = {}, b[3] = {}, t[3];
  for (int i = 0; i < P.n; ++i) {
    const double u = P.uv[i][0], v = P.uv[i][1];
    const double ru[3] = {fx, 0, -u}, rv[3] = {0, fy, -v};
    add_row(ru, u * Y[i][2] - fx * Y[i][0], P.w[i], A, b);
    add_row(rv, v * Y[i][2] - fy * Y[i][1], P.w[i], A, b);
  }
  if (!solve3(A, b, t)) return INFINITY;
  for (int it = 0; it <= 3; ++it) {
    double H[3][3] = {}, g[3] = {}, e2 = 0, wsum = 0;
    for (int i = 0; i < P.n; ++i) {
      const double X = Y[i][0] + t[0], Yc = Y[i][1] + t[1], Z = Y[i][2] + t[2];
      if (!(Z > 1e-3)) return INFINITY;
      const double iz = 1 / Z, pu = fx * X * iz, pv = fy * Yc * iz;
      const double du = P.uv[i][0] - pu, dv = P.uv[i][1] - pv;
      e2 += P.w[i] * (du * du + dv * dv);
      wsum += P.w[i];
      if (it == 3) continue;
      const double ju[3] = {fx * iz, 0, -pu * iz}, jv[3] = {0, fy * iz, -pv * iz};
      add_row(ju, du, P.w[i], H, g);
      add_row(jv, dv, P.w[i], H, g);
    }
    if (it == 3) return e2 / wsum;
    double d[3];
    if (!solve3(H, g, d)) return INFINITY;
    for (int a = 0; a < 3; ++a) t[a] += d[a];
  }
  return INFINITY;
}

}  // namespace

bool frame_pitch_deg(const measure::Measurements& m, const PinholeCamera& cam, double* pitch) {
  if (!m.body_found) return false;
  // a landmark counts when the net sees it and it lies inside the frame (the net also places
  // confident-looking legs below the frame's edge)
  auto seen = [&](int k) {
    const measure::Keypoint& p = m.body[k];
    return p.conf >= kMinVisibility && p.x >= 0 && p.y >= 0 && p.x < m.width && p.y < m.height;
  };
  for (int k : kRequired)
    if (!seen(k)) return false;
  if (!(seen(25) || seen(26)) || !(seen(27) || seen(28))) return false;
  Points P;
  for (int k : kLandmarks) {
    if (!seen(k)) continue;
    const measure::Point3& W = m.body_world[k];
    P.X[P.n][0] = W.x, P.X[P.n][1] = W.y, P.X[P.n][2] = W.z;
    P.uv[P.n][0] = m.body[k].x - cam.cx, P.uv[P.n][1] = m.body[k].y - cam.cy;
    P.w[P.n] = m.body[k].conf;
    ++P.n;
  }
  if (P.n < kMinPoints) return false;
  // the torso's pitch in the world landmarks: up = mid-shoulder − mid-hip, pitch = atan2(−up_z, −up_y)
  const measure::Point3* W = m.body_world;
  const double up_y = 0.5 * (W[11].y + W[12].y - W[23].y - W[24].y), up_z = 0.5 * (W[11].z + W[12].z - W[23].z - W[24].z);
  if (!(up_y * up_y + up_z * up_z > 1e-6)) return false;
  const double torso = std::atan2(-up_z, -up_y) / kDeg;
  // δ on the 1° grid that keeps torso + δ inside [kPitchMinDeg, kPitchMaxDeg]
  const int lo = int(std::ceil(kPitchMinDeg - torso)), hi = int(std::floor(kPitchMaxDeg - torso));
  if (hi - lo < 2) return false;
  int best = lo;
  double eb = INFINITY, el = INFINITY, er = INFINITY, prev = INFINITY;
  for (int d = lo; d <= hi; ++d) {
    const double e = reprojection_at(P, cam.fx, cam.fy, d * kDeg);
    if (e < eb) {
      eb = e, best = d, el = prev, er = INFINITY;
    } else if (d == best + 1) {
      er = e;
    }
    prev = e;
  }
  if (!std::isfinite(eb)) return false;
  double delta = best;
  if (std::isfinite(el) && std::isfinite(er)) {  // parabola through the minimum and its neighbours
    const double den = el - 2 * eb + er;
    if (den > 0) delta += 0.5 * (el - er) / den;
  }
  *pitch = torso + delta;
  return true;
}

void PitchEstimate::reset() {
  for (int& h : hist_) h = 0;
  count_ = 0;
}

void PitchEstimate::add(double pitch_deg) {
  if (!std::isfinite(pitch_deg)) return;
  const double x = std::max(0.0, std::min(double(kBins - 1), (pitch_deg - kPitchMinDeg) * 2));  // beyond the grid: its ends
  ++hist_[int(std::lround(x))];
  ++count_;
}

double PitchEstimate::median_deg() const {
  if (count_ == 0) return 0;
  const int want = (count_ + 1) / 2;  // the lower middle for an even count
  int seen = 0;
  for (int b = 0; b < kBins; ++b)
    if ((seen += hist_[b]) >= want) return kPitchMinDeg + 0.5 * b;
  return 0;
}

void gravity_from_pitch(double pitch_deg, double g[3]) {
  g[0] = 0;
  g[1] = std::cos(pitch_deg * kDeg);
  g[2] = std::sin(pitch_deg * kDeg);
}

}  // namespace fit
}  // namespace mtc
