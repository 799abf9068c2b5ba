// nn/tfjs_import.cpp — TFJS graph model -> .mtcnet (see nn/tfjs_import.h for what it does).
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "core/checked.h"
#include "core/container.h"
#include "core/fp16.h"
#include "core/json.h"
#include "nn/graph.h"
#include "nn/tfjs_import.h"

namespace mtc {
namespace nn {

namespace {

constexpr uint64_t kMaxWeightBytes = 1ull << 30;

struct ConstT {
  std::vector<int64_t> shape;
  bool is_int = false;
  std::vector<float> f;     // float data
  std::vector<int64_t> i;   // int data
  size_t numel() const { return is_int ? i.size() : f.size(); }
};

// A TF tensor during conversion: a known constant or an activation value of the output graph.
struct Sym {
  bool is_const = false;
  std::string const_name;  // the constant's name (for weights)
  ConstT c;
  int value = -1;
};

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

Status read_file(const std::string& path, uint64_t cap, std::vector<uint8_t>* out) {
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return Status::Errorf("%s: cannot open: %s", path.c_str(), std::strerror(errno));
  out->clear();
  uint8_t buf[1 << 16];
  size_t got;
  while ((got = std::fread(buf, 1, sizeof buf, f)) > 0) {
    if (out->size() + got > cap) {
      std::fclose(f);
      return Status::Errorf("%s: file is over the size limit of %llu bytes", path.c_str(), (unsigned long long)cap);
    }
    out->insert(out->end(), buf, buf + got);
  }
  const bool err = std::ferror(f);
  std::fclose(f);
  if (err) return Status::Errorf("%s: read error", path.c_str());
  return Status::Ok();
}

class Converter {
 public:
  Converter(std::string json_path, bool f16) : path_(std::move(json_path)), f16_(f16) {}
  Status run(const std::string& out_path, std::string* summary);

 private:
  Status load_weights();
  Status build_graph();
  Status convert_node(const std::string& name, int depth);
  Status get_sym(const std::string& tensor, int depth, Sym** out);
  Status emit(OpDesc op, std::vector<int> declared, int* value);
  Status fuse();
  Status err(const Json& node, const std::string& what) const;
  std::vector<int64_t> tshape(const std::string& name) const {
    auto it = tensors_.find(name);
    return it == tensors_.end() ? std::vector<int64_t>() : it->second.shape;
  }
  std::string add_tensor(const std::string& name, const ConstT& c) {
    tensors_[name] = c;
    return name;
  }

  std::string path_;
  bool f16_;
  Json doc_;
  std::map<std::string, ConstT> weights_;      // manifest entries by name
  std::map<std::string, const Json*> nodes_;   // node by name
  std::map<std::string, Sym> syms_;            // converted nodes by name
  std::set<std::string> visiting_;
  std::map<std::string, ConstT> tensors_;      // float weights referenced by ops
  nn::GraphDesc g_;
};

Status Converter::err(const Json& node, const std::string& what) const {
  const Json* n = node.find("name");
  const Json* op = node.find("op");
  return Status::Error(path_ + ": node '" + (n ? n->as_string() : "?") + "' (op " + (op ? op->as_string() : "?") +
                       "): " + what);
}

Status Converter::load_weights() {
  const Json* man = doc_.find("weightsManifest");
  if (!man || !man->is_array()) return Status::Error(path_ + ": no weightsManifest array");
  std::string dir = path_;
  const size_t slash = dir.rfind('/');
  dir = slash == std::string::npos ? std::string(".") : dir.substr(0, slash);
  std::vector<uint8_t> data;
  struct Spec {
    std::string name, dtype, qdtype;
    std::vector<int64_t> shape;
  };
  std::vector<Spec> specs;
  for (const Json& grp : man->items()) {
    const Json* paths = grp.find("paths");
    const Json* ws = grp.find("weights");
    if (!paths || !paths->is_array() || !ws || !ws->is_array())
      return Status::Error(path_ + ": weightsManifest entry without paths/weights arrays");
    for (const Json& p : paths->items()) {
      if (!p.is_string() || p.as_string().empty() || p.as_string()[0] == '/' ||
          p.as_string().find("..") != std::string::npos)
        return Status::Error(path_ + ": weight shard path '" + p.as_string() + "' is not a plain relative file name");
      std::vector<uint8_t> shard;
      MTC_TRY(read_file(dir + "/" + p.as_string(), kMaxWeightBytes, &shard));
      if (data.size() + shard.size() > kMaxWeightBytes) return Status::Error(path_ + ": weight shards too large");
      data.insert(data.end(), shard.begin(), shard.end());
    }
    for (const Json& w : ws->items()) {
      Spec s;
      const Json* nm = w.find("name");
      const Json* dt = w.find("dtype");
      const Json* sh = w.find("shape");
      if (!nm || !nm->is_string() || !dt || !dt->is_string() || !sh || !sh->is_array())
        return Status::Error(path_ + ": weight entry without name/dtype/shape");
      s.name = nm->as_string();
      s.dtype = dt->as_string();
      for (const Json& d : sh->items()) {
        int64_t v;
        if (!d.as_int64(&v) || v < 0 || v > (1 << 28))
          return Status::Error(path_ + ": weight '" + s.name + "' has a bad dimension");
        s.shape.push_back(v);
      }
      if (const Json* q = w.find("quantization")) {
        const Json* qd = q->find("dtype");
        s.qdtype = qd && qd->is_string() ? qd->as_string() : "?";
        if (s.qdtype != "float16")
          return Status::Error(path_ + ": weight '" + s.name + "' uses quantization dtype '" + s.qdtype +
                               "'; only float16 is supported");
      }
      specs.push_back(s);
    }
  }
  uint64_t off = 0;
  for (const Spec& s : specs) {
    uint64_t n = 1;
    for (int64_t d : s.shape)
      if (!checked_mul(n, uint64_t(d), &n)) return Status::Error(path_ + ": weight '" + s.name + "' size overflows");
    uint64_t esize;
    if (!s.qdtype.empty()) esize = 2;
    else if (s.dtype == "float32" || s.dtype == "int32") esize = 4;
    else return Status::Error(path_ + ": weight '" + s.name + "' has unsupported dtype '" + s.dtype + "'");
    uint64_t bytes = 0, end = 0;
    if (!checked_mul(n, esize, &bytes) || !checked_add(off, bytes, &end) || end > data.size())
      return Status::Errorf("%s: weight '%s' needs bytes [%llu, %llu) but the shards hold only %zu bytes", path_.c_str(),
                            s.name.c_str(), (unsigned long long)off, (unsigned long long)(off + bytes), data.size());
    ConstT c;
    c.shape = s.shape;
    const uint8_t* p = data.data() + off;
    if (s.dtype == "int32") {
      if (!s.qdtype.empty()) return Status::Error(path_ + ": weight '" + s.name + "': quantized int32 is not supported");
      c.is_int = true;
      c.i.resize(n);
      for (uint64_t k = 0; k < n; ++k) {
        int32_t v;
        std::memcpy(&v, p + 4 * k, 4);
        c.i[k] = v;
      }
    } else if (s.dtype == "float32") {
      c.f.resize(n);
      if (esize == 2) {
        for (uint64_t k = 0; k < n; ++k) {
          uint16_t h;
          std::memcpy(&h, p + 2 * k, 2);
          c.f[k] = half_to_float(h);
        }
      } else {
        std::memcpy(c.f.data(), p, n * 4);
      }
    } else {
      return Status::Error(path_ + ": weight '" + s.name + "' has unsupported dtype '" + s.dtype + "'");
    }
    off = end;
    if (!weights_.emplace(s.name, std::move(c)).second)
      return Status::Error(path_ + ": weight '" + s.name + "' listed twice");
  }
  if (off != data.size())
    return Status::Errorf("%s: the manifest describes %llu bytes but the shards hold %zu", path_.c_str(),
                          (unsigned long long)off, data.size());
  return Status::Ok();
}

// ---- attribute helpers -----------------------------------------------------------------------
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

std::vector<std::string> node_inputs(const Json& node) {
  std::vector<std::string> r;
  if (const Json* in = node.find("input"))
    for (const Json& v : in->items())
      if (v.is_string() && !v.as_string().empty() && v.as_string()[0] != '^') r.push_back(v.as_string());
  return r;
}

// TF SAME padding along one axis: output ceil(in/s), pad split with the extra cell at the end.
void same_pad(int in, int k, int s, int d, int* before, int* after) {
  const int eff = d * (k - 1) + 1;
  const int out = (in + s - 1) / s;
  const int total = std::max((out - 1) * s + eff - in, 0);
  *before = total / 2;
  *after = total - *before;
}

Status Converter::get_sym(const std::string& tensor, int depth, Sym** out) {
  std::string name = tensor;
  const size_t colon = name.find(':');
  if (colon != std::string::npos) {
    if (name.substr(colon) != ":0")
      return Status::Error(path_ + ": tensor '" + tensor + "': only the first output of a node is supported");
    name = name.substr(0, colon);
  }
  MTC_TRY(convert_node(name, depth + 1));
  *out = &syms_[name];
  return Status::Ok();
}

Status Converter::emit(OpDesc op, std::vector<int> declared, int* value) {
  std::vector<const std::vector<int>*> ins;
  for (int v : op.in) ins.push_back(&g_.values[v]);
  nn::OpTensorShapes ts;
  ts.w = tshape(op.w);
  ts.b = tshape(op.b);
  ts.alpha = tshape(op.alpha);
  ts.c = tshape(op.c);
  std::vector<int> shape = declared;
  Status s = nn::infer_shape(op, ins, ts, &shape);
  if (!s.ok()) return s.prepend(path_);
  op.out = int(g_.values.size());
  g_.values.push_back(shape);
  *value = op.out;
  g_.ops.push_back(std::move(op));
  return Status::Ok();
}

Status Converter::convert_node(const std::string& name, int depth) {
  if (syms_.count(name)) return Status::Ok();
  if (depth > 10000) return Status::Error(path_ + ": graph too deep");
  auto it = nodes_.find(name);
  if (it == nodes_.end()) return Status::Error(path_ + ": tensor '" + name + "' is not produced by any node");
  if (visiting_.count(name)) return Status::Error(path_ + ": node '" + name + "' is part of a cycle");
  visiting_.insert(name);
  const Json& node = *it->second;
  const std::string op = node.find("op") ? node.find("op")->as_string() : "";
  const std::vector<std::string> inputs = node_inputs(node);
  std::vector<Sym*> in;
  if (op != "Const")
    for (const std::string& i : inputs) {
      Sym* s;
      MTC_TRY(get_sym(i, depth, &s));
      in.push_back(s);
    }
  Sym r;
  auto need = [&](size_t n) -> Status {
    if (in.size() != n) return err(node, "has " + std::to_string(in.size()) + " inputs, expected " + std::to_string(n));
    return Status::Ok();
  };
  auto need_act = [&](size_t i) -> Status {
    if (i >= in.size() || in[i]->is_const) return err(node, "input " + std::to_string(i) + " must be computed, not a constant");
    return Status::Ok();
  };
  auto need_const = [&](size_t i, bool is_int) -> Status {
    if (i >= in.size() || !in[i]->is_const || in[i]->c.is_int != is_int)
      return err(node, "input " + std::to_string(i) + " must be " + (is_int ? "an int" : "a float") + " constant");
    return Status::Ok();
  };
  auto weight = [&](size_t i) -> std::string {  // a float constant used as a weight tensor
    Sym* s = in[i];
    std::string nm = s->const_name.empty() ? name + "/const" + std::to_string(i) : s->const_name;
    if (!tensors_.count(nm)) add_tensor(nm, s->c);
    return nm;
  };
  auto weight_vec = [&](size_t i) -> std::string {  // a per-channel constant, stored 1-D
    Sym* s = in[i];
    std::string nm = s->const_name.empty() ? name + "/const" + std::to_string(i) : s->const_name;
    if (!tensors_.count(nm)) {
      ConstT c = s->c;
      c.shape = {int64_t(c.f.size())};
      add_tensor(nm, c);
    }
    return nm;
  };
  auto strides_dil = [&](OpDesc* o) -> Status {
    std::vector<int64_t> st, dl;
    if (!attr_ints(node, "strides", &st) || st.size() != 4 || st[0] != 1 || st[3] != 1)
      return err(node, "strides must be [1,sh,sw,1]");
    if (attr_ints(node, "dilations", &dl) && !dl.empty()) {
      if (dl.size() != 4 || dl[0] != 1 || dl[3] != 1) return err(node, "dilations must be [1,dh,dw,1]");
      o->d[0] = int(dl[1]);
      o->d[1] = int(dl[2]);
    }
    o->s[0] = int(st[1]);
    o->s[1] = int(st[2]);
    const std::string df = attr_str(node, "data_format");
    if (!df.empty() && df != "NHWC") return err(node, "data_format '" + df + "' is not supported (NHWC only)");
    return Status::Ok();
  };
  auto padding = [&](OpDesc* o, const std::vector<int>& x) -> Status {
    const std::string p = attr_str(node, "padding");
    if (p == "VALID") return Status::Ok();
    if (p == "SAME") {
      same_pad(x[1], o->k[0], o->s[0], o->d[0], &o->pad[0], &o->pad[2]);
      same_pad(x[2], o->k[1], o->s[1], o->d[1], &o->pad[1], &o->pad[3]);
      return Status::Ok();
    }
    if (p == "EXPLICIT") {
      std::vector<int64_t> e;
      if (!attr_ints(node, "explicit_paddings", &e) || e.size() != 8) return err(node, "bad explicit_paddings");
      o->pad[0] = int(e[2]);
      o->pad[2] = int(e[3]);
      o->pad[1] = int(e[4]);
      o->pad[3] = int(e[5]);
      return Status::Ok();
    }
    return err(node, "padding '" + p + "' is not supported");
  };
  auto fused = [&](OpDesc* o, size_t first_arg) -> Status {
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
        return err(node, "fused op '" + f[i] + "' is not supported (supported: BiasAdd then Relu, Relu6, Prelu, Sigmoid, Tanh)");
      }
    }
    if (arg != in.size()) return err(node, "fused_ops do not match the number of inputs");
    return Status::Ok();
  };
  auto act_value = [&](size_t i) -> const std::vector<int>& { return g_.values[in[i]->value]; };

  if (op == "Const") {
    auto w = weights_.find(name);
    if (w == weights_.end()) return err(node, "constant has no entry in the weightsManifest");
    r.is_const = true;
    r.const_name = name;
    r.c = w->second;
  } else if (op == "Placeholder") {
    const Json* a = attr(node, "shape");
    const Json* sh = a ? a->find("shape") : nullptr;
    const Json* dims = sh ? sh->find("dim") : nullptr;
    if (!dims || !dims->is_array()) return err(node, "placeholder without a shape");
    std::vector<int> shape;
    for (const Json& d : dims->items()) {
      const Json* sz = d.find("size");
      int64_t v;
      if (!sz || !sz->as_int64(&v) || v == 0 || v < -1 || v > (1 << 16)) return err(node, "bad placeholder dimension");
      shape.push_back(v < 0 ? 1 : int(v));  // batch -1 -> 1
    }
    const Json* dt = attr(node, "dtype");
    const Json* t = dt ? dt->find("type") : nullptr;
    if (t && t->as_string() != "DT_FLOAT") return err(node, "only float inputs are supported");
    r.value = int(g_.values.size());
    g_.values.push_back(shape);
    g_.inputs.push_back(nn::GraphIo{r.value, name, name});
  } else if (op == "Identity") {
    MTC_TRY(need(1));
    r = *in[0];
  } else if (op == "Shape") {
    MTC_TRY(need(1));
    r.is_const = true;
    r.c.is_int = true;
    if (in[0]->is_const) {
      for (int64_t d : in[0]->c.shape) r.c.i.push_back(d);
    } else {
      for (int d : act_value(0)) r.c.i.push_back(d);
    }
    r.c.shape = {int64_t(r.c.i.size())};
  } else if (op == "StridedSlice") {
    MTC_TRY(need(4));
    for (int k = 0; k < 4; ++k) MTC_TRY(need_const(k, true));
    const ConstT& x = in[0]->c;
    if (x.shape.size() != 1 || in[1]->c.i.size() != 1 || in[2]->c.i.size() != 1 || in[3]->c.i.size() != 1)
      return err(node, "only 1-D slices of 1-D int constants are supported");
    if (attr_int(node, "ellipsis_mask", 0) || attr_int(node, "new_axis_mask", 0))
      return err(node, "ellipsis_mask/new_axis_mask are not supported");
    const int64_t n = int64_t(x.i.size());
    int64_t b = in[1]->c.i[0], e = in[2]->c.i[0];
    const int64_t st = in[3]->c.i[0];
    if (st == 0) return err(node, "stride 0");
    const bool shrink = attr_int(node, "shrink_axis_mask", 0) & 1;
    if (b < 0) b += n;
    if (e < 0) e += n;
    if (attr_int(node, "begin_mask", 0) & 1) b = st > 0 ? 0 : n - 1;
    if (attr_int(node, "end_mask", 0) & 1) e = st > 0 ? n : -1;
    if (shrink) e = b + 1;
    r.is_const = true;
    r.c.is_int = true;
    for (int64_t k = b; st > 0 ? k < e : k > e; k += st) {
      if (k < 0 || k >= n) return err(node, "slice out of range");
      r.c.i.push_back(x.i[k]);
    }
    if (shrink) {
      if (r.c.i.size() != 1) return err(node, "shrink slice out of range");
    } else {
      r.c.shape = {int64_t(r.c.i.size())};
    }
  } else if (op == "Pack") {
    if (attr_int(node, "axis", 0) != 0) return err(node, "only axis 0 is supported");
    r.is_const = true;
    for (size_t k = 0; k < in.size(); ++k) {
      if (!in[k]->is_const) return err(node, "packing computed tensors is not supported");
      if (in[k]->c.shape != in[0]->c.shape || in[k]->c.is_int != in[0]->c.is_int) return err(node, "inputs differ");
      r.c.is_int = in[0]->c.is_int;
      r.c.i.insert(r.c.i.end(), in[k]->c.i.begin(), in[k]->c.i.end());
      r.c.f.insert(r.c.f.end(), in[k]->c.f.begin(), in[k]->c.f.end());
    }
    r.c.shape = {int64_t(in.size())};
    if (!in.empty()) r.c.shape.insert(r.c.shape.end(), in[0]->c.shape.begin(), in[0]->c.shape.end());
  } else if (op == "Reshape") {
    MTC_TRY(need(2));
    MTC_TRY(need_const(1, true));
    uint64_t total = 1;
    if (in[0]->is_const) {
      total = in[0]->c.numel();
    } else if (!nn::element_count(act_value(0), &total)) {
      return err(node, "bad input shape");
    }
    std::vector<int> shape;
    int infer = -1;
    uint64_t known = 1;
    for (size_t k = 0; k < in[1]->c.i.size(); ++k) {
      const int64_t d = in[1]->c.i[k];
      if (d == -1) {
        if (infer >= 0) return err(node, "two -1 dimensions");
        infer = int(k);
        shape.push_back(1);
      } else if (d < 0 || d > (1 << 28)) {
        return err(node, "bad target dimension");
      } else {
        shape.push_back(int(d));
        known *= uint64_t(d);
      }
    }
    if (infer >= 0) {
      if (known == 0 || total % known) return err(node, "cannot infer the -1 dimension");
      shape[infer] = int(total / known);
    }
    if (in[0]->is_const) {
      r = *in[0];
      r.const_name = name;
      r.c.shape.assign(shape.begin(), shape.end());
      uint64_t n;
      if (!nn::element_count(shape, &n) || n != total) return err(node, "reshape changes the element count");
    } else {
      OpDesc o;
      o.type = OpType::Reshape;
      o.node = name;
      o.in = {in[0]->value};
      MTC_TRY(emit(o, shape, &r.value));
    }
  } else if (op == "_FusedConv2D" || op == "Conv2D" || op == "FusedDepthwiseConv2dNative" ||
             op == "DepthwiseConv2dNative") {
    if (in.size() < 2) return err(node, "needs input and filter");
    MTC_TRY(need_act(0));
    MTC_TRY(need_const(1, false));
    const bool dw = op.find("Depthwise") != std::string::npos;
    OpDesc o;
    o.type = dw ? OpType::DepthwiseConv2D : OpType::Conv2D;
    o.node = name;
    o.in = {in[0]->value};
    const std::vector<int64_t>& ws = in[1]->c.shape;
    if (ws.size() != 4) return err(node, "filter must have rank 4");
    o.k[0] = int(ws[0]);
    o.k[1] = int(ws[1]);
    MTC_TRY(strides_dil(&o));
    MTC_TRY(padding(&o, act_value(0)));
    o.w = weight(1);
    if (op[0] == '_' || op.compare(0, 5, "Fused") == 0) {
      MTC_TRY(fused(&o, 2));
    } else if (in.size() != 2) {
      return err(node, "expects 2 inputs");
    }
    MTC_TRY(emit(o, {}, &r.value));
  } else if (op == "Conv2DBackpropInput") {
    MTC_TRY(need(3));
    MTC_TRY(need_const(0, true));
    MTC_TRY(need_const(1, false));
    MTC_TRY(need_act(2));
    OpDesc o;
    o.type = OpType::Conv2DTranspose;
    o.node = name;
    o.in = {in[2]->value};
    const std::vector<int64_t>& sizes = in[0]->c.i;
    if (sizes.size() != 4) return err(node, "input_sizes must have 4 entries");
    std::vector<int> outshape = {1, int(sizes[1]), int(sizes[2]), int(sizes[3])};
    const std::vector<int64_t>& ws = in[1]->c.shape;
    if (ws.size() != 4) return err(node, "filter must have rank 4");
    o.k[0] = int(ws[0]);
    o.k[1] = int(ws[1]);
    MTC_TRY(strides_dil(&o));
    MTC_TRY(padding(&o, outshape));  // the forward conv's padding, on our output
    o.w = weight(1);
    MTC_TRY(emit(o, outshape, &r.value));
  } else if (op == "_FusedMatMul" || op == "MatMul") {
    if (in.size() < 2) return err(node, "needs two inputs");
    MTC_TRY(need_act(0));
    MTC_TRY(need_const(1, false));
    if (attr_bool(node, "transpose_a", false)) return err(node, "transpose_a is not supported");
    OpDesc o;
    o.type = OpType::MatMul;
    o.node = name;
    o.in = {in[0]->value};
    if (in[1]->c.shape.size() != 2) return err(node, "weight must have rank 2");
    if (attr_bool(node, "transpose_b", false)) {
      ConstT t = in[1]->c;
      const int64_t R = t.shape[0], C = t.shape[1];
      for (int64_t a = 0; a < R; ++a)
        for (int64_t b = 0; b < C; ++b) t.f[size_t(b * R + a)] = in[1]->c.f[size_t(a * C + b)];
      t.shape = {C, R};
      o.w = add_tensor(in[1]->const_name + "/transposed", t);
    } else {
      o.w = weight(1);
    }
    if (op == "_FusedMatMul") MTC_TRY(fused(&o, 2));
    else if (in.size() != 2) return err(node, "expects 2 inputs");
    MTC_TRY(emit(o, {}, &r.value));
  } else if (op == "AddV2" || op == "Add" || op == "Mul") {
    MTC_TRY(need(2));
    const bool mul = op == "Mul";
    if (in[0]->is_const && in[1]->is_const) {
      const ConstT& a = in[0]->c;
      const ConstT& b = in[1]->c;
      if (a.is_int || b.is_int || !(a.shape == b.shape || b.numel() == 1 || a.numel() == 1))
        return err(node, "folding this constant arithmetic is not supported");
      r.is_const = true;
      r.const_name = name;
      r.c = a.numel() >= b.numel() ? a : b;
      for (size_t k = 0; k < r.c.f.size(); ++k) {
        const float x = a.f[a.numel() == 1 ? 0 : k], y = b.f[b.numel() == 1 ? 0 : k];
        r.c.f[k] = mul ? x * y : x + y;
      }
    } else {
      OpDesc o;
      o.type = mul ? OpType::Mul : OpType::Add;
      o.node = name;
      if (in[0]->is_const || in[1]->is_const) {
        const size_t ci = in[0]->is_const ? 0 : 1;
        if (in[ci]->c.is_int) return err(node, "int constant operand");
        o.in = {in[1 - ci]->value};
        o.c = weight(ci);
      } else {
        o.in = {in[0]->value, in[1]->value};
      }
      MTC_TRY(emit(o, {}, &r.value));
    }
  } else if (op == "AddN") {
    OpDesc o;
    o.type = OpType::AddN;
    o.node = name;
    for (size_t k = 0; k < in.size(); ++k) {
      MTC_TRY(need_act(k));
      o.in.push_back(in[k]->value);
    }
    MTC_TRY(emit(o, {}, &r.value));
  } else if (op == "Relu" || op == "Relu6" || op == "Sigmoid" || op == "Tanh" || op == "Prelu") {
    MTC_TRY(need(op == "Prelu" ? 2 : 1));
    MTC_TRY(need_act(0));
    OpDesc o;
    nn::op_type_from_name(op, &o.type);
    o.node = name;
    o.in = {in[0]->value};
    if (op == "Prelu") {
      MTC_TRY(need_const(1, false));
      o.alpha = weight_vec(1);
    }
    MTC_TRY(emit(o, {}, &r.value));
  } else if (op == "MaxPool") {
    MTC_TRY(need(1));
    MTC_TRY(need_act(0));
    OpDesc o;
    o.type = OpType::MaxPool;
    o.node = name;
    o.in = {in[0]->value};
    std::vector<int64_t> ks;
    if (!attr_ints(node, "ksize", &ks) || ks.size() != 4 || ks[0] != 1 || ks[3] != 1)
      return err(node, "ksize must be [1,kh,kw,1]");
    o.k[0] = int(ks[1]);
    o.k[1] = int(ks[2]);
    MTC_TRY(strides_dil(&o));
    MTC_TRY(padding(&o, act_value(0)));
    MTC_TRY(emit(o, {}, &r.value));
  } else if (op == "Pad") {
    MTC_TRY(need(2));
    MTC_TRY(need_act(0));
    MTC_TRY(need_const(1, true));
    OpDesc o;
    o.type = OpType::Pad;
    o.node = name;
    o.in = {in[0]->value};
    for (int64_t v : in[1]->c.i) o.pads.push_back(int(v));
    if (in[1]->c.shape != std::vector<int64_t>{int64_t(act_value(0).size()), 2})
      return err(node, "paddings must have shape [rank,2]");
    MTC_TRY(emit(o, {}, &r.value));
  } else if (op == "ResizeBilinear") {
    MTC_TRY(need(2));
    MTC_TRY(need_act(0));
    MTC_TRY(need_const(1, true));
    if (in[1]->c.i.size() != 2) return err(node, "size must have 2 entries");
    OpDesc o;
    o.type = OpType::ResizeBilinear;
    o.node = name;
    o.in = {in[0]->value};
    o.align_corners = attr_bool(node, "align_corners", false);
    o.half_pixel = attr_bool(node, "half_pixel_centers", false);
    const std::vector<int>& x = act_value(0);
    if (x.size() != 4) return err(node, "input must be [1,H,W,C]");
    MTC_TRY(emit(o, {1, int(in[1]->c.i[0]), int(in[1]->c.i[1]), x[3]}, &r.value));
  } else if (op == "Mean") {
    MTC_TRY(need(2));
    MTC_TRY(need_act(0));
    MTC_TRY(need_const(1, true));
    const std::vector<int> x = act_value(0);
    OpDesc o;
    o.type = OpType::Mean;
    o.node = name;
    o.in = {in[0]->value};
    std::vector<bool> red(x.size(), false);
    for (int64_t a : in[1]->c.i) {
      if (a < 0) a += int64_t(x.size());
      if (a < 0 || a >= int64_t(x.size())) return err(node, "axis out of range");
      red[size_t(a)] = true;
    }
    std::vector<int> outshape;
    for (size_t k = 0; k < x.size(); ++k) {
      if (red[k]) o.axes.push_back(int(k));
      if (!red[k]) outshape.push_back(x[k]);
      else if (attr_bool(node, "keep_dims", false)) outshape.push_back(1);
    }
    MTC_TRY(emit(o, outshape, &r.value));
  } else if (op == "ConcatV2") {
    if (in.size() < 2) return err(node, "needs inputs and an axis");
    MTC_TRY(need_const(in.size() - 1, true));
    OpDesc o;
    o.type = OpType::Concat;
    o.node = name;
    for (size_t k = 0; k + 1 < in.size(); ++k) {
      MTC_TRY(need_act(k));
      o.in.push_back(in[k]->value);
    }
    int64_t axis = in.back()->c.i.empty() ? 0 : in.back()->c.i[0];
    const int rank = int(act_value(0).size());
    if (axis < 0) axis += rank;
    o.axis = int(axis);
    MTC_TRY(emit(o, {}, &r.value));
  } else if (op == "DepthToSpace") {
    MTC_TRY(need(1));
    MTC_TRY(need_act(0));
    const std::string df = attr_str(node, "data_format");
    if (!df.empty() && df != "NHWC") return err(node, "data_format '" + df + "' is not supported");
    OpDesc o;
    o.type = OpType::DepthToSpace;
    o.node = name;
    o.in = {in[0]->value};
    o.block = int(attr_int(node, "block_size", 0));
    MTC_TRY(emit(o, {}, &r.value));
  } else {
    return Status::Error(path_ + ": unsupported op '" + op + "' (node '" + name +
                         "'); mtc supports Conv2D, _FusedConv2D, DepthwiseConv2dNative, FusedDepthwiseConv2dNative, "
                         "Conv2DBackpropInput, MatMul, _FusedMatMul, Add, AddV2, AddN, Mul, Relu, Relu6, Prelu, "
                         "Sigmoid, Tanh, MaxPool, Pad, ResizeBilinear, Reshape, Mean, ConcatV2, DepthToSpace, "
                         "Identity, Shape, StridedSlice, Pack, Const, Placeholder");
  }
  visiting_.erase(name);
  syms_[name] = std::move(r);
  return Status::Ok();
}

Status Converter::build_graph() {
  const Json* topo = doc_.find("modelTopology");
  const Json* nodes = topo ? topo->find("node") : nullptr;
  if (!nodes || !nodes->is_array()) return Status::Error(path_ + ": no modelTopology.node array");
  for (const Json& n : nodes->items()) {
    const Json* nm = n.find("name");
    const Json* op = n.find("op");
    if (!nm || !nm->is_string() || !op || !op->is_string()) return Status::Error(path_ + ": node without name/op");
    if (nm->as_string().empty() || nm->as_string().find_first_of(" \t\r\n") != std::string::npos)
      return Status::Error(path_ + ": node name '" + nm->as_string() + "' is empty or contains whitespace");
    if (!nodes_.emplace(nm->as_string(), &n).second)
      return Status::Error(path_ + ": node '" + nm->as_string() + "' defined twice");
  }
  const Json* sig = doc_.find("signature");
  const Json* outs = sig ? sig->find("outputs") : nullptr;
  std::vector<std::pair<std::string, std::string>> sorted;  // tensor, signature key
  if (outs && outs->is_object() && !outs->members().empty()) {
    for (const auto& m : outs->members()) {
      const Json* tn = m.second.find("name");
      if (!tn || !tn->is_string()) return Status::Error(path_ + ": signature output '" + m.first + "' has no name");
      sorted.emplace_back(tn->as_string(), m.first);
    }
  } else {
    // No signature: the outputs are the non-constant nodes nothing reads, named by node.
    std::set<std::string> read;
    for (const Json& n : nodes->items())
      for (const std::string& i : node_inputs(n)) read.insert(i.substr(0, i.find(':')));
    for (const Json& n : nodes->items()) {
      const std::string& nm = n.find("name")->as_string();
      const std::string& op = n.find("op")->as_string();
      if (!read.count(nm) && op != "Const" && op != "Placeholder") sorted.emplace_back(nm, nm);
    }
    if (sorted.empty()) return Status::Error(path_ + ": no signature.outputs and no unread node to use as output");
  }
  // Converted in order of tensor name, so the op order does not depend on JSON member order.
  std::sort(sorted.begin(), sorted.end());
  for (const auto& o : sorted) {
    Sym* s;
    MTC_TRY(get_sym(o.first, 0, &s));
    if (s->is_const) return Status::Error(path_ + ": output '" + o.second + "' is a constant");
    std::string key = o.second;
    if (key.empty() || key.find_first_of(" \t\r\n") != std::string::npos)
      return Status::Error(path_ + ": signature output name '" + key + "' is empty or contains whitespace");
    if (key.size() > 2 && key.compare(key.size() - 2, 2, ":0") == 0) key.resize(key.size() - 2);
    std::string tn = o.first;
    if (tn.size() > 2 && tn.compare(tn.size() - 2, 2, ":0") == 0) tn.resize(tn.size() - 2);
    for (const nn::GraphIo& prev : g_.outputs)
      if (prev.value == s->value)
        return Status::Error(path_ + ": outputs '" + prev.name + "' and '" + key + "' are the same tensor");
    g_.outputs.push_back(nn::GraphIo{s->value, key, tn});
  }
  if (g_.inputs.size() != 1) return Status::Errorf("%s: expected exactly one input placeholder, found %zu", path_.c_str(), g_.inputs.size());
  return Status::Ok();
}

// The fused activation a standalone activation op becomes; None for any other op.
Activation activation_of(OpType t) {
  switch (t) {
    case OpType::Relu: return Activation::Relu;
    case OpType::Relu6: return Activation::Relu6;
    case OpType::Sigmoid: return Activation::Sigmoid;
    case OpType::Tanh: return Activation::Tanh;
    case OpType::Prelu: return Activation::Prelu;
    default: return Activation::None;
  }
}

bool conv_like(OpType t) {
  return t == OpType::Conv2D || t == OpType::DepthwiseConv2D || t == OpType::Conv2DTranspose || t == OpType::MatMul;
}

Status Converter::fuse() {
  auto readers = [&](int v) {
    int n = 0;
    for (const OpDesc& o : g_.ops)
      for (int i : o.in) n += i == v;
    for (const nn::GraphIo& io : g_.outputs) n += io.value == v ? 1000 : 0;  // outputs pin values
    return n;
  };
  auto producer = [&](int v) -> int {
    for (size_t k = 0; k < g_.ops.size(); ++k)
      if (g_.ops[k].out == v) return int(k);
    return -1;
  };
  bool changed = true;
  while (changed) {
    changed = false;
    for (size_t k = 0; k < g_.ops.size() && !changed; ++k) {
      OpDesc& op = g_.ops[k];
      // (a) zero Pad of H/W only, read only by convolutions -> their padding.
      if (op.type == OpType::Pad && op.pads.size() == 8 && op.pads[0] == 0 && op.pads[1] == 0 && op.pads[6] == 0 &&
          op.pads[7] == 0) {
        std::vector<size_t> users;
        bool ok = readers(op.out) < 1000;
        for (size_t j = 0; j < g_.ops.size() && ok; ++j)
          for (int i : g_.ops[j].in)
            if (i == op.out) {
              if (g_.ops[j].type != OpType::Conv2D && g_.ops[j].type != OpType::DepthwiseConv2D) ok = false;
              users.push_back(j);
            }
        if (ok && !users.empty()) {
          for (size_t j : users) {
            OpDesc& u = g_.ops[j];
            u.in[0] = op.in[0];
            u.pad[0] += op.pads[2];
            u.pad[2] += op.pads[3];
            u.pad[1] += op.pads[4];
            u.pad[3] += op.pads[5];
          }
          g_.ops.erase(g_.ops.begin() + long(k));
          changed = true;
          continue;
        }
      }
      // (b) per-channel constant Add after a conv-like op -> bias.
      if (op.type == OpType::Add && !op.c.empty()) {
        const int p = producer(op.in[0]);
        if (p >= 0 && conv_like(g_.ops[p].type) && g_.ops[p].act == Activation::None && readers(op.in[0]) == 1) {
          OpDesc& cv = g_.ops[p];
          const int cout = g_.values[cv.out].back();
          const ConstT& c = tensors_[op.c];
          if (c.numel() == size_t(cout) && c.shape.back() == cout) {
            ConstT b;
            b.shape = {cout};
            b.f = c.f;
            if (!cv.b.empty())
              for (int ch = 0; ch < cout; ++ch) b.f[ch] = tensors_[cv.b].f[ch] + c.f[ch];
            cv.b = add_tensor(cv.b.empty() && c.shape.size() == 1 ? op.c : cv.node + "/fused_bias", b);
            cv.out = op.out;
            g_.ops.erase(g_.ops.begin() + long(k));
            changed = true;
            continue;
          }
        }
      }
      // (c) activation after a conv-like op, or (d) after Add/Mul/AddN (residual blocks) ->
      // fused activation of that producer.
      const Activation fused = activation_of(op.type);
      if (fused != Activation::None) {
        const int p = producer(op.in[0]);
        if (p >= 0 && g_.ops[p].act == Activation::None && readers(op.in[0]) == 1 &&
            (conv_like(g_.ops[p].type) || g_.ops[p].type == OpType::Add || g_.ops[p].type == OpType::Mul ||
             g_.ops[p].type == OpType::AddN)) {
          OpDesc& e = g_.ops[p];
          e.act = fused;
          e.alpha = op.alpha;
          e.out = op.out;
          g_.ops.erase(g_.ops.begin() + long(k));
          changed = true;
          continue;
        }
      }
    }
  }
  // Renumber values densely in order of definition (inputs first), drop unused ones.
  std::vector<int> map(g_.values.size(), -1);
  std::vector<std::vector<int>> vals;
  auto def = [&](int v) {
    if (map[v] < 0) {
      map[v] = int(vals.size());
      vals.push_back(g_.values[v]);
    }
  };
  for (const nn::GraphIo& io : g_.inputs) def(io.value);
  for (const OpDesc& o : g_.ops) def(o.out);
  for (OpDesc& o : g_.ops) {
    for (int& i : o.in) {
      if (map[i] < 0) return Status::Error(path_ + ": internal error: op '" + o.node + "' reads an undefined value");
      i = map[i];
    }
    o.out = map[o.out];
  }
  for (nn::GraphIo& io : g_.inputs) io.value = map[io.value];
  for (nn::GraphIo& io : g_.outputs) io.value = map[io.value];
  g_.values = vals;
  // Re-check every op after fusion (same code as the loader).
  for (OpDesc& o : g_.ops) {
    std::vector<const std::vector<int>*> ins;
    for (int v : o.in) ins.push_back(&g_.values[v]);
    nn::OpTensorShapes ts{tshape(o.w), tshape(o.b), tshape(o.alpha), tshape(o.c)};
    std::vector<int> shape = g_.values[o.out];
    Status s = nn::infer_shape(o, ins, ts, &shape);
    if (!s.ok()) return s.prepend(path_ + ": after fusion");
  }
  return Status::Ok();
}

bool exact_f16(const std::vector<float>& v) {
  for (float x : v) {
    const float y = half_to_float(float_to_half(x));
    if (std::memcmp(&x, &y, 4) != 0) return false;
  }
  return true;
}

Status Converter::run(const std::string& out_path, std::string* summary) {
  JsonLimits lim;
  lim.max_bytes = 256u << 20;
  MTC_TRY(Json::parse_file(path_, &doc_, lim));
  if (const Json* fmt = doc_.find("format"))
    if (fmt->is_string() && fmt->as_string() != "graph-model")
      return Status::Error(path_ + ": format is '" + fmt->as_string() + "', expected 'graph-model'");
  MTC_TRY(load_weights());
  MTC_TRY(build_graph());
  MTC_TRY(fuse());
  std::string src = path_;
  const size_t slash = src.rfind('/');
  if (slash != std::string::npos) src = src.substr(slash + 1);
  g_.source = src;
  ContainerWriter w("NET");
  std::set<std::string> written;
  size_t n16 = 0, n32 = 0;
  for (const OpDesc& o : g_.ops)
    for (const std::string* t : {&o.w, &o.b, &o.alpha, &o.c}) {
      if (t->empty() || written.count(*t)) continue;
      written.insert(*t);
      const ConstT& c = tensors_[*t];
      if (f16_ && exact_f16(c.f)) {
        std::vector<uint16_t> h(c.f.size());
        for (size_t i = 0; i < h.size(); ++i) h[i] = float_to_half(c.f[i]);
        MTC_TRY(w.add(*t, DType::F16, c.shape, h.data(), h.size() * 2));
        ++n16;
      } else {
        MTC_TRY(w.add(*t, DType::F32, c.shape, c.f.data(), c.f.size() * 4));
        ++n32;
      }
    }
  w.set_metadata(nn::format_graph(g_));
  MTC_TRY(w.write_file(out_path));
  if (summary) {
    char buf[256];
    std::snprintf(buf, sizeof buf, "%zu ops, %zu values, %zu tensors (%zu f16, %zu f32)", g_.ops.size(),
                  g_.values.size(), n16 + n32, n16, n32);
    *summary = buf;
  }
  return Status::Ok();
}

}  // namespace

Status convert_tfjs(const std::string& json_path, bool f16, const std::string& out_path, std::string* summary) {
  Converter c(json_path, f16);
  return c.run(out_path, summary);
}

}  // namespace nn
}  // namespace mtc
