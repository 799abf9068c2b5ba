// fuzz/make_corpus.cpp — writes the seed files of fuzz/corpus/ that mtc's own writers make
// (run by fuzz/make_corpus.sh; the ffmpeg-made seeds come from the script itself).
//   make_corpus OUTDIR   -> OUTDIR/{image,avi,container}/...
//   make_corpus --reduce-body IN.mtcmodel OUT.mtcmodel
//       a copy of the real body model with 1 shape basis, 1 expression basis and 1 hold-out
//       frame (the metadata's name lists cut to match): every other tensor is the real one, so
//       the fuzz/corpus/model/ seed is a valid model a quarter the size of models/body.mtcmodel.
#include <cstdio>
#include <string>
#include <vector>

#include "core/container.h"
#include "core/prng.h"
#include "io/avi_writer.h"
#include "io/file.h"
#include "io/image_codec.h"

using namespace mtc;

static ImageU8 pattern(int w, int h, int c, uint64_t seed) {
  ImageU8 img(w, h, c);
  Prng r(seed);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < c; ++k) img.at(x, y, k) = uint8_t((x * 16 + y * 8 + k * 50) ^ (r.next_u64() >> 60));
  return img;
}

// IMG as a 24-bit BMP with a negative height (rows stored top-down), which no ffmpeg pixel format
// writes: BITMAPFILEHEADER + BITMAPINFOHEADER, rows padded to 4 bytes, BGR.
static Status write_bmp_top_down(const std::string& path, const ImageU8& img) {
  const int w = img.width(), h = img.height();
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
  p32(22, uint32_t(-h));
  b[26] = 1, b[28] = 24;
  p32(34, uint32_t(data));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) b[54 + size_t(y) * stride + size_t(x) * 3 + size_t(2 - c)] = img.at(x, y, c);
  return io::write_file_atomic(path, b.data(), b.size());
}

static int fail(const Status& s) {
  std::fprintf(stderr, "make_corpus: %s\n", s.message().c_str());
  return 1;
}

static int reduce_body(const std::string& in, const std::string& out) {
  Container c;
  Status s = Container::open_file(in, &c);
  if (!s.ok()) return fail(s);
  ContainerWriter w("BODY");
  for (const TensorView& t : c.tensors()) {
    std::vector<int64_t> shape = t.shape;
    if (t.name == "shape_basis" || t.name == "expr_basis" || t.name == "cmu_holdout_theta") shape[0] = 1;
    uint64_t n = dtype_size(t.dtype);
    for (int64_t d : shape) n *= uint64_t(d);
    if (!(s = w.add(t.name, t.dtype, shape, t.data, size_t(n))).ok()) return fail(s);
  }
  // keep the first name of each list
  std::string meta, line;
  for (size_t a = 0; a < c.metadata().size();) {
    size_t b = c.metadata().find('\n', a);
    if (b == std::string::npos) b = c.metadata().size();
    line = c.metadata().substr(a, b - a);
    a = b + 1;
    if (line.rfind("shape_names=", 0) == 0 || line.rfind("expr_names=", 0) == 0) line = line.substr(0, line.find(','));
    meta += line + "\n";
  }
  w.set_metadata(meta);
  if (!(s = w.write_file(out)).ok()) return fail(s);
  return 0;
}

int main(int argc, char** argv) {
  if (argc == 4 && std::string(argv[1]) == "--reduce-body") return reduce_body(argv[2], argv[3]);
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_corpus OUTDIR\n");
    return 2;
  }
  const std::string out = argv[1];
  Status s;
  if (!(s = io::write_png(out + "/image/tiny_rgb.png", pattern(8, 6, 3, 1))).ok()) return fail(s);
  if (!(s = io::write_png(out + "/image/one_px.png", pattern(1, 1, 3, 2))).ok()) return fail(s);
  if (!(s = io::write_png(out + "/image/grey.png", pattern(5, 3, 1, 3))).ok()) return fail(s);
  if (!(s = io::write_png(out + "/image/rgba.png", pattern(4, 4, 4, 4))).ok()) return fail(s);
  if (!(s = io::write_jpeg(out + "/image/tiny.jpg", pattern(16, 16, 3, 5), 75)).ok()) return fail(s);
  if (!(s = io::write_jpeg(out + "/image/grey.jpg", pattern(9, 7, 1, 6), 75)).ok()) return fail(s);
  if (!(s = write_bmp_top_down(out + "/image/top_down_13x7.bmp", pattern(13, 7, 3, 7))).ok()) return fail(s);
  io::AviWriter aw;
  if (!(s = aw.open(out + "/avi/ours_16x16x3.avi", 16, 16, 25, 70, 3)).ok()) return fail(s);
  for (int f = 0; f < 3; ++f)
    if (!(s = aw.add(pattern(16, 16, 3, 10 + uint64_t(f)))).ok()) return fail(s);
  if (!(s = aw.close()).ok()) return fail(s);
  {
    ContainerWriter w("NET");
    const float a[6] = {1, 2, 3, 4, 5, 6};
    const uint16_t h[4] = {0x3c00, 0x4000, 0xc000, 0x0001};
    const int32_t i[2] = {-1, 7};
    if (!(s = w.add("conv/w", DType::F32, {2, 3}, a, sizeof a)).ok()) return fail(s);
    if (!(s = w.add("conv/b", DType::F16, {4}, h, sizeof h)).ok()) return fail(s);
    if (!(s = w.add("shape", DType::I32, {2}, i, sizeof i)).ok()) return fail(s);
    w.set_metadata("graph=fuzz\ninput=x\n");
    if (!(s = w.write_file(out + "/container/small.mtcnet")).ok()) return fail(s);
  }
  {
    ContainerWriter w("BODY");
    const float v[3] = {0.5f, -1, 2};
    if (!(s = w.add("v", DType::F32, {1, 3}, v, sizeof v)).ok()) return fail(s);
    if (!(s = w.add("scalar", DType::F32, {}, v, 4)).ok()) return fail(s);
    if (!(s = w.write_file(out + "/container/body.mtcmodel")).ok()) return fail(s);
  }
  {
    ContainerWriter w("NET");
    if (!(s = w.write_file(out + "/container/empty.mtcnet")).ok()) return fail(s);
  }
  return 0;
}
