// tools/e2e/score.cpp — `e2e score`: the four systems on the rendered frames, the metrics of
// tools/e2e/metrics.h per frame and per condition, one table printed and the same as JSON.
//   holistic   MediaPipe Holistic itself (CPU), its world landmarks (tools/e2e/holistic.sh)
//   body_world BlazePose's world landmarks inside mtc's stage 1 (measure::Measurements::body_world)
//   mtc_s2     mtc stages 1-2 per frame (video warm starts, no stage 3)
//   mtc_s3     mtc stages 1-3 on the clip
//   mtc_s3_sm  (--smooth L, default kDefaultSmoothLag as `mtc capture` in video; 0: no row) mtc_s3 through capture::MotionSmoother (capture/smooth.h) with lag L and
//              --smooth-sigma S (frames; default the library's, kSigmaPerLag x L), as `mtc capture --smooth L`
// mtc runs with the true focal length (CaptureOptions::focal_px), as a user who knows the camera.
// E2E_DEBUG=1: per frame the plausibility outcome (capture.h) and the joint angles beyond the
// model's limits, and frame 0's root-aligned joints of every system, on stderr.
// E2E_DUMP=FILE: appends per frame one line for the truth and one per system: clip, frame, part,
// system (gt, holistic, body_world, mtc_s2, mtc_s3), found, azimuth (deg), distance (m), then the 12
// common joints x y z (camera frame for gt and mtc, the landmarks' own hip-centred frame for the
// world landmarks; metres), for error analyses outside this tool.
// E2E_CUES=FILE: appends per frame (mtc_s2 run) the front/back cues of docs/e2e.md "Front/back"
// beside the truth: truth_front (the true torso normal points to the camera: (left x up).z < 0,
// camera frame), stage 1's found flag, measure::world_facing of the measurements the fit used,
// per hand found / flag / handedness, face found / flag, nose and ear visibilities, world z of
// nose, ears, shoulders, the 2D labels' (left x up) sign term (image px², y down) of BlazePose and
// of the truth, the fit's person flag and facing (m²), and FrameResult::facing_swapped.
// E2E_THETA=FILE: appends per frame and mtc run (0 stages 1-2, 1 stages 1-3): clip, frame, part, run,
// person flag, the fit's 66 body θ components (joints 0..21, axis-angle radians), the truth's 66.
// E2E_FREE_HANDS=0: stage 3 with the hands' θ fixed at stage 2's (track::TrackOptions::free_hands).
// E2E_FACING=1: CaptureOptions::facing_check on; E2E_MOVENET=1: CaptureOptions::movenet_fallback. E2E_COLD=1: the mtc_s2 run restarts (detection
// and cold fit) at every frame.
// --part tuning|heldout scores only that part's clips.
// E2E_SMOOTH_SWEEP="L:S L:S ...": after the table, one line per (lag L, sigma S frames) with
// mtc_s3 smoothed so, over all the frames scored (for choosing L and S on the tuning part);
// "L:St": with the windows cut at a segment's ends (SmoothOptions::truncate_ends); "L:Sl": cut,
// with the local linear estimate (SmoothOptions::linear_ends).
// --limit-weight W: stage 2's joint-limit weight (CaptureOptions::joint_limit_weight; default: mtc's).
// --pof-weight W: stage 2's body POF weight w_POF^B (CaptureOptions::body_pof_weight; default: mtc's).
// On stderr after each clip: stage 2's mean thread CPU per frame so far (a timing: not in the JSON).
// --pitch-estimate / --no-pitch-estimate: CaptureOptions::estimate_pitch on / off (default: its
// default); with it on, one line per clip gives the estimate at the clip's end beside the truth.
// E2E_PITCHLOG=FILE: appends per frame (mtc_s2 run) clip, frame, part, true elevation (deg), focal
// (px), width, height, stage 1's found flag, the fit's person flag, the 33 BlazePose 2D landmarks
// (x y visibility, px), the 33 world landmarks (x y z, m), the fit's and the truth's pelvis and
// neck (camera frame, m) and the fit's rms reprojection (px), for pitch estimators outside this tool.
// E2E_PITCH_FILE=FILE ("clip degrees" lines): mtc is given that pitch for the clip (a two-pass
// estimate); E2E_PITCH_FIXED=DEG: the same pitch for every clip.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "capture/capture.h"
#include "capture/smooth.h"
#include "core/thread_pool.h"
#include "gt.h"
#include "io/image_codec.h"
#include "metrics.h"
#include "model/body_model.h"

using namespace mtc;
using namespace mtc::e2e;
namespace M = mtc::model;

namespace {

int fail(const std::string& msg) {
  std::fprintf(stderr, "e2e score: %s\n", msg.c_str());
  return 1;
}

constexpr int kSystems = 5;
const char* const kSystemNames[kSystems] = {"holistic", "body_world", "mtc_s2", "mtc_s3", "mtc_s3_sm"};

// SEQ (one clip's mtc results in frame order) through the fixed-lag smoother of `mtc capture
// --smooth` (capture/smooth.h) into OUT.
Status smooth_clip(const capture::Capture& cap, const capture::SmoothOptions& so,
                   const std::vector<capture::FrameResult>& seq, std::vector<capture::FrameResult>* out) {
  capture::MotionSmoother sm;
  MTC_TRY(sm.init(cap, so, 1, false, cap.camera().width, cap.camera().height));
  out->assign(seq.size(), capture::FrameResult());
  std::unique_ptr<capture::PersonFrame> in(new capture::PersonFrame), res(new capture::PersonFrame);
  in->person_id = 0;
  size_t done = 0;
  auto drain = [&] {
    int n = 0, idx = 0;
    const ImageU8* im = nullptr;
    while (sm.pop(res.get(), &n, &idx, &im)) (*out)[done++] = res->r;
  };
  for (const capture::FrameResult& r : seq) {
    in->r = r;
    sm.push(r.frame, in.get(), 1, nullptr);
    drain();
  }
  sm.finish();
  drain();
  if (done != seq.size()) return Status::Error("smoothing: frames lost");
  return Status::Ok();
}

// Holistic's landmarks of one clip (tools/e2e/holistic_drive.js): per frame
//   frame INDEX
//   pose N / pose_world N / left_hand N / right_hand N, each followed by N rows "x y z visibility"
//   (image px, z scaled like x; world in metres)
struct HolisticFrame {
  std::vector<double> pose, world, hand[2];  // 4 numbers per landmark
};
Status read_holistic(const std::string& path, std::vector<HolisticFrame>* out) {
  std::ifstream in(path);
  if (!in) return Status::Error(path + ": cannot open (run tools/e2e/holistic.sh)");
  std::string key;
  int idx = -1;
  while (in >> key) {
    if (key == "#") {
      std::getline(in, key);
      continue;
    }
    if (key == "frame") {
      in >> idx;
      if (idx < 0 || idx > 100000) return Status::Error(path + ": bad frame index");
      if (int(out->size()) <= idx) out->resize(idx + 1);
      continue;
    }
    int n = 0;
    in >> n;
    if (!in || idx < 0 || n < 0 || n > 1000) return Status::Error(path + ": bad block '" + key + "'");
    std::vector<double>* v = key == "pose" ? &(*out)[idx].pose : key == "pose_world" ? &(*out)[idx].world
                           : key == "left_hand" ? &(*out)[idx].hand[0] : key == "right_hand" ? &(*out)[idx].hand[1] : nullptr;
    std::vector<double> tmp(4 * size_t(n));
    for (double& x : tmp) in >> x;
    if (!in) return Status::Error(path + ": truncated block '" + key + "'");
    if (v) *v = tmp;
  }
  return Status::Ok();
}

std::string bin_dist(double d) { return d < 3 ? "dist <3m" : d < 5 ? "dist 3-5m" : "dist >=5m"; }
std::string bin_az(double a) {
  const double x = std::fabs(a);
  return x <= 45 ? "az front" : x <= 135 ? "az side" : "az back";
}
std::string bin_el(double e) { return e < 15 ? "el <15" : e < 30 ? "el 15-30" : "el >=30"; }

std::vector<std::string> groups_of(const GtClip& c, const GtFrame& g) {
  const std::string p = c.part + "/";
  char res[32];
  std::snprintf(res, sizeof res, "%dx%d", c.width, c.height);
  return {"all", c.part, p + bin_dist(g.distance_m), p + bin_az(g.azimuth_deg), p + bin_el(g.elevation_deg),
          p + (g.partial ? "partial" : "whole body"), p + (g.occluded ? "occluded" : "unoccluded"), p + res};
}

Truth truth_of(const GtFrame& g) {
  Truth t;
  for (int j = 0; j < kCommon; ++j) {
    const int o = kCommonJoints[j][0];
    for (int k = 0; k < 3; ++k) t.body[j][k] = g.joints[o][k];
    t.uv[j][0] = g.uv[o][0], t.uv[j][1] = g.uv[o][1];
    t.vis[j] = g.vis[o];
  }
  for (int h = 0; h < 2; ++h) {
    const int w = h == 0 ? M::kWristL : M::kWristR, b = h == 0 ? M::kHandL : M::kHandR;
    for (int k = 0; k < 3; ++k) t.hand[h][0][k] = g.joints[w][k];
    for (int q = 0; q < 20; ++q)
      for (int k = 0; k < 3; ++k) t.hand[h][1 + q][k] = g.joints[b + q][k];
  }
  t.box_h = std::max(1.0, g.box[3] - g.box[1]);
  return t;
}

void params_of(const capture::FrameResult& r, M::Params* p) {
  *p = M::Params();
  std::memcpy(p->theta, r.theta, sizeof p->theta);
  for (int k = 0; k < r.num_shape && k < M::kMaxShape; ++k) p->phi[k] = r.phi[k];
  for (int k = 0; k < r.num_expr && k < M::kMaxExpr; ++k) p->sigma[k] = r.sigma[k];
  std::memcpy(p->t, r.t, sizeof p->t);
}

// PVE (depth-aligned, root-aligned) and the expression error of an mtc frame, mm.
struct MeshScorer {
  const M::BodyModel* m = nullptr;
  M::Evaluator ev;
  std::vector<double> vp, vg;
  void score(const capture::FrameResult& r, const GtFrame& g, Pred* p) {
    M::Params pp;
    params_of(r, &pp);
    const int V = m->num_vertices();
    vp.resize(3 * size_t(V)), vg.resize(3 * size_t(V));
    ev.vertices(pp, vp.data(), nullptr, 0, nullptr);
    ev.vertices(g.psi, vg.data(), nullptr, 0, nullptr);
    double rp[3], rg[3];
    for (int k = 0; k < 3; ++k) rp[k] = 0.5 * (r.joints3d[1][k] + r.joints3d[2][k]), rg[k] = 0.5 * (g.joints[1][k] + g.joints[2][k]);
    const double s = rp[2] > 1e-6 ? rg[2] / rp[2] : 1.0;
    double e = 0;
    for (int v = 0; v < V; ++v) {
      double d2 = 0;
      for (int k = 0; k < 3; ++k) d2 += std::pow(s * (vp[3 * v + k] - rp[k]) - (vg[3 * v + k] - rg[k]), 2);
      e += std::sqrt(d2);
    }
    p->pve_mm = 1000 * e / V;
    const int F = m->num_expr_vertices(), E = m->num_expr();
    double ee = 0;
    for (int i = 0; i < F; ++i) {
      double d[3] = {0, 0, 0};
      for (int k = 0; k < E; ++k) {
        const double ds = pp.sigma[k] - g.psi.sigma[k];
        if (ds == 0) continue;
        const float* b = m->expr_basis() + (size_t(k) * F + i) * 3;
        for (int a = 0; a < 3; ++a) d[a] += ds * b[a];
      }
      ee += std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    }
    p->expr_mm = F ? 1000 * ee / F : -1;
  }
};

Pred pred_mtc(const capture::FrameResult& r) {
  Pred p;
  p.found = r.person;
  if (!p.found) return p;
  p.camera_frame = true, p.has_uv = true;
  for (int j = 0; j < kCommon; ++j) {
    const int o = kCommonJoints[j][0];
    for (int k = 0; k < 3; ++k) p.body[j][k] = r.joints3d[o][k];
    p.uv[j][0] = r.joints2d[o][0], p.uv[j][1] = r.joints2d[o][1];
  }
  for (int h = 0; h < 2; ++h) {
    p.has_hand[h] = r.seen[1 + h];
    const int w = h == 0 ? M::kWristL : M::kWristR, b = h == 0 ? M::kHandL : M::kHandR;
    for (int k = 0; k < 3; ++k) p.hand[h][0][k] = r.joints3d[w][k];
    for (int q = 0; q < 20; ++q)
      for (int k = 0; k < 3; ++k) p.hand[h][1 + q][k] = r.joints3d[b + q][k];
  }
  return p;
}

Pred pred_world(const measure::Measurements& m) {
  Pred p;
  p.found = m.body_found;
  if (!p.found) return p;
  p.has_uv = true;
  for (int j = 0; j < kCommon; ++j) {
    const int b = kCommonJoints[j][1];
    p.body[j][0] = m.body_world[b].x, p.body[j][1] = m.body_world[b].y, p.body[j][2] = m.body_world[b].z;
    p.uv[j][0] = m.body[b].x, p.uv[j][1] = m.body[b].y;
  }
  for (int h = 0; h < 2; ++h) {
    p.has_hand[h] = m.hand[h].found;
    for (int q = 0; q < 21; ++q)
      p.hand[h][q][0] = m.hand[h].world[q].x, p.hand[h][q][1] = m.hand[h].world[q].y, p.hand[h][q][2] = m.hand[h].world[q].z;
  }
  return p;
}

Pred pred_holistic(const HolisticFrame& f) {
  Pred p;
  p.found = f.world.size() >= 4 * 33 && f.pose.size() >= 4 * 33;
  if (!p.found) return p;
  p.has_uv = true;
  for (int j = 0; j < kCommon; ++j) {
    const int b = kCommonJoints[j][1];
    for (int k = 0; k < 3; ++k) p.body[j][k] = f.world[4 * b + k];
    p.uv[j][0] = f.pose[4 * b], p.uv[j][1] = f.pose[4 * b + 1];
  }
  for (int h = 0; h < 2; ++h) {
    p.has_hand[h] = f.hand[h].size() >= 4 * 21;
    if (p.has_hand[h])
      for (int q = 0; q < 21; ++q)
        for (int k = 0; k < 3; ++k) p.hand[h][q][k] = f.hand[h][4 * q + k];
  }
  return p;
}

std::string jnum(double v, int prec = 2) {
  if (!std::isfinite(v)) return "null";
  char b[48];
  std::snprintf(b, sizeof b, "%.*f", prec, v);
  return b;
}
std::string cell(double v, int prec = 1) { return std::isfinite(v) ? jnum(v, prec) : "-"; }

}  // namespace

int cmd_score(int argc, char** argv) {
  std::string data, frames, holistic, json_out, models = "models", body_net = "full", only_part;
  int threads = 2;
  bool per_frame = false, no_track = false, known_gravity = false;
  int pitch_estimate = -1;  // CaptureOptions::estimate_pitch: -1 its default, 0 off, 1 on
  double limit_weight = -1;  // CaptureOptions::joint_limit_weight: < 0 its default
  double pof_weight = -1;    // CaptureOptions::body_pof_weight: < 0 its default
  capture::SmoothOptions smooth;  // --smooth L, --smooth-sigma S (mtc_s3_sm; default L: `mtc capture`'s in video)
  smooth.lag = capture::kDefaultSmoothLag;
  std::vector<capture::SmoothOptions> sweep;  // E2E_SMOOTH_SWEEP
  if (const char* sw = std::getenv("E2E_SMOOTH_SWEEP")) {
    std::istringstream ss(sw);
    for (std::string tok; ss >> tok;) {
      capture::SmoothOptions o;
      o.lag = std::atoi(tok.c_str());
      const size_t c = tok.find(':');
      if (c != std::string::npos) o.sigma = std::atof(tok.c_str() + c + 1);
      o.truncate_ends = tok.back() == 't' || tok.back() == 'l';  // "L:St": windows cut at the ends (SmoothOptions::truncate_ends)
      o.linear_ends = tok.back() == 'l';  // "L:Sl": cut, local linear (SmoothOptions::linear_ends)
      sweep.push_back(o);
    }
  }
  std::vector<Acc> sweep_acc(sweep.size());
  std::string pitch_lines;  // per clip: the camera pitch mtc estimated beside the true one
  std::map<std::string, double> clip_elevation;  // the camera's pitch below the horizontal, degrees
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--per-frame") { per_frame = true; continue; }
    if (a == "--no-track") { no_track = true; continue; }
    if (a == "--known-gravity") { known_gravity = true; continue; }
    if (a == "--pitch-estimate") { pitch_estimate = 1; continue; }
    if (a == "--no-pitch-estimate") { pitch_estimate = 0; continue; }
    if (i + 1 >= argc) return fail("option " + a + " needs a value");
    const std::string v = argv[++i];
    if (a == "--data") data = v;
    else if (a == "--frames") frames = v;
    else if (a == "--holistic") holistic = v;
    else if (a == "--json") json_out = v;
    else if (a == "--models") models = v;
    else if (a == "--body-net") body_net = v;
    else if (a == "--threads") threads = std::atoi(v.c_str());
    else if (a == "--part") only_part = v;
    else if (a == "--limit-weight") limit_weight = std::atof(v.c_str());
    else if (a == "--pof-weight") pof_weight = std::atof(v.c_str());
    else if (a == "--smooth") smooth.lag = std::atoi(v.c_str());
    else if (a == "--smooth-sigma") smooth.sigma = std::atof(v.c_str());
    else return fail("unknown option " + a);
  }
  if (data.empty()) return fail("needs --data DIR (e2e gen's output)");
  if (frames.empty()) frames = data;
  std::vector<std::string> clips;
  {
    std::ifstream in(data + "/clips.txt");
    if (!in) return fail(data + "/clips.txt: cannot open (run e2e gen)");
    std::string line;
    while (std::getline(in, line))
      if (!line.empty()) {
        std::istringstream ls(line);
        std::string name, part;
        ls >> name >> part;
        for (std::string tok; ls >> tok;)
          if (tok.rfind("el=", 0) == 0) clip_elevation[name] = std::atof(tok.c_str() + 3);
        if (only_part.empty() || part == only_part) clips.push_back(name);
      }
  }
  M::BodyModel model;
  Status st = M::BodyModel::load_file(models + "/body.mtcmodel", &model);
  if (!st.ok()) return fail(st.message());
  MeshScorer ms;
  ms.m = &model;
  if (!(st = ms.ev.init(&model)).ok()) return fail(st.message());
  ThreadPool pool(threads);
  std::map<std::string, Acc> acc[kSystems];
  std::vector<std::string> group_order;
  std::string frames_json;
  long total = 0;
  // plausibility (capture.h) per mtc run: frames rejected (person = false after stage 1 found a
  // body), kept with low confidence, re-initialised
  long rejected[2] = {0, 0}, lowconf[2] = {0, 0}, reinit[2] = {0, 0}, bits[2][5] = {};
  // stage 2's thread CPU (CaptureOptions' timing, ms) per mtc run over the frames stage 1 found a body
  double cpu2[2] = {0, 0};
  long cpu2_frames[2] = {0, 0};
  for (const std::string& name : clips) {
    GtClip gt;
    if (!(st = read_gt(data + "/" + name + "/gt.txt", &gt)).ok()) return fail(st.message());
    const int N = int(gt.frames.size());
    std::vector<ImageU8> img(N);
    for (int f = 0; f < N; ++f) {
      const std::string p = frames + "/" + name + "/" + gt.frames[f].image;
      if (!(st = io::read_image(p, &img[f])).ok()) return fail(st.message());
      if (img[f].width() != gt.width || img[f].height() != gt.height || img[f].channels() != 3)
        return fail(p + ": expected " + std::to_string(gt.width) + "x" + std::to_string(gt.height) + " RGB");
    }
    std::vector<std::vector<Pred>> preds(kSystems, std::vector<Pred>(N));
    std::vector<HolisticFrame> hol;
    if (!holistic.empty()) {
      if (!(st = read_holistic(holistic + "/" + name + ".txt", &hol)).ok()) return fail(st.message());
      for (int f = 0; f < N && f < int(hol.size()); ++f) preds[0][f] = pred_holistic(hol[f]);
    }
    capture::FrameResult* r = new capture::FrameResult;
    std::vector<capture::FrameResult> seq3(static_cast<size_t>(N));  // mtc_s3's results (smoothing)
    std::vector<std::vector<Pred>> sweep_preds(sweep.size());
    std::unique_ptr<capture::Capture> cap3;  // mtc_s3's Capture
    for (int run = 0; run < 2; ++run) {
      if (run == 1 && no_track) break;
      capture::CaptureOptions co;
      co.models_dir = models;
      co.body_net = body_net;
      co.track = run == 1;
      co.video = true;
      co.fps = gt.fps;
      co.focal_px = gt.focal_px;
      co.joint_limit_weight = limit_weight;
      co.body_pof_weight = pof_weight;
      if (known_gravity) {  // the camera's pitch (clips.txt el=, no roll: tools/e2e/e2e.cpp look_at)
        const double el = clip_elevation[name] * M_PI / 180;
        co.has_gravity = true;
        co.gravity_down[0] = 0, co.gravity_down[1] = std::cos(el), co.gravity_down[2] = std::sin(el);
      }
      if (pitch_estimate >= 0) co.estimate_pitch = pitch_estimate == 1;
      if (const char* pf = std::getenv("E2E_PITCH_FILE")) {  // per clip: "name degrees" lines
        std::ifstream in(pf);
        std::string cn;
        double deg;
        while (in >> cn >> deg)
          if (cn == name) {
            const double el = deg * M_PI / 180;
            co.has_gravity = true;
            co.gravity_down[0] = 0, co.gravity_down[1] = std::cos(el), co.gravity_down[2] = std::sin(el);
          }
      }
      if (const char* fp = std::getenv("E2E_PITCH_FIXED")) {  // every clip's pitch set to one value (degrees)
        const double el = std::atof(fp) * M_PI / 180;
        co.has_gravity = true;
        co.gravity_down[0] = 0, co.gravity_down[1] = std::cos(el), co.gravity_down[2] = std::sin(el);
      }
      if (const char* fc = std::getenv("E2E_FACING")) co.facing_check = std::atoi(fc) != 0;
      if (const char* mf = std::getenv("E2E_MOVENET")) co.movenet_fallback = std::atoi(mf) != 0;
      if (const char* fh = std::getenv("E2E_FREE_HANDS")) co.track_options.free_hands = std::atoi(fh) != 0;
      if (std::getenv("E2E_COLD") && run == 0) co.video = false;  // every frame a cold fit (cue measurements)
      std::unique_ptr<capture::Capture> capp(new capture::Capture);
      capture::Capture& cap = *capp;
      if (!(st = cap.init(co, gt.width, gt.height, &pool)).ok()) return fail(st.message());
      for (int f = 0; f < N; ++f) {
        if (!co.video) cap.reset();
        if (!(st = cap.process(img[f], f, r)).ok()) return fail(name + ": " + st.message());
        Pred p = pred_mtc(*r);
        if (r->person) ms.score(*r, gt.frames[f], &p);
        preds[2 + run][f] = p;
        if (run == 1) seq3[size_t(f)] = *r;
        if (r->implausible) {
          const bool rej = !r->person && cap.measurements().body_found;
          rejected[run] += rej, lowconf[run] += r->person && r->confidence[0] <= capture::kImplausibleConfidence;
          for (int b = 0; b < 5; ++b) bits[run][b] += (r->implausible >> b) & 1;
        }
        reinit[run] += r->reinitialised;
        if (cap.measurements().body_found) cpu2[run] += r->cpu_stage2, ++cpu2_frames[run];
        if (std::getenv("E2E_DEBUG"))
          std::fprintf(stderr, "%s run %d frame %d: person %d implausible %d reinit %d rms %.1f px\n", name.c_str(), run, f,
                       int(r->person), r->implausible, int(r->reinitialised), r->rms_reproj_px);
        if (std::getenv("E2E_DEBUG"))
          for (int d = 3; d < 66; ++d) {
            const double v = r->theta[d / 3][d % 3], g = gt.frames[f].psi.theta[d / 3][d % 3];
            if (v < model.limit_lo()[d] - 0.35 || v > model.limit_hi()[d] + 0.35 || g < model.limit_lo()[d] - 0.35 || g > model.limit_hi()[d] + 0.35)
              std::fprintf(stderr, "   dof %d (%s) fit %.2f gt %.2f limits [%.2f, %.2f]\n", d, M::kJointNames[d / 3], v, g,
                           model.limit_lo()[d], model.limit_hi()[d]);
          }
        if (const char* tf = std::getenv("E2E_THETA")) {  // per frame and run: the fit's and the truth's body θ
          if (FILE* fo = std::fopen(tf, "a")) {
            std::fprintf(fo, "%s %d %s %d %d", name.c_str(), f, gt.part.c_str(), run, int(r->person));
            for (int d = 0; d < 3 * M::kNumBodyJoints; ++d) std::fprintf(fo, " %.4f", r->theta[d / 3][d % 3]);
            for (int d = 0; d < 3 * M::kNumBodyJoints; ++d) std::fprintf(fo, " %.4f", gt.frames[f].psi.theta[d / 3][d % 3]);
            std::fprintf(fo, "\n");
            std::fclose(fo);
          }
        }
        if (run == 0) preds[1][f] = pred_world(cap.measurements());
        if (run == 0)
          if (const char* pl = std::getenv("E2E_PITCHLOG")) {  // stage 1's body (2D px, world m) and the fit, per frame
            FILE* lf = std::fopen(pl, "a");
            const measure::Measurements& m = cap.measurements();
            if (lf) {
              std::fprintf(lf, "%s %d %s %.2f %.2f %d %d %d %d", name.c_str(), f, gt.part.c_str(), clip_elevation[name], gt.focal_px,
                           gt.width, gt.height, int(m.body_found), int(r->person));
              for (int k = 0; k < 33; ++k) std::fprintf(lf, " %.2f %.2f %.3f", m.body[k].x, m.body[k].y, m.body[k].conf);
              for (int k = 0; k < 33; ++k) std::fprintf(lf, " %.4f %.4f %.4f", m.body_world[k].x, m.body_world[k].y, m.body_world[k].z);
              for (int j : {int(M::kPelvis), int(M::kNeck)}) std::fprintf(lf, " %.4f %.4f %.4f", r->joints3d[j][0], r->joints3d[j][1], r->joints3d[j][2]);
              for (int j : {int(M::kPelvis), int(M::kNeck)})
                std::fprintf(lf, " %.4f %.4f %.4f", gt.frames[f].joints[j][0], gt.frames[f].joints[j][1], gt.frames[f].joints[j][2]);
              std::fprintf(lf, " %.3f\n", r->rms_reproj_px);
              std::fclose(lf);
            }
          }
        if (run == 0) {
          if (const char* cues = std::getenv("E2E_CUES")) {  // front/back cues beside the truth
            FILE* cf = std::fopen(cues, "a");
            const measure::Measurements& m = cap.measurements();
            const GtFrame& g = gt.frames[f];
            // truth: forward = left x up (camera frame); facing the camera when forward.z < 0
            double lft[3], up[3];
            for (int k = 0; k < 3; ++k) {
              lft[k] = g.joints[M::kShoulderL][k] + g.joints[M::kHipL][k] - g.joints[M::kShoulderR][k] - g.joints[M::kHipR][k];
              up[k] = g.joints[M::kNeck][k] - g.joints[M::kPelvis][k];
            }
            const double fz = lft[0] * up[1] - lft[1] * up[0];
            double wl[3], wu[3];
            const measure::Point3* W = m.body_world;
            wl[0] = W[11].x + W[23].x - W[12].x - W[24].x, wl[1] = W[11].y + W[23].y - W[12].y - W[24].y;
            wu[0] = 0.5 * (W[11].x + W[12].x - W[23].x - W[24].x), wu[1] = 0.5 * (W[11].y + W[12].y - W[23].y - W[24].y);
            const double wfz = wl[0] * wu[1] - wl[1] * wu[0];
            if (cf) {
              std::fprintf(cf, "%s %d %s az %.0f truth_front %d found %d wfz %.4f", name.c_str(), f, gt.part.c_str(), g.azimuth_deg,
                           int(fz < 0), int(m.body_found), wfz);
              for (int h = 0; h < 2; ++h)
                std::fprintf(cf, " hand%d %d %.3f %.3f", h, int(m.hand[h].found), m.hand[h].flag, m.hand[h].handedness);
              std::fprintf(cf, " face %d %.3f vis_nose %.3f ear %.3f %.3f", int(m.face_found), m.face_flag, m.body[0].conf,
                           m.body[7].conf, m.body[8].conf);
              std::fprintf(cf, " nosez %.3f earz %.3f %.3f shz %.3f %.3f", W[0].z, W[7].z, W[8].z, W[11].z, W[12].z);
              const measure::Keypoint* B = m.body;  // image: 2D labels' facing (same sign rule, y down)
              const double il[2] = {B[11].x + B[23].x - B[12].x - B[24].x, B[11].y + B[23].y - B[12].y - B[24].y};
              const double iu[2] = {B[11].x + B[12].x - B[23].x - B[24].x, B[11].y + B[12].y - B[23].y - B[24].y};
              const double gl[2] = {g.uv[M::kShoulderL][0] + g.uv[M::kHipL][0] - g.uv[M::kShoulderR][0] - g.uv[M::kHipR][0],
                                    g.uv[M::kShoulderL][1] + g.uv[M::kHipL][1] - g.uv[M::kShoulderR][1] - g.uv[M::kHipR][1]};
              const double gu[2] = {g.uv[M::kNeck][0] - g.uv[M::kPelvis][0], g.uv[M::kNeck][1] - g.uv[M::kPelvis][1]};
              double rl[3], ru[3];
              for (int k = 0; k < 3; ++k) {
                rl[k] = r->joints3d[M::kShoulderL][k] + r->joints3d[M::kHipL][k] - r->joints3d[M::kShoulderR][k] - r->joints3d[M::kHipR][k];
                ru[k] = r->joints3d[M::kNeck][k] - r->joints3d[M::kPelvis][k];
              }
              std::fprintf(cf, " img2d %.1f gt2d %.1f fit %d %.4f swapped %d\n", il[0] * iu[1] - il[1] * iu[0],
                           gl[0] * gu[1] - gl[1] * gu[0], int(r->person), rl[0] * ru[1] - rl[1] * ru[0], int(r->facing_swapped));
              std::fclose(cf);
            }
          }
        }
      }
      double pe;  // the camera pitch estimate at the clip's end (stage 2 per frame), against the true one
      if (run == 0 && co.estimate_pitch && !co.has_gravity) {
        char line[160];
        if (cap.estimated_pitch(&pe))
          std::snprintf(line, sizeof line, "camera pitch %s %s: true %.1f, estimated %.1f, error %+.1f degrees\n", name.c_str(),
                        gt.part.c_str(), clip_elevation[name], pe, pe - clip_elevation[name]);
        else
          std::snprintf(line, sizeof line, "camera pitch %s %s: true %.1f, no estimate\n", name.c_str(), gt.part.c_str(), clip_elevation[name]);
        pitch_lines += line;
      }
      if (run == 1) cap3 = std::move(capp);  // kept for the smoothing below
    }
    delete r;
    for (size_t v = 0; v < sweep.size() && cap3; ++v) {  // E2E_SMOOTH_SWEEP variants of mtc_s3
      std::vector<capture::FrameResult> sm;
      if (!(st = smooth_clip(*cap3, sweep[v], seq3, &sm)).ok()) return fail(name + ": " + st.message());
      sweep_preds[v].resize(size_t(N));
      for (int f = 0; f < N; ++f) {
        sweep_preds[v][size_t(f)] = pred_mtc(sm[size_t(f)]);
        if (sm[size_t(f)].person) ms.score(sm[size_t(f)], gt.frames[f], &sweep_preds[v][size_t(f)]);
      }
    }
    if (smooth.lag > 0 && cap3) {  // mtc_s3_sm
      std::vector<capture::FrameResult> sm;
      if (!(st = smooth_clip(*cap3, smooth, seq3, &sm)).ok()) return fail(name + ": " + st.message());
      for (int f = 0; f < N; ++f) {
        preds[4][f] = pred_mtc(sm[size_t(f)]);
        if (sm[size_t(f)].person) ms.score(sm[size_t(f)], gt.frames[f], &preds[4][f]);
      }
    }
    cap3.reset();
    std::vector<Truth> truth(N);
    for (int f = 0; f < N; ++f) truth[f] = truth_of(gt.frames[f]);
    if (std::getenv("E2E_DEBUG"))  // root-aligned joints of every system next to the truth, frame 0
      for (int j = 0; j < kCommon; ++j) {
        double rg[3], rp[3];
        root_of(truth[0].body, rg);
        std::fprintf(stderr, "%2d gt %7.3f %7.3f %7.3f", kCommonJoints[j][0], truth[0].body[j][0] - rg[0], truth[0].body[j][1] - rg[1],
                     truth[0].body[j][2] - rg[2]);
        for (int s = 1; s < kSystems; ++s) {
          root_of(preds[s][0].body, rp);
          std::fprintf(stderr, " | %s %7.3f %7.3f %7.3f", kSystemNames[s], preds[s][0].body[j][0] - rp[0], preds[s][0].body[j][1] - rp[1],
                       preds[s][0].body[j][2] - rp[2]);
        }
        std::fprintf(stderr, "\n");
      }
    if (const char* dump = std::getenv("E2E_DUMP")) {  // per frame and system: the 12 joints (camera frame, m)
      FILE* df = std::fopen(dump, "a");
      for (int f = 0; df && f < N; ++f)
        for (int s = -1; s < kSystems; ++s) {
          if (s == 4 && (smooth.lag <= 0 || no_track)) continue;
          const double(*X)[3] = s < 0 ? truth[f].body : preds[s][f].body;
          std::fprintf(df, "%s %d %s %s %d %.1f %.1f", name.c_str(), f, gt.part.c_str(), s < 0 ? "gt" : kSystemNames[s],
                       s < 0 ? 1 : int(preds[s][f].found), gt.frames[f].azimuth_deg, gt.frames[f].distance_m);
          for (int j = 0; j < kCommon; ++j) std::fprintf(df, " %.4f %.4f %.4f", X[j][0], X[j][1], X[j][2]);
          std::fprintf(df, "\n");
        }
      if (df) std::fclose(df);
    }
    for (int f = 0; f < N; ++f) {
      const std::vector<std::string> gs = groups_of(gt, gt.frames[f]);
      for (const std::string& g : gs)
        if (std::find(group_order.begin(), group_order.end(), g) == group_order.end()) group_order.push_back(g);
      std::string fj;
      for (int s = 0; s < kSystems; ++s) {
        if (s == 0 && holistic.empty()) continue;
        if (s == 3 && no_track) continue;
        if (s == 4 && (smooth.lag <= 0 || no_track)) continue;
        const FrameScores fs = score_frame(preds[s][f], truth[f]);
        double accel = NAN;
        if (f > 0 && f + 1 < N && preds[s][f - 1].found && preds[s][f].found && preds[s][f + 1].found) {
          const Pred* p3[3] = {&preds[s][f - 1], &preds[s][f], &preds[s][f + 1]};
          const Truth* g3[3] = {&truth[f - 1], &truth[f], &truth[f + 1]};
          accel = accel_error(p3, g3);
        }
        for (const std::string& g : gs) {
          Acc& a = acc[s][g];
          a.add_frame(preds[s][f].found, fs);
          a.add(4, accel);
        }
        if (per_frame) {
          fj += std::string(fj.empty() ? "" : ", ") + "\"" + kSystemNames[s] + "\": {\"found\": " + (preds[s][f].found ? "true" : "false") +
                ", \"mpjpe_da_mm\": " + jnum(fs.mpjpe_da) + ", \"pa_mpjpe_mm\": " + jnum(fs.pa) + ", \"err2d_px\": " + jnum(fs.e2d) +
                ", \"accel_mm_f2\": " + jnum(accel) + "}";
        }
      }
      if (per_frame) {
        const GtFrame& g = gt.frames[f];
        frames_json += std::string(frames_json.empty() ? "" : ",\n") + "    {\"clip\": \"" + name + "\", \"frame\": " + std::to_string(f) +
                       ", \"part\": \"" + gt.part + "\", \"azimuth\": " + jnum(g.azimuth_deg, 1) + ", \"elevation\": " +
                       jnum(g.elevation_deg, 1) + ", \"distance\": " + jnum(g.distance_m) + ", \"person_px\": " + jnum(g.person_px, 0) +
                       ", \"partial\": " + (g.partial ? "true" : "false") + ", \"occluded\": " + (g.occluded ? "true" : "false") + ", " + fj + "}";
      }
    }
    for (size_t v = 0; v < sweep_preds.size(); ++v) {
      const std::vector<Pred>& P = sweep_preds[v];
      for (int f = 0; f < N && !P.empty(); ++f) {
        sweep_acc[v].add_frame(P[size_t(f)].found, score_frame(P[size_t(f)], truth[f]));
        if (f > 0 && f + 1 < N && P[size_t(f) - 1].found && P[size_t(f)].found && P[size_t(f) + 1].found) {
          const Pred* p3[3] = {&P[size_t(f) - 1], &P[size_t(f)], &P[size_t(f) + 1]};
          const Truth* g3[3] = {&truth[f - 1], &truth[f], &truth[f + 1]};
          sweep_acc[v].add(4, accel_error(p3, g3));
        }
      }
    }
    total += N;
    std::fprintf(stderr, "e2e score: %s done (%d frames, %s)\n", name.c_str(), N, gt.part.c_str());
    std::fprintf(stderr, "e2e score: stage 2 thread CPU so far %.2f / %.2f ms per frame (mtc_s2 / mtc_s3 runs, %ld / %ld frames)\n",
                 cpu2[0] / std::max(1L, cpu2_frames[0]), cpu2[1] / std::max(1L, cpu2_frames[1]), cpu2_frames[0], cpu2_frames[1]);
  }
  // table
  std::printf("e2e: %ld frames, %zu clips; 12 common body joints (docs/e2e.md); mm unless noted\n", total, clips.size());
  std::printf("%-28s %-10s %5s %7s %7s %7s %6s %7s %7s %6s %5s %6s\n", "group", "system", "det%", "MPJPE-DA", "MPJPE-RA", "PA-MPJPE",
              "PVE", "accel", "hand-PA", "2D px", "PCK", "expr");
  for (const std::string& g : group_order) {
    for (int s = 0; s < kSystems; ++s) {
      auto it = acc[s].find(g);
      if (it == acc[s].end()) continue;
      const Acc& a = it->second;
      std::printf("%-28s %-10s %5.0f %8s %8s %8s %6s %7s %7s %6s %5s %6s\n", g.c_str(), kSystemNames[s], 100 * a.det(),
                  cell(a.mean(0)).c_str(), cell(a.mean(1)).c_str(), cell(a.mean(2)).c_str(), cell(a.mean(3)).c_str(),
                  cell(a.mean(4), 2).c_str(), cell(a.mean(5)).c_str(), cell(a.mean(6)).c_str(), cell(a.mean(7), 2).c_str(),
                  cell(a.mean(8), 2).c_str());
    }
  }
  for (int run = 0; run < 2; ++run)
    std::printf("plausibility %s: %ld frames rejected, %ld kept with low confidence, %ld re-initialised; bits prior %ld, limits %ld, "
                "reprojection %ld, upside-down %ld, root speed %ld\n",
                kSystemNames[2 + run], rejected[run], lowconf[run], reinit[run], bits[run][0], bits[run][1], bits[run][2], bits[run][3],
                bits[run][4]);
  std::fputs(pitch_lines.c_str(), stdout);
  for (size_t v = 0; v < sweep.size(); ++v) {
    const Acc& a = sweep_acc[v];
    std::printf("smooth sweep lag %d sigma %.2f%s: det%% %.0f MPJPE-DA %s PA-MPJPE %s accel %s hand-PA %s 2D %s\n", sweep[v].lag,
                sweep[v].sigma_frames(), sweep[v].linear_ends ? " linear" : sweep[v].truncate_ends ? " truncated" : "", 100 * a.det(), cell(a.mean(0)).c_str(), cell(a.mean(2)).c_str(), cell(a.mean(4), 2).c_str(),
                cell(a.mean(5)).c_str(), cell(a.mean(6)).c_str());
  }
  if (!json_out.empty()) {
    std::string js = "{\n  \"frames\": " + std::to_string(total) + ",\n  \"groups\": {\n";
    bool first_g = true;
    for (const std::string& g : group_order) {
      js += std::string(first_g ? "" : ",\n") + "    \"" + g + "\": {";
      first_g = false;
      bool first_s = true;
      for (int s = 0; s < kSystems; ++s) {
        auto it = acc[s].find(g);
        if (it == acc[s].end()) continue;
        const Acc& a = it->second;
        js += std::string(first_s ? "" : ", ") + "\"" + kSystemNames[s] + "\": {\"frames\": " + std::to_string(a.frames) +
              ", \"detection\": " + jnum(a.det(), 4);
        first_s = false;
        for (int m = 0; m < Acc::kN; ++m) js += std::string(", \"") + kMetricNames[m] + "\": " + jnum(a.mean(m), 3);
        js += "}";
      }
      js += "}";
    }
    js += "\n  }";
    if (per_frame) js += ",\n  \"per_frame\": [\n" + frames_json + "\n  ]";
    js += "\n}\n";
    FILE* f = std::fopen(json_out.c_str(), "w");
    if (!f || std::fwrite(js.data(), 1, js.size(), f) != js.size() || std::fclose(f) != 0) return fail(json_out + ": cannot write");
    std::printf("wrote %s\n", json_out.c_str());
  }
  return 0;
}
