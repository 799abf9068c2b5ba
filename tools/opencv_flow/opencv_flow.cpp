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
//   opencv_flow bench PREV NEXT [W H [REPS]] [--gaussian] [--winsize N]
//                                                  both single-threaded, same run, frames
//                                                  resized to W x H (default 640 x 480)
//   opencv_flow chain PREV NEXT [THREADS [REPS]]   times the stage-3 image chain at 640x480 on
//       a synthetic person-sized textured mesh (6962 vertices, ROI ~230 x 410 px): rasterize,
//       T (Eq. 3.12), rasterize the estimate, R (Eq. 3.13), flow both ways on the ROI + the
//       forward-backward check (mtc::flow::VertexFlowTargets), with an mtc ThreadPool; PREV
//       and NEXT provide the texture and background. For reference, OpenCV's flow on the same
//       ROI (both ways) with cv::setNumThreads(THREADS).
// Parameters: pyr_scale 0.5, levels 3, winsize 15 (--winsize N), iterations 3, poly_n 5, poly_sigma 1.2,
// box window (--gaussian: Gaussian).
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
#include "core/thread_pool.h"
#include "flow/farneback.h"
#include "flow/vertex_targets.h"
#include "render/raster.h"
#include "render/texture.h"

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
               "       opencv_flow bench PREV NEXT [W H [REPS]]\n"
               "       opencv_flow chain PREV NEXT [THREADS [REPS]]\n");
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
  int winsize = 0;  // 0: the default 15
  for (int i = 4; i < argc; ++i) {
    gaussian = gaussian || std::string(argv[i]) == "--gaussian";
    if (std::string(argv[i]) == "--winsize" && i + 1 < argc) winsize = std::atoi(argv[i + 1]);
  }
  mtc::flow::FarnebackParams p = params(gaussian);
  if (winsize > 0) p.winsize = winsize;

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

  if (mode == "chain") {
    const int threads = argc >= 5 ? std::max(1, std::atoi(argv[4])) : 2, reps = argc >= 6 ? std::atoi(argv[5]) : 10;
    constexpr int W = 640, H = 480, kGx = 58, kGy = 118, kA = 512;
    cv::Mat A, B, Ac, Bc;
    cv::resize(a, A, cv::Size(W, H), 0, 0, cv::INTER_LINEAR);
    cv::resize(b, B, cv::Size(W, H), 0, 0, cv::INTER_LINEAR);
    cv::cvtColor(A, Ac, cv::COLOR_GRAY2RGB);
    cv::cvtColor(B, Bc, cv::COLOR_GRAY2RGB);
    mtc::ImageU8 frame0(W, H, 3), frame1(W, H, 3);
    for (int y = 0; y < H; ++y) {
      std::memcpy(frame0.row(y), Ac.ptr<uint8_t>(y), size_t(W) * 3);
      std::memcpy(frame1.row(y), Bc.ptr<uint8_t>(y), size_t(W) * 3);
    }
    // A person-sized bent sheet 0.55 m x 1.1 m at 2.6 m: ~230 x 410 px.
    std::vector<double> V0, V1;
    std::vector<float> uv;
    std::vector<int32_t> T;
    for (int j = 0; j <= kGy; ++j)
      for (int i = 0; i <= kGx; ++i) {
        const double s = double(i) / kGx, t = double(j) / kGy, ang = (s - 0.5) * 2.0;
        const double x = 0.33 * std::sin(ang), y = (t - 0.5) * 1.1, z = 2.6 - 0.33 * std::cos(ang);
        V0.insert(V0.end(), {x, y, z});
        V1.insert(V1.end(), {x + 0.01, y - 0.005, z});
        uv.insert(uv.end(), {float(s), float(t)});
      }
    for (int j = 0; j < kGy; ++j)
      for (int i = 0; i < kGx; ++i) {
        const int p = j * (kGx + 1) + i, q = p + 1, r = p + kGx + 1, s = r + 1;
        T.insert(T.end(), {p, q, s, p, s, r});
      }
    const int nv = int(V0.size() / 3), nt = int(T.size() / 3);
    const mtc::PinholeCamera cam = mtc::PinholeCamera::default_for(W, H);
    mtc::ThreadPool pool(threads);
    mtc::render::Rasterizer rast;
    mtc::render::TextureMapper tm;
    mtc::render::TextureAtlas atlas;
    mtc::flow::VertexFlowTargets vt;
    if (!rast.init(W, H, nv).ok() || !tm.init(kA, kA, 3, nt, T.data(), nv, {uv.data(), nv, nullptr}, &pool).ok() ||
        !vt.init(W, H, nv, mtc::flow::TargetOptions(), &pool).ok())
      return 1;
    tm.make_atlas(&atlas);
    mtc::ImageU8 synth(W, H, 3);
    std::vector<double> vpx(2 * size_t(nv)), dest(2 * size_t(nv));
    std::vector<uint8_t> vis(nv), ok(nv);
    using clk = std::chrono::steady_clock;
    auto ms = [](clk::time_point x, clk::time_point y) { return std::chrono::duration<double, std::milli>(y - x).count(); };
    double best[6] = {1e30, 1e30, 1e30, 1e30, 1e30, 1e30};
    int kept = 0;
    cv::setNumThreads(threads);
    cv::Mat sg, fg, ff, fbk;
    double best_cv = 1e30;
    for (int r = 0; r < reps; ++r) {
      const mtc::render::MeshView m0{V0.data(), nv, T.data(), nt}, m1{V1.data(), nv, T.data(), nt};
      auto t0 = clk::now();
      if (!rast.rasterize(cam, m0).ok()) return 1;
      auto t1 = clk::now();
      if (!tm.extract(frame0, cam, m0, rast, &atlas).ok()) return 1;
      auto t2 = clk::now();
      if (!rast.rasterize(cam, m1).ok()) return 1;
      auto t3 = clk::now();
      if (!tm.render(rast, atlas, &frame1, &synth, nullptr).ok()) return 1;
      auto t4 = clk::now();
      std::copy(rast.vertex_pixels(), rast.vertex_pixels() + 2 * nv, vpx.begin());
      std::copy(rast.vertex_visible(), rast.vertex_visible() + nv, vis.begin());
      const mtc::Status st = vt.compute(synth, frame1, vpx.data(), vis.data(), nv, dest.data(), ok.data(), &kept);
      if (!st.ok()) {
        std::fprintf(stderr, "%s\n", st.message().c_str());
        return 1;
      }
      auto t5 = clk::now();
      const double d[6] = {ms(t0, t1), ms(t1, t2), ms(t2, t3), ms(t3, t4), ms(t4, t5), ms(t0, t5)};
      for (int k = 0; k < 6; ++k) best[k] = std::min(best[k], d[k]);
      // OpenCV reference: the same two flows on the same ROI.
      const mtc::flow::Roi roi = vt.roi();
      cv::Mat S(H, W, CV_8UC3, synth.data());
      cv::cvtColor(S(cv::Rect(roi.x, roi.y, roi.width, roi.height)), sg, cv::COLOR_RGB2GRAY);
      fg = B(cv::Rect(roi.x, roi.y, roi.width, roi.height)).clone();
      auto c0 = clk::now();
      cv_flow(sg, fg, params(false), &ff);
      cv_flow(fg, sg, params(false), &fbk);
      best_cv = std::min(best_cv, ms(c0, clk::now()));
    }
    const mtc::flow::Roi roi = vt.roi();
    std::printf("stage-3 image chain, 640x480, %d vertices / %d triangles, atlas %dx%d, ROI %dx%d, %d threads, best of %d:\n"
                "  rasterize M_i           %7.2f ms\n  extract T_i (Eq. 3.12) %7.2f ms\n  rasterize M_i+1        %7.2f ms\n"
                "  synthetic R (Eq. 3.13) %7.2f ms\n  flow x2 + fb check     %7.2f ms (%d of %d visible kept)\n"
                "  total                  %7.2f ms\n  (OpenCV's two flows on the same ROI, %d threads: %.2f ms)\n",
                nv, nt, kA, kA, roi.width, roi.height, threads, reps, best[0], best[1], best[2], best[3], best[4], kept,
                int(std::count(vis.begin(), vis.end(), 1)), best[5], threads, best_cv);
    return 0;
  }
  return usage();
}
