// tests/test_people_tiles.cpp — PeopleOptions::tile_every: MoveNet on zoomed squares of the frame
// for people too small for its whole-frame pass at 256 px. fixtures/people_small/vtest_0010.jpg
// is frame 10 of vtest.avi (Debian opencv-doc) scaled to 640x480 (tools/people_eval/
// make_small_fixture.sh): a pedestrian about 65 px tall at x 387-416, y 139-204 whom MoveNet
// misses on the whole frame and finds in the square of side 320 at (160, 0).
// fixtures/people_cut/cross15_0010.jpg is frame 10 of `people_eval --scene cross --seed 15`
// (tools/people_eval/make_cut_fixture.sh): a walker at x 359-419, y 164-364 whom MoveNet misses on
// the whole frame and whom every square of the grid that sees them cuts.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "capture/people.h"
#include "core/thread_pool.h"
#include "io/image_codec.h"
#include "measure/movenet.h"
#include "capture_support.h"
#include "support.h"

using namespace mtc;

namespace {

constexpr float kSmallX = 401.5f, kSmallY = 171.5f;  // the small pedestrian's box centre (image px)

bool near_small(float cx, float cy, float tol) { return std::fabs(cx - kSmallX) < tol && std::fabs(cy - kSmallY) < tol; }

ImageU8 small_fixture() {
  ImageU8 img;
  REQUIRE(io::read_image(mtc_test::repo_path("fixtures/people_small/vtest_0010.jpg"), &img).ok());
  REQUIRE(img.width() == 640);
  REQUIRE(img.height() == 480);
  return img;
}

}  // namespace

TEST_SUITE("people") {

TEST_CASE("People::tile_grid: 640x480 at zoom 2 is 2 rows of 3 squares of side 320 covering the frame, overlapping by half") {
  float x0[capture::People::kMaxTiles], y0[capture::People::kMaxTiles], side = 0;
  REQUIRE(capture::People::tile_grid(640, 480, 2.f, x0, y0, &side) == 6);
  CHECK(side == 320.f);
  const float ex[6] = {0, 160, 320, 0, 160, 320}, ey[6] = {0, 0, 0, 160, 160, 160};
  for (int i = 0; i < 6; ++i) {
    CAPTURE(i);
    CHECK(x0[i] == ex[i]);
    CHECK(y0[i] == ey[i]);
  }
  // 360x288: squares of 180, 3 columns and 2 rows, the last ones flush with the frame's edges
  REQUIRE(capture::People::tile_grid(360, 288, 2.f, x0, y0, &side) == 6);
  CHECK(side == 180.f);
  CHECK(x0[2] + side == 360.f);
  CHECK(y0[5] + side == 288.f);
  // a zoom that is no zoom, or one that would need more squares than planned: none
  CHECK(capture::People::tile_grid(640, 480, 1.f, x0, y0, &side) == 0);
  CHECK(capture::People::tile_grid(640, 480, 40.f, x0, y0, &side) == 0);
  capture::People people;
  capture::PeopleOptions po;
  po.tile_every = 1;
  po.tile_zoom = 1.f;
  capture::CaptureOptions co;
  const std::string model = mtc_test::model_path("body.mtcmodel");
  REQUIRE(!model.empty());
  co.models_dir = model.substr(0, model.rfind('/'));
  CHECK(people.init(co, po, 640, 480, nullptr).message().find("tile_zoom") != std::string::npos);
}

TEST_CASE("MoveNet on vtest frame 10: the whole frame at 256 px misses the small pedestrian, the zoomed square (160, 0, 320) finds them") {
  const std::string model = mtc_test::model_path("movenet-multipose.mtcnet");
  REQUIRE_MESSAGE(!model.empty(), "models/movenet-multipose.mtcnet (make models)");
  const ImageU8 img = small_fixture();
  measure::MoveNet mn;
  REQUIRE(mn.init(model.substr(0, model.rfind('/')), nullptr).ok());
  measure::MoveNetPerson p[measure::kMoveNetPeople];
  int n = 0;
  REQUIRE(mn.detect(img, measure::kMinPeopleDetection, p, &n).ok());
  for (int i = 0; i < n; ++i) {
    CAPTURE(i);
    CHECK_FALSE(near_small(0.5f * (p[i].xmin + p[i].xmax), 0.5f * (p[i].ymin + p[i].ymax), 20.f));
  }
  REQUIRE(mn.detect_square(img, 160.f, 0.f, 320.f, measure::kMinPeopleDetection, p, &n).ok());
  int found = 0;
  for (int i = 0; i < n; ++i) found += near_small(0.5f * (p[i].xmin + p[i].xmax), 0.5f * (p[i].ymin + p[i].ymax), 15.f);
  CHECK(found == 1);
}

TEST_CASE("People tile_every: on vtest frame 10 held still, the small pedestrian is followed and fitted with the zoomed squares and not without; no allocation per frame; the same on 1 and 2 threads") {
  const capture::CaptureOptions co = mtc_test::body_only_options(true, 10);
  REQUIRE(!co.models_dir.empty());
  const ImageU8 img = small_fixture();
  constexpr int kFrames = 8;
  std::vector<capture::PersonFrame> res[2];
  for (const int every : {1, 0}) {
    for (int t = 1; t <= (every ? 2 : 1); ++t) {
      CAPTURE(every);
      CAPTURE(t);
      ThreadPool pool(t);
      capture::People people;
      capture::PeopleOptions po;
      po.tile_every = every;
      REQUIRE(people.init(co, po, img.width(), img.height(), &pool).ok());
      capture::PersonFrame pf[capture::kMaxPeopleSlots];
      int n = 0, small = 0;
      uint64_t allocs = 0;
      for (int f = 0; f < kFrames; ++f) {
        std::unique_ptr<mtc_test::AllocCounter> ac;
        if (f >= 1) ac.reset(new mtc_test::AllocCounter);
        REQUIRE(people.process(img, f, pf, &n).ok());
        if (ac) allocs += ac->count();
        for (int i = 0; i < n; ++i) {
          small += near_small(0.5f * (pf[i].box[0] + pf[i].box[2]), 0.5f * (pf[i].box[1] + pf[i].box[3]), 20.f);
          if (every) res[t - 1].push_back(pf[i]);
        }
      }
      CHECK_MESSAGE(allocs == 0, allocs << " heap allocations in frames 1.." << kFrames - 1);
      if (every) {
        CHECK(people.tile_runs() >= kFrames - 1);  // one square a frame, the whole grid on a calm detection
        CHECK(people.tile_detections() >= 1);
        CHECK(small >= 3);  // fitted in most frames once a square has shown them
      } else {
        CHECK(people.tile_runs() == 0);
        CHECK(small == 0);
      }
    }
  }
  REQUIRE(res[0].size() == res[1].size());
  for (size_t i = 0; i < res[0].size(); ++i) {
    const capture::FrameResult &a = res[0][i].r, &b = res[1][i].r;
    CHECK(res[0][i].person_id == res[1][i].person_id);
    CHECK(std::memcmp(a.theta, b.theta, sizeof a.theta) == 0);
    CHECK(std::memcmp(a.joints3d, b.joints3d, sizeof a.joints3d) == 0);
  }
}

TEST_CASE("People tile_keep_least_cut: a walker every square cuts is followed from the calm grid pass with the rule, never without") {
  const capture::CaptureOptions co = mtc_test::body_only_options(true, 10);
  REQUIRE(!co.models_dir.empty());
  ImageU8 img;
  REQUIRE(io::read_image(mtc_test::repo_path("fixtures/people_cut/cross15_0010.jpg"), &img).ok());
  REQUIRE(img.width() == 640);
  REQUIRE(img.height() == 480);
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;  // the far walker's silhouette box (body 1 of truth.txt)
  {
    FILE* f = std::fopen(mtc_test::repo_path("fixtures/people_cut/truth.txt").c_str(), "r");
    REQUIRE(f);
    int frame, body, a, b, c, d;
    double h, vis;
    while (std::fscanf(f, " truth frame_%d.png %d %d %d %d %d %lf %lf", &frame, &body, &a, &b, &c, &d, &h, &vis) == 8)
      if (body == 1) x0 = a, y0 = b, x1 = c, y1 = d;
    std::fclose(f);
  }
  REQUIRE(x1 > x0);
  const float cx = 0.5f * (x0 + x1), cy = 0.5f * (y0 + y1), tol = 0.25f * float(y1 - y0);
  constexpr int kFrames = 8, kCalmEvery = 4;  // a calm detection (the whole grid) at frame 4
  for (const bool keep : {true, false}) {
    CAPTURE(keep);
    ThreadPool pool(1);
    capture::People people;
    capture::PeopleOptions po;
    po.tile_keep_least_cut = keep;
    po.calm_redetect_every = kCalmEvery;
    REQUIRE(people.init(co, po, img.width(), img.height(), &pool).ok());
    capture::PersonFrame pf[capture::kMaxPeopleSlots];
    int n = 0, first = -1;
    for (int f = 0; f < kFrames; ++f) {
      REQUIRE(people.process(img, f, pf, &n).ok());
      for (int i = 0; i < n; ++i)
        if (std::fabs(0.5f * (pf[i].box[0] + pf[i].box[2]) - cx) < tol && std::fabs(0.5f * (pf[i].box[1] + pf[i].box[3]) - cy) < tol &&
            first < 0)
          first = f;
    }
    if (keep) {
      CHECK(first == kCalmEvery);  // found by the calm grid pass, fitted from that frame
      CHECK(people.tile_detections() >= 1);
    } else {
      CHECK(first == -1);
      CHECK(people.tile_detections() == 0);
    }
  }
}

}  // TEST_SUITE
