// tests/test_capture.cpp — `mtc capture`, the capture pipeline and the C API end to end on real
// inputs (messi5.jpg; the first frames of franck.mp4 decoded by ffmpeg into Y4M): a person is
// found, every output parses (params.jsonl line by line with core/json, BVH read back, GLB by
// the Khronos validator), frame counts agree, outputs are byte-identical for --threads 1 and 2,
// bad inputs fail with messages naming the file/frame while keeping what was processed, SIGINT
// closes outputs validly, per-frame processing allocates nothing, the C example links and runs.
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "capture/capture.h"
#include "capture/outputs.h"
#include "capture/pipeline.h"
#include "io/frame_source.h"
#include "core/json.h"
#include <doctest/doctest.h>
#include "io/image_codec.h"
#include "support.h"

namespace {
using mtc_test::bin_dir;
using mtc_test::mtc_bin;
using mtc_test::TmpDir;

using namespace mtc;

using mtc_test::run_sh;

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}
bool exists(const std::string& p) {
  struct stat sb;
  return ::stat(p.c_str(), &sb) == 0;
}

std::string models_dir() {
  const std::string p = mtc_test::model_path("blazepose-full.mtcnet");
  mtc_test::model_path("blazepose-detector-holistic.mtcnet");
  mtc_test::model_path("handlandmark-full.mtcnet");
  mtc_test::model_path("facemesh.mtcnet");
  mtc_test::model_path("body.mtcmodel");
  return p.substr(0, p.rfind('/'));
}

// The first FRAMES frames of franck.mp4 (360x288) as a Y4M file (made once per run by ffmpeg).
std::string franck_y4m(int frames) {
  static TmpDir* dir = new TmpDir;  // lives for the whole test run
  const std::string out = *dir / ("franck" + std::to_string(frames) + ".y4m");
  if (exists(out)) return out;
  const std::string mp4 = mtc_test::asset_path("franck.mp4");
  REQUIRE(!mp4.empty());
  int rc = 0;
  const std::string msg = run_sh("ffmpeg -loglevel error -nostdin -y -i '" + mp4 + "' -frames:v " +
                                     std::to_string(frames) + " -f yuv4mpegpipe -pix_fmt yuv420p '" + out + "'",
                                 &rc);
  REQUIRE_MESSAGE(rc == 0, "ffmpeg failed (tools/deps.sh installs it): " << msg);
  return out;
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> v;
  size_t a = 0;
  while (a < text.size()) {
    size_t b = text.find('\n', a);
    if (b == std::string::npos) b = text.size();
    v.push_back(text.substr(a, b - a));
    a = b + 1;
  }
  return v;
}

// Parses params.jsonl line by line; returns the number of lines, counts those with a person.
int check_params(const std::string& path, int* persons, int first_frame = 0) {
  const std::string text = slurp(path);
  CHECK_MESSAGE((text.empty() || text.back() == '\n'), path << ": last line not terminated");
  const std::vector<std::string> lines = lines_of(text);
  *persons = 0;
  for (size_t i = 0; i < lines.size(); ++i) {
    Json j;
    const Status st = Json::parse(lines[i], path + ":" + std::to_string(i + 1), &j);
    REQUIRE_MESSAGE(st.ok(), st.message());
    REQUIRE(j.find("schema"));
    CHECK(j.find("schema")->as_string() == "mtc.params/0.2");  // the default world-frame output
    int64_t f = -1;
    REQUIRE(j.find("frame"));
    CHECK(j.find("frame")->as_int64(&f));
    CHECK(f == first_frame + int64_t(i));
    REQUIRE(j.find("person"));
    if (j.find("person")->as_bool()) {
      ++*persons;
      const Json* th = j.find("theta");
      REQUIRE(th);
      CHECK(th->size() == 62);
      for (size_t k = 0; k < th->size(); ++k) CHECK((*th)[k].size() == 3);
      const Json* t = j.find("t");
      REQUIRE(t);
      REQUIRE(t->size() == 3);
      CHECK((*t)[2].as_double() > 0.3);  // in front of the camera
      CHECK(j.find("phi"));
      CHECK(j.find("confidence"));
      CHECK(j.find("seen"));
    }
  }
  return int(lines.size());
}

// Minimal BVH reader: joint count (ROOT + JOINT), declared frames, motion lines and their value
// counts (6 root channels + 3 per other joint).
struct Bvh {
  int joints = 0, frames = -1, lines = 0, bad_lines = 0;
  double frame_time = 0;
};
Bvh read_bvh(const std::string& path) {
  Bvh b;
  std::istringstream in(slurp(path));
  std::string line;
  bool motion = false;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::string w;
    ls >> w;
    if (!motion) {
      if (w == "ROOT" || w == "JOINT") ++b.joints;
      if (w == "MOTION") motion = true;
      continue;
    }
    if (w == "Frames:") {
      ls >> b.frames;
    } else if (w == "Frame") {
      std::string time;
      ls >> time >> b.frame_time;
    } else if (!w.empty()) {
      int n = 1;
      double v;
      bool finite = std::isfinite(std::strtod(w.c_str(), nullptr));
      while (ls >> v) {
        ++n;
        finite = finite && std::isfinite(v);
      }
      ++b.lines;
      if (n != 6 + 3 * (b.joints - 1) || !finite) ++b.bad_lines;
    }
  }
  return b;
}

void check_glb_valid(const std::string& glb) {
  const std::string mod = mtc_test::repo_path("tools/validate_gltf/node_modules/gltf-validator/package.json");
  REQUIRE_MESSAGE(exists(mod), "the Khronos glTF validator is missing: make " << mod << " (make test does)");
  int rc = 0;
  const std::string out = run_sh("node '" + mtc_test::repo_path("tools/validate_gltf/validate.js") + "' '" + glb + "'", &rc);
  CHECK_MESSAGE(rc == 0, out);
  CHECK_MESSAGE(out.find("errors=0") != std::string::npos, out);
}

int count_rows(const std::string& csv) {
  const std::vector<std::string> l = lines_of(slurp(csv));
  return int(l.size()) - 1;  // header
}

}  // namespace

TEST_SUITE("capture") {

TEST_CASE("library: messi5 gives a fitted person whose joints project onto the measured keypoints; no allocation per frame") {
  const std::string path = mtc_test::asset_path("messi5.jpg");
  REQUIRE(!path.empty());
  ImageU8 img;
  REQUIRE(io::read_image(path, &img).ok());
  capture::CaptureOptions o;
  o.models_dir = models_dir();
  o.video = true;
  capture::Capture cap;
  ThreadPool pool(2);
  const Status st = cap.init(o, img.width(), img.height(), &pool);
  REQUIRE_MESSAGE(st.ok(), st.message());
  static capture::FrameResult r;
  REQUIRE(cap.process(img, 0, &r).ok());
  REQUIRE(r.person);
  CHECK(r.seen[0]);
  CHECK(r.t[2] > 0.5);
  // The fitted wrists/elbows/knees project near stage 1's keypoints: within 6 % of the frame
  // diagonal (the fit trades 2D error against POF, priors and the Cauchy loss).
  const double diag = std::hypot(img.width(), img.height());
  const measure::Measurements& m = cap.measurements();
  const int pairs[][2] = {{20, 15}, {21, 16}, {18, 13}, {19, 14}, {4, 25}, {5, 26}, {16, 11}, {17, 12}};
  for (const auto& p : pairs) {
    const measure::Keypoint& k = m.body[p[1]];
    if (k.conf < 0.5f) continue;
    const double e = std::hypot(r.joints2d[p[0]][0] - k.x, r.joints2d[p[0]][1] - k.y);
    CHECK_MESSAGE(e < 0.06 * diag, capture::kJointNames[p[0]] << " is " << e << " px from its keypoint");
  }
  // The subject's left wrist is on the image's right for a person facing the camera.
  CHECK(r.joints2d[20][0] > r.joints2d[21][0]);
  // Warm frames allocate nothing.
  REQUIRE(cap.process(img, 1, &r).ok());
  {
    mtc_test::AllocCounter ac;
    for (int i = 2; i < 4; ++i) REQUIRE(cap.process(img, i, &r).ok());
    CHECK(ac.count() == 0);
  }
  CHECK(r.person);
}

TEST_CASE("capture::run refuses to pipeline a Capture whose stages 1 and 3 share a pool of 2") {
  const std::string y4m = franck_y4m(4);
  std::unique_ptr<io::FrameSource> src;
  REQUIRE(io::open_frame_source(y4m, {}, &src).ok());
  capture::CaptureOptions o;
  o.models_dir = models_dir();
  ThreadPool pool(2), one(1);
  capture::Capture cap;
  REQUIRE(cap.init(o, src->width(), src->height(), &pool).ok());
  CHECK_FALSE(cap.can_pipeline());  // concurrent run() on one pool would mix the two stages' jobs
  capture::Outputs out;  // never opened: run() must stop before touching it
  capture::RunOptions ro;
  ro.pipelined = true;
  capture::RunStats rs;
  capture::run(src.get(), &cap, &out, ro, &rs);
  CHECK(rs.frames == 0);
  CHECK_MESSAGE(rs.fail.message().find("share a thread pool") != std::string::npos, rs.fail.message());
  capture::Capture cap2;
  REQUIRE(cap2.init(o, src->width(), src->height(), &one).ok());
  CHECK(cap2.can_pipeline());  // a pool of 1 without guests runs every task on its caller
}

TEST_CASE("library: a frame with nobody in it gives person = false and no error") {
  capture::CaptureOptions o;
  o.models_dir = models_dir();
  capture::Capture cap;
  REQUIRE(cap.init(o, 320, 240, nullptr).ok());
  ImageU8 img(320, 240, 3);
  for (int y = 0; y < 240; ++y)
    for (int x = 0; x < 320; ++x)
      for (int c = 0; c < 3; ++c) img.at(x, y, c) = uint8_t(40 + (x / 40 + y / 40) % 2 * 60 + 20 * c);
  static capture::FrameResult r;
  REQUIRE(cap.process(img, 0, &r).ok());
  CHECK_FALSE(r.person);
  CHECK_FALSE(r.seen[0]);
  ImageU8 wrong(100, 100, 3);
  const Status s = cap.process(wrong, 1, &r);
  CHECK_FALSE(s.ok());
  CHECK_MESSAGE(s.message().find("frame 1") != std::string::npos, s.message());
}

TEST_CASE("mtc capture on messi5.jpg: person found, every output parses and validates") {
  TmpDir d;
  int rc = 0;
  const std::string img = mtc_test::asset_path("messi5.jpg");
  const std::string out = run_sh(mtc_bin() + " capture --max-people 1 '" + img + "' -o '" + d.path + "/o' --models '" +
                                     models_dir() + "' --overlay --obj --quiet",
                                 &rc);
  REQUIRE_MESSAGE(rc == 0, out);
  CHECK_MESSAGE(out.find("1 frames, 1 with a person") != std::string::npos, out);
  int persons = 0;
  CHECK(check_params(d / "o/params.jsonl", &persons) == 1);
  CHECK(persons == 1);
  CHECK(count_rows(d / "o/joints.csv") == 62);
  const Bvh b = read_bvh(d / "o/motion.bvh");
  CHECK(b.joints == 52);  // Mixamo skeleton: the 10 fingertips are End Sites
  CHECK(b.frames == 1);
  CHECK(b.lines == 1);
  CHECK(b.bad_lines == 0);
  check_glb_valid(d / "o/motion.glb");
  CHECK(exists(d / "o/obj/frame_000000.obj"));
  const std::string obj = slurp(d / "o/obj/frame_000000.obj");
  CHECK(obj.find("\nvt ") != std::string::npos);
  CHECK(obj.find("\nf ") != std::string::npos);
  ImageU8 ov;
  REQUIRE(io::read_image(d / "o/overlay/frame_000000.png", &ov).ok());
  CHECK(ov.width() == 548);
  CHECK(ov.height() == 342);
  // the overlay differs from the photo where the mesh and skeleton are drawn
  ImageU8 src;
  REQUIRE(io::read_image(img, &src).ok());
  int changed = 0;
  for (size_t i = 0; i < size_t(548) * 342 * 3; ++i) changed += ov.data()[i] != src.data()[i];
  CHECK(changed > 1000);
  CHECK(exists(d / "o/overlay.avi"));
}

TEST_CASE("mtc capture on franck frames (Y4M file and stdin, --upper-body): counts match, threads 1 and 2 byte-identical") {
  const int N = 4;
  const std::string y4m = franck_y4m(N);
  TmpDir d;
  std::string outs[4];
  // t1: one thread; t2: 2 threads, pipelined with shared idle time (the default, capture/pipeline.h);
  // t3: 2 threads pipelined without sharing; t4: 2 threads one frame at a time
  const char* extra[4] = {"--threads 1", "--threads 2", "--threads 2 --pipeline split", "--threads 2 --pipeline off"};
  for (int t = 1; t <= 4; ++t) {
    int rc = 0;
    const std::string dir = d / ("t" + std::to_string(t));
    const std::string cmd = t != 2 ? mtc_bin() + " capture --max-people 1 '" + y4m + "'" : "cat '" + y4m + "' | " + mtc_bin() + " capture --max-people 1 -";
    outs[t - 1] = run_sh(cmd + " -o '" + dir + "' --upper-body --quiet --overlay " + extra[t - 1] + " --models '" +
                             models_dir() + "'",
                         &rc);
    REQUIRE_MESSAGE(rc == 0, outs[t - 1]);
    int persons = 0;
    CHECK(check_params(dir + "/params.jsonl", &persons) == N);
    CHECK(persons == N);  // franck is in every frame
    CHECK(count_rows(dir + "/joints.csv") == 62 * persons);
    const Bvh b = read_bvh(dir + "/motion.bvh");
    CHECK(b.joints == 52);  // Mixamo skeleton: the 10 fingertips are End Sites
    CHECK(b.frames == N);
    CHECK(b.lines == N);
    CHECK(b.bad_lines == 0);
    // the frame rate ffmpeg wrote into the Y4M header (F num:den)
    const std::string hdr = slurp(y4m).substr(0, 200);
    const size_t fpos = hdr.find(" F");
    REQUIRE(fpos != std::string::npos);
    const double num = std::atof(hdr.c_str() + fpos + 2);
    const double den = std::atof(hdr.c_str() + hdr.find(':', fpos) + 1);
    CHECK(b.frame_time == doctest::Approx(den / num).epsilon(1e-4));
    int pngs = 0;
    for (int i = 0; i < N; ++i) {
      char n[64];
      std::snprintf(n, sizeof n, "/overlay/frame_%06d.png", i);
      pngs += exists(dir + n);
    }
    CHECK(pngs == N);
  }
  check_glb_valid(d / "t1/motion.glb");
  for (const char* f : {"params.jsonl", "joints.csv", "motion.bvh", "motion.glb", "overlay.avi"}) {
    const std::string a = slurp(d / (std::string("t1/") + f));
    CHECK_MESSAGE(!a.empty(), f);
    for (int t = 2; t <= 4; ++t) {
      const std::string b = slurp(d / ("t" + std::to_string(t) + "/" + f));
      CHECK_MESSAGE(a == b, f << " differs between --threads 1 and " << std::string(extra[t - 1]));
    }
  }
  // ffprobe agrees on the overlay video's frame count
  int rc = 0;
  const std::string fr = run_sh("ffprobe -v error -count_frames -select_streams v:0 -show_entries "
                                "stream=nb_read_frames -of csv=p=0 '" + d / "t1/overlay.avi" + "'", &rc);
  CHECK_MESSAGE(std::atoi(fr.c_str()) == N, fr);
}

TEST_CASE("mtc capture --start/--frames select frames; indices in params.jsonl are the stream's") {
  const std::string y4m = franck_y4m(4);
  TmpDir d;
  int rc = 0;
  const std::string out = run_sh(mtc_bin() + " capture --max-people 1 '" + y4m + "' -o '" + d.path + "' --start 2 --frames 1 --quiet --models '" +
                                     models_dir() + "' --no-hands",
                                 &rc);
  REQUIRE_MESSAGE(rc == 0, out);
  int persons = 0;
  CHECK(check_params(d / "params.jsonl", &persons, 2) == 1);
}

TEST_CASE("mtc capture --track fast refines video frames; an unknown preset is refused by name") {
  const std::string y4m = franck_y4m(4);
  TmpDir d;
  int rc = 0;
  std::string out = run_sh(mtc_bin() + " capture --max-people 1 '" + y4m + "' -o '" + d.path + "' --track fast --upper-body --models '" +
                               models_dir() + "' --no-hands 2>&1",
                           &rc);
  REQUIRE_MESSAGE(rc == 0, out);
  int persons = 0;
  CHECK(check_params(d / "params.jsonl", &persons, 0) == 4);
  CHECK(out.find("stage 3") != std::string::npos);
  CHECK(out.find("3 frames refined") != std::string::npos);  // every frame after the first
  out = run_sh(mtc_bin() + " capture --max-people 1 '" + y4m + "' -o '" + d.path + "' --track turbo 2>&1", &rc);
  CHECK(rc == 2);
  CHECK(out.find("--track turbo: expected accurate or fast") != std::string::npos);
}

TEST_CASE("mtc capture bad input: messages name the file (and frame), processed frames are kept") {
  TmpDir d;
  int rc = 0;
  // empty folder
  ::mkdir((d / "empty").c_str(), 0700);
  std::string out = run_sh(mtc_bin() + " capture --max-people 1 '" + d / "empty" + "' -o '" + d / "o1" + "' --models '" + models_dir() + "'", &rc);
  CHECK(rc == 1);
  CHECK_MESSAGE(out.find(d / "empty") != std::string::npos, out);
  // unsupported file
  {
    std::ofstream f(d / "notes.txt");
    f << "this is not an image\n";
  }
  out = run_sh(mtc_bin() + " capture --max-people 1 '" + d / "notes.txt" + "' -o '" + d / "o2" + "' --models '" + models_dir() + "'", &rc);
  CHECK(rc == 1);
  CHECK_MESSAGE(out.find("notes.txt") != std::string::npos, out);
  // unreadable path
  out = run_sh(mtc_bin() + " capture --max-people 1 '" + d / "missing.jpg" + "' -o '" + d / "o3" + "' --models '" + models_dir() + "'", &rc);
  CHECK(rc == 1);
  CHECK_MESSAGE(out.find("missing.jpg") != std::string::npos, out);
  // a video that ends mid-frame: 3 whole frames then half of the 4th
  const std::string full = slurp(franck_y4m(4));
  const size_t frame_bytes = 6 + 360 * 288 * 3 / 2;  // "FRAME\n" + I420
  const size_t header = full.size() - 4 * frame_bytes;
  {
    std::ofstream f(d / "cut.y4m", std::ios::binary);
    f.write(full.data(), std::streamsize(header + 3 * frame_bytes + frame_bytes / 2));
  }
  out = run_sh(mtc_bin() + " capture --max-people 1 '" + d / "cut.y4m" + "' -o '" + d / "o4" + "' --quiet --no-hands --models '" +
                   models_dir() + "'",
               &rc);
  CHECK(rc == 1);
  CHECK_MESSAGE(out.find("cut.y4m: frame 3") != std::string::npos, out);
  int persons = 0;
  CHECK(check_params(d / "o4/params.jsonl", &persons) == 3);
  const Bvh b = read_bvh(d / "o4/motion.bvh");
  CHECK(b.frames == 3);
  check_glb_valid(d / "o4/motion.glb");
  // the same one frame at a time (the default above is pipelined: the cut is read while frames
  // 1 and 2 are still in flight, and they are written before the error is reported)
  out = run_sh(mtc_bin() + " capture --max-people 1 '" + d / "cut.y4m" + "' -o '" + d / "o4s" + "' --quiet --no-hands --threads 1 --models '" +
                   models_dir() + "'",
               &rc);
  CHECK(rc == 1);
  CHECK_MESSAGE(out.find("cut.y4m: frame 3") != std::string::npos, out);
  CHECK(check_params(d / "o4s/params.jsonl", &persons) == 3);
  CHECK(slurp(d / "o4s/params.jsonl") == slurp(d / "o4/params.jsonl"));
  // frame size over the cap: a Y4M header declaring 20000 x 20000 is refused before decoding
  {
    std::ofstream f(d / "huge.y4m", std::ios::binary);
    f << "YUV4MPEG2 W20000 H20000 F25:1 C420jpeg\nFRAME\n";
  }
  out = run_sh(mtc_bin() + " capture --max-people 1 '" + d / "huge.y4m" + "' -o '" + d / "o5" + "' --models '" + models_dir() + "'", &rc);
  CHECK(rc == 1);
  CHECK_MESSAGE(out.find("huge.y4m") != std::string::npos, out);
  // usage errors
  out = run_sh(mtc_bin() + " capture --max-people 1 '" + d / "cut.y4m" + "' -o '" + d / "o6" + "' --threads 0", &rc);
  CHECK(rc == 2);
}

TEST_CASE("mtc capture: SIGINT finishes the frame, closes every output validly, exits 130") {
  const std::string y4m = franck_y4m(60);
  TmpDir d;
  const pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    const std::string bin = mtc_bin(), mdir = models_dir(), out = d / "o";
    freopen("/dev/null", "w", stderr);
    execl(bin.c_str(), bin.c_str(), "capture", "--max-people", "1", y4m.c_str(), "-o", out.c_str(), "--models", mdir.c_str(), "--no-hands",
          "--upper-body", (char*)nullptr);
    _exit(127);
  }
  // wait until at least two frames are in params.jsonl (or the run ended), then interrupt
  int status = 0;
  bool ended = false;
  for (int i = 0; i < 600; ++i) {
    if (waitpid(pid, &status, WNOHANG) == pid) {
      ended = true;
      break;
    }
    if (lines_of(slurp(d / "o/params.jsonl")).size() >= 2) break;
    usleep(50000);
  }
  REQUIRE_FALSE(ended);
  kill(pid, SIGINT);
  REQUIRE(waitpid(pid, &status, 0) == pid);
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 130);
  int persons = 0;
  const int n = check_params(d / "o/params.jsonl", &persons);
  CHECK(n >= 2);
  CHECK(n < 60);
  const Bvh b = read_bvh(d / "o/motion.bvh");
  CHECK(b.frames == n);
  CHECK(b.bad_lines == 0);
  CHECK(count_rows(d / "o/joints.csv") == 62 * persons);
  check_glb_valid(d / "o/motion.glb");
}

TEST_CASE("mtc capture: SIGINT while stdin stalls mid-stream (writer alive) interrupts the read; every whole frame is written") {
  // K whole frames then nothing (the pipe stays open). Causal (--smooth 0), K = 3: frames 0-1 are
  // written, frame 2 waits in the pipeline (or, one frame at a time, is written) while the read of
  // frame 3 blocks. With the default smoothing (L = 3), K = 8: frames 0-4 are written once frames
  // 3-7 are fitted, and 5-7 wait in the smoother. SIGINT must interrupt that read wherever it
  // happens (capture/pipeline.h: on the front thread) and all K frames must be written.
  const std::string full = slurp(franck_y4m(8));
  const size_t frame_bytes = 6 + 360 * 288 * 3 / 2;
  const size_t header = full.size() - 8 * frame_bytes;
  struct Run {
    const char* threads;
    const char* smooth;  // --smooth L; nullptr: the default
    int frames;
  };
  for (const Run& run : {Run{"2", "0", 3}, Run{"1", "0", 3}, Run{"2", nullptr, 8}}) {
    const char* threads = run.threads;
    TmpDir d;
    int fds[2];
    REQUIRE(pipe(fds) == 0);
    const pid_t pid = fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {
      dup2(fds[0], 0);
      close(fds[0]);
      close(fds[1]);
      const std::string bin = mtc_bin(), mdir = models_dir(), out = d / "o";
      if (!freopen("/dev/null", "w", stderr)) _exit(126);
      if (run.smooth)
        execl(bin.c_str(), bin.c_str(), "capture", "--max-people", "1", "-", "-o", out.c_str(), "--models", mdir.c_str(),
              "--no-hands", "--upper-body", "--threads", threads, "--smooth", run.smooth, (char*)nullptr);
      else
        execl(bin.c_str(), bin.c_str(), "capture", "--max-people", "1", "-", "-o", out.c_str(), "--models", mdir.c_str(),
              "--no-hands", "--upper-body", "--threads", threads, (char*)nullptr);
      _exit(127);
    }
    close(fds[0]);
    const size_t n_bytes = header + size_t(run.frames) * frame_bytes;
    REQUIRE(write(fds[1], full.data(), n_bytes) == ssize_t(n_bytes));
    int status = 0;
    bool ended = false;
    for (int i = 0; i < 2400; ++i) {  // up to 120 s on a loaded machine
      if (waitpid(pid, &status, WNOHANG) == pid) {
        ended = true;
        break;
      }
      if (lines_of(slurp(d / "o/params.jsonl")).size() >= 2) break;
      usleep(50000);
    }
    REQUIRE_FALSE(ended);
    usleep(500000);  // let the last frame reach the blocking read of the next
    kill(pid, SIGINT);
    for (int i = 0; i < 1200 && !ended; ++i) {  // the write end stays open: only the signal ends the read
      if (waitpid(pid, &status, WNOHANG) == pid) ended = true;
      else usleep(50000);
    }
    if (!ended) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
    }
    close(fds[1]);
    REQUIRE_MESSAGE(ended, "--threads " << std::string(threads) << ": still running 60 s after SIGINT");
    REQUIRE(WIFEXITED(status));
    CHECK(WEXITSTATUS(status) == 130);
    int persons = 0;
    CHECK_MESSAGE(check_params(d / "o/params.jsonl", &persons) == run.frames,
                  "--threads " << std::string(threads) << " --smooth " << (run.smooth ? run.smooth : "default"));
    check_glb_valid(d / "o/motion.glb");
  }
}

TEST_CASE("mtc capture: a full disk stops the run with a message naming the file and frame (tmpfs, root only)") {
  if (geteuid() != 0) {
    MESSAGE("skipped: mounting a tmpfs needs root");
    return;
  }
  TmpDir d;
  const std::string mnt = d / "mnt";
  ::mkdir(mnt.c_str(), 0700);
  int rc = 0;
  const std::string m = run_sh("mount -t tmpfs -o size=400k tmpfs '" + mnt + "'", &rc);
  if (rc != 0) {
    MESSAGE("skipped: cannot mount a tmpfs here: " << m);
    return;
  }
  struct Unmount {
    std::string p;
    ~Unmount() { std::system(("umount '" + p + "'").c_str()); }
  } um{mnt};
  const std::string y4m = franck_y4m(60);
  const std::string out = run_sh(mtc_bin() + " capture --max-people 1 '" + y4m + "' -o '" + mnt + "/o' --overlay --quiet --no-hands --upper-body --models '" +
                                     models_dir() + "'",
                                 &rc);
  CHECK(rc == 1);
  CHECK_MESSAGE(out.find("disk full") != std::string::npos, out);
  CHECK_MESSAGE(out.find("frame ") != std::string::npos, out);
  // what was written is valid line by line
  int persons = 0;
  check_params(mnt + "/o/params.jsonl", &persons);
}

TEST_CASE("examples/capture_example.c links libmtc.a and finds the person through the C API") {
  const std::string ex = bin_dir() + "/examples/capture_example";
  REQUIRE_MESSAGE(exists(ex), ex << " is missing: make " << ex << " (make test does)");
  TmpDir d;
  ImageU8 img;
  REQUIRE(io::read_image(mtc_test::asset_path("messi5.jpg"), &img).ok());
  {
    std::ofstream f(d / "m.ppm", std::ios::binary);
    f << "P6\n" << img.width() << " " << img.height() << "\n255\n";
    f.write(reinterpret_cast<const char*>(img.data()), std::streamsize(size_t(img.width()) * img.height() * 3));
  }
  int rc = 0;
  const std::string out = run_sh("'" + ex + "' '" + models_dir() + "' '" + d / "m.ppm" + "' 2", &rc);
  CHECK_MESSAGE(rc == 0, out);
  CHECK_MESSAGE(out.find("frames 2 person 2") != std::string::npos, out);
  CHECK_MESSAGE(out.find("joint wrist_l") != std::string::npos, out);
  // a bad models folder is reported by mtc_create with the file name
  const std::string bad = run_sh("'" + ex + "' '" + d / "nomodels" + "' '" + d / "m.ppm" + "'", &rc);
  CHECK(rc == 1);
  CHECK_MESSAGE(bad.find("nomodels/blazepose-detector-holistic.mtcnet") != std::string::npos, bad);
}

}  // TEST_SUITE

TEST_SUITE("capture") {
TEST_CASE("Blender (Debian blender -b) imports motion.bvh and motion.glb: joints, frames, mesh, morph targets") {
  int rc = 0;
  run_sh("command -v blender", &rc);
  if (rc != 0) {
    // tools/deps.sh blender installs it; without it this check cannot run here
    MESSAGE("skipped: blender is not installed (tools/deps.sh blender)");
    return;
  }
  const int N = 3;
  TmpDir d;
  std::string out = run_sh(mtc_bin() + " capture --max-people 1 '" + franck_y4m(4) + "' --frames 3 -o '" + d.path +
                               "' --upper-body --quiet --no-hands --models '" + models_dir() + "'",
                           &rc);
  REQUIRE_MESSAGE(rc == 0, out);
  out = run_sh("blender -b --factory-startup --python '" + mtc_test::repo_path("tools/blender_import.py") + "' -- '" +
                   d / "motion.bvh" + "' '" + d / "motion.glb" + "'",
               &rc);
  CHECK_MESSAGE(out.find("BVH bones 52 frames " + std::to_string(N) + "\n") != std::string::npos, out);
  CHECK_MESSAGE(out.find("GLB bones 62 meshes 1 ") != std::string::npos, out);
  CHECK_MESSAGE(out.find(" shapekeys 19 ") != std::string::npos, out);  // the driven ARKit names (capture/arkit.h)
}
}  // TEST_SUITE
