// capture/pipeline.cpp — see pipeline.h.
#include "capture/pipeline.h"

#include <pthread.h>
#if defined(__GLIBC__)
#include <malloc.h>
#endif
#include <sys/resource.h>
#include <unistd.h>
#include <time.h>

#include <atomic>
#include <cstdio>
#include <cstring>
#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <memory>
#include <mutex>
#include <new>
#include <system_error>
#include <thread>

#include "capture/people.h"
#include "capture/people_outputs.h"
#include "core/timing.h"
#include "flow/vertex_targets.h"
#include "track/options.h"

namespace mtc {
namespace capture {

namespace {

using Clock = std::chrono::steady_clock;

constexpr int kStopSignals[] = {SIGINT, SIGTERM, SIGHUP, SIGPIPE, SIGXCPU, SIGXFSZ};

// Allocation failure inside a frame: the frame and what was being done, as a Status.
Status out_of_memory(const std::string& label, int64_t frame, const char* what) {
  return Status::Errorf("%s: frame %lld: out of memory while %s", label.c_str(), (long long)frame, what);
}

struct Loop;

// One fitted frame's (or person-frame's) stage figures into S.
void add_frame(const FrameResult& r, RunStats* s) {
  s->tracked += r.tracked ? 1 : 0;
  s->half_res_flows += r.track_half_res_flows;
  s->ms_stage1 += r.ms_stage1, s->ms_stage2 += r.ms_stage2, s->ms_stage3 += r.ms_stage3;
  s->cpu_stage1 += r.cpu_stage1, s->cpu_stage2 += r.cpu_stage2, s->cpu_stage3 += r.cpu_stage3;
  const measure::FrontendTimes& ft = r.stage1_times;
  s->ms_detector += ft.detector, s->ms_body += ft.body, s->ms_hands += ft.hands, s->ms_face += ft.face;
}

// What the loop runs per frame: front() = the front half of a frame (stages 1-2 of one person;
// detection, stage 1 and identities of several) into result buffer BUF (0 or 1),
// finish() = stage 3 and the outputs of the frame whose front() filled BUF, with the run's
// statistics; false on an error (stats->fail set). One person (Capture + Outputs) or several
// (People + PeopleOutputs).
class Stages {
 public:
  virtual ~Stages() = default;
  virtual Status front(const ImageU8& frame, int index, int buf) = 0;
  virtual bool finish(Loop& L, const ImageU8& frame, int buf) = 0;
  // The loop has ended: the frames the smoother still holds are written (RunOptions::smooth),
  // unless a write failed; the error that ended the loop, if any, stays the run's.
  void flush(Loop& L);

 protected:
  // Writes every frame the smoother releases (FRAME: the image of the frame just pushed); false
  // once a write fails.
  virtual bool drain_(Loop& L, const ImageU8& frame) = 0;
  std::unique_ptr<MotionSmoother> sm_;  // RunOptions::smooth (null: off)
  bool write_failed_ = false;
  ImageU8 none_;  // the frame flush() passes when the outputs read no image
};

// The front thread: runs jobs {Stages::front of frame B, then the next read into frame C}, one
// at a time. While it has no job it serves POOL23 (stage 3's pool) as a guest, and while the
// caller waits for it in wait(), the caller serves POOL1 (stage 1's): each side lends its idle
// time to the other's parallel loops (a pool that is null or does not allow guests: the side
// just sleeps). Signals: the ones `mtc capture` takes as a stop (kStopSignals) are blocked in
// the caller while this thread exists and left as they were here, so they interrupt a blocking
// read of stdin, which happens here.
class FrontThread {
 public:
  FrontThread(Stages* stages, Loop* loop, ThreadPool* pool1, ThreadPool* pool23)
      : stages_(stages), loop_(loop), pool1_(pool1 && pool1->guests_allowed() ? pool1 : nullptr),
        pool23_(pool23 && pool23->guests_allowed() ? pool23 : nullptr) {
    sigset_t block;
    sigemptyset(&block);
    for (int sig : kStopSignals) sigaddset(&block, sig);
    pthread_sigmask(SIG_BLOCK, &block, &caller_mask_);
    try {
      th_ = std::thread([this] { run_thread(); });
    } catch (const std::system_error& e) {
      start_error_ = Status::Errorf("cannot start the pipeline's front thread: %s (a process/thread limit, ulimit -u?)",
                                    e.code().message().c_str());
    } catch (const std::bad_alloc&) {
      start_error_ = Status::Error("cannot start the pipeline's front thread: out of memory");
    }
    if (!start_error_.ok()) pthread_sigmask(SIG_SETMASK, &caller_mask_, nullptr);
  }
  const Status& start_error() const { return start_error_; }
  ~FrontThread() {
    if (!th_.joinable()) return;
    quit_.store(true);
    notify(pool23_);
    th_.join();
    pthread_sigmask(SIG_SETMASK, &caller_mask_, nullptr);  // a signal kept pending arrives now
  }
  // FRAME (null: none; the frame the last job read, decoded into it first) into result buffer
  // BUF, then (READ) the next frame, kept in the source until the next job decodes it.
  void submit(ImageU8* frame, int index, int buf, bool read) {
    frame_ = frame, index_ = index, buf_ = buf, read_ = read;
    state_.store(kPosted, std::memory_order_release);
    notify(pool23_);
  }
  // CPU time the front thread has used so far, ms (its guest work included).
  double cpu_ms() const {
    clockid_t id;
    timespec ts;
    if (pthread_getcpuclockid(const_cast<std::thread&>(th_).native_handle(), &id) != 0 || clock_gettime(id, &ts) != 0)
      return 0;
    return double(ts.tv_sec) * 1e3 + double(ts.tv_nsec) * 1e-6;
  }
  // Waits for the job: front()'s status; the read's outcome in the fields below.
  Status wait() {
    auto done = [this] { return state_.load(std::memory_order_acquire) == kDone; };
    if (pool1_) {
      pool1_->serve(done);
    } else {
      std::unique_lock<std::mutex> lk(mu_);
      cv_.wait(lk, done);
    }
    state_.store(kIdle, std::memory_order_relaxed);
    return status_;
  }
  bool got_frame = false;  // the read delivered a frame, index read_index
  int read_index = 0;
  Status read_fail;        // the read failed (not at the end, not stopped)
  double read_ms = 0, read_cpu = 0;

 private:
  enum State { kIdle, kPosted, kDone };
  void notify(ThreadPool* pool) {
    { std::lock_guard<std::mutex> lk(mu_); }
    cv_.notify_all();
    if (pool) pool->wake_guests();
  }
  void run_thread();
  Stages* stages_;
  Loop* loop_;
  ThreadPool *pool1_, *pool23_;
  sigset_t caller_mask_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::atomic<int> state_{kIdle};
  std::atomic<bool> quit_{false};
  ImageU8* frame_ = nullptr;
  int index_ = 0;
  int buf_ = 0;
  bool read_ = false;
  Status status_;
  Status start_error_;
  std::thread th_;
};

struct Loop {
  io::FrameSource* src;
  const RunOptions* opt;
  RunStats* stats;
  bool stopped() const { return opt->stop && *opt->stop; }

  // Next frame into F (null: kept in the source for decode()); false at the end, on a stop or on
  // an error (*READ_FAIL). Adds its wall and thread CPU ms to *MS, *CPU.
  bool read(ImageU8* f, int* index, Status* read_fail, double* ms, double* cpu) {
    if (stopped()) return false;
    const auto t0 = Clock::now();
    const double c0 = thread_cpu_ms();
    bool end = false;
    Status st;
    try {
      st = f ? src->next(f, &end) : src->read(&end);
    } catch (const std::bad_alloc&) {
      st = out_of_memory(src->label(), src->frame_index() + 1, "reading and decoding it");
    }
    *ms += ms_since(t0);
    *cpu += thread_cpu_ms() - c0;
    if (stopped()) return false;
    if (!st.ok()) {
      *read_fail = st;
      return false;
    }
    if (end) return false;
    *index = int(src->frame_index());
    return true;
  }
  // The frame read(nullptr, ...) kept, into F (sized at start-up: no allocation); time as read().
  void decode(ImageU8* f, double* ms, double* cpu) {
    const auto t0 = Clock::now();
    const double c0 = thread_cpu_ms();
    src->decode(f);
    *ms += ms_since(t0);
    *cpu += thread_cpu_ms() - c0;
  }
  bool front_failed(const Status& st) {
    stats->fail = Status::Errorf("%s: %s", src->label().c_str(), st.message().c_str());
    return false;
  }
  // Stage 3 (BACK, run under the out-of-memory guard) failed or threw: stats->fail; false.
  bool back_failed(const Status& st, int64_t frame) {
    stats->fail = st.message() == "bad_alloc" ? out_of_memory(src->label(), frame, "running stage 3")
                                              : Status::Errorf("%s: %s", src->label().c_str(), st.message().c_str());
    return false;
  }
  // Runs WRITE (the outputs of FRAME) with its time in the stats; false (stats->fail) on an error.
  template <class W>
  bool write(int64_t frame, W&& write_fn) {
    const auto t0 = Clock::now();
    const double c0 = thread_cpu_ms();
    Status st;
    try {
      st = write_fn();
    } catch (const std::bad_alloc&) {
      st = out_of_memory(src->label(), frame, "writing its outputs");
    }
    stats->ms_out += ms_since(t0);
    stats->cpu_out += thread_cpu_ms() - c0;
    if (!st.ok()) {
      stats->fail = st;
      return false;
    }
    return true;
  }
};

void Stages::flush(Loop& L) {
  if (!sm_ || write_failed_) return;
  sm_->finish();
  const Status first = L.stats->fail;
  drain_(L, none_);
  if (!first.ok()) L.stats->fail = first;
}

// One person: Capture::front / back, Outputs::write.
class OneStages final : public Stages {
 public:
  OneStages(Capture* cap, Outputs* out) : cap_(cap), out_(out), fr_(new FrontResult[2]), res_(new PersonFrame[2]) {}
  Status init_smoother(const SmoothOptions& so, int w, int h) {
    if (so.lag <= 0) return Status::Ok();
    sm_.reset(new MotionSmoother);
    res_[0].person_id = 0;
    return sm_->init(*cap_, so, 1, out_->reads_frame_image(), w, h);
  }
  Status front(const ImageU8& frame, int index, int buf) override { return cap_->front(frame, index, &fr_[buf]); }
  bool finish(Loop& L, const ImageU8& frame, int buf) override {
    const FrontResult& fr = fr_[buf];
    FrameResult* res = &res_[0].r;
    Status st;
    try {
      st = cap_->back(frame, fr, res);
    } catch (const std::bad_alloc&) {
      L.stats->fail = out_of_memory(L.src->label(), fr.r.frame, "running stage 3");
      return false;
    }
    if (!st.ok()) {
      L.stats->fail = Status::Errorf("%s: %s", L.src->label().c_str(), st.message().c_str());
      return false;
    }
    if (!sm_) return write_(L, *res, frame);
    sm_->push(res->frame, res_.get(), 1, &frame);
    return drain_(L, frame);
  }
 private:
  bool drain_(Loop& L, const ImageU8& frame) override {
    int n = 0, index = 0;
    const ImageU8* image = nullptr;
    while (sm_->pop(&res_[1], &n, &index, &image))
      if (!write_(L, res_[1].r, image ? *image : frame)) return false;
    return true;
  }
  bool write_(Loop& L, const FrameResult& r, const ImageU8& frame) {
    if (!L.write(r.frame, [&] { return out_->write(r, frame); })) {
      write_failed_ = true;
      return false;
    }
    RunStats& s = *L.stats;
    ++s.frames;
    s.with_person += r.person ? 1 : 0;
    add_frame(r, &s);
    if (L.opt->on_frame) L.opt->on_frame(L.opt->ctx, r, s);
    return true;
  }
  Capture* cap_;
  Outputs* out_;
  std::unique_ptr<FrontResult[]> fr_;  // ~30 KB each: off the stack, once
  std::unique_ptr<PersonFrame[]> res_;  // [0] stage 3's result, [1] the smoother's (person_id 0)
};

// Several people: People::front / back, PeopleOutputs::write.
class PeopleStages final : public Stages {
 public:
  PeopleStages(People* people, PeopleOutputs* out)
      : people_(people), out_(out), pf_(new PeopleFront[2]), pers_(new PersonFrame[2 * kMaxPeopleSlots]),
        progress_(new FrameResult) {}
  Status init_smoother(const SmoothOptions& so, int w, int h) {
    if (so.lag <= 0) return Status::Ok();
    sm_.reset(new MotionSmoother);
    return sm_->init(people_->first(), so, kMaxPeopleSlots, out_->reads_frame_image(), w, h);
  }
  Status front(const ImageU8& frame, int index, int buf) override { return people_->front(frame, index, &pf_[buf]); }
  bool finish(Loop& L, const ImageU8& frame, int buf) override {
    PeopleFront& pf = pf_[buf];
    int n = 0;
    Status st;
    try {
      st = people_->back(frame, pf, pers_.get(), &n);
    } catch (const std::bad_alloc&) {
      L.stats->fail = out_of_memory(L.src->label(), pf.frame, "running stage 3");
      return false;
    }
    if (!st.ok()) {
      L.stats->fail = Status::Errorf("%s: %s", L.src->label().c_str(), st.message().c_str());
      return false;
    }
    // the people's stage figures and the detection's are counted when the frame is finished
    RunStats& s = *L.stats;
    for (int i = 0; i < n; ++i) add_frame(pers_[size_t(i)].r, &s);
    s.ms_detector += pf.ms_detect;  // the people's detection (their own stage 1 does not detect)
    s.cpu_detector += pf.cpu_detect;
    if (!sm_) return write_(L, pf.frame, pers_.get(), n, frame);
    sm_->push(pf.frame, pers_.get(), n, &frame);
    return drain_(L, frame);
  }
 private:
  bool drain_(Loop& L, const ImageU8& frame) override {
    PersonFrame* out = pers_.get() + kMaxPeopleSlots;
    int n = 0, index = 0;
    const ImageU8* image = nullptr;
    while (sm_->pop(out, &n, &index, &image))
      if (!write_(L, index, out, n, image ? *image : frame)) return false;
    return true;
  }
  bool write_(Loop& L, int index, const PersonFrame* pers, int n, const ImageU8& frame) {
    if (!L.write(index, [&] { return out_->write(index, pers, n, frame); })) {
      write_failed_ = true;
      return false;
    }
    RunStats& s = *L.stats;
    ++s.frames;
    s.with_person += n > 0 ? 1 : 0;
    s.people += n;
    s.max_people_in_frame = std::max(s.max_people_in_frame, n);
    progress_->frame = index;
    progress_->person = n > 0;
    if (L.opt->on_frame) L.opt->on_frame(L.opt->ctx, *progress_, s);
    return true;
  }
  People* people_;
  PeopleOutputs* out_;
  std::unique_ptr<PeopleFront[]> pf_;      // ~250 KB each
  std::unique_ptr<PersonFrame[]> pers_;    // [0, kMaxPeopleSlots) stage 3's, then the smoother's
  std::unique_ptr<FrameResult> progress_;  // what on_frame sees: the frame, and whether anybody was fitted
};

void FrontThread::run_thread() {
  pthread_sigmask(SIG_SETMASK, &caller_mask_, nullptr);  // the caller's signals are taken here
  auto posted = [this] { return quit_.load() || state_.load(std::memory_order_acquire) == kPosted; };
  for (;;) {
    if (pool23_) {
      pool23_->serve(posted);
    } else {
      std::unique_lock<std::mutex> lk(mu_);
      cv_.wait(lk, posted);
    }
    if (quit_.load()) return;
    read_ms = read_cpu = 0;
    try {
      if (frame_) loop_->decode(frame_, &read_ms, &read_cpu);
      status_ = frame_ ? stages_->front(*frame_, index_, buf_) : Status::Ok();
    } catch (const std::bad_alloc&) {
      status_ = Status::Errorf("frame %d: out of memory while running stages 1-2", index_);
    }
    got_frame = false;
    read_fail = Status::Ok();
    if (read_ && status_.ok()) got_frame = loop_->read(nullptr, &read_index, &read_fail, &read_ms, &read_cpu);
    state_.store(kDone, std::memory_order_release);
    notify(pool1_);
  }
}

void run_loop(Loop& L, Stages* stages, const RunOptions& opt, Status* read_fail);

// run() and run_people(): the loop over STAGES with its start-up and fault rules (pipeline.h).
void run_stages(io::FrameSource* src, Stages* stages, const RunOptions& opt, RunStats* stats) {
  Loop L{src, &opt, stats};
  Status read_fail;
#if defined(__GLIBC__)
  // Start-up is over: the load-time blocks freed by now (the nets' file images, model parsing,
  // the outputs' rest mesh) leave free pages inside glibc's heap, which stays resident until
  // trimmed. One malloc_trim returns them to the kernel before the first frame (about 3 MB).
  malloc_trim(0);
#endif
  try {
    run_loop(L, stages, opt, &read_fail);
    stages->flush(L);
  } catch (const std::bad_alloc&) {  // the run's own buffers (frames, results): before any frame
    stats->fail = Status::Errorf("%s: out of memory for the run's %dx%d frame buffers", src->label().c_str(),
                                 src->width(), src->height());
  }
  if (L.stopped()) stats->stopped = true;
  // A read error counts only when every frame before it went through (the sequential order
  // would not have read past an earlier failure) and the run was not stopped.
  if (stats->fail.ok() && !stats->stopped && !read_fail.ok()) stats->fail = read_fail;
}

}  // namespace

void run(io::FrameSource* src, Capture* cap, Outputs* out, const RunOptions& opt, RunStats* stats) {
  *stats = RunStats();
  if (opt.pipelined && !cap->can_pipeline()) {
    stats->fail = Status::Error("capture::run: pipelined, but stages 1 and 3 share a thread pool (Capture::init with two)");
    return;
  }
  std::unique_ptr<OneStages> stages;
  try {
    stages.reset(new OneStages(cap, out));
    stats->fail = stages->init_smoother(opt.smooth, src->width(), src->height());
  } catch (const std::bad_alloc&) {
    stats->fail = Status::Errorf("%s: out of memory for the run's frame results", src->label().c_str());
  }
  if (!stats->fail.ok()) return;
  run_stages(src, stages.get(), opt, stats);
}

void run_people(io::FrameSource* src, People* people, PeopleOutputs* out, const RunOptions& opt, RunStats* stats) {
  *stats = RunStats();
  if (opt.pipelined && !people->can_pipeline()) {
    stats->fail =
        Status::Error("capture::run_people: pipelined, but stages 1 and 3 share a thread pool (People::init with two)");
    return;
  }
  std::unique_ptr<PeopleStages> stages;
  try {
    stages.reset(new PeopleStages(people, out));
    stats->fail = stages->init_smoother(opt.smooth, src->width(), src->height());
  } catch (const std::bad_alloc&) {
    stats->fail = Status::Errorf("%s: out of memory for the run's frame results", src->label().c_str());
  }
  if (!stats->fail.ok()) return;
  run_stages(src, stages.get(), opt, stats);
}

namespace {

// The loop of run_stages(). Frame buffers are sized by the source as the first frame arrives
// (the pipeline's other two after it), not from the header alone.
void run_loop(Loop& L, Stages* stages, const RunOptions& opt, Status* read_failp) {
  io::FrameSource* src = L.src;
  RunStats* stats = L.stats;
  const int w = src->width(), h = src->height();
  Status& read_fail = *read_failp;
  if (!opt.pipelined) {
    ImageU8 frame;
    int idx = 0;
    double c_prev = thread_cpu_ms();
    while (L.read(&frame, &idx, &read_fail, &stats->ms_read, &stats->cpu_read)) {
      Status st;
      try {
        st = stages->front(frame, idx, 0);
      } catch (const std::bad_alloc&) {
        st = Status::Errorf("frame %d: out of memory while running stages 1-2", idx);
      }
      if (!st.ok()) {
        L.front_failed(st);
        break;
      }
      if (!stages->finish(L, frame, 0)) break;
      const double c = thread_cpu_ms();
      stats->cpu_caller += c - c_prev;
      stats->cpu_critical += c - c_prev;
      c_prev = c;
      if (L.stopped()) break;
    }
  } else {
    // Frame q of the run is read into the source while frame q - 1 runs front() and q - 2 is
    // finished; it is decoded into frames[q % 2] (free by then: frame q - 2 is done) at the start
    // of its own front(), whose result goes to buffer q % 2 (pipeline.h).
    ImageU8 frames[2];
    int index[2] = {0, 0};
    FrontThread helper(stages, &L, opt.pool1, opt.pool23);
    if (!helper.start_error().ok()) {
      stats->fail = helper.start_error();
      return;
    }
    bool reading = true, have_a = false, have_b = false;
    int64_t qa = -1, qb = -1, q_next = 0;
    double c_prev = thread_cpu_ms(), h_prev = helper.cpu_ms();
    for (;;) {
      const bool want_read = reading && !L.stopped();
      if (!have_a && !have_b && !want_read) break;
      helper.submit(have_b ? &frames[qb % 2] : nullptr, have_b ? index[qb % 2] : 0, have_b ? int(qb % 2) : 0,
                    want_read);
      const bool ok_a = !have_a || stages->finish(L, frames[qa % 2], int(qa % 2));
      const Status st_b = helper.wait();
      stats->ms_read += helper.read_ms;
      stats->cpu_read += helper.read_cpu;
      bool got = false;
      if (want_read && st_b.ok()) {
        got = helper.got_frame;
        if (got) index[q_next % 2] = helper.read_index;
        if (got && q_next == 0)  // the first frame is whole: both buffers take its size
          for (int k = 0; k < 2; ++k) frames[k].reserve(w, h, 3);
        if (!got) {
          reading = false;
          read_fail = helper.read_fail;
        }
      }
      if (ok_a && have_a) {  // iteration of a written frame: both threads' CPU since the last one
        const double c = thread_cpu_ms(), hc = helper.cpu_ms();
        stats->cpu_caller += c - c_prev;
        stats->cpu_helper += hc - h_prev;
        stats->cpu_critical += std::max(c - c_prev, hc - h_prev);
        c_prev = c, h_prev = hc;
      }
      if (!ok_a) break;
      if (!st_b.ok()) {
        L.front_failed(st_b);
        break;
      }
      if (L.stopped()) {  // finish the frame whose front() is done; drop the one only read
        if (have_b) stages->finish(L, frames[qb % 2], int(qb % 2));
        break;
      }
      have_a = have_b, qa = qb;
      have_b = got;
      if (got) qb = q_next++;
    }
  }
}

}  // namespace

}  // namespace capture
}  // namespace mtc

namespace mtc {
namespace capture {

// Peak RSS of `mtc capture` (3 frames of franck.mp4 scaled, --threads 2) at two frame sizes,
// split into a part that does not depend on the frame size and bytes per pixel, each rounded up:
//   video, --no-track   640x480 44.0 MB, 1920x1080 59.3 MB: 41.4 MB + 8.7 B/px (2 RGB frames and
//                       the source's own: Y4M 4:2:0 planes 1.5 B, others an RGB frame, 3 B), the
//                       fixed part given 6 MiB of headroom (other CPUs, libc, kernels)
//   video, stage 3      640x480 60.8 MB, 1920x1080 82.0 MB: + 12 MB (8 MB measured on franck
//                       at 640x480: mesh, evaluators, atlas tables and the 1 MB of its colour
//                       plane extracted, LM, normal equations; the colour plane's other 2 MB; what
//                       zero pages add over a long run, 2.5 MB in 300 frames) + 7.5 B per frame pixel
//                       (synthetic image 3, previous frame 3 when kept whole, the two working-
//                       resolution frames 1.5) + 112.5 B per pixel of the person's region, which the working
//                       resolution keeps under TrackOptions::work_max_roi_px (150000) at any
//                       frame size (rasterizer 20, z-buffer 4, half-resolution copies 1.5, and
//                       the flow's 87: Farneback's two frames' planes 50 (grey 4, coarser levels
//                       1, expansion 20 each), the forward flows 16 and the backward ones' coarser
//                       levels 4, mask 1, both outputs 16). The rasterizers' and Farneback's planes and the images
//                       are zero pages resident only over the region (render/raster.h
//                       "Viewport", flow/farneback.h "Memory"), so this is the bound a person
//                       filling the frame reaches.
//   PNG/JPEG stills     2048^2 125 MB: decode + frames (16 + 12 B/px, an upper bound)
//   --overlay           1920x1080 +70 MB, 640x480 +11.3 MB: 34-37 B/px
// (stb's PNG inflate buffer grows by doubling, so an 8192^2 PNG peaks near 28 B/px.)
namespace {
constexpr uint64_t kFixedBytes = 46ull << 20;         // nets (f16 weights, shared banded arena) + body model + stage 1-2
constexpr uint64_t kFrameBytesPerPx = 3;              // one RGB8 frame
constexpr uint64_t kDecodeBytesPerPx = 16;            // stb: inflated rows / planes + its RGB output
constexpr uint64_t kStage3FixedBytes = 12ull << 20;   // stage 3's frame-size-free part (mesh, atlas, LM)
constexpr uint64_t kStage3BytesPerPx = 5;             // stage 3's frame-sized images per pixel (synthetic, working frames)
constexpr uint64_t kStage3BytesPerRoiPx = 113;        // its buffers per pixel of the person's region (rasterizers, flow)
constexpr uint64_t kOverlayBytesPerPx = 40;           // rasterizer (depth, ids, barycentrics) + canvas
// --texture: TextureBaker (atlas tables, one frame's atlas) + the sums, whose pages take memory
// where texels are seen: 640x480, +15.2 MB over 3 frames of franck, +17.2 over 300 (40
// extractions); the rest is headroom for a person seen from every side
constexpr uint64_t kTextureFixedBytes = 15ull << 20;
constexpr uint64_t kTextureBytesPerPx = 20;           // its rasterizer over the frame
constexpr uint64_t kPeopleDetectorBytes = 14ull << 20;  // several people: MoveNet
// a person beyond the first: their Capture's state (measured 2.7 MB at 640x480: slot 1.1, stage 2
// 1.6, docs/people.md "Memory of each further person")
constexpr uint64_t kPersonBytes = 4ull << 20;
constexpr uint64_t kPersonBytesPerPx = 3;               // ... and their previous frame
// ... their compact texture store (--texture; capture/outputs.h TextureSums): at most
// TextureBaker::kCompactBytes of crops and their fits; measured 0.3-0.5 MB per person on the
// three-person synthetic scene (40 frames). A person whose crops outgrow it goes on with running
// sums, about half of their 13.6 MB seen from one side.
constexpr uint64_t kTextureStoreBytes = 8ull << 20;
constexpr uint64_t kTaskSetBytes = 5ull << 20;          // a concurrent stage-1 task's net buffers beyond the first (measured 4.8 MB)
}  // namespace

MemoryEstimate estimate_run_memory(int width, int height, bool encoded_frames, bool tracking, bool pipelined,
                                   bool overlay, bool texture) {
  const uint64_t px = uint64_t(width > 0 ? width : 0) * uint64_t(height > 0 ? height : 0);
  MemoryEstimate e;
  e.fixed = kFixedBytes;
  // the loop's frames (2 pipelined, 1 sequential) + the source's own planes / decode output
  e.frames = px * kFrameBytesPerPx * ((pipelined ? 2 : 1) + 1);
  e.decode = encoded_frames ? px * kDecodeBytesPerPx : 0;
  // stage 3: the frame-sized images + the previous frame, and the buffers of the person's region,
  // at most work_max_roi_px working pixels (the default "accurate" preset's; "fast" has the same)
  const uint64_t roi_px = std::min(px, uint64_t(track::TrackOptions().work_max_roi_px));
  e.stage3 = tracking ? kStage3FixedBytes + px * (kStage3BytesPerPx + kFrameBytesPerPx) + roi_px * kStage3BytesPerRoiPx
                      : 0;
  e.overlay = overlay ? px * kOverlayBytesPerPx : 0;
  e.texture = texture ? kTextureFixedBytes + px * kTextureBytesPerPx : 0;
  return e;
}

MemoryEstimate estimate_people_memory(int width, int height, bool encoded_frames, bool tracking, bool pipelined,
                                      bool overlay, bool texture, int people, int threads) {
  MemoryEstimate e = estimate_run_memory(width, height, encoded_frames, tracking, pipelined, overlay, texture);
  const uint64_t px = uint64_t(width > 0 ? width : 0) * uint64_t(height > 0 ? height : 0);
  const int n = std::max(people, 1);
  // People::init's concurrent stage-1 tasks: the front pool (threads / 2 pipelined, with the
  // caller as a guest; otherwise all the threads), at most one per person
  const int tasks = threads < 2 ? 1 : std::min(n, pipelined ? threads / 2 + 1 : threads);
  e.people = kPeopleDetectorBytes + uint64_t(n - 1) * (kPersonBytes + px * kPersonBytesPerPx +
                                                       (texture ? kTextureStoreBytes : 0)) +
             uint64_t(tasks - 1) * kTaskSetBytes;
  return e;
}

uint64_t default_memory_budget(std::string* why) {
  char buf[128];
  const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGESIZE);
  uint64_t ram = pages > 0 && page > 0 ? uint64_t(pages) * uint64_t(page) : (4ull << 30);
  uint64_t budget = ram / 4 * 3;
  std::snprintf(buf, sizeof buf, "3/4 of the machine's %.1f GB", double(ram) / 1e9);
  std::string src = buf;
  // cgroup v2 limit of this process's group (containers)
  if (std::FILE* f = std::fopen("/sys/fs/cgroup/memory.max", "r")) {
    unsigned long long v = 0;
    if (std::fscanf(f, "%llu", &v) == 1 && v > 0 && v / 4 * 3 < budget) {
      budget = v / 4 * 3;
      std::snprintf(buf, sizeof buf, "3/4 of the cgroup's memory.max %.1f GB", double(v) / 1e9);
      src = buf;
    }
    std::fclose(f);
  }
  // ulimit -v: what is left of the address space now; thread stacks and malloc's arenas take
  // address space beyond the RSS the estimate counts, so 3/4 of it is the budget (measured: a
  // 640x480 video whose estimate is 181 MB runs under ulimit -v 250000, not under 200000)
  struct rlimit rl;
  if (getrlimit(RLIMIT_AS, &rl) == 0 && rl.rlim_cur != RLIM_INFINITY) {
    uint64_t vm = 0;
    if (std::FILE* f = std::fopen("/proc/self/statm", "r")) {
      unsigned long long pages_vm = 0;
      if (std::fscanf(f, "%llu", &pages_vm) == 1) vm = pages_vm * uint64_t(page > 0 ? page : 4096);
      std::fclose(f);
    }
    const uint64_t left = uint64_t(rl.rlim_cur) > vm ? uint64_t(rl.rlim_cur) - vm : 0;
    if (left / 4 * 3 < budget) {
      budget = left / 4 * 3;
      std::snprintf(buf, sizeof buf, "3/4 of the address space ulimit -v leaves, %.0f MB", double(left) / 1e6);
      src = buf;
    }
  }
  if (why) *why = src;
  return budget;
}

Status check_memory_budget(const std::string& label, int width, int height, const MemoryEstimate& e, uint64_t budget,
                           const std::string& why) {
  if (e.total() <= budget) return Status::Ok();
  auto mb = [](uint64_t b) { return (unsigned long long)((b + 999999) / 1000000); };
  char extra[96] = "";
  if (e.texture || e.people)
    std::snprintf(extra, sizeof extra, ", texture %llu, several people %llu", mb(e.texture), mb(e.people));
  if (e.smooth) {
    const size_t n = std::strlen(extra);
    std::snprintf(extra + n, sizeof extra - n, ", smoothing %llu", mb(e.smooth));
  }
  return Status::Errorf("%s: %dx%d frames need an estimated %llu MB (models and stages 1-2 %llu, frames %llu, "
                        "decoding %llu, stage 3 %llu, overlay %llu%s), over the memory budget of %llu MB (%s; "
                        "--max-memory MB sets it)",
                        label.c_str(), width, height, mb(e.total()), mb(e.fixed), mb(e.frames), mb(e.decode),
                        mb(e.stage3), mb(e.overlay), extra, mb(budget), why.c_str());
}

}  // namespace capture
}  // namespace mtc
