// Tests of src/io: image codecs, frame sources (image, folder, Y4M, MJPEG AVI), writers (PNG,
// JPEG, AVI, params.jsonl, joints.csv, OBJ, BVH, glTF), limits, truncated/corrupt inputs and a
// full disk. Independent references: stb's decode of the same PNG (Y4M colour), ffmpeg/ffprobe
// (AVI both ways, Y4M encoding), the Khronos glTF validator (npm gltf-validator), node's
// JSON.parse (params.jsonl), an analytic recomposition of the BVH Euler angles.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <sys/stat.h>
#include <unistd.h>
#include <vector>

#include "core/crc32.h"
#include "core/prng.h"
#include "io/avi_writer.h"
#include "io/bvh_writer.h"
#include "io/desc.h"
#include "io/file.h"
#include "io/frame_source.h"
#include "io/gltf_writer.h"
#include "io/image_codec.h"
#include "io/yuv_rgb.h"
#include "io/joints_csv.h"
#include "io/obj_writer.h"
#include "io/params_jsonl.h"
#include "io/text.h"
#include "support.h"

#define STBI_WRITE_NO_STDIO
#include <stb_image_write.h>  // declarations; compiled in src/io/stb_impl.cpp (BMP fixtures)

using namespace mtc;

namespace {

// ------------------------------------------------------------------------ tolerances (named)
// Y4M 4:4:4 vs stb's decode of the same PNG: ffmpeg rounds Y, U, V to integers (±0.5 level
// each); through the BT.601 limited-range matrix that is at most 1.164*0.5 + 2.017*0.5 = 1.6
// levels on B, plus our own final rounding (0.5): 2.1, so no pixel may differ by more than 3.
constexpr int kY4m444MaxDiff = 3;
// JPEG frames decoded by stb and by ffmpeg differ by IDCT and chroma upsampling only.
constexpr double kJpegDecoderMeanDiff = 2.0;
// Our MJPEG AVI at quality 90 against the frames that went in.
constexpr double kAviQ90MeanDiff = 3.0;

struct TempDir {
  TempDir() {
    char tmpl[] = "/tmp/mtc_io_XXXXXX";
    const char* p = mkdtemp(tmpl);
    REQUIRE(p != nullptr);
    path = p;
  }
  ~TempDir() { std::system(("rm -rf '" + path + "'").c_str()); }
  std::string operator/(const std::string& name) const { return path + "/" + name; }
  std::string path;
};

using mtc_test::run_sh;

std::vector<uint8_t> slurp(const std::string& path) {
  std::vector<uint8_t> v;
  REQUIRE_MESSAGE(io::read_file(path, 1ull << 30, &v).ok(), path);
  return v;
}

bool exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0;
}

ImageU8 seeded_image(int w, int h, int c, uint64_t seed) {
  ImageU8 img(w, h, c);
  Prng r(seed);
  for (size_t i = 0; i < img.size(); ++i) img.data()[i] = uint8_t(r.next_u64() >> 56);
  return img;
}

// A smooth image (compresses well, JPEG-friendly) with FRAME encoded in its top-left block.
ImageU8 smooth_image(int w, int h, int frame) {
  ImageU8 img(w, h, 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      img.at(x, y, 0) = uint8_t((x * 255) / (w > 1 ? w - 1 : 1));
      img.at(x, y, 1) = uint8_t((y * 255) / (h > 1 ? h - 1 : 1));
      img.at(x, y, 2) = uint8_t((frame * 40 + 30) & 255);
    }
  return img;
}

double mean_abs_diff(const ImageU8& a, const uint8_t* b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += std::abs(int(a.data()[i]) - int(b[i]));
  return s / double(a.size());
}
int max_abs_diff(const ImageU8& a, const uint8_t* b) {
  int m = 0;
  for (size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(int(a.data()[i]) - int(b[i])));
  return m;
}

// Reads every frame; returns the status that ended the loop (ok at a clean end).
Status read_all(io::FrameSource* src, std::vector<ImageU8>* frames, int limit = 1000) {
  for (int i = 0; i < limit; ++i) {
    ImageU8 f;
    bool end = false;
    Status s = src->next(&f, &end);
    if (!s.ok()) return s;
    if (end) return Status::Ok();
    frames->push_back(std::move(f));
  }
  return Status::Ok();
}

void put32be(std::vector<uint8_t>* v, uint32_t x) {
  for (int i = 3; i >= 0; --i) v->push_back(uint8_t(x >> (8 * i)));
}
void put32le(std::vector<uint8_t>* v, uint32_t x) {
  for (int i = 0; i < 4; ++i) v->push_back(uint8_t(x >> (8 * i)));
}

// A PNG that has only a (valid, CRC-checked) IHDR claiming W x H, then IEND.
std::vector<uint8_t> png_header_only(uint32_t w, uint32_t h) {
  std::vector<uint8_t> v = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  std::vector<uint8_t> ihdr = {'I', 'H', 'D', 'R'};
  put32be(&ihdr, w);
  put32be(&ihdr, h);
  ihdr.insert(ihdr.end(), {8, 2, 0, 0, 0});
  put32be(&v, 13);
  v.insert(v.end(), ihdr.begin(), ihdr.end());
  put32be(&v, crc32(ihdr.data(), ihdr.size()));
  put32be(&v, 0);
  const uint8_t iend[4] = {'I', 'E', 'N', 'D'};
  v.insert(v.end(), iend, iend + 4);
  put32be(&v, crc32(iend, 4));
  return v;
}

std::vector<uint8_t> jpeg_header_only(uint16_t w, uint16_t h) {
  std::vector<uint8_t> v = {0xFF, 0xD8, 0xFF, 0xC0, 0x00, 0x11, 8};
  v.push_back(uint8_t(h >> 8));
  v.push_back(uint8_t(h));
  v.push_back(uint8_t(w >> 8));
  v.push_back(uint8_t(w));
  v.insert(v.end(), {3, 1, 0x22, 0, 2, 0x11, 1, 3, 0x11, 1});
  return v;
}

std::vector<uint8_t> bmp_header_only(int32_t w, int32_t h) {
  std::vector<uint8_t> v = {'B', 'M'};
  put32le(&v, 54);
  put32le(&v, 0);
  put32le(&v, 54);
  put32le(&v, 40);
  put32le(&v, uint32_t(w));
  put32le(&v, uint32_t(h));
  v.push_back(1);
  v.push_back(0);
  v.push_back(24);
  v.push_back(0);
  for (int i = 0; i < 6; ++i) put32le(&v, 0);
  return v;
}

void sink_vec(void* ctx, void* data, int size) {
  auto* v = static_cast<std::vector<uint8_t>*>(ctx);
  v->insert(v->end(), static_cast<uint8_t*>(data), static_cast<uint8_t*>(data) + size);
}

std::vector<uint8_t> encode_bmp(const ImageU8& img) {
  std::vector<uint8_t> v;
  REQUIRE(stbi_write_bmp_to_func(sink_vec, &v, img.width(), img.height(), img.channels(), img.data()) != 0);
  return v;
}

// A Y4M stream of N frames of a W x H 4:2:0 picture with seeded planes.
std::vector<uint8_t> make_y4m(int w, int h, int n, uint64_t seed) {
  std::string hdr = "YUV4MPEG2 W" + std::to_string(w) + " H" + std::to_string(h) + " F25:1 Ip A1:1 C420jpeg\n";
  std::vector<uint8_t> v(hdr.begin(), hdr.end());
  Prng r(seed);
  const size_t fb = size_t(w) * h + 2 * size_t((w + 1) / 2) * ((h + 1) / 2);
  for (int f = 0; f < n; ++f) {
    const char* fr = "FRAME\n";
    v.insert(v.end(), fr, fr + 6);
    for (size_t i = 0; i < fb; ++i) v.push_back(uint8_t(r.next_u64() >> 56));
  }
  return v;
}

std::vector<uint8_t> make_avi(const std::string& path, int w, int h, int n) {
  io::AviWriter aw;
  REQUIRE(aw.open(path, w, h, 25, 90, n).ok());
  for (int f = 0; f < n; ++f) REQUIRE(aw.add(smooth_image(w, h, f)).ok());
  REQUIRE(aw.close().ok());
  return slurp(path);
}

std::string validator_script() {
  const std::string mod = mtc_test::repo_path("tools/validate_gltf/node_modules/gltf-validator/package.json");
  if (!exists(mod)) {
    FAIL_CHECK("the Khronos glTF validator is not installed: run `make " << "tools/validate_gltf/node_modules/"
                                                                            "gltf-validator/package.json` (make test does)");
    return "";
  }
  return mtc_test::repo_path("tools/validate_gltf/validate.js");
}

// A 3-joint tessellated cylinder (1 m tall along +y) with UVs, normals, linear-blend skin
// weights, two morph targets, and a 12-frame bending animation.
struct TestRig {
  io::SkeletonDesc skel;
  io::SkinnedMeshDesc mesh;
  io::MotionFrames motion;
};
TestRig make_rig(int frames) {
  TestRig r;
  r.skel.names = {"root", "mid", "tip"};
  r.skel.parents = {-1, 0, 1};
  r.skel.offsets = {0, 0.1f, 0, 0, 0.5f, 0, 0, 0.5f, 0};
  const int rings = 9, seg = 12;
  for (int i = 0; i < rings; ++i) {
    const float y = 0.1f + 1.0f * float(i) / float(rings - 1);
    for (int k = 0; k < seg; ++k) {
      const float a = 2 * 3.14159265f * float(k) / float(seg);
      const float x = 0.1f * std::cos(a), z = 0.1f * std::sin(a);
      r.mesh.positions.insert(r.mesh.positions.end(), {x, y, z});
      r.mesh.normals.insert(r.mesh.normals.end(), {std::cos(a) * 2, 0, std::sin(a) * 2});  // not unit on purpose
      r.mesh.uvs.insert(r.mesh.uvs.end(), {float(k) / float(seg), float(i) / float(rings - 1)});
      const float h = (y - 0.1f) / 1.0f * 2;  // 0..2 along the joints
      const int j0 = std::min(int(h), 1);
      const float t = std::min(std::max(h - float(j0), 0.f), 1.f);
      r.mesh.joints.insert(r.mesh.joints.end(), {uint16_t(j0), uint16_t(j0 + 1), 0, 0});
      r.mesh.weights.insert(r.mesh.weights.end(), {1 - t, t, 0, 0});
    }
  }
  for (int i = 0; i + 1 < rings; ++i)
    for (int k = 0; k < seg; ++k) {
      const uint32_t a = uint32_t(i * seg + k), b = uint32_t(i * seg + (k + 1) % seg);
      const uint32_t c = a + uint32_t(seg), d = b + uint32_t(seg);
      r.mesh.triangles.insert(r.mesh.triangles.end(), {a, c, b, b, c, d});
    }
  const size_t V = r.mesh.positions.size() / 3;
  r.mesh.morph_names = {"bulge", "squash"};
  r.mesh.morph_deltas.assign(2, std::vector<float>(3 * V, 0.f));
  for (size_t v = 0; v < V; ++v) {
    r.mesh.morph_deltas[0][3 * v] = 0.05f * r.mesh.positions[3 * v] * 10;
    r.mesh.morph_deltas[1][3 * v + 1] = -0.1f * r.mesh.positions[3 * v + 1];
  }
  r.motion.frame_count = frames;
  r.motion.joint_count = 3;
  r.motion.fps = 30;
  r.motion.morph_count = 2;
  for (int f = 0; f < frames; ++f) {
    const float s = float(f) / float(std::max(frames - 1, 1));
    const float rot[9] = {0.1f * s, 0.2f, -0.3f * s, 0, 0, 0.8f * s, 0.5f * s, -0.4f, 0.2f};
    r.motion.rotations.insert(r.motion.rotations.end(), rot, rot + 9);
    r.motion.root_translation.insert(r.motion.root_translation.end(), {0.2f * s, 0.1f, -0.05f * s});
    r.motion.morph_weights.insert(r.motion.morph_weights.end(), {s, 1 - s});
  }
  return r;
}

void matmul3(const double A[9], const double B[9], double C[9]) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) C[3 * r + c] = A[3 * r] * B[c] + A[3 * r + 1] * B[3 + c] + A[3 * r + 2] * B[6 + c];
}

}  // namespace

TEST_SUITE("io") {

TEST_CASE("natural sort orders numbered frames by value") {
  std::vector<std::string> v = {"frame10.png", "frame2.png", "frame1.png", "Frame3.png", "frame02.png", "a.png",
                                "frame1b.png", "frame100.png", "frame9.png"};
  std::sort(v.begin(), v.end(), io::natural_less);
  const std::vector<std::string> want = {"a.png",      "frame1.png", "frame1b.png", "frame02.png", "frame2.png",
                                         "Frame3.png", "frame9.png", "frame10.png", "frame100.png"};
  CHECK(v == want);
  CHECK(io::natural_less("frame2", "frame10"));
  CHECK_FALSE(io::natural_less("frame10", "frame2"));
  CHECK(io::natural_less("x99999999999999999999998", "x99999999999999999999999"));  // longer than u64
  CHECK_FALSE(io::natural_less("same", "same"));
}

TEST_CASE("PNG round trip is exact; JPEG close; BMP, grey and 1x1 images decode") {
  TempDir d;
  const ImageU8 img = seeded_image(37, 23, 3, 7);
  REQUIRE(io::write_png(d / "a.png", img).ok());
  CHECK_FALSE(exists(d / "a.png.tmp"));
  ImageU8 back;
  REQUIRE(io::read_image(d / "a.png", &back).ok());
  REQUIRE(back.width() == 37);
  REQUIRE(back.height() == 23);
  REQUIRE(back.channels() == 3);
  CHECK(std::memcmp(back.data(), img.data(), img.size()) == 0);

  const ImageU8 grey = seeded_image(5, 4, 1, 8);
  REQUIRE(io::write_png(d / "g.png", grey).ok());
  REQUIRE(io::read_image(d / "g.png", &back).ok());
  REQUIRE(back.channels() == 3);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 5; ++x) CHECK(back.at(x, y, 1) == grey.at(x, y));

  const ImageU8 one = seeded_image(1, 1, 3, 9);
  for (const char* ext : {"png", "jpg", "bmp"}) {
    const std::string p = d / (std::string("one.") + ext);
    if (std::string(ext) == "png") REQUIRE(io::write_png(p, one).ok());
    if (std::string(ext) == "jpg") REQUIRE(io::write_jpeg(p, one, 95).ok());
    if (std::string(ext) == "bmp") {
      const auto b = encode_bmp(one);
      REQUIRE(io::write_file_atomic(p, b.data(), b.size()).ok());
    }
    REQUIRE_MESSAGE(io::read_image(p, &back).ok(), p);
    CHECK(back.width() == 1);
    CHECK(back.height() == 1);
    CHECK(max_abs_diff(back, one.data()) <= (std::string(ext) == "jpg" ? 24 : 0));
  }

  const ImageU8 sm = smooth_image(64, 48, 1);
  REQUIRE(io::write_jpeg(d / "s.jpg", sm, 90).ok());
  REQUIRE(io::read_image(d / "s.jpg", &back).ok());
  CHECK(mean_abs_diff(back, sm.data()) < kAviQ90MeanDiff);
}

TEST_CASE("size caps refuse a 20000x20000 header before decoding, for every format") {
  io::ImageDecoder dec;
  io::ImageInfo info;
  const std::vector<std::vector<uint8_t>> files = {png_header_only(20000, 20000), jpeg_header_only(20000, 20000),
                                                   bmp_header_only(20000, 20000)};
  for (const auto& f : files) {
    Status s = dec.probe(f.data(), f.size(), "big", &info);
    REQUIRE_FALSE(s.ok());
    CHECK_MESSAGE(s.message().find("20000x20000, over mtc's limit") != std::string::npos, s.message());
    ImageU8 out;
    s = dec.decode(f.data(), f.size(), "big", &out);
    CHECK_FALSE(s.ok());
    CHECK(out.size() == 0);  // nothing sized
  }
  // A PNG claiming 2^31-1 a side (stb's own limit is 2^16; ours is checked first or stb refuses).
  auto huge = png_header_only(0x7fffffffu, 0x7fffffffu);
  CHECK_FALSE(dec.probe(huge.data(), huge.size(), "huge", &info).ok());
  // Y4M with absurd and with overflowing dimensions.
  for (const std::string hdr : {"YUV4MPEG2 W20000 H20000 F25:1 C420jpeg\nFRAME\n",
                                "YUV4MPEG2 W999999999 H999999999 F25:1\n", "YUV4MPEG2 W0 H10\n",
                                "YUV4MPEG2 W-5 H10\n"}) {
    std::unique_ptr<io::FrameSource> src;
    Status s = io::open_frame_source_memory(hdr.data(), hdr.size(), "big.y4m", {}, &src);
    CHECK_FALSE(s.ok());
    CHECK(s.message().rfind("big.y4m", 0) == 0);
  }
  // AVI: patch our own writer's header to 20000x20000 and to 2^31 frames.
  TempDir d;
  auto avi = make_avi(d / "a.avi", 32, 16, 2);
  {
    auto a = avi;
    const uint32_t big = 20000;
    std::memcpy(&a[176], &big, 4);  // strf biWidth
    std::memcpy(&a[180], &big, 4);  // strf biHeight
    std::unique_ptr<io::FrameSource> src;
    Status s = io::open_frame_source_memory(a.data(), a.size(), "big.avi", {}, &src);
    REQUIRE_FALSE(s.ok());
    CHECK_MESSAGE(s.message().find("20000x20000, over mtc's limit") != std::string::npos, s.message());
  }
  {
    auto a = avi;
    const uint32_t frames = 0x80000000u;
    std::memcpy(&a[48], &frames, 4);  // avih total frames
    std::unique_ptr<io::FrameSource> src;
    Status s = io::open_frame_source_memory(a.data(), a.size(), "many.avi", {}, &src);
    REQUIRE_FALSE(s.ok());
    CHECK_MESSAGE(s.message().find("claims 2147483648 frames") != std::string::npos, s.message());
  }
  {
    auto a = avi;
    const uint32_t frames = 0x80000000u;
    std::memcpy(&a[108 + 32], &frames, 4);  // strh length
    std::unique_ptr<io::FrameSource> src;
    Status s = io::open_frame_source_memory(a.data(), a.size(), "many.avi", {}, &src);
    REQUIRE_FALSE(s.ok());
    CHECK_MESSAGE(s.message().find("claims 2147483648 frames") != std::string::npos, s.message());
  }
  // The unpatched file opens, and writers refuse oversized images too.
  std::unique_ptr<io::FrameSource> src;
  CHECK(io::open_frame_source_memory(avi.data(), avi.size(), "ok.avi", {}, &src).ok());
  io::AviWriter aw;
  CHECK_FALSE(aw.open(d / "x.avi", 20000, 20000, 25).ok());
}

TEST_CASE("Y4M from ffmpeg matches stb's decode of the same photo (4:4:4, 4:2:2, 4:2:0 limited and full, mono)") {
  const std::string photo = mtc_test::asset_path("astronaut.png");
  if (photo.empty()) return;
  ImageU8 ref;
  REQUIRE(io::read_image(photo, &ref).ok());
  TempDir d;
  struct Case { const char* pix; const char* cs; };
  for (Case c : {Case{"yuv444p", "C444"}, Case{"yuvj444p", "C444"}, Case{"yuv420p", "C420jpeg"},
                 Case{"yuvj420p", "C420jpeg"}, Case{"yuv422p", "C422"}, Case{"gray", "Cmono"}}) {
    const std::string pix = c.pix;
    CAPTURE(pix);
    const std::string y4m = d / (std::string(c.pix) + ".y4m");
    int rc = 0;
    const std::string out = run_sh("ffmpeg -nostdin -v error -y -i '" + photo + "' -pix_fmt " + c.pix +
                               " -strict -1 -f yuv4mpegpipe '" + y4m + "'", &rc);
    REQUIRE_MESSAGE(rc == 0, out);
    std::unique_ptr<io::FrameSource> src;
    REQUIRE(io::open_frame_source(y4m, {}, &src).ok());
    CHECK(std::string(src->kind()) == "y4m");
    CHECK(src->width() == ref.width());
    CHECK(src->height() == ref.height());
    CHECK(src->fps() == doctest::Approx(25).epsilon(1e-9));
    std::vector<ImageU8> frames;
    REQUIRE(read_all(src.get(), &frames).ok());
    REQUIRE(frames.size() == 1);
    const double mean = mean_abs_diff(frames[0], ref.data());
    const int mx = max_abs_diff(frames[0], ref.data());
    MESSAGE(pix << ": mean |diff| " << mean << ", max " << mx);
    if (std::string(c.cs) == "C444") {
      CHECK(mx <= kY4m444MaxDiff);
    } else {
      // 4:2:0 loses chroma detail; the reference for how much is ffmpeg's own yuv420p -> rgb24
      // conversion of the same stream: ours must be at least as faithful (+0.25 level).
      std::vector<uint8_t> ff(ref.size());
      FILE* p = ::popen(("ffmpeg -nostdin -v error -i '" + y4m + "' -f rawvideo -pix_fmt rgb24 -").c_str(), "r");
      REQUIRE(p != nullptr);
      const size_t got = std::fread(ff.data(), 1, ff.size(), p);
      ::pclose(p);
      REQUIRE(got == ff.size());
      ImageU8 ffimg(ref.width(), ref.height(), 3);
      std::memcpy(ffimg.data(), ff.data(), ff.size());
      const double ffmean = mean_abs_diff(ffimg, ref.data());
      MESSAGE("ffmpeg's own " << pix << " -> RGB: mean |diff| " << ffmean << "; ours vs ffmpeg's: mean "
                                << mean_abs_diff(frames[0], ffimg.data()) << ", max " << max_abs_diff(frames[0], ffimg.data()));
      CHECK(mean <= ffmean + 0.25);
      if (std::string(c.cs) == "Cmono") CHECK(max_abs_diff(frames[0], ffimg.data()) <= kY4m444MaxDiff);
    }
  }
}

TEST_CASE("Y4M reads from a pipe (no seeking), delivers whole frames, then names the truncated one") {
  const std::string video = mtc_test::asset_path("franck.mp4");
  if (video.empty()) return;
  FILE* p = ::popen(("ffmpeg -nostdin -v error -i '" + video + "' -frames:v 5 -pix_fmt yuv420p -f yuv4mpegpipe -").c_str(), "r");
  REQUIRE(p != nullptr);
  std::unique_ptr<io::FrameSource> src;
  REQUIRE(io::open_y4m(p, false, "pipe", {}, &src).ok());
  CHECK(src->width() == 360);
  CHECK(src->height() == 288);
  std::vector<ImageU8> frames;
  CHECK(read_all(src.get(), &frames).ok());
  ::pclose(p);
  CHECK(frames.size() == 5);

  // Seeded stream, cut inside frame 2 (0-based): frames 0 and 1 come out, then a clear error.
  auto y = make_y4m(16, 10, 3, 5);
  const size_t hdr = std::string("YUV4MPEG2 W16 H10 F25:1 Ip A1:1 C420jpeg\n").size();
  const size_t fb = 6 + 16 * 10 + 2 * 8 * 5;
  y.resize(hdr + 2 * fb + 6 + 50);
  REQUIRE(io::open_frame_source_memory(y.data(), y.size(), "cut.y4m", {}, &src).ok());
  frames.clear();
  Status s = read_all(src.get(), &frames);
  CHECK(frames.size() == 2);
  REQUIRE_FALSE(s.ok());
  CHECK_MESSAGE(s.message().find("cut.y4m: frame 2: truncated") == 0, s.message());
  // The same stream cut exactly at a frame boundary is a clean end.
  y.resize(hdr + 2 * fb);
  REQUIRE(io::open_frame_source_memory(y.data(), y.size(), "cut.y4m", {}, &src).ok());
  frames.clear();
  CHECK(read_all(src.get(), &frames).ok());
  CHECK(frames.size() == 2);
  // Unsupported colourspace and a missing FRAME marker are named.
  const std::string hi = "YUV4MPEG2 W4 H4 C420p10\n";
  Status s2 = io::open_frame_source_memory(hi.data(), hi.size(), "hi.y4m", {}, &src);
  CHECK(s2.message().find("C420p10 is not supported") != std::string::npos);
  std::string bad = "YUV4MPEG2 W2 H2 Cmono\nFRAMX\nabcd";
  REQUIRE(io::open_frame_source_memory(bad.data(), bad.size(), "bad.y4m", {}, &src).ok());
  frames.clear();
  CHECK(read_all(src.get(), &frames).message().find("bad.y4m: frame 0: expected a FRAME header") == 0);
}

TEST_CASE("AVI we write: ffprobe counts the frames, ffmpeg decodes it, we read it back") {
  TempDir d;
  const int W = 96, H = 64, N = 7;
  make_avi(d / "ours.avi", W, H, N);
  int rc = 0;
  const std::string probe = run_sh("ffprobe -v error -count_frames -select_streams v:0 -show_entries "
                               "stream=codec_name,width,height,nb_read_frames,r_frame_rate -of "
                               "default=noprint_wrappers=1 '" + d / "ours.avi" + "'", &rc);
  REQUIRE_MESSAGE(rc == 0, probe);
  CHECK_MESSAGE(probe.find("codec_name=mjpeg") != std::string::npos, probe);
  CHECK_MESSAGE(probe.find("width=96") != std::string::npos, probe);
  CHECK_MESSAGE(probe.find("height=64") != std::string::npos, probe);
  CHECK_MESSAGE(probe.find("r_frame_rate=25/1") != std::string::npos, probe);
  CHECK_MESSAGE(probe.find("nb_read_frames=7") != std::string::npos, probe);
  const std::string dec = run_sh("ffmpeg -nostdin -v error -i '" + d / "ours.avi" + "' -f null -", &rc);
  CHECK_MESSAGE((rc == 0 && dec.empty()), dec);

  std::unique_ptr<io::FrameSource> src;
  REQUIRE(io::open_frame_source(d / "ours.avi", {}, &src).ok());
  CHECK(std::string(src->kind()) == "avi");
  CHECK(src->frame_count() == N);
  CHECK(src->fps() == doctest::Approx(25).epsilon(1e-9));
  std::vector<ImageU8> frames;
  REQUIRE(read_all(src.get(), &frames).ok());
  REQUIRE(frames.size() == size_t(N));
  for (int f = 0; f < N; ++f) CHECK(mean_abs_diff(frames[size_t(f)], smooth_image(W, H, f).data()) < kAviQ90MeanDiff);
  // --start / --frames
  io::FrameSourceOptions opt;
  opt.start = 2;
  opt.max_frames = 3;
  REQUIRE(io::open_frame_source(d / "ours.avi", opt, &src).ok());
  frames.clear();
  REQUIRE(read_all(src.get(), &frames).ok());
  REQUIRE(frames.size() == 3);
  CHECK(src->frame_index() == 4);
  CHECK(mean_abs_diff(frames[0], smooth_image(W, H, 2).data()) < kAviQ90MeanDiff);
}

TEST_CASE("AVI ffmpeg writes (-c:v mjpeg) from a real video: every frame read, matches ffmpeg's decode") {
  const std::string video = mtc_test::asset_path("franck.mp4");
  if (video.empty()) return;
  TempDir d;
  const int N = 12;
  int rc = 0;
  const std::string out = run_sh("ffmpeg -nostdin -v error -y -i '" + video + "' -frames:v " + std::to_string(N) +
                             " -c:v mjpeg -q:v 3 -an '" + d / "ff.avi" + "'", &rc);
  REQUIRE_MESSAGE(rc == 0, out);
  std::unique_ptr<io::FrameSource> src;
  REQUIRE(io::open_frame_source(d / "ff.avi", {}, &src).ok());
  CHECK(src->width() == 360);
  CHECK(src->height() == 288);
  // The frame rate ffprobe reads from the same file (franck.mp4 is 24 fps).
  const std::string rate = run_sh("ffprobe -v error -select_streams v:0 -show_entries stream=r_frame_rate -of csv=p=0 '" +
                              d / "ff.avi" + "'");
  int num = 0, den = 0;
  REQUIRE(std::sscanf(rate.c_str(), "%d/%d", &num, &den) == 2);
  CHECK(src->fps() == doctest::Approx(double(num) / den).epsilon(1e-6));
  std::vector<ImageU8> frames;
  Status s = read_all(src.get(), &frames);
  REQUIRE_MESSAGE(s.ok(), s.message());
  REQUIRE(frames.size() == size_t(N));
  const size_t fsz = 360 * 288 * 3;
  std::vector<uint8_t> ff(fsz * N);
  FILE* p = ::popen(("ffmpeg -nostdin -v error -i '" + d / "ff.avi" + "' -f rawvideo -pix_fmt rgb24 -").c_str(), "r");
  REQUIRE(p != nullptr);
  const size_t got = std::fread(ff.data(), 1, ff.size(), p);
  ::pclose(p);
  REQUIRE(got == ff.size());
  double worst = 0;
  for (int f = 0; f < N; ++f) worst = std::max(worst, mean_abs_diff(frames[size_t(f)], ff.data() + fsz * size_t(f)));
  MESSAGE("stb vs ffmpeg decode of the same MJPEG frames: worst mean |diff| " << worst);
  CHECK(worst < kJpegDecoderMeanDiff);
}

TEST_CASE("AVI truncated mid-frame: frames before it, then an error naming the frame; unfinished file") {
  TempDir d;
  const auto avi = make_avi(d / "t.avi", 40, 30, 4);
  // Find the third '00dc' chunk and cut inside it.
  std::vector<size_t> chunks;
  for (size_t i = 0; i + 4 <= avi.size(); ++i)
    if (std::memcmp(&avi[i], "00dc", 4) == 0 && i > 200) chunks.push_back(i);
  REQUIRE(chunks.size() >= 4 + 4);  // 4 in movi + 4 in idx1
  std::vector<uint8_t> cut(avi.begin(), avi.begin() + long(chunks[2] + 8 + 20));
  std::unique_ptr<io::FrameSource> src;
  REQUIRE(io::open_frame_source_memory(cut.data(), cut.size(), "t.avi", {}, &src).ok());
  std::vector<ImageU8> frames;
  Status s = read_all(src.get(), &frames);
  CHECK(frames.size() == 2);
  REQUIRE_FALSE(s.ok());
  CHECK_MESSAGE(s.message().find("t.avi: frame 2: truncated") == 0, s.message());
  // A writer killed before close(): movi size 0, no idx1 -> every complete frame is read.
  std::vector<uint8_t> unfinished(avi.begin(), avi.begin() + long(chunks[3]));
  const uint32_t zero = 0;
  std::memcpy(&unfinished[chunks[0] - 8], &zero, 4);  // 'movi' LIST size
  Status su = io::open_frame_source_memory(unfinished.data(), unfinished.size(), "u.avi", {}, &src);
  REQUIRE_MESSAGE(su.ok(), su.message());
  frames.clear();
  CHECK(read_all(src.get(), &frames).ok());
  CHECK(frames.size() == 3);
  // AVI1-style MJPEG (frames without Huffman tables) is refused with the workaround named.
  {
    std::vector<uint8_t> jpg;
    REQUIRE(io::encode_jpeg(smooth_image(40, 30, 0), 80, &jpg).ok());
    std::vector<uint8_t> bare(jpg.begin(), jpg.begin() + 2);
    size_t p = 2;
    while (p + 4 <= jpg.size() && jpg[p] == 0xFF && jpg[p + 1] != 0xDA) {
      const size_t len = size_t(jpg[p + 2]) << 8 | jpg[p + 3];
      if (jpg[p + 1] != 0xC4) bare.insert(bare.end(), jpg.begin() + long(p), jpg.begin() + long(p + 2 + len));
      p += 2 + len;
    }
    bare.insert(bare.end(), jpg.begin() + long(p), jpg.end());
    REQUIRE(bare.size() < jpg.size());
    io::AviWriter aw;
    REQUIRE(aw.open(d / "avi1.avi", 40, 30, 25).ok());
    REQUIRE(aw.add_jpeg(bare.data(), bare.size()).ok());
    REQUIRE(aw.close().ok());
    REQUIRE(io::open_frame_source(d / "avi1.avi", {}, &src).ok());
    frames.clear();
    Status s1 = read_all(src.get(), &frames);
    CHECK_MESSAGE(s1.message().find("frame 0: ") != std::string::npos, s1.message());
    CHECK_MESSAGE(s1.message().find("no Huffman tables") != std::string::npos, s1.message());
  }
  // Not MJPEG: the codec is named.
  auto x = avi;
  std::memcpy(&x[108 + 56 + 8 + 16], "XVID", 4);
  std::memcpy(&x[108 + 4], "XVID", 4);
  Status sx = io::open_frame_source_memory(x.data(), x.size(), "x.avi", {}, &src);
  CHECK_MESSAGE(sx.message().find("codec 'XVID'") != std::string::npos, sx.message());
}

TEST_CASE("folder of frames: natural order, size mismatch and empty folder are named") {
  TempDir d;
  for (int i : {10, 2, 1, 11, 3}) REQUIRE(io::write_png(d / ("frame" + std::to_string(i) + ".png"), smooth_image(20, 10, i)).ok());
  std::FILE* junk = std::fopen((d / "notes.txt").c_str(), "w");
  std::fputs("not a frame", junk);
  std::fclose(junk);
  std::unique_ptr<io::FrameSource> src;
  REQUIRE(io::open_frame_source(d.path, {}, &src).ok());
  CHECK(std::string(src->kind()) == "folder");
  CHECK(src->frame_count() == 5);
  CHECK_FALSE(src->fps_known());
  std::vector<ImageU8> frames;
  REQUIRE(read_all(src.get(), &frames).ok());
  REQUIRE(frames.size() == 5);
  const int order[5] = {1, 2, 3, 10, 11};
  for (int k = 0; k < 5; ++k) CHECK(frames[size_t(k)].at(0, 0, 2) == uint8_t((order[k] * 40 + 30) & 255));
  io::FrameSourceOptions o;
  o.fps = 12.5;
  REQUIRE(io::open_frame_source(d.path, o, &src).ok());
  CHECK(src->fps() == doctest::Approx(12.5).epsilon(1e-12));

  REQUIRE(io::write_png(d / "frame12.png", smooth_image(21, 10, 0)).ok());
  REQUIRE(io::open_frame_source(d.path, {}, &src).ok());
  frames.clear();
  Status s = read_all(src.get(), &frames);
  CHECK(frames.size() == 5);
  CHECK_MESSAGE(s.message().find("frame12.png (frame 5 of folder") != std::string::npos, s.message());
  CHECK(s.message().find("is 21x10, the folder's first frame is 20x10") != std::string::npos);

  TempDir e;
  Status se = io::open_frame_source(e.path, {}, &src);
  CHECK(se.message().find("no frames in the folder") != std::string::npos);
  Status sm = io::open_frame_source(e / "missing.png", {}, &src);
  CHECK(sm.message().find("missing.png") != std::string::npos);
  Status st = io::open_frame_source(d / "notes.txt", {}, &src);
  CHECK(st.message().find("not a supported input") != std::string::npos);
}

TEST_CASE("corrupt and truncated inputs of every format: no crash, errors name the input") {
  TempDir d;
  std::vector<std::pair<std::string, std::vector<uint8_t>>> seeds;
  {
    REQUIRE(io::write_png(d / "s.png", seeded_image(24, 16, 3, 1)).ok());
    seeds.push_back({"png", slurp(d / "s.png")});
    REQUIRE(io::write_jpeg(d / "s.jpg", smooth_image(24, 16, 2), 80).ok());
    seeds.push_back({"jpeg", slurp(d / "s.jpg")});
    seeds.push_back({"bmp", encode_bmp(seeded_image(9, 7, 3, 3))});
    seeds.push_back({"y4m", make_y4m(10, 6, 3, 4)});
    seeds.push_back({"avi", make_avi(d / "s.avi", 24, 16, 3)});
  }
  Prng r(2024);
  int errors = 0, runs = 0;
  for (const auto& [name, bytes] : seeds) {
    for (int trial = 0; trial < 150; ++trial) {
      std::vector<uint8_t> m = bytes;
      const int mode = trial % 3;
      if (mode == 0) {  // truncate
        m.resize(size_t(r.next_u64() % m.size()));
      } else {  // flip 1..8 bytes (mode 2: only in the first 256 bytes, the headers)
        const int k = 1 + int(r.next_u64() % 8);
        for (int i = 0; i < k; ++i) {
          const size_t span = mode == 2 ? std::min<size_t>(256, m.size()) : m.size();
          m[size_t(r.next_u64() % span)] = uint8_t(r.next_u64() >> 56);
        }
      }
      if (m.empty()) continue;
      const std::string label = "mut-" + name;
      std::unique_ptr<io::FrameSource> src;
      Status s = io::open_frame_source_memory(m.data(), m.size(), label, {}, &src);
      std::vector<ImageU8> frames;
      if (s.ok()) s = read_all(src.get(), &frames, 16);
      ++runs;
      if (!s.ok()) {
        ++errors;
        CHECK_MESSAGE(s.message().rfind(label, 0) == 0, s.message());
      }
      for (const auto& f : frames) {
        CHECK(f.width() == src->width());
        CHECK(f.height() == src->height());
      }
    }
  }
  MESSAGE(runs << " mutated inputs, " << errors << " refused with a message, the rest decoded");
  CHECK(errors > runs / 4);
}

TEST_CASE("params.jsonl: schema, deterministic numbers, flushed per line, node parses every line") {
  TempDir d;
  std::vector<float> theta(62 * 3), phi(10), sigma(5);
  for (size_t i = 0; i < theta.size(); ++i) theta[i] = float(i) * 0.01f - 0.3f;
  for (size_t i = 0; i < phi.size(); ++i) phi[i] = 0.1f * float(i);
  sigma[2] = -0.0f;
  sigma[3] = NAN;
  io::FrameParams p;
  p.width = 640;
  p.height = 480;
  p.fx = p.fy = 640;
  p.cx = 320;
  p.cy = 240;
  p.theta = theta.data();
  p.joint_count = 62;
  p.phi = phi.data();
  p.phi_count = 10;
  p.sigma = sigma.data();
  p.sigma_count = 5;
  p.t[2] = 2.5f;
  io::ParamsWriter w;
  REQUIRE(w.open(d / "params.jsonl").ok());
  for (int f = 0; f < 3; ++f) {
    p.frame = f;
    p.time = f / 30.0;
    p.person = f != 1;
    p.seen[io::kPartBody] = true;
    p.confidence[io::kPartBody] = 0.9f;
    mtc_test::AllocCounter ac;
    REQUIRE(w.write(p).ok());
    CHECK(ac.count() == 0);  // line buffer reserved at open
    // Flushed: the file holds exactly the lines written so far, before close.
    const auto bytes = slurp(d / "params.jsonl");
    CHECK(std::count(bytes.begin(), bytes.end(), '\n') == f + 1);
  }
  REQUIRE(w.close().ok());
  std::string line;
  io::ParamsWriter::format(p, &line);
  CHECK(line.find("{\"schema\":\"mtc.params/0.1\",\"frame\":2,\"time\":0.06666666666666667,\"person\":true,") == 0);
  CHECK(line.find("\"phi\":[0,0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8,0.90000004]") != std::string::npos);
  CHECK(line.find("\"sigma\":[0,0,0,null,0]") != std::string::npos);
  const std::string js =
      "const fs=require('fs');const L=fs.readFileSync(process.argv[2],'utf8').split('\\n');"
      "if(L.pop()!=='')throw 'no final newline';let n=0;for(const l of L){const o=JSON.parse(l);"
      "if(o.schema!=='mtc.params/0.1'||o.frame!==n)throw 'bad '+l;if(o.person&&(o.theta.length!==62||"
      "o.theta[61].length!==3||o.t[2]!==2.5||o.image.width!==640))throw 'fields';if(!o.person&&'theta' in o)"
      "throw 'theta without person';n++;}console.log('lines='+n);";
  std::FILE* f = std::fopen((d / "check.js").c_str(), "w");
  std::fputs(js.c_str(), f);
  std::fclose(f);
  int rc = 0;
  const std::string out = run_sh("node '" + d / "check.js" + "' '" + d / "params.jsonl" + "'", &rc);
  CHECK_MESSAGE(rc == 0, out);
  CHECK(out.find("lines=3") != std::string::npos);
}

TEST_CASE("joints.csv and OBJ with UVs and MTL") {
  TempDir d;
  io::JointsCsvWriter c;
  REQUIRE(c.open(d / "joints.csv", {"pelvis", "head"}).ok());
  const float xyz[6] = {0, 0.5f, 2, 0.1f, -0.2f, 2.5f}, uv[4] = {320, 240, 330.5f, 190};
  REQUIRE(c.write(0, 0, xyz, uv).ok());
  REQUIRE(c.write(1, 1 / 30.0, xyz, uv).ok());
  REQUIRE(c.close().ok());
  const auto csv = slurp(d / "joints.csv");
  const std::string cs(csv.begin(), csv.end());
  CHECK(cs.find("frame,time,joint,name,x,y,z,u,v\n0,0,0,pelvis,0,0.5,2,320,240\n0,0,1,head,0.1,-0.2,2.5,330.5,190\n") == 0);
  CHECK(std::count(cs.begin(), cs.end(), '\n') == 5);
  CHECK_FALSE(c.open(d / "j2.csv", {"a,b"}).ok());

  TestRig rig = make_rig(2);
  io::ObjOptions oo;
  oo.material = "skin";
  oo.texture = "texture.png";
  REQUIRE(io::write_obj(d / "mesh.obj", rig.mesh, nullptr, oo).ok());
  const auto ob = slurp(d / "mesh.obj");
  const std::string os(ob.begin(), ob.end());
  size_t nv = 0, nvt = 0, nvn = 0, nf = 0;
  for (size_t i = 0; i < os.size(); i = os.find('\n', i) + 1) {
    if (os.compare(i, 2, "v ") == 0) ++nv;
    if (os.compare(i, 3, "vt ") == 0) ++nvt;
    if (os.compare(i, 3, "vn ") == 0) ++nvn;
    if (os.compare(i, 2, "f ") == 0) ++nf;
    if (os.find('\n', i) == std::string::npos) break;
  }
  CHECK(nv == size_t(rig.mesh.vertex_count()));
  CHECK(nvt == nv);
  CHECK(nvn == nv);
  CHECK(nf == rig.mesh.triangles.size() / 3);
  CHECK(os.find("mtllib mesh.mtl\nusemtl skin\n") != std::string::npos);
  CHECK(os.find("f 1/1/1 13/13/13 2/2/2\n") != std::string::npos);
  const auto mtl = slurp(d / "mesh.mtl");
  CHECK(std::string(mtl.begin(), mtl.end()).find("map_Kd texture.png") != std::string::npos);
  rig.mesh.triangles[4] = 99999;
  Status s = io::write_obj(d / "bad.obj", rig.mesh, nullptr, {});
  CHECK(s.message().find("uses vertex 99999") != std::string::npos);
  CHECK_FALSE(exists(d / "bad.obj"));
}

TEST_CASE("BVH: hierarchy, frame count and ZXY Euler angles that recompose to the rotations") {
  TempDir d;
  const TestRig rig = make_rig(5);
  for (bool yup : {false, true}) {
    CAPTURE(yup);
    io::BvhOptions bo;
    bo.scale = 100;
    bo.camera_to_yup = yup;
    REQUIRE(io::write_bvh(d / "m.bvh", rig.skel, rig.motion, bo).ok());
    const auto b = slurp(d / "m.bvh");
    const std::string s(b.begin(), b.end());
    CHECK(s.find("HIERARCHY\nROOT root\n{\n\tOFFSET 0.000000 0.000000 0.000000\n\tCHANNELS 6 Xposition Yposition Zposition "
                 "Zrotation Xrotation Yrotation\n\tJOINT mid\n") == 0);
    CHECK(s.find("-0.000000") == std::string::npos);  // no negative zeros
    CHECK(s.find(yup ? "OFFSET 0.000000 -50.000000 0.000000" : "OFFSET 0.000000 50.000000 0.000000") != std::string::npos);
    CHECK(s.find("End Site") != std::string::npos);
    CHECK(s.find("MOTION\nFrames: 5\nFrame Time: 0.03333333\n") != std::string::npos);
    // Parse the motion lines and recompose R = Rz Rx Ry per joint.
    const size_t m = s.find("Frame Time:");
    size_t pos = s.find('\n', m) + 1;
    for (int f = 0; f < 5; ++f) {
      const size_t e = s.find('\n', pos);
      std::vector<double> vals;
      const char* q = s.c_str() + pos;
      char* end = nullptr;
      while (q < s.c_str() + e) {
        vals.push_back(std::strtod(q, &end));
        if (end == q) break;
        q = end;
      }
      REQUIRE(vals.size() == 3 + 3 * 3);  // root position + 3 rotations per joint
      const float* t = &rig.motion.root_translation[size_t(3 * f)];
      CHECK(vals[0] == doctest::Approx(100 * t[0]).epsilon(1e-5));
      CHECK(vals[1] == doctest::Approx((yup ? -100 : 100) * t[1]).epsilon(1e-5));
      for (int j = 0; j < 3; ++j) {  // DFS order = index order for this chain
        const double dg = 3.14159265358979323846 / 180;
        const double z = vals[3 + 3 * j] * dg, x = vals[4 + 3 * j] * dg, y = vals[5 + 3 * j] * dg;
        const double Rz[9] = {std::cos(z), -std::sin(z), 0, std::sin(z), std::cos(z), 0, 0, 0, 1};
        const double Rx[9] = {1, 0, 0, 0, std::cos(x), -std::sin(x), 0, std::sin(x), std::cos(x)};
        const double Ry[9] = {std::cos(y), 0, std::sin(y), 0, 1, 0, -std::sin(y), 0, std::cos(y)};
        double T[9], R[9];
        matmul3(Rz, Rx, T);
        matmul3(T, Ry, R);
        float want[9];
        rig.motion.rotation_matrix(f, j, want);
        const float sg[3] = {1, yup ? -1.f : 1.f, yup ? -1.f : 1.f};
        for (int k = 0; k < 9; ++k) CHECK(R[k] == doctest::Approx(want[k] * sg[k / 3] * sg[k % 3]).epsilon(1e-5).scale(1));
      }
      pos = e + 1;
    }
  }
  // Gimbal lock (x = 90°) still recomposes.
  const double a = 0.7;
  const float Rg[9] = {float(std::cos(a)), 0, float(std::sin(a)), float(std::sin(a)), 0, float(-std::cos(a)), 0, 1, 0};
  double z, x, y;
  io::matrix_to_euler_zxy(Rg, &z, &x, &y);
  CHECK(x == doctest::Approx(3.14159265358979 / 2).epsilon(1e-6));
  CHECK(std::cos(z + y) * std::cos(0.0) == doctest::Approx(std::cos(a)).epsilon(1e-5));
  // Bad skeletons are refused by name.
  io::SkeletonDesc bad = rig.skel;
  bad.parents[2] = 2;
  CHECK(io::write_bvh(d / "b.bvh", bad, rig.motion, {}).message().find("joint 2 ('tip') has parent 2") != std::string::npos);
  bad = rig.skel;
  bad.names[1] = "has space";
  CHECK_FALSE(io::write_bvh(d / "b.bvh", bad, rig.motion, {}).ok());
}

TEST_CASE("glTF GLB passes the Khronos validator with no errors (skin, morph targets, animation)") {
  const std::string script = validator_script();
  if (script.empty()) return;
  TempDir d;
  TestRig rig = make_rig(12);
  io::GltfOptions go;
  REQUIRE(io::write_glb(d / "a.glb", rig.skel, rig.mesh, &rig.motion, go).ok());
  go.camera_to_yup = true;
  rig.motion.kind = io::RotationKind::AxisAngle;
  rig.motion.rotations.clear();
  for (int f = 0; f < 12; ++f)
    for (int j = 0; j < 3; ++j) rig.motion.rotations.insert(rig.motion.rotations.end(), {0.1f * f, -0.05f * j, 0.3f});
  REQUIRE(io::write_glb(d / "b.glb", rig.skel, rig.mesh, &rig.motion, go).ok());
  REQUIRE(io::write_glb(d / "c.glb", rig.skel, rig.mesh, nullptr, go).ok());  // rest pose only
  rig.mesh.morph_names.clear();
  rig.mesh.morph_deltas.clear();
  rig.motion.morph_count = 0;
  rig.motion.morph_weights.clear();
  REQUIRE(io::write_glb(d / "e.glb", rig.skel, rig.mesh, &rig.motion, go).ok());  // no morphs
  int rc = 0;
  const std::string out = run_sh("node '" + script + "' '" + d / "a.glb" + "' '" + d / "b.glb" + "' '" + d / "c.glb" +
                             "' '" + d / "e.glb" + "'", &rc);
  MESSAGE(out);
  CHECK(rc == 0);
  CHECK(out.find("a.glb: errors=0") != std::string::npos);
  CHECK(out.find("b.glb: errors=0") != std::string::npos);
  CHECK(out.find("c.glb: errors=0") != std::string::npos);
  CHECK(out.find("e.glb: errors=0") != std::string::npos);
  // Byte-identical on rewrite.
  REQUIRE(io::write_glb(d / "e2.glb", rig.skel, rig.mesh, &rig.motion, go).ok());
  CHECK(slurp(d / "e.glb") == slurp(d / "e2.glb"));
  // The validator is not a rubber stamp: a GLB with an index past the vertex count fails it.
  auto glb = slurp(d / "e.glb");
  const uint32_t json_len = uint32_t(glb[12]) | uint32_t(glb[13]) << 8 | uint32_t(glb[14]) << 16 | uint32_t(glb[15]) << 24;
  std::string json(glb.begin() + 20, glb.begin() + 20 + json_len);
  const size_t at = json.find("\"JOINTS_0\":");
  REQUIRE(at != std::string::npos);
  json[at + 3] = 'X';  // JOINTS_0 -> JOXNTS_0: an unknown semantic next to WEIGHTS_0 is an error
  std::copy(json.begin(), json.end(), glb.begin() + 20);
  REQUIRE(io::write_file_atomic(d / "broken.glb", glb.data(), glb.size()).ok());
  const std::string bad = run_sh("node '" + script + "' '" + d / "broken.glb" + "'", &rc);
  CHECK_MESSAGE(rc == 1, bad);
  CHECK(bad.find("broken.glb: errors=0") == std::string::npos);
}

TEST_CASE("Blender imports the BVH and the GLB (joint, frame, shape-key counts)") {
  if (run_sh("command -v blender").empty()) {
    MESSAGE("skipped: blender is not installed (tools/deps.sh blender; make test installs it)");
    return;
  }
  TempDir d;
  const TestRig rig = make_rig(12);
  io::BvhOptions bo;
  bo.scale = 100;
  REQUIRE(io::write_bvh(d / "m.bvh", rig.skel, rig.motion, bo).ok());
  io::GltfOptions go;
  REQUIRE(io::write_glb(d / "m.glb", rig.skel, rig.mesh, &rig.motion, go).ok());
  const std::string script = mtc_test::repo_path("tools/blender/import_check.py");
  int rc = 0;
  const std::string out = run_sh("timeout 300 blender -b --factory-startup --python '" + script + "' -- '" + d / "m.bvh" +
                             "' '" + d / "m.glb" + "'", &rc);
  for (const std::string f : {"m.bvh", "m.glb"}) {
    CAPTURE(f);
    const size_t at = out.find("MTC file=" + d / f + " ");
    REQUIRE_MESSAGE(at != std::string::npos, out);
    const std::string line = out.substr(at, out.find('\n', at) - at);
    MESSAGE(f << ": " << line);
    CHECK(line.find("bones=3 ") != std::string::npos);
    double seconds = -1;
    const size_t sp = line.find("seconds=");
    if (sp != std::string::npos) seconds = std::atof(line.c_str() + sp + 8);
    if (f == "m.bvh") CHECK(line.find("frames=12 ") != std::string::npos);  // BVH frames map 1:1
    if (f == "m.glb") {
      CHECK(seconds == doctest::Approx(11.0 / 30).epsilon(1e-3));  // 12 keys at 30 fps, any scene rate
      CHECK(line.find("meshes=1") != std::string::npos);
      CHECK(line.find("shapekeys=2") != std::string::npos);
      CHECK(line.find("vgroups=3") != std::string::npos);
    }
  }
}

TEST_CASE("per-frame reading and writing do not allocate after the first frame") {
  TempDir d;
  make_avi(d / "a.avi", 64, 48, 6);
  std::unique_ptr<io::FrameSource> src;
  REQUIRE(io::open_frame_source(d / "a.avi", {}, &src).ok());
  ImageU8 f;
  f.reserve(64, 48, 3);
  bool end = false;
  REQUIRE(src->next(&f, &end).ok());
  {
    mtc_test::AllocCounter ac;
    for (int i = 0; i < 4; ++i) REQUIRE(src->next(&f, &end).ok());
    CHECK(ac.count() == 0);
  }
  const auto y = make_y4m(30, 20, 4, 1);
  REQUIRE(io::open_frame_source_memory(y.data(), y.size(), "m.y4m", {}, &src).ok());
  REQUIRE(src->next(&f, &end).ok());
  {
    mtc_test::AllocCounter ac;
    for (int i = 0; i < 3; ++i) REQUIRE(src->next(&f, &end).ok());
    CHECK(ac.count() == 0);
  }
  io::AviWriter aw;
  REQUIRE(aw.open(d / "w.avi", 64, 48, 30, 90, 10).ok());
  const ImageU8 img = smooth_image(64, 48, 3);
  REQUIRE(aw.add(img).ok());
  {
    mtc_test::AllocCounter ac;
    for (int i = 0; i < 5; ++i) REQUIRE(aw.add(img).ok());
    CHECK(ac.count() == 0);
  }
  REQUIRE(aw.close().ok());
}

TEST_CASE("Y4M's YCbCr -> RGB rows and chroma upsampling: the SIMD level gives the scalar bytes on random rows (every tail)") {
  Prng r(19);
  const SimdLevel best = simd_level();
  MESSAGE("SIMD level " << std::string(simd_level_name(best)));
  for (int w : {1, 7, 15, 16, 17, 31, 32, 33, 64, 100, 640}) {
    std::vector<uint8_t> y(static_cast<size_t>(w));
    std::vector<int16_t> u(static_cast<size_t>(w)), v(static_cast<size_t>(w));
    for (int rep = 0; rep < 20; ++rep) {
      for (int x = 0; x < w; ++x) {
        y[size_t(x)] = uint8_t(r.next_u64() >> 56);
        // the full range of 16 x a blended sample (0..4080); every 4th row only the extremes,
        // where the clamps act
        const bool edge = rep % 4 == 3;
        u[size_t(x)] = int16_t(edge ? ((r.next_u64() >> 63) ? 4080 : 0) : int((r.next_u64() >> 32) % 4081));
        v[size_t(x)] = int16_t(edge ? ((r.next_u64() >> 63) ? 4080 : 0) : int((r.next_u64() >> 32) % 4081));
      }
      for (const bool full : {false, true}) {
        std::vector<uint8_t> ref(size_t(3 * w) + 16, 0xAB), got(size_t(3 * w) + 16, 0xAB);
        io::detail::ycc_row_scalar(y.data(), u.data(), v.data(), 0, w, full, ref.data());
        io::ycc_row_to_rgb(y.data(), u.data(), v.data(), w, full, got.data(), best);
        CHECK_MESSAGE(ref == got, "w " << w << " full " << full << " level " << std::string(simd_level_name(best)));
        std::vector<uint8_t> sc(size_t(3 * w) + 16, 0xAB);
        io::ycc_row_to_rgb(y.data(), u.data(), v.data(), w, full, sc.data(), SimdLevel::Scalar);
        CHECK(sc == ref);
      }
    }
  }
  // chroma_row: blend and both sitings' upsampling, every N (W = 2N and 2N - 1), both weightings
  for (int n : {1, 2, 3, 15, 16, 17, 31, 32, 33, 47, 48, 49, 320}) {
    std::vector<uint8_t> a(static_cast<size_t>(n)), b(static_cast<size_t>(n));
    for (int rep = 0; rep < 10; ++rep) {
      for (int k = 0; k < n; ++k) {
        a[size_t(k)] = uint8_t(rep % 4 == 3 ? 255 : r.next_u64() >> 56);
        b[size_t(k)] = uint8_t(r.next_u64() >> 56);
      }
      for (int wa : {3, 4})
        for (int w : {2 * n, 2 * n - 1})
          for (const bool co : {false, true}) {
            if (w < 1) continue;
            std::vector<int16_t> c0(size_t(n) + 8, -1), c1(size_t(n) + 8, -1), r0(size_t(w) + 8, -1), r1(size_t(w) + 8, -1);
            io::detail::chroma_row_scalar(a.data(), b.data(), wa, 0, n, w, co, c0.data(), r0.data());
            io::chroma_row(a.data(), b.data(), wa, n, w, co, c1.data(), r1.data(), best);
            CHECK_MESSAGE(c0 == c1, "n " << n << " wa " << wa);
            CHECK_MESSAGE(r0 == r1, "n " << n << " w " << w << " wa " << wa << " cosited " << co);
            CHECK(r0[size_t(w)] == -1);  // nothing written past W
            io::chroma_row(a.data(), b.data(), wa, n, w, co, c1.data(), nullptr, best);  // blend only
            CHECK(c0 == c1);
            if (n >= 2) {  // the documented siting at both ends
              CHECK(r0[0] == 4 * c0[0]);
              CHECK(r0[1] == (co ? 2 * c0[0] + 2 * c0[1] : 3 * c0[0] + c0[1]));
              CHECK(r0[size_t(2 * n - 2)] == (co ? 4 * c0[size_t(n - 1)] : 3 * c0[size_t(n - 1)] + c0[size_t(n - 2)]));
            }
          }
    }
  }
  // the scalar row is the documented formula (y4m.cpp): limited-range white, black and a grey
  const uint8_t yy[3] = {235, 16, 126};
  const int16_t uu[3] = {2048, 2048, 2048};
  uint8_t o[9];
  io::ycc_row_to_rgb(yy, uu, uu, 3, false, o, SimdLevel::Scalar);
  CHECK(o[0] == 255);
  CHECK(o[3] == 0);
  CHECK(o[6] == 128);  // 1.164383 * 110 = 128.08
}

TEST_CASE("read() then decode() gives next()'s frames and errors (Y4M keeps its planes, AVI its own frame)") {
  TempDir d;
  std::vector<uint8_t> y = make_y4m(30, 20, 5, 7);
  const size_t fb = 6 + 30 * 20 + 2 * 15 * 10;
  y.resize(y.size() - fb / 2);  // frame 4 cut short
  const std::vector<uint8_t> avi = make_avi(d / "a.avi", 64, 48, 5);
  for (int kind = 0; kind < 2; ++kind) {
    for (int64_t start : {0, 2}) {
      CAPTURE(kind);
      CAPTURE(start);
      io::FrameSourceOptions o;
      o.start = start;
      std::unique_ptr<io::FrameSource> a, b;
      const std::vector<uint8_t>& bytes = kind == 0 ? y : avi;
      REQUIRE(io::open_frame_source_memory(bytes.data(), bytes.size(), "s", o, &a).ok());
      REQUIRE(io::open_frame_source_memory(bytes.data(), bytes.size(), "s", o, &b).ok());
      std::vector<ImageU8> ref;
      const Status sa = read_all(a.get(), &ref);
      // two buffers in turn, as the pipelined loop uses them: frame q read, then decoded into q % 2
      ImageU8 buf[2];
      buf[0].reserve(b->width(), b->height(), 3);
      buf[1].reserve(b->width(), b->height(), 3);
      Status sb;
      size_t n = 0;
      for (bool end = false;;) {
        // after the first frame neither step allocates (Y4M: the planes' buffer; AVI: its frame)
        std::unique_ptr<mtc_test::AllocCounter> ac(n >= 1 ? new mtc_test::AllocCounter : nullptr);
        sb = b->read(&end);
        if (!sb.ok() || end) break;
        b->decode(&buf[n % 2]);
        if (ac) CHECK(ac->count() == 0);
        REQUIRE(n < ref.size());
        CHECK(b->frame_index() == int64_t(start + n));
        CHECK(buf[n % 2].width() == ref[n].width());
        CHECK(std::memcmp(buf[n % 2].data(), ref[n].data(), ref[n].size()) == 0);
        ++n;
      }
      CHECK(n == ref.size());
      CHECK(sa.ok() == sb.ok());
      CHECK(sa.message() == sb.message());
      if (kind == 0) CHECK_MESSAGE(sb.message().find("s: frame 4: truncated") == 0, sb.message());
    }
  }
}

TEST_CASE("still-image decoding re-plans its arena once, then decodes without the heap") {
  TempDir d;
  REQUIRE(io::write_png(d / "a.png", seeded_image(320, 240, 3, 3)).ok());
  REQUIRE(io::write_jpeg(d / "a.jpg", smooth_image(320, 240, 1), 90).ok());
  for (const std::string name : {"a.png", "a.jpg"}) {
    CAPTURE(name);
    const auto bytes = slurp(d / name);
    io::ImageDecoder dec;  // no reserve(): the first decode plans
    ImageU8 img;
    img.reserve(320, 240, 3);
    REQUIRE(dec.decode(bytes.data(), bytes.size(), name, &img).ok());
    const uint64_t fb = dec.heap_fallbacks();
    mtc_test::AllocCounter ac;
    for (int i = 0; i < 3; ++i) REQUIRE(dec.decode(bytes.data(), bytes.size(), name, &img).ok());
    CHECK(ac.count() == 0);
    CHECK(dec.heap_fallbacks() == fb);
    MESSAGE(name << ": arena " << dec.arena_capacity() << " bytes for 320x240");
  }
}

TEST_CASE("every fuzz seed (real ffmpeg output and our writers' files) reads cleanly") {
  size_t n = 0;
  for (const char* kind : {"image", "y4m", "avi"}) {
    const std::string dir = mtc_test::repo_path(std::string("fuzz/corpus/") + kind);
    const std::string ls = run_sh("ls '" + dir + "'");
    size_t start = 0;
    for (size_t e; (e = ls.find('\n', start)) != std::string::npos; start = e + 1) {
      const std::string path = dir + "/" + ls.substr(start, e - start);
      CAPTURE(path);
      std::unique_ptr<io::FrameSource> src;
      Status s = io::open_frame_source(path, {}, &src);
      REQUIRE_MESSAGE(s.ok(), s.message());
      std::vector<ImageU8> frames;
      s = read_all(src.get(), &frames);
      CHECK_MESSAGE(s.ok(), s.message());
      CHECK(!frames.empty());
      if (src->frame_count() > 0) CHECK(int64_t(frames.size()) == src->frame_count());
      ++n;
    }
  }
  CHECK(n >= 15);
  // Inputs fuzz/fuzz_image.cpp and fuzz_avi.cpp found overflowing stb's Huffman table builder.
  for (const std::string name : {"fuzz_jpeg_dht_overflow.jpg", "fuzz_jpeg_dht_overflow2.jpg"}) {
    const auto crash = slurp(mtc_test::repo_path("fixtures/io/" + name));
    io::ImageDecoder dec;
    ImageU8 img;
    Status s = dec.decode(crash.data(), crash.size(), name, &img);
    CHECK_MESSAGE(s.message().find(name + ": corrupt JPEG (a Huffman table declares") == 0, s.message());
  }
  {
    const auto big = slurp(mtc_test::repo_path("fixtures/io/fuzz_png_chunk_claims_8mb.png"));
    io::ImageDecoder dec;
    ImageU8 img;
    Status s = dec.decode(big.data(), big.size(), "claims.png", &img);
    CHECK_MESSAGE(s.message().find("claims.png: corrupt or truncated PNG (chunk") == 0, s.message());
    CHECK(dec.heap_fallbacks() == 0);  // refused before stb sized anything
  }
  {
    // An empty IDAT before any image data (stb would memcpy into a null buffer): refused.
    const auto bad = slurp(mtc_test::repo_path("fixtures/io/fuzz_png_empty_idat.png"));
    io::ImageDecoder dec;
    ImageU8 img;
    Status s = dec.decode(bad.data(), bad.size(), "idat.png", &img);
    CHECK_MESSAGE(s.message().find("idat.png: corrupt PNG (empty IDAT chunk at byte") == 0, s.message());
  }
  {
    // A 16x16 8-bit BMP with a 3-entry palette whose pixels use entry 96: refused (stb would
    // look it up in uninitialised memory and decode differently each time).
    const auto bad = slurp(mtc_test::repo_path("fixtures/io/fuzz_bmp_index_past_palette.bmp"));
    io::ImageDecoder dec;
    ImageU8 img;
    Status s = dec.decode(bad.data(), bad.size(), "pal.bmp", &img);
    CHECK_MESSAGE(s.message().find("pal.bmp: corrupt BMP (pixel 0,0 uses palette entry 96 of 3)") == 0, s.message());
    // A short palette whose entries cover every pixel stays valid: 3x2, 8 bpp, 2 entries.
    std::vector<uint8_t> ok(14 + 40 + 2 * 4 + 2 * 4, 0);
    auto put32 = [&](size_t o, uint32_t v) { for (int i = 0; i < 4; ++i) ok[o + size_t(i)] = uint8_t(v >> (8 * i)); };
    ok[0] = 'B', ok[1] = 'M';
    put32(2, uint32_t(ok.size()));
    put32(10, 14 + 40 + 2 * 4);  // pixel data after a 2-entry palette
    put32(14, 40), put32(18, 3), put32(22, 2);
    ok[26] = 1, ok[28] = 8;
    const uint8_t pal[8] = {0, 0, 255, 0, 255, 0, 0, 0};  // BGRx: red, blue
    std::memcpy(&ok[54], pal, 8);
    const uint8_t px[8] = {0, 1, 0, 0, 1, 1, 1, 0};  // bottom row 0 1 0, top row 1 1 1 (rows padded to 4)
    std::memcpy(&ok[62], px, 8);
    REQUIRE_MESSAGE(dec.decode(ok.data(), ok.size(), "short_palette.bmp", &img).ok(), "short palette BMP");
    CHECK(img.width() == 3);
    CHECK(img.at(0, 1, 0) == 255);  // bottom-left: red
    CHECK(img.at(1, 1, 2) == 255);  // bottom-middle: blue
    CHECK(img.at(0, 0, 2) == 255);  // top-left: blue
  }
  for (const char* name : {"fixtures/io/fuzz_jpeg_unwritten_1.jpg", "fixtures/io/fuzz_jpeg_unwritten_2.jpg"}) {
    // JPEGs whose decode leaves some of stb's buffers unwritten: the pixels are the same from a
    // fresh decoder and from one whose arena holds another image's bytes (they were not: the
    // unwritten bytes reached the output).
    CAPTURE(name);
    const auto bytes = slurp(mtc_test::repo_path(name));
    REQUIRE(!bytes.empty());
    io::ImageDecoder fresh, reused;
    ImageU8 a, b, other;
    REQUIRE(fresh.decode(bytes.data(), bytes.size(), name, &a).ok());
    std::vector<uint8_t> noise_jpg;  // an image of noise, decoded first to fill the reused arena
    {
      ImageU8 noise(96, 96, 3);
      uint32_t x = 12345;
      for (size_t i = 0; i < noise.size(); ++i) noise.data()[i] = uint8_t((x = x * 1664525u + 1013904223u) >> 24);
      REQUIRE(io::encode_jpeg(noise, 95, &noise_jpg).ok());
    }
    REQUIRE(reused.decode(noise_jpg.data(), noise_jpg.size(), "noise.jpg", &other).ok());
    REQUIRE(reused.decode(bytes.data(), bytes.size(), name, &b).ok());
    REQUIRE(a.size() == b.size());
    CHECK(std::memcmp(a.data(), b.data(), a.size()) == 0);
  }
  std::unique_ptr<io::FrameSource> src;
  REQUIRE(io::open_frame_source(mtc_test::repo_path("fixtures/io/fuzz_avi_dht_overflow.avi"), {}, &src).ok());
  std::vector<ImageU8> frames;
  Status s = read_all(src.get(), &frames);
  CHECK_MESSAGE(s.message().find("frame 0: corrupt JPEG (a Huffman table declares") != std::string::npos, s.message());
}

TEST_CASE("full disk: writers report 'disk full' and leave no corrupt file (tmpfs, root only)") {
  if (geteuid() != 0) {
    MESSAGE("skipped: mounting a tmpfs needs root");
    return;
  }
  const std::string mnt = "/tmp/mtc_full_" + std::to_string(getpid());
  ::mkdir(mnt.c_str(), 0700);
  int rc = 0;
  const std::string m = run_sh("mount -t tmpfs -o size=64k tmpfs '" + mnt + "'", &rc);
  if (rc != 0) {
    MESSAGE("skipped: cannot mount a tmpfs here: " << m);
    ::rmdir(mnt.c_str());
    return;
  }
  struct Unmount {
    std::string p;
    ~Unmount() {
      std::system(("umount '" + p + "'").c_str());
      ::rmdir(p.c_str());
    }
  } um{mnt};
  const ImageU8 noise = seeded_image(256, 256, 3, 77);  // ~196 KB, incompressible
  Status s = io::write_png(mnt + "/big.png", noise);
  REQUIRE_FALSE(s.ok());
  CHECK_MESSAGE(s.message().find("disk full") != std::string::npos, s.message());
  CHECK_FALSE(exists(mnt + "/big.png"));
  CHECK_FALSE(exists(mnt + "/big.png.tmp"));

  Status sa;
  {
    io::AviWriter aw;
    REQUIRE(aw.open(mnt + "/v.avi", 256, 256, 25, 100, 100).ok());
    for (int i = 0; i < 100 && sa.ok(); ++i) sa = aw.add(noise);
    Status sc = aw.close();
    if (sa.ok()) sa = sc;
  }
  REQUIRE_FALSE(sa.ok());
  CHECK_MESSAGE(sa.message().find("disk full") != std::string::npos, sa.message());
  std::remove((mnt + "/v.avi").c_str());

  io::ParamsWriter pw;
  REQUIRE(pw.open(mnt + "/params.jsonl").ok());
  std::vector<float> theta(62 * 3, 0.123456f);
  io::FrameParams p;
  p.person = true;
  p.theta = theta.data();
  p.joint_count = 62;
  Status sp;
  int written = 0;
  for (; written < 10000 && sp.ok(); ++written) {
    p.frame = written;
    sp = pw.write(p);
  }
  REQUIRE_FALSE(sp.ok());
  CHECK_MESSAGE(sp.message().find("disk full") != std::string::npos, sp.message());
  pw.close();
  const auto bytes = slurp(mnt + "/params.jsonl");
  const std::string txt(bytes.begin(), bytes.end());
  // Every newline-terminated line is one whole record.
  size_t lines = 0;
  for (size_t i = 0, e; (e = txt.find('\n', i)) != std::string::npos; i = e + 1, ++lines)
    CHECK((txt.compare(i, 11, "{\"schema\":\"") == 0 && txt[e - 1] == '}'));
  CHECK(lines >= 1);
  MESSAGE("params.jsonl on a 64 KiB disk: " << lines << " whole lines before '" << sp.message() << "'");
}

}  // TEST_SUITE
