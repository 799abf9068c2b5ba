// Tests of several people in stage 1: the person detector's full set of detections on a real
// photo of two people (basketball1.png, Debian opencv-doc), one Frontend per person sharing the
// nets' weights, each seeded with its own detection, and their bodies staying on their own person.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "io/image_codec.h"
#include "measure/frontend.h"
#include "measure/identity.h"
#include "measure/landmarks.h"
#include "support.h"

using namespace mtc;
using namespace mtc::measure;

namespace {

ImageU8 load_rgb(const std::string& path) {
  ImageU8 img;
  REQUIRE_MESSAGE(io::read_image(path, &img).ok(), path);
  REQUIRE(img.channels() == 3);
  return img;
}

// Mean x of the body landmarks the net sees (visibility >= 0.5), image px.
float mean_visible_x(const Measurements& m) {
  float s = 0;
  int n = 0;
  for (int i = 0; i < kBodyCount; ++i)
    if (m.body[i].conf >= 0.5f) s += m.body[i].x, ++n;
  return n ? s / n : -1.f;
}

}  // namespace

TEST_SUITE("people") {

TEST_CASE("two people in a real photo: both detected, one Frontend each, no landmarks on the other person") {
  const std::string model = mtc_test::model_path("blazepose-full.mtcnet");
  REQUIRE(!model.empty());
  const std::string photo = mtc_test::asset_path("basketball1.png");
  REQUIRE(!photo.empty());
  const ImageU8 img = load_rgb(photo);  // 640x480: one man left (x about 40-160), one right (x about 440-640)
  FrontendOptions opt;
  opt.models_dir = model.substr(0, model.rfind('/'));
  opt.tracking = true;
  Frontend first;
  REQUIRE(first.init(opt, nullptr).ok());
  PersonDetection det[8];
  int n = 0;
  REQUIRE(first.detect_people(img, kMinPeopleDetection, det, 8, &n).ok());
  MESSAGE(n << " detections");
  for (int i = 0; i < n; ++i)
    MESSAGE("  score " << det[i].score << " box x " << det[i].xmin << ".." << det[i].xmax << " y " << det[i].ymin << ".."
                       << det[i].ymax);
  REQUIRE(n >= 2);
  // at the single-person threshold only the man facing the camera is found
  PersonDetection strict[8];
  int ns = 0;
  REQUIRE(first.detect_people(img, opt.min_detection, strict, 8, &ns).ok());
  CHECK(ns == 1);
  // the two most confident are the two people, one on each side
  const float c0 = 0.5f * (det[0].xmin + det[0].xmax), c1 = 0.5f * (det[1].xmin + det[1].xmax);
  CHECK(std::min(c0, c1) < 250.f);
  CHECK(std::max(c0, c1) > 400.f);
  // detect_people is repeatable and leaves no tracking state behind
  PersonDetection again[8];
  int n2 = 0;
  REQUIRE(first.detect_people(img, kMinPeopleDetection, again, 8, &n2).ok());
  CHECK(n2 == n);
  CHECK(std::memcmp(&again[0].roi, &det[0].roi, sizeof det[0].roi) == 0);
  CHECK_FALSE(first.tracking_body());

  Frontend second;
  REQUIRE(second.init_shared(first, nullptr).ok());
  Measurements m[2];
  Frontend* fe[2] = {&first, &second};
  for (int p = 0; p < 2; ++p) {
    fe[p]->seed_body_roi(det[p].roi);
    CHECK(fe[p]->tracking_body());
    REQUIRE(fe[p]->process(img, 0, &m[p]).ok());
    REQUIRE(m[p].body_found);
    const float cx = 0.5f * (det[p].xmin + det[p].xmax);
    const float mx = mean_visible_x(m[p]);
    MESSAGE("person " << p << ": box centre x " << cx << ", landmarks' mean x " << mx);
    // one person, one body: the landmarks stay on this person's side of the photo
    if (cx < 320) CHECK(mx < 320.f);
    else CHECK(mx > 320.f);
  }
  // a replica computes exactly what the original does from the same ROI (shared weights)
  Measurements r;
  second.seed_body_roi(det[0].roi);
  REQUIRE(second.process(img, 0, &r).ok());
  for (int i = 0; i < kBodyCount; ++i) {
    CHECK(r.body[i].x == m[0].body[i].x);
    CHECK(r.body[i].y == m[0].body[i].y);
  }
}

TEST_CASE("init_shared of a Frontend that was never initialised is refused") {
  Frontend a, b;
  CHECK_FALSE(b.init_shared(a, nullptr).ok());
}

}  // TEST_SUITE

#include "capture/people.h"

namespace {

capture::CaptureOptions people_capture_options(const std::string& models_dir, bool video) {
  capture::CaptureOptions o;
  o.models_dir = models_dir;
  o.video = video;
  o.track = false;  // stages 1-2 here; stage 3 per person is the same Capture as one person's
  return o;
}

}  // namespace

TEST_SUITE("people") {

TEST_CASE("People on a photo of two: two fits with ids 0 and 1, each on its own person; a repeated frame keeps the ids") {
  const std::string model = mtc_test::model_path("body.mtcmodel");
  REQUIRE(!model.empty());
  const std::string dir = model.substr(0, model.rfind('/'));
  const ImageU8 img = load_rgb(mtc_test::asset_path("basketball1.png"));
  for (int video = 0; video < 2; ++video) {
    capture::People people;
    capture::PeopleOptions po;
    po.max_people = 4;
    REQUIRE(people.init(people_capture_options(dir, video == 1), po, img.width(), img.height(), nullptr).ok());
    std::vector<capture::PersonFrame> out(4);
    const int frames = video ? 5 : 1;
    for (int f = 0; f < frames; ++f) {
      int n = 0;
      REQUIRE(people.process(img, f, out.data(), &n).ok());
      REQUIRE(n == 2);
      CHECK(out[0].person_id == 0);
      CHECK(out[1].person_id == 1);
      const float c0 = 0.5f * (out[0].box[0] + out[0].box[2]), c1 = 0.5f * (out[1].box[0] + out[1].box[2]);
      CHECK(std::fabs(c0 - c1) > 250.f);
      for (int p = 0; p < 2; ++p) {
        // the fitted pelvis projects inside this person's landmark box, not the other's
        const double* u = out[p].r.joints2d[0];
        CHECK(u[0] >= out[p].box[0] - 20);
        CHECK(u[0] <= out[p].box[2] + 20);
      }
    }
    CHECK(people.capped_detections() == 0);
  }
}

TEST_CASE("People with max_people 1 follows one person and counts the one it leaves out") {
  const std::string model = mtc_test::model_path("body.mtcmodel");
  REQUIRE(!model.empty());
  const ImageU8 img = load_rgb(mtc_test::asset_path("basketball1.png"));
  capture::People people;
  capture::PeopleOptions po;
  po.max_people = 1;
  REQUIRE(people.init(people_capture_options(model.substr(0, model.rfind('/')), false), po, img.width(), img.height(),
                      nullptr)
              .ok());
  capture::PersonFrame out[1];
  int n = 0;
  REQUIRE(people.process(img, 0, out, &n).ok());
  CHECK(n == 1);
  CHECK(people.capped_detections() == 1);
  capture::PeopleOptions bad;
  bad.max_people = 0;
  capture::People p2;
  CHECK_FALSE(p2.init(people_capture_options(model.substr(0, model.rfind('/')), false), bad, 64, 64, nullptr).ok());
}

}  // TEST_SUITE
