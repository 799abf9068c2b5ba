// tests/test_capi.cpp — include/mtc.h without a capture: the version query, the part indices
// against what the library fills, the joint tables, mtc_create's refusals, and MTC_API keeping
// a function exported from a shared object built with hidden visibility. (The end-to-end run of
// the C API is the capture example in tests/test_capture.cpp.)
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include <doctest/doctest.h>

#include "capture/capture.h"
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

}  // TEST_SUITE

}  // namespace
