// app/cmd_fit.cpp — `mtc fit`: stage 2 (src/fit/) on stage 1's measurements, or stage 1 + 2
// directly on an image / folder of frames / video.
//
//   mtc fit MEAS.json [MEAS.json ...] -o OUT.jsonl     measurement files (mtc landmarks output)
//   mtc fit DIR -o OUT.jsonl                           every *.json in DIR, natural order
//   mtc fit IMAGE|FRAMES_DIR|VIDEO --stage1 -o OUT.jsonl [--models DIR]   run stage 1 first
// Options: --model FILE (the body model; default models/body.mtcmodel from `make models`, and
// when that is missing the synthetic skeleton of fit/skeleton.h), --focal F (px; default max(W, H), core/camera.h), --shape-frames N (φ estimated over the
// first N frames, then fixed; default 5), --pof-scale S (multiplies App. D's w_POF: the
// orientations from the nets' world landmarks are less precise than the paper's POFs), --overlay DIR (PNG per frame: measured 2D keypoints red,
// fitted keypoints and parts green; needs image input), --cold (no warm start).
// Output: one JSON object per frame, schema "mtc.fit/1":
//   {"schema":"mtc.fit/1","frame":i,"model":"synthetic-skeleton","found":bool,
//    "theta":[[ax,ay,az] x 62] (axis-angle, radians, model/body_model.h layout),"phi":[...],
//    "t":[x,y,z] (camera metres),"cost":F,"rms_reproj_px":..,"median_reproj_px":..,
//    "converged":bool,"warm":bool,"ms":..}
// "model" names what was fitted: "body" (--model) or "synthetic-skeleton".
#include <dirent.h>
#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "app/commands.h"
#include "core/camera.h"
#include "core/thread_pool.h"
#include "fit/fitter.h"
#include "fit/from_measurements.h"
#include "fit/model_source.h"
#include "fit/skeleton.h"
#include "io/frame_source.h"
#include "io/image_codec.h"
#include "measure/frontend.h"
#include "measure/overlay.h"

namespace {

int usage() {
  std::fprintf(stderr,
               "usage: mtc fit MEAS.json... | DIR -o OUT.jsonl [--model FILE] [--focal F] [--shape-frames N] [--cold]\n"
               "       mtc fit IMAGE|FRAMES_DIR|VIDEO --stage1 -o OUT.jsonl [--models DIR] [--overlay DIR]\n"
               "                [--model FILE] [--focal F] [--shape-frames N] [--cold] [--threads N] [--residuals]\n");
  return 2;
}

bool ends_with(const std::string& s, const char* suf) {
  const size_t n = std::strlen(suf);
  return s.size() >= n && s.compare(s.size() - n, n, suf) == 0;
}
bool is_dir(const std::string& p) {
  struct stat st;
  return stat(p.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}
mtc::Status read_text(const std::string& path, std::string* out) {
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return mtc::Status::Errorf("%s: cannot open", path.c_str());
  out->clear();
  char buf[65536];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) {
    out->append(buf, n);
    if (out->size() > (64u << 20)) {
      std::fclose(f);
      return mtc::Status::Errorf("%s: larger than 64 MB, not a measurements file", path.c_str());
    }
  }
  std::fclose(f);
  return mtc::Status::Ok();
}

void write_frame(FILE* out, int frame, bool found, const mtc::fit::Layout& L, const double* psi,
                 const mtc::fit::FitReport& rep, bool warm, double ms, const char* model) {
  std::fprintf(out, "{\"schema\":\"mtc.fit/1\",\"frame\":%d,\"model\":\"%s\",\"found\":%s",
               frame, model, found ? "true" : "false");
  std::fprintf(out, ",\"theta\":[");
  for (int j = 0; j < L.num_joints; ++j)
    std::fprintf(out, "%s[%.6f,%.6f,%.6f]", j ? "," : "", psi[3 * j], psi[3 * j + 1], psi[3 * j + 2]);
  std::fprintf(out, "],\"phi\":[");
  for (int k = 0; k < L.num_shape; ++k) std::fprintf(out, "%s%.6f", k ? "," : "", psi[L.col_phi(k)]);
  std::fprintf(out, "],\"sigma\":[");
  for (int k = 0; k < L.num_expr; ++k) std::fprintf(out, "%s%.6f", k ? "," : "", psi[L.col_sigma(k)]);
  const double* t = psi + L.col_t();
  std::fprintf(out, "],\"t\":[%.6f,%.6f,%.6f],\"cost\":%.6g,\"rms_reproj_px\":%.4f,"
               "\"median_reproj_px\":%.4f,\"converged\":%s,\"warm\":%s,\"ms\":%.3f}\n",
               t[0], t[1], t[2], rep.cost, rep.rms_reproj_px, rep.median_reproj_px,
               rep.converged ? "true" : "false", warm ? "true" : "false", ms);
}

void draw_fit(mtc::ImageU8* img, mtc::fit::KeypointSource& skel, const mtc::PinholeCamera& cam,
              const double* psi, const mtc::fit::FitFrame& f) {
  using namespace mtc;
  const fit::Layout& L = skel.layout();
  int ids[fit::kMaxKeypoints];
  double X[3 * fit::kMaxKeypoints], uv[2 * fit::kMaxKeypoints];
  for (int k = 0; k < L.num_keypoints; ++k) ids[k] = k;
  skel.keypoints(psi, ids, L.num_keypoints, X, nullptr);
  for (int k = 0; k < L.num_keypoints; ++k) cam.project(X + 3 * k, uv + 2 * k);
  for (int p = 0; p < L.num_parts; ++p) {
    const int a = L.parts[p].parent_kp, b = L.parts[p].child_kp;
    measure::draw_line(img, measure::Vec2{float(uv[2 * a]), float(uv[2 * a + 1])},
                       measure::Vec2{float(uv[2 * b]), float(uv[2 * b + 1])}, measure::Rgb{0, 255, 0}, 2);
  }
  for (int k = 0; k < L.num_keypoints; ++k) {
    if (f.kp_conf[k] >= 0.1)
      measure::draw_dot(img, measure::Vec2{float(f.kp[k][0]), float(f.kp[k][1])}, 3, measure::Rgb{255, 0, 0});
    measure::draw_dot(img, measure::Vec2{float(uv[2 * k]), float(uv[2 * k + 1])}, 2, measure::Rgb{0, 255, 0});
  }
}

int run(int argc, char** argv) {
  using namespace mtc;
  std::vector<std::string> inputs;
  std::string out_path, overlay_dir, models = "models", model_file;
  double focal = 0, pof_scale = 1;
  int shape_frames = 5, threads = 1;
  bool stage1 = false, cold = false, residuals = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto val = [&]() -> const char* { return i + 1 < argc ? argv[++i] : nullptr; };
    const char* v = nullptr;
    if (a == "-o") {
      if (!(v = val())) return usage();
      out_path = v;
    } else if (a == "--focal") {
      if (!(v = val())) return usage();
      focal = std::atof(v);
      if (!(focal > 0)) { std::fprintf(stderr, "mtc fit: --focal %s: expected a positive number of px\n", v); return 2; }
    } else if (a == "--shape-frames") {
      if (!(v = val())) return usage();
      shape_frames = std::atoi(v);
      if (shape_frames < 1) { std::fprintf(stderr, "mtc fit: --shape-frames %s: expected >= 1\n", v); return 2; }
    } else if (a == "--models") {
      if (!(v = val())) return usage();
      models = v;
    } else if (a == "--pof-scale") {
      if (!(v = val())) return usage();
      pof_scale = std::atof(v);
      if (!(pof_scale > 0)) { std::fprintf(stderr, "mtc fit: --pof-scale %s: expected > 0\n", v); return 2; }
    } else if (a == "--model") {
      if (!(v = val())) return usage();
      model_file = v;
    } else if (a == "--overlay") {
      if (!(v = val())) return usage();
      overlay_dir = v;
    } else if (a == "--threads") {
      if (!(v = val())) return usage();
      threads = std::max(1, std::min(64, std::atoi(v)));
    } else if (a == "--stage1") {
      stage1 = true;
    } else if (a == "--cold") {
      cold = true;
    } else if (a == "--residuals") {
      residuals = true;
    } else if (!a.empty() && a[0] == '-') {
      std::fprintf(stderr, "mtc fit: unknown option %s\n", a.c_str());
      return usage();
    } else {
      inputs.push_back(a);
    }
  }
  if (inputs.empty() || out_path.empty()) return usage();
  if (!overlay_dir.empty() && !stage1) {
    std::fprintf(stderr, "mtc fit: --overlay needs image input (--stage1)\n");
    return 2;
  }
  FILE* out = out_path == "-" ? stdout : std::fopen(out_path.c_str(), "wb");
  if (!out) { std::fprintf(stderr, "mtc fit: %s: cannot write\n", out_path.c_str()); return 1; }

  if (model_file.empty()) {  // default: the built body model when present
    struct stat stm;
    if (stat("models/body.mtcmodel", &stm) == 0) model_file = "models/body.mtcmodel";
    else std::fprintf(stderr, "mtc fit: no models/body.mtcmodel (make models): fitting the synthetic skeleton\n");
  }
  fit::SkeletonSource skeleton;
  model::BodyModel body;
  fit::ModelSource model_src;
  fit::KeypointSource* src_ptr = &skeleton;
  if (!model_file.empty()) {
    Status ms = model::BodyModel::load_file(model_file, &body);
    if (ms.ok()) ms = model_src.init(&body);
    if (!ms.ok()) {
      std::fprintf(stderr, "mtc fit: %s\n", ms.message().c_str());
      if (out != stdout) std::fclose(out);
      return 1;
    }
    src_ptr = &model_src;
  }
  const char* model_name = model_file.empty() ? "synthetic-skeleton" : "body";
  fit::KeypointSource& skel = *src_ptr;
  const fit::Layout& L = skel.layout();
  fit::SequenceFitter seq;
  fit::FitOptions fo;
  fo.weights.pof_body *= pof_scale;
  fo.weights.pof_hand *= pof_scale;
  bool seq_ready = false;
  int cur_w = 0, cur_h = 0;
  std::vector<double> psi(size_t(L.num_params()), 0.0);
  std::vector<double> med;
  int frames = 0, found_frames = 0;
  fit::FitFrame ff;

  auto fit_one = [&](const measure::Measurements& m, ImageU8* canvas) -> Status {
    if (!seq_ready || m.width != cur_w || m.height != cur_h) {
      if (m.width <= 0 || m.height <= 0)
        return Status::Errorf("frame %d: measurements carry no image size", m.frame);
      MTC_TRY(seq.init(&skel, PinholeCamera::default_for(m.width, m.height, focal), shape_frames));
      seq_ready = true;
      cur_w = m.width;
      cur_h = m.height;
    }
    fit::FitReport rep;
    double ms = 0;
    bool warm = false;
    if (m.body_found) {
      fit::frame_from_measurements(m, L, &ff);
      if (cold) seq.reset();
      warm = !cold && found_frames > 0;
      const auto t0 = std::chrono::steady_clock::now();
      MTC_TRY(seq.fit(ff, fo, psi.data(), &rep));
      ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      ++found_frames;
      med.push_back(rep.median_reproj_px);
      if (residuals) {  // per-keypoint reprojection error of the fit (diagnostic)
        std::vector<int> ids(size_t(L.num_keypoints));
        std::vector<double> X(size_t(3 * L.num_keypoints));
        for (int k = 0; k < L.num_keypoints; ++k) ids[size_t(k)] = k;
        skel.keypoints(psi.data(), ids.data(), L.num_keypoints, X.data(), nullptr);
        const PinholeCamera cam = PinholeCamera::default_for(m.width, m.height, focal);
        for (int k = 0; k < L.num_keypoints; ++k) {
          if (ff.kp_conf[k] < fo.weights.min_confidence) continue;
          double uv[2];
          cam.project(&X[size_t(3 * k)], uv);
          std::printf("  kp %3d group %d meas %d/%d/%3d conf %.2f err %.2f px (%+.1f, %+.1f)\n", k,
                      int(L.kp_group[k]), L.meas_kind[k], L.meas_side[k], L.meas_row[k], ff.kp_conf[k],
                      std::hypot(uv[0] - ff.kp[k][0], uv[1] - ff.kp[k][1]), uv[0] - ff.kp[k][0],
                      uv[1] - ff.kp[k][1]);
        }
      }
      if (canvas) draw_fit(canvas, skel, PinholeCamera::default_for(m.width, m.height, focal), psi.data(), ff);
    } else {
      seq.reset();  // nobody: the next person starts cold
    }
    write_frame(out, m.frame, m.body_found, L, psi.data(), rep, warm, ms, model_name);
    std::printf("frame %d: %s", m.frame, m.body_found ? "" : "no body\n");
    if (m.body_found)
      std::printf("cost %.4g, reprojection rms %.2f px median %.2f px (without face %.2f px), %s, %s, %.2f ms\n",
                  rep.cost, rep.rms_reproj_px, rep.median_reproj_px, rep.median_reproj_noface_px, rep.converged ? "converged" : "NOT converged",
                  warm ? "warm" : "cold", ms);
    ++frames;
    return Status::Ok();
  };

  Status st;
  if (!stage1) {
    std::vector<std::string> files;
    for (const std::string& in : inputs) {
      if (is_dir(in)) {
        DIR* d = opendir(in.c_str());
        if (!d) { st = Status::Errorf("%s: cannot list", in.c_str()); break; }
        std::vector<std::string> here;
        while (dirent* e = readdir(d))
          if (ends_with(e->d_name, ".json")) here.push_back(in + "/" + e->d_name);
        closedir(d);
        std::sort(here.begin(), here.end(), io::natural_less);
        if (here.empty()) { st = Status::Errorf("%s: no .json measurement files", in.c_str()); break; }
        files.insert(files.end(), here.begin(), here.end());
      } else {
        files.push_back(in);
      }
    }
    measure::Measurements m;
    std::string text;
    for (size_t i = 0; st.ok() && i < files.size(); ++i) {
      st = read_text(files[i], &text);
      if (st.ok()) st = measure::from_json(text, files[i].c_str(), &m);
      if (st.ok()) st = fit_one(m, nullptr);
    }
  } else {
    if (inputs.size() != 1) { std::fclose(out); return usage(); }
    ThreadPool pool(threads);
    measure::Frontend fe;
    measure::FrontendOptions opt;
    opt.models_dir = models;
    st = fe.init(opt, &pool);
    std::unique_ptr<io::FrameSource> src;
    if (st.ok()) st = io::open_frame_source(inputs[0], io::FrameSourceOptions(), &src);
    if (st.ok() && !overlay_dir.empty()) {
      const std::string mk = "mkdir -p '" + overlay_dir + "'";
      if (overlay_dir.find('\'') != std::string::npos || std::system(mk.c_str()) != 0)
        st = Status::Errorf("%s: cannot create the overlay folder", overlay_dir.c_str());
    }
    ImageU8 frame, canvas;
    measure::Measurements m;
    while (st.ok()) {
      bool end = false;
      st = src->next(&frame, &end);
      if (!st.ok() || end) break;
      const int idx = int(src->frame_index());
      st = fe.process(frame, idx, &m);
      if (!st.ok()) break;
      ImageU8* cv = nullptr;
      if (!overlay_dir.empty()) {
        canvas.reset(frame.width(), frame.height(), 3);
        std::memcpy(canvas.data(), frame.data(), frame.size());
        cv = &canvas;
      }
      st = fit_one(m, cv);
      if (st.ok() && cv) {
        char name[64];
        std::snprintf(name, sizeof name, "/fit_%06d.png", idx);
        st = io::write_png(overlay_dir + name, canvas);
        if (st.ok()) std::printf("  overlay %s%s\n", overlay_dir.c_str(), name);
      }
    }
  }
  if (out != stdout) std::fclose(out);
  if (!st.ok()) {
    std::fprintf(stderr, "mtc fit: %s\n", st.message().c_str());
    return 1;
  }
  std::sort(med.begin(), med.end());
  std::printf("%d frames, %d with a body; median over frames of the median reprojection error: %.2f px\n",
              frames, found_frames, med.empty() ? 0.0 : med[med.size() / 2]);
  return 0;
}

mtc::app::Registrar reg{"fit", "stage 2: fit the body model to measurements (or to images with --stage1)", &run};

}  // namespace
