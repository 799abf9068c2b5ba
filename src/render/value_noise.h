// render/value_noise.h — smooth, seeded value noise over the unit square (three octaves on
// lattices of the given sizes, bilinear between lattice points, amplitudes 0.5, 0.35, 0.245,
// normalised to [0, 1]). Used to paint procedural UV atlases (skin, clothing) so that optical
// flow has texture to follow in synthetic renders. Deterministic: core/prng.h.
// Frame: (u, v) in atlas units [0, 1]^2 (values outside are clamped).
#pragma once
#include <algorithm>
#include <cstdint>
#include <vector>

#include "core/prng.h"

namespace mtc {
namespace render {

class ValueNoise {
 public:
  ValueNoise(uint64_t seed, int size0, int size1, int size2) {
    Prng rng(seed);
    const int sizes[3] = {size0, size1, size2};
    for (int o = 0; o < 3; ++o) {
      n_[o] = std::max(sizes[o], 2);
      g_[o].resize(size_t(n_[o]) * size_t(n_[o]));
      for (double& v : g_[o]) v = rng.uniform();
    }
  }
  double at(double u, double v) const {
    double s = 0, amp = 0.5, tot = 0;
    for (int o = 0; o < 3; ++o, amp *= 0.7) {
      const int n = n_[o];
      const double x = std::clamp(u, 0.0, 1.0) * (n - 1), y = std::clamp(v, 0.0, 1.0) * (n - 1);
      const int x0 = std::min(int(x), n - 2), y0 = std::min(int(y), n - 2);
      const double ax = x - x0, ay = y - y0;
      const double* G = g_[o].data();
      const double top = (1 - ax) * G[y0 * n + x0] + ax * G[y0 * n + x0 + 1];
      const double bot = (1 - ax) * G[(y0 + 1) * n + x0] + ax * G[(y0 + 1) * n + x0 + 1];
      s += amp * ((1 - ay) * top + ay * bot);
      tot += amp;
    }
    return s / tot;
  }

 private:
  std::vector<double> g_[3];
  int n_[3] = {0, 0, 0};
};

}  // namespace render
}  // namespace mtc
