// tests/test_capi.cpp — include/mtc.h without a capture: the version query, the part indices
// against what the library fills, the joint tables, mtc_create's refusals, and MTC_API keeping
// a function exported from a shared object built with hidden visibility, and the several-people
// context's on-demand MoveNet (mtc_create_people in video). (The end-to-end run of the C API is
// the capture example in tests/test_capture.cpp.)
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include <doctest/doctest.h>

#include "capture/capture.h"
#include "capture/people.h"
#include "io/image_codec.h"
#include "io/params_jsonl.h"
#include "model/body_model.h"
#include "mtc.h"
#include "support.h"

namespace {
using mtc_test::TmpDir;

using namespace mtc;

TEST_SUITE("capi") {

TEST_CASE("mtc_version is the header's MTC_VERSION, made of its three number macros") {
  REQUIRE(mtc_version() != nullptr);
  CHECK(std::string(mtc_version()) == MTC_VERSION);
  char want[32];
  std::snprintf(want, sizeof want, "%d.%d.%d", MTC_VERSION_MAJOR, MTC_VERSION_MINOR, MTC_VERSION_PATCH);
  CHECK(std::string(mtc_version()) == want);
}

TEST_CASE("mtc_part indexes mtc_result.confidence / seen in the library's own part order") {
  CHECK(MTC_NUM_PARTS == capture::kParts);
  CHECK(int(sizeof(mtc_result{}.confidence) / sizeof(float)) == MTC_NUM_PARTS);
  CHECK(int(sizeof(mtc_result{}.seen) / sizeof(int)) == MTC_NUM_PARTS);
  // params.jsonl names the same indices: the C enum and the written part names agree.
  CHECK(std::string(io::part_name(MTC_PART_BODY)) == "body");
  CHECK(std::string(io::part_name(MTC_PART_LEFT_HAND)) == "left_hand");
  CHECK(std::string(io::part_name(MTC_PART_RIGHT_HAND)) == "right_hand");
  CHECK(std::string(io::part_name(MTC_PART_FACE)) == "face");
  CHECK(std::string(io::part_name(MTC_PART_FEET)) == "feet");
  CHECK(MTC_MAX_SHAPE == model::kMaxShape);
  CHECK(MTC_MAX_EXPR == model::kMaxExpr);
}

TEST_CASE("mtc_joint_name / mtc_joint_parent follow the body model's skeleton; out of range is safe") {
  for (int j = 0; j < MTC_JOINTS; ++j) {
    CHECK(std::string(mtc_joint_name(j)) == model::kJointNames[j]);
    CHECK(mtc_joint_parent(j) == model::kJointParents[j]);
  }
  CHECK(std::string(mtc_joint_name(-1)).empty());
  CHECK(std::string(mtc_joint_name(MTC_JOINTS)).empty());
  CHECK(mtc_joint_parent(MTC_JOINTS) == -1);
}

TEST_CASE("mtc_create refuses a NULL config, a stale api_version and a bad thread count by name") {
  char err[256] = "";
  CHECK(mtc_create(nullptr, err, sizeof err) == nullptr);
  CHECK(std::string(err).find("config is NULL") != std::string::npos);
  mtc_config cfg;
  mtc_config_init(&cfg);
  CHECK(cfg.api_version == MTC_API_VERSION);
  cfg.width = 64;
  cfg.height = 48;
  cfg.api_version = MTC_API_VERSION - 1;
  CHECK(mtc_create(&cfg, err, sizeof err) == nullptr);
  CHECK(std::string(err).find("api_version") != std::string::npos);
  mtc_config_init(&cfg);
  cfg.width = 64;
  cfg.height = 48;
  cfg.threads = 0;
  CHECK(mtc_create(&cfg, err, sizeof err) == nullptr);
  CHECK(std::string(err).find("threads 0") != std::string::npos);
  CHECK(mtc_create(&cfg, nullptr, 0) == nullptr);  // no message buffer: still refused, no write
  CHECK(std::string(mtc_last_error(nullptr)).find("NULL") != std::string::npos);
}

TEST_CASE("MTC_API keeps a function exported from a shared object built with -fvisibility=hidden") {
  TmpDir d;
  {
    FILE* f = std::fopen((d / "lib.c").c_str(), "w");
    REQUIRE(f);
    std::fputs("#include \"mtc.h\"\nMTC_API int mtc_test_exported(void) { return 1; }\n"
               "int mtc_test_hidden(void) { return 2; }\n", f);
    std::fclose(f);
  }
  int rc = 0;
  const std::string inc = mtc_test::repo_path("include");
  const std::string out = mtc_test::run_sh("cc -std=c99 -shared -fPIC -fvisibility=hidden -I'" + inc + "' '" + d / "lib.c" +
                                               "' -o '" + d / "lib.so" + "' 2>&1 && nm -D --defined-only '" + d / "lib.so" + "'",
                                           &rc);
  REQUIRE_MESSAGE(rc == 0, out);
  CHECK_MESSAGE(out.find("mtc_test_exported") != std::string::npos, out);
  CHECK_MESSAGE(out.find("mtc_test_hidden") == std::string::npos, out);
}

// mtc_create_people in video loads MoveNet MultiPose on demand (capture::PeopleOptions::
// movenet_on_demand), as `mtc capture` does. Loading it is the one allocation mtc_process_people
// can make, so the allocation count shows whether it was loaded: never while one person is in
// view, on the first frame with two and on no frame after it (the periodic detection of frame 10
// included), and the people then are those of capture::People with MoveNet loaded at init,
// frame by frame.
TEST_CASE("mtc_create_people (video): one person never loads MoveNet (no allocation); two load it once on frame 0 and allocate nothing after, with the results of MoveNet at start-up") {
  const std::string model = mtc_test::model_path("body.mtcmodel");
  REQUIRE(!model.empty());
  const std::string dir = model.substr(0, model.rfind('/'));
  ImageU8 img;
  REQUIRE(io::read_image(mtc_test::asset_path("basketball1.png"), &img).ok());
  REQUIRE(img.channels() == 3);
  ImageU8 alone = img;  // the right half grey: only the man on the left
  for (int y = 0; y < img.height(); ++y)
    for (int x = img.width() / 2; x < img.width(); ++x)
      for (int c = 0; c < 3; ++c) alone.row(y)[3 * x + c] = 128;
  mtc_config cfg;
  mtc_config_init(&cfg);
  cfg.width = img.width();
  cfg.height = img.height();
  cfg.models_dir = dir.c_str();
  cfg.hands = cfg.face = 0;
  cfg.track = 0;
  const size_t stride = size_t(img.width()) * 3;
  char err[256];
  mtc_person people[MTC_MAX_PEOPLE];
  int n = -1;
  {
    mtc_context* ctx = mtc_create_people(&cfg, 4, err, sizeof err);
    REQUIRE_MESSAGE(ctx != nullptr, err);
    // frame 0's detection, the change checks of frames 5 and 10: the BlazePose detector alone
    for (int f = 0; f < 12; ++f) {
      int rc = 0;
      uint64_t allocs = 0;
      {
        mtc_test::AllocCounter count;  // the call alone (doctest's macros allocate)
        rc = mtc_process_people(ctx, alone.data(), stride, f, people, MTC_MAX_PEOPLE, &n);
        allocs = count.count();
      }
      REQUIRE_MESSAGE(rc == 0, mtc_last_error(ctx));
      REQUIRE_MESSAGE(n == 1, "frame " << f);
      CHECK_MESSAGE(allocs == 0, "frame " << f);
    }
    mtc_destroy(ctx);
  }
  // both men in view: the gate loads MoveNet on frame 0 (allocations there, none after)
  mtc_context* ctx = mtc_create_people(&cfg, 4, err, sizeof err);
  REQUIRE_MESSAGE(ctx != nullptr, err);
  capture::CaptureOptions co;  // what mtc_create_people makes of CFG
  co.models_dir = dir;
  co.hands = co.face = false;
  co.track = false;
  capture::PeopleOptions po;
  po.max_people = 4;
  po.movenet_on_demand = false;
  capture::People eager;
  REQUIRE(eager.init(co, po, img.width(), img.height(), nullptr).ok());
  REQUIRE(eager.movenet_loaded());
  capture::PersonFrame pe[4];
  for (int f = 0; f < 12; ++f) {  // frame 10: the periodic detection, MoveNet's again
    int rc = 0;
    uint64_t allocs = 0;
    {
      mtc_test::AllocCounter count;
      rc = mtc_process_people(ctx, img.data(), stride, f, people, MTC_MAX_PEOPLE, &n);
      allocs = count.count();
    }
    REQUIRE_MESSAGE(rc == 0, mtc_last_error(ctx));
    if (f == 0) CHECK(allocs > 0);
    else CHECK_MESSAGE(allocs == 0, "frame " << f);
    int ne = 0;
    REQUIRE(eager.process(img, f, pe, &ne).ok());
    if (f == 0) REQUIRE(n == 2);
    REQUIRE_MESSAGE(ne == n, "frame " << f);
    for (int i = 0; i < n; ++i) {
      CHECK(people[i].person_id == pe[i].person_id);
      CHECK(std::memcmp(people[i].box, pe[i].box, sizeof pe[i].box) == 0);
      bool same = true;
      for (int j = 0; j < MTC_JOINTS; ++j)
        for (int a = 0; a < 3; ++a)
          same = same && people[i].result.theta[j][a] == float(pe[i].r.theta[j][a]) &&
                 people[i].result.joints3d[j][a] == float(pe[i].r.joints3d[j][a]) &&
                 (a == 2 || people[i].result.joints2d[j][a] == float(pe[i].r.joints2d[j][a]));
      CHECK_MESSAGE(same, "frame " << f << ", person " << i);
    }
  }
  mtc_destroy(ctx);
}

}  // TEST_SUITE

}  // namespace
