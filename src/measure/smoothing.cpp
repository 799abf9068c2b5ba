// measure/smoothing.cpp — see smoothing.h.
#include "measure/smoothing.h"

#include <algorithm>
#include <cmath>

namespace mtc {
namespace measure {

namespace {
constexpr double kPi = 3.14159265358979323846;
double alpha(double cutoff, double freq) {
  const double te = 1.0 / freq, tau = 1.0 / (2.0 * kPi * cutoff);
  return 1.0 / (1.0 + tau / te);
}
}  // namespace

double OneEuro1::apply(int64_t t_us, double value_scale, double x, const OneEuroOptions& o) {
  if (t_us <= last_us_) return x;  // not after the previous sample: pass through, record nothing
  if (freq_ <= 0) freq_ = o.frequency;
  if (last_us_ != 0) freq_ = 1e6 / double(t_us - last_us_);
  last_us_ = t_us;
  const double dx = has_ ? (x - x_raw_) * value_scale * freq_ : 0.0;
  const double ad = alpha(o.derivative_cutoff, freq_);
  dx_hat_ = has_d_ ? ad * dx + (1.0 - ad) * dx_hat_ : dx;
  has_d_ = true;
  const double cutoff = o.min_cutoff + o.beta * std::fabs(dx_hat_);
  const double a = alpha(cutoff, freq_);
  x_hat_ = has_ ? a * x + (1.0 - a) * x_hat_ : x;
  x_raw_ = x;
  has_ = true;
  return x_hat_;
}

void AlignmentSmoother::reset() {
  for (OneEuro1& f : f_) f.reset();
}

void AlignmentSmoother::apply(double t_s, Vec2* p) {
  // object scale: side of the alignment box, 2 |p1 - p0| px (see smoothing.h); too small -> no
  // filtering
  const double dx = double(p[1].x) - double(p[0].x), dy = double(p[1].y) - double(p[0].y);
  const double scale = 2.0 * std::sqrt(dx * dx + dy * dy);
  if (!(scale > 1e-6)) return;
  const int64_t t_us = int64_t(std::llround(t_s * 1e6));
  const double vs = 1.0 / scale;
  for (int i = 0; i < 2; ++i) {
    p[i].x = float(f_[2 * i].apply(t_us, vs, p[i].x, options));
    p[i].y = float(f_[2 * i + 1].apply(t_us, vs, p[i].y, options));
  }
}

}  // namespace measure
}  // namespace mtc
