#include "nn/preprocess.h"

#include "io/image_codec.h"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace mtc {
namespace nn {

InputRange input_range_for(const std::string& net_name) {
  InputRange r;
  if (net_name == "blazepose-detector") r.lo = -1.f;
  if (net_name == "movenet-multipose") r.hi = 255.f, r.integer = true;
  return r;
}

// Decoding is io's job (one stb instance, size caps, clear messages); this wrapper keeps the
// nn-run/test call sites short.
Status load_image_rgb(const std::string& path, ImageU8* out) { return io::read_image(path, out); }

void preprocess_square(const ImageU8& img, int n, InputRange range, float* out) {
  const int W = img.width(), H = img.height();
  const int S = std::min(W, H);
  const int x0 = (W - S) / 2, y0 = (H - S) / 2;
  const double scale = double(S) / double(n);
  const double k = (double(range.hi) - double(range.lo)) / 255.0;
  for (int i = 0; i < n; ++i) {
    double sy = (i + 0.5) * scale - 0.5;
    sy = std::min(std::max(sy, 0.0), double(S - 1));
    const int ya = int(std::floor(sy));
    const int yb = std::min(ya + 1, S - 1);
    const double fy = sy - ya;
    for (int j = 0; j < n; ++j) {
      double sx = (j + 0.5) * scale - 0.5;
      sx = std::min(std::max(sx, 0.0), double(S - 1));
      const int xa = int(std::floor(sx));
      const int xb = std::min(xa + 1, S - 1);
      const double fx = sx - xa;
      for (int c = 0; c < 3; ++c) {
        const double v00 = img.at(x0 + xa, y0 + ya, c), v01 = img.at(x0 + xb, y0 + ya, c);
        const double v10 = img.at(x0 + xa, y0 + yb, c), v11 = img.at(x0 + xb, y0 + yb, c);
        const double v = (v00 * (1 - fx) + v01 * fx) * (1 - fy) + (v10 * (1 - fx) + v11 * fx) * fy;
        const double x = range.lo + v * k;
        out[(size_t(i) * n + j) * 3 + c] = float(range.integer ? std::nearbyint(x) : x);
      }
    }
  }
}

}  // namespace nn
}  // namespace mtc
