// measure/frontend.cpp — see frontend.h. Pre/post-processing follows the rules of MediaPipe's
// pose / hand / face graphs (re-derived; see detector.h, roi.h):
//   detector: letterbox to 224x224, values [-1,1], zero outside the image (kZeroOutside); SSD decode, weighted NMS 0.3.
//   body: ROI crop 256x256, values [0,1]; ld_3d rows (x, y, z, visibility logit, presence logit)
//         in crop px; heatmap refinement (kernel 7, confidence 0.5, MediaPipe's index/size
//         convention); world_3d in metres in the crop's axes -> rotated by the ROI rotation.
//   hand: 224x224, [0,1]; face: 192x192, [0,1]; replicate border for every landmark crop.
#include "measure/frontend.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <thread>

#include "core/small_sort.h"
#include "core/timing.h"
#include "measure/decode.h"
#include "measure/landmarks.h"
#include "measure/movenet.h"
#include "measure/roi.h"
#include "measure/smoothing.h"

#include "nn/net.h"

namespace mtc {
namespace measure {

// Like MTC_TRY, but CONTEXT (a std::string expression) is evaluated only when EXPR fails, so the
// success path builds no strings (per-frame code allocates nothing).
#define MTC_TRY_CTX(expr, context)              \
  do {                                          \
    ::mtc::Status st_ = (expr);                 \
    if (!st_.ok()) return st_.prepend(context); \
  } while (0)

namespace {
// A tracked ROI is kept while ROI and frame overlap by this fraction of the smaller of the two
// (geometry.h roi_in_frame); below it the part has left the frame and is searched afresh.
constexpr float kBodyMinOverlap = 0.3f;
constexpr float kPartMinOverlap = 0.3f;
void copy_face(const Measurements& src, Measurements* dst) {
  dst->face_found = src.face_found;
  dst->face_flag = src.face_flag;
  for (int i = 0; i < kFaceCount; ++i) {
    dst->face[i] = src.face[i];
    dst->face_z[i] = src.face_z[i];
  }
}
float sigmoid(float x) { return 1.f / (1.f + std::exp(-x)); }
// Rotates (x, y) of a crop-axis vector into image axes by the ROI rotation (z unchanged).
Point3 rotate_to_camera(float x, float y, float z, float rot) {
  const float c = std::cos(rot), s = std::sin(rot);
  return {c * x - s * y, s * x + c * y, z};
}
}  // namespace

struct NetIo {
  nn::Net net;
  int in_w = 0, in_h = 0;
  Status load(const std::string& path, ThreadPool* pool, int expect_w, int expect_h) {
    MTC_TRY(nn::Net::load_file(path, pool, &net));
    if (net.input_count() != 1) return Status::Errorf("%s: expected 1 input, got %d", path.c_str(), net.input_count());
    const std::vector<int>& s = net.input_shape(0);
    if (s.size() != 4 || s[1] != expect_h || s[2] != expect_w || s[3] != 3)
      return Status::Errorf("%s: input has shape [%d,%d,%d,%d], expected [1,%d,%d,3]", path.c_str(),
                            s.size() > 0 ? s[0] : -1, s.size() > 1 ? s[1] : -1, s.size() > 2 ? s[2] : -1,
                            s.size() > 3 ? s[3] : -1, expect_h, expect_w);
    in_w = expect_w;
    in_h = expect_h;
    return Status::Ok();
  }
  // A second instance of SRC's net (nn::Net::replicate: own arena, shared weights).
  Status replicate(const NetIo& src, ThreadPool* pool) {
    MTC_TRY(src.net.replicate(pool, &net));
    in_w = src.in_w;
    in_h = src.in_h;
    return Status::Ok();
  }
  // Output by signature name, checking its element count.
  Status output(const std::string& path, const char* name, size_t count, int* index) {
    *index = net.output_index(name);
    if (*index < 0) return Status::Errorf("%s: no output '%s'", path.c_str(), name);
    if (net.output_size(*index) != count)
      return Status::Errorf("%s: output '%s' has %zu values, expected %zu", path.c_str(), name,
                            net.output_size(*index), count);
    return Status::Ok();
  }
};

struct Frontend::Impl {
  FrontendOptions opt;
  NetIo det, body, hand[2], face;  // hand[s] for side s, so both hands can run at once
  int det_out = -1, body_ld = -1, body_world = -1, body_flag = -1, body_hm = -1;
  int hand_lm = -1, hand_world = -1, hand_flag = -1, hand_handed = -1;
  int face_mesh = -1, face_flag = -1;
  Anchor anchors[kMaxAnchors];
  int num_anchors = 0;
  Detection dets[kMaxDetections];
  bool track_body = false, track_hand[2] = {false, false}, track_face = false;
  RotatedRect next_body, next_hand[2], next_face;
  Vec2 pts[kFaceCount];
  Vec2 aux[2];           // alignment rows (hip centre, scale point) of the last accepted body pass
  AlignmentSmoother aux_filter;
  Measurements scratch;  // the previous body pass while a refine pass runs
  ThreadPool* pool = nullptr;
  // concurrent tracked frame (see process()): results of the tasks and their statuses
  HandMeasurements spec_hand[2];
  bool spec_hand_ok[2] = {false, false};
  Measurements spec_face;  // face fields only
  bool spec_face_ok = false;
  Status task_status[4];
  bool seeded = false;  // seed_body_roi() since the last process()
  MoveNet movenet;      // FrontendOptions::people_detector movenet / both
  MoveNetPerson mn[kMoveNetPeople];
  int nmn = 0;  // candidates in mn (the last MoveNet run, every score)
};

// Nets that never run at once share one activation arena and weight scratch (nn::Net::
// share_buffers): the person detector and MoveNet run alone (their detections are decoded before
// the body net runs, and detect_people, detect_best and process() are called one after the
// other); with a pool of fewer than 2 threads every net runs alone (process() runs the body, hand
// and face nets as concurrent tasks only on 2+ threads), so all of them share. MoveNet's arena
// (4.2 MB, the largest) then holds the BlazePose nets' (3.4 MB with the full body net).
static Status share_net_buffers(Frontend::Impl& m) {
  nn::Net* nets[6];
  int n = 0;
  const bool concurrent = m.pool && m.pool->size() >= 2;
  if (m.det.net.input_count()) nets[n++] = &m.det.net;
  if (m.movenet.ready()) nets[n++] = &m.movenet.net();
  nets[n++] = &m.body.net;
  if (!concurrent) {
    if (m.opt.hands)
      for (int side = 0; side < 2; ++side) nets[n++] = &m.hand[side].net;
    if (m.opt.face) nets[n++] = &m.face.net;
  }
  return n > 1 ? nn::Net::share_buffers(nets, n) : Status::Ok();
}

Frontend::Frontend() : impl_(new Impl) {}
Frontend::~Frontend() { delete impl_; }

Status Frontend::init(const FrontendOptions& opt, ThreadPool* pool) {
  Impl& m = *impl_;
  m.opt = opt;
  m.pool = pool;
  if (opt.body_net != "lite" && opt.body_net != "full" && opt.body_net != "heavy")
    return Status::Errorf("body net '%s': expected lite, full or heavy", opt.body_net.c_str());
  if (opt.hand_net != "lite" && opt.hand_net != "full")
    return Status::Errorf("hand net '%s': expected lite or full", opt.hand_net.c_str());
  const std::string d = opt.models_dir + "/";
  const std::string pdet = d + opt.detector + ".mtcnet", pbody = d + "blazepose-" + opt.body_net + ".mtcnet";
  const std::string phand = d + "handlandmark-" + opt.hand_net + ".mtcnet", pface = d + "facemesh.mtcnet";
  MTC_TRY(m.det.load(pdet, pool, 224, 224));
  MTC_TRY(m.det.output(pdet, "person", 2254 * 13, &m.det_out));
  MTC_TRY(m.body.load(pbody, pool, 256, 256));
  MTC_TRY(m.body.output(pbody, "ld_3d", 195, &m.body_ld));
  MTC_TRY(m.body.output(pbody, "world_3d", 117, &m.body_world));
  MTC_TRY(m.body.output(pbody, "output_poseflag", 1, &m.body_flag));
  MTC_TRY(m.body.output(pbody, "activation_heatmap", 64 * 64 * 39, &m.body_hm));
  // outputs we never read: their heads are not computed (nn::Net::drop_output)
  MTC_TRY(m.body.net.drop_output("activation_segmentation"));
  if (!opt.heatmap_refine) MTC_TRY(m.body.net.drop_output("activation_heatmap"));
  if (opt.hands) {
    for (int side = 0; side < 2; ++side) {  // the right hand's net shares the left's weights
      MTC_TRY(side == 0 ? m.hand[0].load(phand, pool, 224, 224) : m.hand[1].replicate(m.hand[0], pool));
      MTC_TRY(m.hand[side].output(phand, "Identity", 63, &m.hand_lm));
      MTC_TRY(m.hand[side].output(phand, "Identity_3", 63, &m.hand_world));
      MTC_TRY(m.hand[side].output(phand, "Identity_1", 1, &m.hand_flag));
      MTC_TRY(m.hand[side].output(phand, "Identity_2", 1, &m.hand_handed));
    }
  }
  if (opt.face) {
    MTC_TRY(m.face.load(pface, pool, 192, 192));
    MTC_TRY(m.face.output(pface, "output_mesh", 1404, &m.face_mesh));
    MTC_TRY(m.face.output(pface, "output_faceflag", 1, &m.face_flag));
    MTC_TRY(m.face.net.drop_output("output_contours"));
  }
  if (opt.people_detector != "blazepose" && opt.people_detector != "movenet" && opt.people_detector != "both")
    return Status::Errorf("people detector '%s': expected blazepose, movenet or both", opt.people_detector.c_str());
  if ((opt.people_detector != "blazepose" && !opt.movenet_on_demand) || opt.movenet_fallback)
    MTC_TRY(m.movenet.init(opt.models_dir, pool));
  MTC_TRY(generate_anchors(pose_detector_anchor_options(), m.anchors, &m.num_anchors));
  if (m.num_anchors != 2254) return Status::Errorf("pose detector anchors: %d, expected 2254", m.num_anchors);
  MTC_TRY(share_net_buffers(m));
  reset();
  return Status::Ok();
}

Status Frontend::init_shared(const Frontend& src, ThreadPool* pool, bool with_detector) {
  Impl& m = *impl_;
  const Impl& o = *src.impl_;
  if (!o.det.net.input_count()) return Status::Error("frontend: init_shared() from a frontend that was not initialised");
  m.opt = o.opt;
  m.pool = pool;
  if (with_detector) MTC_TRY(m.det.replicate(o.det, pool));
  if (with_detector && o.movenet.ready()) MTC_TRY(m.movenet.replicate(o.movenet, pool));
  MTC_TRY(m.body.replicate(o.body, pool));
  if (o.opt.hands)
    for (int side = 0; side < 2; ++side) MTC_TRY(m.hand[side].replicate(o.hand[side], pool));
  if (o.opt.face) MTC_TRY(m.face.replicate(o.face, pool));
  m.det_out = o.det_out;
  m.body_ld = o.body_ld, m.body_world = o.body_world, m.body_flag = o.body_flag, m.body_hm = o.body_hm;
  m.hand_lm = o.hand_lm, m.hand_world = o.hand_world, m.hand_flag = o.hand_flag, m.hand_handed = o.hand_handed;
  m.face_mesh = o.face_mesh, m.face_flag = o.face_flag;
  for (int i = 0; i < o.num_anchors; ++i) m.anchors[i] = o.anchors[i];
  m.num_anchors = o.num_anchors;
  MTC_TRY(share_net_buffers(m));
  reset();
  return Status::Ok();
}

void Frontend::seed_body_roi(const RotatedRect& roi) {
  reset();
  impl_->track_body = true;
  impl_->next_body = roi;
  impl_->seeded = true;
}

void Frontend::set_detect(bool on) { impl_->opt.detect = on; }

Frontend::Buffers Frontend::buffers() const {
  const Impl& m = *impl_;
  Buffers b;
  b.body = m.body.net.buffers();
  for (int side = 0; side < 2; ++side)
    if (m.opt.hands) b.hand[side] = m.hand[side].net.buffers();
  if (m.opt.face) b.face = m.face.net.buffers();
  return b;
}

Status Frontend::use_buffers(const Buffers& b) {
  Impl& m = *impl_;
  MTC_TRY(m.body.net.use_buffers(b.body));
  for (int side = 0; side < 2; ++side)
    if (m.opt.hands) MTC_TRY(m.hand[side].net.use_buffers(b.hand[side]));
  if (m.opt.face) MTC_TRY(m.face.net.use_buffers(b.face));
  return Status::Ok();
}

nn::Net::Buffers Frontend::detector_buffers() const { return impl_->det.net.buffers(); }

Status Frontend::use_detector_buffers(const nn::Net::Buffers& b) { return impl_->det.net.use_buffers(b); }

bool Frontend::tracking_body() const { return impl_->track_body; }
RotatedRect Frontend::next_body_roi() const { return impl_->next_body; }

void Frontend::release_nets() {
  Impl& m = *impl_;
  for (NetIo* io : {&m.det, &m.body, &m.hand[0], &m.hand[1], &m.face}) io->net = nn::Net();
  m.movenet = MoveNet();
}

void Frontend::reset() {
  impl_->aux_filter.reset();
  impl_->track_body = impl_->track_face = false;
  impl_->track_hand[0] = impl_->track_hand[1] = false;
}

namespace {

// Person detector on the whole frame; best detection's alignment ROI.
Status detect_person(Frontend::Impl& m, const ImageU8& img, bool* found, RotatedRect* roi) {
  *found = false;
  if (!m.det.net.input_count()) return Status::Error("frontend: no person detector here (init_shared without it)");
  const Affine2 L = letterbox_affine(img.width(), img.height(), 224, 224);
  // letterbox bars as MediaPipe's GPU crop in the browser makes them (geometry.h kZeroOutside)
  MTC_TRY(warp_to_tensor(img, L, 224, 224, {-1.f, 1.f}, Border::kZeroOutside, m.det.net.input_data(0)));
  MTC_TRY_CTX(m.det.net.forward(), "blazepose-detector");
  DecodeOptions o;
  o.min_score = m.opt.min_detection;
  int n = 0;
  MTC_TRY(decode_detections(m.det.net.output_data(m.det_out), m.anchors, m.num_anchors, o, m.dets, &n));
  n = weighted_nms(m.dets, n, 0.3f);
  if (n == 0 && m.opt.movenet_fallback && m.movenet.ready()) {
    int nm = 0;
    MTC_TRY(m.movenet.detect(img, kMinPeopleDetection, m.mn, &nm));
    if (nm == 0) return Status::Ok();
    *roi = detection_from_movenet(m.mn[0]).roi;  // the most confident (detect sorts by score)
    *found = true;
    return Status::Ok();
  }
  if (n == 0) return Status::Ok();
  const Detection d = detection_to_image(m.dets[0], L, 224, 224);
  *roi = body_roi_from_alignment(d.kp[0], d.kp[1]);
  *found = true;
  return Status::Ok();
}

// Person detector on the crop of IMG that L maps the 224 x 224 input to (the whole frame
// letterboxed, or a tile): every detection after weighted NMS, image px, appended to OUT.
Status detect_all(Frontend::Impl& m, const ImageU8& img, const Affine2& L, float min_score, PersonDetection* out,
                  int capacity, int* count) {
  if (!m.det.net.input_count()) return Status::Error("frontend: no person detector here (init_shared without it)");
  MTC_TRY(warp_to_tensor(img, L, 224, 224, {-1.f, 1.f}, Border::kZeroOutside, m.det.net.input_data(0)));
  MTC_TRY_CTX(m.det.net.forward(), "blazepose-detector");
  DecodeOptions o;
  o.min_score = min_score;
  int n = 0;
  MTC_TRY(decode_detections(m.det.net.output_data(m.det_out), m.anchors, m.num_anchors, o, m.dets, &n));
  n = weighted_nms(m.dets, n, 0.3f);
  for (int i = 0; i < n && *count < capacity; ++i) {
    const Detection d = detection_to_image(m.dets[i], L, 224, 224);
    PersonDetection& p = out[(*count)++];
    p.score = d.score;
    p.xmin = d.xmin, p.ymin = d.ymin, p.xmax = d.xmax, p.ymax = d.ymax;
    p.roi = body_roi_from_alignment(d.kp[0], d.kp[1]);
  }
  return Status::Ok();
}

// Body net on ROI. *ok = pose flag passed.
Status run_body(Frontend::Impl& m, const ImageU8& img, const RotatedRect& roi, Measurements* out, bool* ok,
                RotatedRect* next) {
  *ok = false;
  const Affine2 A = roi_to_affine(roi, 256, 256);
  MTC_TRY(warp_to_tensor(img, A, 256, 256, {0.f, 1.f}, Border::kReplicate, m.body.net.input_data(0)));
  MTC_TRY_CTX(m.body.net.forward(), "blazepose-" + m.opt.body_net);
  const float flag = m.body.net.output_data(m.body_flag)[0];
  out->body_flag = flag;
  if (!(flag >= m.opt.min_tracking)) return Status::Ok();
  const float* ld = m.body.net.output_data(m.body_ld);
  const float* w = m.body.net.output_data(m.body_world);
  const float* hm = m.body.net.output_data(m.body_hm);
  const float s = A.scale();
  for (int i = 0; i < kBodyNetRows; ++i) {
    float nx = ld[5 * i] / 256.f, ny = ld[5 * i + 1] / 256.f;
    if (m.opt.heatmap_refine) refine_from_heatmap(hm, 64, 64, 39, i, &nx, &ny);
    const Vec2 p = A.apply({nx * 256.f, ny * 256.f});
    if (i < kBodyCount) {
      out->body[i] = {p.x, p.y, sigmoid(ld[5 * i + 3])};
      out->body_world[i] = rotate_to_camera(w[3 * i], w[3 * i + 1], w[3 * i + 2], roi.rotation);
    } else if (i == kAuxHipCentre) {
      m.aux[0] = p;
    } else if (i == kAuxScalePoint) {
      m.aux[1] = p;
    }
  }
  (void)s;
  *next = body_roi_from_alignment(m.aux[0], m.aux[1]);
  out->body_found = true;
  finish_body(out);
  *ok = true;
  return Status::Ok();
}

Status run_hand(Frontend::Impl& m, int side, const ImageU8& img, const RotatedRect& roi, HandMeasurements* h,
                bool* ok) {
  *ok = false;
  nn::Net& net = m.hand[side].net;
  const Affine2 A = roi_to_affine(roi, 224, 224);
  MTC_TRY(warp_to_tensor(img, A, 224, 224, {0.f, 1.f}, Border::kReplicate, net.input_data(0)));
  MTC_TRY_CTX(net.forward(), "handlandmark-" + m.opt.hand_net);
  h->flag = net.output_data(m.hand_flag)[0];
  // the net's handedness score is for a mirrored (selfie) image: "right" there is the subject's left
  h->handedness = 1.f - net.output_data(m.hand_handed)[0];
  if (!(h->flag >= m.opt.min_hand_flag)) return Status::Ok();
  const float* lm = net.output_data(m.hand_lm);
  const float* w = net.output_data(m.hand_world);
  for (int i = 0; i < kHandCount; ++i) {
    const Vec2 p = A.apply({lm[3 * i], lm[3 * i + 1]});
    h->kp[i] = {p.x, p.y, h->flag};
    h->world[i] = rotate_to_camera(w[3 * i], w[3 * i + 1], w[3 * i + 2], roi.rotation);
  }
  finish_hand(h);
  h->found = true;
  *ok = true;
  return Status::Ok();
}

Status run_face(Frontend::Impl& m, const ImageU8& img, const RotatedRect& roi, Measurements* out, bool* ok) {
  *ok = false;
  const Affine2 A = roi_to_affine(roi, 192, 192);
  MTC_TRY(warp_to_tensor(img, A, 192, 192, {0.f, 1.f}, Border::kReplicate, m.face.net.input_data(0)));
  MTC_TRY_CTX(m.face.net.forward(), "facemesh");
  out->face_flag = m.face.net.output_data(m.face_flag)[0];  // already a probability
  if (!(out->face_flag >= m.opt.min_face_flag)) return Status::Ok();
  const float* lm = m.face.net.output_data(m.face_mesh);
  const float s = A.scale();
  for (int i = 0; i < kFaceCount; ++i) {
    const Vec2 p = A.apply({lm[3 * i], lm[3 * i + 1]});
    out->face[i] = {p.x, p.y, out->face_flag};
    out->face_z[i] = lm[3 * i + 2] * s;
  }
  out->face_found = true;
  *ok = true;
  return Status::Ok();
}

}  // namespace

PersonDetection detection_from_movenet(const MoveNetPerson& p) {
  constexpr float kSeen = 0.127f;  // MoveNet's own keypoint threshold (measure/movenet.h)
  PersonDetection d;
  d.score = p.score;
  const float bw = p.xmax - p.xmin, bh = p.ymax - p.ymin;
  // face box: nose, eyes, ears (COCO 0-4)
  float x0 = 1e30f, y0 = 1e30f, x1 = -1e30f, y1 = -1e30f;
  int nf = 0;
  for (int k = 0; k <= 4; ++k) {
    if (p.kp_score[k] <= kSeen) continue;
    x0 = std::min(x0, p.kp[k].x), x1 = std::max(x1, p.kp[k].x);
    y0 = std::min(y0, p.kp[k].y), y1 = std::max(y1, p.kp[k].y);
    ++nf;
  }
  if (nf >= 2) {
    const float side = std::max(1.5f * std::max(x1 - x0, y1 - y0), 0.1f * bh);
    const float cx = 0.5f * (x0 + x1), cy = 0.5f * (y0 + y1);
    d.xmin = cx - 0.5f * side, d.xmax = cx + 0.5f * side, d.ymin = cy - 0.5f * side, d.ymax = cy + 0.5f * side;
  } else {
    d.xmin = p.xmin, d.xmax = p.xmax, d.ymin = p.ymin, d.ymax = p.ymin + 0.2f * bh;
  }
  // body ROI: hip centre and a scale point towards the shoulders, from keypoints MoveNet is sure
  // of (kSure; its keypoints on a man seen from behind in basketball1.png score 0.1-0.3 and put
  // his hips 90 px low, which gave a ROI twice his size that the body net rejected); else the box
  constexpr float kSure = 0.3f;
  Vec2 hip{p.xmin + 0.5f * bw, p.ymin + 0.5f * bh};
  float r = 0.55f * std::max(bw, bh);
  if (p.kp_score[11] >= kSure && p.kp_score[12] >= kSure) {
    hip = {0.5f * (p.kp[11].x + p.kp[12].x), 0.5f * (p.kp[11].y + p.kp[12].y)};
    r = 0.5f * bh;
    for (int k = 0; k < kMoveNetKeypoints; ++k)
      if (p.kp_score[k] >= kSure) r = std::max(r, 1.1f * std::hypot(p.kp[k].x - hip.x, p.kp[k].y - hip.y));
  }
  Vec2 up{0.f, -1.f};
  if (p.kp_score[5] >= kSure && p.kp_score[6] >= kSure) {
    const float ux = 0.5f * (p.kp[5].x + p.kp[6].x) - hip.x, uy = 0.5f * (p.kp[5].y + p.kp[6].y) - hip.y;
    const float l = std::hypot(ux, uy);
    if (l > 1e-3f) up = {ux / l, uy / l};
  }
  d.roi = body_roi_from_alignment(hip, {hip.x + r * up.x, hip.y + r * up.y});
  return d;
}

bool same_face(const PersonDetection& a, const PersonDetection& b) {
  const float ix = std::min(a.xmax, b.xmax) - std::max(a.xmin, b.xmin);
  const float iy = std::min(a.ymax, b.ymax) - std::max(a.ymin, b.ymin);
  if (ix <= 0 || iy <= 0) return false;
  const float inter = ix * iy;
  const float sa = (a.xmax - a.xmin) * (a.ymax - a.ymin), sb = (b.xmax - b.xmin) * (b.ymax - b.ymin);
  const float small = std::min(sa, sb), uni = sa + sb - inter;
  return (uni > 0 && inter > 0.3f * uni) || (small > 0 && inter > 0.6f * small);
}

Status Frontend::detect_people(const ImageU8& img, float min_score, PersonDetection* out, int capacity, int* n) {
  return detect_people_tiled(img, min_score, 0, out, capacity, n);
}

Status Frontend::detect_people_tiled(const ImageU8& img, float min_score, int tile_rows, PersonDetection* out,
                                     int capacity, int* n) {
  *n = 0;
  if (img.channels() != 3 || img.empty())
    return Status::Errorf("detect_people: expected an RGB8 image, got %dx%dx%d", img.width(), img.height(),
                          img.channels());
  Impl& m = *impl_;
  int count = 0;
  if (m.opt.people_detector != "blazepose") {
    if (!m.movenet.ready()) return Status::Error("detect_people: no MoveNet here (init_shared without the detector)");
    int nm = 0;
    // every candidate is kept for last_movenet (most confident first: those scoring min_score or
    // more come first)
    m.nmn = 0;
    MTC_TRY(m.movenet.detect(img, 0.f, m.mn, &m.nmn));
    while (nm < m.nmn && m.mn[nm].score >= min_score) ++nm;
    for (int i = 0; i < nm && count < capacity; ++i) out[count++] = detection_from_movenet(m.mn[i]);
    if (m.opt.people_detector == "movenet") {
      *n = count;
      return Status::Ok();
    }
  }
  MTC_TRY(detect_all(m, img, letterbox_affine(img.width(), img.height(), 224, 224), min_score, out, capacity, &count));
  *n = count;
  if (tile_rows < 1 && m.opt.people_detector == "blazepose") return Status::Ok();
  // Square tiles of side T = 2H / (tile_rows + 1) (half-overlapping rows), columns spaced alike.
  const int W = img.width(), H = img.height();
  const float T = std::min(2.f * float(H) / float(tile_rows + 1), float(std::min(W, H)));
  const int cols = std::max(1, int(std::ceil((float(W) - T) / (0.5f * T))) + 1);
  for (int r = 0; r < tile_rows; ++r)
    for (int c = 0; c < cols; ++c) {
      Affine2 A;  // p_img = p_tensor * T / 224 + origin
      A.a = A.e = T / 224.f;
      A.c = cols > 1 ? (float(W) - T) * float(c) / float(cols - 1) : 0.5f * (float(W) - T);
      A.f = tile_rows > 1 ? (float(H) - T) * float(r) / float(tile_rows - 1) : 0.5f * (float(H) - T);
      const int before = count;
      MTC_TRY(detect_all(m, img, A, min_score, out, capacity, &count));
      // a person the tile cuts (body ROI reaching beyond the tile by more than a tenth of it) is
      // left to the whole-frame pass or the tile that holds them
      int k = before;
      for (int i = before; i < count; ++i) {
        const RotatedRect& q = out[i].roi;
        const float m = 0.1f * T, hw = 0.5f * q.w, hh = 0.5f * q.h;
        if (q.cx - hw >= A.c - m && q.cx + hw <= A.c + T + m && q.cy - hh >= A.f - m && q.cy + hh <= A.f + T + m)
          out[k++] = out[i];
      }
      count = k;
    }
  // merge: a detection whose face box overlaps a more confident one's is the same person seen by
  // two passes; most confident first. (The body ROIs of people standing side by side overlap by
  // most of their size, their faces do not: merging by body-ROI centres, within 0.35 ROI sizes,
  // left 1 of the 4 people of a group photo.)
  small_stable_sort(out, out + count, [](const PersonDetection& a, const PersonDetection& b) { return a.score > b.score; });
  int kept = 0;
  for (int i = 0; i < count; ++i) {
    bool dup = false;
    for (int k = 0; k < kept && !dup; ++k) dup = same_face(out[i], out[k]);
    if (!dup) out[kept++] = out[i];
  }
  *n = kept;
  return Status::Ok();
}

Status Frontend::detect_best_and_people(const ImageU8& img, PersonDetection* best, bool* found, float min_score,
                                        PersonDetection* out, int capacity, int* n) {
  *found = false;
  *n = 0;
  if (img.channels() != 3 || img.empty())
    return Status::Errorf("detect_best: expected an RGB8 image, got %dx%dx%d", img.width(), img.height(),
                          img.channels());
  Impl& m = *impl_;
  if (!m.det.net.input_count()) return Status::Error("frontend: no person detector here (init_shared without it)");
  const Affine2 L = letterbox_affine(img.width(), img.height(), 224, 224);
  MTC_TRY(warp_to_tensor(img, L, 224, 224, {-1.f, 1.f}, Border::kZeroOutside, m.det.net.input_data(0)));
  MTC_TRY_CTX(m.det.net.forward(), "blazepose-detector");
  // the net's output decoded twice: at detect_best's threshold (its one detection) and at MIN_SCORE
  for (int pass = 0; pass < 2; ++pass) {
    DecodeOptions o;
    o.min_score = pass == 0 ? m.opt.min_detection : min_score;
    int nd = 0;
    MTC_TRY(decode_detections(m.det.net.output_data(m.det_out), m.anchors, m.num_anchors, o, m.dets, &nd));
    nd = weighted_nms(m.dets, nd, 0.3f);
    const int cap = pass == 0 ? 1 : capacity;
    int count = 0;
    for (int i = 0; i < nd && count < cap; ++i) {
      const Detection d = detection_to_image(m.dets[i], L, 224, 224);
      PersonDetection& p = pass == 0 ? *best : out[count];
      p.score = d.score;
      p.xmin = d.xmin, p.ymin = d.ymin, p.xmax = d.xmax, p.ymax = d.ymax;
      p.roi = body_roi_from_alignment(d.kp[0], d.kp[1]);
      ++count;
    }
    if (pass == 0) *found = count == 1;
    else *n = count;
  }
  return Status::Ok();
}

Status Frontend::load_movenet() {
  Impl& m = *impl_;
  if (m.movenet.ready()) return Status::Ok();
  if (m.opt.people_detector == "blazepose") return Status::Error("frontend: load_movenet() with the blazepose people detector");
  if (!m.det.net.input_count()) return Status::Error("frontend: load_movenet() without a person detector (init_shared)");
  MTC_TRY(m.movenet.init(m.opt.models_dir, m.pool));
  return share_net_buffers(m);  // one arena and scratch with the others again, as init() plans them
}

bool Frontend::movenet_loaded() const { return impl_->movenet.ready(); }

Status Frontend::detect_movenet(const ImageU8& img, MoveNetPerson* out, int* n) {
  *n = 0;
  Impl& m = *impl_;
  if (!m.movenet.ready()) return Status::Error("detect_movenet: MoveNet is not loaded (people detector blazepose)");
  m.nmn = 0;
  MTC_TRY(m.movenet.detect(img, 0.f, m.mn, &m.nmn));
  *n = last_movenet(out);
  return Status::Ok();
}

Status Frontend::detect_movenet_square(const ImageU8& img, float x0, float y0, float side, float min_score,
                                       MoveNetPerson* out, int* n) {
  *n = 0;
  Impl& m = *impl_;
  if (!m.movenet.ready()) return Status::Error("detect_movenet_square: MoveNet is not loaded (people detector blazepose)");
  return m.movenet.detect_square(img, x0, y0, side, min_score, out, n);
}

int Frontend::last_movenet(MoveNetPerson* out) const {
  const Impl& m = *impl_;
  for (int i = 0; i < m.nmn; ++i) out[i] = m.mn[i];
  return m.nmn;
}

Status Frontend::detect_best(const ImageU8& img, PersonDetection* out, bool* found) {
  *found = false;
  if (img.channels() != 3 || img.empty())
    return Status::Errorf("detect_best: expected an RGB8 image, got %dx%dx%d", img.width(), img.height(),
                          img.channels());
  int count = 0;
  MTC_TRY(detect_all(*impl_, img, letterbox_affine(img.width(), img.height(), 224, 224), impl_->opt.min_detection, out,
                     1, &count));
  *found = count == 1;
  return Status::Ok();
}

Status Frontend::process(const ImageU8& img, int frame_index, Measurements* out, double time_s) {
  Impl& m = *impl_;
  const double t0 = now_ms();
  times_ = FrontendTimes();
  out->clear();
  out->frame = frame_index;
  out->width = img.width();
  out->height = img.height();
  body_roi_valid = face_roi_valid = false;
  hand_roi_valid[0] = hand_roi_valid[1] = false;
  if (img.channels() != 3 || img.empty())
    return Status::Errorf("frame %d: expected an RGB8 image, got %dx%dx%d", frame_index, img.width(), img.height(),
                          img.channels());
  if (!m.opt.tracking && !m.seeded) reset();  // a still starts afresh, unless given a person's ROI
  m.seeded = false;
  const double c0 = process_cpu_ms(), tc0 = thread_cpu_ms();
  const std::thread::id caller = std::this_thread::get_id();
  double caller_task_cpu = 0;  // CPU time of the concurrent tasks that ran on this thread
  // Concurrent tracked frame: with 2+ threads and ROIs from the previous frame, the body net, the
  // tracked hands and the tracked face need nothing from this frame but the image, so they run
  // as separate pool tasks, each net single-threaded (a net split across two vCPUs scales poorly;
  // whole nets side by side do not share work). A hand/face result is used below exactly where
  // the sequential order would run the same net on the same ROI (and dropped where it would not
  // run it: wrist or nose not visible, body lost), so the output bytes are the same for any
  // thread count.
  bool pre_body = false, pre_ok = false, spec_hand_ran[2] = {false, false}, spec_face_ran = false;
  RotatedRect pre_next;
  double task_ms[4] = {0, 0, 0, 0};
  if (m.opt.tracking && m.track_body && m.pool && m.pool->size() >= 2 &&
      ((m.opt.hands && (m.track_hand[0] || m.track_hand[1])) || (m.opt.face && m.track_face))) {
    int ids[4];
    int n = 0;
    ids[n++] = 0;  // biggest first: body, then the hands, then the face
    if (m.opt.hands && m.track_hand[0]) ids[n++] = 1;
    if (m.opt.hands && m.track_hand[1]) ids[n++] = 2;
    if (m.opt.face && m.track_face) ids[n++] = 3;
    for (int i = 0; i < n; ++i) m.task_status[i] = Status::Ok();
    char on_caller[4] = {0, 0, 0, 0};
    nn::Net* nets[4] = {&m.body.net, &m.hand[0].net, &m.hand[1].net, &m.face.net};
    for (int i = 0; i < n; ++i) nets[ids[i]]->set_pool(nullptr);
    auto task = [&](int t) {
      const double ts = now_ms(), tc = thread_cpu_ms();
      const int id = ids[t];
      if (id == 0) {
        out->clear_body();
        m.task_status[t] = run_body(m, img, m.next_body, out, &pre_ok, &pre_next);
      } else if (id == 1 || id == 2) {
        const int side = id - 1;
        m.spec_hand[side] = HandMeasurements();
        m.task_status[t] = run_hand(m, side, img, m.next_hand[side], &m.spec_hand[side], &m.spec_hand_ok[side]);
      } else {
        m.spec_face.clear_face();
        m.task_status[t] = run_face(m, img, m.next_face, &m.spec_face, &m.spec_face_ok);
      }
      task_ms[id] = now_ms() - ts;
      times_.task_cpu[id] = thread_cpu_ms() - tc;
      if (std::this_thread::get_id() == caller) on_caller[t] = 1;
    };
    m.pool->parallel_for(n, task);
    for (int i = 0; i < n; ++i)
      if (on_caller[i]) caller_task_cpu += times_.task_cpu[ids[i]];
    for (int i = 0; i < n; ++i) nets[ids[i]]->set_pool(m.pool);
    for (int i = 0; i < n; ++i)
      if (!m.task_status[i].ok()) return m.task_status[i].prepend("frame " + std::to_string(frame_index) + ": ");
    pre_body = true;
    for (int i = 1; i < n; ++i) {
      if (ids[i] == 3) spec_face_ran = true;
      else spec_hand_ran[ids[i] - 1] = true;
    }
    times_.concurrent = true;
  }
  // body: tracked ROI first; on a lost flag re-detect in the same frame (once)
  bool ok = false;
  for (int attempt = 0; attempt < 2 && !ok; ++attempt) {
    RotatedRect roi;
    if (m.track_body) {
      roi = m.next_body;
    } else {
      if (!m.opt.detect) break;  // one person of several: lost, not replaced by another
      const double td = now_ms();
      bool found = false;
      MTC_TRY_CTX(detect_person(m, img, &found, &roi), "frame " + std::to_string(frame_index));
      times_.detector += now_ms() - td;
      times_.detected = true;
      m.aux_filter.reset();  // a new track: the ROI smoothing starts afresh
      if (!found) break;
    }
    const bool was_tracking = m.track_body;
    RotatedRect next;
    if (attempt == 0 && pre_body) {  // ran above, concurrently with the hands and face
      ok = pre_ok;
      next = pre_next;
      times_.body += task_ms[0];
    } else {
      const double tb = now_ms();
      out->clear_body();
      MTC_TRY_CTX(run_body(m, img, roi, out, &ok, &next), "frame " + std::to_string(frame_index));
      times_.body += now_ms() - tb;
    }
    body_roi = roi;
    body_roi_valid = true;
    m.track_body = ok && roi_in_frame(next, img.width(), img.height(), kBodyMinOverlap);
    m.next_body = next;
    if (!ok && !was_tracking) break;  // a fresh detection that the body net rejects: nobody
    for (int pass = 0; ok && !was_tracking && !m.opt.tracking && pass < m.opt.refine_detected_roi; ++pass) {
      // the detector's ROI is coarse: run the body net again on the ROI its own alignment rows
      // give; if the flag drops there, keep the previous pass
      m.scratch = *out;
      const Vec2 prev_aux[2] = {m.aux[0], m.aux[1]};
      const RotatedRect prev_roi = body_roi, r2 = next;
      const double t2 = now_ms();
      out->clear_body();
      MTC_TRY_CTX(run_body(m, img, r2, out, &ok, &next), "frame " + std::to_string(frame_index));
      times_.body += now_ms() - t2;
      if (!ok) {
        *out = m.scratch;
        m.aux[0] = prev_aux[0];
        m.aux[1] = prev_aux[1];
        next = r2;
        ok = true;
        body_roi = prev_roi;
        break;
      }
      body_roi = r2;
      m.track_body = roi_in_frame(next, img.width(), img.height(), kBodyMinOverlap);
      m.next_body = next;
    }
  }
  if (out->body_found && m.track_body && m.opt.smooth_body_roi) {
    // next frame's ROI from the filtered alignment points (MediaPipe's pose graph smooths them
    // always, so that a still subject keeps a steady crop)
    Vec2 a[2] = {m.aux[0], m.aux[1]};
    m.aux_filter.apply(time_s >= 0 ? time_s : frame_index / m.opt.fps, a);
    m.next_body = body_roi_from_alignment(a[0], a[1]);
    m.track_body = roi_in_frame(m.next_body, img.width(), img.height(), kBodyMinOverlap);
  }
  if (!out->body_found) {
    m.aux_filter.reset();
    out->clear();
    out->frame = frame_index;
    out->width = img.width();
    out->height = img.height();
    m.track_hand[0] = m.track_hand[1] = m.track_face = false;
    times_.total = now_ms() - t0;
    times_.cpu = process_cpu_ms() - c0;
    return Status::Ok();
  }
  // hands (side 0 = subject's left)
  const double th = now_ms();
  for (int side = 0; side < 2 && m.opt.hands; ++side) {
    const int wrist = side ? kRightWrist : kLeftWrist, index = side ? kRightIndex : kLeftIndex,
              pinky = side ? kRightPinky : kLeftPinky;
    HandMeasurements& h = out->hand[side];
    if (out->body[wrist].conf < m.opt.min_wrist_visibility) {
      m.track_hand[side] = false;
      continue;
    }
    const bool fresh = !m.track_hand[side];
    RotatedRect roi = fresh ? hand_roi_from_body({out->body[wrist].x, out->body[wrist].y},
                                                 {out->body[index].x, out->body[index].y},
                                                 {out->body[pinky].x, out->body[pinky].y})
                            : m.next_hand[side];
    bool hok = false;
    if (!fresh && spec_hand_ran[side]) {  // the same net on the same ROI, run concurrently above
      h = m.spec_hand[side];
      hok = m.spec_hand_ok[side];
      times_.hands += task_ms[1 + side];
    } else {
      MTC_TRY(run_hand(m, side, img, roi, &h, &hok));
    }
    for (int pass = 0; hok && fresh && pass < m.opt.refine_part_roi; ++pass) {
      // refine a body-derived ROI from the hand's own landmarks
      for (int i = 0; i < kHandCount; ++i) m.pts[i] = {h.kp[i].x, h.kp[i].y};
      roi = hand_roi_from_hand(m.pts);
      h = HandMeasurements();
      MTC_TRY(run_hand(m, side, img, roi, &h, &hok));
    }
    hand_roi[side] = roi;
    hand_roi_valid[side] = true;
    if (!hok) {
      m.track_hand[side] = false;
      const float f = h.flag, hd = h.handedness;
      h = HandMeasurements();  // reported missing, not guessed
      h.flag = f;
      h.handedness = hd;
      continue;
    }
    // the body side decides left/right; the net's handedness is checked against it and recorded
    h.handedness_agrees = (h.handedness >= 0.5f) == (side == 1);
    for (int i = 0; i < kHandCount; ++i) m.pts[i] = {h.kp[i].x, h.kp[i].y};
    m.next_hand[side] = hand_roi_from_hand(m.pts);
    m.track_hand[side] = m.opt.tracking && roi_in_frame(m.next_hand[side], img.width(), img.height(), kPartMinOverlap);
  }
  times_.hands += now_ms() - th;  // plus the concurrent tasks' time, added above
  // face
  const double tf = now_ms();
  if (m.opt.face && out->body[kNose].conf >= m.opt.min_face_visibility) {
    const bool fresh = !m.track_face;
    Vec2 b[kBodyCount];
    for (int i = 0; i < kBodyCount; ++i) b[i] = {out->body[i].x, out->body[i].y};
    RotatedRect roi = fresh ? face_roi_from_body(b) : m.next_face;
    bool fok = false;
    if (!fresh && spec_face_ran) {  // ran concurrently above
      copy_face(m.spec_face, out);
      fok = m.spec_face_ok;
      times_.face += task_ms[3];
    } else {
      MTC_TRY(run_face(m, img, roi, out, &fok));
    }
    for (int pass = 0; fok && fresh && pass < m.opt.refine_part_roi; ++pass) {
      for (int i = 0; i < kFaceCount; ++i) m.pts[i] = {out->face[i].x, out->face[i].y};
      roi = face_roi_from_mesh(m.pts);
      out->clear_face();
      MTC_TRY(run_face(m, img, roi, out, &fok));
    }
    face_roi = roi;
    face_roi_valid = true;
    if (fok) {
      for (int i = 0; i < kFaceCount; ++i) m.pts[i] = {out->face[i].x, out->face[i].y};
      m.next_face = face_roi_from_mesh(m.pts);
      m.track_face = m.opt.tracking && roi_in_frame(m.next_face, img.width(), img.height(), kPartMinOverlap);
    } else {
      const float f = out->face_flag;
      out->clear_face();
      out->face_flag = f;
      m.track_face = false;
    }
  } else {
    m.track_face = false;
  }
  times_.face += now_ms() - tf;
  times_.total = now_ms() - t0;
  times_.cpu = process_cpu_ms() - c0;
  times_.serial_cpu = thread_cpu_ms() - tc0 - caller_task_cpu;
  return Status::Ok();
}


}  // namespace measure
}  // namespace mtc
