// tests/test_harden.cpp — issue 8: hostile headers are refused before anything is sized from
// them. Each file below claims a huge size (20000x20000 PNG/JPEG, a Y4M 20000x20000 stream, an
// AVI claiming 2^31 frames or a 20000x20000 frame, a .mtcnet tensor of 2^48 elements, a .mtcnet
// graph whose activation arena would need 4 GiB). Each is opened from a file in a forked child
// whose address space is capped (RLIMIT_AS) at its current size + kHeadroom: if the code
// allocated what the header claims, the allocation fails and the child reports "out of memory"
// (or dies); the test wants the cap's own message, naming the file. Under ASan (which reserves
// terabytes of shadow memory) RLIMIT_AS cannot be used: there the child runs uncapped and only
// the message is checked.
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <grp.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "capture/capture.h"
#include "capture/outputs.h"
#include "capture/pipeline.h"
#include "core/container.h"
#include "core/json.h"
#include "core/crc32.h"
#include "io/frame_source.h"
#include "io/image_codec.h"
#include "io/avi_writer.h"
#include "io/joints_csv.h"
#include "io/params_jsonl.h"
#include "nn/net.h"
#include "mtc.h"
#include <doctest/doctest.h>
#include "support.h"

namespace {

using namespace mtc;

constexpr size_t kHeadroom = 192u << 20;  // far below any claimed size (the smallest is 1.2 GB)

#ifndef MTC_TEST_ASAN
// Current virtual size of this process in bytes (/proc/self/statm, first field in pages).
size_t vm_bytes() {
  std::ifstream f("/proc/self/statm");
  size_t pages = 0;
  f >> pages;
  return pages * size_t(sysconf(_SC_PAGESIZE));
}
#endif

// Runs FN in a child (address space capped unless ASan); returns FN's message, or a
// description of how the child died.
std::string in_capped_child(const std::function<Status()>& fn, bool* capped) {
  int fd[2];
  REQUIRE(pipe(fd) == 0);
  std::fflush(nullptr);
  const pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    close(fd[0]);
#ifndef MTC_TEST_ASAN
    struct rlimit rl;
    rl.rlim_cur = rl.rlim_max = vm_bytes() + kHeadroom;
    if (setrlimit(RLIMIT_AS, &rl) != 0) _exit(3);
#endif
    const Status s = fn();
    const std::string m = s.ok() ? std::string("OK (accepted)") : s.message();
    if (write(fd[1], m.data(), m.size()) < 0) _exit(4);
    _exit(0);
  }
  close(fd[1]);
  std::string out;
  char buf[4096];
  ssize_t n;
  while ((n = read(fd[0], buf, sizeof buf)) > 0) out.append(buf, size_t(n));
  close(fd[0]);
  int st = 0;
  waitpid(pid, &st, 0);
  if (!WIFEXITED(st) || WEXITSTATUS(st) != 0)
    out += " [child died: " + std::string(WIFSIGNALED(st) ? strsignal(WTERMSIG(st)) : "exit") + "]";
#ifdef MTC_TEST_ASAN
  *capped = false;
#else
  *capped = true;
#endif
  return out;
}

void write_file(const std::string& path, const std::vector<uint8_t>& b) {
  std::ofstream f(path, std::ios::binary);
  f.write(reinterpret_cast<const char*>(b.data()), std::streamsize(b.size()));
}
void put_be32(std::vector<uint8_t>* v, uint32_t x) {
  for (int s = 24; s >= 0; s -= 8) v->push_back(uint8_t(x >> s));
}

// A PNG signature + IHDR (with its CRC) + IEND claiming W x H RGB.
std::vector<uint8_t> png_claiming(uint32_t w, uint32_t h) {
  std::vector<uint8_t> b = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  std::vector<uint8_t> ihdr = {'I', 'H', 'D', 'R'};
  put_be32(&ihdr, w);
  put_be32(&ihdr, h);
  for (uint8_t x : {8, 2, 0, 0, 0}) ihdr.push_back(x);
  put_be32(&b, 13);
  b.insert(b.end(), ihdr.begin(), ihdr.end());
  put_be32(&b, crc32(ihdr.data(), ihdr.size()));
  const uint8_t iend[] = {0, 0, 0, 0, 'I', 'E', 'N', 'D', 0xae, 0x42, 0x60, 0x82};
  b.insert(b.end(), iend, iend + sizeof iend);
  return b;
}

// A baseline JPEG: SOI, a DHT (one code per class/table, enough for the table check), SOF0
// claiming W x H with 3 components, SOS, EOI.
std::vector<uint8_t> jpeg_claiming(uint16_t w, uint16_t h) {
  std::vector<uint8_t> b = {0xff, 0xd8};
  for (uint8_t tc : {0x00, 0x10, 0x01, 0x11}) {  // DC0, AC0, DC1, AC1
    b.insert(b.end(), {0xff, 0xc4, 0x00, 0x14, tc, 1});
    for (int i = 1; i < 16; ++i) b.push_back(0);
    b.push_back(0);  // the one symbol
  }
  b.insert(b.end(), {0xff, 0xc0, 0x00, 0x11, 0x08, uint8_t(h >> 8), uint8_t(h), uint8_t(w >> 8), uint8_t(w), 3,
                     1, 0x22, 0, 2, 0x11, 0, 3, 0x11, 0});
  b.insert(b.end(), {0xff, 0xda, 0x00, 0x0c, 3, 1, 0x00, 2, 0x11, 3, 0x11, 0, 63, 0, 0x00, 0x00, 0xff, 0xd9});
  return b;
}

// A .mtcnet-kind container whose one tensor entry claims DIMS (f32) while the file holds 16 bytes
// of data: serialized by ContainerWriter with shape [4], then the table entry's dims and
// byte_size are patched and the checksum recomputed.
std::vector<uint8_t> net_with_tensor_claiming(uint32_t d0, uint32_t d1, uint32_t d2) {
  ContainerWriter w("NET");
  const float x[4] = {1, 2, 3, 4};
  REQUIRE(w.add("huge", DType::F32, {4, 1, 1}, x, sizeof x).ok());
  w.set_metadata("mtcnet_graph=1\n");
  std::vector<uint8_t> b = w.serialize();
  // table at 64: u16 name_length, "huge", u8 dtype, u8 rank, u32 dims[3], u64 offset, u64 size
  const size_t dims = 64 + 2 + 4 + 2;
  std::memcpy(&b[dims], &d0, 4);
  std::memcpy(&b[dims + 4], &d1, 4);
  std::memcpy(&b[dims + 8], &d2, 4);
  const uint64_t bytes = uint64_t(d0) * d1 * d2 * 4;
  std::memcpy(&b[dims + 12 + 8], &bytes, 8);
  const uint32_t crc = crc32(b.data() + 64, b.size() - 64);
  std::memcpy(&b[56], &crc, 4);
  return b;
}

struct Dir {
  Dir() {
    char t[] = "/tmp/mtc_harden_XXXXXX";
    REQUIRE(mkdtemp(t));
    path = t;
  }
  ~Dir() { std::system(("rm -rf '" + path + "'").c_str()); }
  std::string operator/(const std::string& n) const { return path + "/" + n; }
  std::string path;
};

void expect_refused(const std::string& what, const std::string& file, const std::function<Status()>& fn,
                    const std::string& cap_words) {
  bool capped = false;
  const std::string m = in_capped_child(fn, &capped);
  const std::string ctx = what + (capped ? " (address space capped): " : " (ASan: uncapped): ") + m;
  INFO(ctx);
  CHECK(m.find(file) != std::string::npos);
  CHECK(m.find(cap_words) != std::string::npos);
  CHECK(m.find("out of memory") == std::string::npos);
  CHECK(m.find("child died") == std::string::npos);
}

// The first FRAMES frames of franck.mp4 as a Y4M file in DIR (ffmpeg).
std::string franck_y4m(const std::string& dir, int frames) {
  const std::string out = dir + "/franck" + std::to_string(frames) + ".y4m";
  const std::string mp4 = mtc_test::asset_path("franck.mp4");
  REQUIRE(!mp4.empty());
  const std::string cmd = "ffmpeg -loglevel error -nostdin -y -i '" + mp4 + "' -frames:v " + std::to_string(frames) +
                          " -f yuv4mpegpipe -pix_fmt yuv420p '" + out + "' 2>&1";
  REQUIRE_MESSAGE(std::system(cmd.c_str()) == 0, cmd);
  return out;
}

// franck_y4m(FRAMES) made once per process, in a folder kept until exit (issue-22 tests share it).
std::string shared_franck_y4m(int frames) {
  static std::unique_ptr<Dir> keep;
  static std::map<int, std::string> made;
  if (!keep) {
    keep.reset(new Dir);
    ::chmod(keep->path.c_str(), 0755);  // readable by the unprivileged user of the ulimit -u test
  }
  std::string& p = made[frames];
  if (p.empty()) p = franck_y4m(keep->path, frames);
  return p;
}

std::string models_dir() {
  const std::string p = mtc_test::model_path("blazepose-full.mtcnet");
  return p.substr(0, p.rfind('/'));
}

// The `mtc capture` loop (src/app/cmd_capture.cpp -> capture::run, capture/pipeline.h: frame
// source, Capture::front/back, Outputs::write). Counts heap allocations from the moment frame 1
// is written (frame 0 warms the decoder scratch and the tracker, frame 1 the warm-started fit).
// PIPELINED: as the CLI with --threads 2 (stages 1-2 on their own thread, which helps stage 3's
// pool while idle); then the count covers stages 1-2 of frames 3.., reads of 4.., stage 3 and
// writes of 2..; otherwise one frame at a time on a pool of 2. EXPECTED_FRAMES as cmd_capture
// passes it (0 = a stream of unknown length, e.g. Y4M on stdin).
struct CountFrom1 {
  std::unique_ptr<mtc_test::AllocCounter> ac;
  static void on_frame(void* ctx, const capture::FrameResult& r, const capture::RunStats&) {
    CountFrom1& c = *static_cast<CountFrom1*>(ctx);
    if (r.frame == 1) c.ac.reset(new mtc_test::AllocCounter);
  }
};
uint64_t allocs_per_cli_loop(const std::string& y4m, const std::string& out_dir, int64_t expected_frames, bool overlay,
                             int* frames_done, bool pipelined = true) {
  std::unique_ptr<io::FrameSource> src;
  REQUIRE(io::open_frame_source(y4m, {}, &src).ok());
  capture::CaptureOptions co;
  co.models_dir = models_dir();
  co.video = true;
  ThreadPool pool(2), pool1(1), pool23(1);
  pool23.allow_guests();  // as cmd_capture: the front thread helps stage 3
  capture::Capture cap;
  const Status st = pipelined ? cap.init(co, src->width(), src->height(), &pool1, &pool23)
                              : cap.init(co, src->width(), src->height(), &pool);
  REQUIRE_MESSAGE(st.ok(), st.message());
  capture::OutputOptions oo;
  oo.dir = out_dir;
  oo.overlay = overlay;
  oo.fps = src->fps();
  oo.expected_frames = expected_frames;
  capture::Outputs out;
  REQUIRE(out.open(oo, &cap).ok());
  CountFrom1 counter;
  capture::RunOptions ro;
  ro.pipelined = pipelined;
  ro.pool1 = &pool1;
  ro.pool23 = &pool23;
  ro.on_frame = &CountFrom1::on_frame;
  ro.ctx = &counter;
  capture::RunStats rs;
  capture::run(src.get(), &cap, &out, ro, &rs);
  const uint64_t allocs = counter.ac ? counter.ac->count() : ~uint64_t(0);
  REQUIRE_MESSAGE(rs.fail.ok(), rs.fail.message());
  REQUIRE(out.close().ok());
  *frames_done = int(rs.frames);
  return allocs;
}

std::string slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

using mtc_test::mtc_bin;

// Every line of a params.jsonl parses with core/json and carries consecutive frame indices;
// the file ends with a newline. Returns the line count.
int valid_jsonl_lines(const std::string& path) {
  const std::string text = slurp(path);
  CHECK_MESSAGE((text.empty() || text.back() == '\n'), path << ": the last line is cut");
  int n = 0;
  for (size_t a = 0; a < text.size();) {
    size_t b = text.find('\n', a);
    if (b == std::string::npos) b = text.size();
    Json j;
    const Status st = Json::parse(text.substr(a, b - a), path + ":" + std::to_string(n + 1), &j);
    CHECK_MESSAGE(st.ok(), st.message());
    int64_t f = -1;
    CHECK((j.find("frame") && j.find("frame")->as_int64(&f) && f == n));
    ++n;
    a = b + 1;
  }
  return n;
}

}  // namespace

TEST_SUITE("harden") {

TEST_CASE("SIGKILL mid-run leaves a params.jsonl whose every line parses, and no half-written BVH/GLB") {
  Dir d;
  const std::string y4m = franck_y4m(d.path, 40);
  const std::string out = d / "o";
  // kill at several moments: after 1, 3 and 6 frames are on disk
  for (int after : {1, 3, 6}) {
    const std::string dir = out + std::to_string(after);
    const pid_t pid = fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {
      const std::string bin = mtc_bin(), mdir = models_dir();
      if (!freopen("/dev/null", "w", stderr)) _exit(126);
      execl(bin.c_str(), bin.c_str(), "capture", "--max-people", "1", y4m.c_str(), "-o", dir.c_str(), "--models", mdir.c_str(),
            "--upper-body", "--overlay", (char*)nullptr);
      _exit(127);
    }
    bool ended = false;
    int st = 0;
    for (int i = 0; i < 2400; ++i) {  // up to 120 s on a loaded machine
      if (waitpid(pid, &st, WNOHANG) == pid) {
        ended = true;
        break;
      }
      const std::string t = slurp(dir + "/params.jsonl");
      int lines = 0;
      for (char c : t) lines += c == '\n';
      if (lines >= after) break;
      usleep(50000);
    }
    REQUIRE_FALSE(ended);
    kill(pid, SIGKILL);
    REQUIRE(waitpid(pid, &st, 0) == pid);
    CHECK(WIFSIGNALED(st));
    const int n = valid_jsonl_lines(dir + "/params.jsonl");
    CHECK(n >= after);
    CHECK(n < 40);
    // BVH and GLB are written at close only, atomically: a killed run leaves neither (nor a .tmp)
    struct stat sb;
    for (const char* f : {"/motion.bvh", "/motion.glb", "/motion.bvh.tmp", "/motion.glb.tmp"})
      CHECK_MESSAGE(::stat((dir + f).c_str(), &sb) != 0, dir << f << " exists after SIGKILL");
    // every overlay PNG that exists under its final name is complete (written as .tmp, renamed)
    for (int i = 0; i < n; ++i) {
      char name[64];
      std::snprintf(name, sizeof name, "/overlay/frame_%06d.png", i);
      if (::stat((dir + name).c_str(), &sb) != 0) continue;
      ImageU8 img;
      const Status s = io::read_image(dir + name, &img);
      CHECK_MESSAGE(s.ok(), s.message());
    }
  }
}


TEST_CASE("the mtc capture loop (frame source, capture, params.jsonl/csv/motion writers) allocates nothing per frame") {
  Dir d;
  const int N = 6;
  const std::string y4m = franck_y4m(d.path, N);
  for (int64_t expected : {int64_t(N), int64_t(0)}) {
    for (bool pipelined : {true, false}) {
      int n = 0;
      const uint64_t a = allocs_per_cli_loop(y4m, d / ("o" + std::to_string(expected) + (pipelined ? "p" : "s")),
                                             expected, false, &n, pipelined);
      CHECK(n == N);
      CHECK_MESSAGE(a == 0, a << " heap allocations in frames 2.." << N - 1 << " (expected_frames " << expected
                              << std::string(pipelined ? ", pipelined)" : ", one frame at a time)"));
    }
  }
}

TEST_CASE("Outputs::write of a stream of unknown length: 600 frames (past every small reserve) allocate nothing") {
  Dir d;
  capture::CaptureOptions co;
  co.models_dir = models_dir();
  capture::Capture cap;
  REQUIRE(cap.init(co, 320, 240, nullptr).ok());
  capture::OutputOptions oo;
  oo.dir = d / "o";
  oo.fps = 25;
  oo.expected_frames = 0;
  capture::Outputs out;
  REQUIRE(out.open(oo, &cap).ok());
  ImageU8 frame(320, 240, 3);
  static capture::FrameResult r;
  r.person = true;
  r.num_shape = 2;
  r.t[2] = 3;
  uint64_t allocs = 0;
  const int N = 600;
  for (int i = 0; i < N; ++i) {
    r.frame = i;
    r.theta[1][0] = 0.001 * i;
    std::unique_ptr<mtc_test::AllocCounter> ac;
    if (i >= 2) ac.reset(new mtc_test::AllocCounter);
    REQUIRE(out.write(r, frame).ok());
    if (ac) allocs += ac->count();
  }
  CHECK_MESSAGE(allocs == 0, allocs << " heap allocations in frames 2.." << N - 1);
  REQUIRE(out.close().ok());
  std::ifstream f(d / "o/params.jsonl");
  int lines = 0;
  for (std::string l; std::getline(f, l);) ++lines;
  CHECK(lines == N);
}

TEST_CASE("the mtc capture loop with --overlay (PNG per frame + overlay.avi) allocates nothing per frame") {
  Dir d;
  const int N = 5;
  const std::string y4m = franck_y4m(d.path, N);
  int n = 0;
  const uint64_t a = allocs_per_cli_loop(y4m, d / "ov", N, true, &n);
  CHECK(n == N);
  CHECK_MESSAGE(a == 0, a << " heap allocations in frames 2.." << N - 1 << " with --overlay");
}

TEST_CASE("huge headers are refused before allocation (address space capped at current + 192 MiB)") {
  Dir d;
  // the cap itself works: a real 1.2 GB allocation fails in the child
#ifndef MTC_TEST_ASAN
  {
    bool capped = false;
    const std::string m = in_capped_child(
        [] {
          void* p = std::malloc(size_t(20000) * 20000 * 3);
          const bool got = p != nullptr;
          std::free(p);
          return got ? Status::Error("allocated") : Status::Error("malloc refused");
        },
        &capped);
    REQUIRE_MESSAGE(m == "malloc refused", m);
  }
#endif
  const std::string png = d / "big.png", jpg = d / "big.jpg";
  write_file(png, png_claiming(20000, 20000));
  write_file(jpg, jpeg_claiming(20000, 20000));
  for (const std::string& f : {png, jpg})
    expect_refused("read_image", f, [f] {
      ImageU8 img;
      return io::read_image(f, &img);
    }, "over mtc's limit");
  // a PNG claiming 2^31-1 a side
  const std::string png2 = d / "giant.png";
  write_file(png2, png_claiming(0x7fffffffu, 0x7fffffffu));
  expect_refused("read_image", png2, [png2] {
    ImageU8 img;
    return io::read_image(png2, &img);
  }, "giant.png");
  // Y4M header 20000x20000, also through the frame source (what mtc capture opens)
  const std::string y4m = d / "big.y4m";
  {
    std::ofstream f(y4m, std::ios::binary);
    f << "YUV4MPEG2 W20000 H20000 F25:1 C420jpeg\nFRAME\n";
  }
  expect_refused("open_frame_source", y4m, [y4m] {
    std::unique_ptr<io::FrameSource> src;
    return io::open_frame_source(y4m, {}, &src);
  }, "over mtc's limit");
  // AVI from our writer, patched to claim 2^31 frames (avih dwTotalFrames at byte 48) and a
  // 20000x20000 frame (strf biWidth/biHeight at 176/180, the offsets tests/test_io.cpp uses).
  std::vector<uint8_t> avi;
  {
    io::AviWriter aw;
    REQUIRE(aw.open(d / "a.avi", 16, 16, 25, 70, 2).ok());
    ImageU8 img(16, 16, 3);
    REQUIRE(aw.add(img).ok());
    REQUIRE(aw.add(img).ok());
    REQUIRE(aw.close().ok());
    std::ifstream f(d / "a.avi", std::ios::binary);
    avi.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
    REQUIRE(avi.size() > 200);
  }
  {
    std::vector<uint8_t> a = avi;
    const uint32_t frames = 0x80000000u;
    std::memcpy(&a[48], &frames, 4);
    const std::string p = d / "many.avi";
    write_file(p, a);
    expect_refused("open_frame_source", p, [p] {
      std::unique_ptr<io::FrameSource> src;
      return io::open_frame_source(p, {}, &src);
    }, "claims 2147483648 frames");
  }
  {
    std::vector<uint8_t> a = avi;
    const uint32_t big = 20000;
    std::memcpy(&a[176], &big, 4);
    std::memcpy(&a[180], &big, 4);
    const std::string p = d / "wide.avi";
    write_file(p, a);
    expect_refused("open_frame_source", p, [p] {
      std::unique_ptr<io::FrameSource> src;
      return io::open_frame_source(p, {}, &src);
    }, "over mtc's limit");
  }
  // .mtcnet tensor claiming 2^16 x 2^16 x 2^16 floats (1 PiB) in a 400-byte file
  {
    const std::string p = d / "tensor.mtcnet";
    write_file(p, net_with_tensor_claiming(65536, 65536, 65536));
    expect_refused("Net::load_file", p, [p] {
      nn::Net net;
      return nn::Net::load_file(p, nullptr, &net);
    }, "huge");
  }
  // .mtcnet graph: 20 inputs of [1,4096,4096,3] (192 MiB each, all live at once: a 3.75 GiB
  // arena), no tensors at all
  {
    std::string g = "mtcnet_graph=1\nsource=test\n";
    for (int v = 0; v < 20; ++v) g += "value=" + std::to_string(v) + " shape=1,4096,4096,3\n";
    for (int v = 0; v < 20; ++v) g += "input=" + std::to_string(v) + " name=in" + std::to_string(v) + "\n";
    g += "output=0 name=out node=x\n";
    ContainerWriter w("NET");
    w.set_metadata(g);
    const std::string p = d / "arena.mtcnet";
    REQUIRE(w.write_file(p).ok());
    expect_refused("Net::load_file", p, [p] {
      nn::Net net;
      return nn::Net::load_file(p, nullptr, &net);
    }, "over the limit of 1024 MiB");
  }
}

}  // TEST_SUITE

TEST_SUITE("harden") {

TEST_CASE("/dev/full (any user): the params.jsonl and joints.csv writers report disk full naming the file") {
  io::ParamsWriter pw;
  REQUIRE(pw.open("/dev/full").ok());
  io::FrameParams p;
  p.width = 4;
  p.height = 4;
  Status s = pw.write(p);  // flushed per line: ENOSPC surfaces on the first line
  CHECK_FALSE(s.ok());
  CHECK_MESSAGE(s.message().find("/dev/full: disk full") != std::string::npos, s.message());
  CHECK_FALSE(pw.write(p).ok());  // stays failed
  CHECK_FALSE(pw.close().ok());
  io::JointsCsvWriter cw;
  const float xyz[6] = {0, 0, 1, 0, 0, 1}, uv[4] = {0, 0, 0, 0};
  s = cw.open("/dev/full", {"a", "b"});  // the header line is flushed at open
  if (s.ok()) s = cw.write(0, 0.0, xyz, uv);
  CHECK_FALSE(s.ok());
  CHECK_MESSAGE(s.message().find("/dev/full") != std::string::npos, s.message());
}

TEST_CASE("disk full (tmpfs of 160 KiB, root only): the message names the file, params.jsonl is whole lines, BVH/GLB absent or complete, no .tmp left") {
  if (geteuid() != 0) {
    MESSAGE("skipped: mounting a tmpfs needs root (the /dev/full test below runs for any user)");
    return;
  }
  Dir d;
  const std::string y4m = franck_y4m(d.path, 40);
  const std::string mnt = d / "mnt";
  ::mkdir(mnt.c_str(), 0700);
  const std::string mcmd = "mount -t tmpfs -o size=160k tmpfs '" + mnt + "' 2>&1";
  if (std::system(mcmd.c_str()) != 0) {
    MESSAGE("skipped: cannot mount a tmpfs here");
    return;
  }
  struct Unmount {
    std::string p;
    ~Unmount() { std::system(("umount '" + p + "'").c_str()); }
  } um{mnt};
  const std::string log = d / "log.txt";
  const std::string cmd = "'" + mtc_bin() + "' capture --max-people 1 '" + y4m + "' -o '" + mnt + "/o' --quiet --upper-body --models '" +
                          models_dir() + "' > '" + log + "' 2>&1";
  const int st = std::system(cmd.c_str());
  const std::string msg = slurp(log);
  INFO(msg);
  REQUIRE(WIFEXITED(st));
  CHECK(WEXITSTATUS(st) == 1);
  CHECK(msg.find("disk full") != std::string::npos);
  CHECK(msg.find(mnt + "/o/") != std::string::npos);  // names the file
  const int n = valid_jsonl_lines(mnt + "/o/params.jsonl");
  CHECK(n < 40);
  struct stat sb;
  if (::stat((mnt + "/o/motion.glb").c_str(), &sb) == 0) {  // complete: header length == file size
    const std::string g = slurp(mnt + "/o/motion.glb");
    REQUIRE(g.size() >= 12);
    uint32_t len = 0;
    std::memcpy(&len, g.data() + 8, 4);
    CHECK(g.compare(0, 4, "glTF") == 0);
    CHECK(len == g.size());
  }
  if (::stat((mnt + "/o/motion.bvh").c_str(), &sb) == 0) {
    const std::string b = slurp(mnt + "/o/motion.bvh");
    CHECK(b.find("MOTION") != std::string::npos);
    CHECK(b.back() == '\n');
  }
  for (const char* f : {"/o/motion.bvh.tmp", "/o/motion.glb.tmp"})
    CHECK_MESSAGE(::stat((mnt + f).c_str(), &sb) != 0, f << " left behind");
}

}  // TEST_SUITE

// ---- issue 22: out of memory, lying headers, signals, one writer per folder, messages -------

namespace {

// CMD under bash (ulimit -s/-v/-f/-u are bash builtins); output and exit code as run_sh.
std::string bash(const std::string& cmd, int* rc) {
  std::string q = "'";
  for (char c : cmd) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  q += "'";
  return mtc_test::run_sh("bash -c " + q, rc);
}
std::string q(const std::string& s) { return "'" + s + "'"; }
std::string mtc_capture() { return q(mtc_bin()) + " capture --max-people 1 --models " + q(models_dir()) + " "; }

// Outputs of a capture folder checked whole: every params.jsonl line parses (frames consecutive),
// every joints.csv row has the header's 9 (10 with contacts) fields and each frame its 62 rows, motion.bvh / motion.glb are
// complete (BVH: MOTION, "Frames: N" with N motion lines; GLB: magic, header length = file size,
// its JSON chunk parses) or absent, and no .tmp is left. Returns the params.jsonl line count.
int check_outputs_whole(const std::string& dir, bool want_motion) {
  INFO("folder " << dir);
  const int lines = valid_jsonl_lines(dir + "/params.jsonl");
  const std::string csv = slurp(dir + "/joints.csv");
  CHECK_MESSAGE((csv.empty() || csv.back() == '\n'), "joints.csv: the last row is cut");
  int rows = 0, header_commas = -1;
  for (size_t a = 0; a < csv.size();) {
    size_t b = csv.find('\n', a);
    if (b == std::string::npos) b = csv.size();
    int commas = 0;
    for (size_t i = a; i < b; ++i) commas += csv[i] == ',';
    if (header_commas < 0) {  // 9 fields, or 10 with the world frame's contact column
      header_commas = commas;
      CHECK_MESSAGE((commas == 8 || commas == 9), "joints.csv header has " << commas + 1 << " fields");
    }
    CHECK_MESSAGE(commas == header_commas, "joints.csv row " << rows << " has " << commas + 1 << " fields");
    CHECK(csv.compare(a, b - a, "nan") != 0);
    ++rows;
    a = b + 1;
  }
  if (rows > 0) CHECK((rows - 1) % 62 == 0);  // header + 62 rows per frame with a person
  struct stat sb;
  const bool have_bvh = ::stat((dir + "/motion.bvh").c_str(), &sb) == 0;
  const bool have_glb = ::stat((dir + "/motion.glb").c_str(), &sb) == 0;
  if (want_motion) {
    CHECK_MESSAGE(have_bvh, dir << "/motion.bvh missing");
    CHECK_MESSAGE(have_glb, dir << "/motion.glb missing");
  }
  if (have_bvh) {
    const std::string b = slurp(dir + "/motion.bvh");
    const size_t m = b.find("MOTION\nFrames: ");
    REQUIRE(m != std::string::npos);
    const int frames = std::atoi(b.c_str() + m + 15);
    const size_t ft = b.find("Frame Time:", m);
    REQUIRE(ft != std::string::npos);
    int motion_lines = 0;
    for (size_t i = b.find('\n', ft) + 1; i < b.size(); ++i) motion_lines += b[i] == '\n';
    CHECK(b.back() == '\n');
    CHECK(frames == motion_lines);
    CHECK(frames == lines);
  }
  if (have_glb) {
    const std::string g = slurp(dir + "/motion.glb");
    REQUIRE(g.size() >= 20);
    uint32_t len = 0, jlen = 0;
    std::memcpy(&len, g.data() + 8, 4);
    std::memcpy(&jlen, g.data() + 12, 4);
    CHECK(g.compare(0, 4, "glTF") == 0);
    CHECK(len == g.size());
    REQUIRE(20 + size_t(jlen) <= g.size());
    Json j;
    const Status st = Json::parse(g.substr(20, jlen), dir + "/motion.glb JSON", &j);
    CHECK_MESSAGE(st.ok(), st.message());
  }
  for (const char* f : {"/motion.bvh.tmp", "/motion.glb.tmp", "/params.jsonl.tmp", "/joints.csv.tmp"})
    CHECK_MESSAGE(::stat((dir + f).c_str(), &sb) != 0, dir << f << " left behind");
  return lines;
}

// Starts `mtc capture ARGS -o DIR` (stderr to DIR.err), waits until LINES params.jsonl lines are
// on disk; returns the pid (the run still going), or -1 when it ended first.
pid_t start_capture(const std::vector<std::string>& args, const std::string& dir, int lines) {
  const pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    const std::string bin = mtc_bin(), mdir = models_dir(), err = dir + ".err";
    if (!freopen(err.c_str(), "w", stderr)) _exit(126);
    std::vector<const char*> av = {bin.c_str(), "capture", "--max-people", "1", "--models", mdir.c_str(), "-o", dir.c_str()};
    for (const std::string& a : args) av.push_back(a.c_str());
    av.push_back(nullptr);
    execv(bin.c_str(), const_cast<char* const*>(av.data()));
    _exit(127);
  }
  for (int i = 0; i < 2400; ++i) {  // up to 120 s on a loaded machine
    int st = 0;
    if (waitpid(pid, &st, WNOHANG) == pid) return -1;
    const std::string t = slurp(dir + "/params.jsonl");
    int n = 0;
    for (char c : t) n += c == '\n';
    if (n >= lines) return pid;
    usleep(50000);
  }
  return pid;
}
int wait_exit(pid_t pid) {
  int st = 0;
  REQUIRE(waitpid(pid, &st, 0) == pid);
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

// A W x H 24-bit BMP of a gradient, bottom-up (positive height) or top-down (negative).
std::vector<uint8_t> bmp24(int w, int h, bool top_down, ImageU8* pixels) {
  pixels->reset(w, h, 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) pixels->at(x, y, c) = uint8_t((x * 37 + y * 11 + c * 70) & 255);
  const size_t stride = (size_t(w) * 3 + 3) & ~size_t(3), data = stride * size_t(h);
  std::vector<uint8_t> b(54 + data, 0);
  auto p32 = [&](size_t o, uint32_t v) {
    for (int k = 0; k < 4; ++k) b[o + size_t(k)] = uint8_t(v >> (8 * k));
  };
  b[0] = 'B', b[1] = 'M';
  p32(2, uint32_t(b.size()));
  p32(10, 54);
  p32(14, 40);
  p32(18, uint32_t(w));
  p32(22, uint32_t(top_down ? -h : h));
  b[26] = 1, b[28] = 24;
  p32(34, uint32_t(data));
  for (int y = 0; y < h; ++y) {
    const int row = top_down ? y : h - 1 - y;  // file row index of image row y
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) b[54 + size_t(row) * stride + size_t(x) * 3 + size_t(2 - c)] = pixels->at(x, y, c);
  }
  return b;
}

// A W x H RGB PNG with one IDAT chunk holding DATA (not necessarily a whole zlib stream).
std::vector<uint8_t> png_with_idat(uint32_t w, uint32_t h, const std::vector<uint8_t>& data) {
  std::vector<uint8_t> b = png_claiming(w, h);
  b.resize(b.size() - 12);  // drop IEND
  std::vector<uint8_t> chunk = {'I', 'D', 'A', 'T'};
  chunk.insert(chunk.end(), data.begin(), data.end());
  put_be32(&b, uint32_t(data.size()));
  b.insert(b.end(), chunk.begin(), chunk.end());
  put_be32(&b, crc32(chunk.data(), chunk.size()));
  const uint8_t iend[] = {0, 0, 0, 0, 'I', 'E', 'N', 'D', 0xAE, 0x42, 0x60, 0x82};
  b.insert(b.end(), iend, iend + 12);
  return b;
}

}  // namespace

TEST_SUITE("harden") {

TEST_CASE("issue 22: usage and messages: ulimit -s 256, unknown --body-net / --model exit 2, long messages whole") {
  int rc = 0;
  std::string out = bash("ulimit -s 256; " + q(mtc_bin()) + " capture", &rc);
  CHECK_MESSAGE(rc == 2, out);
  CHECK(out.find("usage: mtc capture") != std::string::npos);
  out = bash(q(mtc_bin()) + " capture x.png -o /tmp/x --body-net huge", &rc);
  CHECK(rc == 2);
  CHECK_MESSAGE(out.find("--body-net huge: expected lite, full or heavy") != std::string::npos, out);
  out = bash(q(mtc_bin()) + " capture x.png -o /tmp/x --model smpl", &rc);
  CHECK(rc == 2);
  CHECK_MESSAGE(out.find("--model smpl: expected body or skeleton") != std::string::npos, out);
  out = bash(q(mtc_bin()) + " capture x.png -o /tmp/x --max-memory 0", &rc);
  CHECK(rc == 2);
  // whole-number options: a fraction and a value out of range, each named, exit 2
  for (const char* bad : {"--max-people 2.5: expected a whole number", "--people-tiles 1.5: expected a whole number",
                          "--vmc-person 1.5: expected a person id (a whole number)",
                          "--smooth 2.5: expected a whole number of frames", "--max-people 9: expected a number in [1, 8]"}) {
    const std::string opt(bad, std::strchr(bad, ':'));
    out = bash(q(mtc_bin()) + " capture x.png -o /tmp/x " + opt, &rc);
    CHECK_MESSAGE(rc == 2, opt);
    CHECK_MESSAGE(out.find(bad) != std::string::npos, out);
  }
  // a message longer than Errorf's 1 KiB buffer keeps its end
  const std::string path(3000, 'p');
  const Status st = Status::Errorf("%s: the reason at the end (%d)", path.c_str(), 42);
  CHECK(st.message().size() == 3000 + std::strlen(": the reason at the end (42)"));
  CHECK(st.message().find("the reason at the end (42)") != std::string::npos);
}

TEST_CASE("issue 22: ulimit -s 256: a real capture runs (no 275 KB stack frame)") {
  Dir d;
  int rc = 0;
  const std::string out =
      bash("ulimit -s 256; " + mtc_capture() + q(mtc_test::asset_path("messi5.jpg")) + " -o " + q(d / "o") + " --quiet", &rc);
  CHECK_MESSAGE(rc == 0, out);
  CHECK(check_outputs_whole(d / "o", true) == 1);
}

TEST_CASE("issue 22: a folder or a FIFO given as a model file is refused at once, by name") {
  Dir d;
  REQUIRE(::mkdir((d / "dir.mtcnet").c_str(), 0755) == 0);
  REQUIRE(::mkfifo((d / "fifo.mtcnet").c_str(), 0644) == 0);
  Container c;
  Status st = Container::open_file(d / "dir.mtcnet", &c);
  CHECK_MESSAGE(st.message().find("dir.mtcnet: is a folder, not a regular file") != std::string::npos, st.message());
  st = Container::open_file(d / "fifo.mtcnet", &c);  // returns: O_NONBLOCK open, then fstat
  CHECK_MESSAGE(st.message().find("fifo.mtcnet: is a FIFO (named pipe), not a regular file") != std::string::npos,
                st.message());
  std::vector<uint8_t> bytes;
  st = io::read_file(d.path, 1 << 20, &bytes);
  CHECK_MESSAGE(st.message().find("is a folder") != std::string::npos, st.message());
  // the CLI: a models folder whose detector is a FIFO ends in a message, not a hang
  const std::string m = d / "models";
  REQUIRE(::mkdir(m.c_str(), 0755) == 0);
  int rc = 0;
  bash("for f in " + q(models_dir()) + "/*; do ln -s \"$f\" " + q(m) + "/; done; rm " + q(m) +
           "/blazepose-detector-holistic.mtcnet; mkfifo " + q(m) + "/blazepose-detector-holistic.mtcnet",
       &rc);
  REQUIRE(rc == 0);
  const std::string out = bash("timeout 60 " + q(mtc_bin()) + " capture --max-people 1 " + q(mtc_test::asset_path("messi5.jpg")) +
                                   " -o " + q(d / "o") + " --models " + q(m),
                               &rc);
  CHECK_MESSAGE(rc == 1, out);
  CHECK_MESSAGE(out.find("blazepose-detector-holistic.mtcnet: is a FIFO") != std::string::npos, out);
}

TEST_CASE("issue 22: frame rates are checked where the header is read (Y4M F, AVI strh rate/scale)") {
  Dir d;
  const std::string y = d / "fast.y4m";
  {
    std::ofstream f(y, std::ios::binary);
    f << "YUV4MPEG2 W16 H16 F20000:1 Cmono\nFRAME\n" << std::string(256, '\x80');
  }
  std::unique_ptr<io::FrameSource> src;
  Status st = io::open_frame_source(y, {}, &src);
  CHECK_MESSAGE(st.message().find("fast.y4m: the Y4M frame rate F20000:1 is 20000 fps, outside 0.001..10000") !=
                    std::string::npos,
                st.message());
  io::FrameSourceOptions fo;
  fo.fps = 25;  // --fps overrides the header: accepted
  CHECK(io::open_frame_source(y, fo, &src).ok());
  // AVI: our writer's file, then strh rate/scale patched
  ImageU8 img(16, 16, 3);
  std::memset(img.data(), 90, img.size());
  io::AviWriter w;
  REQUIRE(w.open(d / "a.avi", 16, 16, 25).ok());
  REQUIRE(w.add(img).ok());
  REQUIRE(w.close().ok());
  const std::string avi = slurp(d / "a.avi");
  const size_t strh = avi.find("strh");
  REQUIRE(strh != std::string::npos);
  for (auto rs : {std::make_pair(12000u, 1u), std::make_pair(1u, 0xFFFFFFFFu)}) {
    std::string b = avi;
    std::memcpy(&b[strh + 8 + 20], &rs.second, 4);  // scale
    std::memcpy(&b[strh + 8 + 24], &rs.first, 4);   // rate
    std::ofstream(d / "b.avi", std::ios::binary) << b;
    st = io::open_frame_source(d / "b.avi", {}, &src);
    INFO("rate " << rs.first << " scale " << rs.second << ": " << st.message());
    CHECK(st.message().find("b.avi: stream 0's frame rate (strh rate") != std::string::npos);
    CHECK(st.message().find("outside 0.001..10000") != std::string::npos);
  }
  // the CLI refuses before any frame: exit 1, no output folder made
  int rc = 0;
  const std::string out = bash(mtc_capture() + q(y) + " -o " + q(d / "o"), &rc);
  CHECK(rc == 1);
  CHECK_MESSAGE(out.find("F20000:1 is 20000 fps") != std::string::npos, out);
  struct stat sb;
  CHECK(::stat((d / "o").c_str(), &sb) != 0);
}

TEST_CASE("issue 22: BMP: top-down rows decode, a truncated BMP is refused") {
  for (bool td : {false, true}) {
    ImageU8 want, got;
    const std::vector<uint8_t> b = bmp24(7, 5, td, &want);
    io::ImageDecoder dec;
    const Status st = dec.decode(b.data(), b.size(), "t.bmp", &got);
    REQUIRE_MESSAGE(st.ok(), st.message());
    REQUIRE(got.width() == 7);
    REQUIRE(got.height() == 5);
    CHECK(std::memcmp(got.data(), want.data(), want.size()) == 0);
    // cut to a third
    const std::vector<uint8_t> cut(b.begin(), b.begin() + long(b.size() / 3));
    const Status sc = dec.decode(cut.data(), cut.size(), "cut.bmp", &got);
    CHECK_MESSAGE(sc.message().find("cut.bmp: truncated BMP: 7x5 at 24 bits per pixel needs 174 bytes") !=
                      std::string::npos,
                  sc.message());
    const std::vector<uint8_t> one_short(b.begin(), b.end() - 1);
    CHECK_FALSE(dec.decode(one_short.data(), one_short.size(), "s.bmp", &got).ok());
  }
  // found by fuzz/fuzz_lies.cpp: stb sizes its output from the header before it refuses these
  ImageU8 px, got;
  io::ImageDecoder dec;
  auto p32 = [](std::vector<uint8_t>* v, size_t o, uint32_t x) {
    for (int k = 0; k < 4; ++k) (*v)[o + size_t(k)] = uint8_t(x >> (8 * k));
  };
  std::vector<uint8_t> b = bmp24(24, 16, false, &px);
  p32(&b, 18, 4096), p32(&b, 22, 4096), p32(&b, 30, 0xda000010u);  // a compression stb reads as rows
  Status st = dec.decode(b.data(), b.size(), "c.bmp", &got);
  CHECK_MESSAGE(st.message().find("c.bmp: truncated BMP: 4096x4096") != std::string::npos, st.message());
  b = bmp24(24, 16, false, &px);
  b[28] = 0x18, b[29] = 0x19;  // 6424 bits per pixel
  st = dec.decode(b.data(), b.size(), "d.bmp", &got);
  CHECK_MESSAGE(st.message().find("d.bmp: corrupt or unsupported BMP (6424 bits per pixel") != std::string::npos,
                st.message());
  b.resize(27);  // the header cut short: stb reads the rest as zeros
  st = dec.decode(b.data(), b.size(), "e.bmp", &got);
  CHECK_MESSAGE((st.message().find("e.bmp: truncated BMP") != std::string::npos ||
                 st.message().find("e.bmp: cannot read the BMP header") != std::string::npos),
                st.message());
}

TEST_CASE("issue 22: headers within the caps that lie about the data are refused before the pixels are sized") {
  // PNG 8192x8192 whose IDAT holds 100 bytes: deflate cannot expand that to 201 MB of rows
  std::vector<uint8_t> z(100, 0);
  std::vector<uint8_t> p = png_with_idat(8192, 8192, z);
  io::ImageDecoder dec;
  ImageU8 img;
  Status st = dec.decode(p.data(), p.size(), "lie.png", &img);
  CHECK_MESSAGE(st.message().find("lie.png: truncated PNG: 8192x8192 needs 201334784 bytes") != std::string::npos,
                st.message());
  // a 304-byte JPEG claiming 16384x4096 (SOF0 patched into a real 16x16 JPEG)
  ImageU8 small(16, 16, 3);
  std::memset(small.data(), 128, small.size());
  std::vector<uint8_t> j;
  REQUIRE(io::encode_jpeg(small, 90, &j).ok());
  for (size_t i = 2; i + 9 < j.size(); ++i)
    if (j[i] == 0xFF && j[i + 1] == 0xC0) {
      j[i + 5] = 4096 >> 8, j[i + 6] = 4096 & 255, j[i + 7] = 16384 >> 8, j[i + 8] = 16384 & 255;
      break;
    }
  st = dec.decode(j.data(), j.size(), "lie.jpg", &img);
  CHECK_MESSAGE(st.message().find("lie.jpg: truncated JPEG: 16384x4096") != std::string::npos, st.message());
  // Y4M claiming 16384x4096 with one FRAME line and no pixels, through the CLI: the stream's
  // truncation is reported after reading what came (no stage-3 plan, no full-frame buffers).
  Dir d;
  int rc = 0;
  const std::string out = bash("printf 'YUV4MPEG2 W16384 H4096 F25:1 Cmono\\nFRAME\\n' | " + mtc_capture() +
                                   "- -o " + q(d / "o") + "; echo rc=$?; grep VmHWM /proc/$$/status >/dev/null",
                               &rc);
  CHECK_MESSAGE(out.find("rc=1") != std::string::npos, out);
  CHECK_MESSAGE(out.find("stdin: frame 0: truncated, the stream ends after 0 of the frame's 67108864 bytes") !=
                    std::string::npos,
                out);
  struct rusage ru;
  REQUIRE(getrusage(RUSAGE_CHILDREN, &ru) == 0);
  MESSAGE("largest child peak RSS so far: " << ru.ru_maxrss / 1024 << " MB");
#ifndef MTC_TEST_ASAN
  CHECK(ru.ru_maxrss < 1500 * 1024);  // was 11.3 GB; every child of this test binary so far counts
#endif
  check_outputs_whole(d / "o", false);
}

TEST_CASE("issue 22: the memory budget: --max-memory and ulimit -v refuse a frame too large, with the numbers") {
  Dir d;
  const std::string img = mtc_test::asset_path("messi5.jpg");
  int rc = 0;
  std::string out = bash(mtc_capture() + q(img) + " -o " + q(d / "o") + " --max-memory 40", &rc);
  CHECK(rc == 1);
  CHECK_MESSAGE(out.find("frames need an estimated") != std::string::npos, out);
  CHECK_MESSAGE(out.find("over the memory budget of 40 MB (--max-memory") != std::string::npos, out);
  struct stat sb;
  CHECK(::stat((d / "o").c_str(), &sb) != 0);  // refused before the outputs exist
  // the default budget admits a 67 Mpx video frame with stage 3 on this machine's RAM (the
  // estimate is checked, nothing is allocated: the header's frame never arrives)
  capture::MemoryEstimate e = capture::estimate_run_memory(8192, 8192, false, true, true, false);
  MESSAGE("67 Mpx video estimate " << e.total() / 1000000 << " MB");
  CHECK(e.total() < 16000ull * 1000000);
#ifndef MTC_TEST_ASAN
  // an 8192x8192 black PNG (196 KB) under ulimit -v 600000: refused by the budget, not SIGABRT
  // (the IDAT holds as many bytes as zlib needs for 8192x8192 zeros; the budget refuses the
  // file from its header, before the data is inflated)
  write_file(d / "big.png", png_with_idat(8192, 8192, std::vector<uint8_t>(196 << 10, 0)));
  out = bash("ulimit -v 600000; " + mtc_capture() + q(d / "big.png") + " -o " + q(d / "o2"), &rc);
  CHECK_MESSAGE(rc == 1, out);
  CHECK_MESSAGE(out.find("8192x8192 frames need an estimated") != std::string::npos, out);
  CHECK_MESSAGE(out.find("ulimit -v") != std::string::npos, out);
#endif
}

TEST_CASE("issue 22: out of memory and thread limits end the run with a message, exit 1, never SIGABRT") {
#ifdef MTC_TEST_ASAN
  MESSAGE("not run under ASan (RLIMIT_AS cannot be used with its shadow memory)");
#else
  Dir d;
  const std::string y = shared_franck_y4m(4);
  int rc = 0;
  // a small video under ulimit -v 100000: whatever cannot be had is named, nothing aborts
  std::string out = bash("ulimit -v 100000; " + mtc_capture() + q(y) + " -o " + q(d / "o") + " --quiet", &rc);
  CHECK_MESSAGE(rc == 1, out);
  CHECK_MESSAGE((out.find("out of memory") != std::string::npos || out.find("memory budget") != std::string::npos ||
                 out.find("cannot start") != std::string::npos),
                out);
  // the C API under a capped address space, in a fresh process (examples/capture_example.c: a
  // forked child of this test binary would reuse the heap earlier cases freed, so a cap relative
  // to its size need not bite): mtc_create returns NULL with a message naming out of memory
  {
    const std::string ex = mtc_bin().substr(0, mtc_bin().rfind('/')) + "/examples/capture_example";
    REQUIRE_MESSAGE(access(ex.c_str(), X_OK) == 0, ex << " is missing (make test builds it)");
    const std::string ppm = d / "frame.ppm";
    {
      std::ofstream f(ppm, std::ios::binary);
      f << "P6\n640 480\n255\n" << std::string(640 * 480 * 3, '\0');
    }
    int erc = 0;
    const std::string eout = bash("ulimit -v 60000; " + q(ex) + " " + q(models_dir()) + " " + q(ppm), &erc);
    INFO(eout);
    CHECK(erc == 1);  // not 134 (abort) or 139
    CHECK(eout.find("mtc_create") != std::string::npos);
    CHECK(eout.find("out of memory") != std::string::npos);
  }
  // --threads 2 with no thread to be had (an unprivileged user under ulimit -u 1): exit 1, message.
  // The user (uid 65534) must reach the binary, the models and the input: every folder above them
  // searchable by others (a checkout inside a mode-0700 folder, such as mktemp -d's, is not).
  auto others_reach = [](const std::string& path) {
    struct stat st;
    for (std::string p = path; !p.empty() && p != "/"; p = p.substr(0, p.rfind('/'))) {
      if (::stat(p.c_str(), &st) != 0) return false;
      if (S_ISDIR(st.st_mode) ? !(st.st_mode & S_IXOTH) : !(st.st_mode & S_IROTH)) return false;
      if (p.rfind('/') == std::string::npos) break;
    }
    return true;
  };
  const bool reachable = others_reach(mtc_bin()) && others_reach(models_dir() + "/body.mtcmodel") && others_reach(y);
  if (geteuid() == 0 && !reachable) {
    MESSAGE("ulimit -u part not run: uid 65534 cannot reach " << mtc_bin() << ", " << models_dir() << " or " << y
                                                               << " (a folder above them is not searchable by others)");
  } else if (geteuid() == 0) {
    REQUIRE(::chmod(d.path.c_str(), 0777) == 0);
    // one frame at a time: the pool's worker cannot start; pipelined: the front thread cannot
    for (const char* mode : {"off", "share"}) {
      const std::string err = d / ("threads_" + std::string(mode) + ".err"), dir = d / ("t_" + std::string(mode));
      const pid_t pid = fork();
      REQUIRE(pid >= 0);
      if (pid == 0) {
        const std::string bin = mtc_bin(), mdir = models_dir();
        if (!freopen(err.c_str(), "w", stderr)) _exit(126);
        struct rlimit rl;
        rl.rlim_cur = rl.rlim_max = 1;
        if (setgroups(0, nullptr) != 0 || setgid(65534) != 0 || setuid(65534) != 0 || setrlimit(RLIMIT_NPROC, &rl) != 0)
          _exit(125);
        execl(bin.c_str(), bin.c_str(), "capture", "--max-people", "1", y.c_str(), "-o", dir.c_str(), "--models", mdir.c_str(), "--threads",
              "2", "--pipeline", mode, "--quiet", (char*)nullptr);
        _exit(127);
      }
      const int trc = wait_exit(pid);
      const std::string e = slurp(err);
      INFO("--pipeline " << std::string(mode) << ": " << e);
      CHECK(trc == 1);
      if (std::string(mode) == "off")
        CHECK(e.find("--threads 2: cannot start worker thread 2 of a pool of 2: Resource temporarily unavailable") !=
              std::string::npos);
      else
        CHECK(e.find("cannot start the pipeline's front thread: Resource temporarily unavailable") != std::string::npos);
    }
  } else {
    MESSAGE("ulimit -u part needs root (to run as an unprivileged user)");
  }
#endif
}

TEST_CASE("issue 22: SIGHUP and SIGXCPU stop the run like SIGINT: exit 130, every file whole") {
  Dir d;
  const std::string y = shared_franck_y4m(40);
  for (int sig : {SIGHUP, SIGXCPU}) {
    const std::string dir = d / ("s" + std::to_string(sig));
    const pid_t pid = start_capture({y, "--upper-body", "--no-track"}, dir, 2);
    REQUIRE(pid > 0);
    kill(pid, sig);
    const int rc = wait_exit(pid);
    INFO("signal " << sig << ": " << slurp(dir + ".err"));
    CHECK(rc == 130);
    const int n = check_outputs_whole(dir, true);
    CHECK(n >= 2);
    CHECK(n < 40);
  }
}

TEST_CASE("issue 22: stderr a closed pipe (SIGPIPE) does not lose the capture; ulimit -f (SIGXFSZ) leaves whole files") {
  Dir d;
  const std::string y = shared_franck_y4m(4);
  int rc = 0;
  std::string out = bash(mtc_capture() + q(y) + " -o " + q(d / "p") + " --no-track 2>&1 | head -c 20 >/dev/null; "
                         "echo \"rc=${PIPESTATUS[0]}\"",
                         &rc);
  CHECK_MESSAGE(out.find("rc=0") != std::string::npos, out);
  CHECK(check_outputs_whole(d / "p", true) == 4);
  // ulimit -f 160 (KiB): params.jsonl outgrows it; the write fails, exit 1, files whole
  out = bash("ulimit -f 160; " + mtc_capture() + q(y) + " -o " + q(d / "f") + " --no-track --obj; echo rc=$?", &rc);
  CHECK_MESSAGE(out.find("rc=1") != std::string::npos, out);
  CHECK_MESSAGE(out.find("file size limit reached") != std::string::npos, out);
  check_outputs_whole(d / "f", false);
}

TEST_CASE("issue 22: one writer per output folder; a rerun removes the earlier run's outputs") {
  Dir d;
  const std::string y = shared_franck_y4m(40);
  const std::string dir = d / "o";
  const pid_t pid = start_capture({y, "--upper-body", "--no-track", "--obj"}, dir, 1);
  REQUIRE(pid > 0);
  int rc = 0;
  std::string out = bash(mtc_capture() + q(y) + " -o " + q(dir) + " --no-track", &rc);
  CHECK(rc == 1);
  CHECK_MESSAGE(out.find("another mtc (pid " + std::to_string(pid) + ") is writing into this folder") !=
                    std::string::npos,
                out);
  kill(pid, SIGINT);
  CHECK(wait_exit(pid) == 130);
  const int n1 = check_outputs_whole(dir, true);
  CHECK(n1 >= 1);
  struct stat sb;
  CHECK(::stat((dir + "/obj/frame_000000.obj").c_str(), &sb) == 0);
  // a rerun with 2 frames and no --obj: the first run's OBJs and motion are gone, not mixed in
  REQUIRE(::mkdir((dir + "/mine").c_str(), 0755) == 0);  // not an mtc output: left alone
  out = bash(mtc_capture() + q(y) + " -o " + q(dir) + " --no-track --frames 2 --quiet", &rc);
  CHECK_MESSAGE(rc == 0, out);
  CHECK(check_outputs_whole(dir, true) == 2);
  CHECK(::stat((dir + "/obj/frame_000000.obj").c_str(), &sb) != 0);
  CHECK(::stat((dir + "/mine").c_str(), &sb) == 0);
  CHECK(::stat((dir + "/.mtc.lock").c_str(), &sb) != 0);  // removed by the run that held it
}

TEST_CASE("issue 22: joints.csv writes a joint with no projection (behind the camera) as empty fields") {
  Dir d;
  io::JointsCsvWriter w;
  REQUIRE(w.open(d / "j.csv", {"a", "b"}).ok());
  const float xyz[6] = {0.1f, 0.2f, 1.5f, 0.f, 0.f, -0.5f};
  const float uv[4] = {10.f, 20.f, NAN, NAN};
  REQUIRE(w.write(0, 0.0, xyz, uv).ok());
  REQUIRE(w.close().ok());
  const std::string t = slurp(d / "j.csv");
  CHECK(t.find("nan") == std::string::npos);
  CHECK_MESSAGE(t.find("0,0,1,b,0,0,-0.5,,\n") != std::string::npos, t);
}

}  // TEST_SUITE

// ---- make EMBED=1 (issue 7): run by `make test-embed`, which builds build-embed/ and sets
// MTC_EMBED_BIN; a plain run of the suite without it says so and checks nothing here.
namespace {
std::string embed_bin_dir() {
  const char* e = std::getenv("MTC_EMBED_BIN");
  return e ? e : "";
}
int run_in(const std::string& cwd, const std::string& cmd, std::string* out) {
  const std::string full = "cd '" + cwd + "' && " + cmd + " > '" + cwd + "/.out' 2>&1";
  const int st = std::system(full.c_str());
  *out = slurp(cwd + "/.out");
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128;
}
// Lines of an strace -e trace=%file log that name a model file or a models folder.
std::string model_file_accesses(const std::string& trace) {
  std::string bad;
  std::istringstream in(slurp(trace));
  for (std::string l; std::getline(in, l);)
    if (l.find(".mtcnet") != std::string::npos || l.find(".mtcmodel") != std::string::npos ||
        l.find("models") != std::string::npos)
      bad += l + "\n";
  return bad;
}
}  // namespace

TEST_SUITE("embed") {

TEST_CASE("EMBED=1: build-embed/mtc capture runs from an empty folder with no models/, opens no model file, same params as the file build") {
  const std::string eb = embed_bin_dir();
  if (eb.empty()) {
    MESSAGE("not run: MTC_EMBED_BIN is unset (make test-embed builds build-embed/ and runs this suite)");
    return;
  }
  Dir d;  // empty cwd: no models/ anywhere below it
  const std::string img = mtc_test::asset_path("messi5.jpg");
  std::string out;
  int rc = run_in(d.path, "strace -f -qq -e trace=%file -o trace.txt '" + eb + "/mtc' capture --max-people 1 '" + img + "' -o out --quiet", &out);
  REQUIRE_MESSAGE(rc == 0, out);
  CHECK_MESSAGE(out.find("1 frames, 1 with a person") != std::string::npos, out);
  const std::string bad = model_file_accesses(d / "trace.txt");
  CHECK_MESSAGE(bad.empty(), "model files touched:\n" << bad);
  CHECK(slurp(d / "trace.txt").find("messi5.jpg") != std::string::npos);  // strace did see file calls
  // the linked-in weights are the same bytes as models/: params.jsonl is identical
  rc = run_in(d.path, "'" + mtc_bin() + "' capture --max-people 1 '" + img + "' -o ref --quiet --models '" + models_dir() + "'", &out);
  REQUIRE_MESSAGE(rc == 0, out);
  const std::string a = slurp(d / "out/params.jsonl"), b = slurp(d / "ref/params.jsonl");
  CHECK(!a.empty());
  CHECK_MESSAGE(a == b, "embedded and file weights give different params.jsonl");
  // a models folder that does not exist is still an error naming the file (explicit --models)
  rc = run_in(d.path, "'" + eb + "/mtc' capture --max-people 1 '" + img + "' -o o2 --quiet --models nowhere", &out);
  CHECK(rc == 1);
  CHECK_MESSAGE(out.find("nowhere/blazepose-detector-holistic.mtcnet") != std::string::npos, out);
}

TEST_CASE("EMBED=1 NETS=lite: build-embed-lite/mtc capture --body-net lite --no-hands --no-face runs with no model file; other nets are refused by name") {
  const char* e = std::getenv("MTC_EMBED_LITE_BIN");
  if (!e || !*e) {
    MESSAGE("not run: MTC_EMBED_LITE_BIN is unset (make test-embed builds build-embed-lite/)");
    return;
  }
  const std::string eb = e;
  Dir d;
  const std::string img = mtc_test::asset_path("messi5.jpg");
  std::string out;
  int rc = run_in(d.path, "strace -f -qq -e trace=%file -o trace.txt '" + eb +
                              "/mtc' capture --max-people 1 '" + img + "' -o out --quiet --body-net lite --no-hands --no-face", &out);
  REQUIRE_MESSAGE(rc == 0, out);
  CHECK_MESSAGE(out.find("1 frames, 1 with a person") != std::string::npos, out);
  const std::string bad = model_file_accesses(d / "trace.txt");
  CHECK_MESSAGE(bad.empty(), "model files touched:\n" << bad);
  const std::string params = slurp(d / "out/params.jsonl");
  CHECK(std::count(params.begin(), params.end(), '\n') == 1);
  // The same command with the file build and models/: the same params (the same weights).
  rc = run_in(d.path, "'" + mtc_bin() + "' capture --max-people 1 '" + img + "' -o ref --quiet --body-net lite --no-hands --no-face --models '" +
                          models_dir() + "'", &out);
  REQUIRE_MESSAGE(rc == 0, out);
  CHECK_MESSAGE(params == slurp(d / "ref/params.jsonl"), "embedded lite and file weights give different params.jsonl");
  // The full body net is not linked in: the default capture stops with a message naming it.
  rc = run_in(d.path, "'" + eb + "/mtc' capture '" + img + "' -o o2 --quiet", &out);
  CHECK(rc == 1);
  CHECK_MESSAGE(out.find("blazepose-full") != std::string::npos, out);
}

TEST_CASE("EMBED=1: examples/capture_example links the embed library and runs through the C API with no file access for weights") {
  const std::string eb = embed_bin_dir();
  if (eb.empty()) {
    MESSAGE("not run: MTC_EMBED_BIN is unset (make test-embed)");
    return;
  }
  const std::string ex = eb + "/examples/capture_example";
  struct stat sb;
  REQUIRE_MESSAGE(::stat(ex.c_str(), &sb) == 0, ex << " missing (make test-embed builds it)");
  Dir d;
  ImageU8 img;
  REQUIRE(io::read_image(mtc_test::asset_path("messi5.jpg"), &img).ok());
  {
    std::ofstream f(d / "m.ppm", std::ios::binary);
    f << "P6\n" << img.width() << " " << img.height() << "\n255\n";
    f.write(reinterpret_cast<const char*>(img.data()), std::streamsize(size_t(img.width()) * img.height() * 3));
  }
  std::string out;
  const int rc = run_in(d.path, "strace -f -qq -e trace=%file -o trace.txt '" + ex + "' embedded: m.ppm 2", &out);
  CHECK_MESSAGE(rc == 0, out);
  CHECK_MESSAGE(out.find("frames 2 person 2") != std::string::npos, out);
  const std::string bad = model_file_accesses(d / "trace.txt");
  CHECK_MESSAGE(bad.empty(), "model files touched:\n" << bad);
}

}  // TEST_SUITE
