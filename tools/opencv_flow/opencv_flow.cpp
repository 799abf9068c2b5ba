// tools/opencv_flow — the peer check for src/flow: OpenCV 4.6's cv::calcOpticalFlowFarneback
// (Debian libopencv-dev) with the same parameters as mtc::flow::Farneback. A tools-only
// program: it links OpenCV and libmtc.a; mtc itself never links OpenCV.
//
//   opencv_flow golden PREV NEXT OUT STRIDE [--gaussian]
//       OpenCV's flow PREV -> NEXT, sampled every STRIDE pixels, quantised to 1/64 px (int16),
//       written as an mtc container (kind "FLOW"): tensor "flow" i16 [rows, cols, 2] holding
//       round(64 * flow(x = c * STRIDE, y = r * STRIDE)); metadata lists the parameters, the
//       stride, the quantisation and CRC-32s of the two grey frames (so the test can tell when
//       its decoded frames differ from the ones the golden was made from).
//   opencv_flow compare PREV NEXT [--gaussian]     mean / max |mtc - OpenCV| (dense)
//   opencv_flow bench PREV NEXT [W H [REPS]]       both single-threaded, same run, frames
//                                                  resized to W x H (default 640 x 480)
// Parameters: pyr_scale 0.5, levels 3, winsize 15, iterations 3, poly_n 5, poly_sigma 1.2.
// Images are read with cv::imread as grey.
#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "core/container.h"
#include "core/crc32.h"
#include "flow/farneback.h"

namespace {

mtc::flow::FarnebackParams params(bool gaussian) {
  mtc::flow::FarnebackParams p;
  p.pyr_scale = 0.5;
  p.levels = 3;
  p.winsize = 15;
  p.iterations = 3;
  p.poly_n = 5;
  p.poly_sigma = 1.2;
  p.gaussian_window = gaussian;
  return p;
}

void cv_flow(const cv::Mat& a, const cv::Mat& b, const mtc::flow::FarnebackParams& p, cv::Mat* flow) {
  cv::calcOpticalFlowFarneback(a, b, *flow, p.pyr_scale, p.levels, p.winsize, p.iterations, p.poly_n, p.poly_sigma,
                               p.gaussian_window ? cv::OPTFLOW_FARNEBACK_GAUSSIAN : 0);
}

mtc::ImageU8 to_mtc(const cv::Mat& m) {
  mtc::ImageU8 img(m.cols, m.rows, 1);
  for (int y = 0; y < m.rows; ++y) std::memcpy(img.row(y), m.ptr<uint8_t>(y), size_t(m.cols));
  return img;
}

bool mtc_flow(const cv::Mat& a, const cv::Mat& b, const mtc::flow::FarnebackParams& p, mtc::flow::Farneback* fb,
              mtc::ImageF* out) {
  const mtc::ImageU8 A = to_mtc(a), B = to_mtc(b);
  const mtc::Status st = fb->compute(A, B, out);
  if (!st.ok()) std::fprintf(stderr, "mtc flow: %s\n", st.message().c_str());
  (void)p;
  return st.ok();
}

cv::Mat read_grey(const char* path) {
  cv::Mat m = cv::imread(path, cv::IMREAD_GRAYSCALE);
  if (m.empty()) {
    std::fprintf(stderr, "opencv_flow: cannot read image %s\n", path);
    std::exit(1);
  }
  return m;
}

uint32_t crc_of(const cv::Mat& m) {
  uint32_t c = 0;
  for (int y = 0; y < m.rows; ++y) c = mtc::crc32_update(c, m.ptr<uint8_t>(y), size_t(m.cols));
  return c;
}

int usage() {
  std::fprintf(stderr,
               "usage: opencv_flow golden PREV NEXT OUT STRIDE [--gaussian]\n"
               "       opencv_flow compare PREV NEXT [--gaussian]\n"
               "       opencv_flow bench PREV NEXT [W H [REPS]]\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) return usage();
  const std::string mode = argv[1];
  cv::setNumThreads(1);
  cv::Mat a = read_grey(argv[2]), b = read_grey(argv[3]);
  if (a.size() != b.size()) {
    std::fprintf(stderr, "opencv_flow: %s and %s differ in size\n", argv[2], argv[3]);
    return 1;
  }
  bool gaussian = false;
  for (int i = 4; i < argc; ++i) gaussian = gaussian || std::string(argv[i]) == "--gaussian";
  const mtc::flow::FarnebackParams p = params(gaussian);

  if (mode == "golden") {
    if (argc < 6) return usage();
    const int stride = std::atoi(argv[5]);
    if (stride < 1) return usage();
    cv::Mat f;
    cv_flow(a, b, p, &f);
    const int rows = (a.rows + stride - 1) / stride, cols = (a.cols + stride - 1) / stride;
    std::vector<int16_t> q(size_t(rows) * cols * 2);
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c < cols; ++c) {
        const cv::Vec2f v = f.at<cv::Vec2f>(r * stride, c * stride);
        for (int k = 0; k < 2; ++k)
          q[(size_t(r) * cols + c) * 2 + k] = int16_t(std::lround(std::max(-511.f, std::min(511.f, v[k])) * 64));
      }
    mtc::ContainerWriter w("FLOW");
    mtc::Status st = w.add("flow", mtc::DType::I16, {rows, cols, 2}, q.data(), q.size() * sizeof(int16_t));
    char meta[1024];
    std::snprintf(meta, sizeof meta,
                  "producer=tools/opencv_flow golden (OpenCV %s calcOpticalFlowFarneback)\n"
                  "pyr_scale=%g\nlevels=%d\nwinsize=%d\niterations=%d\npoly_n=%d\npoly_sigma=%g\ngaussian=%d\n"
                  "width=%d\nheight=%d\nstride=%d\nquant=64\nprev_crc32=%08x\nnext_crc32=%08x\n",
                  CV_VERSION, p.pyr_scale, p.levels, p.winsize, p.iterations, p.poly_n, p.poly_sigma,
                  int(p.gaussian_window), a.cols, a.rows, stride, crc_of(a), crc_of(b));
    w.set_metadata(meta);
    if (st.ok()) st = w.write_file(argv[4]);
    if (!st.ok()) {
      std::fprintf(stderr, "opencv_flow: %s\n", st.message().c_str());
      return 1;
    }
    std::printf("wrote %s: %dx%d samples (stride %d) of OpenCV %s flow for %dx%d frames\n", argv[4], cols, rows, stride,
                CV_VERSION, a.cols, a.rows);
    return 0;
  }

  if (mode == "compare") {
    cv::Mat f;
    cv_flow(a, b, p, &f);
    mtc::flow::Farneback fb;
    mtc::ImageF ours;
    if (!fb.init(a.cols, a.rows, p).ok() || !mtc_flow(a, b, p, &fb, &ours)) return 1;
    double sum = 0, worst = 0, mag = 0;
    for (int y = 0; y < a.rows; ++y)
      for (int x = 0; x < a.cols; ++x) {
        const cv::Vec2f v = f.at<cv::Vec2f>(y, x);
        const double d = std::hypot(v[0] - ours.at(x, y, 0), v[1] - ours.at(x, y, 1));
        sum += d;
        worst = std::max(worst, d);
        mag += std::hypot(v[0], v[1]);
      }
    const double n = double(a.rows) * a.cols;
    std::printf("%dx%d: mean |flow| %.4f px, mean |mtc - opencv| %.3g px, max %.3g px\n", a.cols, a.rows, mag / n,
                sum / n, worst);
    return 0;
  }

  if (mode == "bench") {
    int W = 640, H = 480, reps = 10;
    if (argc >= 6) {
      W = std::atoi(argv[4]);
      H = std::atoi(argv[5]);
    }
    if (argc >= 7) reps = std::atoi(argv[6]);
    cv::Mat A, B;
    cv::resize(a, A, cv::Size(W, H), 0, 0, cv::INTER_LINEAR);
    cv::resize(b, B, cv::Size(W, H), 0, 0, cv::INTER_LINEAR);
    mtc::flow::Farneback fb;
    if (!fb.init(W, H, p).ok()) return 1;
    const mtc::ImageU8 MA = to_mtc(A), MB = to_mtc(B);
    mtc::ImageF ours;
    ours.reserve(W, H, 2);
    cv::Mat f;
    using clk = std::chrono::steady_clock;
    double best_cv = 1e30, best_mtc = 1e30;
    for (int r = 0; r < reps; ++r) {  // interleaved so both see the same machine load
      auto t0 = clk::now();
      cv_flow(A, B, p, &f);
      auto t1 = clk::now();
      if (!fb.compute(MA, MB, &ours).ok()) return 1;
      auto t2 = clk::now();
      best_cv = std::min(best_cv, std::chrono::duration<double, std::milli>(t1 - t0).count());
      best_mtc = std::min(best_mtc, std::chrono::duration<double, std::milli>(t2 - t1).count());
    }
    std::printf("farneback %dx%d (levels %d, winsize %d, iterations %d, poly_n %d, sigma %.1f, %s window), 1 thread, "
                "best of %d:\n  mtc    %8.2f ms\n  opencv %8.2f ms (OpenCV %s)\n  ratio mtc/opencv %.2fx\n",
                W, H, p.levels, p.winsize, p.iterations, p.poly_n, p.poly_sigma, gaussian ? "gaussian" : "box", reps,
                best_mtc, best_cv, CV_VERSION, best_mtc / best_cv);
    return 0;
  }
  return usage();
}
