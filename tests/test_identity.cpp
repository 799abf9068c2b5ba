// Tests of measure/identity: ids through a crossing, a person hidden and returning, ids never
// reused, size consistency between people at different depths, capacity, hand attachment
// between two close people, a slot spanning two people's boxes, an observation known not to be a
// track (not_id), the similarity measures against hand-computed values, histograms
// from a synthetic image, and no allocation per update.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>

#include "measure/identity.h"
#include "support.h"

using namespace mtc;
using namespace mtc::measure;

namespace {

// A standing person of height H px whose box's top-left is at (X, Y), with COCO keypoints laid out
// on a simple stick figure and a torso/leg colour given as two histogram bins.
PersonObservation person(float x, float y, float h, int torso_bin, int legs_bin, float score = 0.9f) {
  PersonObservation o;
  const float w = 0.4f * h;
  o.xmin = x;
  o.ymin = y;
  o.xmax = x + w;
  o.ymax = y + h;
  o.score = score;
  const float cx = x + 0.5f * w;
  const float fy[kIdKeypoints] = {0.06f, 0.05f, 0.05f, 0.06f, 0.06f, 0.2f, 0.2f, 0.35f, 0.35f,
                                  0.48f, 0.48f, 0.52f, 0.52f, 0.74f, 0.74f, 0.96f, 0.96f};
  const float fx[kIdKeypoints] = {0, -0.03f, 0.03f, -0.06f, 0.06f, -0.2f, 0.2f, -0.25f, 0.25f,
                                  -0.27f, 0.27f, -0.1f, 0.1f, -0.1f, 0.1f, -0.1f, 0.1f};
  for (int i = 0; i < kIdKeypoints; ++i) {
    o.kp[i] = {cx + fx[i] * h, y + fy[i] * h};
    o.kp_vis[i] = 0.9f;
  }
  if (torso_bin >= 0) o.hist[kIdTorso][torso_bin] = 1.f;
  if (legs_bin >= 0) o.hist[kIdLegs][legs_bin] = 1.f;
  return o;
}

}  // namespace

TEST_SUITE("identity") {

TEST_CASE("similarity measures: IoU, OKS and Bhattacharyya against hand-computed values") {
  PersonObservation a = person(0, 0, 100, 1, 2), b = person(20, 0, 100, 1, 2);  // boxes 40 x 100
  // overlap 20 x 100 = 2000, union 4000 + 4000 - 2000
  CHECK(box_iou(a, b) == doctest::Approx(2000.0 / 6000.0).epsilon(1e-6));
  CHECK(box_iou(a, a) == doctest::Approx(1.0).epsilon(1e-6));
  CHECK(keypoint_similarity(a, a) == doctest::Approx(1.0).epsilon(1e-6));
  // every keypoint 20 px away: mean of exp(-400 / (2 * 4000 * (2 sigma_i)^2))
  const float sig[kIdKeypoints] = {0.026f, 0.025f, 0.025f, 0.035f, 0.035f, 0.079f, 0.079f, 0.072f, 0.072f,
                                   0.062f, 0.062f, 0.107f, 0.107f, 0.087f, 0.087f, 0.089f, 0.089f};
  double want = 0;
  for (int i = 0; i < kIdKeypoints; ++i) want += std::exp(-400.0 / (2 * 4000.0 * 4 * sig[i] * sig[i]));
  CHECK(keypoint_similarity(a, b) == doctest::Approx(want / kIdKeypoints).epsilon(1e-5));
  float h1[kHistBins] = {}, h2[kHistBins] = {};
  h1[0] = 0.5f;
  h1[1] = 0.5f;
  h2[1] = 1.f;
  CHECK(histogram_similarity(h1, h1) == doctest::Approx(1.0).epsilon(1e-6));
  CHECK(histogram_similarity(h1, h2) == doctest::Approx(std::sqrt(0.5)).epsilon(1e-6));
  float empty[kHistBins] = {};
  CHECK(histogram_similarity(h1, empty) == 0.f);
  PersonObservation c = person(0, 0, 100, 3, 4);
  CHECK(appearance_similarity(a, c) == 0.f);
  CHECK(appearance_similarity(a, a) == doctest::Approx(1.0));
  PersonObservation d = person(0, 0, 100, -1, -1);
  CHECK(appearance_similarity(a, d, 0.5f) == 0.5f);
}

TEST_CASE("two people crossing keep their ids; ids never swap") {
  // A walks right, B walks left, at 30 fps, crossing (boxes overlapping fully) in the middle.
  // Different shirts and trousers. Person A is in front (larger score) only by chance of order.
  IdentityTracker tr;
  int ids[2];
  int id_a = -1, id_b = -1, switches = 0;
  for (int f = 0; f < 90; ++f) {
    const double t = f / 30.0;
    PersonObservation obs[2] = {person(100 + 4.f * f, 50, 200, 5, 9), person(460 - 4.f * f, 52, 200, 40, 22)};
    // alternate the order in which the detector lists them
    const bool flip = (f % 3) == 1;
    PersonObservation in[2] = {obs[flip ? 1 : 0], obs[flip ? 0 : 1]};
    REQUIRE(tr.update(in, 2, t, ids).ok());
    const int a = flip ? ids[1] : ids[0], b = flip ? ids[0] : ids[1];
    REQUIRE(a >= 0);
    REQUIRE(b >= 0);
    if (f == 0) {
      id_a = a;
      id_b = b;
    }
    if (a != id_a || b != id_b) ++switches;
  }
  CHECK(id_a != id_b);
  CHECK(switches == 0);
  CHECK(tr.next_id() == 2);
}

TEST_CASE("update's not_id: an observation known not to be a track never takes its id, even where it stands") {
  IdentityTracker tr;
  int ids[2];
  PersonObservation a = person(100, 50, 200, 5, 9);
  REQUIRE(tr.update(&a, 1, 0.0, ids).ok());
  const int id_a = ids[0];
  REQUIRE(id_a == 0);
  // the next frame: an observation on the track's very box, known not to be its person, gets a
  // new id
  const int not_a[1] = {id_a};
  REQUIRE(tr.update(&a, 1, 1 / 30.0, ids, nullptr, not_a).ok());
  CHECK(ids[0] == 1);
  // without not_id the same observation is the track's
  IdentityTracker tr2;
  REQUIRE(tr2.update(&a, 1, 0.0, ids).ok());
  REQUIRE(tr2.update(&a, 1, 1 / 30.0, ids).ok());
  CHECK(ids[0] == id_a);
}

TEST_CASE("one person goes behind another: the observation left is the front person's, whoever is nearer") {
  // A (front) walks right, B walks left; same clothes. Both seen at frame 0; from frame 1 only A
  // is observed (B is behind A), at a position that B's own prediction reaches as well as A's.
  // The matching cascade gives it to A, the track seen in the previous update; B stays hidden.
  IdentityTracker tr;
  int ids[2];
  PersonObservation both[2] = {person(200, 50, 200, 5, 9), person(280, 50, 200, 5, 9)};
  REQUIRE(tr.update(both, 2, 0.0, ids).ok());
  const int id_a = ids[0], id_b = ids[1];
  REQUIRE(id_a != id_b);
  // frame 1: both still seen (B now overlapping A), so both tracks count as seen
  PersonObservation f1[2] = {person(208, 50, 200, 5, 9), person(250, 50, 200, 5, 9)};
  REQUIRE(tr.update(f1, 2, 1 / 30.0, ids).ok());
  REQUIRE(ids[0] == id_a);
  REQUIRE(ids[1] == id_b);
  // frame 2: B hidden; frame 3: one observation half way between A's and B's predictions
  PersonObservation f2[1] = {person(216, 50, 200, 5, 9)};
  REQUIRE(tr.update(f2, 1, 2 / 30.0, ids).ok());
  CHECK(ids[0] == id_a);
  PersonObservation f3[1] = {person(218, 50, 200, 5, 9)};
  REQUIRE(tr.update(f3, 1, 3 / 30.0, ids).ok());
  CHECK(ids[0] == id_a);
  // without the cascade the hidden B, predicted at 250 - 2 * 42 = 166 .. 246, would compete for it
  int hidden = 0;
  for (int t = 0; t < tr.track_count(); ++t) hidden += tr.track(t).id == id_b && !tr.track(t).visible;
  CHECK(hidden == 1);
}

TEST_CASE("size consistency: a nearer person's observation does not go to the farther one's track") {
  // A (front, 280 px tall) and B (behind, 210 px; same clothes) cross. At frame 1 A's observation
  // is missing (its slot lost the person) while B is seen; at frame 2 one observation of A's
  // height lies between A's last box and B's, overlapping both. B's track, seen in the previous
  // update, comes first in the cascade: without the size term it takes the observation; with
  // it, the heights' ratio (1.33) leaves that pair 0.016 of its score and A's hidden track gets it.
  for (int with_size = 0; with_size < 2; ++with_size) {
    IdentityOptions opt;
    if (!with_size) opt.size_sigma = 0;
    IdentityTracker tr(opt);
    int ids[2];
    PersonObservation both[2] = {person(300, 50, 280, 5, 9), person(200, 120, 210, 5, 9)};
    REQUIRE(tr.update(both, 2, 0.0, ids).ok());
    const int id_a = ids[0], id_b = ids[1];
    REQUIRE(id_a != id_b);
    PersonObservation f1[1] = {person(204, 120, 210, 5, 9)};
    REQUIRE(tr.update(f1, 1, 1 / 30.0, ids).ok());
    REQUIRE(ids[0] == id_b);
    PersonObservation f2[1] = {person(240, 50, 280, 5, 9)};
    REQUIRE(tr.update(f2, 1, 2 / 30.0, ids).ok());
    CHECK(ids[0] == (with_size ? id_a : id_b));
  }
}

TEST_CASE("the hint: between two equally good tracks, the observation goes to the one its source followed") {
  for (int h = 0; h < 2; ++h) {
    IdentityTracker tr;
    int ids[2];
    // two people standing on the same spot in the same clothes (one hides the other exactly)
    PersonObservation two[2] = {person(200, 50, 200, 5, 9), person(200, 50, 200, 5, 9)};
    REQUIRE(tr.update(two, 2, 0.0, ids).ok());
    const int want = ids[h];
    PersonObservation one[1] = {person(200, 50, 200, 5, 9)};
    const int hint[1] = {want};
    REQUIRE(tr.update(one, 1, 1 / 30.0, ids, hint).ok());
    CHECK(ids[0] == want);
  }
}

TEST_CASE("crossing without appearance: motion prediction alone keeps the ids") {
  // Fast walkers (15 px per frame each) whose positions straddle the crossing between two frames:
  // at the frame after it, each one's last box is nearer the other's new box.
  IdentityTracker tr;
  int ids[2], id_a = -1, id_b = -1, switches = 0;
  for (int f = 0; f < 25; ++f) {
    const PersonObservation a = person(100 + 15.f * f, 50, 200, -1, -1), b = person(470 - 15.f * f, 50, 200, -1, -1);
    const bool flip = (f % 2) == 1;  // the detector lists them in either order
    PersonObservation in[2] = {flip ? b : a, flip ? a : b};
    REQUIRE(tr.update(in, 2, f / 30.0, ids).ok());
    const int ia = flip ? ids[1] : ids[0], ib = flip ? ids[0] : ids[1];
    if (f == 0) {
      id_a = ia;
      id_b = ib;
    }
    if (ia != id_a || ib != id_b) ++switches;
  }
  CHECK(switches == 0);
}

TEST_CASE("a person hidden for up to max_hidden_s keeps their id; longer gets a new one; ids never reused") {
  IdentityOptions opt;
  IdentityTracker tr(opt);
  int ids[2];
  PersonObservation a = person(100, 50, 200, 5, 9), b = person(400, 50, 200, 40, 22);
  PersonObservation both[2] = {a, b};
  REQUIRE(tr.update(both, 2, 0.0, ids).ok());
  const int ia = ids[0], ib = ids[1];
  // A leaves for 1.5 s (behind something), B stays; A returns 30 px further on
  double t = 0;
  for (int f = 1; f <= 45; ++f) {
    t = f / 30.0;
    REQUIRE(tr.update(&b, 1, t, ids).ok());
    CHECK(ids[0] == ib);
  }
  PersonObservation a2 = person(130, 55, 200, 5, 9);
  PersonObservation back[2] = {b, a2};
  t += 1 / 30.0;
  REQUIRE(tr.update(back, 2, t, ids).ok());
  CHECK(ids[0] == ib);
  CHECK(ids[1] == ia);
  // now A is gone for 2.5 s: forgotten, and comes back with a new id, never one used before
  const double gone = t;
  for (int f = 1; f <= 75; ++f) REQUIRE(tr.update(&b, 1, gone + f / 30.0, ids).ok());
  t = gone + 76 / 30.0;
  REQUIRE(tr.update(back, 2, t, ids).ok());
  CHECK(ids[0] == ib);
  CHECK(ids[1] != ia);
  CHECK(ids[1] != ib);
  CHECK(ids[1] == 2);
  // reset() forgets the tracks but not the counter
  tr.reset();
  REQUIRE(tr.update(both, 2, t + 1, ids).ok());
  CHECK(ids[0] == 3);
  CHECK(ids[1] == 4);
}

TEST_CASE("a new person next to a known one gets a new id") {
  IdentityTracker tr;
  int ids[2];
  PersonObservation a = person(100, 50, 200, 5, 9);
  REQUIRE(tr.update(&a, 1, 0, ids).ok());
  const int ia = ids[0];
  PersonObservation two[2] = {person(102, 50, 200, 5, 9), person(300, 60, 180, 40, 22)};
  REQUIRE(tr.update(two, 2, 1 / 30.0, ids).ok());
  CHECK(ids[0] == ia);
  CHECK(ids[1] == ia + 1);
}

TEST_CASE("capacity: 50 people in one frame gives kMaxPeople ids, the most confident, and no crash") {
  IdentityTracker tr;
  PersonObservation obs[50];
  int ids[50];
  for (int i = 0; i < 50; ++i) obs[i] = person(float(30 * i), 10, 100, i % 64, (7 * i) % 64, 0.5f + 0.009f * i);
  REQUIRE(tr.update(obs, 50, 0, ids).ok());
  int followed = 0;
  for (int i = 0; i < 50; ++i) followed += ids[i] >= 0;
  CHECK(followed == kMaxPeople);
  // the most confident (highest index) are the ones followed
  for (int i = 50 - kMaxPeople; i < 50; ++i) CHECK(ids[i] >= 0);
  CHECK(tr.track_count() == kMaxPeople);
  PersonObservation too_many[kMaxPeople * 4 + 1];
  int ids2[kMaxPeople * 4 + 1];
  CHECK_FALSE(tr.update(too_many, kMaxPeople * 4 + 1, 1, ids2).ok());
}

TEST_CASE("a slot whose box holds two people's boxes spans them; one duplicate or one person twice does not") {
  // cross seed 16 of people_eval, frame 27: the old slot's box around both walkers (178 x 187 px),
  // the two new slots started on their detections, side by side inside it
  const float boxes[4][4] = {{222, 174, 400, 361}, {305, 175, 406, 359}, {196, 179, 306, 361}, {500, 170, 560, 360}};
  bool on[4] = {true, true, true, true};
  CHECK(spans_two_boxes(0, boxes, on, 4, 0.5f, 0.7f));
  CHECK_FALSE(spans_two_boxes(1, boxes, on, 4, 0.5f, 0.7f));  // smaller than the box that holds it
  CHECK_FALSE(spans_two_boxes(3, boxes, on, 4, 0.5f, 0.7f));  // alone
  on[2] = false;  // one new slot only: a duplicate (the duplicate rule decides), not two people
  CHECK_FALSE(spans_two_boxes(0, boxes, on, 4, 0.5f, 0.7f));
  // two slots inside that are one person (overlapping): not two people
  const float same[3][4] = {{100, 100, 260, 300}, {110, 105, 200, 295}, {120, 110, 210, 290}};
  const bool on3[3] = {true, true, true};
  CHECK_FALSE(spans_two_boxes(0, same, on3, 3, 0.5f, 0.7f));
  // the outer box not active, or out of range
  const bool off[3] = {false, true, true};
  CHECK_FALSE(spans_two_boxes(0, same, off, 3, 0.5f, 0.7f));
  CHECK_FALSE(spans_two_boxes(5, same, on3, 3, 0.5f, 0.7f));
}

TEST_CASE("hand attachment: a hand nearer someone else's wrist is theirs") {
  // person 0's right wrist at (200, 300), person 1's left wrist at (230, 305): close people
  const Vec2 wrists[4] = {{100, 300}, {200, 300}, {230, 305}, {330, 300}};
  const float vis[4] = {0.9f, 0.9f, 0.9f, 0.9f};
  CHECK(wrist_owner({205, 301}, wrists, vis, 2, 60) == 0);
  CHECK(wrist_owner({226, 304}, wrists, vis, 2, 60) == 1);  // searched from person 0's wrist, but 1's
  CHECK(wrist_owner({600, 600}, wrists, vis, 2, 60) == -1);
  const float vis1[4] = {0.9f, 0.9f, 0.0f, 0.9f};  // person 1's left wrist unseen
  CHECK(wrist_owner({226, 304}, wrists, vis1, 2, 60) == 0);
}

TEST_CASE("histograms from an image: torso and legs regions see their own colours") {
  ImageU8 img(400, 400, 3);
  std::memset(img.data(), 0, img.stride() * img.height());
  // torso red (rows 80-200), legs blue (rows 210-390), x 90-260
  for (int y = 0; y < 400; ++y)
    for (int x = 90; x < 260; ++x) {
      uint8_t* p = img.row(y) + 3 * x;
      if (y >= 80 && y < 200) p[0] = 230;
      if (y >= 210 && y < 390) p[2] = 230;
    }
  PersonObservation o = person(100, 40, 350, -1, -1);  // keypoints: shoulders y=110, hips y=222, ankles y=376
  person_histograms(img, &o);
  const int red = 3 * 16, blue = 3;
  CHECK(o.hist[kIdTorso][red] > 0.9f);
  CHECK(o.hist[kIdLegs][blue] > 0.6f);  // the hull between the legs is in the blue band here
  float s = 0;
  for (int b = 0; b < kHistBins; ++b) s += o.hist[kIdLegs][b];
  CHECK(s == doctest::Approx(1.0).epsilon(1e-5));
  // a person entirely outside the image: unmeasured
  PersonObservation out = person(1000, 1000, 100, -1, -1);
  person_histograms(img, &out);
  CHECK(histogram_similarity(out.hist[kIdTorso], out.hist[kIdTorso]) == 0.f);
}

TEST_CASE("update allocates nothing") {
  IdentityTracker tr;
  PersonObservation obs[3] = {person(0, 0, 100, 1, 2), person(200, 0, 100, 3, 4), person(400, 0, 100, 5, 6)};
  int ids[3];
  REQUIRE(tr.update(obs, 3, 0, ids).ok());
  mtc_test::AllocCounter count;
  for (int f = 1; f < 20; ++f) REQUIRE(tr.update(obs, 3 - (f % 2), f / 30.0, ids).ok());
  CHECK(count.count() == 0);
}

TEST_CASE("person regions: another person's pixels are greyed outside one's own, and inside it when they are in front") {
  // A (box left at x 100) and B (x 140), 200 px tall stick figures overlapping in the image
  const PersonObservation a = person(100, 20, 200, -1, -1), b = person(140, 20, 200, -1, -1);
  PersonRegion ra, rb, empty;
  person_region(a.kp, a.kp_vis, 200, &ra);
  person_region(b.kp, b.kp_vis, 200, &rb);
  REQUIRE(ra.n > 10);
  // on A's left hip-knee segment (radius 0.05 * 200 = 10 px), off it by 12 px, far away
  const Vec2 hip = a.kp[kCocoLeftHip], knee = a.kp[13];
  CHECK(in_region(ra, 0.5f * (hip.x + knee.x), 0.5f * (hip.y + knee.y)));
  CHECK(in_region(ra, 0.5f * (hip.x + knee.x) - 9, 0.5f * (hip.y + knee.y)));
  CHECK(!in_region(ra, 0.5f * (hip.x + knee.x) - 12, 0.5f * (hip.y + knee.y)));
  CHECK(!in_region(ra, 10, 10));
  CHECK(!in_region(empty, ra.ax[0], ra.ay[0]));
  // a visible keypoint missing drops its segments: no left forearm without the left wrist
  PersonObservation a2 = a;
  a2.kp_vis[kCocoLeftWrist] = 0;
  PersonRegion ra2;
  person_region(a2.kp, a2.kp_vis, 200, &ra2);
  const Vec2 elbow = a.kp[7], wrist = a.kp[kCocoLeftWrist];
  CHECK(in_region(ra, 0.3f * elbow.x + 0.7f * wrist.x, 0.3f * elbow.y + 0.7f * wrist.y));
  CHECK(!in_region(ra2, 0.3f * elbow.x + 0.7f * wrist.x, 0.3f * elbow.y + 0.7f * wrist.y));

  ImageU8 img(320, 240, 3), out;
  std::memset(img.data(), 200, img.size());
  out.reserve(320, 240, 3);
  const Vec2 bw = b.kp[kCocoRightWrist];          // B's right wrist: outside A
  const Vec2 torso = {0.5f * (a.kp[kCocoRightShoulder].x + a.kp[kCocoRightHip].x),
                      0.5f * (a.kp[kCocoRightShoulder].y + a.kp[kCocoRightHip].y)};  // A's right side
  REQUIRE(in_region(rb, torso.x, torso.y));       // ... which B's torso covers too
  REQUIRE(!in_region(ra, bw.x, bw.y));
  const bool behind = false, in_front = true;
  uint64_t allocs = 0;
  {
    mtc_test::AllocCounter count;
    grey_out_others(img, ra, &rb, &behind, 1, &out);
    allocs = count.count();
  }
  CHECK(allocs == 0);
  auto px = [&](Vec2 p) { return int(out.at(int(p.x), int(p.y), 1)); };
  CHECK(px(bw) == 128);
  CHECK(px(torso) == 200);  // B is behind: A's own pixels stay
  CHECK(px({10, 10}) == 200);
  CHECK(px(a.kp[kCocoNose]) == 200);
  grey_out_others(img, ra, &rb, &in_front, 1, &out);
  CHECK(px(bw) == 128);
  CHECK(px(torso) == 128);  // B in front: those pixels are B's
  CHECK(px({10, 10}) == 200);
  CHECK(px({float(a.kp[kCocoLeftAnkle].x), float(a.kp[kCocoLeftAnkle].y)}) == 200);  // A's, and B does not reach it
  CHECK(!in_region(rb, a.kp[kCocoLeftAnkle].x, a.kp[kCocoLeftAnkle].y));
  // the source is untouched
  CHECK(img.at(int(bw.x), int(bw.y), 1) == 200);
}

}  // TEST_SUITE
