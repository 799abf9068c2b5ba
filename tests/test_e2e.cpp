// tests/test_e2e.cpp — the end-to-end case on Blender-rendered frames: fixtures/e2e/ holds 3
// frames (320x240) of the benchmark's fixture clip and their ground truth (made by
// tools/e2e/make_fixture.sh from `e2e gen --fixture` and tools/e2e/render.py). The whole capture
// (stages 1-3) runs on them and is scored with the benchmark's metrics (tools/e2e/metrics.h).
// The bounds are loose (about twice what the pipeline measured when the fixture was made; the
// measured values are in the comments) so they catch a broken pipeline, not a small change.
#include <cmath>
#include <string>

#include <doctest/doctest.h>
#include "support.h"

#include "../tools/e2e/gt.h"
#include "../tools/e2e/metrics.h"
#include "capture/capture.h"
#include "io/image_codec.h"
#include "model/body_model.h"

using namespace mtc;
using namespace mtc::e2e;


TEST_SUITE("e2e") {
TEST_CASE("e2e fixture: ground truth file agrees with the body model") {
  GtClip gt;
  const Status st = read_gt(mtc_test::repo_path("fixtures/e2e/gt.txt"), &gt);
  REQUIRE_MESSAGE(st.ok(), st.message());
  REQUIRE(gt.frames.size() == 3);
  model::BodyModel m;
  const std::string mp = mtc_test::model_path("body.mtcmodel");
  REQUIRE(model::BodyModel::load_file(mp, &m).ok());
  model::Evaluator ev;
  REQUIRE(ev.init(&m).ok());
  const PinholeCamera cam = PinholeCamera::default_for(gt.width, gt.height, gt.focal_px);
  double J[model::kNumJoints * 3];
  for (const GtFrame& g : gt.frames) {
    ev.joints(g.psi, J, nullptr);
    double worst = 0, worst_px = 0;
    for (int j = 0; j < model::kNumJoints; ++j) {
      double uv[2];
      cam.project(&J[3 * j], uv);
      for (int k = 0; k < 3; ++k) worst = std::max(worst, std::fabs(J[3 * j + k] - g.joints[j][k]));
      worst_px = std::max(worst_px, std::hypot(uv[0] - g.uv[j][0], uv[1] - g.uv[j][1]));
    }
    CHECK(worst < 2e-6);     // joints written with 1 µm resolution
    CHECK(worst_px < 2e-3);  // projections with 1/1000 px
    CHECK(g.distance_m > 2.0);
    CHECK(g.distance_m < 3.5);
  }
}

TEST_CASE("e2e fixture: capture on rendered frames scores within loose bounds") {
  GtClip gt;
  REQUIRE(read_gt(mtc_test::repo_path("fixtures/e2e/gt.txt"), &gt).ok());
  const std::string mp = mtc_test::model_path("body.mtcmodel");
  capture::CaptureOptions co;
  co.models_dir = mp.substr(0, mp.rfind('/'));
  co.focal_px = gt.focal_px;
  co.fps = gt.fps;
  capture::Capture cap;
  REQUIRE(cap.init(co, gt.width, gt.height, nullptr).ok());
  capture::FrameResult* r = new capture::FrameResult;
  double da = 0, pa = 0, e2d = 0;
  int found = 0;
  for (const GtFrame& g : gt.frames) {
    ImageU8 img;
    const Status st = io::read_image(mtc_test::repo_path("fixtures/e2e/" + g.image), &img);
    REQUIRE_MESSAGE(st.ok(), st.message());
    REQUIRE(cap.process(img, g.index, r).ok());
    if (!r->person) continue;
    ++found;
    Pred p;
    p.found = true, p.camera_frame = true, p.has_uv = true;
    Truth t;
    for (int j = 0; j < kCommon; ++j) {
      const int o = kCommonJoints[j][0];
      for (int k = 0; k < 3; ++k) p.body[j][k] = r->joints3d[o][k], t.body[j][k] = g.joints[o][k];
      p.uv[j][0] = r->joints2d[o][0], p.uv[j][1] = r->joints2d[o][1];
      t.uv[j][0] = g.uv[o][0], t.uv[j][1] = g.uv[o][1], t.vis[j] = g.vis[o];
    }
    t.box_h = g.box[3] - g.box[1];
    const FrameScores s = score_frame(p, t);
    MESSAGE("frame " << g.index << ": MPJPE-DA " << s.mpjpe_da << " mm, PA-MPJPE " << s.pa << " mm, 2D " << s.e2d << " px");
    da += s.mpjpe_da, pa += s.pa, e2d += s.e2d;
  }
  delete r;
  REQUIRE(found == 3);
  // measured when the fixture was made: MPJPE-DA 210 mm, PA-MPJPE 126 mm, 2D 4.9 px (mean of 3)
  CHECK(da / found < 350);
  CHECK(pa / found < 200);
  CHECK(e2d / found < 10);
}
}
