// tools/people_eval/people_eval.cpp — several people against ground truth. Not part of mtc;
// `make eval-people` (mk/people.mk) runs it.
//
//   people_eval --bvh 01_03.bvh --background IMG [--models DIR] [--scene cross|three|enter]
//               [--frames N] [--threads T] [--detector blazepose|movenet|both] [--seed S] [--write DIR]
//               [--no-capture] [--mask] [--no-depth-order] [--young-frames N] [--young-hold N]
//               [--young-split N] [--young-split-grow F] [--young-split-margin F] [--young-split-reseed 0|1]
//               [--young-split-not-id 0|1] [--young-split-frames N] [--tiles N]
//               [--keep-spanning] [--limbs | --no-limbs] [--limbs-no-hidden]
//               [--limbs-every-frame] [--limbs-identity] [--limb-far F] [--limb-near F] [--limb-match F]
//               [--limb-score F] [--limb-person F] [--unsure 0|1|2] [--unsure-vis F] [--hand-agree F]
//               [--hidden-claim F] [--hold-claimed] [--no-track] [--facing-check] [--redetect N]
//               [--no-least-cut] [--no-young-check] [--stills] [--verbose]
//     Renders 2 (cross) or 3 (three) copies of the textured body model of tools/track_eval (its
//     scene setup, load_scene / scene_texture / scene_background, and CMU retarget: the same
//     translation unit) moving through the CMU clip in
//     front of a real photo, in one mesh so that they occlude one another (one texture for all:
//     their clothes do not tell them apart): body 0 walks left to
//     right at 4 m, body 1 right to left at 5 m, crossing behind body 0 mid-clip; body 2 (three)
//     stands at the left at 4.5 m, turned the other way. enter: body 0 walks slowly near the
//     middle at 4 m, alone, and body 1 walks in from beyond the right edge at 5 m (out of view at
//     first, half in view about a third into the clip): how soon a person entering is found
//     while one person is followed (run it with --frames 90 or more). Then capture::People (stages 1-3,
//     --max-people 4) runs on the frames, and per frame the fitted people are matched to the
//     bodies by the mean image distance of the 22 body joints (under 0.25 of the body's height;
//     closest pairs first). Prints:
//       recall, precision  detection over the bodies at least 100 px tall (joint extent) and at
//                          least half visible (pixels of the body in the scene / alone); a fitted
//                          person matching no body counts against precision
//       IDSW               MOT identity switches: a body matched to an id other than the one it
//                          was last matched to
//       MPJPE              per body, mean |x_fit − x_gt| of the 22 body joints after subtracting
//                          the pelvis (mm, camera frame), over its matched frames
//       mixed joints       joints (all 62) of a matched person whose projection lies nearer to
//                          the same joint of another body than to their own body's (and more
//                          than 10 px from their own): limbs assigned to the wrong person;
//                          "taken": those within 0.1 of the other body's height of its joint
//                          (on the other body rather than astray), and of these the ones while
//                          that body is not fitted in the frame (taken_unfollowed)
//       found after        per body not in view (under 100 px or under half visible) on the
//                          first frame: frames from the first frame it is (at least 100 px
//                          tall and half visible) to the first frame it is matched, -1: never
//     and a RESULT line with the same figures (found_after<k>=F for those bodies).
//     --write DIR: the rendered frames as DIR/frame_NNNN.png and the truth as DIR/truth.txt, one
//     line per frame and body in view: `truth FRAME.png BODY XMIN YMIN XMAX YMAX HEIGHT VIS` (the
//     silhouette box of the body rendered alone, px; the joint extent height, px; the visible
//     fraction). --no-capture: stop after rendering (for tools/people_eval/detections.sh).
//     --mask, --no-depth-order: capture::PeopleOptions mask_others true, duplicate_depth_margin 0
//     (the measurements of docs/people.md with and without each).
//     --young-frames N: PeopleOptions::young_frames (0: no extra detections for young slots),
//     --young-hold N: young_hold_frames (a young slot beside others is not fitted for N frames),
//     --keep-spanning: give_up_spanning false (the measurements of docs/people.md "Identity switches").
//     --young-split N: PeopleOptions::young_split_every (MoveNet on a square around each young
//     slot every N frames; a second person there starts a slot), --young-split-grow F,
//     --young-split-margin F, --young-split-reseed 0|1, --young-split-not-id 0|1, --young-split-frames
//     N: young_split_grow, young_split_margin, young_split_reseed, young_split_not_id, young_split_frames; with it on, the RESULT line adds
//     split_runs (those MoveNet runs) and splits (the slots they started).
//     --tiles N: PeopleOptions::tile_every (MoveNet on N zoomed squares of the frame per
//     detection); with it on, the RESULT line adds tile_runs and tile_dets (the detections they added).
//     --movenet-at-start: MoveNet loaded at init (PeopleOptions::movenet_on_demand false); by
//     default it is loaded on demand, as `mtc capture` does (the frame it was loaded at is printed).
//     --limbs / --no-limbs: PeopleOptions::movenet_limbs on / off (MoveNet's people check the
//     limb landmarks while people overlap, measure/limbs.h), --limbs-no-hidden: limbs_hidden
//     false, --limbs-every-frame: limbs_every_frame true, --limbs-identity: limbs_identity
//     true; --limb-*: measure::LimbOptions far_own, near_other, min_match, min_kp_score,
//     min_person_score. With the rule on, the RESULT line adds limb_frames (frames it ran),
//     limb_runs (MoveNet runs of its own), limbs_rejected and limb_cpu_ms (its thread CPU).
//     --unsure N: PeopleOptions::unsure_limbs (N >= 1) and unsure_legs (N = 2), --unsure-vis:
//     unsure_limb_vis, --hand-agree F: hand_wrist_agree, --hidden-claim F: hidden_claim,
//     --hold-claimed: hold_claimed (docs/people.md "Where the mixed joints come from");
//     --no-track: stage 3 off (CaptureOptions::track), --facing-check: CaptureOptions::facing_check.
//     --redetect N: PeopleOptions::redetect_every; --no-least-cut: tile_keep_least_cut false;
//     --no-young-check: young_change_check false.
//     --stills: every rendered frame is a still of its own (CaptureOptions::video false, no stage 3:
//     `mtc capture` on photos); ids then start afresh in each frame, so IDSW counts nothing real.
//     A BREAKDOWN line follows the RESULT line: the mixed joints by part, during overlap, of fits
//     slid off their body or mirrored, and by where stage 1's wrist evidence lay (see its comment).
#define main track_eval_main
#include "../track_eval/track_eval.cpp"
#undef main

#include "capture/people.h"
#include "measure/landmarks.h"

namespace {

constexpr int kBody = 22;
constexpr float kMinLandmarkVisEval = 0.5f;  // a landmark counts as seen from this visibility on (as capture::People)

struct Body {
  double x0, x1, z, yaw;
};

int people_eval(int argc, char** argv) {
  std::string bvh_path, bg_path, models = "models", scene = "cross", write_dir, detector = capture::PeopleOptions().detector;
  int frames = 40, threads = 2;
  uint64_t seed = 0;
  bool verbose = false, no_capture = false, mask = false, no_depth = false, movenet_at_start = false;
  bool keep_spanning = false, stills = false, no_least_cut = false, no_young_check = false;
  int young_frames = capture::PeopleOptions().young_frames, young_hold = capture::PeopleOptions().young_hold_frames;
  int redetect = 0;  // --redetect N: PeopleOptions::redetect_every (0: the default)
  int tiles = -1;  // --tiles N: PeopleOptions::tile_every (-1: its default)
  int young_split = -1, young_split_reseed = -1, young_split_not_id = -1, young_split_frames = -1;
  float young_split_grow = -1, young_split_margin = -1e9f;
  bool limbs_hidden = true, limbs_every = false, limbs_identity = false, no_track = false, facing_check = false, hold_claimed = false;
  int limbs = -1;  // --limbs / --no-limbs: PeopleOptions::movenet_limbs (-1: its default)
  measure::LimbOptions lo;
  int unsure = -1;  // --unsure 0 / 1 (arms) / 2 (arms and legs): PeopleOptions::unsure_limbs, unsure_legs (-1: defaults)
  float unsure_vis = -1, hand_agree = -1, hidden_claim = -1;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--verbose" || a == "--no-capture" || a == "--mask" || a == "--no-depth-order" || a == "--movenet-at-start") {
      (a == "--verbose" ? verbose : a == "--no-capture" ? no_capture : a == "--mask" ? mask
       : a == "--no-depth-order" ? no_depth : movenet_at_start) = true;
      continue;
    }
    if (a == "--keep-spanning") {
      keep_spanning = true;
      continue;
    }
    if (a == "--no-young-check") {
      no_young_check = true;
      continue;
    }
    if (a == "--no-least-cut") {
      no_least_cut = true;
      continue;
    }
    if (a == "--stills") {
      stills = true;
      continue;
    }
    if (a == "--hold-claimed") {
      hold_claimed = true;
      continue;
    }
    if (a == "--no-track" || a == "--facing-check") {
      (a == "--no-track" ? no_track : facing_check) = true;
      continue;
    }
    if (a == "--limbs-identity") {
      limbs_identity = true;
      continue;
    }
    if (a == "--limbs-no-hidden" || a == "--limbs-every-frame") {
      (a == "--limbs-no-hidden" ? limbs_hidden : limbs_every) = a == "--limbs-every-frame";
      continue;
    }
    if (a == "--limbs" || a == "--no-limbs") {
      limbs = a == "--limbs" ? 1 : 0;
      continue;
    }
    const char* v = i + 1 < argc ? argv[i + 1] : nullptr;
    if (!v) return fail("option " + a + " needs a value");
    ++i;
    if (a == "--bvh") bvh_path = v;
    else if (a == "--background") bg_path = v;
    else if (a == "--models") models = v;
    else if (a == "--scene") scene = v;
    else if (a == "--write") write_dir = v;
    else if (a == "--frames") frames = std::atoi(v);
    else if (a == "--redetect") redetect = std::atoi(v);
    else if (a == "--young-frames") young_frames = std::atoi(v);
    else if (a == "--young-hold") young_hold = std::atoi(v);
    else if (a == "--young-split") young_split = std::atoi(v);
    else if (a == "--tiles") tiles = std::atoi(v);
    else if (a == "--young-split-grow") young_split_grow = float(std::atof(v));
    else if (a == "--young-split-margin") young_split_margin = float(std::atof(v));
    else if (a == "--young-split-reseed") young_split_reseed = std::atoi(v);
    else if (a == "--young-split-not-id") young_split_not_id = std::atoi(v);
    else if (a == "--young-split-frames") young_split_frames = std::atoi(v);
    else if (a == "--detector") detector = v;
    else if (a == "--seed") seed = std::strtoull(v, nullptr, 10);
    else if (a == "--threads") threads = std::atoi(v);
    else if (a == "--unsure") unsure = std::atoi(v);
    else if (a == "--unsure-vis") unsure_vis = float(std::atof(v));
    else if (a == "--hand-agree") hand_agree = float(std::atof(v));
    else if (a == "--hidden-claim") hidden_claim = float(std::atof(v));
    else if (a == "--limb-far") lo.far_own = float(std::atof(v));
    else if (a == "--limb-near") lo.near_other = float(std::atof(v));
    else if (a == "--limb-match") lo.min_match = float(std::atof(v));
    else if (a == "--limb-score") lo.min_kp_score = float(std::atof(v));
    else if (a == "--limb-person") lo.min_person_score = float(std::atof(v));
    else return fail("unknown option " + a);
  }
  if (bvh_path.empty() || bg_path.empty()) return fail("people_eval needs --bvh and --background");
  if (scene != "cross" && scene != "three" && scene != "enter")
    return fail("--scene " + scene + ": expected cross, three or enter");
  if (frames < 3 || threads < 1) return fail("bad --frames / --threads");
  const int W = 640, H = 480;
  std::vector<Body> bodies = {{-1.3, 1.3, 4.0, 30}, {1.3, -1.3, 5.0, 60}};
  if (scene == "enter") bodies = {{-0.6, 0.0, 4.0, 30}, {3.6, 0.6, 5.0, 60}};  // at 5 m the view ends at x = 2.5 m
  if (scene == "three") bodies.push_back({-1.9, -1.9, 4.5, 150});
  const int K = int(bodies.size());
  // --seed S > 0: the same scene with every body's path, depth and heading moved at random
  // (start and end x +-0.4 m, depth +-0.5 m, yaw +-40 degrees; the standing body stays put) and
  // the clip entered at a random frame (0-80 output frames in); seed 0 is the scene as above
  int clip_start = 0;
  if (seed) {
    Prng rng(seed);
    for (Body& b : bodies) {
      const bool standing = b.x0 == b.x1;
      b.x0 += rng.uniform(-0.4, 0.4);
      b.x1 = standing ? b.x0 : b.x1 + rng.uniform(-0.4, 0.4);
      b.z += rng.uniform(-0.5, 0.5);
      b.yaw += rng.uniform(-40, 40);
    }
    clip_start = int(rng.below(81));
  }

  M::BodyModel model;
  wt::Bvh bvh;
  Status st = load_scene(models, bvh_path, &model, &bvh);
  if (!st.ok()) return fail(st.message());
  std::vector<Motion> motion(static_cast<size_t>(K));
  for (int k = 0; k < K; ++k) {
    Motion& mo = motion[size_t(k)];
    if (!(st = retarget(bvh, model, 4, clip_start + frames, bodies[size_t(k)].yaw, &mo)).ok()) return fail(st.message());
    mo.frames.erase(mo.frames.begin(), mo.frames.begin() + std::min<size_t>(size_t(clip_start), mo.frames.size()));
    if (mo.frames.size() < 3) return fail("--seed: the clip is too short for this start");
  }
  const int N = int(motion[0].frames.size());
  for (int k = 0; k < K; ++k)  // the clip in place (retarget removed its drift), moved along x
    for (int f = 0; f < N; ++f) {
      M::Params& p = motion[size_t(k)].frames[size_t(f)];
      const Body& b = bodies[size_t(k)];
      p.t[0] += b.x0 + (b.x1 - b.x0) * f / double(N - 1);
      p.t[2] += b.z - 3.4;
    }

  // one mesh of K copies (shared texture): the rasterizer resolves who hides whom
  const int V = model.num_vertices(), T = model.num_triangles();
  const PinholeCamera cam = PinholeCamera::default_for(W, H);
  SceneMesh mesh;
  render::TextureMapper mapper;
  render::TextureAtlas atlas;
  if (!(st = scene_texture(model, K, &mesh, &mapper, &atlas)).ok()) return fail(st.message());
  const std::vector<int32_t>& tris = mesh.tris;
  ImageU8 bg;
  if (!(st = scene_background(bg_path, W, H, &bg)).ok()) return fail(st.message());
  M::Evaluator ev;
  render::Rasterizer raster, alone;
  if (!(st = ev.init(&model)).ok() || !(st = raster.init(W, H, K * V)).ok() || !(st = alone.init(W, H, V)).ok())
    return fail(st.message());
  std::vector<double> verts(3 * size_t(V) * K);
  std::vector<ImageU8> images(static_cast<size_t>(N));
  FILE* truth = nullptr;  // --write: DIR/truth.txt, one line per frame and body (see the header)
  if (!write_dir.empty() && !(truth = std::fopen((write_dir + "/truth.txt").c_str(), "w")))
    return fail(write_dir + "/truth.txt: cannot write");
  // truth per frame and body: joints (camera, 62 x 3), projections, height px, visible fraction
  std::vector<double> gt3(size_t(N) * K * 62 * 3), gt2(size_t(N) * K * 62 * 2), hpx(size_t(N) * K), vis(size_t(N) * K);
  for (int f = 0; f < N; ++f) {
    for (int k = 0; k < K; ++k) {
      const M::Params& p = motion[size_t(k)].frames[size_t(f)];
      ev.vertices(p, verts.data() + 3 * size_t(V) * k, nullptr, 0, nullptr);
      double* J = &gt3[((size_t(f) * K + k) * 62) * 3];
      ev.joints(p, J, nullptr);
      double y0 = 1e30, y1 = -1e30;
      for (int j = 0; j < 62; ++j) {
        cam.project(J + 3 * j, &gt2[((size_t(f) * K + k) * 62 + j) * 2]);
        if (j < kBody) {
          const double y = gt2[((size_t(f) * K + k) * 62 + j) * 2 + 1];
          y0 = std::min(y0, y), y1 = std::max(y1, y);
        }
      }
      hpx[size_t(f) * K + k] = y1 - y0;
    }
    render::MeshView mv{verts.data(), K * V, tris.data(), K * T};
    if (!(st = raster.rasterize(cam, mv)).ok()) return fail(st.message());
    if (!(st = mapper.render(raster, atlas, &bg, &images[size_t(f)], nullptr)).ok()) return fail(st.message());
    std::vector<long> seen(static_cast<size_t>(K), 0);
    for (int i = 0; i < W * H; ++i)
      if (raster.triangle_ids()[i] >= 0) ++seen[size_t(raster.triangle_ids()[i] / T)];
    for (int k = 0; k < K; ++k) {
      render::MeshView m1{verts.data() + 3 * size_t(V) * k, V, model.triangles(), T};
      if (!(st = alone.rasterize(cam, m1)).ok()) return fail(st.message());
      long all = 0;
      int x0 = W, y0 = H, x1 = -1, y1 = -1;  // silhouette box of the body alone
      for (int i = 0; i < W * H; ++i)
        if (alone.triangle_ids()[i] >= 0) {
          ++all;
          x0 = std::min(x0, i % W), x1 = std::max(x1, i % W), y0 = std::min(y0, i / W), y1 = std::max(y1, i / W);
        }
      vis[size_t(f) * K + k] = all > 0 ? double(seen[size_t(k)]) / double(all) : 0;
      if (truth && all > 0)
        std::fprintf(truth, "truth frame_%04d.png %d %d %d %d %d %.0f %.3f\n", f, k, x0, y0, x1 + 1, y1 + 1,
                     hpx[size_t(f) * K + k], vis[size_t(f) * K + k]);
    }
    if (!write_dir.empty()) {
      char name[512];
      std::snprintf(name, sizeof name, "%s/frame_%04d.png", write_dir.c_str(), f);
      if (!(st = io::write_png(name, images[size_t(f)])).ok()) return fail(st.message());
    }
  }

  if (truth) std::fclose(truth);
  if (no_capture) return 0;
  // capture::People on the rendered clip
  ThreadPool pool(threads);
  capture::CaptureOptions co;
  co.models_dir = models;
  co.fps = 30;
  co.track = !no_track && !stills;
  co.video = !stills;
  co.facing_check = facing_check;
  capture::People people;
  capture::PeopleOptions po;
  po.max_people = 4;
  po.detector = detector;
  po.mask_others = mask;
  if (no_depth) po.duplicate_depth_margin = 0;
  po.young_frames = young_frames;
  po.young_hold_frames = young_hold;
  if (tiles >= 0) po.tile_every = tiles;
  if (young_split >= 0) po.young_split_every = young_split;
  if (young_split_grow > 0) po.young_split_grow = young_split_grow;
  if (young_split_margin > -1e8f) po.young_split_margin = young_split_margin;
  if (young_split_reseed >= 0) po.young_split_reseed = young_split_reseed == 1;
  if (young_split_not_id >= 0) po.young_split_not_id = young_split_not_id == 1;
  if (young_split_frames >= 0) po.young_split_frames = young_split_frames;
  po.give_up_spanning = !keep_spanning;
  if (redetect > 0) po.redetect_every = redetect;
  po.tile_keep_least_cut = !no_least_cut;
  po.young_change_check = !no_young_check;
  po.movenet_on_demand = !movenet_at_start;
  if (limbs >= 0) po.movenet_limbs = limbs == 1;
  po.limbs = lo;
  po.limbs_hidden = limbs_hidden;
  po.limbs_every_frame = limbs_every;
  po.limbs_identity = limbs_identity;
  if (unsure >= 0) po.unsure_limbs = unsure > 0, po.unsure_legs = unsure > 1;
  if (unsure_vis >= 0) po.unsure_limb_vis = unsure_vis;
  if (hand_agree >= 0) po.hand_wrist_agree = hand_agree;
  if (hidden_claim >= 0) po.hidden_claim = hidden_claim;
  po.hold_claimed = hold_claimed;
  if (!(st = people.init(co, po, W, H, &pool)).ok()) return fail(st.message());
  capture::PersonFrame pf[capture::kMaxPeopleSlots];
  std::unique_ptr<capture::PeopleFront> front(new capture::PeopleFront);
  // the breakdown of the mixed joints (BREAKDOWN line): by part, by overlap of the true bodies,
  // and for arm and hand joints by where that side's stage-1 evidence lay
  enum { kTorso, kLeg, kArm, kHand, kParts4 };
  enum { kLmOther, kLmUnseen, kHandOther, kEvidenceOwn, kCauses };
  long by_part[kParts4] = {}, by_cause[kCauses] = {}, mixed_overlap = 0, mixed_torso_off = 0, hand_found_mixed = 0, mixed_mirrored = 0, fits_matched = 0,
       fits_overlap = 0, fits_mirrored = 0, fits_mirrored_overlap = 0,
       hand_wrist_ok = 0;
  long eligible = 0, found = 0, fitted = 0, matched_fits = 0, idsw = 0, mixed = 0, mixed_of = 0, taken = 0,
       taken_unfollowed = 0;
  std::vector<int> last_id(static_cast<size_t>(K), -1);
  std::vector<double> mpjpe(static_cast<size_t>(K), 0);
  std::vector<long> mp_n(static_cast<size_t>(K), 0);
  // found after: per body, its first eligible frame (-2: eligible on frame 0, not counted) and first matched one
  std::vector<int> first_el(static_cast<size_t>(K), -1), first_found(static_cast<size_t>(K), -1);
  for (int f = 0; f < N; ++f) {
    int n = 0;
    if (!(st = people.front(images[size_t(f)], f, front.get())).ok() ||
        !(st = people.back(images[size_t(f)], *front, pf, &n)).ok())
      return fail(st.message());
    fitted += n;
    // pairs (person, body) by mean 2D body-joint distance / body height, closest first
    struct Pair { double c; int p, k; };
    std::vector<Pair> pairs;
    for (int p = 0; p < n; ++p)
      for (int k = 0; k < K; ++k) {
        double d = 0;
        for (int j = 0; j < kBody; ++j) {
          const double* g = &gt2[((size_t(f) * K + k) * 62 + j) * 2];
          d += std::hypot(pf[p].r.joints2d[j][0] - g[0], pf[p].r.joints2d[j][1] - g[1]);
        }
        pairs.push_back({d / kBody / std::max(1.0, hpx[size_t(f) * K + k]), p, k});
      }
    std::sort(pairs.begin(), pairs.end(), [](const Pair& a, const Pair& b) { return a.c < b.c; });
    std::vector<int> body_of(static_cast<size_t>(n), -1), person_of(static_cast<size_t>(K), -1);
    for (const Pair& q : pairs)
      if (q.c < 0.25 && body_of[size_t(q.p)] < 0 && person_of[size_t(q.k)] < 0) body_of[size_t(q.p)] = q.k, person_of[size_t(q.k)] = q.p;
    for (int k = 0; k < K; ++k) {
      const bool el = hpx[size_t(f) * K + k] >= 100 && vis[size_t(f) * K + k] >= 0.5;
      eligible += el;
      if (el && first_el[size_t(k)] == -1) first_el[size_t(k)] = f == 0 ? -2 : f;
      const int p = person_of[size_t(k)];
      if (p < 0) continue;
      found += el;
      if (el && first_el[size_t(k)] >= 0 && first_found[size_t(k)] < 0) first_found[size_t(k)] = f;
      if (last_id[size_t(k)] >= 0 && pf[p].person_id != last_id[size_t(k)]) ++idsw;
      last_id[size_t(k)] = pf[p].person_id;
      const double* G = &gt3[((size_t(f) * K + k) * 62) * 3];
      double e = 0;
      for (int j = 0; j < kBody; ++j) {
        double s = 0;
        for (int a = 0; a < 3; ++a) s += std::pow((pf[p].r.joints3d[j][a] - pf[p].r.joints3d[0][a]) - (G[3 * j + a] - G[a]), 2);
        e += std::sqrt(s);
      }
      mpjpe[size_t(k)] += 1000 * e / kBody;
      ++mp_n[size_t(k)];
      // this person's stage-1 measurements (the front's slot of this id)
      const measure::Measurements* meas = nullptr;
      for (int i = 0; i < front->nfit; ++i)
        if (front->id[i] == pf[p].person_id) meas = &front->fr[front->slot[i]].meas;
      const double hk = std::max(1.0, hpx[size_t(f) * K + k]);
      auto gt = [&](int body, int j) { return &gt2[((size_t(f) * K + body) * 62 + j) * 2]; };
      // the fit's torso (pelvis, hips, shoulders, neck) against its own body: off by 0.1 h or more = slid
      double torso = 0;
      const int kTorsoJ[6] = {0, 1, 2, 12, 16, 17};
      for (int j : kTorsoJ) torso += std::hypot(pf[p].r.joints2d[j][0] - gt(k, j)[0], pf[p].r.joints2d[j][1] - gt(k, j)[1]);
      const bool torso_off = torso / 6 >= 0.1 * hk;
      // the same against the body's left/right mirror (each left joint against the true right one):
      // a fit labelled the wrong way round (seen from behind taken for the front, or the reverse)
      const int kTorsoM[6] = {0, 2, 1, 12, 17, 16};
      double torso_m = 0;
      for (int i = 0; i < 6; ++i)
        torso_m += std::hypot(pf[p].r.joints2d[kTorsoJ[i]][0] - gt(k, kTorsoM[i])[0], pf[p].r.joints2d[kTorsoJ[i]][1] - gt(k, kTorsoM[i])[1]);
      const bool mirrored = torso_off && torso_m < 0.5 * torso;
      // the true bodies' joint boxes overlap
      auto jbox = [&](int body, double* b) {
        b[0] = b[1] = 1e30, b[2] = b[3] = -1e30;
        for (int j = 0; j < 62; ++j) {
          const double* g = gt(body, j);
          b[0] = std::min(b[0], g[0]), b[1] = std::min(b[1], g[1]), b[2] = std::max(b[2], g[0]), b[3] = std::max(b[3], g[1]);
        }
      };
      double bk[4];
      jbox(k, bk);
      bool any_overlap = false;
      for (int h = 0; h < K; ++h) {
        double bo[4];
        jbox(h, bo);
        any_overlap = any_overlap || (h != k && bk[0] <= bo[2] && bo[0] <= bk[2] && bk[1] <= bo[3] && bo[1] <= bk[3]);
      }
      ++fits_matched;
      fits_overlap += any_overlap;
      fits_mirrored += mirrored;
      fits_mirrored_overlap += mirrored && any_overlap;
      for (int j = 0; j < 62; ++j) {
        const double* u = pf[p].r.joints2d[j];
        const double* g = &gt2[((size_t(f) * K + k) * 62 + j) * 2];
        const double own = std::hypot(u[0] - g[0], u[1] - g[1]);
        double other = 1e30;
        int oh = -1;
        for (int h = 0; h < K; ++h)
          if (h != k) {
            const double* o = &gt2[((size_t(f) * K + h) * 62 + j) * 2];
            if (std::hypot(u[0] - o[0], u[1] - o[1]) < other) oh = h;
            other = std::min(other, std::hypot(u[0] - o[0], u[1] - o[1]));
          }
        ++mixed_of;
        if (!(other < own && own > 10)) continue;
        ++mixed;
        {
          const int part = j >= 22 ? kHand : (j >= 16 ? kArm : (j == 1 || j == 2 || j == 4 || j == 5 || j == 7 || j == 8 || j == 10 || j == 11) ? kLeg : kTorso);
          ++by_part[part];
          double bo[4];
          jbox(oh, bo);
          mixed_overlap += bk[0] <= bo[2] && bo[0] <= bk[2] && bk[1] <= bo[3] && bo[1] <= bk[3];
          mixed_torso_off += torso_off;
          mixed_mirrored += mirrored;
          if ((part == kArm || part == kHand) && meas) {
            // the side: hands 22-41 / arm joints 16, 18, 20 are the left
            const int side = part == kHand ? (j >= 42) : (j % 2);
            auto on_other = [&](float x, float y) {  // nearer either wrist of body OH than either own (and > 10 px off)
              double dn = 1e30, dt = 1e30;
              for (int w = 20; w <= 21; ++w) {
                dn = std::min(dn, std::hypot(x - gt(k, w)[0], y - gt(k, w)[1]));
                dt = std::min(dt, std::hypot(x - gt(oh, w)[0], y - gt(oh, w)[1]));
              }
              return dt < dn && dn > 10;
            };
            const measure::Keypoint& lw = meas->body[side ? measure::kRightWrist : measure::kLeftWrist];
            const measure::HandMeasurements& hm = meas->hand[side];
            int cause = kEvidenceOwn;
            if (lw.conf < kMinLandmarkVisEval) cause = kLmUnseen;
            else if (on_other(lw.x, lw.y)) cause = kLmOther;
            if (hm.found && on_other(hm.kp[0].x, hm.kp[0].y) && cause != kLmOther) cause = kHandOther;
            ++by_cause[cause];
            if (part == kHand) {
              hand_found_mixed += hm.found;
              const int wj = side ? 21 : 20;
              const double* uw = pf[p].r.joints2d[wj];
              const double ow = std::hypot(uw[0] - gt(k, wj)[0], uw[1] - gt(k, wj)[1]);
              double tw = 1e30;
              for (int h = 0; h < K; ++h)
                if (h != k) tw = std::min(tw, std::hypot(uw[0] - gt(h, wj)[0], uw[1] - gt(h, wj)[1]));
              hand_wrist_ok += !(tw < ow && ow > 10);
            }
          }
        }
        // on the other body (within a tenth of its height of its joint), and whether that body
        // is itself fitted in this frame
        if (other < 0.1 * hpx[size_t(f) * K + oh]) {
          ++taken;
          taken_unfollowed += person_of[size_t(oh)] < 0;
        }
      }
    }
    for (int p = 0; p < n; ++p) matched_fits += body_of[size_t(p)] >= 0;
    if (verbose) {
      std::printf("frame %d:", f);
      for (int k = 0; k < K; ++k)
        std::printf(" body %d (%.0f px, vis %.2f) -> %d", k, hpx[size_t(f) * K + k], vis[size_t(f) * K + k],
                    person_of[size_t(k)] >= 0 ? pf[person_of[size_t(k)]].person_id : -1);
      std::printf("; fitted");
      for (int p = 0; p < n; ++p) std::printf(" %d (x %.0f)", pf[p].person_id, pf[p].r.joints2d[0][0]);
      std::printf("; mixed so far %ld\n", mixed);
    }
  }
  const double recall = eligible ? double(found) / eligible : 0, precision = fitted ? double(matched_fits) / fitted : 0;
  std::printf("scene %s: %d bodies, %d frames 640x480; bodies >= 100 px and >= half visible: %ld body-frames\n",
              scene.c_str(), K, N, eligible);
  std::printf("  recall %.3f (%ld/%ld)  precision %.3f (%ld/%ld fitted)  IDSW %ld  mixed joints %ld of %ld\n", recall,
              found, eligible, precision, matched_fits, fitted, idsw, mixed, mixed_of);
  std::printf("  of the mixed joints, on the other body (within 0.1 of its height): %ld, while that body is not fitted: %ld\n",
              taken, taken_unfollowed);
  std::printf("  MPJPE (root-aligned, 22 body joints, mm):");
  for (int k = 0; k < K; ++k)
    std::printf(" body %d %.1f (%ld frames)", k, mp_n[size_t(k)] ? mpjpe[size_t(k)] / mp_n[size_t(k)] : 0.0, mp_n[size_t(k)]);
  for (int k = 0; k < K; ++k)
    if (first_el[size_t(k)] >= 0)
      std::printf("\n  body %d: in view from frame %d, found %d frames later (-1: never)", k, first_el[size_t(k)],
                  first_found[size_t(k)] >= 0 ? first_found[size_t(k)] - first_el[size_t(k)] : -1);
  if (!movenet_at_start) std::printf("\nMoveNet loaded at frame %d (-1: never)", people.movenet_loaded_at());
  if (po.movenet_limbs)
    std::printf("\n  limbs: %lld overlapping frames, %lld MoveNet runs of their own, %lld limb landmarks rejected",
                (long long)people.limb_frames(), (long long)people.limb_movenet_runs(), (long long)people.limbs_rejected());
  std::printf("\nRESULT people_eval scene=%s seed=%llu recall=%.3f precision=%.3f idsw=%ld mixed=%ld", scene.c_str(),
              (unsigned long long)seed, recall, precision, idsw, mixed);
  std::printf(" taken=%ld taken_unfollowed=%ld", taken, taken_unfollowed);
  for (int k = 0; k < K; ++k) std::printf(" mpjpe%d=%.1f", k, mp_n[size_t(k)] ? mpjpe[size_t(k)] / mp_n[size_t(k)] : 0.0);
  for (int k = 0; k < K; ++k)
    if (first_el[size_t(k)] >= 0)
      std::printf(" found_after%d=%d", k, first_found[size_t(k)] >= 0 ? first_found[size_t(k)] - first_el[size_t(k)] : -1);
  if (po.movenet_limbs)
    std::printf(" limb_frames=%lld limb_runs=%lld limbs_rejected=%lld limb_cpu_ms=%.1f", (long long)people.limb_frames(),
                (long long)people.limb_movenet_runs(), (long long)people.limbs_rejected(), people.limb_cpu_ms());
  if (po.young_split_every > 0)
    std::printf(" split_runs=%lld splits=%lld", (long long)people.split_runs(), (long long)people.splits());
  if (po.tile_every > 0)
    std::printf(" tile_runs=%lld tile_dets=%lld", (long long)people.tile_runs(), (long long)people.tile_detections());
  std::printf("\n");
  // BREAKDOWN: the mixed joints by part (torso and head, legs, arm joints shoulder to wrist, hand
  // joints), those while the two true bodies' joint boxes overlap, those of fits whose torso lies
  // 0.1 h or more off their own body (slid; mirrored: of those, the fits whose torso matches the
  // body's left/right mirror image better than by half), and of the arm and hand joints, by that side's stage-1
  // evidence: the body's wrist landmark on the other body (lm_other), unseen (lm_unseen), the hand
  // net's wrist on the other body (hand_other), both on the own body (own); of the hand joints,
  // those with the hand measured (hand_found) and those whose fitted wrist is itself not mixed;
  // then the matched fits (person-frames), those while their body's joint box overlaps another's,
  // the mirrored ones and the mirrored ones during overlap
  std::printf("BREAKDOWN people_eval scene=%s seed=%llu mixed=%ld torso=%ld leg=%ld arm=%ld hand=%ld overlap=%ld slid=%ld"
              " lm_other=%ld lm_unseen=%ld hand_other=%ld own=%ld hand_found=%ld hand_wrist_ok=%ld mirrored=%ld"
              " fits=%ld fits_overlap=%ld fits_mirrored=%ld fits_mirrored_overlap=%ld\n",
              scene.c_str(), (unsigned long long)seed, mixed, by_part[kTorso], by_part[kLeg], by_part[kArm],
              by_part[kHand], mixed_overlap, mixed_torso_off, by_cause[kLmOther], by_cause[kLmUnseen],
              by_cause[kHandOther], by_cause[kEvidenceOwn], hand_found_mixed, hand_wrist_ok, mixed_mirrored, fits_matched,
              fits_overlap, fits_mirrored, fits_mirrored_overlap);
  return 0;
}

}  // namespace

int main(int argc, char** argv) { return people_eval(argc, argv); }
