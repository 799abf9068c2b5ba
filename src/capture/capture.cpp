// capture/capture.cpp — stage 1 → adapter → stage 2 → stage 3 (see capture.h for frames and units).
#include "capture/capture.h"

#include <time.h>

#include <chrono>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <new>
#include <utility>

#include "core/timing.h"
#include "fit/from_measurements.h"
#include "io/params_jsonl.h"
#include "measure/facing.h"

namespace mtc {
namespace capture {

namespace {

using Clock = std::chrono::steady_clock;
static_assert(kParts == io::kPartCount, "FrameResult::confidence / seen are indexed by io::Part");

float clamp01(float v) { return v < 0 ? 0 : (v > 1 ? 1 : v); }

}  // namespace

Status Capture::init(const CaptureOptions& opt, int width, int height, ThreadPool* pool) {
  return init(opt, width, height, pool, pool);
}

Status Capture::init(const CaptureOptions& opt, int width, int height, ThreadPool* pool1, ThreadPool* pool23) {
  return init_(opt, width, height, pool1, pool23, nullptr);
}

void Capture::release_frame_buffers() {
  fe_.release_nets();
  tracker_.release_frame_buffers();
  track_planned_ = false;
}

Status Capture::init_shared(const Capture& src, ThreadPool* pool1, ThreadPool* pool23, bool detector) {
  if (src.cam_.width <= 0) return Status::Error("capture: init_shared() from a capture that was not initialised");
  share_detector_ = detector;
  MTC_TRY(init_(src.opt_, src.cam_.width, src.cam_.height, pool1, pool23, &src));
  if (!detector) set_person_search(false);
  return Status::Ok();
}

Status Capture::init_(const CaptureOptions& opt, int width, int height, ThreadPool* pool1, ThreadPool* pool23,
                      const Capture* share) {
  opt_ = opt;
  pool1_ = pool1, pool23_ = pool23;
  if (width <= 0 || height <= 0) return Status::Errorf("capture: frame size %dx%d", width, height);
  if (opt.model != "body" && opt.model != "skeleton")
    return Status::Errorf("model '%s': expected body or skeleton", opt.model.c_str());
  cam_ = PinholeCamera::default_for(width, height, opt.focal_px);
  measure::FrontendOptions fo;
  fo.models_dir = opt.models_dir;
  fo.people_detector = opt.people_detector;
  fo.movenet_on_demand = opt.movenet_on_demand;
  fo.movenet_fallback = opt.movenet_fallback;
  fo.body_net = opt.body_net;
  fo.hands = opt.hands;
  fo.face = opt.face;
  fo.tracking = opt.video;
  if (opt.fps > 0) fo.fps = opt.fps;
  if (share) {
    MTC_TRY(fe_.init_shared(share->fe_, pool1, share_detector_));
  } else {
    MTC_TRY(fe_.init(fo, pool1));
  }
  use_body_ = opt.model == "body";
  if (use_body_ && share) {
    model_ = share->model_;  // read-only after loading: one copy for every person
    MTC_TRY(model_src_.init(model_));
    MTC_TRY(fin_ev_.init(model_));
    src_ = &model_src_;
  } else if (use_body_) {
    const std::string path = opt.model_file.empty() ? opt.models_dir + "/body.mtcmodel" : opt.model_file;
    if (nn::is_embedded_path(path)) {  // linked in (make EMBED=1): no file access
      const mtc_embedded_net* e = nn::find_embedded_file(path);
      if (!e) return Status::Error(path + ": not linked into this build (embedded: " + nn::embedded_names() + ")");
      MTC_TRY(model::BodyModel::load_memory(e->data, size_t(*e->size), path, &body_));
    } else {
      MTC_TRY(model::BodyModel::load_file(path, &body_));
    }
    MTC_TRY(model_src_.init(&body_));
    MTC_TRY(fin_ev_.init(&body_));
    src_ = &model_src_;
  } else {
    src_ = &skel_src_;
  }
  const fit::Layout& L = src_->layout();
  if (L.num_joints != kJoints) return Status::Errorf("capture: model has %d joints, expected %d", L.num_joints, kJoints);
  if (L.num_shape > model::kMaxShape || L.num_expr > model::kMaxExpr)
    return Status::Errorf("capture: model has %d shape / %d expression coefficients, at most %d / %d", L.num_shape,
                          L.num_expr, model::kMaxShape, model::kMaxExpr);
  MTC_TRY(fitter_.init(src_, cam_));
  // The body model is fitted to the nets' landmarks with the weights for them (fit/fitter.h);
  // the synthetic skeleton keeps the defaults its checks were made with.
  fit_opt_ = fit::FitOptions();
  if (use_body_ && opt.landmark_weights) fit_opt_.weights = fit::FitWeights::for_landmark_nets();
  if (opt.joint_limit_weight >= 0) fit_opt_.weights.limits_body = opt.joint_limit_weight;
  if (opt.body_pof_weight >= 0) fit_opt_.weights.pof_body = opt.body_pof_weight;
  // The parent table check: a joint's distance to its parent is the same at rest (θ = 0, t = 0:
  // camera axes, pelvis at 0) and in any pose (rigid bones).
  double psi[fit::kMaxParams] = {};
  double rest[kJoints * 3], posed[kJoints * 3];
  for (int pass = 0; pass < 2; ++pass) {
    for (int d = 0; d < 3 * kJoints; ++d) psi[d] = pass == 0 ? 0 : 0.3 * std::sin(1.7 * d + 0.4);
    psi[L.col_t() + 2] = pass == 0 ? 0 : 3;
    if (use_body_) {
      to_params(psi, &final_);
      fin_ev_.joints(final_, pass == 0 ? rest : posed, nullptr);
    } else {
      skel_src_.joints(psi, pass == 0 ? rest : posed);
    }
  }
  for (int j = 1; j < kJoints; ++j) {
    const int p = kJointParents[j];
    double a = 0, b = 0;
    for (int c = 0; c < 3; ++c) {
      a += std::pow(posed[3 * j + c] - posed[3 * p + c], 2);
      b += std::pow(rest[3 * j + c] - rest[3 * p + c], 2);
    }
    if (std::fabs(std::sqrt(a) - std::sqrt(b)) > 1e-6)
      return Status::Errorf("capture: joint %s is not a child of %s in the fitted model", kJointNames[j],
                            kJointNames[p]);
  }
  // Plausibility: the body prior's score on the CMU frames held out of its training set.
  prior_max_ = 0;
  if (use_body_) {
    const fit::PriorDef pd = src_->body_prior();
    double th[fit::kMaxParams] = {};
    for (int i = 0; i < model_->num_holdout() && pd.dim == 63; ++i) {
      for (int d = 0; d < 63; ++d) th[3 + d] = model_->holdout_theta()[63 * size_t(i) + d];
      double sc = 0;
      for (int r = 0; r < pd.dim; ++r) {
        double acc = 0;
        for (int c = 0; c < pd.dim; ++c) acc += pd.A[r * pd.dim + c] * (th[pd.first_dof + c] - pd.mean[c]);
        sc += acc * acc;
      }
      prior_max_ = std::max(prior_max_, sc);
    }
  }
  // Stage 3 (Sec. 3.4): on video with the body model; it plans its buffers for this frame size.
  track_on_ = opt.track && opt.video && use_body_;
  track_planned_ = false;
  if (track_on_ && share && share->track_on_) {
    // Stage 3 keeps no state between refine() calls (I_i and Ψ_i^+ are this Capture's): one
    // tracker's buffers serve every person whose back() runs in turn (capture/people.h, which
    // plans them at init: CaptureOptions::plan_track_at_first_frame is off there).
    if (!share->track_planned_) return Status::Error("capture: init_shared() from a capture whose stage 3 is not planned");
    trk_ = share->trk_;
    prev_frame_.reserve(width, height);
    track_planned_ = true;
  } else if (track_on_ && !opt.plan_track_at_first_frame) {
    MTC_TRY(plan_track_());
  }
  reset();
  return Status::Ok();
}

Status Capture::plan_track_() {
  if (track_planned_) return Status::Ok();
  try {
    MTC_TRY(tracker_.init(&body_, src_->layout(), cam_, cam_.width, cam_.height, opt_.track_options, pool23_)
                .prepend("capture: stage 3"));
    prev_frame_.reserve(cam_.width, cam_.height);
  } catch (const std::bad_alloc&) {
    return Status::Errorf("capture: stage 3: out of memory planning the tracker's buffers for %dx%d frames "
                          "(about %llu MB)", cam_.width, cam_.height,
                          (unsigned long long)(uint64_t(cam_.width) * uint64_t(cam_.height) * 170 / 1000000));
  }
  track_planned_ = true;
  return Status::Ok();
}

void Capture::to_params(const double* psi, model::Params* p) const {
  const fit::Layout& L = src_->layout();
  for (int j = 0; j < kJoints; ++j)
    for (int a = 0; a < 3; ++a) p->theta[j][a] = psi[3 * j + a];
  for (int k = 0; k < L.num_shape; ++k) p->phi[k] = psi[L.col_phi(k)];
  for (int k = 0; k < L.num_expr; ++k) p->sigma[k] = psi[L.col_sigma(k)];
  for (int a = 0; a < 3; ++a) p->t[a] = psi[L.col_t() + a];
}

void Capture::reset_fit_() {
  std::memset(psi_, 0, sizeof psi_);
  std::memset(phi_sum_, 0, sizeof phi_sum_);
  shape_count_ = 0;
  have_prev_ = false;
  last_root_frame_ = -1;
}

void Capture::reset() {
  fe_.reset();
  reset_fit_();
  pitch_est_.reset();
  last_pitch_deg_ = NAN;
  have_track_prev_ = false;
}

// Bits of kImplausible* for stage 2's fit psi_ of FF (capture.h). Allocation-free.
int Capture::implausible_(const fit::FitFrame& ff, const fit::FitReport& rep, int frame_index) {
  const fit::Layout& L = src_->layout();
  int bad = 0;
  // prior score and joint limits (body model: joints 1..21)
  const fit::PriorDef pd = src_->body_prior();
  if (use_body_ && prior_max_ > 0 && pd.dim > 0) {
    double sc = 0;
    for (int r = 0; r < pd.dim; ++r) {
      double acc = 0;
      for (int c = 0; c < pd.dim; ++c) acc += pd.A[r * pd.dim + c] * (psi_[pd.first_dof + c] - pd.mean[c]);
      sc += acc * acc;
    }
    if (sc > kPriorScoreFactor * prior_max_) bad |= kImplausiblePrior;
    for (int d = 3; d < 3 * model::kNumBodyJoints; ++d)
      if (d / 3 != model::kToeL && d / 3 != model::kToeR &&  // the toes are barely observed: not judged
          (psi_[d] < model_->limit_lo()[d] - kLimitMarginRad || psi_[d] > model_->limit_hi()[d] + kLimitMarginRad)) {
        bad |= kImplausibleLimits;
        break;
      }
  }
  // the detected torso (measured mid-hip -> mid-shoulder, px) against the fitted one (pelvis ->
  // neck joints, projected): pointing the other way, or foreshortened to less than
  // kTorsoMinFraction of the detected length (a torso folded toward the camera), contradicts it
  const int ids[4] = {L.kp_shoulder[0], L.kp_shoulder[1], L.kp_hip[0], L.kp_hip[1]};
  bool measured = true;
  for (int k : ids) measured = measured && ff.kp_conf[k] > 0;
  if (measured) {
    const double mx = 0.5 * (ff.kp[ids[0]][0] + ff.kp[ids[1]][0]) - 0.5 * (ff.kp[ids[2]][0] + ff.kp[ids[3]][0]);
    const double my = 0.5 * (ff.kp[ids[0]][1] + ff.kp[ids[1]][1]) - 0.5 * (ff.kp[ids[2]][1] + ff.kp[ids[3]][1]);
    const double torso = std::hypot(mx, my);
    double Jp[kJoints * 3];
    src_->joints(psi_, Jp);
    const double* P = &Jp[3 * model::kPelvis];
    const double* N = &Jp[3 * model::kNeck];
    if (!(P[2] > 1e-6 && N[2] > 1e-6)) {
      bad |= kImplausibleUpsideDown;
    } else if (torso > 1) {
      double up[2], un[2];
      cam_.project(P, up);
      cam_.project(N, un);
      const double fx = un[0] - up[0], fy = un[1] - up[1];
      if (fx * mx + fy * my < 0 || std::hypot(fx, fy) < kTorsoMinFraction * torso) bad |= kImplausibleUpsideDown;
      // upside down in the image: the torso within 45 deg of the image's down direction (the
      // landmarks themselves come out inverted on small people; ordinary footage has nobody
      // upside down, so a handstand or a camera rolled by 180 deg is refused too)
      if (fy > std::fabs(fx)) bad |= kImplausibleUpsideDown;
      if (rep.rms_reproj_px > kReprojTorsoFraction * torso) bad |= kImplausibleReproj;
    }
  }
  // root speed against the previous frame's written pelvis
  if (opt_.video && last_root_frame_ >= 0 && last_root_frame_ == frame_index - 1 && opt_.fps > 0) {
    const double* t = psi_ + L.col_t();
    const double d = std::sqrt(std::pow(t[0] - last_root_[0], 2) + std::pow(t[1] - last_root_[1], 2) + std::pow(t[2] - last_root_[2], 2));
    if (d * opt_.fps > kMaxRootSpeed) bad |= kImplausibleRootSpeed;
  }
  return bad;
}

Status Capture::process(const ImageU8& frame, int frame_index, FrameResult* out) {
  Status st = front(frame, frame_index, &front_);
  if (st.ok()) return back(frame, front_, out);
  std::memset(static_cast<void*>(out), 0, sizeof *out);
  out->frame = frame_index;
  return st;
}

Status Capture::check_frame_(const ImageU8& frame, int frame_index) const {
  if (frame.width() != cam_.width || frame.height() != cam_.height || frame.channels() != 3)
    return Status::Errorf("frame %d: %dx%dx%d, expected %dx%dx3 (the size the capture was set up for)", frame_index,
                          frame.width(), frame.height(), frame.channels(), cam_.width, cam_.height);
  return Status::Ok();
}

Status Capture::front(const ImageU8& frame, int frame_index, FrontResult* fr) {
  MTC_TRY(measure(frame, frame_index, fr));
  return fit(frame_index, fr);
}

void Capture::seed_body_roi(const measure::RotatedRect& roi) {
  fe_.reset();
  fe_.seed_body_roi(roi);
}

Status Capture::measure(const ImageU8& frame, int frame_index, FrontResult* fr) {
  FrameResult* out = &fr->r;
  std::memset(static_cast<void*>(out), 0, sizeof *out);
  out->frame = frame_index;
  MTC_TRY(check_frame_(frame, frame_index));
  // Stage 1
  const auto t0 = Clock::now();
  const double c0 = thread_cpu_ms();
  Status st = fe_.process(frame, frame_index, &fr->meas);
  if (!st.ok()) return Status::Errorf("frame %d: stage 1: %s", frame_index, st.message().c_str());
  if (!opt_.video) fe_.reset();
  out->stage1_times = fe_.times();
  out->ms_stage1 = ms_since(t0);
  out->cpu_stage1 = thread_cpu_ms() - c0;
  const measure::Measurements& m = fr->meas;
  // confidences and seen flags (io::Part order)
  out->seen[io::kPartBody] = m.body_found;
  out->confidence[io::kPartBody] = m.body_found ? clamp01(m.body_flag) : 0.f;
  for (int s = 0; s < 2; ++s) {
    out->seen[io::kPartLeftHand + s] = m.hand[s].found;
    out->confidence[io::kPartLeftHand + s] = m.hand[s].found ? clamp01(m.hand[s].flag) : 0.f;
  }
  out->seen[io::kPartFace] = m.face_found;
  out->confidence[io::kPartFace] = m.face_found ? clamp01(m.face_flag) : 0.f;
  return Status::Ok();
}

Status Capture::fit(int frame_index, FrontResult* fr) {
  if (fr->restart) {
    const int last_root = last_root_frame_;
    reset_fit_();
    if (fr->restart < kRestartPerson) last_root_frame_ = last_root;
  }
  FrameResult* out = &fr->r;
  const measure::Measurements& m = fr->meas;
  for (int s = 0; s < 2; ++s) {  // stage 1's hands as they are now (a caller may have dropped one)
    out->seen[io::kPartLeftHand + s] = m.hand[s].found;
    out->confidence[io::kPartLeftHand + s] = m.hand[s].found ? clamp01(m.hand[s].flag) : 0.f;
  }
  if (!m.body_found) {
    have_prev_ = false;  // the next person starts cold (shape φ stays shared); back() restarts stage 3
    return Status::Ok();
  }
  // Front/back guard (CaptureOptions::facing_check, measure::FacingGuard): no person turns by the
  // 60 degrees or more that a jump of BlazePose's facing from clearly front to clearly back takes
  // within one video frame, so such a jump is a relabelling and the previous frame's facing is
  // continued. A cold fit (the first frame of a person) takes BlazePose's labelling.
  if (opt_.facing_check && opt_.video && use_body_ && facing_.update(measure::world_facing(m), have_prev_))
    measure::swap_facing(&fr->meas);
  // Measurements -> stage 2's observations
  const auto t1 = Clock::now();
  fit::frame_from_measurements(m, src_->layout(), &fr->ff);
  if (opt_.has_gravity) {  // a known camera pitch / roll: docs/fit.md "Gravity"
    fr->ff.has_gravity = true;
    for (int i = 0; i < 3; ++i) fr->ff.gravity_down[i] = opt_.gravity_down[i];
    fit::orientations_to_gravity(opt_.gravity_down, &fr->ff);
  } else if (opt_.estimate_pitch && !opt_.upper_body) {  // the pitch from the measurements (fit/camera_pitch.h)
    // Separate images: each its own camera. Video: the median of the first pitch_frames frames'
    // estimates, then held (the camera is static). While it still moves, a frame whose pitch
    // differs from the previous frame's by 1° or more skips the root-speed check: the fit's
    // vertical changed, not the person's place.
    if (!opt_.video) pitch_est_.reset();
    double pitch;
    if (pitch_est_.count() < opt_.pitch_frames && fit::frame_pitch_deg(m, cam_, &pitch)) pitch_est_.add(pitch);
    if (pitch_est_.count() > 0) {
      const double used = pitch_est_.median_deg();
      if (std::fabs(used - last_pitch_deg_) >= 1) last_root_frame_ = -1;
      last_pitch_deg_ = used;
      fr->ff.has_gravity = true;
      fit::gravity_from_pitch(used, fr->ff.gravity_down);
      fit::orientations_to_gravity(fr->ff.gravity_down, &fr->ff);
    }
  }
  if (opt_.upper_body) fr->ff.upper_body = true;
  float feet = 0;
  if (!fr->ff.upper_body)
    for (int s = 0; s < 2; ++s) feet = std::fmax(feet, std::fmin(m.foot[s].heel.conf, m.foot[s].toe.conf));
  out->confidence[io::kPartFeet] = clamp01(feet);
  out->seen[io::kPartFeet] = !fr->ff.upper_body && feet >= 0.5f;
  return fit_stage2_(frame_index, t1, fr);
}

Status Capture::process_measured(const ImageU8& frame, int frame_index, const fit::FitFrame& ff, FrameResult* out) {
  FrontResult* fr = &front_;
  std::memset(static_cast<void*>(&fr->r), 0, sizeof fr->r);
  fr->r.frame = frame_index;
  MTC_TRY(check_frame_(frame, frame_index));
  fr->r.seen[io::kPartBody] = true;
  fr->r.confidence[io::kPartBody] = 1;
  fr->ff = ff;
  if (opt_.upper_body) fr->ff.upper_body = true;
  MTC_TRY(fit_stage2_(frame_index, Clock::now(), fr));
  return back(frame, *fr, out);
}

Status Capture::fit_stage2_(int frame_index, std::chrono::steady_clock::time_point t1, FrontResult* fr) {
  // Stage 2: cold after a gap, warm from the previous frame otherwise; φ averaged over the
  // first shape_frames fitted frames, then held (Section 3.3.2, "shared over the sequence").
  FrameResult* out = &fr->r;
  Status st;
  const double c1 = thread_cpu_ms();
  const fit::Layout& L = src_->layout();
  const int S = L.num_shape, cphi = L.col_phi(0);
  fit::FitOptions o = fit_opt_;
  o.estimate_shape = shape_count_ < opt_.shape_frames;
  if (opt_.bound_sigma) o.weights.sigma_min = 0, o.weights.sigma_max = 1;
  fit::FitReport rep;
  if (!have_prev_) {
    for (int d = 0; d < 3 * kJoints; ++d) psi_[d] = 0;
    for (int k = 0; k < L.num_expr; ++k) psi_[L.col_sigma(k)] = 0;
    st = fitter_.fit_cold(fr->ff, o, psi_, &rep);
    out->cold = true;
  } else {
    st = fitter_.fit_warm(fr->ff, o, psi_, &rep);
    if (st.ok() && !rep.converged && rep.rms_reproj_px > fit::kLostReprojPx) {  // lost: restart cold
      for (int d = 0; d < 3 * kJoints; ++d) psi_[d] = 0;
      st = fitter_.fit_cold(fr->ff, o, psi_, &rep);
      out->cold = true;
    }
  }
  if (!st.ok()) return Status::Errorf("frame %d: stage 2: %s", frame_index, st.message().c_str());
  // Plausibility (capture.h): a warm fit that contradicts the measurements or physics is
  // re-initialised (a cold fit); one still doing so is rejected: person = false, and the next
  // frame starts cold. (A cold re-fit of a merely unlikely pose made the trajectory jerkier.)
  const int hard = kImplausibleReproj | kImplausibleUpsideDown | kImplausibleRootSpeed;
  int bad = implausible_(fr->ff, rep, frame_index);
  if ((bad & hard) && have_prev_) {
    out->reinitialised = true;
    out->cold = true;
    out->implausible = bad;
    for (int d = 0; d < 3 * kJoints; ++d) psi_[d] = 0;
    st = fitter_.fit_cold(fr->ff, o, psi_, &rep);
    if (!st.ok()) return Status::Errorf("frame %d: stage 2: %s", frame_index, st.message().c_str());
    bad = implausible_(fr->ff, rep, frame_index);
  }
  // A pose the model itself scores as unlikely (prior, joint limits) is kept but not confident:
  // the body confidence drops to kImplausibleConfidence. One that contradicts the measurements
  // (reprojection, torso upside down) or physics (root speed) is rejected.
  if (bad & (kImplausiblePrior | kImplausibleLimits)) {
    out->implausible = bad;
    out->confidence[0] = std::min(out->confidence[0], kImplausibleConfidence);
  }
  if (bad & hard) {
    out->implausible = bad;
    out->person = false;
    out->rms_reproj_px = rep.rms_reproj_px;
    have_prev_ = false;
    last_root_frame_ = -1;
    out->ms_stage2 = ms_since(t1);
    out->cpu_stage2 = thread_cpu_ms() - c1;
    return Status::Ok();
  }
  for (int a = 0; a < 3; ++a) last_root_[a] = psi_[L.col_t() + a];
  last_root_frame_ = frame_index;
  if (shape_count_ < opt_.shape_frames) {
    for (int k = 0; k < S; ++k) phi_sum_[k] += psi_[cphi + k];
    ++shape_count_;
    if (shape_count_ == opt_.shape_frames)
      for (int k = 0; k < S; ++k) psi_[cphi + k] = phi_sum_[k] / opt_.shape_frames;
  }
  have_prev_ = true;
  out->facing_swapped = facing_.swap && opt_.facing_check && opt_.video;
  std::memcpy(fr->psi, psi_, sizeof fr->psi);
  out->person = true;
  out->rms_reproj_px = rep.rms_reproj_px;
  if (!track_on_) finish_(fr->psi, out);  // the skeleton source is stage 2's: its joints are taken here
  out->ms_stage2 = ms_since(t1);
  out->cpu_stage2 = thread_cpu_ms() - c1;
  return Status::Ok();
}

Status Capture::back(const ImageU8& frame, const FrontResult& fr, FrameResult* out) {
  std::memcpy(static_cast<void*>(out), &fr.r, sizeof *out);
  const int frame_index = fr.r.frame;
  MTC_TRY(check_frame_(frame, frame_index));
  if (track_on_ && !track_planned_) {  // the first frame (CaptureOptions::plan_track_at_first_frame)
    const Status st = plan_track_();
    if (!st.ok()) return Status::Errorf("frame %d: %s", frame_index, st.message().c_str());
  }
  if (fr.restart) have_track_prev_ = false;
  if (!fr.r.person) {
    have_track_prev_ = false;  // stage 3 restarts (Ψ^+ = Ψ) at the next person
    return Status::Ok();
  }
  if (!track_on_) return Status::Ok();  // front() finished the frame
  // Stage 3: Ψ_{i+1}^+ from Ψ_i^+, I_i, I_{i+1} and stage 2's Ψ_{i+1} (Eqs. 3.12–3.16). The first
  // tracked frame of a clip takes Ψ^+ = Ψ.
  const fit::Layout& L = src_->layout();
  const auto t2 = Clock::now();
  const double c2 = thread_cpu_ms();
  to_params(fr.psi, &stage2_);
  plus_ = stage2_;
  if (have_track_prev_) {
    track::TrackReport trep;
    Status st = trk_->refine(prev_frame_, prev_plus_, frame, stage2_, &fr.ff, &plus_, &trep);
    if (!st.ok()) return Status::Errorf("frame %d: stage 3: %s", frame_index, st.message().c_str());
    out->tracked = trep.refined;
    out->track_vertices = trep.tex_vertices;
    out->track_half_res_flows = trep.half_res_flows;
  }
  prev_plus_ = plus_;
  // I_{i+1} for the next frame, at the working resolution of the mesh just refined (or of stage 2's
  // on a clip's first tracked frame)
  const Status kst = trk_->keep(frame, have_track_prev_ ? nullptr : &plus_, &prev_frame_);
  if (!kst.ok()) return Status::Errorf("frame %d: stage 3: %s", frame_index, kst.message().c_str());
  have_track_prev_ = true;
  double psi_plus[fit::kMaxParams];
  std::memcpy(psi_plus, fr.psi, sizeof psi_plus);
  for (int j = 0; j < kJoints; ++j)
    for (int a = 0; a < 3; ++a) psi_plus[3 * j + a] = plus_.theta[j][a];
  for (int a = 0; a < 3; ++a) psi_plus[L.col_t() + a] = plus_.t[a];
  finish_(psi_plus, out);
  out->ms_stage3 = ms_since(t2);
  out->cpu_stage3 = thread_cpu_ms() - c2;
  return Status::Ok();
}

void Capture::finish_(const double* psi_out, FrameResult* out) {
  const fit::Layout& L = src_->layout();
  const int S = L.num_shape, cphi = L.col_phi(0);
  for (int j = 0; j < kJoints; ++j)
    for (int a = 0; a < 3; ++a) out->theta[j][a] = psi_out[3 * j + a];
  out->num_shape = S;
  for (int k = 0; k < S; ++k) out->phi[k] = psi_out[cphi + k];
  out->num_expr = L.num_expr;
  for (int k = 0; k < L.num_expr; ++k) out->sigma[k] = psi_out[L.col_sigma(k)];
  for (int a = 0; a < 3; ++a) out->t[a] = psi_out[L.col_t() + a];
  if (use_body_) {
    to_params(psi_out, &final_);
    fin_ev_.joints(final_, &out->joints3d[0][0], nullptr);
    std::memcpy(out->rot_global, fin_ev_.global_rotations(), sizeof out->rot_global);
  } else {
    skel_src_.joints(psi_out, &out->joints3d[0][0]);
    for (int j = 0; j < kJoints; ++j) skel_src_.joint_rotation(psi_out, j, out->rot_global[j]);
  }
  for (int j = 0; j < kJoints; ++j) {
    if (out->joints3d[j][2] > 1e-6) {
      cam_.project(out->joints3d[j], out->joints2d[j]);
    } else {
      out->joints2d[j][0] = out->joints2d[j][1] = NAN;
    }
  }
}

}  // namespace capture
}  // namespace mtc
