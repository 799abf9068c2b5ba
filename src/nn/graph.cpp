#include "nn/graph.h"

#include <cerrno>
#include <cstdlib>
#include <cstring>

#include "core/checked.h"

namespace mtc {
namespace nn {

namespace {
struct OpName {
  OpType t;
  const char* n;
};
const OpName kOpNames[] = {
    {OpType::Conv2D, "Conv2D"},       {OpType::DepthwiseConv2D, "DepthwiseConv2D"},
    {OpType::Conv2DTranspose, "Conv2DTranspose"}, {OpType::MatMul, "MatMul"},
    {OpType::Add, "Add"},             {OpType::Mul, "Mul"},
    {OpType::AddN, "AddN"},           {OpType::Relu, "Relu"},
    {OpType::Relu6, "Relu6"},         {OpType::Sigmoid, "Sigmoid"},
    {OpType::Tanh, "Tanh"},           {OpType::Prelu, "Prelu"},
    {OpType::MaxPool, "MaxPool"},     {OpType::Pad, "Pad"},
    {OpType::ResizeBilinear, "ResizeBilinear"}, {OpType::Reshape, "Reshape"},
    {OpType::Mean, "Mean"},           {OpType::Concat, "Concat"},
    {OpType::DepthToSpace, "DepthToSpace"},
};
const char* kActNames[] = {"none", "relu", "relu6", "prelu", "sigmoid", "tanh"};

std::string ints(const std::vector<int>& v) {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) {
    if (i) s += ",";
    s += std::to_string(v[i]);
  }
  return s;
}
std::string ints(const int* v, int n) { return ints(std::vector<int>(v, v + n)); }

bool parse_int(const std::string& s, int* out) {
  if (s.empty() || s.size() > 11) return false;
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(s.c_str(), &end, 10);
  if (errno || *end || v < -2147483647L || v > 2147483647L) return false;
  *out = int(v);
  return true;
}
bool parse_ints(const std::string& s, std::vector<int>* out) {
  out->clear();
  if (s.empty()) return true;
  size_t start = 0;
  for (;;) {
    const size_t comma = s.find(',', start);
    int v;
    if (!parse_int(s.substr(start, comma == std::string::npos ? std::string::npos : comma - start), &v)) return false;
    out->push_back(v);
    if (out->size() > 64) return false;
    if (comma == std::string::npos) return true;
    start = comma + 1;
  }
}
bool parse_fixed(const std::string& s, int* dst, size_t n) {
  std::vector<int> v;
  if (!parse_ints(s, &v) || v.size() != n) return false;
  for (size_t i = 0; i < n; ++i) dst[i] = v[i];
  return true;
}

std::string shape64(const std::vector<int64_t>& v) {
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) {
    if (i) s += ",";
    s += std::to_string(v[i]);
  }
  return s + "]";
}
}  // namespace

const char* op_type_name(OpType t) {
  for (const OpName& o : kOpNames)
    if (o.t == t) return o.n;
  return "?";
}
bool op_type_from_name(const std::string& s, OpType* out) {
  for (const OpName& o : kOpNames)
    if (s == o.n) {
      *out = o.t;
      return true;
    }
  return false;
}
const char* activation_name(Activation a) {
  const int i = int(a);
  return i >= 0 && i < 6 ? kActNames[i] : "?";
}
bool activation_from_name(const std::string& s, Activation* out) {
  for (int i = 0; i < 6; ++i)
    if (s == kActNames[i]) {
      *out = Activation(i);
      return true;
    }
  return false;
}

std::string dims_to_string(const std::vector<int>& d) { return "[" + ints(d) + "]"; }

bool element_count(const std::vector<int>& d, uint64_t* out) {
  uint64_t n = 1;
  for (int x : d) {
    if (x < 0 || !checked_mul(n, uint64_t(x), &n)) return false;
  }
  *out = n;
  return true;
}

std::string format_graph(const GraphDesc& g) {
  std::string t;
  t += "mtcnet_graph=" + std::to_string(kGraphVersion) + "\n";
  t += "source=" + g.source + "\n";
  for (size_t i = 0; i < g.values.size(); ++i)
    t += "value=" + std::to_string(i) + " shape=" + ints(g.values[i]) + "\n";
  for (const GraphIo& io : g.inputs) t += "input=" + std::to_string(io.value) + " name=" + io.name + "\n";
  for (const GraphIo& io : g.outputs)
    t += "output=" + std::to_string(io.value) + " name=" + io.name + " node=" + io.node + "\n";
  for (const OpDesc& op : g.ops) {
    t += std::string("op=") + op_type_name(op.type) + " out=" + std::to_string(op.out) + " in=" + ints(op.in);
    if (!op.w.empty()) t += " w=" + op.w;
    if (!op.b.empty()) t += " b=" + op.b;
    if (!op.alpha.empty()) t += " alpha=" + op.alpha;
    if (!op.c.empty()) t += " c=" + op.c;
    switch (op.type) {
      case OpType::Conv2D:
      case OpType::DepthwiseConv2D:
      case OpType::Conv2DTranspose:
      case OpType::MaxPool:
        t += " k=" + ints(op.k, 2) + " s=" + ints(op.s, 2);
        if (op.type != OpType::MaxPool) t += " d=" + ints(op.d, 2);
        t += " pad=" + ints(op.pad, 4);
        break;
      default: break;
    }
    if (op.act != Activation::None) t += std::string(" act=") + activation_name(op.act);
    if (op.type == OpType::Pad) t += " pads=" + ints(op.pads);
    if (op.type == OpType::Mean) t += " axes=" + ints(op.axes);
    if (op.type == OpType::Concat) t += " axis=" + std::to_string(op.axis);
    if (op.type == OpType::DepthToSpace) t += " block=" + std::to_string(op.block);
    if (op.type == OpType::ResizeBilinear)
      t += std::string(" align_corners=") + (op.align_corners ? "1" : "0") + " half_pixel=" + (op.half_pixel ? "1" : "0");
    t += " node=" + op.node + "\n";
  }
  return t;
}

Status parse_graph(const std::string& text, const std::string& label, GraphDesc* out) {
  *out = GraphDesc();
  size_t pos = 0;
  int line_no = 0;
  bool saw_version = false;
  while (pos < text.size()) {
    size_t eol = text.find('\n', pos);
    if (eol == std::string::npos) eol = text.size();
    const std::string line = text.substr(pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    if (line.empty()) continue;
    auto fail = [&](const std::string& what) {
      return Status::Error(label + ": graph line " + std::to_string(line_no) + ": " + what + " (line: \"" +
                           line.substr(0, 160) + "\")");
    };
    // Split into key=value fields.
    std::vector<std::pair<std::string, std::string>> f;
    size_t a = 0;
    while (a <= line.size()) {
      size_t sp = line.find(' ', a);
      if (sp == std::string::npos) sp = line.size();
      const std::string field = line.substr(a, sp - a);
      const size_t eq = field.find('=');
      if (eq == std::string::npos || eq == 0) return fail("field '" + field + "' is not key=value");
      f.emplace_back(field.substr(0, eq), field.substr(eq + 1));
      a = sp + 1;
    }
    const std::string& kind = f[0].first;
    if (!saw_version) {
      int v = 0;
      if (kind != "mtcnet_graph" || !parse_int(f[0].second, &v))
        return fail("expected the first line to be mtcnet_graph=<version>");
      if (v > kGraphVersion || v < 1)
        return fail("graph version " + std::to_string(v) + " is not supported (this build reads up to " +
                    std::to_string(kGraphVersion) + ")");
      saw_version = true;
      continue;
    }
    auto get = [&](const char* key) -> const std::string* {
      for (size_t i = 1; i < f.size(); ++i)
        if (f[i].first == key) return &f[i].second;
      return nullptr;
    };
    if (kind == "source") {
      out->source = f[0].second;
    } else if (kind == "value") {
      int id;
      if (!parse_int(f[0].second, &id) || id != int(out->values.size()))
        return fail("value ids must be 0,1,2,... in order");
      const std::string* sh = get("shape");
      std::vector<int> dims;
      if (!sh || !parse_ints(*sh, &dims) || dims.size() > size_t(kMaxValueRank))
        return fail("bad or missing shape=");
      for (int d : dims)
        if (d < 1 || d > (1 << 24)) return fail("dimension out of range");
      uint64_t n;
      if (!element_count(dims, &n) || n > (64ull << 20)) return fail("value has too many elements");
      out->values.push_back(dims);
    } else if (kind == "input" || kind == "output") {
      GraphIo io;
      const std::string* nm = get("name");
      if (!parse_int(f[0].second, &io.value) || !nm) return fail("expected " + kind + "=<id> name=<name>");
      io.name = *nm;
      if (const std::string* nd = get("node")) io.node = *nd;
      (kind == "input" ? out->inputs : out->outputs).push_back(io);
    } else if (kind == "op") {
      OpDesc op;
      if (!op_type_from_name(f[0].second, &op.type)) return fail("unknown op type '" + f[0].second + "'");
      for (size_t i = 1; i < f.size(); ++i) {
        const std::string& k = f[i].first;
        const std::string& v = f[i].second;
        bool ok = true;
        if (k == "out") ok = parse_int(v, &op.out);
        else if (k == "in") ok = parse_ints(v, &op.in);
        else if (k == "w") op.w = v;
        else if (k == "b") op.b = v;
        else if (k == "alpha") op.alpha = v;
        else if (k == "c") op.c = v;
        else if (k == "k") ok = parse_fixed(v, op.k, 2);
        else if (k == "s") ok = parse_fixed(v, op.s, 2);
        else if (k == "d") ok = parse_fixed(v, op.d, 2);
        else if (k == "pad") ok = parse_fixed(v, op.pad, 4);
        else if (k == "act") ok = activation_from_name(v, &op.act);
        else if (k == "pads") ok = parse_ints(v, &op.pads);
        else if (k == "axes") ok = parse_ints(v, &op.axes);
        else if (k == "axis") ok = parse_int(v, &op.axis);
        else if (k == "block") ok = parse_int(v, &op.block);
        else if (k == "align_corners") op.align_corners = v == "1";
        else if (k == "half_pixel") op.half_pixel = v == "1";
        else if (k == "node") op.node = v;
        else return fail("unknown attribute '" + k + "'");
        if (!ok) return fail("bad value for attribute '" + k + "'");
      }
      if (op.out < 0 || op.in.empty()) return fail("op needs out= and in=");
      out->ops.push_back(std::move(op));
    } else {
      return fail("unknown record '" + kind + "'");
    }
  }
  if (!saw_version) return Status::Error(label + ": graph text is empty (no mtcnet_graph= line)");
  if (out->inputs.empty() || out->outputs.empty()) return Status::Error(label + ": graph has no inputs or no outputs");
  return Status::Ok();
}

namespace {
Status expect_tensor(const OpDesc& op, const char* role, const std::string& name, const std::vector<int64_t>& got,
                     const std::vector<int64_t>& want) {
  if (name.empty()) return Status::Ok();
  if (got != want)
    return Status::Error("op " + std::string(op_type_name(op.type)) + " (node '" + op.node + "'): " + role +
                         " tensor '" + name + "' has shape " + shape64(got) + ", expected " + shape64(want));
  return Status::Ok();
}
Status op_error(const OpDesc& op, const std::string& what) {
  return Status::Error("op " + std::string(op_type_name(op.type)) + " (node '" + op.node + "'): " + what);
}
// Output extent of a (forward) window op along one axis; false when empty.
bool window_out(int in, int k, int s, int d, int pb, int pa, int* out) {
  if (k < 1 || s < 1 || d < 1 || pb < 0 || pa < 0 || k > 64 || s > 64 || d > 64) return false;
  const long span = long(d) * (k - 1) + 1;
  const long padded = long(in) + pb + pa;
  if (padded < span) return false;
  *out = int((padded - span) / s + 1);
  return true;
}
}  // namespace

Status infer_shape(const OpDesc& op, const std::vector<const std::vector<int>*>& in, const OpTensorShapes& t,
                   std::vector<int>* out) {
  const std::vector<int>& x = *in[0];
  const std::vector<int> declared = *out;
  auto need_rank4 = [&](const std::vector<int>& v) -> Status {
    if (v.size() != 4 || v[0] != 1) return op_error(op, "expects an input of shape [1,H,W,C], got " + dims_to_string(v));
    return Status::Ok();
  };
  auto need_inputs = [&](size_t n) -> Status {
    if (in.size() != n)
      return op_error(op, "has " + std::to_string(in.size()) + " inputs, expected " + std::to_string(n));
    return Status::Ok();
  };
  auto need_act = [&](int channels) -> Status {
    if (op.act == Activation::Prelu) {
      if (op.alpha.empty()) return op_error(op, "act=prelu needs alpha=");
      MTC_TRY(expect_tensor(op, "alpha", op.alpha, t.alpha, {channels}));
    }
    return Status::Ok();
  };
  if (in.size() > 64) return op_error(op, "has more than 64 inputs");
  const bool conv_like = op.type == OpType::Conv2D || op.type == OpType::DepthwiseConv2D ||
                         op.type == OpType::Conv2DTranspose || op.type == OpType::MatMul;
  const bool eltwise = op.type == OpType::Add || op.type == OpType::Mul || op.type == OpType::AddN;
  if (op.act != Activation::None && !conv_like && !eltwise)
    return op_error(op, std::string("act=") + activation_name(op.act) + " is not supported on this op");
  if (eltwise && op.act == Activation::Prelu) {
    if (op.alpha.empty() || x.empty()) return op_error(op, "act=prelu needs alpha=");
    MTC_TRY(expect_tensor(op, "alpha", op.alpha, t.alpha, {x.back()}));
  }
  switch (op.type) {
    case OpType::Conv2D:
    case OpType::DepthwiseConv2D: {
      MTC_TRY(need_inputs(1));
      MTC_TRY(need_rank4(x));
      if (op.w.empty()) return op_error(op, "needs w=");
      if (t.w.size() != 4) return op_error(op, "weight tensor '" + op.w + "' must have rank 4, has shape " + shape64(t.w));
      const int64_t cout = op.type == OpType::Conv2D ? t.w[3] : t.w[3] * x[3];
      MTC_TRY(expect_tensor(op, "weight", op.w, t.w, {op.k[0], op.k[1], x[3], t.w[3]}));
      if (cout < 1 || cout > (1 << 20)) return op_error(op, "bad output channel count");
      MTC_TRY(expect_tensor(op, "bias", op.b, t.b, {cout}));
      MTC_TRY(need_act(int(cout)));
      int oh, ow;
      if (!window_out(x[1], op.k[0], op.s[0], op.d[0], op.pad[0], op.pad[2], &oh) ||
          !window_out(x[2], op.k[1], op.s[1], op.d[1], op.pad[1], op.pad[3], &ow))
        return op_error(op, "kernel/stride/padding do not fit input " + dims_to_string(x));
      *out = {1, oh, ow, int(cout)};
      break;
    }
    case OpType::Conv2DTranspose: {
      MTC_TRY(need_inputs(1));
      MTC_TRY(need_rank4(x));
      if (declared.size() != 4) return op_error(op, "output value must be [1,H,W,C]");
      if (op.w.empty()) return op_error(op, "needs w=");
      MTC_TRY(expect_tensor(op, "weight", op.w, t.w, {op.k[0], op.k[1], declared[3], x[3]}));
      MTC_TRY(expect_tensor(op, "bias", op.b, t.b, {declared[3]}));
      MTC_TRY(need_act(declared[3]));
      int ih, iw;  // the forward conv maps our output back to our input's extent
      if (!window_out(declared[1], op.k[0], op.s[0], op.d[0], op.pad[0], op.pad[2], &ih) ||
          !window_out(declared[2], op.k[1], op.s[1], op.d[1], op.pad[1], op.pad[3], &iw) || ih != x[1] || iw != x[2])
        return op_error(op, "output " + dims_to_string(declared) + " does not match input " + dims_to_string(x) +
                                " under its stride/padding");
      *out = declared;
      break;
    }
    case OpType::MatMul: {
      MTC_TRY(need_inputs(1));
      if (x.size() != 2) return op_error(op, "expects an input of shape [M,K], got " + dims_to_string(x));
      if (t.w.size() != 2) return op_error(op, "weight tensor '" + op.w + "' must have rank 2, has " + shape64(t.w));
      MTC_TRY(expect_tensor(op, "weight", op.w, t.w, {x[1], t.w[1]}));
      MTC_TRY(expect_tensor(op, "bias", op.b, t.b, {t.w[1]}));
      MTC_TRY(need_act(int(t.w[1])));
      *out = {x[0], int(t.w[1])};
      break;
    }
    case OpType::Add:
    case OpType::Mul: {
      if (op.c.empty()) {
        MTC_TRY(need_inputs(2));
        if (*in[1] != x) return op_error(op, "input shapes differ: " + dims_to_string(x) + " and " + dims_to_string(*in[1]));
      } else {
        MTC_TRY(need_inputs(1));
        uint64_t n = 1, total = 0;
        for (int64_t dd : t.c) n *= uint64_t(dd);
        element_count(x, &total);
        if (!(n == 1 || n == total || (!x.empty() && n == uint64_t(x.back()) && !t.c.empty() && t.c.back() == x.back())))
          return op_error(op, "constant tensor '" + op.c + "' of shape " + shape64(t.c) + " does not broadcast to " +
                                  dims_to_string(x));
      }
      *out = x;
      break;
    }
    case OpType::AddN: {
      if (in.size() < 2) return op_error(op, "needs at least 2 inputs");
      for (const auto* v : in)
        if (*v != x) return op_error(op, "input shapes differ: " + dims_to_string(x) + " and " + dims_to_string(*v));
      *out = x;
      break;
    }
    case OpType::Relu:
    case OpType::Relu6:
    case OpType::Sigmoid:
    case OpType::Tanh:
      MTC_TRY(need_inputs(1));
      *out = x;
      break;
    case OpType::Prelu:
      MTC_TRY(need_inputs(1));
      if (x.empty()) return op_error(op, "input has rank 0");
      MTC_TRY(expect_tensor(op, "alpha", op.alpha, t.alpha, {x.back()}));
      if (op.alpha.empty()) return op_error(op, "needs alpha=");
      *out = x;
      break;
    case OpType::MaxPool: {
      MTC_TRY(need_inputs(1));
      MTC_TRY(need_rank4(x));
      int oh, ow;
      if (op.pad[0] >= op.k[0] || op.pad[2] >= op.k[0] || op.pad[1] >= op.k[1] || op.pad[3] >= op.k[1] ||
          !window_out(x[1], op.k[0], op.s[0], 1, op.pad[0], op.pad[2], &oh) ||
          !window_out(x[2], op.k[1], op.s[1], 1, op.pad[1], op.pad[3], &ow))
        return op_error(op, "window/stride/padding do not fit input " + dims_to_string(x));
      *out = {1, oh, ow, x[3]};
      break;
    }
    case OpType::Pad: {
      MTC_TRY(need_inputs(1));
      if (x.empty()) return op_error(op, "cannot pad a rank-0 value");
      if (op.pads.size() != 2 * x.size()) return op_error(op, "pads= must have 2 entries per input dimension");
      out->resize(x.size());
      for (size_t i = 0; i < x.size(); ++i) {
        if (op.pads[2 * i] < 0 || op.pads[2 * i + 1] < 0 || op.pads[2 * i] > 4096 || op.pads[2 * i + 1] > 4096)
          return op_error(op, "padding out of range");
        (*out)[i] = x[i] + op.pads[2 * i] + op.pads[2 * i + 1];
      }
      break;
    }
    case OpType::ResizeBilinear:
      MTC_TRY(need_inputs(1));
      MTC_TRY(need_rank4(x));
      if (declared.size() != 4 || declared[0] != 1 || declared[3] != x[3])
        return op_error(op, "output " + dims_to_string(declared) + " does not keep the channels of " + dims_to_string(x));
      *out = declared;
      break;
    case OpType::Reshape: {
      MTC_TRY(need_inputs(1));
      uint64_t a = 0, b = 0;
      if (!element_count(x, &a) || !element_count(declared, &b) || a != b)
        return op_error(op, "cannot reshape " + dims_to_string(x) + " to " + dims_to_string(declared));
      *out = declared;
      break;
    }
    case OpType::Mean: {
      MTC_TRY(need_inputs(1));
      std::vector<int> keep = x, drop;
      std::vector<bool> red(x.size(), false);
      for (int a : op.axes) {
        if (a < 0 || a >= int(x.size()) || red[a]) return op_error(op, "bad axes=");
        red[a] = true;
        keep[a] = 1;
      }
      for (size_t i = 0; i < x.size(); ++i)
        if (!red[i]) drop.push_back(x[i]);
      if (declared != keep && declared != drop)
        return op_error(op, "output " + dims_to_string(declared) + " is not a reduction of " + dims_to_string(x));
      *out = declared;
      break;
    }
    case OpType::Concat: {
      if (op.axis < 0 || op.axis >= int(x.size())) return op_error(op, "axis out of range");
      std::vector<int> r = x;
      r[op.axis] = 0;
      for (const auto* v : in) {
        if (v->size() != x.size()) return op_error(op, "inputs differ in rank");
        for (size_t i = 0; i < x.size(); ++i)
          if (int(i) != op.axis && (*v)[i] != x[i])
            return op_error(op, "input " + dims_to_string(*v) + " does not match " + dims_to_string(x) +
                                    " outside the concat axis");
        r[op.axis] += (*v)[op.axis];
      }
      *out = r;
      break;
    }
    case OpType::DepthToSpace: {
      MTC_TRY(need_inputs(1));
      MTC_TRY(need_rank4(x));
      const int b = op.block;
      if (b < 1 || b > 64 || x[3] % (b * b) != 0) return op_error(op, "block size does not divide the channels");
      *out = {1, x[1] * b, x[2] * b, x[3] / (b * b)};
      break;
    }
  }
  if (!declared.empty() && *out != declared)
    return op_error(op, "output value has shape " + dims_to_string(declared) + ", expected " + dims_to_string(*out));
  return Status::Ok();
}

}  // namespace nn
}  // namespace mtc
