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
// One 64-byte aligned block of N halves; nullptr on failure.
uint16_t* alloc_halves(size_t n) {
  size_t bytes = (n * sizeof(uint16_t) + 63) & ~size_t(63);
  if (bytes == 0) bytes = 64;
  void* p = nullptr;
  if (posix_memalign(&p, 64, bytes) != 0) return nullptr;
  std::memset(p, 0, bytes);
  return static_cast<uint16_t*>(p);
}
// One 64-byte aligned block of N floats (N may be 0); nullptr on failure.
float* alloc_floats(size_t n) {
  size_t bytes = (n * sizeof(float) + 63) & ~size_t(63);
  if (bytes == 0) bytes = 64;
  void* p = nullptr;
  if (posix_memalign(&p, 64, bytes) != 0) return nullptr;
  std::memset(p, 0, bytes);
  return static_cast<float*>(p);
}
size_t round16(size_t n) { return (n + 15) & ~size_t(15); }  // floats -> 64-byte multiples
// A zeroed block of N floats for an arena or scratch (nullptr on failure): 1 MiB and more from
// an anonymous mapping, whose pages take memory only once written (nets that end up sharing one
// arena, Net::share_buffers, never touch their own), smaller ones from alloc_floats.
std::shared_ptr<float> alloc_buffer(size_t n) {
  const size_t bytes = (n * sizeof(float) + 4095) & ~size_t(4095);
  if (bytes >= (size_t(1) << 20)) {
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
};

Net::Net() = default;
Net::~Net() = default;
Net::Net(Net&&) noexcept = default;
Net& Net::operator=(Net&&) noexcept = default;

const std::vector<int>& Net::input_shape(int i) const { return graph_.values[inputs_[i]]; }
float* Net::input_data(int i) { return arena_.get() + value_offset_[inputs_[i]]; }
const std::string& Net::input_name(int i) const { return graph_.inputs[i].name; }
const std::vector<int>& Net::output_shape(int i) const { return graph_.values[outputs_[i]]; }
const float* Net::output_data(int i) const { return arena_.get() + value_offset_[outputs_[i]]; }
const std::string& Net::output_name(int i) const { return graph_.outputs[i].name; }
size_t Net::output_size(int i) const { return value_size_[outputs_[i]]; }
int Net::op_count() const { return int(ops_.size()); }

int Net::output_index(const std::string& name) const {
  std::string n = name;
  if (n.size() > 2 && n.compare(n.size() - 2, 2, ":0") == 0) n.resize(n.size() - 2);
  for (size_t i = 0; i < graph_.outputs.size(); ++i)
    if (graph_.outputs[i].name == n) return int(i);
  for (size_t i = 0; i < graph_.outputs.size(); ++i)
    if (graph_.outputs[i].node == n) return int(i);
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
  MTC_TRY(parse_graph(c.metadata(), n.label_, &n.graph_));
  GraphDesc& g = n.graph_;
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
  n.ops_.resize(g.ops.size());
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

    Op& op = n.ops_[k];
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
  std::vector<float> tmp, packed;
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
    Op& op = n.ops_[k];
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
  const int nops = int(g.ops.size());
  std::vector<int> first(nv, 0), last(nv, 0);
  n.value_size_.resize(nv);
  for (int v = 0; v < nv; ++v) {
    uint64_t cnt;
    if (!element_count(g.values[v], &cnt)) return bad("value " + std::to_string(v) + " is too large");
    n.value_size_[v] = size_t(cnt);
    first[v] = def[v] < 0 ? 0 : def[v];
    last[v] = first[v];
  }
  for (int k = 0; k < nops; ++k)
    for (int v : g.ops[k].in) last[v] = std::max(last[v], k);
  for (const GraphIo& io : g.inputs) {
    first[io.value] = 0;
    last[io.value] = nops;
  }
  for (const GraphIo& io : g.outputs) last[io.value] = nops;
  std::vector<int> order;
  for (int v = 0; v < nv; ++v)
    if (def[v] != -2) order.push_back(v);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return n.value_size_[a] > n.value_size_[b]; });
  n.value_offset_.assign(nv, 0);
  std::vector<int> placed;
  size_t arena_floats = 0;
  uint64_t unplanned = 0;
  for (int v : order) {
    const size_t need = round16(n.value_size_[v]);
    unplanned += need;
    // Conflicting placed buffers sorted by offset; take the first gap that fits.
    std::vector<std::pair<size_t, size_t>> busy;
    for (int u : placed)
      if (first[u] <= last[v] && first[v] <= last[u]) busy.emplace_back(n.value_offset_[u], round16(n.value_size_[u]));
    std::sort(busy.begin(), busy.end());
    size_t off = 0;
    for (const auto& b : busy) {
      if (off + need <= b.first) break;
      off = std::max(off, b.first + b.second);
    }
    n.value_offset_[v] = off;
    arena_floats = std::max(arena_floats, off + need);
    placed.push_back(v);
  }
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

Status Net::replicate(ThreadPool* pool, Net* out) const {
  if (!arena_) return Status::Error("replicate() of a net that was not loaded");
  Net n;
  n.label_ = label_;
  n.graph_ = graph_;
  n.ops_ = ops_;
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
  std::vector<char> needed(graph_.values.size(), 0);
  for (size_t i = 0; i < outputs_.size(); ++i)
    if (!output_dropped_[i]) needed[size_t(outputs_[i])] = 1;
  op_live_.assign(ops_.size(), 0);
  for (size_t k = ops_.size(); k-- > 0;) {
    if (!needed[size_t(ops_[k].out)]) continue;
    op_live_[k] = 1;
    for (int v : ops_[k].in) needed[size_t(v)] = 1;
  }
  return Status::Ok();
}

int Net::live_op_count() const {
  if (op_live_.empty()) return int(ops_.size());
  int n = 0;
  for (char c : op_live_) n += c ? 1 : 0;
  return n;
}

Status Net::forward() { return run_ops(nullptr, nullptr); }

Status Net::forward_profiled(double (*timer)(), std::vector<double>* op_ms) {
  op_ms->resize(ops_.size(), 0.0);
  return run_ops(timer, op_ms->data());
}

Status Net::run_ops(double (*timer)(), double* op_ms) {
  float* A = arena_.get();
  const float* W = weights_.get();
  if (!A) return Status::Error("forward() on a net that was not loaded");
  ThreadPool* pool = pool_;
  const bool pruned = !op_live_.empty();
  for (size_t k = 0; k < ops_.size(); ++k) {
    if (pruned && !op_live_[k]) continue;  // feeds only dropped outputs
    const Op& op = ops_[k];
    const double t0 = timer ? timer() : 0.0;
    const float* x = A + value_offset_[op.in[0]];
    float* y = A + value_offset_[op.out];
    const std::vector<int>& xs = graph_.values[op.in[0]];
    const std::vector<int>& ys = graph_.values[op.out];
    const float* b = op.b != SIZE_MAX ? W + op.b : nullptr;
    const size_t ny = value_size_[op.out];
    const float* pw = nullptr;  // the op's packed f32 weights
    if (op.w != SIZE_MAX) {
      if (op.w_half) {
        widen_f16(weights16_.get() + op.w, scratch_.get(), op.w_count);
        pw = scratch_.get();
      } else {
        pw = W + op.w;
      }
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
          shapes[i] = &graph_.values[op.in[i]];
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
