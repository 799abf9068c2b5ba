// nn/tfjs_ops.cpp — the TFJS op conversions and their table (see nn/tfjs_ops.h).
#include "nn/tfjs_ops.h"

#include <algorithm>
#include <string>
#include <vector>

namespace mtc {
namespace nn {
namespace tfjs {

namespace {

// ---- attribute readers --------------------------------------------------------------------------
std::string base64_decode(const std::string& in) {
  static const std::string tbl = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  uint32_t acc = 0;
  int bits = 0;
  for (char ch : in) {
    if (ch == '=') break;
    const size_t v = tbl.find(ch);
    if (v == std::string::npos) return std::string();
    acc = (acc << 6) | uint32_t(v);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out.push_back(char((acc >> bits) & 0xFF));
    }
  }
  return out;
}


const Json* attr(const Json& node, const char* key) {
  const Json* a = node.find("attr");
  return a ? a->find(key) : nullptr;
}
bool attr_ints(const Json& node, const char* key, std::vector<int64_t>* out) {
  out->clear();
  const Json* a = attr(node, key);
  if (!a) return false;
  const Json* l = a->find("list");
  if (!l) return false;
  const Json* i = l->find("i");
  if (!i) return true;  // empty list
  for (const Json& v : i->items()) {
    int64_t x;
    if (!v.as_int64(&x)) return false;
    out->push_back(x);
  }
  return true;
}
std::string attr_str(const Json& node, const char* key) {
  const Json* a = attr(node, key);
  const Json* s = a ? a->find("s") : nullptr;
  return s && s->is_string() ? base64_decode(s->as_string()) : std::string();
}
std::vector<std::string> attr_strs(const Json& node, const char* key) {
  std::vector<std::string> r;
  const Json* a = attr(node, key);
  const Json* l = a ? a->find("list") : nullptr;
  const Json* s = l ? l->find("s") : nullptr;
  if (s)
    for (const Json& v : s->items()) r.push_back(base64_decode(v.as_string()));
  return r;
}
bool attr_bool(const Json& node, const char* key, bool def) {
  const Json* a = attr(node, key);
  const Json* b = a ? a->find("b") : nullptr;
  return b && b->is_bool() ? b->as_bool() : def;
}
int64_t attr_int(const Json& node, const char* key, int64_t def) {
  const Json* a = attr(node, key);
  const Json* i = a ? a->find("i") : nullptr;
  int64_t v;
  return i && i->as_int64(&v) ? v : def;
}

// TF SAME padding along one axis: output ceil(in/s), pad split with the extra cell at the end.
void same_pad(int in, int k, int s, int d, int* before, int* after) {
  const int eff = d * (k - 1) + 1;
  const int out = (in + s - 1) / s;
  const int total = std::max((out - 1) * s + eff - in, 0);
  *before = total / 2;
  *after = total - *before;
}

}  // namespace

// ---- the node being converted -------------------------------------------------------------------
Status OpContext::err(const std::string& what) const {
  const Json* n = node.find("name");
  const Json* o = node.find("op");
  return Status::Error(st->path + ": node '" + (n ? n->as_string() : "?") + "' (op " + (o ? o->as_string() : "?") +
                       "): " + what);
}

Status OpContext::need(size_t n) const {
  if (in.size() != n) return err("has " + std::to_string(in.size()) + " inputs, expected " + std::to_string(n));
  return Status::Ok();
}

Status OpContext::need_act(size_t i) const {
  if (i >= in.size() || in[i]->is_const) return err("input " + std::to_string(i) + " must be computed, not a constant");
  return Status::Ok();
}

Status OpContext::need_const(size_t i, bool is_int) const {
  if (i >= in.size() || !in[i]->is_const || in[i]->c.is_int != is_int)
    return err("input " + std::to_string(i) + " must be " + (is_int ? "an int" : "a float") + " constant");
  return Status::Ok();
}

std::string OpContext::weight(size_t i) {
  Sym* s = in[i];
  std::string nm = s->const_name.empty() ? name + "/const" + std::to_string(i) : s->const_name;
  if (!st->tensors.count(nm)) st->add_tensor(nm, s->c);
  return nm;
}

std::string OpContext::weight_vec(size_t i) {
  Sym* s = in[i];
  std::string nm = s->const_name.empty() ? name + "/const" + std::to_string(i) : s->const_name;
  if (!st->tensors.count(nm)) {
    ConstT c = s->c;
    c.shape = {int64_t(c.f.size())};
    st->add_tensor(nm, c);
  }
  return nm;
}

Status OpContext::strides_dil(OpDesc* o) const {
  std::vector<int64_t> s, dl;
  if (!attr_ints(node, "strides", &s) || s.size() != 4 || s[0] != 1 || s[3] != 1)
    return err("strides must be [1,sh,sw,1]");
  if (attr_ints(node, "dilations", &dl) && !dl.empty()) {
    if (dl.size() != 4 || dl[0] != 1 || dl[3] != 1) return err("dilations must be [1,dh,dw,1]");
    o->d[0] = int(dl[1]);
    o->d[1] = int(dl[2]);
  }
  o->s[0] = int(s[1]);
  o->s[1] = int(s[2]);
  const std::string df = attr_str(node, "data_format");
  if (!df.empty() && df != "NHWC") return err("data_format '" + df + "' is not supported (NHWC only)");
  return Status::Ok();
}

Status OpContext::padding(OpDesc* o, const std::vector<int>& x) const {
  const std::string p = attr_str(node, "padding");
  if (p == "VALID") return Status::Ok();
  if (p == "SAME") {
    same_pad(x[1], o->k[0], o->s[0], o->d[0], &o->pad[0], &o->pad[2]);
    same_pad(x[2], o->k[1], o->s[1], o->d[1], &o->pad[1], &o->pad[3]);
    return Status::Ok();
  }
  if (p == "EXPLICIT") {
    std::vector<int64_t> e;
    if (!attr_ints(node, "explicit_paddings", &e) || e.size() != 8) return err("bad explicit_paddings");
    o->pad[0] = int(e[2]);
    o->pad[2] = int(e[3]);
    o->pad[1] = int(e[4]);
    o->pad[3] = int(e[5]);
    return Status::Ok();
  }
  return err("padding '" + p + "' is not supported");
}

Status OpContext::fused(OpDesc* o, size_t first_arg) {
  const std::vector<std::string> f = attr_strs(node, "fused_ops");
  size_t arg = first_arg;
  for (size_t i = 0; i < f.size(); ++i) {
    if (f[i] == "BiasAdd" && i == 0) {
      MTC_TRY(need_const(arg, false));
      o->b = weight_vec(arg++);
    } else if (i == f.size() - 1 && (f[i] == "Relu" || f[i] == "Relu6" || f[i] == "Sigmoid" || f[i] == "Tanh")) {
      nn::activation_from_name(f[i] == "Relu" ? "relu" : f[i] == "Relu6" ? "relu6" : f[i] == "Sigmoid" ? "sigmoid" : "tanh", &o->act);
    } else if (i == f.size() - 1 && f[i] == "Prelu") {
      MTC_TRY(need_const(arg, false));
      o->act = Activation::Prelu;
      o->alpha = weight_vec(arg++);
    } else {
      return err("fused op '" + f[i] + "' is not supported (supported: BiasAdd then Relu, Relu6, Prelu, Sigmoid, Tanh)");
    }
  }
  if (arg != in.size()) return err("fused_ops do not match the number of inputs");
  return Status::Ok();
}

const std::vector<int>& OpContext::act_value(size_t i) const { return st->g.values[in[i]->value]; }

// ---- the conversions ----------------------------------------------------------------------------
namespace {

Status convert_const(OpContext& ctx, Sym& r) {
  auto w = ctx.st->weights.find(ctx.name);
  if (w == ctx.st->weights.end()) return ctx.err("constant has no entry in the weightsManifest");
  r.is_const = true;
  r.const_name = ctx.name;
  r.c = w->second;
  return Status::Ok();
}

Status convert_placeholder(OpContext& ctx, Sym& r) {
  const Json* a = attr(ctx.node, "shape");
  const Json* sh = a ? a->find("shape") : nullptr;
  const Json* dims = sh ? sh->find("dim") : nullptr;
  if (!dims || !dims->is_array()) return ctx.err("placeholder without a shape");
  std::vector<int> shape;
  for (const Json& d : dims->items()) {
    const Json* sz = d.find("size");
    int64_t v;
    if (!sz || !sz->as_int64(&v) || v == 0 || v < -1 || v > (1 << 16)) return ctx.err("bad placeholder dimension");
    shape.push_back(v < 0 ? 1 : int(v));  // batch -1 -> 1
  }
  // unknown spatial dims (-1): the signature's input shape (MoveNet MultiPose: 256 x 256)
  const std::vector<int>& sig = ctx.st->signature_input;
  for (size_t k = 1; k < shape.size(); ++k) {
    int64_t v;
    if (dims->items()[k].find("size")->as_int64(&v) && v < 0) {
      if (sig.size() != shape.size() || sig[k] <= 0) return ctx.err("input dimension unknown (-1) and not in the signature");
      shape[k] = sig[k];
    }
  }
  const Json* dt = attr(ctx.node, "dtype");
  const Json* t = dt ? dt->find("type") : nullptr;
  // DT_INT32 (MoveNet's image input): the net runs on floats, so the caller feeds the integer
  // values as floats and the Cast to float that follows is dropped (convert_cast)
  if (t && t->as_string() != "DT_FLOAT" && t->as_string() != "DT_INT32")
    return ctx.err("only float and int32 inputs are supported");
  r.value = int(ctx.st->g.values.size());
  ctx.st->g.values.push_back(shape);
  ctx.st->g.inputs.push_back(nn::GraphIo{r.value, ctx.name, ctx.name});
  return Status::Ok();
}

Status convert_identity(OpContext& ctx, Sym& r) {
  const std::vector<Sym*>& in = ctx.in;
  MTC_TRY(ctx.need(1));
  r = *in[0];
  return Status::Ok();
}

Status convert_shape(OpContext& ctx, Sym& r) {
  const std::vector<Sym*>& in = ctx.in;
  MTC_TRY(ctx.need(1));
  r.is_const = true;
  r.c.is_int = true;
  if (in[0]->is_const) {
    for (int64_t d : in[0]->c.shape) r.c.i.push_back(d);
  } else {
    for (int d : ctx.act_value(0)) r.c.i.push_back(d);
  }
  r.c.shape = {int64_t(r.c.i.size())};
  return Status::Ok();
}

Status convert_strided_slice(OpContext& ctx, Sym& r) {
  const std::vector<Sym*>& in = ctx.in;
  MTC_TRY(ctx.need(4));
  for (int k = 0; k < 4; ++k) MTC_TRY(ctx.need_const(k, true));
  const ConstT& x = in[0]->c;
  if (x.shape.size() != 1 || in[1]->c.i.size() != 1 || in[2]->c.i.size() != 1 || in[3]->c.i.size() != 1)
    return ctx.err("only 1-D slices of 1-D int constants are supported");
  if (attr_int(ctx.node, "ellipsis_mask", 0) || attr_int(ctx.node, "new_axis_mask", 0))
    return ctx.err("ellipsis_mask/new_axis_mask are not supported");
  const int64_t n = int64_t(x.i.size());
  int64_t b = in[1]->c.i[0], e = in[2]->c.i[0];
  const int64_t st = in[3]->c.i[0];
  if (st == 0) return ctx.err("stride 0");
  const bool shrink = attr_int(ctx.node, "shrink_axis_mask", 0) & 1;
  if (b < 0) b += n;
  if (e < 0) e += n;
  if (attr_int(ctx.node, "begin_mask", 0) & 1) b = st > 0 ? 0 : n - 1;
  if (attr_int(ctx.node, "end_mask", 0) & 1) e = st > 0 ? n : -1;
  if (shrink) e = b + 1;
  r.is_const = true;
  r.c.is_int = true;
  for (int64_t k = b; st > 0 ? k < e : k > e; k += st) {
    if (k < 0 || k >= n) return ctx.err("slice out of range");
    r.c.i.push_back(x.i[k]);
  }
  if (shrink) {
    if (r.c.i.size() != 1) return ctx.err("shrink slice out of range");
  } else {
    r.c.shape = {int64_t(r.c.i.size())};
  }
  return Status::Ok();
}

Status convert_pack(OpContext& ctx, Sym& r) {
  const std::vector<Sym*>& in = ctx.in;
  if (attr_int(ctx.node, "axis", 0) != 0) return ctx.err("only axis 0 is supported");
  r.is_const = true;
  for (size_t k = 0; k < in.size(); ++k) {
    if (!in[k]->is_const) return ctx.err("packing computed tensors is not supported");
    if (in[k]->c.shape != in[0]->c.shape || in[k]->c.is_int != in[0]->c.is_int) return ctx.err("inputs differ");
    r.c.is_int = in[0]->c.is_int;
    r.c.i.insert(r.c.i.end(), in[k]->c.i.begin(), in[k]->c.i.end());
    r.c.f.insert(r.c.f.end(), in[k]->c.f.begin(), in[k]->c.f.end());
  }
  r.c.shape = {int64_t(in.size())};
  if (!in.empty()) r.c.shape.insert(r.c.shape.end(), in[0]->c.shape.begin(), in[0]->c.shape.end());
  return Status::Ok();
}

Status convert_reshape(OpContext& ctx, Sym& r) {
  const std::vector<Sym*>& in = ctx.in;
  MTC_TRY(ctx.need(2));
  MTC_TRY(ctx.need_const(1, true));
  uint64_t total = 1;
  if (in[0]->is_const) {
    total = in[0]->c.numel();
  } else if (!nn::element_count(ctx.act_value(0), &total)) {
    return ctx.err("bad input shape");
  }
  std::vector<int> shape;
  int infer = -1;
  uint64_t known = 1;
  for (size_t k = 0; k < in[1]->c.i.size(); ++k) {
    const int64_t d = in[1]->c.i[k];
    if (d == -1) {
      if (infer >= 0) return ctx.err("two -1 dimensions");
      infer = int(k);
      shape.push_back(1);
    } else if (d < 0 || d > (1 << 28)) {
      return ctx.err("bad target dimension");
    } else {
      shape.push_back(int(d));
      known *= uint64_t(d);
    }
  }
  if (infer >= 0) {
    if (known == 0 || total % known) return ctx.err("cannot infer the -1 dimension");
    shape[infer] = int(total / known);
  }
  if (in[0]->is_const) {
    r = *in[0];
    r.const_name = ctx.name;
    r.c.shape.assign(shape.begin(), shape.end());
    uint64_t n;
    if (!nn::element_count(shape, &n) || n != total) return ctx.err("reshape changes the element count");
  } else {
    OpDesc o;
    o.type = OpType::Reshape;
    o.node = ctx.name;
    o.in = {in[0]->value};
    MTC_TRY(ctx.st->emit(o, shape, &r.value));
  }
  return Status::Ok();
}

Status convert_conv2d(OpContext& ctx, Sym& r) {
  const std::vector<Sym*>& in = ctx.in;
  if (in.size() < 2) return ctx.err("needs input and filter");
  MTC_TRY(ctx.need_act(0));
  MTC_TRY(ctx.need_const(1, false));
  const bool dw = ctx.op.find("Depthwise") != std::string::npos;
  OpDesc o;
  o.type = dw ? OpType::DepthwiseConv2D : OpType::Conv2D;
  o.node = ctx.name;
  o.in = {in[0]->value};
  const std::vector<int64_t>& ws = in[1]->c.shape;
  if (ws.size() != 4) return ctx.err("filter must have rank 4");
  o.k[0] = int(ws[0]);
  o.k[1] = int(ws[1]);
  MTC_TRY(ctx.strides_dil(&o));
  MTC_TRY(ctx.padding(&o, ctx.act_value(0)));
  o.w = ctx.weight(1);
  if (ctx.op[0] == '_' || ctx.op.compare(0, 5, "Fused") == 0) {
    MTC_TRY(ctx.fused(&o, 2));
  } else if (in.size() != 2) {
    return ctx.err("expects 2 inputs");
  }
  MTC_TRY(ctx.st->emit(o, {}, &r.value));
  return Status::Ok();
}

Status convert_conv2d_backprop_input(OpContext& ctx, Sym& r) {
  const std::vector<Sym*>& in = ctx.in;
  MTC_TRY(ctx.need(3));
  MTC_TRY(ctx.need_const(0, true));
  MTC_TRY(ctx.need_const(1, false));
  MTC_TRY(ctx.need_act(2));
  OpDesc o;
  o.type = OpType::Conv2DTranspose;
  o.node = ctx.name;
  o.in = {in[2]->value};
  const std::vector<int64_t>& sizes = in[0]->c.i;
  if (sizes.size() != 4) return ctx.err("input_sizes must have 4 entries");
  std::vector<int> outshape = {1, int(sizes[1]), int(sizes[2]), int(sizes[3])};
  const std::vector<int64_t>& ws = in[1]->c.shape;
  if (ws.size() != 4) return ctx.err("filter must have rank 4");
  o.k[0] = int(ws[0]);
  o.k[1] = int(ws[1]);
  MTC_TRY(ctx.strides_dil(&o));
  MTC_TRY(ctx.padding(&o, outshape));  // the forward conv's padding, on our output
  o.w = ctx.weight(1);
  MTC_TRY(ctx.st->emit(o, outshape, &r.value));
  return Status::Ok();
}

Status convert_matmul(OpContext& ctx, Sym& r) {
  const std::vector<Sym*>& in = ctx.in;
  if (in.size() < 2) return ctx.err("needs two inputs");
  MTC_TRY(ctx.need_act(0));
  MTC_TRY(ctx.need_const(1, false));
  if (attr_bool(ctx.node, "transpose_a", false)) return ctx.err("transpose_a is not supported");
  OpDesc o;
  o.type = OpType::MatMul;
  o.node = ctx.name;
  o.in = {in[0]->value};
  if (in[1]->c.shape.size() != 2) return ctx.err("weight must have rank 2");
  if (attr_bool(ctx.node, "transpose_b", false)) {
    ConstT t = in[1]->c;
    const int64_t R = t.shape[0], C = t.shape[1];
    for (int64_t a = 0; a < R; ++a)
      for (int64_t b = 0; b < C; ++b) t.f[size_t(b * R + a)] = in[1]->c.f[size_t(a * C + b)];
    t.shape = {C, R};
    o.w = ctx.st->add_tensor(in[1]->const_name + "/transposed", t);
  } else {
    o.w = ctx.weight(1);
  }
  if (ctx.op == "_FusedMatMul") MTC_TRY(ctx.fused(&o, 2));
  else if (in.size() != 2) return ctx.err("expects 2 inputs");
  MTC_TRY(ctx.st->emit(o, {}, &r.value));
  return Status::Ok();
}

Status convert_add_mul(OpContext& ctx, Sym& r) {
  const std::vector<Sym*>& in = ctx.in;
  MTC_TRY(ctx.need(2));
  const bool mul = ctx.op == "Mul";
  if (in[0]->is_const && in[1]->is_const) {
    const ConstT& a = in[0]->c;
    const ConstT& b = in[1]->c;
    if (a.is_int != b.is_int || !(a.shape == b.shape || b.numel() == 1 || a.numel() == 1))
      return ctx.err("folding this constant arithmetic is not supported");
    r.is_const = true;
    r.const_name = ctx.name;
    r.c = a.numel() >= b.numel() ? a : b;
    if (a.is_int) {  // shape arithmetic (e.g. the output size of an upsampling: size * 2)
      for (size_t k = 0; k < r.c.i.size(); ++k) {
        const int64_t x = a.i[a.numel() == 1 ? 0 : k], y = b.i[b.numel() == 1 ? 0 : k];
        r.c.i[k] = mul ? x * y : x + y;
      }
      return Status::Ok();
    }
    for (size_t k = 0; k < r.c.f.size(); ++k) {
      const float x = a.f[a.numel() == 1 ? 0 : k], y = b.f[b.numel() == 1 ? 0 : k];
      r.c.f[k] = mul ? x * y : x + y;
    }
  } else {
    OpDesc o;
    o.type = mul ? OpType::Mul : OpType::Add;
    o.node = ctx.name;
    if (in[0]->is_const || in[1]->is_const) {
      const size_t ci = in[0]->is_const ? 0 : 1;
      if (in[ci]->c.is_int) return ctx.err("int constant operand");
      o.in = {in[1 - ci]->value};
      o.c = ctx.weight(ci);
    } else {
      o.in = {in[0]->value, in[1]->value};
    }
    MTC_TRY(ctx.st->emit(o, {}, &r.value));
  }
  return Status::Ok();
}

// Sub: activation minus a float constant becomes Add of the negated constant; two constants fold.
Status convert_sub(OpContext& ctx, Sym& r) {
  const std::vector<Sym*>& in = ctx.in;
  MTC_TRY(ctx.need(2));
  if (!in[1]->is_const) return ctx.err("only x - constant is supported");
  if (in[1]->c.is_int) return ctx.err("int constant operand");
  ConstT neg = in[1]->c;
  for (float& v : neg.f) v = -v;
  if (in[0]->is_const) {
    const ConstT& a = in[0]->c;
    if (a.is_int || !(a.shape == neg.shape || neg.numel() == 1 || a.numel() == 1))
      return ctx.err("folding this constant arithmetic is not supported");
    r.is_const = true;
    r.const_name = ctx.name;
    r.c = a.numel() >= neg.numel() ? a : neg;
    for (size_t k = 0; k < r.c.f.size(); ++k) r.c.f[k] = a.f[a.numel() == 1 ? 0 : k] + neg.f[neg.numel() == 1 ? 0 : k];
    return Status::Ok();
  }
  OpDesc o;
  o.type = OpType::Add;
  o.node = ctx.name;
  o.in = {in[0]->value};
  o.c = ctx.st->add_tensor(ctx.name + "/negated", neg);
  MTC_TRY(ctx.st->emit(o, {}, &r.value));
  return Status::Ok();
}

// Cast int32 -> float of an activation: the values already are floats (convert_placeholder).
Status convert_cast(OpContext& ctx, Sym& r) {
  MTC_TRY(ctx.need(1));
  MTC_TRY(ctx.need_act(0));
  const Json* src = attr(ctx.node, "SrcT");
  const Json* dst = attr(ctx.node, "DstT");
  const Json* st = src ? src->find("type") : nullptr;
  const Json* dt = dst ? dst->find("type") : nullptr;
  if (!st || !dt || st->as_string() != "DT_INT32" || dt->as_string() != "DT_FLOAT")
    return ctx.err("only a Cast of an int32 input to float is supported");
  r = *ctx.in[0];
  return Status::Ok();
}

Status convert_add_n(OpContext& ctx, Sym& r) {
  const std::vector<Sym*>& in = ctx.in;
  OpDesc o;
  o.type = OpType::AddN;
  o.node = ctx.name;
  for (size_t k = 0; k < in.size(); ++k) {
    MTC_TRY(ctx.need_act(k));
    o.in.push_back(in[k]->value);
  }
  MTC_TRY(ctx.st->emit(o, {}, &r.value));
  return Status::Ok();
}

Status convert_activation(OpContext& ctx, Sym& r) {
  const std::vector<Sym*>& in = ctx.in;
  MTC_TRY(ctx.need(ctx.op == "Prelu" ? 2 : 1));
  MTC_TRY(ctx.need_act(0));
  OpDesc o;
  nn::op_type_from_name(ctx.op, &o.type);
  o.node = ctx.name;
  o.in = {in[0]->value};
  if (ctx.op == "Prelu") {
    MTC_TRY(ctx.need_const(1, false));
    o.alpha = ctx.weight_vec(1);
  }
  MTC_TRY(ctx.st->emit(o, {}, &r.value));
  return Status::Ok();
}

Status convert_max_pool(OpContext& ctx, Sym& r) {
  const std::vector<Sym*>& in = ctx.in;
  MTC_TRY(ctx.need(1));
  MTC_TRY(ctx.need_act(0));
  OpDesc o;
  o.type = OpType::MaxPool;
  o.node = ctx.name;
  o.in = {in[0]->value};
  std::vector<int64_t> ks;
  if (!attr_ints(ctx.node, "ksize", &ks) || ks.size() != 4 || ks[0] != 1 || ks[3] != 1)
    return ctx.err("ksize must be [1,kh,kw,1]");
  o.k[0] = int(ks[1]);
  o.k[1] = int(ks[2]);
  MTC_TRY(ctx.strides_dil(&o));
  MTC_TRY(ctx.padding(&o, ctx.act_value(0)));
  MTC_TRY(ctx.st->emit(o, {}, &r.value));
  return Status::Ok();
}

Status convert_pad(OpContext& ctx, Sym& r) {
  const std::vector<Sym*>& in = ctx.in;
  MTC_TRY(ctx.need(2));
  MTC_TRY(ctx.need_act(0));
  MTC_TRY(ctx.need_const(1, true));
  OpDesc o;
  o.type = OpType::Pad;
  o.node = ctx.name;
  o.in = {in[0]->value};
  for (int64_t v : in[1]->c.i) o.pads.push_back(int(v));
  if (in[1]->c.shape != std::vector<int64_t>{int64_t(ctx.act_value(0).size()), 2})
    return ctx.err("paddings must have shape [rank,2]");
  MTC_TRY(ctx.st->emit(o, {}, &r.value));
  return Status::Ok();
}

Status convert_resize_bilinear(OpContext& ctx, Sym& r) {
  const std::vector<Sym*>& in = ctx.in;
  MTC_TRY(ctx.need(2));
  MTC_TRY(ctx.need_act(0));
  MTC_TRY(ctx.need_const(1, true));
  if (in[1]->c.i.size() != 2) return ctx.err("size must have 2 entries");
  OpDesc o;
  o.type = OpType::ResizeBilinear;
  o.node = ctx.name;
  o.in = {in[0]->value};
  o.align_corners = attr_bool(ctx.node, "align_corners", false);
  o.half_pixel = attr_bool(ctx.node, "half_pixel_centers", false);
  const std::vector<int>& x = ctx.act_value(0);
  if (x.size() != 4) return ctx.err("input must be [1,H,W,C]");
  MTC_TRY(ctx.st->emit(o, {1, int(in[1]->c.i[0]), int(in[1]->c.i[1]), x[3]}, &r.value));
  return Status::Ok();
}

Status convert_mean(OpContext& ctx, Sym& r) {
  const std::vector<Sym*>& in = ctx.in;
  MTC_TRY(ctx.need(2));
  MTC_TRY(ctx.need_act(0));
  MTC_TRY(ctx.need_const(1, true));
  const std::vector<int> x = ctx.act_value(0);
  OpDesc o;
  o.type = OpType::Mean;
  o.node = ctx.name;
  o.in = {in[0]->value};
  std::vector<bool> red(x.size(), false);
  for (int64_t a : in[1]->c.i) {
    if (a < 0) a += int64_t(x.size());
    if (a < 0 || a >= int64_t(x.size())) return ctx.err("axis out of range");
    red[size_t(a)] = true;
  }
  std::vector<int> outshape;
  for (size_t k = 0; k < x.size(); ++k) {
    if (red[k]) o.axes.push_back(int(k));
    if (!red[k]) outshape.push_back(x[k]);
    else if (attr_bool(ctx.node, "keep_dims", false)) outshape.push_back(1);
  }
  MTC_TRY(ctx.st->emit(o, outshape, &r.value));
  return Status::Ok();
}

Status convert_concat(OpContext& ctx, Sym& r) {
  const std::vector<Sym*>& in = ctx.in;
  if (in.size() < 2) return ctx.err("needs inputs and an axis");
  MTC_TRY(ctx.need_const(in.size() - 1, true));
  OpDesc o;
  o.type = OpType::Concat;
  o.node = ctx.name;
  for (size_t k = 0; k + 1 < in.size(); ++k) {
    MTC_TRY(ctx.need_act(k));
    o.in.push_back(in[k]->value);
  }
  int64_t axis = in.back()->c.i.empty() ? 0 : in.back()->c.i[0];
  const int rank = int(ctx.act_value(0).size());
  if (axis < 0) axis += rank;
  o.axis = int(axis);
  MTC_TRY(ctx.st->emit(o, {}, &r.value));
  return Status::Ok();
}

Status convert_depth_to_space(OpContext& ctx, Sym& r) {
  const std::vector<Sym*>& in = ctx.in;
  MTC_TRY(ctx.need(1));
  MTC_TRY(ctx.need_act(0));
  const std::string df = attr_str(ctx.node, "data_format");
  if (!df.empty() && df != "NHWC") return ctx.err("data_format '" + df + "' is not supported");
  OpDesc o;
  o.type = OpType::DepthToSpace;
  o.node = ctx.name;
  o.in = {in[0]->value};
  o.block = int(attr_int(ctx.node, "block_size", 0));
  MTC_TRY(ctx.st->emit(o, {}, &r.value));
  return Status::Ok();
}

// ---- the table ----------------------------------------------------------------------------------
struct OpEntry {
  const char* name;
  OpConvert convert;
};
const OpEntry kOps[] = {
    {"Conv2D", convert_conv2d},
    {"_FusedConv2D", convert_conv2d},
    {"DepthwiseConv2dNative", convert_conv2d},
    {"FusedDepthwiseConv2dNative", convert_conv2d},
    {"Conv2DBackpropInput", convert_conv2d_backprop_input},
    {"MatMul", convert_matmul},
    {"_FusedMatMul", convert_matmul},
    {"Add", convert_add_mul},
    {"AddV2", convert_add_mul},
    {"AddN", convert_add_n},
    {"Mul", convert_add_mul},
    {"Sub", convert_sub},
    {"Cast", convert_cast},
    {"Relu", convert_activation},
    {"Relu6", convert_activation},
    {"Prelu", convert_activation},
    {"Sigmoid", convert_activation},
    {"Tanh", convert_activation},
    {"MaxPool", convert_max_pool},
    {"Pad", convert_pad},
    {"ResizeBilinear", convert_resize_bilinear},
    {"Reshape", convert_reshape},
    {"Mean", convert_mean},
    {"ConcatV2", convert_concat},
    {"DepthToSpace", convert_depth_to_space},
    {"Identity", convert_identity},
    {"Shape", convert_shape},
    {"StridedSlice", convert_strided_slice},
    {"Pack", convert_pack},
    {"Const", convert_const},
    {"Placeholder", convert_placeholder},
};

}  // namespace

std::vector<int64_t> ImportState::tshape(const std::string& name) const {
  auto it = tensors.find(name);
  return it == tensors.end() ? std::vector<int64_t>() : it->second.shape;
}

std::string ImportState::add_tensor(const std::string& name, const ConstT& c) {
  tensors[name] = c;
  return name;
}

Status ImportState::emit(OpDesc op, std::vector<int> declared, int* value) {
  std::vector<const std::vector<int>*> ins;
  for (int v : op.in) ins.push_back(&g.values[v]);
  nn::OpTensorShapes ts;
  ts.w = tshape(op.w);
  ts.b = tshape(op.b);
  ts.alpha = tshape(op.alpha);
  ts.c = tshape(op.c);
  std::vector<int> shape = declared;
  Status s = nn::infer_shape(op, ins, ts, &shape);
  if (!s.ok()) return s.prepend(path);
  op.out = int(g.values.size());
  g.values.push_back(shape);
  *value = op.out;
  g.ops.push_back(std::move(op));
  return Status::Ok();
}

OpConvert find_op(const std::string& op) {
  for (const OpEntry& e : kOps)
    if (op == e.name) return e.convert;
  return nullptr;
}

const std::string& supported_ops() {
  static const std::string list = [] {
    std::string s;
    for (const OpEntry& e : kOps) s += std::string(s.empty() ? "" : ", ") + e.name;
    return s;
  }();
  return list;
}

}  // namespace tfjs
}  // namespace nn
}  // namespace mtc
