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
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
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
#include <doctest/doctest.h>
#include "support.h"

#if defined(__SANITIZE_ADDRESS__)
#define MTC_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define MTC_TEST_ASAN 1
#endif
#endif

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

std::string mtc_bin() {
  char buf[4096];
  const ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
  REQUIRE(n > 0);
  std::string s(buf, size_t(n));
  return s.substr(0, s.rfind('/')) + "/mtc";
}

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
      execl(bin.c_str(), bin.c_str(), "capture", y4m.c_str(), "-o", dir.c_str(), "--models", mdir.c_str(),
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
  const std::string cmd = "'" + mtc_bin() + "' capture '" + y4m + "' -o '" + mnt + "/o' --quiet --upper-body --models '" +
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
  int rc = run_in(d.path, "strace -f -qq -e trace=%file -o trace.txt '" + eb + "/mtc' capture '" + img + "' -o out --quiet", &out);
  REQUIRE_MESSAGE(rc == 0, out);
  CHECK_MESSAGE(out.find("1 frames, 1 with a person") != std::string::npos, out);
  const std::string bad = model_file_accesses(d / "trace.txt");
  CHECK_MESSAGE(bad.empty(), "model files touched:\n" << bad);
  CHECK(slurp(d / "trace.txt").find("messi5.jpg") != std::string::npos);  // strace did see file calls
  // the linked-in weights are the same bytes as models/: params.jsonl is identical
  rc = run_in(d.path, "'" + mtc_bin() + "' capture '" + img + "' -o ref --quiet --models '" + models_dir() + "'", &out);
  REQUIRE_MESSAGE(rc == 0, out);
  const std::string a = slurp(d / "out/params.jsonl"), b = slurp(d / "ref/params.jsonl");
  CHECK(!a.empty());
  CHECK_MESSAGE(a == b, "embedded and file weights give different params.jsonl");
  // a models folder that does not exist is still an error naming the file (explicit --models)
  rc = run_in(d.path, "'" + eb + "/mtc' capture '" + img + "' -o o2 --quiet --models nowhere", &out);
  CHECK(rc == 1);
  CHECK_MESSAGE(out.find("nowhere/blazepose-detector-holistic.mtcnet") != std::string::npos, out);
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
