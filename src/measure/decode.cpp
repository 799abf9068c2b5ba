// measure/decode.cpp — see decode.h.
#include "measure/decode.h"

#include <algorithm>

namespace mtc {
namespace measure {

void refine_from_heatmap(const float* hm, int hw, int hh, int ch, int lm, float* nx, float* ny) {
  const int k = 7, off = k / 2;
  const int cx = int(*nx * float(hw)), cy = int(*ny * float(hh));  // truncation, as MediaPipe
  if (cx < 0 || cx >= hw || cy < 0 || cy >= hh) return;  // outside the heatmap: left as it is
  double sx = 0, sy = 0, sw = 0;
  float best = 0;
  for (int y = std::max(0, cy - off); y <= std::min(hh - 1, cy + off); ++y)
    for (int x = std::max(0, cx - off); x <= std::min(hw - 1, cx + off); ++x) {
      const float c = hm[(size_t(y) * size_t(hw) + size_t(x)) * size_t(ch) + size_t(lm)];  // already a sigmoid
      sx += c * x;
      sy += c * y;
      sw += c;
      best = std::max(best, c);
    }
  if (best >= 0.5f && sw > 0) {
    *nx = float(sx / sw) / float(hw);
    *ny = float(sy / sw) / float(hh);
  }
}

}  // namespace measure
}  // namespace mtc
