// nn/net.h — a loaded network: validated graph, packed weights, one planned activation arena.
//
// File: a .mtcnet is a core/container.h container of kind "NET\0". Its metadata is the op graph
// in the text form specified in nn/graph.h (values with shapes, inputs, outputs with their TFJS
// signature names, ops in execution order); its tensors are the weights (f16 or f32) the ops
// name. weights_tool convert writes it from a TFJS graph model.
//
// Load (allocates; start-up only):
//   1. container checks (magic, version, byte order, bounds, checksum) — core/container.cpp;
//   2. graph text parsed, every value id/op order checked, every op's output shape re-derived
//      from its inputs and weight shapes and compared with the declared one ("tensor 'w' has
//      shape [..], expected [..]");
//   3. weights packed for the kernels (nn/kernels.h): an op's f16 weight tensor stays f16 in
//      memory in the packed layout (one f16 buffer), f32 tensors, biases, PReLU slopes and
//      constants are converted to float32 (one f32 buffer);
//   4. planning: each value lives from the op that writes it to the last op that reads it
//      (inputs and outputs live for the whole pass); values are placed greedily, largest first,
//      at the lowest 64-byte aligned offset not overlapping any placed value with an
//      overlapping lifetime (a banded block's intermediates are its strips, living for the whole
//      block, which reads its input and writes its output from its first op to its last); three
//      orders are tried (largest first, largest lifetime x size first, earliest first) and the
//      smallest arena kept. The arena is one allocation of arena_bytes().
// Banded blocks: an inverted-residual block (a Conv2D expand, optional: a 1x1 conv or a net's
// first strided conv; then a DepthwiseConv2D; then a pointwise Conv2D project; each
// intermediate read only by the next op)
// whose intermediates take 2 MiB or more runs as one step, a band of the depthwise's output rows
// at a time: the expand fills a strip of the rows the band reads (rows shared with the previous
// band are kept, never recomputed), the depthwise writes the band into a second strip, the
// project writes the band's rows of the block's output. The plan holds the two strips (about
// 1 MiB together) in place of the whole intermediates, which never exist: the largest values of
// the MobileNet-style nets (MoveNet's 128x128x144 expansion, 9.4 MB) are such intermediates.
// Every output value comes from the same kernel call on the same operands in the same order as
// op by op (nn/kernels_impl.h), so the outputs are the same bytes.
// forward() runs the ops in order on the arena; an op with f16 weights first widens its packed
// block into the net's scratch (nn/widen.h; the largest op's block, planned at load), so the
// kernels read exactly the floats an f32 packing would hold at half the resident bytes (the
// weights of the default nets: 39 MB as f32, 19 MB as f16). forward() allocates nothing, and gives bit-identical
// outputs for any pool size (kernels and the ops here split work into tasks whose bounds do
// not depend on the thread count; no op sums across tasks).
//
// Tensors: float32, batch 1, NHWC ([1,H,W,C]); dense outputs [1,N]. Units are the net's
// (see nn/preprocess.h for what the inputs hold).
#pragma once
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/container.h"
#include "core/status.h"
#include "core/thread_pool.h"
#include "nn/graph.h"
#include "nn/kernels.h"

namespace mtc {
namespace nn {

// Caps checked while loading, before anything is allocated: one value holds at most 64 Mi
// floats (nn/graph.cpp), the planned activation arena at most kMaxArenaBytes (the largest net
// mtc ships, blazepose-heavy, plans well under 100 MiB).
constexpr size_t kMaxArenaBytes = size_t(1) << 30;

class Net {
 public:
  Net();
  ~Net();
  Net(Net&&) noexcept;
  Net& operator=(Net&&) noexcept;
  Net(const Net&) = delete;
  Net& operator=(const Net&) = delete;

  // POOL may be nullptr (single-threaded); it must outlive the Net.
  static Status load_file(const std::string& path, ThreadPool* pool, Net* out);
  // DATA must be 64-byte aligned and outlive the Net (weights linked into the binary).
  static Status load_memory(const void* data, size_t size, const std::string& label, ThreadPool* pool, Net* out);
  // A second instance of this net for concurrent use (start-up; allocates): the same plan,
  // outputs kept or dropped as here, its own activation arena (zero pages until written), and
  // the packed weights, the graph and the built ops shared read-only (not copied; both
  // instances keep them alive). The two may run forward() on
  // different threads at the same time; outputs are byte-identical to this net's on equal input.
  Status replicate(ThreadPool* pool, Net* out) const;
  // Makes the COUNT nets of NETS (loaded; start-up, allocates) use one activation arena and one
  // weight scratch, each the largest of theirs, in place of their own: for nets that never run
  // at the same time (one's forward() clobbers the other's inputs and outputs, so a caller
  // writes a net's input, runs it and reads its outputs before running another). Outputs are
  // unchanged byte for byte. A later replicate() of one of them gets its own buffers again.
  static Status share_buffers(Net* const* nets, int count);
  // The activation arena and weight scratch forward() runs on, with their sizes in floats (one
  // net's own, or one shared by several): a set a caller keeps to lend to other nets.
  struct Buffers {
    std::shared_ptr<float> arena, scratch;
    size_t arena_floats = 0, scratch_floats = 0;
  };
  Buffers buffers() const;
  // Runs on B from now on (no allocation: shared pointers are copied), in place of the buffers
  // it had: for nets that take turns on one set (a person's nets borrowing the set of the task
  // that runs them, capture/people.h). Fails when B is smaller than this net's plan. The caller
  // makes sure no two nets run forward() on one set at once; outputs are unchanged byte for byte
  // (no op reads a value before writing it).
  Status use_buffers(const Buffers& b);

  int input_count() const { return int(inputs_.size()); }
  const std::vector<int>& input_shape(int i) const;
  float* input_data(int i);
  const std::string& input_name(int i) const;

  // Accepts the TFJS signature output name ("ld_3d", "Identity_1") or the source tensor name,
  // with or without ":0"; -1 if absent.
  int output_index(const std::string& name) const;
  int output_count() const { return int(outputs_.size()); }
  const std::vector<int>& output_shape(int i) const;
  const float* output_data(int i) const;
  const std::string& output_name(int i) const;
  size_t output_size(int i) const;  // element count

  // Marks the output with signature name NAME as not needed (start-up; may allocate): forward()
  // then skips every op whose result reaches no needed output (e.g. blazepose's segmentation
  // head when only the landmarks are read). The dropped output's data is left unspecified; the
  // other outputs are unchanged, byte for byte. The arena is planned again for the ops that
  // still run (arena_bytes() falls; input_data()/output_data() pointers taken before are stale).
  // Fails when NAME is no output.
  Status drop_output(const std::string& name);
  // Banded blocks (see "Banded blocks" above) found at load, and a switch back to running every
  // op on whole tensors with the plan for that (start-up; allocates its own arena): for tests
  // and measurements comparing the two; the outputs are the same bytes either way.
  int banded_block_count() const;
  Status run_unbanded();
  // Ops forward() runs (all of them unless outputs were dropped).
  int live_op_count() const;

  // Runs the net on the current input contents. Performs no heap allocation.
  Status forward();
  // forward() that also adds each op's time (ms; TIMER returns a clock in ms) into
  // (*op_ms)[k] (resized to op_count()). Diagnostics only: may allocate.
  Status forward_profiled(double (*timer)(), std::vector<double>* op_ms);

  const std::string& label() const { return label_; }
  size_t arena_bytes() const { return arena_bytes_; }        // planned activation memory
  size_t unplanned_bytes() const { return unplanned_bytes_; }  // sum of all values (no reuse)
  size_t weight_bytes() const { return weight_bytes_; }      // packed weights as kept (f16 and f32)
  size_t scratch_bytes() const { return scratch_floats_ * sizeof(float); }  // widened block of one op
  int op_count() const;
  const GraphDesc& graph() const { return *graph_; }  // a loaded net's
  void set_pool(ThreadPool* pool) { pool_ = pool; }

  struct Op;  // internal
 private:
  static Status build(Container&& c, ThreadPool* pool, Net* out);
  Status run_ops(double (*timer)(), double* op_ms);
  void find_banded_blocks();
  void run_banded(size_t k);
  size_t plan_arena();  // places the values of the live ops; returns the arena size in floats
  Status replan_arena(bool own_buffer);  // plan_arena() into the arena, a new one if OWN_BUFFER or larger
  const float* op_weights(const Op& o, size_t* widened);  // O's f32 weights, f16 ones widened into scratch_

  std::string label_;
  // the parsed graph and the ops as built, read-only once built: replicate() shares them (a
  // person's copy of a net costs its buffers, not its description; run_unbanded copies the ops
  // before it changes them)
  std::shared_ptr<const GraphDesc> graph_;
  std::shared_ptr<std::vector<Op>> ops_;
  std::vector<size_t> value_offset_;  // in floats, into arena_
  std::vector<size_t> value_size_;    // element counts
  std::vector<int> inputs_, outputs_;  // value ids
  std::shared_ptr<float> arena_;  // own, or one shared by nets that never run at once (share_buffers)
  std::shared_ptr<const float> weights_;  // packed float32, read-only once built (replicate shares it)
  std::shared_ptr<const uint16_t> weights16_;  // packed f16 weights (replicate shares them)
  std::shared_ptr<float> scratch_;  // one op's weights widened (own, or shared as arena_)
  size_t scratch_floats_ = 0;
  size_t arena_cap_floats_ = 0, scratch_cap_floats_ = 0;  // sizes of the buffers arena_ and scratch_ point to
  size_t arena_bytes_ = 0, unplanned_bytes_ = 0, weight_bytes_ = 0;
  ThreadPool* pool_ = nullptr;
  std::vector<char> output_dropped_;  // per output; empty = none dropped
  std::vector<char> op_live_;         // per op; empty = all live
};

}  // namespace nn
}  // namespace mtc
