// flow/vertex_targets.cpp — see vertex_targets.h.
#include "flow/vertex_targets.h"

#include <algorithm>
#include <cmath>

namespace mtc {
namespace flow {

int64_t max_flow_pixels(int max_width, int max_height, const TargetOptions& opt) {
  const int64_t frame = int64_t(std::max(max_width, 0)) * std::max(max_height, 0);
  const int64_t half = int64_t(std::max(max_width, 0) / 2) * (std::max(max_height, 0) / 2);
  if (opt.downscale == 2) return half;
  if (opt.half_resolution_min_roi_px > 0) return std::max(half, std::min(frame, int64_t(opt.half_resolution_min_roi_px) - 1));
  return frame;
}

Status VertexFlowTargets::init(int max_width, int max_height, int max_vertices, const TargetOptions& opt,
                               ThreadPool* pool) {
  if (max_vertices < 0) return Status::Errorf("vertex flow targets: %d vertices", max_vertices);
  if (!(opt.fb_max_error_px > 0)) return Status::Errorf("vertex flow targets: fb_max_error_px %g", opt.fb_max_error_px);
  if (opt.downscale != 1 && opt.downscale != 2)
    return Status::Errorf("vertex flow targets: downscale %d, expected 1 or 2", opt.downscale);
  if (opt.half_resolution_min_roi_px < 0)
    return Status::Errorf("vertex flow targets: half_resolution_min_roi_px %d", opt.half_resolution_min_roi_px);
  if (opt.vertex_stride < 1) return Status::Errorf("vertex flow targets: vertex_stride %d", opt.vertex_stride);
  for (ImageU8& h : half_) h.reserve(max_width / 2 + 1, max_height / 2 + 1, 3);
  const int64_t px = max_flow_pixels(max_width, max_height, opt);
  MTC_TRY(fb_.init(max_width, max_height, opt.params, pool, px));
  opt_ = opt;
  max_v_ = max_vertices;
  fwd_.reserve(int(px), 1, 2);
  bwd_.reserve(int(px), 1, 2);
  local_.assign(size_t(max_vertices) * 2, 0.0);
  local_dest_.assign(size_t(max_vertices) * 2, 0.0);
  local_ok_.assign(size_t(max_vertices), 0);
  index_.assign(size_t(max_vertices), 0);
  return Status::Ok();
}

Status VertexFlowTargets::compute(const ImageU8& synthetic, const ImageU8& frame, const double* vertex_px,
                                  const uint8_t* visible, int n, double* dest, uint8_t* ok, int* kept,
                                  bool half_resolution, double frame_px_per_px) {
  if (n < 0 || n > max_v_) return Status::Errorf("vertex flow targets: %d vertices, planned for %d", n, max_v_);
  if (!(frame_px_per_px >= 1)) return Status::Errorf("vertex flow targets: frame_px_per_px %g", frame_px_per_px);
  if (kept) *kept = 0;
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  int m = 0;  // targets (the ROI bounds every visible vertex)
  for (int i = 0; i < n; ++i) {
    ok[i] = 0;
    dest[2 * i] = vertex_px[2 * i];
    dest[2 * i + 1] = vertex_px[2 * i + 1];
    if (!visible[i]) continue;
    const double u = vertex_px[2 * i], v = vertex_px[2 * i + 1];
    if (!(u >= 0 && v >= 0 && u < frame.width() && v < frame.height())) continue;
    x0 = std::min(x0, u);
    y0 = std::min(y0, v);
    x1 = std::max(x1, u);
    y1 = std::max(y1, v);
    if (i % opt_.vertex_stride == 0) index_[m++] = i;
  }
  if (m == 0) return Status::Ok();  // no target visible: no targets, not an error
  const int g = opt_.roi_margin_px;
  Roi roi{int(std::floor(x0)) - g, int(std::floor(y0)) - g, 0, 0};
  roi.width = int(std::ceil(x1)) + g - roi.x;
  roi.height = int(std::ceil(y1)) + g - roi.y;
  roi.x = std::max(roi.x, 0);
  roi.y = std::max(roi.y, 0);
  roi.width = std::min(roi.width, frame.width() - roi.x);
  roi.height = std::min(roi.height, frame.height() - roi.y);
  // downscale 2 and half_resolution_min_roi_px ask for half the frame's resolution: images at half
  // of it or coarser (frame_px_per_px >= 2) already are; HALF_RESOLUTION halves them all the same.
  const bool opt_half = opt_.downscale == 2 || (opt_.half_resolution_min_roi_px > 0 &&
                                                int64_t(roi.width) * roi.height >= opt_.half_resolution_min_roi_px);
  const int ds = (half_resolution || (opt_half && frame_px_per_px < 2)) ? 2 : 1;
  last_downscale_ = ds;
  const double s = ds;  // full-res px per flow px
  for (int k = 0; k < m; ++k) {  // flow-image pixels (ROI-local, at 1/downscale)
    local_[2 * k] = (vertex_px[2 * index_[k]] - roi.x) / s;
    local_[2 * k + 1] = (vertex_px[2 * index_[k] + 1] - roi.y) / s;
  }
  if (ds == 1) {
    MTC_TRY(fb_.compute_pair_at(synthetic, frame, local_.data(), m, &fwd_, &bwd_, roi).prepend("synthetic <-> frame flow"));
    roi_ = fb_.last_roi();
    if (roi_.x != roi.x || roi_.y != roi.y)
      return Status::Errorf("synthetic <-> frame flow: ROI moved from (%d,%d) to (%d,%d)", roi.x, roi.y, roi_.x, roi_.y);
  } else {
    // 2x2 box average of the ROI (full-res pixel 2i, 2i+1 -> half-res pixel i, whose area is
    // full-res [2i, 2i + 2), so a full-res position x is x / 2 there).
    if (synthetic.channels() != frame.channels() || synthetic.width() != frame.width() ||
        synthetic.height() != frame.height())
      return Status::Error("synthetic <-> frame flow: images differ in size or channels");
    const int hw = roi.width / 2, hh = roi.height / 2, C = frame.channels();
    if (hw < 1 || hh < 1) return Status::Ok();
    const ImageU8* src[2] = {&synthetic, &frame};
    for (int q = 0; q < 2; ++q) {
      half_[q].reset(hw, hh, C);
      for (int y = 0; y < hh; ++y) {
        const uint8_t* r0 = src[q]->row(roi.y + 2 * y) + size_t(roi.x) * C;
        const uint8_t* r1 = src[q]->row(roi.y + 2 * y + 1) + size_t(roi.x) * C;
        uint8_t* o = half_[q].row(y);
        if (C == 3)  // the RGB frames of stage 3: the channel loop unrolled (the same sums)
          for (int x = 0; x < hw; ++x, r0 += 6, r1 += 6, o += 3) {
            o[0] = uint8_t((r0[0] + r0[3] + r1[0] + r1[3] + 2) >> 2);
            o[1] = uint8_t((r0[1] + r0[4] + r1[1] + r1[4] + 2) >> 2);
            o[2] = uint8_t((r0[2] + r0[5] + r1[2] + r1[5] + 2) >> 2);
          }
        else
          for (int x = 0; x < hw; ++x)
            for (int c = 0; c < C; ++c) {
              const int a = 2 * x * C + c, b = a + C;
              o[x * C + c] = uint8_t((r0[a] + r0[b] + r1[a] + r1[b] + 2) >> 2);
            }
      }
    }
    MTC_TRY(fb_.compute_pair_at(half_[0], half_[1], local_.data(), m, &fwd_, &bwd_)
                .prepend("synthetic <-> frame flow (half resolution)"));
    roi_ = Roi{roi.x, roi.y, 2 * hw, 2 * hh};
  }
  const int good = forward_backward_check(fwd_, bwd_, local_.data(), m, opt_.fb_max_error_px / (s * frame_px_per_px), local_dest_.data(),
                                          local_ok_.data());
  for (int k = 0; k < m; ++k) {
    const int i = index_[k];
    if (!local_ok_[k]) continue;
    ok[i] = 1;
    dest[2 * i] = s * local_dest_[2 * k] + roi_.x;
    dest[2 * i + 1] = s * local_dest_[2 * k + 1] + roi_.y;
  }
  if (kept) *kept = good;
  return Status::Ok();
}

}  // namespace flow
}  // namespace mtc
