// Tests of measure/limbs.h (whose limb is it: BlazePose limb landmarks against MoveNet
// MultiPose's people while people overlap) and of PeopleOptions::movenet_limbs.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "capture/people.h"
#include "core/thread_pool.h"
#include "io/image_codec.h"
#include "measure/landmarks.h"
#include "measure/limbs.h"
#include "support.h"

using namespace mtc;
using namespace mtc::measure;

namespace {

// COCO keypoint -> BlazePose landmark (measure/identity.h order).
constexpr int kBlaze[kMoveNetKeypoints] = {kNose,      kLeftEye,   kRightEye,  kLeftEar,    kRightEar,   kLeftShoulder,
                                           kRightShoulder, kLeftElbow, kRightElbow, kLeftWrist, kRightWrist,
                                           kLeftHip,   kRightHip,  kLeftKnee,  kRightKnee,  kLeftAnkle,  kRightAnkle};

// A standing person 200 px tall, facing the camera, centred at X (image px): COCO keypoints.
void person_keypoints(float x, Vec2 kp[kMoveNetKeypoints]) {
  const float dx[kMoveNetKeypoints] = {0, 5, -5, 10, -10, 25, -25, 30, -30, 32, -32, 15, -15, 15, -15, 15, -15};
  const float y[kMoveNetKeypoints] = {110, 105, 105, 108, 108, 140, 140, 185, 185, 225, 225, 220, 220, 265, 265, 305, 305};
  for (int k = 0; k < kMoveNetKeypoints; ++k) kp[k] = {x + dx[k], y[k]};
}

MoveNetPerson movenet_person(float x) {
  MoveNetPerson p;
  p.score = 0.5f;
  person_keypoints(x, p.kp);
  for (float& s : p.kp_score) s = 0.6f;
  p.xmin = x - 40, p.xmax = x + 40, p.ymin = 100, p.ymax = 310;
  return p;
}

// BlazePose measurements of the person at X: every COCO landmark on its keypoint (visibility 1),
// the hand rows beside the wrists, heels and toes below the ankles, both hands found.
Measurements blazepose_person(float x) {
  Measurements m;
  m.body_found = true;
  m.width = 640, m.height = 480;
  Vec2 kp[kMoveNetKeypoints];
  person_keypoints(x, kp);
  for (int k = 0; k < kMoveNetKeypoints; ++k) m.body[kBlaze[k]] = {kp[k].x, kp[k].y, 1.f};
  for (int side = 0; side < 2; ++side) {
    const Keypoint w = m.body[side ? kRightWrist : kLeftWrist], a = m.body[side ? kRightAnkle : kLeftAnkle];
    for (int r : {kLeftPinky, kLeftIndex, kLeftThumb}) m.body[r + side] = {w.x, w.y + 8, 1.f};
    m.body[kLeftHeel + side] = {a.x, a.y + 5, 1.f};
    m.body[kLeftFootIndex + side] = {a.x + 8, a.y + 8, 1.f};
    m.foot[side].heel = m.body[kLeftHeel + side];
    m.foot[side].toe = m.body[kLeftFootIndex + side];
    m.hand[side].found = true;
    m.hand[side].kp[0] = w;
  }
  return m;
}

ImageU8 load_rgb(const std::string& path) {
  ImageU8 img;
  REQUIRE_MESSAGE(io::read_image(path, &img).ok(), path);
  REQUIRE(img.channels() == 3);
  return img;
}

}  // namespace

TEST_SUITE("people") {

TEST_CASE("limbs: a wrist on the overlapping neighbour's wrist is rejected with its hand; own limbs are kept") {
  // two people overlapping: A at x = 300 in front, B at x = 340 (MoveNet lists B first)
  const MoveNetPerson mn[2] = {movenet_person(340), movenet_person(300)};
  Measurements a = blazepose_person(300), b = blazepose_person(340);
  // A's net took B's left wrist (and A's left hand with it): 43 px from A's own left wrist
  const Keypoint bw = b.body[kLeftWrist];
  a.body[kLeftWrist] = {bw.x + 3, bw.y - 2, 0.9f};
  a.hand[0].kp[0] = a.body[kLeftWrist];
  // and A's right knee lies 6 px off its own (0.03 of the height): noise, not the neighbour's
  a.body[kRightKnee].x += 6;
  const Measurements* people[2] = {&a, &b};
  const float height[2] = {200, 200};
  LimbOptions opt;
  int match[2] = {-2, -2};
  match_movenet(people, height, 2, mn, 2, opt, match);
  CHECK(match[0] == 1);
  CHECK(match[1] == 0);
  const Measurements a_before = a, b_before = b;
  CHECK(reject_foreign_limbs(&a, height[0], mn, 2, match[0], opt) == 1);
  CHECK(reject_foreign_limbs(&b, height[1], mn, 2, match[1], opt) == 0);
  // A's left wrist, its hand rows and its hand are gone
  CHECK(a.body[kLeftWrist].conf == 0);
  CHECK(a.body[kLeftPinky].conf == 0);
  CHECK(a.body[kLeftIndex].conf == 0);
  CHECK(a.body[kLeftThumb].conf == 0);
  CHECK_FALSE(a.hand[0].found);
  // everything else of A, and all of B, is as it was
  for (int i = 0; i < kBodyKpCount; ++i) {
    CHECK(b.body[i].conf == b_before.body[i].conf);
    if (i == kLeftWrist || i == kLeftPinky || i == kLeftIndex || i == kLeftThumb) continue;
    CHECK(a.body[i].conf == a_before.body[i].conf);
  }
  CHECK(a.hand[1].found);
  CHECK(b.hand[0].found);
  CHECK(b.hand[1].found);
}

TEST_CASE("limbs: a knee on the neighbour's knee takes the ankle and foot with it; unmatched or unseen keypoints decide nothing") {
  const MoveNetPerson mn[2] = {movenet_person(300), movenet_person(340)};
  Measurements a = blazepose_person(300);
  const Measurements b = blazepose_person(340);
  a.body[kRightKnee] = b.body[kRightKnee];
  LimbOptions opt;
  Measurements c = a;
  CHECK(reject_foreign_limbs(&a, 200, mn, 2, 0, opt) == 1);
  CHECK(a.body[kRightKnee].conf == 0);
  CHECK(a.body[kRightAnkle].conf == 0);
  CHECK(a.body[kRightHeel].conf == 0);
  CHECK(a.body[kRightFootIndex].conf == 0);
  CHECK(a.foot[1].heel.conf == 0);
  CHECK(a.foot[1].toe.conf == 0);
  CHECK(a.body[kLeftKnee].conf == 1);
  CHECK(a.foot[0].toe.conf == 1);
  // without a MoveNet person of their own, or with the neighbour's knee unseen, nothing is rejected
  Measurements d = c;
  CHECK(reject_foreign_limbs(&d, 200, mn, 2, -1, opt) == 0);
  MoveNetPerson unseen[2] = {mn[0], mn[1]};
  unseen[1].kp_score[14] = 0.1f;
  CHECK(reject_foreign_limbs(&c, 200, unseen, 2, 0, opt) == 0);
  CHECK(c.body[kRightKnee].conf == 1);
  // a person MoveNet does not see is matched to nobody
  const Measurements far = blazepose_person(550);
  const Measurements* people[1] = {&far};
  const float height[1] = {200};
  int match[1] = {5};
  match_movenet(people, height, 1, mn, 2, opt, match);
  CHECK(match[0] == -1);
}

// basketball1.png (two men standing apart) as a still, up to 4 people, once with a rule off and
// once on (SET(options, on)): each run's people into OUT[run], N[run]; CHECK_RUN(people, on) sees
// each run's People after its frame.
template <class Set, class CheckRun>
void still_off_and_on(Set set, CheckRun check_run, capture::PersonFrame (&out)[2][4], int (&n)[2]) {
  const std::string model = mtc_test::model_path("body.mtcmodel");
  REQUIRE(!model.empty());
  const ImageU8 img = load_rgb(mtc_test::asset_path("basketball1.png"));
  capture::CaptureOptions co;
  co.models_dir = model.substr(0, model.rfind('/'));
  co.video = false;
  co.track = false;
  for (int rule = 0; rule < 2; ++rule) {
    capture::People people;
    capture::PeopleOptions po;
    po.max_people = 4;
    set(po, rule == 1);
    REQUIRE(people.init(co, po, img.width(), img.height(), nullptr).ok());
    REQUIRE(people.process(img, 0, out[rule], &n[rule]).ok());
    check_run(people, rule == 1);
  }
}

TEST_CASE("People movenet_limbs on a photo of two: each matched to their MoveNet person, no limb of theirs rejected, the same fits") {
  capture::PersonFrame out[2][4];
  int n[2] = {0, 0};
  still_off_and_on(
      [](capture::PeopleOptions& po, bool on) {
        po.movenet_limbs = on;
        po.limbs_every_frame = true;  // the two men stand apart: the rule runs anyway
      },
      [](const capture::People& people, bool on) {
        CHECK(people.limb_frames() == int(on));
        CHECK(people.limb_movenet_runs() == 0);  // the frame's detection ran MoveNet: its people are used
        CHECK(people.limbs_rejected() == 0);
      },
      out, n);
  REQUIRE(n[0] == 2);
  REQUIRE(n[1] == 2);
  for (int p = 0; p < 2; ++p)
    for (int j = 0; j < 22; ++j) {
      CHECK(out[1][p].r.joints2d[j][0] == out[0][p].r.joints2d[j][0]);
      CHECK(out[1][p].r.joints2d[j][1] == out[0][p].r.joints2d[j][1]);
    }
}

TEST_CASE("People movenet_limbs: the same results on 1 and 2 threads, with MoveNet runs of the rule's own") {
  const std::string model = mtc_test::model_path("body.mtcmodel");
  REQUIRE(!model.empty());
  const ImageU8 img = load_rgb(mtc_test::asset_path("basketball1.png"));
  capture::CaptureOptions co;
  co.models_dir = model.substr(0, model.rfind('/'));
  co.video = true;
  co.track = false;
  co.face = false;  // keeps the test short
  std::vector<capture::PersonFrame> res[2];
  for (int t = 0; t < 2; ++t) {
    ThreadPool pool(t + 1);
    capture::People people;
    capture::PeopleOptions po;
    po.max_people = 3;
    po.movenet_limbs = true;
    po.limbs_every_frame = true;
    REQUIRE(people.init(co, po, img.width(), img.height(), &pool).ok());
    for (int f = 0; f < 3; ++f) {
      capture::PersonFrame pf[3];
      int n = 0;
      REQUIRE(people.process(img, f, pf, &n).ok());
      CHECK(n == 2);
      for (int i = 0; i < n; ++i) res[t].push_back(pf[i]);
    }
    CHECK(people.limb_frames() == 3);
    CHECK(people.limb_movenet_runs() == 2);  // frames 1 and 2 have no detection of their own
  }
  REQUIRE(res[0].size() == res[1].size());
  for (size_t i = 0; i < res[0].size(); ++i) {
    CHECK(res[0][i].person_id == res[1][i].person_id);
    CHECK(std::memcmp(res[0][i].r.theta, res[1][i].r.theta, sizeof res[0][i].r.theta) == 0);
    CHECK(std::memcmp(res[0][i].r.joints3d, res[1][i].r.joints3d, sizeof res[0][i].r.joints3d) == 0);
  }
}

TEST_CASE("limbs: unsure arm landmarks are rejected with what hangs from them; sure ones and the legs are kept") {
  Measurements m = blazepose_person(300);
  m.body[kLeftElbow].conf = 0.3f;   // unsure: rejected, and the left wrist, hand rows and hand with it
  m.body[kRightWrist].conf = 0.45f;  // unsure: rejected with the right hand
  m.body[kLeftKnee].conf = 0.2f;    // a leg: kept unless LEGS
  Measurements legs = m;
  CHECK(reject_unsure_limbs(&m, 0.5f, false) == 2);
  CHECK(m.body[kLeftElbow].conf == 0);
  CHECK(m.body[kLeftWrist].conf == 0);
  CHECK(m.body[kLeftPinky].conf == 0);
  CHECK_FALSE(m.hand[0].found);
  CHECK(m.body[kRightWrist].conf == 0);
  CHECK(m.body[kRightThumb].conf == 0);
  CHECK_FALSE(m.hand[1].found);
  CHECK(m.body[kRightElbow].conf == 1.f);
  CHECK(m.body[kLeftKnee].conf == doctest::Approx(0.2f));
  CHECK(m.body[kLeftAnkle].conf == 1.f);
  CHECK(reject_unsure_limbs(&legs, 0.5f, true) == 3);
  CHECK(legs.body[kLeftKnee].conf == 0);
  CHECK(legs.body[kLeftAnkle].conf == 0);
  CHECK(legs.foot[0].heel.conf == 0);
  // nothing unsure: nothing changes
  Measurements sure = blazepose_person(300), copy = sure;
  CHECK(reject_unsure_limbs(&sure, 0.5f, true) == 0);
  CHECK(std::memcmp(sure.body, copy.body, sizeof sure.body) == 0);
}

TEST_CASE("limbs: an elbow or wrist on someone else's predicted keypoint is claimed, either side; unseen keypoints claim nothing") {
  // person A at x = 300; someone hidden behind at x = 340, their keypoints as their track last saw them
  Measurements a = blazepose_person(300);
  Vec2 claim[kMoveNetKeypoints];
  person_keypoints(340, claim);
  float vis[kMoveNetKeypoints];
  for (float& v : vis) v = 1.f;
  bool claimed[4] = {};
  CHECK(claimed_limbs(a, claim, vis, 0.5f, 10.f, claimed) == 0);  // A's own limbs lie 25+ px from theirs
  // A's net took the hidden person's right wrist (x 308) as its own left wrist (mirror sides count)
  a.body[kLeftWrist] = {claim[10].x + 3, claim[10].y - 2, 0.9f};
  CHECK(claimed_limbs(a, claim, vis, 0.5f, 10.f, claimed) == 1);
  CHECK(claimed[2]);
  CHECK_FALSE(claimed[0]);
  CHECK_FALSE(claimed[3]);
  // the same keypoint unseen by their track claims nothing
  bool none[4] = {};
  vis[10] = 0.2f;
  CHECK(claimed_limbs(a, claim, vis, 0.5f, 10.f, none) == 0);
  vis[10] = 1.f;
  Measurements r = a;
  CHECK(reject_claimed_limbs(&r, claim, vis, 0.5f, 10.f) == 1);
  CHECK(r.body[kLeftWrist].conf == 0);
  CHECK(r.body[kLeftIndex].conf == 0);
  CHECK_FALSE(r.hand[0].found);
  CHECK(r.body[kRightWrist].conf == 1.f);
  CHECK(r.hand[1].found);
}

TEST_CASE("limbs: a hand is kept only when its wrist agrees with the body's seen wrist") {
  Measurements m = blazepose_person(300);
  m.hand[0].kp[0] = {m.body[kLeftWrist].x + 4, m.body[kLeftWrist].y, 1.f};  // 4 px: agrees
  m.hand[1].kp[0] = {m.body[kRightWrist].x + 30, m.body[kRightWrist].y, 1.f};  // 30 px: someone else's
  CHECK(detach_disagreeing_hands(&m, 0.5f, 10.f) == 1);
  CHECK(m.hand[0].found);
  CHECK_FALSE(m.hand[1].found);
  // the body's wrist unseen: the hand is not attached to it
  m.body[kLeftWrist].conf = 0.3f;
  CHECK(detach_disagreeing_hands(&m, 0.5f, 10.f) == 1);
  CHECK_FALSE(m.hand[0].found);
}

TEST_CASE("People unsure_limbs, hand_wrist_agree, hidden_claim on a photo of two standing apart: nobody overlaps, nothing rejected, the same fits") {
  capture::PersonFrame out[2][4];
  int n[2] = {0, 0};
  still_off_and_on(
      [](capture::PeopleOptions& po, bool on) {
        po.unsure_limbs = po.unsure_legs = on;
        po.hand_wrist_agree = on ? 0.1f : 0.f;
        po.hidden_claim = on ? 0.08f : 0.f;
        po.hold_claimed = on;
      },
      [](const capture::People& people, bool) {
        CHECK(people.unsure_rejected() == 0);
        CHECK(people.hands_detached() == 0);
        CHECK(people.claimed_rejected() == 0);
      },
      out, n);
  REQUIRE(n[0] == 2);
  REQUIRE(n[1] == 2);
  for (int p = 0; p < 2; ++p)
    for (int j = 0; j < 62; ++j) {
      CHECK(out[1][p].r.joints2d[j][0] == out[0][p].r.joints2d[j][0]);
      CHECK(out[1][p].r.joints2d[j][1] == out[0][p].r.joints2d[j][1]);
    }
}

}  // TEST_SUITE
