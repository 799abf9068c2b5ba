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

TEST_CASE("same_face: people side by side are two, two passes on one face are one") {
  PersonDetection a, b;
  a.xmin = 100, a.xmax = 140, a.ymin = 50, a.ymax = 90;
  b = a;
  b.xmin += 4, b.xmax += 6, b.ymin -= 2;  // the same face seen by another pass
  CHECK(same_face(a, b));
  b = a;
  b.xmin += 60, b.xmax += 60;  // the neighbour's face, 20 px to the side
  CHECK_FALSE(same_face(a, b));
  b = a;
  b.xmin += 10, b.xmax -= 10, b.ymin += 10, b.ymax -= 10;  // a smaller box inside: the same face
  CHECK(same_face(a, b));
}

TEST_CASE("MoveNet as the people detector: both men of basketball1.png, one on each side, ROIs on their bodies") {
  const std::string model = mtc_test::model_path("movenet-multipose.mtcnet");
  REQUIRE_MESSAGE(!model.empty(), "models/movenet-multipose.mtcnet (make models)");
  const ImageU8 img = load_rgb(mtc_test::asset_path("basketball1.png"));
  FrontendOptions opt;
  opt.models_dir = model.substr(0, model.rfind('/'));
  opt.people_detector = "movenet";
  Frontend fe;
  REQUIRE(fe.init(opt, nullptr).ok());
  PersonDetection det[8];
  int n = 0;
  REQUIRE(fe.detect_people(img, kMinPeopleDetection, det, 8, &n).ok());
  REQUIRE(n == 2);  // MoveNet's other 4 candidates score under 0.04 here
  const bool left_first = det[0].roi.cx < det[1].roi.cx;
  const PersonDetection &l = det[left_first ? 0 : 1], &r = det[left_first ? 1 : 0];
  CHECK(l.roi.cx > 30.f);   // the man at x 40-160 (facing the camera)
  CHECK(l.roi.cx < 170.f);
  CHECK(r.roi.cx > 430.f);  // the man at x 440-640 (turned away)
  CHECK(r.roi.w < 700.f);   // from the box, not from his unsure hips (968 px)
  CHECK_FALSE(same_face(l, r));
  FrontendOptions bad = opt;
  bad.people_detector = "yolo";
  Frontend fb;
  const Status st = fb.init(bad, nullptr);
  CHECK_FALSE(st.ok());
  CHECK(st.message().find("people detector 'yolo'") != std::string::npos);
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

// basketball1.png (IMG), the same with its right half grey (ALONE: only the man on the left), and
// the options of a video run (stage 3 per people_capture_options) without the hand and face nets.
struct TwoMen {
  ImageU8 img, alone;
  capture::CaptureOptions co;
};
TwoMen two_men() {
  const std::string model = mtc_test::model_path("body.mtcmodel");
  REQUIRE(!model.empty());
  TwoMen t;
  t.img = load_rgb(mtc_test::asset_path("basketball1.png"));
  t.alone = t.img;
  for (int y = 0; y < t.img.height(); ++y)
    for (int x = t.img.width() / 2; x < t.img.width(); ++x)
      for (int c = 0; c < 3; ++c) t.alone.row(y)[3 * x + c] = 128;
  t.co = people_capture_options(model.substr(0, model.rfind('/')), true);
  t.co.hands = t.co.face = false;
  return t;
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

#include <sys/stat.h>

#include <fstream>
#include <sstream>

#include "capture/people_outputs.h"
#include "core/thread_pool.h"
#include "mtc.h"

namespace {

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// IMG shifted right by DX px (edge columns repeated): a small camera pan, for a short video.
ImageU8 shifted(const ImageU8& img, int dx) {
  ImageU8 out;
  out.reset(img.width(), img.height(), 3);
  for (int y = 0; y < img.height(); ++y)
    for (int x = 0; x < img.width(); ++x) {
      const int sx = std::min(img.width() - 1, std::max(0, x - dx));
      for (int c = 0; c < 3; ++c) out.row(y)[3 * x + c] = img.row(y)[3 * sx + c];
    }
  return out;
}

}  // namespace

TEST_SUITE("people") {

TEST_CASE("PeopleOutputs: a person_id line per person and a people line per frame, joints.csv person_id, a BVH and GLB per person") {
  const std::string model = mtc_test::model_path("body.mtcmodel");
  REQUIRE(!model.empty());
  const ImageU8 img = load_rgb(mtc_test::asset_path("basketball1.png"));
  capture::People people;
  capture::PeopleOptions po;
  po.max_people = 4;
  REQUIRE(people.init(people_capture_options(model.substr(0, model.rfind('/')), false), po, img.width(), img.height(),
                      nullptr)
              .ok());
  char tmpl[] = "/tmp/mtc_people_XXXXXX";
  REQUIRE(mkdtemp(tmpl) != nullptr);
  const std::string dir = tmpl;
  capture::OutputOptions oo;
  oo.dir = dir;
  capture::PeopleOutputs out;
  REQUIRE(out.open(oo, &people.first()).ok());
  capture::PersonFrame pf[4];
  int n = 0;
  REQUIRE(people.process(img, 0, pf, &n).ok());
  REQUIRE(n == 2);
  REQUIRE(out.write(0, pf, n, img).ok());
  REQUIRE(out.close().ok());
  std::istringstream lines(slurp(dir + "/params.jsonl"));
  std::vector<std::string> l;
  for (std::string s; std::getline(lines, s);) l.push_back(s);
  REQUIRE(l.size() == 3);
  CHECK(l[0].find("{\"schema\":\"mtc.params/0.2\",\"frame\":0,\"person_id\":0,\"time\":null,\"person\":true,") == 0);
  CHECK(l[1].find("{\"schema\":\"mtc.params/0.2\",\"frame\":0,\"person_id\":1,\"time\":null,\"person\":true,") == 0);
  CHECK(l[2] == "{\"schema\":\"mtc.params/0.2\",\"frame\":0,\"time\":null,\"people\":[0,1]}");
  std::istringstream csv(slurp(dir + "/joints.csv"));
  std::string header;
  std::getline(csv, header);
  CHECK(header == "frame,time,person_id,joint,name,x,y,z,u,v");
  int rows[2] = {0, 0};
  for (std::string s; std::getline(csv, s);) {
    const int id = std::atoi(s.c_str() + s.find(',', s.find(',') + 1) + 1);
    REQUIRE((id == 0 || id == 1));
    ++rows[id];
  }
  CHECK(rows[0] == capture::kJoints);
  CHECK(rows[1] == capture::kJoints);
  for (int id = 0; id < 2; ++id) {
    const std::string bvh = slurp(dir + "/motion_" + std::to_string(id) + ".bvh");
    CHECK(bvh.find("Frames: 1\n") != std::string::npos);
    CHECK(slurp(dir + "/motion_" + std::to_string(id) + ".glb").compare(0, 4, "glTF") == 0);
  }
  CHECK_FALSE(mtc_test::file_exists(dir + "/motion.bvh"));
  mtc_test::run_sh("rm -rf '" + dir + "'");
}

TEST_CASE("People: the same results on 1 and 2 threads (a panning clip of two, stage 3 on; with and without masks)") {
  for (const bool mask : {false, true}) {
    CAPTURE(mask);
    const std::string model = mtc_test::model_path("body.mtcmodel");
    REQUIRE(!model.empty());
    const ImageU8 img = load_rgb(mtc_test::asset_path("basketball1.png"));
    const ImageU8 frames[3] = {img, shifted(img, -3), shifted(img, -6)};  // panning away from the right man's frame edge
    capture::CaptureOptions co = people_capture_options(model.substr(0, model.rfind('/')), true);
    co.track = true;
    co.face = false;  // keeps the test short; faces are per-person nets like the hands
    std::vector<capture::PersonFrame> res[2];
    for (int t = 0; t < 2; ++t) {
      ThreadPool pool(t + 1);
      capture::People people;
      capture::PeopleOptions po;
      po.max_people = 3;
      po.mask_others = mask;
      REQUIRE(people.init(co, po, img.width(), img.height(), &pool).ok());
      for (int f = 0; f < 3; ++f) {
        capture::PersonFrame pf[3];
        int n = 0;
        REQUIRE(people.process(frames[f], f, pf, &n).ok());
        CHECK(n == 2);
        for (int i = 0; i < n; ++i) res[t].push_back(pf[i]);
      }
    }
    REQUIRE(res[0].size() == res[1].size());
    int tracked = 0;
    for (size_t i = 0; i < res[0].size(); ++i) {
      const capture::FrameResult &a = res[0][i].r, &b = res[1][i].r;
      CHECK(res[0][i].person_id == res[1][i].person_id);
      CHECK(std::memcmp(a.theta, b.theta, sizeof a.theta) == 0);
      CHECK(std::memcmp(a.joints3d, b.joints3d, sizeof a.joints3d) == 0);
      CHECK(std::memcmp(a.t, b.t, sizeof a.t) == 0);
      tracked += a.tracked;
    }
    CHECK(tracked >= 2);  // stage 3 (its pool-parallel loops) ran for frames after the first
  }
}

TEST_CASE("People: two people leave (a second of empty frames) and return with their ids") {
  const std::string model = mtc_test::model_path("body.mtcmodel");
  REQUIRE(!model.empty());
  const ImageU8 img = load_rgb(mtc_test::asset_path("basketball1.png"));
  ImageU8 empty;
  empty.reset(img.width(), img.height(), 3);
  std::memset(empty.data(), 128, size_t(img.width()) * img.height() * 3);
  capture::CaptureOptions co = people_capture_options(model.substr(0, model.rfind('/')), true);
  co.hands = co.face = false;
  capture::People people;
  capture::PeopleOptions po;
  po.max_people = 4;
  REQUIRE(people.init(co, po, img.width(), img.height(), nullptr).ok());
  capture::PersonFrame pf[4];
  int f = 0, n = 0;
  for (; f < 2; ++f) {
    REQUIRE(people.process(img, f, pf, &n).ok());
    REQUIRE(n == 2);
  }
  const int ids[2] = {pf[0].person_id, pf[1].person_id};
  for (; f < 2 + 30; ++f) {  // one second at 30 fps: nobody
    REQUIRE(people.process(empty, f, pf, &n).ok());
    CHECK(n == 0);
  }
  REQUIRE(people.process(img, f, pf, &n).ok());
  REQUIRE(n == 2);
  CHECK(pf[0].person_id == ids[0]);
  CHECK(pf[1].person_id == ids[1]);
}

// One person followed alone is "calm": the detector runs every calm_redetect_every (60) frames,
// and sooner when the frame changes away from that person (PeopleOptions::calm_check_every).
TEST_CASE("People: a person entering while one is followed alone is found by the change check, not 60 frames later") {
  const TwoMen scene = two_men();
  const ImageU8 &img = scene.img, &alone = scene.alone;
  capture::CaptureOptions co = scene.co;
  co.track = false;
  for (const int check : {5, 0}) {
    capture::People people;
    capture::PeopleOptions po;
    po.max_people = 4;
    po.calm_check_every = check;
    REQUIRE(people.init(co, po, img.width(), img.height(), nullptr).ok());
    capture::PersonFrame pf[4];
    int n = 0;
    for (int f = 0; f < 15; ++f) {
      REQUIRE(people.process(alone, f, pf, &n).ok());
      REQUIRE_MESSAGE(n == 1, "frame " << f);
    }
    // the man on the right walks in at frame 15: the check of frame 15 runs the detector and he
    // is fitted there, under a new id; without the check nobody looks before frame 60
    REQUIRE(people.process(img, 15, pf, &n).ok());
    CHECK_MESSAGE(n == (check > 0 ? 2 : 1), "calm_check_every " << check);
    if (check > 0 && n == 2) CHECK(pf[1].person_id == pf[0].person_id + 1);
    for (int f = 16; f < 21 && check == 0; ++f) {
      REQUIRE(people.process(img, f, pf, &n).ok());
      CHECK_MESSAGE(n == 1, "frame " << f);
    }
  }
}

// PeopleOptions::young_change_check: in the first young_frames frames of the one person followed,
// the change check may fire hidden_redetect_every frames after the detection that found them
// rather than redetect_every; someone that detection did not find shows as soon as they move.
TEST_CASE("People: someone appearing in the first frames of a lone person's following is found by the change check at frame 5, not 10") {
  const TwoMen scene = two_men();
  const ImageU8 &img = scene.img, &alone = scene.alone;
  capture::CaptureOptions co = scene.co;
  co.track = false;
  for (const bool young_check : {true, false}) {
    CAPTURE(young_check);
    capture::People people;
    capture::PeopleOptions po;
    po.max_people = 4;
    po.young_change_check = young_check;
    REQUIRE(people.init(co, po, img.width(), img.height(), nullptr).ok());
    capture::PersonFrame pf[4];
    int n = 0;
    for (int f = 0; f < 5; ++f) {
      REQUIRE(people.process(alone, f, pf, &n).ok());
      REQUIRE_MESSAGE(n == 1, "frame " << f);
    }
    // the man on the right is in view from frame 5: the check of frame 5 finds him with the
    // rule; without it the first check that may fire is frame 10's
    int found = -1;
    for (int f = 5; f <= 10 && found < 0; ++f) {
      REQUIRE(people.process(img, f, pf, &n).ok());
      if (n == 2) found = f;
    }
    CHECK(found == (young_check ? 5 : 10));
  }
}

// PeopleOptions::young_frames: while a slot is young and someone else is followed, the detector
// runs every hidden_redetect_every (3) frames, so that a person who comes out from behind another
// in the first frames is found then, before that person's slot slides onto them.
TEST_CASE("People: a third person appearing in the first frames beside two young slots is found at frame 3, not at frame 10") {
  const std::string model = mtc_test::model_path("body.mtcmodel");
  REQUIRE(!model.empty());
  const ImageU8 img = load_rgb(mtc_test::asset_path("basketball1.png"));  // the two men, x 40-160 and 440-640
  ImageU8 three = img;  // and a copy of the left man (columns 20-180) in the middle, x 250-410
  for (int y = 0; y < img.height(); ++y)
    for (int x = 20; x < 180; ++x)
      for (int c = 0; c < 3; ++c) three.row(y)[3 * (x + 230) + c] = img.row(y)[3 * x + c];
  capture::CaptureOptions co = people_capture_options(model.substr(0, model.rfind('/')), true);
  co.hands = co.face = false;
  for (const int young : {12, 0}) {
    capture::People people;
    capture::PeopleOptions po;
    po.max_people = 4;
    po.young_frames = young;
    REQUIRE(people.init(co, po, img.width(), img.height(), nullptr).ok());
    capture::PersonFrame pf[4];
    int n = 0;
    for (int f = 0; f < 3; ++f) REQUIRE(people.process(img, f, pf, &n).ok());
    CHECK(people.identities().next_id() == 2);  // the two men, followed from frame 0
    // frame 3: with young slots the detector runs and the third man is fitted under a new id;
    // without, the next detection is the periodic one of frame 10
    REQUIRE(people.process(three, 3, pf, &n).ok());
    int middle = -1;
    for (int i = 0; i < n; ++i) {
      const float cx = 0.5f * (pf[i].box[0] + pf[i].box[2]);
      if (cx > 250 && cx < 410) middle = i;
    }
    CHECK_MESSAGE((middle >= 0) == (young > 0), "young_frames " << young);
    if (middle >= 0) CHECK(pf[middle].person_id == 2);
  }
}

// PeopleOptions::movenet_on_demand (`mtc capture`): MoveNet is loaded only once a scene may hold
// someone besides the one person followed; until then the BlazePose detector looks alone.
TEST_CASE("People, MoveNet on demand: one person alone never loads it; a second one entering, or in view from the start, does and both are followed as with MoveNet loaded at init") {
  const TwoMen scene = two_men();
  const ImageU8 &img = scene.img, &alone = scene.alone;
  capture::CaptureOptions co = scene.co;
  capture::PeopleOptions po;
  po.max_people = 4;
  po.movenet_on_demand = true;
  capture::PersonFrame pf[4];
  int n = 0;
  {
    capture::People people;
    REQUIRE(people.init(co, po, img.width(), img.height(), nullptr).ok());
    CHECK_FALSE(people.movenet_loaded());
    // one person for 62 frames: the first detection, the change checks and the calm detection of
    // frame 60 all run the BlazePose detector alone, which sees nobody else
    for (int f = 0; f < 62; ++f) {
      REQUIRE(people.process(alone, f, pf, &n).ok());
      REQUIRE_MESSAGE(n == 1, "frame " << f);
    }
    CHECK_FALSE(people.movenet_loaded());
    CHECK(people.movenet_loaded_at() == -1);
    // the man on the right walks in: the change check of frame 70 (10 frames after the calm
    // detection of frame 60) loads MoveNet, which finds him
    for (int f = 62; f < 71; ++f) {
      REQUIRE(people.process(img, f, pf, &n).ok());
      CHECK_MESSAGE(n == (f < 70 ? 1 : 2), "frame " << f);
    }
    CHECK(people.movenet_loaded());
    CHECK(people.movenet_loaded_at() == 70);
  }
  // both in view from the first frame: the gate sees the second man (seen from behind, a score
  // the BlazePose detector gives under 0.5) and loads MoveNet there; the people, their boxes and
  // joints are those of a run with MoveNet loaded at init, frame by frame
  capture::People lazy, eager;
  REQUIRE(lazy.init(co, po, img.width(), img.height(), nullptr).ok());
  capture::PeopleOptions po_eager = po;
  po_eager.movenet_on_demand = false;
  REQUIRE(eager.init(co, po_eager, img.width(), img.height(), nullptr).ok());
  CHECK(eager.movenet_loaded());
  for (int f = 0; f < 3; ++f) {
    capture::PersonFrame pe[4];
    int ne = 0;
    REQUIRE(lazy.process(img, f, pf, &n).ok());
    REQUIRE(eager.process(img, f, pe, &ne).ok());
    if (f == 0) REQUIRE(n == 2);
    REQUIRE_MESSAGE(ne == n, "frame " << f);
    for (int i = 0; i < n; ++i) {
      CHECK(pf[i].person_id == pe[i].person_id);
      CHECK(std::memcmp(pf[i].box, pe[i].box, sizeof pf[i].box) == 0);
      CHECK(std::memcmp(pf[i].r.joints2d, pe[i].r.joints2d, sizeof pf[i].r.joints2d) == 0);
    }
  }
  CHECK(lazy.movenet_loaded_at() == 0);
}

TEST_CASE("C API: mtc_process_people fills caller-owned arrays; capacity caps; the one-person call is refused") {
  const std::string model = mtc_test::model_path("body.mtcmodel");
  REQUIRE(!model.empty());
  const std::string dir = model.substr(0, model.rfind('/'));
  const ImageU8 img = load_rgb(mtc_test::asset_path("basketball1.png"));
  mtc_config cfg;
  mtc_config_init(&cfg);
  cfg.width = img.width();
  cfg.height = img.height();
  cfg.models_dir = dir.c_str();
  cfg.video = 0;
  char err[256];
  CHECK(mtc_create_people(&cfg, 0, err, sizeof err) == nullptr);
  CHECK(std::string(err).find("max_people 0") != std::string::npos);
  mtc_context* ctx = mtc_create_people(&cfg, 4, err, sizeof err);
  REQUIRE_MESSAGE(ctx != nullptr, err);
  mtc_person people[MTC_MAX_PEOPLE];
  int n = -1;
  REQUIRE(mtc_process_people(ctx, img.data(), size_t(img.width()) * 3, 0, people, MTC_MAX_PEOPLE, &n) == 0);
  REQUIRE(n == 2);
  CHECK(people[0].person_id == 0);
  CHECK(people[1].person_id == 1);
  CHECK(people[0].result.person == 1);
  CHECK(std::fabs(people[0].result.joints2d[0][0] - people[1].result.joints2d[0][0]) > 250.f);
  REQUIRE(mtc_process_people(ctx, img.data(), size_t(img.width()) * 3, 1, people, 1, &n) == 0);
  CHECK(n == 1);
  mtc_result one;
  CHECK(mtc_process(ctx, img.data(), size_t(img.width()) * 3, 2, &one) == -1);
  CHECK(std::string(mtc_last_error(ctx)).find("mtc_process_people") != std::string::npos);
  mtc_destroy(ctx);
}

}  // TEST_SUITE

#include <unistd.h>

TEST_SUITE("people") {

TEST_CASE("mtc capture --max-people: 2 and the default (8) write person_id files in the world frame; 1 writes the one-person files; --vmc and --max-memory work beside 2, bad values exit 2 naming the option") {
  const std::string model = mtc_test::model_path("body.mtcmodel");
  REQUIRE(!model.empty());
  const std::string mtc = mtc_test::mtc_bin();
  REQUIRE_MESSAGE(mtc_test::file_exists(mtc), mtc << " is missing: `make test` builds it");
  const std::string img = mtc_test::asset_path("basketball1.png");
  char tmpl[] = "/tmp/mtc_people_cli_XXXXXX";
  REQUIRE(mkdtemp(tmpl) != nullptr);
  const std::string dir = tmpl, models = model.substr(0, model.rfind('/'));
  int rc = -1;
  std::string out = mtc_test::run_sh(mtc + " capture '" + img + "' -o '" + dir + "/o' --max-people 2 --quiet --models '" +
                                         models + "' 2>&1",
                                     &rc);
  CHECK_MESSAGE(rc == 0, out);
  CHECK(out.find("2 person-frames fitted") != std::string::npos);
  CHECK(mtc_test::file_exists(dir + "/o/motion_0.bvh"));
  CHECK(mtc_test::file_exists(dir + "/o/motion_1.glb"));
  CHECK(slurp(dir + "/o/joints.csv").compare(0, 24, "frame,time,person_id,joi") == 0);
  // the one-person motion options: world frame (world.json), Mixamo names, metres by default ...
  CHECK(mtc_test::file_exists(dir + "/o/world.json"));
  {  // each person line carries the frame's one causal world transform and that person's contacts
    std::istringstream lines(slurp(dir + "/o/params.jsonl"));
    std::vector<std::string> world;
    for (std::string s; std::getline(lines, s);) {
      if (s.find("\"person_id\":") == std::string::npos) continue;
      const size_t w = s.find(",\"world\":{\"R\":["), e = s.find("]}", w);
      REQUIRE_MESSAGE(w != std::string::npos, s);
      world.push_back(s.substr(w, e - w));
      CHECK_MESSAGE(s.find("\"contact\":{\"left_heel\":") != std::string::npos, s);
    }
    REQUIRE(world.size() == 2);
    CHECK(world[0] == world[1]);
  }
  CHECK(slurp(dir + "/o/motion_0.bvh").find("ROOT Hips") != std::string::npos);
  // ... and the camera frame, the model's names and centimetres on request
  out = mtc_test::run_sh(mtc + " capture '" + img + "' -o '" + dir + "/c' --max-people 2 --frame camera --quiet --models '" +
                             models + "' 2>&1",
                         &rc);
  CHECK_MESSAGE(rc == 0, out);
  CHECK_FALSE(mtc_test::file_exists(dir + "/c/world.json"));
  CHECK(slurp(dir + "/c/params.jsonl").find("\"world\"") == std::string::npos);
  CHECK(slurp(dir + "/c/params.jsonl").find("\"contact\"") == std::string::npos);
  CHECK(slurp(dir + "/c/joints.csv").compare(0, 42, "frame,time,person_id,joint,name,x,y,z,u,v\n") == 0);
  CHECK(slurp(dir + "/o/joints.csv").compare(0, 50, "frame,time,person_id,joint,name,x,y,z,u,v,contact\n") == 0);
  CHECK(slurp(dir + "/c/motion_1.bvh").find("ROOT pelvis") != std::string::npos);
  out = mtc_test::run_sh(mtc + " capture '" + img + "' -o '" + dir + "/u' --max-people 2 --skeleton unity --rest apose " +
                             "--bvh-units cm --expressions mtc --no-plant --quiet --models '" + models + "' 2>&1",
                         &rc);
  CHECK_MESSAGE(rc == 0, out);
  CHECK(slurp(dir + "/u/motion_0.bvh").find("ROOT Hips") != std::string::npos);
  // the default is up to 8 people: both men of the photo, each with their files (a photo loads MoveNet)
  out = mtc_test::run_sh(mtc + " capture '" + img + "' -o '" + dir + "/e' --quiet --models '" + models + "' 2>&1", &rc);
  CHECK_MESSAGE(rc == 0, out);
  CHECK_MESSAGE(out.find("2 person-frames fitted") != std::string::npos, out);
  CHECK_MESSAGE(out.find("up to 8 people") != std::string::npos, out);
  CHECK_MESSAGE(out.find("MoveNet loaded at frame 0") != std::string::npos, out);
  CHECK(mtc_test::file_exists(dir + "/e/motion_1.bvh"));
  CHECK_FALSE(mtc_test::file_exists(dir + "/e/motion.bvh"));
  CHECK(slurp(dir + "/e/joints.csv").compare(0, 24, "frame,time,person_id,joi") == 0);
  // ... and with models that hold no MoveNet (as a NETS=lite build links none), the BlazePose
  // detector searches alone, and says so
  out = mtc_test::run_sh("mkdir '" + dir + "/nomn' && M=$(cd '" + models + "' && pwd) && for f in \"$M\"/*; do case $f in *movenet*) ;; *) ln -s \"$f\" '" +
                             dir + "/nomn/';; esac; done && " + mtc + " capture '" + img + "' -o '" + dir + "/n' --quiet --models '" +
                             dir + "/nomn' 2>&1",
                         &rc);
  CHECK_MESSAGE(rc == 0, out);
  CHECK_MESSAGE(out.find("no movenet-multipose.mtcnet in the models") != std::string::npos, out);
  CHECK_MESSAGE(out.find("person-frames fitted") != std::string::npos, out);
  // --max-people 1: the one-person files, no person ids
  for (const char* opt : {"--max-people 1", "--max-people 1 --max-memory 4000"}) {
    out = mtc_test::run_sh(mtc + " capture '" + img + "' -o '" + dir + "/d' " + opt + " --quiet --models '" + models +
                               "' 2>&1",
                           &rc);
    CHECK_MESSAGE(rc == 0, opt << ": " << out);
    CHECK_MESSAGE(mtc_test::file_exists(dir + "/d/motion.bvh"), opt);
    CHECK_MESSAGE(mtc_test::file_exists(dir + "/d/world.json"), opt);
    CHECK_FALSE_MESSAGE(mtc_test::file_exists(dir + "/d/motion_0.bvh"), opt);
    CHECK_MESSAGE(slurp(dir + "/d/joints.csv").find("person_id") == std::string::npos, opt);
    mtc_test::run_sh("rm -rf '" + dir + "/d'", &rc);
  }
  // ... and with --max-people 2 the several-people files (tests/test_people_opts.cpp)
  for (const char* opt : {"--vmc 127.0.0.1:9", "--vmc-unbundled", "--max-memory 900"}) {
    out = mtc_test::run_sh(mtc + " capture '" + img + "' -o '" + dir + "/r' --max-people 2 --quiet " + opt +
                               " --models '" + models + "' 2>&1",
                           &rc);
    CHECK_MESSAGE(rc == 0, opt << ": " << out);
    CHECK_MESSAGE(mtc_test::file_exists(dir + "/r/motion_1.glb"), opt << ": " << out);
    mtc_test::run_sh("rm -rf '" + dir + "/r'", &rc);
  }
  for (const char* bad : {"0", "9", "2.5", "x"}) {
    out = mtc_test::run_sh(mtc + " capture '" + img + "' -o '" + dir + "/b' --max-people " + bad + " 2>&1", &rc);
    CHECK(rc == 2);
    CHECK_MESSAGE(out.find("--max-people") != std::string::npos, out);
  }
  mtc_test::run_sh("rm -rf '" + dir + "'");
}


TEST_CASE("mtc capture --max-people 3: pipelined on 2 threads (share, split) writes the bytes of 1 thread") {
  const std::string model = mtc_test::model_path("body.mtcmodel");
  REQUIRE(!model.empty());
  const std::string mtc = mtc_test::mtc_bin();
  REQUIRE_MESSAGE(mtc_test::file_exists(mtc), mtc << " is missing: `make test` builds it");
  char tmpl[] = "/tmp/mtc_people_pipe_XXXXXX";
  REQUIRE(mkdtemp(tmpl) != nullptr);
  const std::string dir = tmpl, models = model.substr(0, model.rfind('/'));
  // a clip of two people panning: frames 0-3 of basketball1.png shifted by 3 px per frame (stage 3 on)
  mtc_test::run_sh("mkdir -p '" + dir + "/in'");
  const ImageU8 img = load_rgb(mtc_test::asset_path("basketball1.png"));
  for (int f = 0; f < 4; ++f) {
    char name[64];
    std::snprintf(name, sizeof name, "/in/f%d.png", f);
    REQUIRE(io::write_png(dir + name, shifted(img, 3 * f)).ok());
  }
  const char* runs[3] = {"--threads 1", "--threads 2", "--threads 2 --pipeline split"};
  for (int r = 0; r < 3; ++r) {
    int rc = -1;
    const std::string out = mtc_test::run_sh(mtc + " capture '" + dir + "/in' -o '" + dir + "/o" + std::to_string(r) +
                                                 "' --max-people 3 --no-face --quiet " + runs[r] + " --models '" +
                                                 models + "' 2>&1",
                                             &rc);
    REQUIRE_MESSAGE(rc == 0, out);
    CHECK_MESSAGE(out.find(r == 0 ? "one frame at a time" : "pipelined") != std::string::npos, out);
    CHECK_MESSAGE(out.find("2 people (ids)") != std::string::npos, out);  // both found (and compared below)
  }
  for (const char* f : {"params.jsonl", "joints.csv", "motion_0.bvh", "motion_1.bvh", "motion_0.glb", "motion_1.glb"}) {
    const std::string a = slurp(dir + "/o0/" + f);
    CHECK_MESSAGE(!a.empty(), f);
    for (int r = 1; r < 3; ++r) CHECK_MESSAGE(a == slurp(dir + "/o" + std::to_string(r) + "/" + f), f << " of " << runs[r]);
  }
  mtc_test::run_sh("rm -rf '" + dir + "'");
}

}  // TEST_SUITE

TEST_SUITE("people") {

// The several-people path on one-person footage finds the person whenever the one-person path
// does: franck.mp4 at its own 360x288 is a head-and-shoulders close-up cut by the frame's bottom
// edge, which MoveNet scores under its threshold (the BlazePose detector's best detection is added)
// and whose visible landmarks (the face) span under min_person_px (the person's height is that of
// all 33 landmarks; a close-up with the face and a shoulder in view is fitted at the edge).
TEST_CASE("mtc capture --max-people 8 on a one-person close-up (franck.mp4 360x288): every frame --max-people 1 fits") {
  const std::string model = mtc_test::model_path("body.mtcmodel");
  REQUIRE(!model.empty());
  const std::string mp4 = mtc_test::asset_path("franck.mp4");
  REQUIRE(!mp4.empty());
  const std::string mtc = mtc_test::mtc_bin();
  REQUIRE_MESSAGE(mtc_test::file_exists(mtc), mtc << " is missing: `make test` builds it");
  char tmpl[] = "/tmp/mtc_people_one_XXXXXX";
  REQUIRE(mkdtemp(tmpl) != nullptr);
  const std::string dir = tmpl, models = model.substr(0, model.rfind('/')), y4m = dir + "/f.y4m";
  int rc = -1;
  std::string out = mtc_test::run_sh("ffmpeg -loglevel error -nostdin -y -i '" + mp4 +
                                         "' -frames:v 12 -f yuv4mpegpipe -pix_fmt yuv420p '" + y4m + "' 2>&1",
                                     &rc);
  REQUIRE_MESSAGE(rc == 0, "ffmpeg failed (tools/deps.sh installs it): " << out);
  auto count = [](const std::string& text, const std::string& what) {
    int n = 0;
    for (size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
    return n;
  };
  for (const char* mode : {"", " --upper-body"}) {
    const std::string common = " --quiet --no-track --no-hands --models '" + models + "'" + mode + " 2>&1";
    out = mtc_test::run_sh(mtc + " capture '" + y4m + "' -o '" + dir + "/one' --max-people 1" + common, &rc);
    REQUIRE_MESSAGE(rc == 0, out);
    const std::string one = slurp(dir + "/one/params.jsonl");
    out = mtc_test::run_sh(mtc + " capture '" + y4m + "' -o '" + dir + "/eight' --max-people 8" + common, &rc);
    REQUIRE_MESSAGE(rc == 0, out);
    // one person all along: MoveNet is never loaded (the BlazePose detector alone looks for others)
    CHECK_MESSAGE(out.find("MoveNet not loaded") != std::string::npos, out);
    const std::string eight = slurp(dir + "/eight/params.jsonl");
    CHECK_MESSAGE(count(one, "\"person\":true") == 12, mode);
    // one person in every frame: person 0 on each of the 12 frames, nobody else
    CHECK_MESSAGE(count(eight, "\"person_id\":0,") == 12, mode);
    CHECK_MESSAGE(count(eight, "\"people\":[0]") == 12, mode);
    // the same person from the same detection: person 0's motion files are the one-person
    // path's, byte for byte, in the same world frame
    CHECK_MESSAGE(slurp(dir + "/eight/motion_0.bvh") == slurp(dir + "/one/motion.bvh"), mode);
    CHECK_MESSAGE(slurp(dir + "/eight/motion_0.glb") == slurp(dir + "/one/motion.glb"), mode);
    CHECK_MESSAGE(slurp(dir + "/eight/world.json") == slurp(dir + "/one/world.json"), mode);
    // ... and person 0's params.jsonl lines are the one-person lines with "person_id" added:
    // the same causal world transform and foot contacts on every frame
    std::istringstream one_lines(one), eight_lines(eight);
    std::vector<std::string> person0;
    for (std::string s; std::getline(eight_lines, s);) {
      const size_t at = s.find("\"person_id\":0,");
      if (at == std::string::npos) continue;
      CHECK_MESSAGE(s.find("\"world\":{\"R\":[") != std::string::npos, s);
      CHECK_MESSAGE(s.find("\"contact\":{\"left_heel\":") != std::string::npos, s);
      person0.push_back(s.erase(at, std::strlen("\"person_id\":0,")));
    }
    int k = 0;
    for (std::string s; std::getline(one_lines, s); ++k) {
      REQUIRE(k < int(person0.size()));
      CHECK_MESSAGE(person0[size_t(k)] == s, mode << " frame " << k);
    }
    CHECK(k == int(person0.size()));
    // joints.csv: the one-person rows (with their contact column) with the person_id column added
    std::istringstream one_csv(slurp(dir + "/one/joints.csv")), eight_csv(slurp(dir + "/eight/joints.csv"));
    std::string a, b;
    std::getline(one_csv, a);
    std::getline(eight_csv, b);
    CHECK(a == "frame,time,joint,name,x,y,z,u,v,contact");
    CHECK(b == "frame,time,person_id,joint,name,x,y,z,u,v,contact");
    int rows = 0;
    while (std::getline(one_csv, a)) {
      REQUIRE(std::getline(eight_csv, b));
      const size_t c2 = b.find(',', b.find(',') + 1);
      REQUIRE(b.compare(c2, 3, ",0,") == 0);
      CHECK_MESSAGE(b.erase(c2, 2) == a, mode << " row " << rows);
      ++rows;
    }
    CHECK(rows == 12 * capture::kJoints);
    CHECK_FALSE(std::getline(eight_csv, b));
  }
  mtc_test::run_sh("rm -rf '" + dir + "'");
}

}  // TEST_SUITE
