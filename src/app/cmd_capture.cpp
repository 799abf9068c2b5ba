// app/cmd_capture.cpp — `mtc capture INPUT -o DIR`: the product. INPUT is an image
// (JPEG/PNG/BMP), a folder of frames, a Y4M file, "-" (Y4M on stdin: `ffmpeg -i clip.mp4 -f
// yuv4mpegpipe - | mtc capture - -o out/`) or an MJPEG AVI (io/frame_source.h). Every frame goes
// through capture::People and capture::PeopleOutputs (up to --max-people N, default 8, people
// per frame: capture/people.h, capture/people_outputs.h; docs/people.md) or, with
// --max-people 1, capture::Capture (stage 1 + 2, capture/capture.h) and capture::Outputs
// (capture/outputs.h: params.jsonl, joints.csv, motion.bvh, motion.glb, --obj, --overlay).
//
// Exit codes: 0 all frames processed; 1 the run could not go on (unreadable input, a video that
// ends mid-frame, disk full, a file size limit, out of memory, a thread that cannot be started,
// a frame over the memory budget, another run writing into -o DIR, ...: every frame before it is
// written and the files are closed validly); 2 usage; 130 stopped by SIGINT, SIGTERM, SIGHUP or
// SIGXCPU (the frame being fitted is finished, files closed). SIGXFSZ (ulimit -f) stops the run
// the same way and its failed write exits 1; SIGPIPE is ignored (the only pipe written is stderr:
// `mtc capture ... 2>&1 | head` loses the progress line, not the capture).
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <initializer_list>
#include <memory>
#include <new>
#include <string>
#include <vector>

#include "app/commands.h"
#include "capture/capture.h"
#include "capture/outputs.h"
#include "capture/people.h"
#include "capture/people_outputs.h"
#include "capture/pipeline.h"
#include "capture/retarget.h"
#include "core/image.h"
#include "core/thread_pool.h"
#include "io/frame_source.h"
#include "nn/embedded.h"

namespace {

// ---- installed layout: models in ../share/mtc/models beside the binary's folder -------------
// ---------------------------------------------------------------------------------------------

volatile sig_atomic_t g_stop = 0;  // set by the signal handler only (async-signal-safe)
extern "C" void on_signal(int sig) { g_stop = sig; }
constexpr int kStopSignals[] = {SIGINT, SIGTERM, SIGHUP, SIGXCPU, SIGXFSZ};

int usage(FILE* to = stderr) {
  std::fprintf(to,
               "usage: mtc capture INPUT -o DIR [options]\n"
               "  INPUT            image (jpg/png/bmp), folder of frames, Y4M file, - (Y4M on stdin), MJPEG AVI\n"
               "  -o DIR           output folder (params.jsonl, joints.csv, motion_<id>.bvh/.glb); one run at\n"
               "                   a time (DIR/.mtc.lock); an earlier run's outputs in DIR are removed first\n"
               "  --upper-body     head-and-shoulders footage (paper Section 4.5)\n"
               "  --focal PX       focal length in pixels (default max(width, height))\n"
               "  --camera-pitch DEG  the camera's optical axis DEG below the horizontal, not rolled (-90..90):\n"
               "                   stage 2 then pulls the torso and legs towards the world's vertical;\n"
               "                   auto: the pitch estimated from the person (video: the median of the first\n"
               "                   10 frames' estimates; docs/e2e.md); off (default): no vertical assumed\n"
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
               "                   build defaults to embedded:, the weights linked in, no file opened;\n"
               "                   an installed mtc falls back to ../share/mtc/models beside its folder)\n"
               "  --model M        body (models/body.mtcmodel, default) | skeleton (62 joints, proxy mesh)\n"
               "  --no-track       no stage-3 tracking refinement (default on for video with the body model)\n"
               "  --track PRESET   accurate (default): full-resolution flow, 2 rounds; fast: half-resolution\n"
               "                   flow, 1 round, ~3x cheaper stage 3 with less jitter reduction (docs/track.md)\n"
               "  --no-hands --no-face   skip those nets\n"
               "  --max-memory MB  refuse frames whose estimated memory is over MB (default: 3/4 of RAM, less\n"
               "                   under ulimit -v or a cgroup limit); checked from the header; with several\n"
               "                   people, fewer followed at once when N would not fit (said in the summary)\n"
               "  --max-people N   up to N people per frame (1..8, default 8): person_id in params.jsonl and\n"
               "                   joints.csv, motion_<id>.bvh/.glb per person with the options below, one world\n"
               "                   frame for all (docs/people.md); --texture per person, --vmc one person\n"
               "                   (--vmc-person); 1: the most prominent person, motion.bvh/.glb\n"
               "  --people-tiles F with --max-people N > 1, in video: every F frames MoveNet also looks at\n"
               "                   the next square of a grid of zoomed squares over the frame, for people too\n"
               "                   small for its whole-frame pass (0..1000, default %d; 0: off; docs/people.md)\n"
               "  --quiet          no progress line\n"
               "  --frame F            world (default): BVH/GLB/VMC on the floor, Y up, the person starting at the\n"
               "                   origin facing +Z (params.jsonl schema 0.2 adds the transform and foot\n"
               "                   contacts); camera: today's camera-frame output (mtc names, A-pose, cm)\n"
               "  --skeleton S         joint names in BVH/GLB: mixamo (default), unity (HumanBodyBones), mtc\n"
               "  --rest R             BVH rest pose: tpose (default) or apose (the model's own)\n"
               "  --bvh-units U        m (default; Blender's unit) or cm\n"
               "  --expressions E      GLB morph targets: arkit (default: ARKit names, weights in [0,1]) or mtc\n"
               "  --vmc HOST:PORT  stream every frame as an OSC bundle over UDP (VMC protocol, port 39539 by\n"
               "                   convention)     --vmc-unbundled   one datagram per message instead\n"
               "  --vmc-person ID  with --max-people N > 1: stream person ID (default: the lowest id present,\n"
               "                   kept while out of sight up to 2 s, then the lowest id present)\n"
               "  --no-plant           world frame without the foot-contact clean-up of BVH/GLB (feet planted)\n"
               "  --texture        bake the person's appearance (stage 3's texture, Eq. 3.12) into the GLB (each\n"
               "                   person's into their own with --max-people N > 1)\n"
               "  --smooth L       fixed-lag smoothing of each person's motion over L frames before and after\n"
               "                   (0..30; default 3 in video, 0 with --vmc; 0 = off, causal; capture/smooth.h):\n"
               "                   output delayed by L frames\n"
               "exit status: 0 done, 1 the run could not go on (frames before it written), 2 usage,\n"
               "  130 stopped by SIGINT/SIGTERM/SIGHUP/SIGXCPU (outputs closed whole)\n",
               mtc::capture::PeopleOptions().tile_every);
  return to == stderr ? 2 : 0;
}

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// The progress line (stderr), after every written frame.
// On a terminal one line rewritten with \r; otherwise (a log file, a pipe) a plain line every
// kLogEvery seconds.
struct Progress {
  static constexpr double kLogEvery = 5;
  bool quiet = false, open = false, tty = false;
  int64_t expected = 0;
  double t_start = 0, t_last = 0;
  static void on_frame(void* ctx, const mtc::capture::FrameResult& r, const mtc::capture::RunStats& s) {
    Progress& p = *static_cast<Progress*>(ctx);
    if (p.quiet) return;
    const int64_t n = s.frames;
    const double now = now_s(), el = now - p.t_start, rate = el > 0 ? n / el : 0;
    if (!p.tty) {
      if (now - p.t_last < kLogEvery) return;
      p.t_last = now;
      if (p.expected > 0)
        std::fprintf(stderr, "mtc capture: frame %d (%lld/%lld)  %.1f fps  ETA %.0f s\n", r.frame, (long long)n,
                     (long long)p.expected, rate, rate > 0 ? (p.expected - n) / rate : 0.0);
      else
        std::fprintf(stderr, "mtc capture: frame %d (%lld)  %.1f fps\n", r.frame, (long long)n, rate);
      return;
    }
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

// Frames the run will read: the source's count from the start frame, capped by --frames; -1
// when the source does not know its length.
int64_t expected_frames(const mtc::io::FrameSource& src, const mtc::io::FrameSourceOptions& so) {
  int64_t expected = src.frame_count() >= 0 ? src.frame_count() - so.start : -1;
  if (expected >= 0 && so.max_frames > 0 && expected > so.max_frames) expected = so.max_frames;
  return expected;
}

// PROG started now, and the run options both capture paths give capture::run / run_people:
// the pools, the stop flag and PROG's progress line.
mtc::capture::RunOptions start_run(Progress* prog, bool quiet, int64_t expected, bool pipelined,
                                   mtc::ThreadPool* pool1, mtc::ThreadPool* pool23, int smooth_lag) {
  prog->quiet = quiet;
  prog->expected = expected;
  prog->t_start = prog->t_last = now_s();
  prog->tty = isatty(2) != 0;
  mtc::capture::RunOptions ro;
  ro.pipelined = pipelined;
  ro.pool1 = pool1;
  ro.pool23 = pool23;
  ro.stop = &g_stop;
  ro.on_frame = &Progress::on_frame;
  ro.ctx = prog;
  ro.smooth.lag = smooth_lag;
  return ro;
}

// The models folder when neither --models nor $MTC_MODELS names one: embedded: in a build with
// the weights linked in (make EMBED=1); otherwise the first of ./models (the working folder),
// BIN/models (next to the binary), BIN/../share/mtc/models (an installed tree) and BIN/../models
// (a checkout's build/mtc) that holds the detector. TRIED lists the places looked in.
bool find_models(std::string* dir, std::string* tried) {
  // An EMBED=1 build reads the weights linked into it and opens no model file (--help, README)
  if (std::string(mtc::nn::default_models_dir()) == mtc::nn::kEmbeddedDir) {
    *dir = mtc::nn::kEmbeddedDir;
    return true;
  }
  std::string bin;
  char buf[4096];
  const ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n > 0) {
    bin.assign(buf, size_t(n));
    bin.erase(bin.rfind('/'));
  }
  std::vector<std::string> cands = {"models"};
  if (!bin.empty()) {
    cands.push_back(bin + "/models");
    cands.push_back(bin + "/../share/mtc/models");
    cands.push_back(bin + "/../models");  // a checkout's build/mtc
  }
  for (const std::string& c : cands) {
    tried->append("  " + c + "/\n");
    if (access((c + "/blazepose-detector-holistic.mtcnet").c_str(), R_OK) == 0) {
      *dir = c;
      return true;
    }
  }
  tried->append("  $MTC_MODELS (not set)\n");
  tried->append("  embedded: (this build has no weights linked in; make EMBED=1)\n");
  return false;
}

bool parse_num(const char* s, double* v) {
  char* end = nullptr;
  *v = std::strtod(s, &end);
  return end != s && *end == 0 && std::isfinite(*v);
}

// The end of a run, both paths: the files written (when they closed whole), then the run's
// failure, the close's and the stop, each on its own line; the exit code (README "Exit status").
int finish_run(const mtc::capture::RunStats& rs, const mtc::Status& close_status,
               const std::vector<std::string>& files) {
  if (close_status.ok()) {
    std::fprintf(stderr, "  wrote:");
    for (const std::string& f : files) std::fprintf(stderr, " %s", f.c_str());
    std::fprintf(stderr, "\n");
  }
  int rc = 0;
  if (!rs.fail.ok()) {
    std::fprintf(stderr, "mtc capture: %s\n  (%lld frames before it were written)\n", rs.fail.message().c_str(),
                 (long long)rs.frames);
    rc = 1;
  }
  if (!close_status.ok()) {
    std::fprintf(stderr, "mtc capture: %s\n", close_status.message().c_str());
    rc = 1;
  }
  if (rs.stopped) {
    std::fprintf(stderr, "mtc capture: stopped by signal %d (%s) after %lld frames; outputs closed\n", int(g_stop),
                 strsignal(int(g_stop)), (long long)rs.frames);
    if (rc == 0) rc = 130;  // a failed write (SIGXFSZ's) or close stays 1
  }
  return rc;
}

// `--max-people N`, N > 1: capture::People and capture::PeopleOutputs (capture/pipeline.h
// run_people). Pipelined on 2+ threads as the one-person path: reading, detection and the
// people's stages 1-2 on the front thread with a pool of threads / 2 that takes guests (the caller
// runs whole people's stage 1 and 2 tasks while it waits: coarse tasks, unlike the nets' layers),
// stage 3 and the outputs on the caller with the rest (with --pipeline share the front thread
// helps stage 3's loops). One thread or --pipeline off: one frame
// at a time on one pool.
// MOTION: the folder, --obj, --overlay and the motion files' frame, joint names, rest, units,
// expressions and foot planting (as the one-person outputs').
int run_people(mtc::io::FrameSource* src, const mtc::capture::CaptureOptions& co, int max_people, int threads,
               const std::string& pipeline, const mtc::capture::OutputOptions& motion, bool quiet,
               const mtc::io::FrameSourceOptions& so, const std::string& memory_note, int smooth_lag, int tiles) {
  using namespace mtc;
  const bool pipelined = pipeline != "off" && threads >= 2, share = pipelined && pipeline == "share";
  const int threads1 = pipelined ? threads / 2 : threads;
  ThreadPool pool1(threads1), pool23(pipelined ? threads - threads1 : 1);
  for (const ThreadPool* p : {&pool1, &pool23})
    if (!p->status().ok()) {
      std::fprintf(stderr, "mtc capture: --threads %d: %s\n", threads, p->status().message().c_str());
      return 1;
    }
  if (pipelined) pool1.allow_guests();
  if (share) pool23.allow_guests();
  std::unique_ptr<capture::People> peoplep(new capture::People);
  capture::People& people = *peoplep;
  capture::PeopleOptions po;
  po.max_people = max_people;
  po.lazy_slots = true;  // the memory of the most people followed at once, not of max_people
  po.movenet_on_demand = true;  // MoveNet only once a scene may hold a second person
  if (tiles >= 0) po.tile_every = tiles;
  Status st = people.init(co, po, src->width(), src->height(), &pool1, pipelined ? &pool23 : &pool1);
  if (!st.ok()) {
    std::fprintf(stderr, "mtc capture: %s\n", st.message().c_str());
    return 1;
  }
  const int64_t expected = expected_frames(*src, so);
  capture::OutputOptions oo = motion;
  oo.fps = src->fps();
  oo.expected_frames = expected > 0 ? expected : 0;
  capture::PeopleOutputs out;
  st = out.open(oo, &people.first());
  if (!st.ok()) {
    std::fprintf(stderr, "mtc capture: %s\n", st.message().c_str());
    return 1;
  }
  Progress prog;  // (the stop signals are run()'s, taken before the start-up)
  const capture::RunOptions ro = start_run(&prog, quiet, expected, pipelined, &pool1, &pool23, smooth_lag);
  capture::RunStats rs;
  capture::run_people(src, &people, &out, ro, &rs);
  if (prog.open) std::fprintf(stderr, "\n");
  people.release_frame_buffers();  // the nets and stage 3's buffers are not needed to write the outputs
  const Status cst = out.close();
  const double el = now_s() - prog.t_start;
  const int64_t n = rs.frames;
  const double dn = n > 0 ? double(n) : 1.0, dp = rs.people > 0 ? double(rs.people) : 1.0;
  char mode[96];
  if (pipelined)
    std::snprintf(mode, sizeof mode, "pipelined (%s): detection + stages 1-2 on %d thread%s beside stage 3 + outputs on %d",
                  pipeline.c_str(), threads1, threads1 > 1 ? "s" : "", threads - threads1);
  else
    std::snprintf(mode, sizeof mode, "one frame at a time on %d thread%s", threads, threads > 1 ? "s" : "");
  std::fprintf(stderr,
               "mtc capture: %lld frames, %lld with a person, %lld person-frames fitted (mean %.2f, most %d per "
               "frame), %d people (ids), %.2f s (%.1f fps), up to %d people, %s\n"
               "  mean ms per person-frame (wall; cpu = the stage's own thread): stage 1 %.1f (cpu %.1f), stage 2 "
               "%.1f (cpu %.1f), stage 3 %.1f (cpu %.1f); per frame: detector %.1f (cpu %.1f), outputs %.1f, reading %.1f\n",
               (long long)n, (long long)rs.with_person, (long long)rs.people, rs.people / dn, rs.max_people_in_frame,
               out.people_seen(), el, el > 0 ? n / el : 0.0, max_people, mode, rs.ms_stage1 / dp, rs.cpu_stage1 / dp,
               rs.ms_stage2 / dp, rs.cpu_stage2 / dp, rs.ms_stage3 / dp, rs.cpu_stage3 / dp, rs.ms_detector / dn,
               rs.cpu_detector / dn, rs.ms_out / dn, rs.ms_read / dn);
  if (n > 0) {
    const double crit = rs.cpu_critical / dn;
    if (pipelined)
      std::fprintf(stderr,
                   "  thread cpu ms per frame: caller (stage 3, outputs) %.1f, front thread (reading, detection, "
                   "stages 1-2) %.1f; critical path sum max(caller, front) %.1f ms = %.1f fps estimated with a free "
                   "core per thread (wall here: %.1f ms)\n",
                   rs.cpu_caller / dn, rs.cpu_helper / dn, crit, crit > 0 ? 1000 / crit : 0.0, 1000 * el / dn);
    else
      std::fprintf(stderr, "  thread cpu ms per frame: %.1f = %.1f fps estimated on a free core (wall here: %.1f ms)\n",
                   crit, crit > 0 ? 1000 / crit : 0.0, 1000 * el / dn);
  }
  if (people.movenet_missing())
    std::fprintf(stderr, "  people detector: the BlazePose detector on the frame and its tiles (no "
                         "movenet-multipose.mtcnet in the models)\n");
  else if (people.movenet_loaded_at() >= 0)
    std::fprintf(stderr, "  people detector: MoveNet loaded at frame %d (the scene may hold several people)\n",
                 people.movenet_loaded_at());
  else
    std::fprintf(stderr, "  people detector: the BlazePose detector alone (one person at a time; MoveNet not loaded)\n");
  if (people.tile_runs() > 0)
    std::fprintf(stderr, "  zoomed squares (--people-tiles %d): %lld MoveNet runs, %lld detections added\n",
                 po.tile_every, (long long)people.tile_runs(), (long long)people.tile_detections());
  if (people.capped_detections() > 0 && memory_note.empty())
    std::fprintf(stderr,
                 "mtc capture: note: %lld detections were not followed because %d people were already followed "
                 "(--max-people %d keeps the most confident)\n",
                 (long long)people.capped_detections(), max_people, max_people);
  else if (people.capped_detections() > 0)  // max_people is what the memory budget holds (the next note)
    std::fprintf(stderr,
                 "mtc capture: note: %lld detections were not followed because %d %s already followed (the most "
                 "confident are kept)\n",
                 (long long)people.capped_detections(), max_people, max_people == 1 ? "person was" : "people were");
  if (!memory_note.empty()) std::fprintf(stderr, "mtc capture: note: %s\n", memory_note.c_str());
  if (people.speed_rejected() > 0)
    std::fprintf(stderr,
                 "mtc capture: note: %lld person-frames were not written because that id's pelvis moved faster "
                 "than %.0f m/s since its previous frame\n",
                 (long long)people.speed_rejected(), capture::kMaxRootSpeed);
  if (!oo.vmc.empty()) {
    std::string ids;
    for (const int id : out.vmc_ids()) ids += (ids.empty() ? "" : ", ") + std::to_string(id);
    std::fprintf(stderr, "mtc capture: --vmc streamed %s\n",
                 ids.empty() ? (oo.vmc_person >= 0 ? "nothing: that person was never fitted" : "nothing: nobody was fitted")
                             : ("person " + ids + (out.vmc_ids().size() > 1 ? " in turn" : "")).c_str());
  }
  if (n > 0 && rs.with_person == 0)
    std::fprintf(stderr, "mtc capture: warning: no person found in any frame of %s\n", src->label().c_str());
  return finish_run(rs, cst, out.files());
}

int run(int argc, char** argv) {
  using namespace mtc;
  capture::CaptureOptions co;
  bool models_given = false;
  if (const char* m = std::getenv("MTC_MODELS")) co.models_dir = m, models_given = true;
  std::string input, outdir;
  int threads = 2;
  double fps = 0, start = 0, frames = -1;
  bool quiet = false, obj = false, overlay = false;
  std::string pipeline = "share";
  // Output conventions (capture/outputs.h): empty = the frame's default (world: mixamo, tpose, m,
  // arkit; camera: mtc, apose, cm, mtc, which is the camera-frame output byte for byte).
  bool frame_world = true, vmc_bundled = true, plant = true, texture = false;
  std::string skeleton, rest, bvh_units, expressions, vmc;
  double max_memory_mb = 0;
  int max_people = 0;  // 0: not given (8)
  int tiles = -1;  // --people-tiles N (-1: not given, PeopleOptions' default)
  int vmc_person = -1;  // --vmc-person (-1: the lowest id present)
  int smooth_lag = -1;  // --smooth L (capture/smooth.h; 0: off; -1: not given, kDefaultSmoothLag for video)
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
    // A whole-number option in [LO, HI]: true with *OUT set, else false after a message
    // ("expected WHAT_IS", e.g. "a whole number of frames").
    auto whole = [&](const char* what, double lo, double hi, const char* what_is, int* out) -> bool {
      double x = 0;
      if (!num(what, lo, hi, &x)) return false;
      if (x != std::floor(x)) {
        std::fprintf(stderr, "mtc capture: %s %g: expected %s\n", what, x, what_is);
        return false;
      }
      *out = int(x);
      return true;
    };
    // An option whose value is one of CHOICES ("a, b or c" in the message): 0 with *OUT set, else
    // the exit code (usage without a value, 2 for another value).
    auto pick = [&](const char* what, std::initializer_list<const char*> choices, std::string* out) -> int {
      const char* w = val(what);
      if (!w) return usage();
      for (const char* c : choices)
        if (std::strcmp(w, c) == 0) return *out = w, 0;
      std::string list;
      size_t k = 0;
      for (const char* c : choices) list += (k == 0 ? "" : k + 1 == choices.size() ? " or " : ", ") + std::string(c), ++k;
      std::fprintf(stderr, "mtc capture: %s %s: expected %s\n", what, w, list.c_str());
      return 2;
    };
    std::string choice;
    int rc = 0;
    const char* v = nullptr;
    double d = 0;
    if (a == "-o") {
      if (!(v = val("-o"))) return usage();
      outdir = v;
    } else if (a == "--upper-body") {
      co.upper_body = true;
    } else if (a == "--focal") {
      if (!num("--focal", 1, 1e6, &co.focal_px)) return 2;
    } else if (a == "--camera-pitch" && i + 1 < argc && (std::strcmp(argv[i + 1], "auto") == 0 || std::strcmp(argv[i + 1], "off") == 0)) {
      co.has_gravity = false;
      co.estimate_pitch = std::strcmp(argv[++i], "auto") == 0;
    } else if (a == "--camera-pitch") {
      if (!num("--camera-pitch", -90, 90, &d)) return 2;
      co.has_gravity = true;  // the world's down in the camera frame (x right, y down, z forward)
      co.gravity_down[0] = 0;
      co.gravity_down[1] = std::cos(d * M_PI / 180);
      co.gravity_down[2] = std::sin(d * M_PI / 180);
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
      if ((rc = pick("--pipeline", {"share", "split", "off"}, &pipeline))) return rc;
    } else if (a == "--max-memory") {
      if (!num("--max-memory", 1, 1e9, &max_memory_mb)) return 2;
    } else if (a == "--max-people") {
      if (!whole("--max-people", 1, capture::kMaxPeopleSlots, "a whole number", &max_people)) return 2;
    } else if (a == "--people-tiles") {
      if (!whole("--people-tiles", 0, 1000, "a whole number", &tiles)) return 2;
    } else if (a == "--quiet") {
      quiet = true;
    } else if (a == "--obj") {
      obj = true;
    } else if (a == "--overlay") {
      overlay = true;
    } else if (a == "--body-net") {
      if ((rc = pick("--body-net", {"lite", "full", "heavy"}, &co.body_net))) return rc;
    } else if (a == "--models") {
      if (!(v = val("--models"))) return usage();
      co.models_dir = v;
      models_given = true;
    } else if (a == "--model") {
      if ((rc = pick("--model", {"body", "skeleton"}, &co.model))) return rc;
    } else if (a == "--no-track") {
      co.track = false;
    } else if (a == "--track") {
      if ((rc = pick("--track", {"accurate", "fast"}, &choice))) return rc;
      co.track_options = choice == "fast" ? track::TrackOptions::fast() : track::TrackOptions();
    } else if (a == "--no-hands") {
      co.hands = false;
    } else if (a == "--no-face") {
      co.face = false;
    } else if (a == "--frame") {
      if ((rc = pick("--frame", {"world", "camera"}, &choice))) return rc;
      frame_world = choice == "world";
    } else if (a == "--skeleton") {
      if (!(v = val("--skeleton"))) return usage();
      capture::SkeletonNames sn;
      if (!capture::parse_skeleton_names(v, &sn)) {
        std::fprintf(stderr, "mtc capture: --skeleton %s: expected mixamo, unity or mtc\n", v);
        return 2;
      }
      skeleton = v;
    } else if (a == "--rest") {
      if ((rc = pick("--rest", {"tpose", "apose"}, &rest))) return rc;
    } else if (a == "--bvh-units") {
      if ((rc = pick("--bvh-units", {"m", "cm"}, &bvh_units))) return rc;
    } else if (a == "--expressions") {
      if ((rc = pick("--expressions", {"arkit", "mtc"}, &expressions))) return rc;
    } else if (a == "--vmc") {
      if (!(v = val("--vmc"))) return usage();
      vmc = v;
    } else if (a == "--vmc-unbundled") {
      vmc_bundled = false;
    } else if (a == "--vmc-person") {
      if (!whole("--vmc-person", 0, 1e9, "a person id (a whole number)", &vmc_person)) return 2;
    } else if (a == "--smooth") {
      if (!whole("--smooth", 0, capture::kMaxSmoothLag, "a whole number of frames", &smooth_lag)) return 2;
    } else if (a == "--no-plant") {
      plant = false;
    } else if (a == "--texture") {
      texture = true;
    } else if (a == "-h" || a == "--help") {
      return usage(stdout);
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
  // (max_people 0: not given, the default below)
  if (vmc_person >= 0 && (vmc.empty() || (max_people == 0 ? capture::kMaxPeopleSlots : max_people) < 2)) {
    std::fprintf(stderr, "mtc capture: --vmc-person picks one of several people streamed: use it with --vmc HOST:PORT "
                         "and --max-people 2 or more\n");
    return 2;
  }
  // Stop signals: the frame being fitted is finished and every file closed whole (above). Taken
  // from here on, so a signal during start-up leaves no half-made folder behind either.
  struct sigaction sa;
  std::memset(&sa, 0, sizeof sa);
  sa.sa_handler = on_signal;  // no SA_RESTART: a blocking read on stdin returns
  sigemptyset(&sa.sa_mask);
  for (int sig : kStopSignals) sigaction(sig, &sa, nullptr);
  ::signal(SIGPIPE, SIG_IGN);

  if (skeleton.empty()) skeleton = frame_world ? "mixamo" : "mtc";
  if (rest.empty()) rest = frame_world ? "tpose" : "apose";
  if (bvh_units.empty()) bvh_units = frame_world ? "m" : "cm";
  if (expressions.empty()) expressions = frame_world ? "arkit" : "mtc";
  if (expressions == "arkit") {
    co.morph_targets = 1000;  // every expression basis (capture/arkit.h maps them)
    co.bound_sigma = true;    // σ in [0, 1]: weights never negative
  }
  if (!models_given) {
    std::string tried;
    if (!find_models(&co.models_dir, &tried)) {
      std::fprintf(stderr,
                   "mtc capture: no models found (blazepose-detector-holistic.mtcnet, body.mtcmodel, ...); looked in:\n%s"
                   "  pass --models DIR or set MTC_MODELS=DIR (`make models` builds them into models/)\n",
                   tried.c_str());
      return 1;
    }
  }
  // Up to 8 people unless --max-people says otherwise (docs/people.md "Default --max-people 8").
  if (max_people == 0) max_people = capture::kMaxPeopleSlots;
  io::FrameSourceOptions so;
  so.fps = fps;
  so.start = int64_t(start);
  so.max_frames = frames > 0 ? int64_t(frames) : -1;
  std::unique_ptr<io::FrameSource> src;
  Status st;
  try {
    st = io::open_frame_source(input, so, &src);
  } catch (const std::bad_alloc&) {
    st = Status::Error(input + ": out of memory while reading the input's header");
  }
  if (!st.ok()) {
    std::fprintf(stderr, "mtc capture: %s\n", st.message().c_str());
    return 1;
  }
  co.video = std::strcmp(src->kind(), "image") != 0;
  // Smoothing by default in video written to files; a VMC stream stays causal (no added latency)
  // unless --smooth is given. A still is one frame: smoothing leaves it as fitted.
  if (smooth_lag < 0) smooth_lag = co.video && vmc.empty() ? capture::kDefaultSmoothLag : 0;
  if (src->fps() > 0) co.fps = src->fps();
  // The memory budget, from the header's frame size, before anything is sized from it. Several
  // people: the most followed at once that the budget holds, at least one (capture/pipeline.h).
  std::string memory_note;
  {
    std::string why;
    uint64_t budget = 0;
    if (max_memory_mb > 0) {
      budget = uint64_t(max_memory_mb * 1e6);
      why = "--max-memory";
    } else {
      budget = capture::default_memory_budget(&why);
    }
    const bool encoded = std::strcmp(src->kind(), "y4m") != 0;
    const bool tracking = co.track && co.video && co.model == "body";
    const bool pipelined = threads >= 2 && pipeline != "off", tex = texture && co.model == "body";
    capture::MemoryEstimate est =
        capture::estimate_run_memory(src->width(), src->height(), encoded, tracking, pipelined, overlay, tex);
    est.smooth = capture::smooth_memory_bytes(smooth_lag, 1, overlay || tex, src->width(), src->height());
    auto people_est = [&](int n) {
      capture::MemoryEstimate e = capture::estimate_people_memory(src->width(), src->height(), encoded, tracking,
                                                                  pipelined, overlay, tex, n, threads);
      e.smooth = capture::smooth_memory_bytes(smooth_lag, capture::kMaxPeopleSlots, overlay || tex, src->width(),
                                              src->height());
      return e;
    };
    if (max_people > 1) {
      int fit = max_people;
      for (; fit > 1; --fit) {
        est = people_est(fit);
        if (est.total() <= budget) break;
      }
      if (fit == 1) est = people_est(1);
      if (fit < max_people && est.total() <= budget) {
        const capture::MemoryEstimate more = people_est(fit + 1);
        char buf[320];
        std::snprintf(buf, sizeof buf,
                      "followed at most %d %s at once (--max-people %d): %dx%d frames with %d people need an "
                      "estimated %.0f MB, over the memory budget of %.0f MB (%s); %d need %.0f MB",
                      fit, fit == 1 ? "person" : "people", max_people, src->width(), src->height(), fit + 1,
                      std::ceil(more.total() / 1e6), std::floor(budget / 1e6), why.c_str(), fit, std::ceil(est.total() / 1e6));
        memory_note = buf;
        max_people = fit;
      }
    }
    st = capture::check_memory_budget(src->label(), src->width(), src->height(), est, budget, why);
    if (!st.ok()) {
      std::fprintf(stderr, "mtc capture: %s\n", st.message().c_str());
      return 1;
    }
  }
  const bool several = max_people > 1 || !memory_note.empty();
  if (several) {
    capture::OutputOptions mo;
    mo.dir = outdir;
    mo.obj = obj;
    mo.overlay = overlay;
    mo.world = frame_world;
    capture::parse_skeleton_names(skeleton, &mo.names);
    mo.tpose = rest == "tpose";
    mo.bvh_scale = bvh_units == "cm" ? 100 : 1;
    mo.arkit = expressions == "arkit";
    mo.plant_feet = frame_world && plant;
    mo.texture = texture;
    mo.vmc = vmc;
    mo.vmc_bundled = vmc_bundled;
    mo.vmc_person = vmc_person;
    return run_people(src.get(), co, max_people, threads, pipeline, mo, quiet, so, memory_note, smooth_lag, tiles);
  }
  // Pipelined (2+ threads): reading and stages 1-2 on a second thread with a pool of threads / 2
  // for stage 1, stage 3 and the outputs on this one with the rest (capture/pipeline.h); size 1 = single-threaded. Otherwise one pool
  // that each stage uses in turn.
  const bool pipelined = pipeline != "off" && threads >= 2, share = pipelined && pipeline == "share";
  const int threads1 = pipelined ? threads / 2 : threads;
  ThreadPool pool1(threads1), pool23(pipelined ? threads - threads1 : 1);
  for (const ThreadPool* p : {&pool1, &pool23})
    if (!p->status().ok()) {
      std::fprintf(stderr, "mtc capture: --threads %d: %s\n", threads, p->status().message().c_str());
      return 1;
    }
  // share: the front thread, when idle, runs tasks of stage 3's loops (texture, flow, F_tex rows),
  // which scale on a second thread. Not the other way round: the nets' per-layer tasks are too
  // small for a guest (measured: with --no-track, the caller helping stage 1 made it slower, 48
  // vs 55 fps), so stage 1's pool takes no guests.
  if (share) pool23.allow_guests();
  // Capture and Outputs are large (fixed-size per-frame results, nets): on the heap, so that the
  // stack of this function stays small (mtc runs under ulimit -s 256).
  co.plan_track_at_first_frame = true;  // stage 3's buffers once the first frame is whole
  std::unique_ptr<capture::Capture> capp(new capture::Capture);
  capture::Capture& cap = *capp;
  try {
    st = cap.init(co, src->width(), src->height(), &pool1, pipelined ? &pool23 : &pool1);
  } catch (const std::bad_alloc&) {
    st = Status::Errorf("out of memory while loading the nets and the body model and planning the buffers for "
                        "%dx%d frames", src->width(), src->height());
  }
  if (!st.ok()) {
    std::fprintf(stderr, "mtc capture: %s\n", st.message().c_str());
    return 1;
  }
  if (co.track && co.video && !cap.tracking() && !quiet)
    std::fprintf(stderr, "mtc capture: note: stage 3 tracking needs the body model (--model body); running stages 1-2\n");
  const int64_t expected = expected_frames(*src, so);
  capture::OutputOptions oo;
  oo.dir = outdir;
  oo.obj = obj;
  oo.overlay = overlay;
  oo.fps = src->fps();
  oo.expected_frames = expected > 0 ? expected : 0;
  oo.world = frame_world;
  capture::parse_skeleton_names(skeleton, &oo.names);
  oo.tpose = rest == "tpose";
  oo.bvh_scale = bvh_units == "cm" ? 100 : 1;
  oo.arkit = expressions == "arkit";
  oo.vmc = vmc;
  oo.vmc_bundled = vmc_bundled;
  oo.plant_feet = frame_world && plant;
  oo.texture = texture;
  std::unique_ptr<capture::Outputs> outp(new capture::Outputs);
  capture::Outputs& out = *outp;
  st = out.open(oo, &cap);
  if (!st.ok()) {
    std::fprintf(stderr, "mtc capture: %s\n", st.message().c_str());
    return 1;
  }

  Progress prog;
  const capture::RunOptions ro = start_run(&prog, quiet, expected, pipelined, &pool1, &pool23, smooth_lag);
  capture::RunStats rs;
  capture::run(src.get(), &cap, &out, ro, &rs);
  const double t_start = prog.t_start;
  const bool progress_open = prog.open;
  const int64_t n = rs.frames, n_person = rs.with_person, n_tracked = rs.tracked;
  if (progress_open) std::fprintf(stderr, "\n");
  cap.release_frame_buffers();  // the nets and stage 3's buffers are not needed to write the outputs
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
  if (co.estimate_pitch && !co.has_gravity && !co.upper_body) {  // --camera-pitch auto
    double pitch;
    if (cap.estimated_pitch(&pitch))
      std::fprintf(stderr, "  camera pitch (--camera-pitch auto): %.1f degrees below the horizontal\n", pitch);
    else
      std::fprintf(stderr, "  camera pitch (--camera-pitch auto): no estimate (no frame showed the shoulders, hips, a knee and an ankle)\n");
  }
  if (n > 0 && n_person == 0)
    std::fprintf(stderr, "mtc capture: warning: no person found in any frame of %s\n", src->label().c_str());
  return finish_run(rs, cst, out.files());
}

mtc::app::Registrar reg{"capture", "images / folders / Y4M / MJPEG AVI -> params.jsonl, joints.csv, BVH, glTF, OBJ, overlays",
                        &run};

}  // namespace
