#include "nn/net.h"

#include "nn/embedded.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>

#include <sys/mman.h>

#include "core/checked.h"
#include "core/fp16.h"
#include "nn/ops.h"
#include "nn/widen.h"

namespace mtc {
namespace nn {

namespace {
void free_floats(float* p) { std::free(p); }
void free_halves(uint16_t* p) { std::free(p); }
// One zeroed 64-byte aligned block of SIZE bytes rounded up to 64 (64 for 0); nullptr on failure.
void* alloc_aligned(size_t size) {
  size_t bytes = (size + 63) & ~size_t(63);
  if (bytes == 0) bytes = 64;
  void* p = nullptr;
  if (posix_memalign(&p, 64, bytes) != 0) return nullptr;
  std::memset(p, 0, bytes);
  return p;
}
// One 64-byte aligned block of N halves; nullptr on failure.
uint16_t* alloc_halves(size_t n) { return static_cast<uint16_t*>(alloc_aligned(n * sizeof(uint16_t))); }
// One 64-byte aligned block of N floats (N may be 0); nullptr on failure.
float* alloc_floats(size_t n) { return static_cast<float*>(alloc_aligned(n * sizeof(float))); }
size_t round16(size_t n) { return (n + 15) & ~size_t(15); }  // floats -> 64-byte multiples
// A zeroed block of N floats for an arena or scratch (nullptr on failure): 64 KiB and more from
// an anonymous mapping, whose pages take memory only once written (nets that end up sharing one
// arena, Net::share_buffers, never touch their own: a person's replicated nets that run on a
// task's set, capture/people.h), smaller ones from alloc_floats (written to zero: resident).
std::shared_ptr<float> alloc_buffer(size_t n) {
  const size_t bytes = (n * sizeof(float) + 4095) & ~size_t(4095);
  if (bytes >= (size_t(64) << 10)) {
    void* p = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (p == MAP_FAILED) return nullptr;
    return std::shared_ptr<float>(static_cast<float*>(p), [bytes](float* q) { munmap(q, bytes); });
  }
  return std::shared_ptr<float>(alloc_floats(n), free_floats);
}
}  // namespace

struct Net::Op {
  OpType type = OpType::Add;
  std::vector<int> in;
  int out = -1;
  Conv2DParams conv;
  DepthwiseParams dw;
  MatMulParams mm;
  PoolParams pool;
  ResizeParams resize;
  // Offsets (in floats) into the weight buffer; SIZE_MAX = absent. W_HALF: the packed weights
  // are f16, at offset w (in halves) of the f16 buffer, widened to the scratch before the op.
  size_t w = SIZE_MAX, b = SIZE_MAX, alpha = SIZE_MAX, c = SIZE_MAX;
  size_t w_count = 0;  // packed weight elements
  bool w_half = false;
  size_t c_count = 0;
  Activation act = Activation::None;
  std::vector<int> pads, axes;
  int axis = 0, block = 0;
  // Head of a banded block (find_banded_blocks): FUSED ops from here (2: depthwise, project;
  // 3: expand, depthwise, project) run as one, BAND_ROWS output rows of the depthwise at a time.
  int fused = 0, band_rows = 0;
};

namespace {
// Rows of the depthwise input that one band of BAND output rows reads (at most).
int band_input_rows(const DepthwiseParams& d, int band) {
  return std::min(d.in_h, (band - 1) * d.stride_h + (d.kernel_h - 1) * d.dilation_h + 1);
}
// A 1x1 convolution, stride 1, no padding: output pixel m reads input pixel m only, so any run
// of whole rows of it is the same convolution on fewer rows.
bool pointwise_conv(const Net::Op& op) {
  const Conv2DParams& p = op.conv;
  return op.type == OpType::Conv2D && p.kernel_h == 1 && p.kernel_w == 1 && p.stride_h == 1 && p.stride_w == 1 &&
         p.pad_top == 0 && p.pad_left == 0 && p.in_h == p.out_h && p.in_w == p.out_w;
}
// Banded blocks are worth it from this many bytes of intermediate values; a band's strips take
// about kBandStripBytes.
constexpr size_t kBandMinBytes = size_t(2) << 20;
constexpr size_t kBandStripBytes = size_t(1) << 20;
}  // namespace

Net::Net() = default;
Net::~Net() = default;
Net::Net(Net&&) noexcept = default;
Net& Net::operator=(Net&&) noexcept = default;

const std::vector<int>& Net::input_shape(int i) const { return graph_->values[inputs_[i]]; }
float* Net::input_data(int i) { return arena_.get() + value_offset_[inputs_[i]]; }
const std::string& Net::input_name(int i) const { return graph_->inputs[i].name; }
const std::vector<int>& Net::output_shape(int i) const { return graph_->values[outputs_[i]]; }
const float* Net::output_data(int i) const { return arena_.get() + value_offset_[outputs_[i]]; }
const std::string& Net::output_name(int i) const { return graph_->outputs[i].name; }
size_t Net::output_size(int i) const { return value_size_[outputs_[i]]; }
int Net::op_count() const { return ops_ ? int(ops_->size()) : 0; }

int Net::output_index(const std::string& name) const {
  if (!graph_) return -1;
  std::string n = name;
  if (n.size() > 2 && n.compare(n.size() - 2, 2, ":0") == 0) n.resize(n.size() - 2);
  for (size_t i = 0; i < graph_->outputs.size(); ++i)
    if (graph_->outputs[i].name == n) return int(i);
  for (size_t i = 0; i < graph_->outputs.size(); ++i)
    if (graph_->outputs[i].node == n) return int(i);
  return -1;
}

Status Net::load_file(const std::string& path, ThreadPool* pool, Net* out) {
  if (is_embedded_path(path)) {  // weights linked into this build: no file access
    const mtc_embedded_net* e = find_embedded_file(path);
    if (!e) return Status::Error(path + ": not linked into this build (embedded: " + embedded_names() + ")");
    return load_memory(e->data, size_t(*e->size), path, pool, out);
  }
  Container c;
  MTC_TRY(Container::open_file(path, &c));
  return build(std::move(c), pool, out);
}

Status Net::load_memory(const void* data, size_t size, const std::string& label, ThreadPool* pool, Net* out) {
  Container c;
  MTC_TRY(Container::open_memory(data, size, label, &c));
  return build(std::move(c), pool, out);
}

Status Net::build(Container&& c, ThreadPool* pool, Net* out) {
  *out = Net();
  Net n;
  n.label_ = c.label();
  n.pool_ = pool;
  const char kNet[4] = {'N', 'E', 'T', '\0'};
  MTC_TRY(c.expect_kind(kNet));
  std::shared_ptr<GraphDesc> parsed = std::make_shared<GraphDesc>();
  MTC_TRY(parse_graph(c.metadata(), n.label_, parsed.get()));
  n.graph_ = parsed;
  GraphDesc& g = *parsed;
  const int nv = int(g.values.size());
  auto bad = [&](const std::string& what) { return Status::Error(n.label_ + ": " + what); };

  // --- value definitions and execution order ---
  std::vector<int> def(nv, -2);  // -1 = graph input, k = op k, -2 = undefined
  for (const GraphIo& io : g.inputs) {
    if (io.value < 0 || io.value >= nv) return bad("input '" + io.name + "' names a value out of range");
    if (def[io.value] != -2) return bad("input '" + io.name + "' defined twice");
    def[io.value] = -1;
  }
  for (size_t k = 0; k < g.ops.size(); ++k) {
    const OpDesc& o = g.ops[k];
    const std::string where = std::string("op ") + op_type_name(o.type) + " (node '" + o.node + "')";
    for (int v : o.in)
      if (v < 0 || v >= nv || def[v] == -2) return bad(where + " reads value " + std::to_string(v) + " before it is written");
    if (o.out < 0 || o.out >= nv) return bad(where + " writes a value out of range");
    if (def[o.out] != -2) return bad(where + " writes value " + std::to_string(o.out) + " that is already written");
    def[o.out] = int(k);
  }
  for (const GraphIo& io : g.outputs)
    if (io.value < 0 || io.value >= nv || def[io.value] == -2) return bad("output '" + io.name + "' is never written");

  // --- per-op validation and weight sizing ---
  auto find_tensor = [&](const OpDesc& o, const std::string& name, const TensorView** t) -> Status {
    *t = nullptr;
    if (name.empty()) return Status::Ok();
    *t = c.find(name);
    if (!*t)
      return bad(std::string("op ") + op_type_name(o.type) + " (node '" + o.node + "'): tensor '" + name + "' is missing");
    if ((*t)->dtype != DType::F32 && (*t)->dtype != DType::F16)
      return bad("tensor '" + name + "' has dtype " + dtype_name((*t)->dtype) + ", expected f32 or f16");
    return Status::Ok();
  };
  struct Tens {
    const TensorView *w, *b, *alpha, *c;
  };
  std::vector<Tens> tens(g.ops.size());
  size_t weight_floats = 0, weight_halves = 0, scratch_floats = 0;
  n.ops_ = std::make_shared<std::vector<Op>>(g.ops.size());
  for (size_t k = 0; k < g.ops.size(); ++k) {
    const OpDesc& o = g.ops[k];
    Tens& t = tens[k];
    MTC_TRY(find_tensor(o, o.w, &t.w));
    MTC_TRY(find_tensor(o, o.b, &t.b));
    MTC_TRY(find_tensor(o, o.alpha, &t.alpha));
    MTC_TRY(find_tensor(o, o.c, &t.c));
    OpTensorShapes ts;
    if (t.w) ts.w = t.w->shape;
    if (t.b) ts.b = t.b->shape;
    if (t.alpha) ts.alpha = t.alpha->shape;
    if (t.c) ts.c = t.c->shape;
    std::vector<const std::vector<int>*> ins;
    for (int v : o.in) ins.push_back(&g.values[v]);
    std::vector<int> shape = g.values[o.out];
    Status s = infer_shape(o, ins, ts, &shape);
    if (!s.ok()) return s.prepend(n.label_);

    Op& op = (*n.ops_)[k];
    op.type = o.type;
    op.in = o.in;
    op.out = o.out;
    op.act = o.act;
    op.pads = o.pads;
    op.axes = o.axes;
    op.axis = o.axis;
    op.block = o.block;
    const std::vector<int>& x = g.values[o.in[0]];
    const std::vector<int>& y = g.values[o.out];
    size_t wf = 0;
    switch (o.type) {
      case OpType::Conv2D:
      case OpType::Conv2DTranspose: {
        Conv2DParams& p = op.conv;
        // For the transpose, p describes the forward conv from our output to our input.
        const std::vector<int>& a = o.type == OpType::Conv2D ? x : y;
        const std::vector<int>& z = o.type == OpType::Conv2D ? y : x;
        p.in_h = a[1], p.in_w = a[2], p.in_c = a[3];
        p.out_h = z[1], p.out_w = z[2], p.out_c = z[3];
        p.kernel_h = o.k[0], p.kernel_w = o.k[1];
        p.stride_h = o.s[0], p.stride_w = o.s[1];
        p.dilation_h = o.d[0], p.dilation_w = o.d[1];
        p.pad_top = o.pad[0], p.pad_left = o.pad[1];
        p.act = o.act;
        wf = o.type == OpType::Conv2D ? conv2d_packed_floats(p) : conv2d_transpose_packed_floats(p);
        break;
      }
      case OpType::DepthwiseConv2D: {
        DepthwiseParams& p = op.dw;
        p.in_h = x[1], p.in_w = x[2], p.in_c = x[3];
        p.multiplier = y[3] / x[3];
        p.out_h = y[1], p.out_w = y[2];
        p.kernel_h = o.k[0], p.kernel_w = o.k[1];
        p.stride_h = o.s[0], p.stride_w = o.s[1];
        p.dilation_h = o.d[0], p.dilation_w = o.d[1];
        p.pad_top = o.pad[0], p.pad_left = o.pad[1];
        p.act = o.act;
        wf = depthwise_packed_floats(p);
        break;
      }
      case OpType::MatMul: {
        MatMulParams& p = op.mm;
        p.rows = x[0], p.inner = x[1], p.cols = y[1];
        p.act = o.act;
        wf = matmul_packed_floats(p);
        break;
      }
      case OpType::MaxPool: {
        PoolParams& p = op.pool;
        p.in_h = x[1], p.in_w = x[2], p.channels = x[3];
        p.out_h = y[1], p.out_w = y[2];
        p.kernel_h = o.k[0], p.kernel_w = o.k[1], p.stride_h = o.s[0], p.stride_w = o.s[1];
        p.pad_top = o.pad[0], p.pad_left = o.pad[1];
        break;
      }
      case OpType::ResizeBilinear: {
        ResizeParams& p = op.resize;
        p.in_h = x[1], p.in_w = x[2], p.channels = x[3];
        p.out_h = y[1], p.out_w = y[2];
        p.align_corners = o.align_corners;
        p.half_pixel_centers = o.half_pixel;
        break;
      }
      default: break;
    }
    if (wf) {
      // An f16 tensor stays f16 packed (packing only reorders and pads with zeros, so the widened
      // block holds exactly the floats an f32 packing would): half the bytes resident.
      op.w_count = wf;
      op.w_half = t.w->dtype == DType::F16;
      if (op.w_half) {
        op.w = weight_halves;
        weight_halves += round16(wf);
        scratch_floats = std::max(scratch_floats, round16(wf));
      } else {
        op.w = weight_floats;
        weight_floats += round16(wf);
      }
    }
    for (const TensorView* tv : {t.b, t.alpha, t.c})
      if (tv) {
        const size_t cnt = size_t(tv->element_count());
        if (tv == t.b) op.b = weight_floats;
        if (tv == t.alpha) op.alpha = weight_floats;
        if (tv == t.c) {
          op.c = weight_floats;
          op.c_count = cnt;
        }
        weight_floats += round16(cnt);
      }
  }

  // --- banded blocks: their ops' f16 weights are widened side by side into the scratch ---
  n.find_banded_blocks();
  for (const Op& op : *n.ops_)
    if (op.fused) {
      size_t sum = 0;
      for (int j = 0; j < op.fused; ++j) {
        const Op& o = (&op)[j];
        if (o.w_half) sum += round16(o.w_count);
      }
      scratch_floats = std::max(scratch_floats, sum);
    }

  // --- weights: convert to float32 and pack (f16 tensors: pack, then store as f16) ---
  float* W = alloc_floats(weight_floats);
  if (!W) return bad("out of memory for " + std::to_string(weight_floats * 4) + " bytes of weights");
  n.weights_ = std::shared_ptr<const float>(W, free_floats);
  uint16_t* W16 = alloc_halves(weight_halves);
  if (!W16) return bad("out of memory for " + std::to_string(weight_halves * 2) + " bytes of f16 weights");
  n.weights16_ = std::shared_ptr<const uint16_t>(W16, free_halves);
  n.scratch_ = alloc_buffer(scratch_floats);
  if (!n.scratch_) return bad("out of memory for " + std::to_string(scratch_floats * 4) + " bytes of weight scratch");
  n.scratch_floats_ = scratch_floats;
  n.scratch_cap_floats_ = scratch_floats;
  n.weight_bytes_ = weight_floats * sizeof(float) + weight_halves * sizeof(uint16_t);
  // one op's weights as read and as packed: sized once for the largest op, so that growing them
  // op after op leaves no trail of freed blocks (resident until trimmed) beside the packed weights
  size_t most_w = 0, most_packed = 0;
  for (size_t k = 0; k < g.ops.size(); ++k)
    if ((*n.ops_)[k].w != SIZE_MAX) {
      most_w = std::max(most_w, size_t(tens[k].w->element_count()));
      if ((*n.ops_)[k].w_half) most_packed = std::max(most_packed, (*n.ops_)[k].w_count);
    }
  std::vector<float> tmp, packed;
  tmp.reserve(most_w);
  packed.reserve(most_packed);
  auto to_float = [&](const TensorView* tv, float* dst) {
    const size_t cnt = size_t(tv->element_count());
    if (tv->dtype == DType::F32) {
      std::memcpy(dst, tv->data, cnt * 4);
    } else {
      for (size_t i = 0; i < cnt; ++i) {
        uint16_t h;
        std::memcpy(&h, tv->data + 2 * i, 2);
        dst[i] = half_to_float(h);
      }
    }
  };
  for (size_t k = 0; k < g.ops.size(); ++k) {
    Op& op = (*n.ops_)[k];
    const Tens& t = tens[k];
    if (op.b != SIZE_MAX) to_float(t.b, W + op.b);
    if (op.alpha != SIZE_MAX) to_float(t.alpha, W + op.alpha);
    if (op.c != SIZE_MAX) to_float(t.c, W + op.c);
    const float* alpha = op.alpha != SIZE_MAX ? W + op.alpha : nullptr;
    op.conv.prelu_alpha = alpha;
    op.dw.prelu_alpha = alpha;
    op.mm.prelu_alpha = alpha;
    if (op.w == SIZE_MAX) continue;
    tmp.resize(size_t(t.w->element_count()));
    to_float(t.w, tmp.data());
    float* dst = W + op.w;
    if (op.w_half) {
      packed.assign(op.w_count, 0.f);
      dst = packed.data();
    }
    switch (op.type) {
      case OpType::Conv2D: conv2d_pack_weights(op.conv, tmp.data(), dst); break;
      case OpType::Conv2DTranspose: conv2d_transpose_pack_weights(op.conv, tmp.data(), dst); break;
      case OpType::DepthwiseConv2D: depthwise_pack_weights(op.dw, tmp.data(), dst); break;
      case OpType::MatMul: matmul_pack_weights(op.mm, tmp.data(), dst); break;
      default: break;
    }
    if (op.w_half) {
      // every packed value is an f16 value of the file or a zero of the padding: back to f16
      // exactly (NaN payloads too), or refused
      for (size_t i = 0; i < op.w_count; ++i)
        if (!float_to_half_exact(packed[i], &W16[op.w + i])) return bad("f16 weight repacking is not exact");
    }
  }

  // --- memory plan ---
  n.value_size_.resize(nv);
  for (int v = 0; v < nv; ++v) {
    uint64_t cnt;
    if (!element_count(g.values[v], &cnt)) return bad("value " + std::to_string(v) + " is too large");
    n.value_size_[v] = size_t(cnt);
  }
  uint64_t unplanned = 0;
  for (int v = 0; v < nv; ++v)
    if (def[v] != -2) unplanned += round16(n.value_size_[v]);
  const size_t arena_floats = n.plan_arena();
  if (arena_floats > kMaxArenaBytes / sizeof(float))  // refused before allocating it
    return bad("the planned activation arena is " + std::to_string(arena_floats * sizeof(float)) +
               " bytes, over the limit of " + std::to_string(kMaxArenaBytes >> 20) + " MiB");
  n.arena_ = alloc_buffer(arena_floats);
  if (!n.arena_) return bad("out of memory for an arena of " + std::to_string(arena_floats * 4) + " bytes");
  n.arena_bytes_ = arena_floats * sizeof(float);
  n.arena_cap_floats_ = arena_floats;
  n.unplanned_bytes_ = size_t(unplanned) * sizeof(float);
  for (const GraphIo& io : g.inputs) n.inputs_.push_back(io.value);
  for (const GraphIo& io : g.outputs) n.outputs_.push_back(io.value);
  *out = std::move(n);
  return Status::Ok();
}

// Places every value in the arena (nn/net.h, load step 4) for the ops forward() runs: a value
// lives from the op that writes it to the last live op that reads it, inputs and outputs for the
// whole pass. Values no live op writes or reads (the heads of dropped outputs) are never
// touched: they sit at offset 0, inside the arena (a dropped output's data stays readable).
// Returns the arena size in floats.
size_t Net::plan_arena() {
  const GraphDesc& g = *graph_;
  const int nv = int(g.values.size()), nops = int(g.ops.size());
  const bool pruned = !op_live_.empty();
  auto live = [&](int k) { return !pruned || op_live_[size_t(k)]; };
  std::vector<int> first(nv, nops + 1), last(nv, -1);
  std::vector<char> defined(nv, 0);
  for (const GraphIo& io : g.inputs) defined[io.value] = 1;
  for (int k = 0; k < nops; ++k) {
    defined[g.ops[k].out] = 1;
    if (!live(k)) continue;
    first[g.ops[k].out] = k;
    last[g.ops[k].out] = std::max(last[g.ops[k].out], k);
    for (int v : g.ops[k].in) last[v] = std::max(last[v], k);
  }
  for (const GraphIo& io : g.inputs) {
    first[io.value] = 0;
    last[io.value] = nops;
  }
  for (size_t i = 0; i < g.outputs.size(); ++i)
    if (output_dropped_.empty() || !output_dropped_[i]) last[g.outputs[i].value] = nops;
  std::vector<int> order;
  // A banded block (find_banded_blocks) holds only strips of its intermediate values, for the
  // block's whole run; it reads its input and writes its output from its first op to its last.
  std::vector<size_t> need(value_size_.begin(), value_size_.end());
  for (int k = 0; k < nops; ++k) {
    const Op& h = (*ops_)[size_t(k)];
    if (!h.fused || !live(k)) continue;
    const int end = k + h.fused - 1;
    const Op& dw = (*ops_)[size_t(end - 1)];
    const Op& pj = (*ops_)[size_t(end)];
    const DepthwiseParams& d = dw.dw;
    if (h.fused == 3) {  // the expanded value: a strip of the rows one band reads
      need[size_t(h.out)] = size_t(band_input_rows(d, h.band_rows)) * d.in_w * d.in_c;
      first[h.out] = k;
      last[h.out] = end;
    }
    need[size_t(dw.out)] = size_t(h.band_rows) * d.out_w * d.in_c;
    first[dw.out] = k;
    last[dw.out] = end;
    last[h.in[0]] = std::max(last[h.in[0]], end);
    first[pj.out] = std::min(first[pj.out], k);
  }
  for (int v = 0; v < nv; ++v)
    if (defined[v] && last[v] >= 0) order.push_back(v);
  // Greedy placement in three orders (largest first; largest lifetime x size first; earliest
  // first, then largest), the smallest arena kept: strips and whole values interleave, and no
  // one order is best for every net.
  std::vector<size_t> best_offset;
  size_t arena_floats = SIZE_MAX;
  std::vector<size_t> offset(size_t(nv), 0);
  for (int pass = 0; pass < 3; ++pass) {
    std::vector<int> ord = order;
    if (pass == 0)
      std::stable_sort(ord.begin(), ord.end(), [&](int a, int b) { return need[a] > need[b]; });
    else if (pass == 1)
      std::stable_sort(ord.begin(), ord.end(), [&](int a, int b) {
        return double(need[a]) * (last[a] - first[a] + 1) > double(need[b]) * (last[b] - first[b] + 1);
      });
    else
      std::stable_sort(ord.begin(), ord.end(), [&](int a, int b) {
        return first[a] != first[b] ? first[a] < first[b] : need[a] > need[b];
      });
    std::vector<int> placed;
    size_t total = 0;
    for (int v : ord) {
      const size_t nf = round16(need[v]);
      // Conflicting placed buffers sorted by offset; take the first gap that fits.
      std::vector<std::pair<size_t, size_t>> busy;
      for (int u : placed)
        if (first[u] <= last[v] && first[v] <= last[u]) busy.emplace_back(offset[size_t(u)], round16(need[u]));
      std::sort(busy.begin(), busy.end());
      size_t off = 0;
      for (const auto& b : busy) {
        if (off + nf <= b.first) break;
        off = std::max(off, b.first + b.second);
      }
      offset[size_t(v)] = off;
      total = std::max(total, off + nf);
      placed.push_back(v);
    }
    if (total < arena_floats) {
      arena_floats = total;
      best_offset = offset;
    }
  }
  if (arena_floats == SIZE_MAX) arena_floats = 0;
  value_offset_.assign(nv, 0);
  for (int v : order) value_offset_[size_t(v)] = best_offset[size_t(v)];
  for (int v = 0; v < nv; ++v)  // dead (never touched): at offset 0, inside the arena
    if (defined[v] && last[v] < 0) arena_floats = std::max(arena_floats, round16(value_size_[v]));
  return arena_floats;
}

// Inverted-residual blocks run in row bands (nn/net.h "Banded blocks"): a DepthwiseConv2D
// (multiplier 1) whose input is written by a Conv2D read by it alone (the expand: a 1x1 conv, or
// a net's first strided conv) or is any value (no expand), and whose output only a pointwise
// Conv2D (the project) reads, the
// ops consecutive and the intermediates no graph output. Marks the head op of each.
void Net::find_banded_blocks() {
  const GraphDesc& g = *graph_;
  const int nops = int(ops_->size()), nv = int(g.values.size());
  std::vector<int> readers(size_t(nv), 0);
  for (const OpDesc& o : g.ops)
    for (int v : o.in) ++readers[size_t(v)];
  for (const GraphIo& io : g.outputs) readers[size_t(io.value)] += 2;  // never an intermediate
  for (int k = 0; k + 1 < nops; ++k) {
    const Op& dw = (*ops_)[size_t(k)];
    const Op& pj = (*ops_)[size_t(k + 1)];
    if (dw.type != OpType::DepthwiseConv2D || dw.dw.multiplier != 1 || !pointwise_conv(pj) || pj.in[0] != dw.out ||
        readers[size_t(dw.out)] != 1)
      continue;
    const bool expand = k > 0 && (*ops_)[size_t(k - 1)].type == OpType::Conv2D && (*ops_)[size_t(k - 1)].out == dw.in[0] &&
                        readers[size_t(dw.in[0])] == 1 && !(*ops_)[size_t(k - 1)].fused;
    const DepthwiseParams& d = dw.dw;
    const size_t in_row = size_t(d.in_w) * d.in_c * sizeof(float), out_row = size_t(d.out_w) * d.in_c * sizeof(float);
    const size_t whole = (expand ? in_row * size_t(d.in_h) : 0) + out_row * size_t(d.out_h);
    if (whole < kBandMinBytes) continue;
    int band = 1;  // the most output rows whose strips fit kBandStripBytes (at least one)
    while (band < d.out_h &&
           (expand ? in_row * size_t(band_input_rows(d, band + 1)) : 0) + out_row * size_t(band + 1) <= kBandStripBytes)
      ++band;
    Op& head = (*ops_)[size_t(expand ? k - 1 : k)];
    head.fused = expand ? 3 : 2;
    head.band_rows = band;
    ++k;  // the project is no head
  }
}

// Op O's packed f32 weights: in weights_, or its f16 weights widened into scratch_ at float
// *WIDENED, which then moves past them (rounded up to 16 floats: the next one starts 64-byte aligned).
const float* Net::op_weights(const Op& o, size_t* widened) {
  if (!o.w_half) return weights_.get() + o.w;
  float* dst = scratch_.get() + *widened;
  widen_f16(weights16_.get() + o.w, dst, o.w_count);
  *widened += round16(o.w_count);
  return dst;
}

// One banded block from head op K (find_banded_blocks): for each band of output rows of the
// depthwise, the expand computes the input rows the band reads that the strip does not hold yet
// from the input rows those read, its top padding moved to the first of them (rows already
// computed for the previous band move to the strip's top: none is computed twice),
// the depthwise the band's rows from the strip (its top padding moved to the strip's first row),
// the project the band's rows of the block's output. Every output value is computed by the same
// kernel with the same operands in the same order as unbanded (kernels_impl.h: per value one
// fixed sequence, whatever the tile or task), so the outputs are the same bytes.
void Net::run_banded(size_t k) {
  float* A = arena_.get();
  const float* W = weights_.get();
  const Op& head = (*ops_)[k];
  const Op* ex = head.fused == 3 ? &head : nullptr;
  const Op& dw = (*ops_)[k + size_t(head.fused) - 2];
  const Op& pj = (*ops_)[k + size_t(head.fused) - 1];
  size_t widened = 0;  // the block's f16 weights side by side in the scratch
  auto bias = [&](const Op& o) -> const float* { return o.b != SIZE_MAX ? W + o.b : nullptr; };
  const float* w_ex = ex ? op_weights(*ex, &widened) : nullptr;
  const float* w_dw = op_weights(dw, &widened);
  const float* w_pj = op_weights(pj, &widened);
  const DepthwiseParams& d = dw.dw;
  const size_t row = size_t(d.in_w) * d.in_c;  // floats of one depthwise input row
  const float* x = A + value_offset_[head.in[0]];
  float* strip = ex ? A + value_offset_[ex->out] : nullptr;  // expanded rows [have0, have1)
  float* mid = A + value_offset_[dw.out];                    // the band's depthwise output
  float* y = A + value_offset_[pj.out];
  int have0 = 0, have1 = 0;
  for (int r0 = 0; r0 < d.out_h; r0 += head.band_rows) {
    const int r1 = std::min(d.out_h, r0 + head.band_rows);
    const int e0 = std::max(0, r0 * d.stride_h - d.pad_top);
    const int e1 = std::min(d.in_h, (r1 - 1) * d.stride_h - d.pad_top + (d.kernel_h - 1) * d.dilation_h + 1);
    const float* band_in = x + size_t(e0) * row;
    if (ex) {
      const int keep = std::max(0, have1 - e0);
      if (keep > 0 && e0 != have0) std::memmove(strip, strip + size_t(e0 - have0) * row, size_t(keep) * row * sizeof(float));
      const int c0 = std::max(e0, have1);
      if (e1 > c0) {  // expanded rows [c0, e1) from the input rows [x0, x1) they read
        Conv2DParams p = ex->conv;
        const int x0 = std::max(0, c0 * p.stride_h - p.pad_top);
        const int x1 = std::min(p.in_h, (e1 - 1) * p.stride_h - p.pad_top + (p.kernel_h - 1) * p.dilation_h + 1);
        p.pad_top += x0 - c0 * p.stride_h;
        p.in_h = x1 - x0;
        p.out_h = e1 - c0;
        conv2d(p, x + size_t(x0) * p.in_w * p.in_c, w_ex, bias(*ex), strip + size_t(c0 - e0) * row, pool_);
      }
      have0 = e0;
      have1 = e1;
      band_in = strip;
    }
    DepthwiseParams q = d;
    q.in_h = e1 - e0;
    q.out_h = r1 - r0;
    q.pad_top = d.pad_top + e0 - r0 * d.stride_h;
    depthwise_conv2d(q, band_in, w_dw, bias(dw), mid, pool_);
    Conv2DParams p = pj.conv;
    p.in_h = p.out_h = r1 - r0;
    conv2d(p, mid, w_pj, bias(pj), y + size_t(r0) * p.out_w * p.out_c, pool_);
  }
}

Status Net::run_unbanded() {
  if (!arena_) return Status::Error("run_unbanded() on a net that was not loaded");
  if (ops_.use_count() > 1) ops_ = std::make_shared<std::vector<Op>>(*ops_);  // replicas keep theirs
  for (Op& op : *ops_) op.fused = op.band_rows = 0;
  return replan_arena(true);
}

// plan_arena() again (after the ops or their liveness changed), into a new buffer when OWN_BUFFER
// or when the plan outgrows the current one (greedy placement is not monotone: a smaller set of
// live values can need a larger arena).
Status Net::replan_arena(bool own_buffer) {
  const size_t arena_floats = plan_arena();
  if (own_buffer || arena_floats > arena_cap_floats_) {
    std::shared_ptr<float> a = alloc_buffer(arena_floats);
    if (!a) return Status::Errorf("%s: out of memory for an arena of %zu bytes", label_.c_str(), arena_floats * 4);
    arena_ = a;
    arena_cap_floats_ = arena_floats;
  }
  arena_bytes_ = arena_floats * sizeof(float);
  return Status::Ok();
}

int Net::banded_block_count() const {
  int n = 0;
  if (ops_)
    for (const Op& op : *ops_) n += op.fused ? 1 : 0;
  return n;
}

Status Net::replicate(ThreadPool* pool, Net* out) const {
  if (!arena_) return Status::Error("replicate() of a net that was not loaded");
  Net n;
  n.label_ = label_;
  n.graph_ = graph_;
  n.ops_ = ops_;  // shared: no instance changes them once built (run_unbanded copies first)
  n.value_offset_ = value_offset_;
  n.value_size_ = value_size_;
  n.inputs_ = inputs_;
  n.outputs_ = outputs_;
  n.arena_ = alloc_buffer(arena_bytes_ / sizeof(float));
  if (!n.arena_) return Status::Error(label_ + ": out of memory for an arena of " + std::to_string(arena_bytes_) + " bytes");
  n.weights_ = weights_;
  n.weights16_ = weights16_;
  n.scratch_ = alloc_buffer(scratch_floats_);
  if (!n.scratch_)
    return Status::Error(label_ + ": out of memory for " + std::to_string(scratch_floats_ * 4) + " bytes of weight scratch");
  n.scratch_floats_ = scratch_floats_;
  n.scratch_cap_floats_ = scratch_floats_;
  n.arena_bytes_ = arena_bytes_;
  n.arena_cap_floats_ = arena_bytes_ / sizeof(float);
  n.unplanned_bytes_ = unplanned_bytes_;
  n.weight_bytes_ = weight_bytes_;
  n.pool_ = pool;
  n.output_dropped_ = output_dropped_;
  n.op_live_ = op_live_;
  *out = std::move(n);
  return Status::Ok();
}

Status Net::share_buffers(Net* const* nets, int count) {
  size_t arena = 0, scratch = 0;
  for (int i = 0; i < count; ++i) {
    if (!nets[i]->arena_) return Status::Error("share_buffers() of a net that was not loaded");
    arena = std::max(arena, nets[i]->arena_bytes_ / sizeof(float));
    scratch = std::max(scratch, nets[i]->scratch_floats_);
  }
  std::shared_ptr<float> a = alloc_buffer(arena), w = alloc_buffer(scratch);
  if (!a || !w)
    return Status::Errorf("out of memory for a shared arena of %zu bytes and scratch of %zu bytes", arena * 4, scratch * 4);
  for (int i = 0; i < count; ++i) {
    nets[i]->arena_ = a;
    nets[i]->scratch_ = w;
    nets[i]->arena_cap_floats_ = arena;
    nets[i]->scratch_cap_floats_ = scratch;
  }
  return Status::Ok();
}

Net::Buffers Net::buffers() const {
  Buffers b;
  b.arena = arena_;
  b.scratch = scratch_;
  b.arena_floats = arena_cap_floats_;
  b.scratch_floats = scratch_cap_floats_;
  return b;
}

Status Net::use_buffers(const Buffers& b) {
  if (!arena_) return Status::Error("use_buffers() on a net that was not loaded");
  if (!b.arena || b.arena_floats < arena_bytes_ / sizeof(float) || (scratch_floats_ && !b.scratch) ||
      b.scratch_floats < scratch_floats_)
    return Status::Errorf("%s: use_buffers: a set of %zu + %zu floats, the net needs %zu + %zu", label_.c_str(),
                          b.arena_floats, b.scratch_floats, arena_bytes_ / sizeof(float), scratch_floats_);
  arena_ = b.arena;
  scratch_ = b.scratch;
  arena_cap_floats_ = b.arena_floats;
  scratch_cap_floats_ = b.scratch_floats;
  return Status::Ok();
}

Status Net::drop_output(const std::string& name) {
  const int idx = output_index(name);
  if (idx < 0) return Status::Errorf("%s: drop_output: no output '%s'", label_.c_str(), name.c_str());
  output_dropped_.resize(outputs_.size(), 0);
  output_dropped_[size_t(idx)] = 1;
  // liveness, last op first: an op is live when a needed output or a live op reads its result
  std::vector<char> needed(graph_->values.size(), 0);
  for (size_t i = 0; i < outputs_.size(); ++i)
    if (!output_dropped_[i]) needed[size_t(outputs_[i])] = 1;
  op_live_.assign(ops_->size(), 0);
  for (size_t k = ops_->size(); k-- > 0;) {
    if (!needed[size_t((*ops_)[k].out)]) continue;
    op_live_[k] = 1;
    for (int v : (*ops_)[k].in) needed[size_t(v)] = 1;
  }
  // the plan for the ops that still run: the dropped heads' values take no arena room
  return replan_arena(false);
}

int Net::live_op_count() const {
  if (op_live_.empty()) return op_count();
  int n = 0;
  for (char c : op_live_) n += c ? 1 : 0;
  return n;
}

Status Net::forward() { return run_ops(nullptr, nullptr); }

Status Net::forward_profiled(double (*timer)(), std::vector<double>* op_ms) {
  op_ms->resize(size_t(op_count()), 0.0);
  return run_ops(timer, op_ms->data());
}

Status Net::run_ops(double (*timer)(), double* op_ms) {
  float* A = arena_.get();
  const float* W = weights_.get();
  if (!A) return Status::Error("forward() on a net that was not loaded");
  ThreadPool* pool = pool_;
  const bool pruned = !op_live_.empty();
  for (size_t k = 0; k < ops_->size(); ++k) {
    if (pruned && !op_live_[k]) continue;  // feeds only dropped outputs
    const Op& op = (*ops_)[k];
    const double t0 = timer ? timer() : 0.0;
    if (op.fused) {  // the block's ops run as one; its time is counted on the head op
      run_banded(k);
      if (timer) op_ms[k] += timer() - t0;
      k += size_t(op.fused) - 1;
      continue;
    }
    const float* x = A + value_offset_[op.in[0]];
    float* y = A + value_offset_[op.out];
    const std::vector<int>& xs = graph_->values[op.in[0]];
    const std::vector<int>& ys = graph_->values[op.out];
    const float* b = op.b != SIZE_MAX ? W + op.b : nullptr;
    const size_t ny = value_size_[op.out];
    const float* pw = nullptr;  // the op's packed f32 weights (f16 ones widened at the scratch's start)
    if (op.w != SIZE_MAX) {
      size_t widened = 0;
      pw = op_weights(op, &widened);
    }
    switch (op.type) {
      case OpType::Conv2D: conv2d(op.conv, x, pw, b, y, pool); break;
      case OpType::Conv2DTranspose: conv2d_transpose(op.conv, x, pw, b, y, pool); break;
      case OpType::DepthwiseConv2D: depthwise_conv2d(op.dw, x, pw, b, y, pool); break;
      case OpType::MatMul: matmul(op.mm, x, pw, b, y, pool); break;
      case OpType::MaxPool: max_pool(op.pool, x, y, pool); break;
      case OpType::ResizeBilinear: resize_bilinear(op.resize, x, y, pool); break;
      case OpType::Add:
      case OpType::Mul: {
        const bool mul = op.type == OpType::Mul;
        const float* alpha = op.alpha != SIZE_MAX ? W + op.alpha : nullptr;
        const int ch = xs.empty() ? 1 : xs.back();
        if (op.c != SIZE_MAX) {
          ops::binary_const(mul, op.act, alpha, ch, x, W + op.c, op.c_count, y, ny, pool);
        } else {
          ops::binary(mul, op.act, alpha, ch, x, A + value_offset_[op.in[1]], y, ny, pool);
        }
        break;
      }
      case OpType::AddN: {
        const float* srcs[64];
        const int k = std::min<int>(int(op.in.size()), 64);
        for (int i = 0; i < k; ++i) srcs[i] = A + value_offset_[op.in[i]];
        ops::add_n(op.act, op.alpha != SIZE_MAX ? W + op.alpha : nullptr, xs.empty() ? 1 : xs.back(), srcs, k, y, ny, pool);
        break;
      }
      case OpType::Relu:
      case OpType::Relu6:
      case OpType::Sigmoid:
      case OpType::Tanh:
      case OpType::Prelu: {
        const Activation a = op.type == OpType::Relu      ? Activation::Relu
                             : op.type == OpType::Relu6   ? Activation::Relu6
                             : op.type == OpType::Sigmoid ? Activation::Sigmoid
                             : op.type == OpType::Tanh    ? Activation::Tanh
                                                          : Activation::Prelu;
        ops::activation(a, op.alpha != SIZE_MAX ? W + op.alpha : nullptr, xs.back(), x, y, ny, pool);
        break;
      }
      case OpType::Pad: ops::pad(xs, op.pads.data(), x, ys, y, pool); break;
      case OpType::Reshape: std::memcpy(y, x, ny * sizeof(float)); break;
      case OpType::Mean: ops::mean(xs, op.axes, x, y, pool); break;
      case OpType::Concat: {
        const float* srcs[64];
        const std::vector<int>* shapes[64];
        const int k = std::min<int>(int(op.in.size()), 64);
        for (int i = 0; i < k; ++i) {
          srcs[i] = A + value_offset_[op.in[i]];
          shapes[i] = &graph_->values[op.in[i]];
        }
        ops::concat(srcs, shapes, k, op.axis, y, pool);
        break;
      }
      case OpType::DepthToSpace: ops::depth_to_space(xs, op.block, x, y, pool); break;
    }
    if (timer) op_ms[k] += timer() - t0;
  }
  return Status::Ok();
}

}  // namespace nn
}  // namespace mtc
