// core/rotation.h — axis-angle helpers (Rodrigues, its left Jacobian, log map) and 3x3 algebra
// shared by the body model's evaluator and the fitter. Matrices are 3x3 row-major double[9].
#pragma once
#include <algorithm>
#include <cmath>

namespace mtc {

// R = exp([w]x) and the left Jacobian Jl(w) (d exp(w)/dw_c = [Jl e_c]x exp(w)).
inline void rodrigues(const double w[3], double R[9], double Jl[9]) {
  const double t2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2], t = std::sqrt(t2);
  double a, b, c;  // sin t / t, (1 - cos t) / t^2, (t - sin t) / t^3
  if (t < 1e-4) {
    a = 1 - t2 / 6;
    b = 0.5 - t2 / 24;
    c = 1.0 / 6 - t2 / 120;
  } else {
    a = std::sin(t) / t;
    b = (1 - std::cos(t)) / t2;
    c = (t - std::sin(t)) / (t2 * t);
  }
  const double K[9] = {0, -w[2], w[1], w[2], 0, -w[0], -w[1], w[0], 0};
  double K2[9];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      K2[3 * i + j] = K[3 * i] * K[j] + K[3 * i + 1] * K[3 + j] + K[3 * i + 2] * K[6 + j];
  for (int i = 0; i < 9; ++i) {
    const double I = (i % 4 == 0) ? 1.0 : 0.0;
    R[i] = I + a * K[i] + b * K2[i];
    if (Jl) Jl[i] = I + b * K[i] + c * K2[i];
  }
}

inline void mat_mul(const double A[9], const double B[9], double C[9]) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      C[3 * i + j] = A[3 * i] * B[j] + A[3 * i + 1] * B[3 + j] + A[3 * i + 2] * B[6 + j];
}
inline void mat_vec(const double A[9], const double v[3], double o[3]) {
  for (int i = 0; i < 3; ++i) o[i] = A[3 * i] * v[0] + A[3 * i + 1] * v[1] + A[3 * i + 2] * v[2];
}
inline void cross(const double a[3], const double b[3], double o[3]) {
  o[0] = a[1] * b[2] - a[2] * b[1];
  o[1] = a[2] * b[0] - a[0] * b[2];
  o[2] = a[0] * b[1] - a[1] * b[0];
}
// Axis-angle of a rotation matrix (angle in [0, pi]).
inline void log_rotation(const double R[9], double w[3]) {
  const double c = std::max(-1.0, std::min(1.0, 0.5 * (R[0] + R[4] + R[8] - 1)));
  const double th = std::acos(c);
  const double v[3] = {R[7] - R[5], R[2] - R[6], R[3] - R[1]};
  if (th < 1e-6) {
    for (int i = 0; i < 3; ++i) w[i] = 0.5 * v[i];
    return;
  }
  if (th > 3.14159 - 1e-3) {  // near pi: axis from the symmetric part
    int k = 0;
    if (R[4] > R[0]) k = 1;
    if (R[8] > R[3 * k + k]) k = 2;
    double ax[3];
    ax[k] = std::sqrt(std::max(0.0, (R[4 * k] + 1) / 2));
    for (int i = 0; i < 3; ++i)
      if (i != k) ax[i] = (R[3 * i + k] + R[3 * k + i]) / (4 * ax[k]);
    const double s = (v[0] * ax[0] + v[1] * ax[1] + v[2] * ax[2]) < 0 ? -1 : 1;
    for (int i = 0; i < 3; ++i) w[i] = s * th * ax[i];
    return;
  }
  const double f = th / (2 * std::sin(th));
  for (int i = 0; i < 3; ++i) w[i] = f * v[i];
}

}  // namespace mtc
