// Tests of fit/camera_pitch.h: the camera pitch recovered from a body whose world landmarks stand
// upright in the camera frame (as the body net gives them) while its 2D landmarks are those of a
// camera pitched down or up; no estimate from a body cut at the waist; the running median.
#include <doctest/doctest.h>

#include <cmath>

#include "core/camera.h"
#include "fit/camera_pitch.h"
#include "measure/measurements.h"
#include "support.h"

using namespace mtc;

namespace {

// BlazePose landmarks of a standing person (metres; x right, y down, z forward; hip-centred),
// arms slightly forward, feet pointing at the camera (toes nearer than heels).
void standing_body(double X[33][3]) {
  for (int k = 0; k < 33; ++k) X[k][0] = X[k][1] = X[k][2] = 0;
  auto set = [&](int k, double x, double y, double z) { X[k][0] = x, X[k][1] = y, X[k][2] = z; };
  set(0, 0, -0.72, -0.10);                             // nose
  set(11, 0.19, -0.50, 0), set(12, -0.19, -0.50, 0);  // shoulders (subject's left at +x)
  set(13, 0.24, -0.22, -0.05), set(14, -0.24, -0.22, -0.05);
  set(15, 0.26, 0.03, -0.15), set(16, -0.26, 0.03, -0.15);
  set(23, 0.10, 0, 0), set(24, -0.10, 0, 0);  // hips
  set(25, 0.11, 0.44, -0.03), set(26, -0.11, 0.44, -0.03);
  set(27, 0.11, 0.86, 0.02), set(28, -0.11, 0.86, 0.02);
  set(29, 0.11, 0.92, 0.07), set(30, -0.11, 0.92, 0.07);    // heels
  set(31, 0.12, 0.94, -0.14), set(32, -0.12, 0.94, -0.14);  // toes
}

// Measurements of that body seen by CAM pitched PITCH_DEG down (the body turned by the pitch
// about the camera x axis, its hips DIST metres ahead): 2D by the pinhole, world landmarks upright.
measure::Measurements seen_by(const PinholeCamera& cam, double pitch_deg, double dist) {
  double X[33][3];
  standing_body(X);
  measure::Measurements m;
  m.clear();
  m.width = cam.width, m.height = cam.height;
  m.body_found = true;
  const double e = pitch_deg * M_PI / 180, c = std::cos(e), s = std::sin(e);
  for (int k = 0; k < 33; ++k) {
    const double P[3] = {X[k][0], c * X[k][1] - s * X[k][2] + 0.1, s * X[k][1] + c * X[k][2] + dist};
    double uv[2];
    cam.project(P, uv);
    m.body[k].x = float(uv[0]), m.body[k].y = float(uv[1]), m.body[k].conf = 0.95f;
    m.body_world[k].x = float(X[k][0]), m.body_world[k].y = float(X[k][1]), m.body_world[k].z = float(X[k][2]);
  }
  return m;
}

}  // namespace

TEST_SUITE("camera_pitch") {

TEST_CASE("frame_pitch_deg recovers the pitch of a camera looking down, level or up") {
  const PinholeCamera cam = PinholeCamera::default_for(640, 480, 640);
  for (double pitch : {-15.0, 0.0, 10.0, 30.0, 50.0}) {
    for (double dist : {3.5, 7.0}) {
      CAPTURE(pitch);
      CAPTURE(dist);
      double est = 1e9;
      REQUIRE(fit::frame_pitch_deg(seen_by(cam, pitch, dist), cam, &est));
      CHECK(std::fabs(est - pitch) < 1.0);
    }
  }
}

TEST_CASE("frame_pitch_deg gives no estimate without a body, or with the legs below the frame") {
  const PinholeCamera cam = PinholeCamera::default_for(640, 480, 640);
  double est = 7;
  measure::Measurements m = seen_by(cam, 20, 3);
  m.body_found = false;
  CHECK_FALSE(fit::frame_pitch_deg(m, cam, &est));
  m = seen_by(cam, 20, 3);
  for (int k = 25; k < 33; ++k) m.body[k].y = 480 + 10.0f * k;  // cut at the waist: knees down outside
  CHECK_FALSE(fit::frame_pitch_deg(m, cam, &est));
  m = seen_by(cam, 20, 3);
  m.body[11].conf = 0.2f;  // a shoulder not seen
  CHECK_FALSE(fit::frame_pitch_deg(m, cam, &est));
  CHECK(est == 7);
}

TEST_CASE("PitchEstimate: the running median of the pitches added, in 0.5 degree bins") {
  fit::PitchEstimate p;
  CHECK(p.count() == 0);
  CHECK(p.median_deg() == 0);
  p.add(10.2);
  CHECK(p.median_deg() == 10);
  p.add(40);
  p.add(-3.1);
  CHECK(p.count() == 3);
  CHECK(p.median_deg() == 10);
  p.add(12.4);  // even count: the lower middle
  CHECK(p.median_deg() == 10);
  p.add(13);
  CHECK(p.median_deg() == 12.5);
  p.add(500);  // beyond the grid: the last bin
  p.add(NAN);  // ignored
  CHECK(p.count() == 6);
  p.reset();
  CHECK(p.count() == 0);
}

TEST_CASE("mtc capture --camera-pitch auto reports its estimate for one person; an unknown word is a usage error") {
  const std::string img = mtc_test::asset_path("messi5.jpg"), model = mtc_test::model_path("body.mtcmodel");
  REQUIRE(!img.empty());
  REQUIRE(!model.empty());
  const std::string models = model.substr(0, model.rfind('/'));
  mtc_test::TmpDir d;
  int rc = -1;
  std::string out = mtc_test::run_sh("'" + mtc_test::mtc_bin() + "' capture '" + img + "' -o '" + d / "a" + "' --quiet --no-hands --no-face --max-people 1 " +
                                     "--camera-pitch auto --models '" + models + "'", &rc);
  CHECK(rc == 0);
  CHECK(out.find("camera pitch (--camera-pitch auto): ") != std::string::npos);
  CHECK(out.find("degrees below the horizontal") != std::string::npos);
  out = mtc_test::run_sh("'" + mtc_test::mtc_bin() + "' capture '" + img + "' -o '" + d / "b" + "' --quiet --camera-pitch sideways", &rc);
  CHECK(rc == 2);
}

}  // TEST_SUITE
