// tests/test_people_split.cpp — PeopleOptions::young_split_every: a young slot started on two
// people overlapping is split by MoveNet on a square around its box. fixtures/people_split/
// (tools/people_eval/make_split_fixture.sh) holds frames 0-4 of `people_eval --scene three --seed
// 13`: a walker (body 0) in front of a standing body (body 2) that it hides 27-87 % of, and a
// second walker (body 1) apart; truth.txt gives each body's silhouette box (px).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "capture/people.h"
#include "io/image_codec.h"
#include "measure/movenet.h"
#include "capture_support.h"
#include "support.h"

using namespace mtc;

namespace {

constexpr int kFrames = 5, kBodies = 3;

// Silhouette box centres (x) of the bodies in each frame, from truth.txt.
bool read_truth(double cx[kFrames][kBodies]) {
  FILE* f = std::fopen(mtc_test::repo_path("fixtures/people_split/truth.txt").c_str(), "r");
  if (!f) return false;
  int n = 0, frame, body, x0, y0, x1, y1;
  double h, vis;
  while (std::fscanf(f, " truth frame_%d.png %d %d %d %d %d %lf %lf", &frame, &body, &x0, &y0, &x1, &y1, &h, &vis) == 8)
    if (frame >= 0 && frame < kFrames && body >= 0 && body < kBodies) cx[frame][body] = 0.5 * (x0 + x1), ++n;
  std::fclose(f);
  return n == kFrames * kBodies;
}

}  // namespace

TEST_SUITE("people") {

TEST_CASE("MoveNet::detect_square: the frame's own square gives detect()'s people; a zoomed square maps back to image px") {
  const std::string model = mtc_test::model_path("movenet-multipose.mtcnet");
  REQUIRE_MESSAGE(!model.empty(), "models/movenet-multipose.mtcnet (make models)");
  ImageU8 img;
  REQUIRE(io::read_image(mtc_test::asset_path("basketball1.png"), &img).ok());  // two men, x 40-160 and 440-640
  measure::MoveNet mn;
  REQUIRE(mn.init(model.substr(0, model.rfind('/')), nullptr).ok());
  measure::MoveNetPerson a[measure::kMoveNetPeople], b[measure::kMoveNetPeople], z[measure::kMoveNetPeople];
  int na = 0, nb = 0, nz = 0;
  REQUIRE(mn.detect(img, 0.2f, a, &na).ok());
  REQUIRE(mn.detect_square(img, 0, 0, float(std::max(img.width(), img.height())), 0.2f, b, &nb).ok());
  REQUIRE(na == 2);
  REQUIRE(nb == na);
  for (int i = 0; i < na; ++i) {  // the same input tensor and mapping: the same floats
    CHECK(a[i].score == b[i].score);
    CHECK(a[i].xmin == b[i].xmin);
    CHECK(a[i].ymax == b[i].ymax);
    for (int k = 0; k < measure::kMoveNetKeypoints; ++k) CHECK(a[i].kp[k].x == b[i].kp[k].x);
  }
  // the left man alone in a square of side 300 at (-50, 20): found there, his nose and hips within
  // 5 % of the square of where the whole frame puts them
  const int left = a[0].xmin < a[1].xmin ? 0 : 1;
  REQUIRE(mn.detect_square(img, -50.f, 20.f, 300.f, 0.2f, z, &nz).ok());
  REQUIRE(nz >= 1);
  int best = 0;
  for (int i = 1; i < nz; ++i)
    if (std::fabs(z[i].kp[0].x - a[left].kp[0].x) < std::fabs(z[best].kp[0].x - a[left].kp[0].x)) best = i;
  for (int k : {0, 11, 12}) {
    CAPTURE(k);
    CHECK(std::fabs(z[best].kp[k].x - a[left].kp[k].x) < 15.f);
    CHECK(std::fabs(z[best].kp[k].y - a[left].kp[k].y) < 15.f);
  }
  CHECK(mn.detect_square(img, 0, 0, 0.f, 0.2f, z, &nz).message().find("side") != std::string::npos);
}

TEST_CASE("People young_split_every: a slot on a walker and the body behind them is split into two by the zoomed MoveNet look; off, the body behind is not followed by frame 4") {
  const capture::CaptureOptions co = mtc_test::body_only_options(true, 30);
  REQUIRE(!co.models_dir.empty());
  double cx[kFrames][kBodies] = {};
  REQUIRE(read_truth(cx));
  ImageU8 frames[kFrames];
  for (int f = 0; f < kFrames; ++f) {
    char name[64];
    std::snprintf(name, sizeof name, "fixtures/people_split/frame_%04d.jpg", f);
    REQUIRE_MESSAGE(io::read_image(mtc_test::repo_path(name), &frames[f]).ok(), name);
  }
  for (const int every : {1, 0}) {
    CAPTURE(every);
    capture::People people;
    capture::PeopleOptions po;
    po.max_people = 4;
    po.young_split_every = every;
    po.movenet_on_demand = true;
    REQUIRE(people.init(co, po, frames[0].width(), frames[0].height(), nullptr).ok());
    capture::PersonFrame pf[4];
    int n = 0, id_pair = -1, on_pair = 0;
    int nearest[kBodies] = {-1, -1, -1};  // frame 4: the id of the fitted person nearest each body
    for (int f = 0; f < kFrames; ++f) {
      REQUIRE(people.process(frames[f], f, pf, &n).ok());
      for (int k = 0; k < kBodies; ++k) nearest[k] = -1;
      on_pair = 0;
      for (int i = 0; i < n; ++i) {  // each fitted person to the body whose silhouette centre is nearest its box's
        const double x = 0.5 * (pf[i].box[0] + pf[i].box[2]);
        if (x < 320) {  // the pair at the left (bodies 0 and 2; body 1 walks at the right)
          ++on_pair;
          if (f == 0) id_pair = pf[i].person_id;
        }
        int best = 0;
        for (int k = 1; k < kBodies; ++k)
          if (std::fabs(x - cx[f][k]) < std::fabs(x - cx[f][best])) best = k;
        nearest[best] = pf[i].person_id;
      }
      if (f == 0) CHECK(on_pair == 1);  // one slot on the walker and the body behind them
    }
    CHECK(id_pair >= 0);
    CHECK(nearest[1] >= 0);
    if (every > 0) {
      CHECK(people.splits() >= 1);
      CHECK(people.split_runs() >= 3);
      CHECK(n == 3);
      CHECK(on_pair == 2);
      CHECK(nearest[0] == id_pair);  // the walker keeps the slot's id of frame 0
      CHECK(nearest[2] >= 0);        // and the body behind is followed under an id of its own
      CHECK(nearest[2] != nearest[0]);
      CHECK(people.identities().next_id() == 3);
    } else {
      CHECK(people.split_runs() == 0);
      CHECK(n == 2);
      CHECK(on_pair == 1);  // still one slot on the pair
      CHECK(people.identities().next_id() == 2);
    }
  }
}

}  // TEST_SUITE
