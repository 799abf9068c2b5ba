// app/cmd_capture.cpp — `mtc capture INPUT -o DIR`: the product. INPUT is an image
// (JPEG/PNG/BMP), a folder of frames, a Y4M file, "-" (Y4M on stdin: `ffmpeg -i clip.mp4 -f
// yuv4mpegpipe - | mtc capture - -o out/`) or an MJPEG AVI (io/frame_source.h). Every frame goes
// through capture::Capture (stage 1 + 2, capture/capture.h) and capture::Outputs
// (capture/outputs.h: params.jsonl, joints.csv, motion.bvh, motion.glb, --obj, --overlay);
// with --max-people N > 1 through capture::People and capture::PeopleOutputs instead
// (capture/people.h, capture/people_outputs.h; docs/people.md).
//
// Exit codes: 0 all frames processed; 1 the run could not go on (unreadable input, a video that
// ends mid-frame, disk full, ...: every frame before it is written and the files are closed
// validly); 2 usage; 130 interrupted by SIGINT/SIGTERM (current frame finished, files closed).
#include <signal.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>

#include "app/commands.h"
#include "capture/capture.h"
#include "capture/outputs.h"
#include "capture/people.h"
#include "capture/people_outputs.h"
#include "capture/pipeline.h"
#include "core/image.h"
#include "core/thread_pool.h"
#include "io/frame_source.h"

namespace {

volatile sig_atomic_t g_stop = 0;  // set by the signal handler only (async-signal-safe)
extern "C" void on_signal(int sig) { g_stop = sig; }

int usage() {
  std::fprintf(stderr,
               "usage: mtc capture INPUT -o DIR [options]\n"
               "  INPUT            image (jpg/png/bmp), folder of frames, Y4M file, - (Y4M on stdin), MJPEG AVI\n"
               "  -o DIR           output folder (params.jsonl, joints.csv, motion.bvh, motion.glb)\n"
               "  --upper-body     head-and-shoulders footage (paper Section 4.5)\n"
               "  --focal PX       focal length in pixels (default max(width, height))\n"
               "  --threads N      worker threads (1..64, default 2); output does not depend on it\n"
               "  --pipeline MODE  with 2+ threads (capture/pipeline.h): share (default): stages 1-2 of\n"
               "                   frame i+1 (and reading) run beside stage 3 of frame i, half the threads\n"
               "                   each, and the front thread helps stage 3's parallel loops while it waits;\n"
               "                   split: the same without the help; off: one frame at a time\n"
               "  --fps F          frame rate for inputs that carry none (images, folders) or to override\n"
               "  --start N        first frame (0-based)       --frames N   at most N frames\n"
               "  --obj            per-frame OBJ meshes (DIR/obj/)\n"
               "  --overlay        per-frame PNG overlays (DIR/overlay/) and DIR/overlay.avi\n"
               "  --body-net NET   lite | full | heavy (default full)\n"
               "  --models DIR     where the .mtcnet files are (default models, or $MTC_MODELS; an EMBED=1\n"
               "                   build defaults to embedded:, the weights linked in, no file opened)\n"
               "  --model M        body (models/body.mtcmodel, default) | skeleton (62 joints, proxy mesh)\n"
               "  --no-track       no stage-3 tracking refinement (default on for video with the body model)\n"
               "  --track PRESET   accurate (default): full-resolution flow, 2 rounds; fast: half-resolution\n"
               "                   flow, 1 round, ~3x cheaper stage 3 with less jitter reduction (docs/track.md)\n"
               "  --no-hands --no-face   skip those nets\n"
               "  --max-people N   up to N people per frame (1..8, default 1): N > 1 writes person_id in\n"
               "                   params.jsonl and joints.csv, motion_<id>.bvh/.glb per person (docs/people.md)\n"
               "  --quiet          no progress line\n");
  return 2;
}

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// The progress line (stderr), after every written frame.
struct Progress {
  bool quiet = false, open = false;
  int64_t expected = 0;
  double t_start = 0;
  static void on_frame(void* ctx, const mtc::capture::FrameResult& r, const mtc::capture::RunStats& s) {
    Progress& p = *static_cast<Progress*>(ctx);
    if (p.quiet) return;
    const int64_t n = s.frames;
    const double el = now_s() - p.t_start, rate = el > 0 ? n / el : 0;
    if (p.expected > 0) {
      const double eta = rate > 0 ? (p.expected - n) / rate : 0;
      std::fprintf(stderr, "\rframe %d (%lld/%lld)  %.1f fps  ETA %.0f s  %s   ", r.frame, (long long)n,
                   (long long)p.expected, rate, eta, r.person ? "person" : "nobody");
    } else {
      std::fprintf(stderr, "\rframe %d (%lld)  %.1f fps  %s   ", r.frame, (long long)n, rate,
                   r.person ? "person" : "nobody");
    }
    p.open = true;
  }
};

bool parse_num(const char* s, double* v) {
  char* end = nullptr;
  *v = std::strtod(s, &end);
  return end != s && *end == 0 && std::isfinite(*v);
}

// `--max-people N`, N > 1: capture::People and capture::PeopleOutputs, one frame at a time on
// one pool of THREADS (capture/pipeline.h run_people).
int run_people(mtc::io::FrameSource* src, const mtc::capture::CaptureOptions& co, int max_people, int threads,
               const std::string& outdir, bool obj, bool overlay, bool quiet, const mtc::io::FrameSourceOptions& so) {
  using namespace mtc;
  ThreadPool pool(threads);
  capture::People people;
  capture::PeopleOptions po;
  po.max_people = max_people;
  Status st = people.init(co, po, src->width(), src->height(), &pool);
  if (!st.ok()) {
    std::fprintf(stderr, "mtc capture: %s\n", st.message().c_str());
    return 1;
  }
  int64_t expected = src->frame_count() >= 0 ? src->frame_count() - so.start : -1;
  if (expected >= 0 && so.max_frames > 0 && expected > so.max_frames) expected = so.max_frames;
  capture::OutputOptions oo;
  oo.dir = outdir;
  oo.obj = obj;
  oo.overlay = overlay;
  oo.fps = src->fps();
  oo.expected_frames = expected > 0 ? expected : 0;
  capture::PeopleOutputs out;
  st = out.open(oo, &people.first());
  if (!st.ok()) {
    std::fprintf(stderr, "mtc capture: %s\n", st.message().c_str());
    return 1;
  }
  struct sigaction sa;
  std::memset(&sa, 0, sizeof sa);
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  Progress prog;
  prog.quiet = quiet;
  prog.expected = expected;
  prog.t_start = now_s();
  capture::RunOptions ro;
  ro.stop = &g_stop;
  ro.on_frame = &Progress::on_frame;
  ro.ctx = &prog;
  capture::RunStats rs;
  capture::run_people(src, &people, &out, ro, &rs);
  if (prog.open) std::fprintf(stderr, "\n");
  const Status cst = out.close();
  const double el = now_s() - prog.t_start;
  const int64_t n = rs.frames;
  const double dn = n > 0 ? double(n) : 1.0, dp = rs.people > 0 ? double(rs.people) : 1.0;
  std::fprintf(stderr,
               "mtc capture: %lld frames, %lld with a person, %lld person-frames fitted (mean %.2f, most %d per "
               "frame), %d people (ids), %.2f s (%.1f fps), up to %d people, one frame at a time on %d thread%s\n"
               "  mean ms per person-frame (wall): stage 1 %.1f, stage 2 %.1f, stage 3 %.1f; per frame: outputs "
               "%.1f, reading %.1f; thread cpu per frame %.1f\n",
               (long long)n, (long long)rs.with_person, (long long)rs.people, rs.people / dn, rs.max_people_in_frame,
               out.people_seen(), el, el > 0 ? n / el : 0.0, max_people, threads, threads > 1 ? "s" : "",
               rs.ms_stage1 / dp, rs.ms_stage2 / dp, rs.ms_stage3 / dp, rs.ms_out / dn, rs.ms_read / dn,
               rs.cpu_critical / dn);
  if (people.capped_detections() > 0)
    std::fprintf(stderr,
                 "mtc capture: note: %lld detections were not followed because %d people were already followed "
                 "(--max-people %d keeps the most confident)\n",
                 (long long)people.capped_detections(), max_people, max_people);
  if (n > 0 && rs.with_person == 0)
    std::fprintf(stderr, "mtc capture: warning: no person found in any frame of %s\n", src->label().c_str());
  if (cst.ok()) {
    std::fprintf(stderr, "  wrote:");
    for (const std::string& f : out.files()) std::fprintf(stderr, " %s", f.c_str());
    std::fprintf(stderr, "\n");
  }
  int rc = 0;
  if (!rs.fail.ok()) {
    std::fprintf(stderr, "mtc capture: %s\n  (%lld frames before it were written)\n", rs.fail.message().c_str(),
                 (long long)n);
    rc = 1;
  }
  if (!cst.ok()) {
    std::fprintf(stderr, "mtc capture: %s\n", cst.message().c_str());
    rc = 1;
  }
  if (rs.stopped) {
    std::fprintf(stderr, "mtc capture: interrupted by signal %d after %lld frames; outputs closed\n", int(g_stop),
                 (long long)n);
    rc = 130;
  }
  return rc;
}

int run(int argc, char** argv) {
  using namespace mtc;
  capture::CaptureOptions co;
  if (const char* m = std::getenv("MTC_MODELS")) co.models_dir = m;
  std::string input, outdir;
  int threads = 2;
  double fps = 0, start = 0, frames = -1;
  bool quiet = false, obj = false, overlay = false;
  std::string pipeline = "share";
  int max_people = 1;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto val = [&](const char* what) -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "mtc capture: %s needs a value\n", what);
        return nullptr;
      }
      return argv[++i];
    };
    auto num = [&](const char* what, double lo, double hi, double* out) -> bool {
      const char* v = val(what);
      if (!v) return false;
      if (!parse_num(v, out) || *out < lo || *out > hi) {
        std::fprintf(stderr, "mtc capture: %s %s: expected a number in [%g, %g]\n", what, v, lo, hi);
        return false;
      }
      return true;
    };
    const char* v = nullptr;
    double d = 0;
    if (a == "-o") {
      if (!(v = val("-o"))) return usage();
      outdir = v;
    } else if (a == "--upper-body") {
      co.upper_body = true;
    } else if (a == "--focal") {
      if (!num("--focal", 1, 1e6, &co.focal_px)) return 2;
    } else if (a == "--threads") {
      if (!num("--threads", 1, 64, &d)) return 2;
      threads = int(d);
    } else if (a == "--fps") {
      if (!num("--fps", 0.001, 1e4, &fps)) return 2;
    } else if (a == "--start") {
      if (!num("--start", 0, 1e9, &start)) return 2;
    } else if (a == "--frames") {
      if (!num("--frames", 1, 1e9, &frames)) return 2;
    } else if (a == "--pipeline") {
      if (!(v = val("--pipeline"))) return usage();
      pipeline = v;
      if (pipeline != "share" && pipeline != "split" && pipeline != "off") {
        std::fprintf(stderr, "mtc capture: --pipeline %s: expected share, split or off\n", v);
        return 2;
      }
    } else if (a == "--max-people") {
      if (!num("--max-people", 1, capture::kMaxPeopleSlots, &d)) return 2;
      if (d != std::floor(d)) {
        std::fprintf(stderr, "mtc capture: --max-people %g: expected a whole number\n", d);
        return 2;
      }
      max_people = int(d);
    } else if (a == "--quiet") {
      quiet = true;
    } else if (a == "--obj") {
      obj = true;
    } else if (a == "--overlay") {
      overlay = true;
    } else if (a == "--body-net") {
      if (!(v = val("--body-net"))) return usage();
      co.body_net = v;
    } else if (a == "--models") {
      if (!(v = val("--models"))) return usage();
      co.models_dir = v;
    } else if (a == "--model") {
      if (!(v = val("--model"))) return usage();
      co.model = v;
    } else if (a == "--no-track") {
      co.track = false;
    } else if (a == "--track") {
      if (!(v = val("--track"))) return usage();
      if (std::string(v) == "accurate") {
        co.track_options = track::TrackOptions();
      } else if (std::string(v) == "fast") {
        co.track_options = track::TrackOptions::fast();
      } else {
        std::fprintf(stderr, "mtc capture: --track %s: expected accurate or fast\n", v);
        return 2;
      }
    } else if (a == "--no-hands") {
      co.hands = false;
    } else if (a == "--no-face") {
      co.face = false;
    } else if (a == "-h" || a == "--help") {
      usage();
      return 0;
    } else if (!a.empty() && a[0] == '-' && a != "-") {
      std::fprintf(stderr, "mtc capture: unknown option %s\n", a.c_str());
      return usage();
    } else if (input.empty()) {
      input = a;
    } else {
      std::fprintf(stderr, "mtc capture: more than one input (%s, %s)\n", input.c_str(), a.c_str());
      return usage();
    }
  }
  if (input.empty() || outdir.empty()) return usage();

  io::FrameSourceOptions so;
  so.fps = fps;
  so.start = int64_t(start);
  so.max_frames = frames > 0 ? int64_t(frames) : -1;
  std::unique_ptr<io::FrameSource> src;
  Status st = io::open_frame_source(input, so, &src);
  if (!st.ok()) {
    std::fprintf(stderr, "mtc capture: %s\n", st.message().c_str());
    return 1;
  }
  co.video = std::strcmp(src->kind(), "image") != 0;
  if (src->fps() > 0) co.fps = src->fps();
  if (max_people > 1) return run_people(src.get(), co, max_people, threads, outdir, obj, overlay, quiet, so);
  // Pipelined (2+ threads): reading and stages 1-2 on a second thread with a pool of threads / 2
  // for stage 1, stage 3 and the outputs on this one with the rest (capture/pipeline.h); size 1 = single-threaded. Otherwise one pool
  // that each stage uses in turn.
  const bool pipelined = pipeline != "off" && threads >= 2, share = pipelined && pipeline == "share";
  const int threads1 = pipelined ? threads / 2 : threads;
  ThreadPool pool1(threads1), pool23(pipelined ? threads - threads1 : 1);
  // share: the front thread, when idle, runs tasks of stage 3's loops (texture, flow, F_tex rows),
  // which scale on a second thread. Not the other way round: the nets' per-layer tasks are too
  // small for a guest (measured: with --no-track, the caller helping stage 1 made it slower, 48
  // vs 55 fps), so stage 1's pool takes no guests.
  if (share) pool23.allow_guests();
  capture::Capture cap;
  st = cap.init(co, src->width(), src->height(), &pool1, pipelined ? &pool23 : &pool1);
  if (!st.ok()) {
    std::fprintf(stderr, "mtc capture: %s\n", st.message().c_str());
    return 1;
  }
  if (co.track && co.video && !cap.tracking() && !quiet)
    std::fprintf(stderr, "mtc capture: note: stage 3 tracking needs the body model (--model body); running stages 1-2\n");
  int64_t expected = src->frame_count() >= 0 ? src->frame_count() - so.start : -1;
  if (expected >= 0 && so.max_frames > 0 && expected > so.max_frames) expected = so.max_frames;
  capture::OutputOptions oo;
  oo.dir = outdir;
  oo.obj = obj;
  oo.overlay = overlay;
  oo.fps = src->fps();
  oo.expected_frames = expected > 0 ? expected : 0;
  capture::Outputs out;
  st = out.open(oo, &cap);
  if (!st.ok()) {
    std::fprintf(stderr, "mtc capture: %s\n", st.message().c_str());
    return 1;
  }

  struct sigaction sa;
  std::memset(&sa, 0, sizeof sa);
  sa.sa_handler = on_signal;  // no SA_RESTART: a blocking read on stdin returns
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);

  Progress prog;
  prog.quiet = quiet;
  prog.expected = expected;
  prog.t_start = now_s();
  capture::RunOptions ro;
  ro.pipelined = pipelined;
  ro.pool1 = &pool1;
  ro.pool23 = &pool23;
  ro.stop = &g_stop;
  ro.on_frame = &Progress::on_frame;
  ro.ctx = &prog;
  capture::RunStats rs;
  capture::run(src.get(), &cap, &out, ro, &rs);
  const double t_start = prog.t_start;
  const bool progress_open = prog.open;
  const Status& fail = rs.fail;
  const int64_t n = rs.frames, n_person = rs.with_person, n_tracked = rs.tracked;
  if (progress_open) std::fprintf(stderr, "\n");
  const Status cst = out.close();
  const double el = now_s() - t_start;
  char mode[96];
  if (pipelined)
    std::snprintf(mode, sizeof mode, "pipelined (%s): stages 1-2 on %d thread%s beside stage 3 + outputs on %d",
                  pipeline.c_str(), threads1, threads1 > 1 ? "s" : "", threads - threads1);
  else
    std::snprintf(mode, sizeof mode, "one frame at a time on %d thread%s", threads, threads > 1 ? "s" : "");
  const double dn = n > 0 ? double(n) : 1.0;
  char stage3[160];
  if (cap.tracking())
    std::snprintf(stage3, sizeof stage3, "%.1f (cpu %.1f; %lld frames refined, %lld flows at half resolution)",
                  rs.ms_stage3 / dn, rs.cpu_stage3 / dn, (long long)n_tracked, (long long)rs.half_res_flows);
  else
    std::snprintf(stage3, sizeof stage3, "off");
  std::fprintf(stderr,
               "mtc capture: %lld frames, %lld with a person, %.2f s (%.1f fps), %s\n"
               "  mean ms per frame (wall; cpu = the stage's own thread): stage 1 %.1f (cpu %.1f; detector %.1f, "
               "body %.1f, hands %.1f, face %.1f), stage 2 %.1f (cpu %.1f), stage 3 %s, outputs %.1f (cpu %.1f), "
               "reading %.1f (cpu %.1f)\n",
               (long long)n, (long long)n_person, el, el > 0 ? n / el : 0.0, mode, rs.ms_stage1 / dn,
               rs.cpu_stage1 / dn, rs.ms_detector / dn, rs.ms_body / dn, rs.ms_hands / dn, rs.ms_face / dn,
               rs.ms_stage2 / dn, rs.cpu_stage2 / dn, stage3, rs.ms_out / dn, rs.cpu_out / dn, rs.ms_read / dn,
               rs.cpu_read / dn);
  if (n > 0) {
    const double crit = rs.cpu_critical / dn;
    if (pipelined)
      std::fprintf(stderr,
                   "  thread cpu ms per frame: caller (stage 3, outputs) %.1f, front thread (reading, stages 1-2) "
                   "%.1f; critical path sum max(caller, front) %.1f ms = %.1f fps estimated with a free core per thread (wall here: %.1f ms)\n",
                   rs.cpu_caller / dn, rs.cpu_helper / dn, crit, crit > 0 ? 1000 / crit : 0.0, 1000 * el / dn);
    else if (threads == 1)
      std::fprintf(stderr, "  thread cpu ms per frame: %.1f = %.1f fps estimated on a free core (wall here: %.1f ms)\n",
                   crit, crit > 0 ? 1000 / crit : 0.0, 1000 * el / dn);
  }
  if (n > 0 && n_person == 0)
    std::fprintf(stderr, "mtc capture: warning: no person found in any frame of %s\n", src->label().c_str());
  if (cst.ok()) {
    std::fprintf(stderr, "  wrote:");
    for (const std::string& f : out.files()) std::fprintf(stderr, " %s", f.c_str());
    std::fprintf(stderr, "\n");
  }
  int rc = 0;
  if (!fail.ok()) {
    std::fprintf(stderr, "mtc capture: %s\n  (%lld frames before it were written)\n", fail.message().c_str(),
                 (long long)n);
    rc = 1;
  }
  if (!cst.ok()) {
    std::fprintf(stderr, "mtc capture: %s\n", cst.message().c_str());
    rc = 1;
  }
  if (rs.stopped) {
    std::fprintf(stderr, "mtc capture: interrupted by signal %d after %lld frames; outputs closed\n", int(g_stop),
                 (long long)n);
    rc = 130;
  }
  return rc;
}

mtc::app::Registrar reg{"capture", "images / folders / Y4M / MJPEG AVI -> params.jsonl, joints.csv, BVH, glTF, OBJ, overlays",
                        &run};

}  // namespace
