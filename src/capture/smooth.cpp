// capture/smooth.cpp — see smooth.h.
#include "capture/smooth.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <new>

namespace mtc {
namespace capture {

namespace {

double weight(int k, double sigma) { return std::exp(-double(k) * k / (2 * sigma * sigma)); }

// Unit quaternion (w, x, y, z) of axis-angle A: w = cos(|a|/2), (x, y, z) = sin(|a|/2) a/|a|.
// (|a| > pi gives w < 0: the branch is kept, see to_axis_angle.)
void to_quat(const double a[3], double q[4]) {
  const double th = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
  // sin(th/2)/th, by its series near 0
  const double s = th < 1e-6 ? 0.5 - th * th / 48 : std::sin(0.5 * th) / th;
  q[0] = std::cos(0.5 * th);
  for (int i = 0; i < 3; ++i) q[1 + i] = s * a[i];
}

// Axis-angle of unit quaternion Q with the angle 2 atan2(|v|, w) in [0, 2 pi): a quaternion in
// the hemisphere of to_quat(a) comes back on a's branch.
void to_axis_angle(const double q[4], double a[3]) {
  const double vn = std::sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  const double th = 2 * std::atan2(vn, q[0]);
  // th / vn, by its series near 0 (th = 2 vn / w + O(vn^3))
  const double f = vn < 1e-9 ? 2 / q[0] : th / vn;
  for (int i = 0; i < 3; ++i) a[i] = f * q[1 + i];
}

}  // namespace

uint64_t smooth_memory_bytes(int lag, int slots, bool images, int width, int height) {
  if (lag <= 0) return 0;
  const uint64_t ring = 2 * uint64_t(lag) + 1;
  uint64_t b = ring * (uint64_t(slots) * sizeof(PersonFrame) + sizeof(void*) + 8);
  if (images) b += (uint64_t(lag) + 1) * uint64_t(width) * uint64_t(height) * 3;
  return b;
}

double smooth_noise_factor(int h, double sigma) {
  if (h <= 0) return 1;
  double s = 0, s2 = 0;
  for (int k = -h; k <= h; ++k) {
    const double w = weight(k, sigma);
    s += w, s2 += w * w;
  }
  return s2 / (s * s);
}

void smooth_window(const FrameResult* const* win, int h, double sigma, FrameResult* out) {
  smooth_window(win, h, h, sigma, out);
}

void smooth_weights(int before, int after, double sigma, bool linear, double* l) {
  const int n = before + after;
  double s0 = 0, s1 = 0, s2 = 0;
  for (int k = 0; k <= n; ++k) {
    const double x = k - before, w = weight(k - before, sigma);
    l[k] = w;
    s0 += w, s1 += w * x, s2 += w * x * x;
  }
  const double det = s0 * s2 - s1 * s1;
  if (linear && n > 0 && det > 1e-12 * s0 * s0) {
    for (int k = 0; k <= n; ++k) l[k] *= (s2 - (k - before) * s1) / det;
  } else {
    for (int k = 0; k <= n; ++k) l[k] /= s0;
  }
}

void smooth_window(const FrameResult* const* win, int before, int after, double sigma, FrameResult* out, bool linear) {
  const FrameResult& c = *win[before];
  std::memcpy(static_cast<void*>(out), &c, sizeof *out);
  if (before + after <= 0) return;
  const int n = before + after;  // frames win[0..n]
  double w[2 * kMaxSmoothLag + 1];
  smooth_weights(before, after, sigma, linear, w);
  // t and σ: weighted means (or the line)
  for (int a = 0; a < 3; ++a) {
    double s = 0;
    for (int k = 0; k <= n; ++k) s += w[k] * win[k]->t[a];
    out->t[a] = s;
  }
  for (int e = 0; e < c.num_expr; ++e) {
    double s = 0;
    for (int k = 0; k <= n; ++k) s += w[k] * win[k]->sigma[e];
    out->sigma[e] = s;
  }
  // θ: quaternion mean (or line) in the centre's hemisphere
  for (int j = 0; j < kJoints; ++j) {
    double qc[4], m[4] = {0, 0, 0, 0};
    to_quat(c.theta[j], qc);
    for (int k = 0; k <= n; ++k) {
      double q[4];
      to_quat(win[k]->theta[j], q);
      const double dot = q[0] * qc[0] + q[1] * qc[1] + q[2] * qc[2] + q[3] * qc[3];
      const double sgn = dot < 0 ? -w[k] : w[k];
      for (int i = 0; i < 4; ++i) m[i] += sgn * q[i];
    }
    const double n = std::sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2] + m[3] * m[3]);
    if (!(n > 1e-12)) continue;  // opposite rotations cancelling: keep the centre's
    for (double& v : m) v /= n;
    to_axis_angle(m, out->theta[j]);
  }
}

Status FramePoser::init(const Capture& cap) {
  body_ = cap.body_model();
  cam_ = cap.camera();
  if (body_) return ev_.init(body_);
  try {
    skel_.reset(new fit::SkeletonSource);
  } catch (const std::bad_alloc&) {
    return Status::Error("smoothing: out of memory for the skeleton");
  }
  return Status::Ok();
}

void FramePoser::pose(FrameResult* r) {
  if (body_) {
    for (int j = 0; j < kJoints; ++j)
      for (int a = 0; a < 3; ++a) params_.theta[j][a] = r->theta[j][a];
    for (int k = 0; k < r->num_shape; ++k) params_.phi[k] = r->phi[k];
    for (int k = 0; k < r->num_expr; ++k) params_.sigma[k] = r->sigma[k];
    for (int a = 0; a < 3; ++a) params_.t[a] = r->t[a];
    ev_.joints(params_, &r->joints3d[0][0], nullptr);
    std::memcpy(r->rot_global, ev_.global_rotations(), sizeof r->rot_global);
  } else {
    const fit::Layout& L = skel_->layout();
    double psi[fit::kMaxParams] = {};
    for (int j = 0; j < kJoints; ++j)
      for (int a = 0; a < 3; ++a) psi[3 * j + a] = r->theta[j][a];
    for (int k = 0; k < L.num_shape && k < r->num_shape; ++k) psi[L.col_phi(k)] = r->phi[k];
    for (int a = 0; a < 3; ++a) psi[L.col_t() + a] = r->t[a];
    skel_->joints(psi, &r->joints3d[0][0]);
    for (int j = 0; j < kJoints; ++j) skel_->joint_rotation(psi, j, r->rot_global[j]);
  }
  for (int j = 0; j < kJoints; ++j) {
    if (r->joints3d[j][2] > 1e-6) {
      cam_.project(r->joints3d[j], r->joints2d[j]);
    } else {
      r->joints2d[j][0] = r->joints2d[j][1] = NAN;
    }
  }
}

Status MotionSmoother::init(const Capture& cap, const SmoothOptions& opt, int slots, bool keep_images, int width,
                            int height) {
  if (opt.lag < 0 || opt.lag > kMaxSmoothLag)
    return Status::Errorf("smoothing: lag %d frames, expected 0..%d", opt.lag, kMaxSmoothLag);
  if (slots < 1 || slots > kMaxPeopleSlots) return Status::Errorf("smoothing: %d people per frame", slots);
  opt_ = opt;
  slots_ = slots;
  ring_ = 2 * opt.lag + 1;
  keep_images_ = keep_images;
  ended_ = false;
  pushed_ = popped_ = 0;
  try {
    meta_.reset(new Slot[size_t(ring_)]);
    people_.reset(new PersonFrame[size_t(ring_) * size_t(slots)]);
    win_.reset(new const FrameResult*[size_t(ring_)]);
    if (keep_images) {
      images_.reset(new ImageU8[size_t(opt.lag) + 1]);
      for (int i = 0; i <= opt.lag; ++i) images_[size_t(i)].reserve(width, height, 3);
    }
  } catch (const std::bad_alloc&) {
    return Status::Errorf("smoothing: out of memory for %d frames of look-ahead", opt.lag);
  }
  return poser_.init(cap);
}

void MotionSmoother::push(int frame_index, const PersonFrame* people, int n, const ImageU8* image) {
  const int s = int(pushed_ % ring_);
  n = std::min(n, slots_);
  meta_[size_t(s)].n = n;
  meta_[size_t(s)].frame = frame_index;
  for (int i = 0; i < n; ++i) {
    PersonFrame& d = people_[size_t(s) * size_t(slots_) + size_t(i)];
    d.person_id = people[i].person_id;
    std::memcpy(d.box, people[i].box, sizeof d.box);
    std::memcpy(static_cast<void*>(&d.r), &people[i].r, sizeof d.r);
  }
  if (keep_images_ && image) {
    ImageU8& im = images_[size_t(pushed_ % (opt_.lag + 1))];
    im.reset(image->width(), image->height(), image->channels());
    std::memcpy(im.data(), image->data(), image->size());
  }
  ++pushed_;
}

const PersonFrame* MotionSmoother::find_(int64_t q, int id) const {
  if (q < 0 || q >= pushed_ || q < pushed_ - ring_) return nullptr;
  const int s = int(q % ring_);
  for (int i = 0; i < meta_[size_t(s)].n; ++i) {
    const PersonFrame& p = people_[size_t(s) * size_t(slots_) + size_t(i)];
    if (p.person_id == id && p.r.person) return &p;
  }
  return nullptr;
}

bool MotionSmoother::pop(PersonFrame* out, int* n, int* frame_index, const ImageU8** image) {
  const int64_t c = popped_;
  if (c >= pushed_ || (!ended_ && c + opt_.lag >= pushed_)) return false;
  const int s = int(c % ring_);
  const int L = opt_.lag;
  const double sigma = opt_.sigma_frames();
  *n = meta_[size_t(s)].n;
  *frame_index = meta_[size_t(s)].frame;
  for (int i = 0; i < *n; ++i) {
    const PersonFrame& p = people_[size_t(s) * size_t(slots_) + size_t(i)];
    PersonFrame& o = out[i];
    o.person_id = p.person_id;
    std::memcpy(o.box, p.box, sizeof o.box);
    // the window: the same person in a row, no cold fit after the window's first frame
    int back = 0, ahead = 0;
    if (p.r.person && L > 0) {
      const PersonFrame* cur = &p;
      while (back < L && !cur->r.cold) {
        const PersonFrame* prev = find_(c - back - 1, p.person_id);
        if (!prev) break;
        cur = prev;
        ++back;
      }
      while (ahead < L) {
        const PersonFrame* next = find_(c + ahead + 1, p.person_id);
        if (!next || next->r.cold) break;
        ++ahead;
      }
    }
    if (!opt_.truncate_ends) back = ahead = std::min(back, ahead);
    if (back + ahead == 0) {
      std::memcpy(static_cast<void*>(&o.r), &p.r, sizeof o.r);
      continue;
    }
    for (int k = -back; k <= ahead; ++k) win_[size_t(k + back)] = &find_(c + k, p.person_id)->r;
    smooth_window(win_.get(), back, ahead, sigma, &o.r, opt_.truncate_ends && opt_.linear_ends);
    poser_.pose(&o.r);
  }
  if (image) *image = keep_images_ ? &images_[size_t(c % (L + 1))] : nullptr;
  ++popped_;
  return true;
}

}  // namespace capture
}  // namespace mtc
