// Tests of measure/facing.h: the facing of a body seen from the front and from the back, the
// left/right swap with mirrored depths (a net's front/back confusion undone exactly), and the
// front/back guard's rule on video facing sequences.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>

#include "measure/facing.h"
#include "measure/landmarks.h"
#include "measure/measurements.h"

using namespace mtc::measure;

namespace {

// A standing body in camera axes (x right, y down, z forward, metres, hip-centred) facing the
// camera when FRONT (its left side at +x, nose towards −z), its back to it otherwise; 2D by a
// weak perspective (f / z0 = 200 px per metre about the image centre (320, 240)). Every landmark
// gets a distinct visibility so a swap shows in the confidences too.
void make_body(bool front, Measurements* m) {
  m->clear();
  m->body_found = true;
  m->body_flag = 0.9f;
  const float s = front ? 1.f : -1.f;  // the subject's left is at x = s * |x|, forward at z = -s
  auto put = [&](int i, float side, float y, float fwd) {
    m->body_world[i] = {s * side, y, -s * fwd};
    m->body[i] = {320 + 200 * s * side, 240 + 200 * y, 0.5f + 0.01f * float(i)};
  };
  put(kNose, 0, -0.62f, 0.1f);
  const float lr[2] = {1, -1};  // left, right
  for (int k = 0; k < 2; ++k) {
    const float x = lr[k];
    put(k ? kRightEyeInner : kLeftEyeInner, 0.015f * x, -0.65f, 0.08f);
    put(k ? kRightEye : kLeftEye, 0.03f * x, -0.65f, 0.08f);
    put(k ? kRightEyeOuter : kLeftEyeOuter, 0.045f * x, -0.65f, 0.07f);
    put(k ? kRightEar : kLeftEar, 0.075f * x, -0.63f, 0);
    put(k ? kMouthRight : kMouthLeft, 0.025f * x, -0.58f, 0.08f);
    put(k ? kRightShoulder : kLeftShoulder, 0.18f * x, -0.45f, 0);
    put(k ? kRightElbow : kLeftElbow, 0.2f * x, -0.18f, 0.05f);
    put(k ? kRightWrist : kLeftWrist, 0.22f * x, 0.05f, 0.15f);
    put(k ? kRightPinky : kLeftPinky, 0.23f * x, 0.1f, 0.16f);
    put(k ? kRightIndex : kLeftIndex, 0.21f * x, 0.11f, 0.18f);
    put(k ? kRightThumb : kLeftThumb, 0.2f * x, 0.08f, 0.18f);
    put(k ? kRightHip : kLeftHip, 0.1f * x, 0, 0);
    put(k ? kRightKnee : kLeftKnee, 0.11f * x, 0.42f, 0.05f);
    put(k ? kRightAnkle : kLeftAnkle, 0.11f * x, 0.82f, -0.02f);
    put(k ? kRightHeel : kLeftHeel, 0.11f * x, 0.86f, -0.07f);
    put(k ? kRightFootIndex : kLeftFootIndex, 0.12f * x, 0.87f, 0.15f);
  }
  for (int h = 0; h < 2; ++h) {
    HandMeasurements& hm = m->hand[h];
    hm.found = true;
    hm.flag = 0.8f + 0.1f * float(h);
    hm.handedness = h ? 0.9f : 0.2f;
    hm.handedness_agrees = true;
    for (int i = 0; i < kHandCount; ++i) {
      hm.kp[i] = {float(100 * h + i), float(i), hm.flag};
      hm.world[i] = {0.01f * float(i), 0.002f * float(h), -0.001f * float(i)};
    }
    finish_hand(&hm);
  }
  finish_body(m);
}

// A net that takes a person for one facing the other way gives the relabelled mirror image:
// left and right swapped, depths negated (facing.h).
void confuse(const Measurements& truth, Measurements* net) {
  *net = truth;
  const int pairs[][2] = {{kLeftEyeInner, kRightEyeInner}, {kLeftEye, kRightEye}, {kLeftEyeOuter, kRightEyeOuter},
                          {kLeftEar, kRightEar}, {kMouthLeft, kMouthRight}};
  for (const auto& p : pairs) {
    net->body[p[0]] = truth.body[p[1]], net->body[p[1]] = truth.body[p[0]];
    net->body_world[p[0]] = truth.body_world[p[1]], net->body_world[p[1]] = truth.body_world[p[0]];
  }
  for (int l = kLeftShoulder; l < kBodyCount; l += 2) {
    net->body[l] = truth.body[l + 1], net->body[l + 1] = truth.body[l];
    net->body_world[l] = truth.body_world[l + 1], net->body_world[l + 1] = truth.body_world[l];
  }
  for (int i = 0; i < kBodyCount; ++i) net->body_world[i].z = -net->body_world[i].z;
  net->hand[0] = truth.hand[1], net->hand[1] = truth.hand[0];
  for (int s = 0; s < 2; ++s) net->hand[s].handedness_agrees = (net->hand[s].handedness >= 0.5f) == (s == 1);
  finish_body(net);
}

void check_same(const Measurements& a, const Measurements& b) {
  for (int i = 0; i < kBodyKpCount; ++i) {
    CHECK(a.body[i].x == b.body[i].x);
    CHECK(a.body[i].y == b.body[i].y);
    CHECK(a.body[i].conf == b.body[i].conf);
    CHECK(a.body_world[i].x == b.body_world[i].x);
    CHECK(a.body_world[i].y == b.body_world[i].y);
    CHECK(a.body_world[i].z == b.body_world[i].z);
  }
  for (int p = 0; p < kNumBodyParts; ++p) {
    CHECK(a.body_part[p].x == doctest::Approx(b.body_part[p].x).epsilon(1e-6));
    CHECK(a.body_part[p].z == doctest::Approx(b.body_part[p].z).epsilon(1e-6));
    CHECK(a.body_part[p].conf == b.body_part[p].conf);
  }
  for (int s = 0; s < 2; ++s) {
    CHECK(a.foot[s].heel.x == b.foot[s].heel.x);
    CHECK(a.foot[s].toe.y == b.foot[s].toe.y);
    CHECK(a.hand[s].flag == b.hand[s].flag);
    CHECK(a.hand[s].handedness == b.hand[s].handedness);
    CHECK(a.hand[s].handedness_agrees == b.hand[s].handedness_agrees);
    CHECK(a.hand[s].kp[5].x == b.hand[s].kp[5].x);
    CHECK(a.hand[s].world[7].z == b.hand[s].world[7].z);
  }
}

}  // namespace

TEST_SUITE("facing") {

TEST_CASE("world_facing: negative facing the camera, positive from behind, 0 without a body") {
  Measurements m;
  make_body(true, &m);
  const float front = world_facing(m);
  make_body(false, &m);
  const float back = world_facing(m);
  // left = 2 x (0.18 + 0.1) m wide, up = 0.45 m: |(left x up).z| = 0.56 x 0.45
  CHECK(front == doctest::Approx(-0.56f * 0.45f).epsilon(1e-5));
  CHECK(back == doctest::Approx(0.56f * 0.45f).epsilon(1e-5));
  m.clear();
  CHECK(world_facing(m) == 0.f);
}

TEST_CASE("swap_facing undoes a front/back confusion exactly, and twice is the identity") {
  for (int front = 0; front < 2; ++front) {
    Measurements truth, net;
    make_body(front != 0, &truth);
    confuse(truth, &net);
    CHECK((world_facing(net) < 0) != (world_facing(truth) < 0));
    // the confused labelling puts the subject's left hip on the other image side
    CHECK((net.body[kLeftHip].x - net.body[kRightHip].x) * (truth.body[kLeftHip].x - truth.body[kRightHip].x) < 0);
    Measurements fixed = net;
    swap_facing(&fixed);
    check_same(fixed, truth);
    // the swapped hands keep their own landmarks and say whether their handedness fits their side now
    CHECK(fixed.hand[0].handedness_agrees);
    CHECK(fixed.hand[1].handedness_agrees);
    swap_facing(&fixed);
    check_same(fixed, net);
    CHECK_FALSE(fixed.hand[0].handedness_agrees);  // a right hand (0.9) on the left side
  }
}

TEST_CASE("FacingGuard: a jump from clearly front to clearly back between frames is swapped; a turn is not") {
  FacingGuard g;
  g.clear = 0.1f;
  // a turn through the side view: no swap
  const float turn[] = {-0.2f, -0.12f, -0.05f, 0.03f, 0.11f, 0.2f};
  for (int i = 0; i < 6; ++i) CHECK_FALSE(g.update(turn[i], i > 0));
  // a jump: swapped while the net keeps the other labelling, back when it returns
  g = FacingGuard();
  CHECK_FALSE(g.update(-0.2f, false));
  CHECK(g.update(0.19f, true));
  CHECK(g.update(0.2f, true));
  CHECK(g.update(0.05f, true));   // towards the side view: the swap holds
  CHECK(g.update(-0.2f, true));   // a sign change from 0.05, which is not clear: no toggle
  CHECK_FALSE(g.update(0.2f, true));  // a clear jump back from -0.2: toggled off
  // a restart (the previous frame was not this person's, or was not fitted) takes the net's labelling
  CHECK(g.update(-0.2f, true));
  CHECK_FALSE(g.update(0.2f, false));
}

}  // TEST_SUITE
