// capture/pipeline.h — the frame loop of `mtc capture`: frame source -> Capture -> Outputs, with
// stages 1-2 of the next frame running on a second thread while stage 3 and the outputs of the
// current frame run on the caller's thread.
//
// Why this is exact: stage 1 of frame i+1 (measure::Frontend) depends on frame i only through
// the frontend's own tracking state (body ROI from the alignment rows and their one-euro filter,
// hand and face ROIs from the previous landmarks), and stage 2 only through its own warm start
// (Ψ_i of stage 2, never stage 3's Ψ_i^+; capture/capture.h). Stage 3 never writes either. So
// Capture::front(i+1) before Capture::back(i) computes the same bytes as the sequential order,
// and frames are finished and written in input order. Frames per second become about
//   1000 / max(stages 1 + 2 + reading, stage 3 + outputs)   instead of   1000 / (their sum),
// and with shared idle time (pools that allow_guests(), core/thread_pool.h) the side that waits
// runs tasks of the other side's parallel loops, which moves the split towards half the total
// CPU per thread. `mtc capture` lets only the front thread help (stage 3's texture, flow and
// F_tex rows scale on a second thread; the nets' per-layer tasks do not, and a guest there made
// stage 1 slower).
//
// Timeline (pipelined, frames A = i, B = i+1, C = i+2):
//   front thread :  decode(B), front(B) = stages 1-2, read(C)  | serves the caller's pool while idle
//   caller thread:  back(A) = stage 3, write(A)     | waits for the front thread (serving stage 1's
//                                                     pool if that allows guests; the CLI's does not)
// C is read into the frame source (io::FrameSource::read: a Y4M stream keeps its 4:2:0 planes,
// 1.5 B/px) and decoded to RGB at the start of its own front(), into A's buffer, free by then.
// Two RGB frame buffers and two FrontResults rotate; all are allocated in run()'s start-up.
//
// Faults: a read error (truncated frame, ...) stops the reading, but the frames already read are
// still finished and written before it is reported; a stage or output error on frame i stops the
// run with frames < i written; *stop (SIGINT) finishes and writes the frames through front() or
// back() at that moment, drops the one only read, and returns. Reading happens on the front
// thread; the caller blocks SIGINT/SIGTERM while it runs (restored at the end), so the signal
// lands on the front thread and interrupts a blocking read of stdin there.
// Threads: the caller chooses how Capture was initialised: pipelined needs distinct stage-1 and
// stage-3 pools (Capture::init with two pools; size 1 = single-threaded); sequential (one
// thread, or RunOptions::pipelined false) works with any.
#pragma once
#include <signal.h>

#include <cstdint>
#include <string>

#include "capture/capture.h"
#include "capture/outputs.h"
#include "capture/smooth.h"
#include "core/status.h"
#include "io/frame_source.h"

namespace mtc {
namespace capture {

// Sums over the frames written (ms). wall: steady clock; cpu: CLOCK_THREAD_CPUTIME_ID of the
// thread that ran the step (a pool's workers not included).
struct RunStats {
  int64_t frames = 0, with_person = 0, tracked = 0;
  int64_t half_res_flows = 0;  // stage 3's flows at half resolution (capture::FrameResult)
  double ms_stage1 = 0, ms_stage2 = 0, ms_stage3 = 0, ms_out = 0;
  double cpu_stage1 = 0, cpu_stage2 = 0, cpu_stage3 = 0, cpu_out = 0;
  double ms_read = 0, cpu_read = 0;  // frame source next() (decoding), all frames read
  double ms_detector = 0, ms_body = 0, ms_hands = 0, ms_face = 0;  // stage 1's nets (wall)
  double cpu_detector = 0;  // run_people: the people's detection (thread CPU)
  // Thread CPU per iteration of the loop (one frame written each), summed: the caller's, the
  // front thread's (0 when sequential; guest work included), and Σ max(caller, front thread):
  // the wall time the loop would take if each thread had a core to itself -- an estimate of the
  // idle-machine time (pool workers of a sequential run are not counted).
  double cpu_caller = 0, cpu_helper = 0, cpu_critical = 0;
  int64_t people = 0;    // run_people: person-frames fitted (sum over frames of the people in each)
  int max_people_in_frame = 0;
  Status fail;           // the first error in frame order; the frames before it were written
  bool stopped = false;  // *RunOptions::stop ended the run
};

struct RunOptions {
  bool pipelined = true;                        // false: read, measure, fit, write one frame at a time
  const volatile sig_atomic_t* stop = nullptr;  // non-zero: stop after the frame being fitted
  // Called on the caller's thread after every written frame (progress line).
  void (*on_frame)(void* ctx, const FrameResult& r, const RunStats& so_far) = nullptr;
  void* ctx = nullptr;
  // Pipelined: the pools Capture was initialised with (stage 1's, stage 3's). Those that
  // allow_guests() get the other side's idle thread: the front thread serves POOL23 while it
  // waits for the next frame, the caller serves POOL1 while it waits for front().
  ThreadPool* pool1 = nullptr;
  ThreadPool* pool23 = nullptr;
  // --smooth L (capture/smooth.h): each frame is written once the next L are through stage 3,
  // from the smoothed motion; the frames still held are written when the loop ends (end of the
  // input, a stop, or a stage error: every frame through stage 3 is written; not after a failed
  // write). lag 0: written as they are finished.
  SmoothOptions smooth;
};

// Memory budget of a run (`mtc capture --max-memory`), checked from the header's frame size
// before anything is sized from it. The estimate is the sum of the parts below (bytes); the
// per-pixel figures are peak-RSS measurements of `mtc capture` (README "Limits") rounded up.
struct MemoryEstimate {
  uint64_t fixed = 0;    // nets, body model, their arenas and the stage 1-2 buffers (frame-size free)
  uint64_t frames = 0;   // input frames kept by the loop and the source (3 B/px each)
  uint64_t decode = 0;   // image decoding (stb's inflated rows and output, the encoded bytes)
  uint64_t stage3 = 0;   // the tracker's planned buffers (texture, renders; flow planes for its largest ROI)
  uint64_t overlay = 0;  // --overlay: rasterizer buffers and canvas
  uint64_t texture = 0;  // --texture: the bake's atlas tables, rasterizer and one person's texel sums
  uint64_t people = 0;   // several people (estimate_people_memory): MoveNet and the people beyond the first
  uint64_t smooth = 0;   // --smooth L: the smoother's ring (smooth_memory_bytes), set by the caller
  uint64_t total() const { return fixed + frames + decode + stage3 + overlay + texture + people + smooth; }
};
MemoryEstimate estimate_run_memory(int width, int height, bool encoded_frames, bool tracking, bool pipelined,
                                   bool overlay, bool texture = false);
// `mtc capture --max-people N` (N > 1) with PEOPLE people followed at once on THREADS worker
// threads (PIPELINED as above): the one-person estimate (the first person and stage 3's buffers,
// which the people share) + `people`: MoveNet (its weights and the part of its arena beyond the
// one it shares), per person beyond the first their Capture's own state (stage-2 buffers,
// previous frame, landmarks, filters) and with TEXTURE their texture store, and a set of net buffers
// per concurrent stage-1 task beyond the first (People::init: with 2+ threads, up to PEOPLE).
MemoryEstimate estimate_people_memory(int width, int height, bool encoded_frames, bool tracking, bool pipelined,
                                      bool overlay, bool texture, int people, int threads);
// The default budget: 3/4 of the machine's memory, lowered to 3/4 of what a cgroup memory.max
// allows and of the address space RLIMIT_AS (ulimit -v) leaves; *WHY names the source. On a
// 24 GB machine that is 18 GB: every frame up to the 67 Mpx cap passes (a 67 Mpx video with
// stage 3 estimates 13 GB), so the default refuses only what the machine or a limit cannot hold.
uint64_t default_memory_budget(std::string* why);
// "LABEL: WxH frames need an estimated N MB (...), over the memory budget of M MB (WHY)" when
// EST is over BUDGET.
Status check_memory_budget(const std::string& label, int width, int height, const MemoryEstimate& est,
                           uint64_t budget, const std::string& why);

// Runs SRC through CAP (initialised for SRC's frame size) into OUT (open) until the end of the
// input, an error or a stop; OUT is not closed. Allocates only before the first frame and while
// it arrives (frame buffers take the size of the frame read). An allocation failure or a thread
// that cannot be started ends the run with stats->fail naming the frame; nothing is thrown.
void run(io::FrameSource* src, Capture* cap, Outputs* out, const RunOptions& opt, RunStats* stats);

class People;
class PeopleOutputs;
// Several people (capture/people.h): the same loop with People::front (detection, identities,
// stages 1-2 of everyone) in place of Capture::front and People::back + PeopleOutputs::write in
// place of Capture::back + Outputs::write; pipelined needs People::init with two pools (the front
// pool may take guests: the caller then runs whole people's stage 1-2 tasks while it waits).
// Exact for the reason above, per person (people.h). Faults and stops as run(). on_frame gets a
// FrameResult whose frame is the input index and person is true when anybody was fitted.
// Allocates before the first frame, and when a new person appears (their motion record,
// capture/people_outputs.h; with PeopleOptions::lazy_slots, their slot).
void run_people(io::FrameSource* src, People* people, PeopleOutputs* out, const RunOptions& opt, RunStats* stats);

}  // namespace capture
}  // namespace mtc
