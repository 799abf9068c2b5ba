// `mtc capture --max-people N` (N > 1) with the options that the one-person path has too:
// --texture (one texture per person's GLB), --vmc (one person streamed, the rule of
// docs/people.md "Options with several people"), --max-memory (fewer people followed at once
// when N would not fit). The clips are built from basketball1.png (Debian opencv-doc): its left
// man, whole from head to feet, copied and mirrored beside himself, so that both people stand on
// one floor in view.
#include <doctest/doctest.h>

#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "capture/people_outputs.h"
#include "capture/pipeline.h"
#include "io/image_codec.h"
#include "support.h"

using namespace mtc;

namespace {

std::string slurp(const std::string& path) {
  std::string s;
  if (FILE* f = std::fopen(path.c_str(), "rb")) {
    char buf[65536];
    for (size_t n; (n = std::fread(buf, 1, sizeof buf, f)) > 0;) s.append(buf, n);
    std::fclose(f);
  }
  return s;
}

int count(const std::string& text, const std::string& what) {
  int n = 0;
  for (size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}

// basketball1.png's left half (the man with the ball) and its mirror image on the right half;
// LEFT / RIGHT false grey that half (128). DX shifts the whole picture right (a camera pan).
ImageU8 twin(const ImageU8& img, bool left, bool right, int dx = 0) {
  ImageU8 out;
  out.reset(img.width(), img.height(), 3);
  const int W = img.width(), h = W / 2;
  for (int y = 0; y < img.height(); ++y)
    for (int x = 0; x < W; ++x) {
      const int xs = std::min(W - 1, std::max(0, x - dx));
      const bool l = xs < h;
      const int sx = l ? xs : W - 1 - xs;
      for (int c = 0; c < 3; ++c) out.row(y)[3 * x + c] = (l ? left : right) ? img.row(y)[3 * sx + c] : 128;
    }
  return out;
}

ImageU8 load_gray_as_rgb(const std::string& path) {
  ImageU8 img;
  REQUIRE_MESSAGE(io::read_image(path, &img).ok(), path);
  REQUIRE(img.channels() == 3);
  return img;
}

// FRAMES as DIR/in/fNNN.png and DIR/in.y4m at FPS (ffmpeg, tools/deps.sh).
void write_clip(const std::string& dir, const std::vector<ImageU8>& frames, int fps) {
  mtc_test::run_sh("mkdir -p '" + dir + "/in'");
  for (size_t f = 0; f < frames.size(); ++f) {
    char name[64];
    std::snprintf(name, sizeof name, "/in/f%03d.png", int(f));
    REQUIRE(io::write_png(dir + name, frames[f]).ok());
  }
  int rc = -1;
  const std::string out = mtc_test::run_sh("ffmpeg -loglevel error -nostdin -y -framerate " + std::to_string(fps) + " -i '" +
                                               dir + "/in/f%03d.png' -f yuv4mpegpipe -pix_fmt yuv420p '" + dir +
                                               "/in.y4m' 2>&1",
                                           &rc);
  REQUIRE_MESSAGE(rc == 0, "ffmpeg failed (tools/deps.sh installs it): " << out);
}

// The JSON chunk of a GLB (it comes first) and its embedded image's bytes.
std::string glb_image(const std::string& glb, std::string* json) {
  if (glb.size() < 20) return "";
  uint32_t jl = 0;
  std::memcpy(&jl, glb.data() + 12, 4);
  *json = glb.substr(20, jl);
  const size_t bin = 20 + size_t(jl) + 8;
  // the image's bufferView: "images":[{"bufferView":K,...}], then bufferViews[K] offset and length
  const size_t im = json->find("\"images\":[{");
  const size_t ib = im == std::string::npos ? im : json->find("\"bufferView\":", im);
  if (ib == std::string::npos) return "";
  const int k = std::atoi(json->c_str() + ib + 13);
  size_t bv = json->find("\"bufferViews\":[");
  for (int i = 0; i <= k && bv != std::string::npos; ++i) bv = json->find('{', bv + 1);
  if (bv == std::string::npos) return "";
  const std::string view = json->substr(bv, json->find('}', bv) - bv);
  const size_t lo = view.find("\"byteOffset\":"), ll = view.find("\"byteLength\":");
  if (ll == std::string::npos) return "";
  const size_t off = lo == std::string::npos ? 0 : size_t(std::atoll(view.c_str() + lo + 13));
  const size_t len = size_t(std::atoll(view.c_str() + ll + 13));
  return bin + off + len <= glb.size() ? glb.substr(bin + off, len) : "";
}

// What the `mtc capture` cases here start from: the built models' folder, the mtc binary beside
// this test binary, basketball1.png as RGB and a fresh folder (DIR) for the clip and outputs.
struct CaptureSetup {
  mtc_test::TmpDir tmp;
  std::string dir = tmp.path, models, mtc;
  ImageU8 img;
  CaptureSetup() {
    const std::string model = mtc_test::model_path("body.mtcmodel");
    REQUIRE(!model.empty());
    models = model.substr(0, model.rfind('/'));
    mtc = mtc_test::mtc_bin();
    REQUIRE_MESSAGE(mtc_test::file_exists(mtc), mtc << " is missing: `make test` builds it");
    img = load_gray_as_rgb(mtc_test::asset_path("basketball1.png"));
  }
};

}  // namespace

TEST_SUITE("people") {

TEST_CASE("mtc capture --max-people 3 --texture: each person's GLB carries their own JPEG texture, passes the Khronos validator, and every file is the same on 1 and 2 threads") {
  const CaptureSetup setup;
  const std::string &dir = setup.dir, &models = setup.models, &mtc = setup.mtc;
  const ImageU8& img = setup.img;
  const std::string validator = mtc_test::repo_path("tools/validate_gltf/node_modules/gltf-validator/package.json");
  REQUIRE_MESSAGE(mtc_test::file_exists(validator), validator << " is missing: `make test` installs it");
  // 6 frames panning 2 px per frame (stage 3 on): extractions at each person's frames 0 and 5
  std::vector<ImageU8> frames;
  for (int f = 0; f < 6; ++f) frames.push_back(twin(img, true, true, 2 * f));
  write_clip(dir, frames, 30);
  for (const char* t : {"1", "2"}) {
    int rc = -1;
    const std::string out = mtc_test::run_sh(mtc + " capture '" + dir + "/in' -o '" + dir + "/o" + t +
                                                 "' --max-people 3 --texture --no-face --no-hands --quiet --threads " + t +
                                                 " --models '" + models + "' 2>&1",
                                             &rc);
    REQUIRE_MESSAGE(rc == 0, out);
    CHECK_MESSAGE(out.find("2 people (ids)") != std::string::npos, out);
  }
  std::string jpeg[2];
  for (int id = 0; id < 2; ++id) {
    const std::string glb = dir + "/o1/motion_" + std::to_string(id) + ".glb";
    int rc = -1;
    const std::string v = mtc_test::run_sh("node '" + mtc_test::repo_path("tools/validate_gltf/validate.js") + "' '" + glb + "'", &rc);
    CHECK_MESSAGE(v.find("errors=0") != std::string::npos, v);
    std::string json;
    jpeg[id] = glb_image(slurp(glb), &json);
    CHECK(json.find("\"baseColorTexture\":{\"index\":0}") != std::string::npos);
    CHECK(json.find("\"mimeType\":\"image/jpeg\"") != std::string::npos);
    REQUIRE(jpeg[id].size() > 1000);
    CHECK(static_cast<unsigned char>(jpeg[id][0]) == 0xFF);  // a JPEG's SOI marker
    CHECK(static_cast<unsigned char>(jpeg[id][1]) == 0xD8);
  }
  // each from their own pixels: the man and his mirror image bake to different atlases
  CHECK(jpeg[0] != jpeg[1]);
  for (const char* f : {"params.jsonl", "joints.csv", "motion_0.bvh", "motion_1.bvh", "motion_0.glb", "motion_1.glb"}) {
    const std::string a = slurp(dir + "/o1/" + f);
    CHECK_MESSAGE(!a.empty(), f);
    CHECK_MESSAGE(a == slurp(dir + "/o2/" + f), f << " differs between --threads 1 and 2");
  }
}

// The receiver (tools/vmc_check/check.js, npm osc) works out from params.jsonl which person each
// frame should carry and checks every received frame's time and Hips against that person's.
TEST_CASE("mtc capture --max-people 3 --vmc: the lowest id streams, the next after 2 s out of sight; --vmc-person picks one; the same bytes on 1 and 2 threads") {
  const std::string node_osc = mtc_test::repo_path("tools/vmc_check/node_modules/osc/package.json");
  REQUIRE_MESSAGE(mtc_test::file_exists(node_osc), node_osc << " is missing: `make test` installs it (mk/anim.mk)");
  const CaptureSetup setup;
  const std::string &dir = setup.dir, &models = setup.models, &mtc = setup.mtc;
  const ImageU8& img = setup.img;
  // at 5 fps: the man alone on the left (id 0) for 10 frames; his mirror image joins (found by
  // the change check of frame 10: id 1) for 3; then the left man is gone for 14 frames, past the
  // 2 s (10 frames) the stream holds for him
  std::vector<ImageU8> frames;
  for (int f = 0; f < 10; ++f) frames.push_back(twin(img, true, false));
  for (int f = 0; f < 3; ++f) frames.push_back(twin(img, true, true));
  for (int f = 0; f < 14; ++f) frames.push_back(twin(img, false, true));
  write_clip(dir, frames, 5);
  struct Run {
    const char* args;
    const char* streamed;
  } runs[] = {{"", " streamed=0,1 "},
               {" --threads 1", " streamed=0,1 "},
               {" --vmc-person 1", " streamed=1 "},
               {" --vmc-person 0 --unbundled", " streamed=0 "}};
  std::string sha[2];  // the datagrams' bytes on 2 (the default) and 1 threads
  for (const Run& r : runs) {
    CAPTURE(r.args);
    std::string a = r.args, unb;
    if (a.find(" --unbundled") != std::string::npos) unb = " --unbundled", a = a.substr(0, a.find(" --unbundled"));
    int rc = -1;
    const std::string out = mtc_test::run_sh("timeout 200 node '" + mtc_test::repo_path("tools/vmc_check/check.js") +
                                                 "' --mtc '" + mtc + "' --input '" + dir + "/in.y4m' --models '" + models +
                                                 "' --timeout 150" + unb +
                                                 " -- --max-people 3 --no-track --no-face --no-hands" + a + " 2>&1",
                                             &rc);
    CHECK_MESSAGE(rc == 0, out);
    CHECK_MESSAGE(out.find(r.streamed) != std::string::npos, out);
    CHECK_MESSAGE(out.find(" errors=0") != std::string::npos, out);
    CHECK_MESSAGE(out.find("frames_received=0 ") == std::string::npos, out);
    const size_t h = out.find("bytes_sha1=");
    REQUIRE_MESSAGE(h != std::string::npos, out);
    if (&r - runs < 2) sha[&r - runs] = out.substr(h, 11 + 40);
  }
  CHECK(sha[0] == sha[1]);
  // --vmc-person needs --vmc and several people
  for (const char* bad : {"--vmc-person 1", "--vmc 127.0.0.1:9 --vmc-person 1 --max-people 1", "--vmc 127.0.0.1:9 --vmc-person x --max-people 2"}) {
    int rc = -1;
    const std::string out = mtc_test::run_sh(mtc + " capture '" + dir + "/in/f000.png' -o '" + dir + "/b' " + bad + " 2>&1", &rc);
    CHECK_MESSAGE(rc == 2, bad << ": " << out);
    CHECK_MESSAGE(out.find("--vmc-person") != std::string::npos, out);
  }
}

TEST_CASE("mtc capture --max-people 2 --max-memory: under 2 people's estimate 1 is followed (said once in the summary), under 1's exit 1 naming the input") {
  const CaptureSetup setup;
  const std::string &dir = setup.dir, &models = setup.models, &mtc = setup.mtc, png = dir + "/twin.png";
  const ImageU8& img = setup.img;
  REQUIRE(io::write_png(png, twin(img, true, true)).ok());
  // a PNG still (decoded, no stage 3) on the default 2 threads, pipelined
  const double e1 = capture::estimate_people_memory(640, 480, true, false, true, false, false, 1, 2).total() / 1e6;
  const double e2 = capture::estimate_people_memory(640, 480, true, false, true, false, false, 2, 2).total() / 1e6;
  REQUIRE(e2 > e1 + 2);
  struct Case {
    double mb;
    int rc;
    const char* ids;
    bool note;
  } cases[] = {{e2 + 1, 0, "2 people (ids)", false}, {(e1 + e2) / 2, 0, "1 people (ids)", true}, {e1 - 1, 1, nullptr, false}};
  for (const Case& c : cases) {
    CAPTURE(c.mb);
    char mb[32];
    std::snprintf(mb, sizeof mb, "%.0f", c.mb);
    const std::string o = dir + "/o" + mb;
    int rc = -1;
    const std::string out = mtc_test::run_sh(mtc + " capture '" + png + "' -o '" + o + "' --max-people 2 --max-memory " + mb +
                                                 " --quiet --models '" + models + "' 2>&1",
                                             &rc);
    CHECK_MESSAGE(rc == c.rc, out);
    CHECK_MESSAGE(count(out, "followed at most 1 person at once (--max-people 2)") == (c.note ? 1 : 0), out);
    if (c.ids) {
      CHECK_MESSAGE(out.find(c.ids) != std::string::npos, out);
      CHECK(slurp(o + "/joints.csv").compare(0, 20, "frame,time,person_id") == 0);  // the several-people files
      CHECK(mtc_test::file_exists(o + "/motion_0.glb"));
      CHECK(mtc_test::file_exists(o + "/motion_1.glb") == !c.note);
    } else {
      CHECK_MESSAGE(out.find(png + ": 640x480 frames need an estimated") != std::string::npos, out);
      CHECK_MESSAGE(out.find("over the memory budget of") != std::string::npos, out);
      CHECK_FALSE(mtc_test::file_exists(o + "/params.jsonl"));
    }
  }
}

TEST_CASE("PeopleOutputs with --texture and --vmc: two people's frames allocate nothing once both are seen; a GLB texture each") {
  const std::string model = mtc_test::model_path("body.mtcmodel");
  REQUIRE(!model.empty());
  capture::CaptureOptions co;
  co.models_dir = model.substr(0, model.rfind('/'));
  co.video = true;
  capture::Capture cap;
  REQUIRE(cap.init(co, 320, 240, nullptr).ok());
  mtc_test::TmpDir tmp;
  capture::OutputOptions oo;
  oo.dir = tmp / "o";
  oo.fps = 25;
  oo.expected_frames = 40;
  oo.world = true;
  oo.names = capture::SkeletonNames::kMixamo;
  oo.tpose = true;
  oo.arkit = true;
  oo.texture = true;
  oo.vmc = "127.0.0.1:9";  // discard port: nobody listens, sends must still not fail
  capture::PeopleOutputs out;
  REQUIRE(out.open(oo, &cap).ok());
  ImageU8 frame(320, 240, 3);
  for (int y = 0; y < 240; ++y)
    for (int x = 0; x < 320; ++x)
      for (int c = 0; c < 3; ++c) frame.row(y)[3 * x + c] = uint8_t(x < 160 ? 200 : 60);  // two colours, one each
  static capture::PersonFrame pf[2];
  for (int i = 0; i < 2; ++i) {
    pf[i].person_id = i;
    pf[i].r.person = true;
    pf[i].r.num_shape = 2;
    pf[i].r.t[0] = i ? 0.6 : -0.6;
    pf[i].r.t[2] = 4;
  }
  uint64_t allocs = 0;
  for (int f = 0; f < 40; ++f) {
    for (int i = 0; i < 2; ++i) {
      pf[i].r.frame = f;
      pf[i].r.theta[1][0] = 0.001 * f;
    }
    std::unique_ptr<mtc_test::AllocCounter> ac;
    if (f >= 1) ac.reset(new mtc_test::AllocCounter);
    REQUIRE(out.write(f, pf, 2, frame).ok());
    if (ac) allocs += ac->count();
  }
  CHECK_MESSAGE(allocs == 0, allocs << " heap allocations in frames 1..39");
  CHECK(out.vmc_ids() == std::vector<int>{0});
  REQUIRE(out.close().ok());
  std::string json, jpeg[2];
  for (int i = 0; i < 2; ++i) {
    jpeg[i] = glb_image(slurp(tmp / ("o/motion_" + std::to_string(i) + ".glb")), &json);
    CHECK(jpeg[i].size() > 1000);
  }
  CHECK(jpeg[0] != jpeg[1]);
}

}  // TEST_SUITE
