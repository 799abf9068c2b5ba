// nn/tfjs_import.cpp — TFJS graph model -> .mtcnet (see nn/tfjs_import.h for what it does): the
// weights, the walk over the graph (each node converted by its entry of the op table,
// nn/tfjs_ops.h), the fusions and the file.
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
#include "nn/tfjs_ops.h"

namespace mtc {
namespace nn {

namespace {

using tfjs::ConstT;
using tfjs::Sym;

constexpr uint64_t kMaxWeightBytes = 1ull << 30;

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
  Converter(std::string json_path, bool f16, std::string outputs) : f16_(f16), outputs_(std::move(outputs)) {
    st_.path = std::move(json_path);
  }
  Status run(const std::string& out_path, std::string* summary);

 private:
  Status load_weights();
  Status build_graph();
  Status convert_node(const std::string& name, int depth);  // through the op table (nn/tfjs_ops.h)
  Status get_sym(const std::string& tensor, int depth, Sym** out);
  Status fuse();

  tfjs::ImportState st_;  // path, weights, tensors and the graph being built
  bool f16_;
  std::string outputs_;  // comma-separated tensor names; empty: the signature's outputs
  Json doc_;
  std::map<std::string, const Json*> nodes_;   // node by name
  std::map<std::string, Sym> syms_;            // converted nodes by name
  std::set<std::string> visiting_;
};

Status Converter::load_weights() {
  const Json* man = doc_.find("weightsManifest");
  if (!man || !man->is_array()) return Status::Error(st_.path + ": no weightsManifest array");
  std::string dir = st_.path;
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
      return Status::Error(st_.path + ": weightsManifest entry without paths/weights arrays");
    for (const Json& p : paths->items()) {
      if (!p.is_string() || p.as_string().empty() || p.as_string()[0] == '/' ||
          p.as_string().find("..") != std::string::npos)
        return Status::Error(st_.path + ": weight shard path '" + p.as_string() + "' is not a plain relative file name");
      std::vector<uint8_t> shard;
      MTC_TRY(read_file(dir + "/" + p.as_string(), kMaxWeightBytes, &shard));
      if (data.size() + shard.size() > kMaxWeightBytes) return Status::Error(st_.path + ": weight shards too large");
      data.insert(data.end(), shard.begin(), shard.end());
    }
    for (const Json& w : ws->items()) {
      Spec s;
      const Json* nm = w.find("name");
      const Json* dt = w.find("dtype");
      const Json* sh = w.find("shape");
      if (!nm || !nm->is_string() || !dt || !dt->is_string() || !sh || !sh->is_array())
        return Status::Error(st_.path + ": weight entry without name/dtype/shape");
      s.name = nm->as_string();
      s.dtype = dt->as_string();
      for (const Json& d : sh->items()) {
        int64_t v;
        if (!d.as_int64(&v) || v < 0 || v > (1 << 28))
          return Status::Error(st_.path + ": weight '" + s.name + "' has a bad dimension");
        s.shape.push_back(v);
      }
      if (const Json* q = w.find("quantization")) {
        const Json* qd = q->find("dtype");
        s.qdtype = qd && qd->is_string() ? qd->as_string() : "?";
        if (s.qdtype != "float16")
          return Status::Error(st_.path + ": weight '" + s.name + "' uses quantization dtype '" + s.qdtype +
                               "'; only float16 is supported");
      }
      specs.push_back(s);
    }
  }
  uint64_t off = 0;
  for (const Spec& s : specs) {
    uint64_t n = 1;
    for (int64_t d : s.shape)
      if (!checked_mul(n, uint64_t(d), &n)) return Status::Error(st_.path + ": weight '" + s.name + "' size overflows");
    uint64_t esize;
    if (!s.qdtype.empty()) esize = 2;
    else if (s.dtype == "float32" || s.dtype == "int32") esize = 4;
    else return Status::Error(st_.path + ": weight '" + s.name + "' has unsupported dtype '" + s.dtype + "'");
    uint64_t bytes = 0, end = 0;
    if (!checked_mul(n, esize, &bytes) || !checked_add(off, bytes, &end) || end > data.size())
      return Status::Errorf("%s: weight '%s' needs bytes [%llu, %llu) but the shards hold only %zu bytes", st_.path.c_str(),
                            s.name.c_str(), (unsigned long long)off, (unsigned long long)(off + bytes), data.size());
    ConstT c;
    c.shape = s.shape;
    const uint8_t* p = data.data() + off;
    if (s.dtype == "int32") {
      if (!s.qdtype.empty()) return Status::Error(st_.path + ": weight '" + s.name + "': quantized int32 is not supported");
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
      } else if (n > 0) {  // a zero-sized weight has no data (memcpy from null is undefined)
        std::memcpy(c.f.data(), p, n * 4);
      }
    } else {
      return Status::Error(st_.path + ": weight '" + s.name + "' has unsupported dtype '" + s.dtype + "'");
    }
    off = end;
    if (!st_.weights.emplace(s.name, std::move(c)).second)
      return Status::Error(st_.path + ": weight '" + s.name + "' listed twice");
  }
  if (off != data.size())
    return Status::Errorf("%s: the manifest describes %llu bytes but the shards hold %zu", st_.path.c_str(),
                          (unsigned long long)off, data.size());
  return Status::Ok();
}

std::vector<std::string> node_inputs(const Json& node) {
  std::vector<std::string> r;
  if (const Json* in = node.find("input"))
    for (const Json& v : in->items())
      if (v.is_string() && !v.as_string().empty() && v.as_string()[0] != '^') r.push_back(v.as_string());
  return r;
}

Status Converter::get_sym(const std::string& tensor, int depth, Sym** out) {
  std::string name = tensor;
  const size_t colon = name.find(':');
  if (colon != std::string::npos) {
    if (name.substr(colon) != ":0")
      return Status::Error(st_.path + ": tensor '" + tensor + "': only the first output of a node is supported");
    name = name.substr(0, colon);
  }
  MTC_TRY(convert_node(name, depth + 1));
  *out = &syms_[name];
  return Status::Ok();
}

Status Converter::convert_node(const std::string& name, int depth) {
  if (syms_.count(name)) return Status::Ok();
  if (depth > 10000) return Status::Error(st_.path + ": graph too deep");
  auto it = nodes_.find(name);
  if (it == nodes_.end()) return Status::Error(st_.path + ": tensor '" + name + "' is not produced by any node");
  if (visiting_.count(name)) return Status::Error(st_.path + ": node '" + name + "' is part of a cycle");
  visiting_.insert(name);
  const Json& node = *it->second;
  const std::string op = node.find("op") ? node.find("op")->as_string() : "";
  std::vector<Sym*> in;
  if (op != "Const")
    for (const std::string& i : node_inputs(node)) {
      Sym* s;
      MTC_TRY(get_sym(i, depth, &s));
      in.push_back(s);
    }
  const tfjs::OpConvert convert = tfjs::find_op(op);
  if (!convert)
    return Status::Error(st_.path + ": unsupported op '" + op + "' (node '" + name + "'); mtc supports " +
                         tfjs::supported_ops());
  tfjs::OpContext ctx{&st_, node, name, op, std::move(in)};
  Sym r;
  MTC_TRY(convert(ctx, r));
  visiting_.erase(name);
  syms_[name] = std::move(r);
  return Status::Ok();
}

Status Converter::build_graph() {
  const Json* topo = doc_.find("modelTopology");
  const Json* nodes = topo ? topo->find("node") : nullptr;
  if (!nodes || !nodes->is_array()) return Status::Error(st_.path + ": no modelTopology.node array");
  for (const Json& n : nodes->items()) {
    const Json* nm = n.find("name");
    const Json* op = n.find("op");
    if (!nm || !nm->is_string() || !op || !op->is_string()) return Status::Error(st_.path + ": node without name/op");
    if (nm->as_string().empty() || nm->as_string().find_first_of(" \t\r\n") != std::string::npos)
      return Status::Error(st_.path + ": node name '" + nm->as_string() + "' is empty or contains whitespace");
    if (!nodes_.emplace(nm->as_string(), &n).second)
      return Status::Error(st_.path + ": node '" + nm->as_string() + "' defined twice");
  }
  const Json* sig = doc_.find("signature");
  const Json* outs = sig ? sig->find("outputs") : nullptr;
  const Json* ins = sig ? sig->find("inputs") : nullptr;
  if (ins && ins->is_object() && ins->members().size() == 1) {
    const Json* ts = ins->members()[0].second.find("tensorShape");
    const Json* dims = ts ? ts->find("dim") : nullptr;
    if (dims && dims->is_array())
      for (const Json& d : dims->items()) {
        const Json* sz = d.find("size");
        int64_t v = -1;
        st_.signature_input.push_back(sz && sz->as_int64(&v) && v > 0 && v <= (1 << 16) ? int(v) : -1);
      }
  }
  std::vector<std::pair<std::string, std::string>> sorted;  // tensor, signature key
  if (!outputs_.empty()) {
    size_t a = 0;
    while (a <= outputs_.size()) {
      const size_t b = std::min(outputs_.find(',', a), outputs_.size());
      const std::string t = outputs_.substr(a, b - a);
      if (t.empty()) return Status::Error(st_.path + ": empty name in the output list '" + outputs_ + "'");
      if (!nodes_.count(t.substr(0, t.find(':')))) return Status::Error(st_.path + ": no node '" + t + "' for an output");
      sorted.emplace_back(t, t);
      a = b + 1;
    }
  } else if (outs && outs->is_object() && !outs->members().empty()) {
    for (const auto& m : outs->members()) {
      const Json* tn = m.second.find("name");
      if (!tn || !tn->is_string()) return Status::Error(st_.path + ": signature output '" + m.first + "' has no name");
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
    if (sorted.empty()) return Status::Error(st_.path + ": no signature.outputs and no unread node to use as output");
  }
  // Converted in order of tensor name, so the op order does not depend on JSON member order.
  std::sort(sorted.begin(), sorted.end());
  for (const auto& o : sorted) {
    Sym* s;
    MTC_TRY(get_sym(o.first, 0, &s));
    if (s->is_const) return Status::Error(st_.path + ": output '" + o.second + "' is a constant");
    std::string key = o.second;
    if (key.empty() || key.find_first_of(" \t\r\n") != std::string::npos)
      return Status::Error(st_.path + ": signature output name '" + key + "' is empty or contains whitespace");
    if (key.size() > 2 && key.compare(key.size() - 2, 2, ":0") == 0) key.resize(key.size() - 2);
    std::string tn = o.first;
    if (tn.size() > 2 && tn.compare(tn.size() - 2, 2, ":0") == 0) tn.resize(tn.size() - 2);
    for (const nn::GraphIo& prev : st_.g.outputs)
      if (prev.value == s->value)
        return Status::Error(st_.path + ": outputs '" + prev.name + "' and '" + key + "' are the same tensor");
    st_.g.outputs.push_back(nn::GraphIo{s->value, key, tn});
  }
  if (st_.g.inputs.size() != 1) return Status::Errorf("%s: expected exactly one input placeholder, found %zu", st_.path.c_str(), st_.g.inputs.size());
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
    for (const OpDesc& o : st_.g.ops)
      for (int i : o.in) n += i == v;
    for (const nn::GraphIo& io : st_.g.outputs) n += io.value == v ? 1000 : 0;  // outputs pin values
    return n;
  };
  auto producer = [&](int v) -> int {
    for (size_t k = 0; k < st_.g.ops.size(); ++k)
      if (st_.g.ops[k].out == v) return int(k);
    return -1;
  };
  bool changed = true;
  while (changed) {
    changed = false;
    for (size_t k = 0; k < st_.g.ops.size() && !changed; ++k) {
      OpDesc& op = st_.g.ops[k];
      // (a) zero Pad of H/W only, read only by convolutions -> their padding.
      if (op.type == OpType::Pad && op.pads.size() == 8 && op.pads[0] == 0 && op.pads[1] == 0 && op.pads[6] == 0 &&
          op.pads[7] == 0) {
        std::vector<size_t> users;
        bool ok = readers(op.out) < 1000;
        for (size_t j = 0; j < st_.g.ops.size() && ok; ++j)
          for (int i : st_.g.ops[j].in)
            if (i == op.out) {
              if (st_.g.ops[j].type != OpType::Conv2D && st_.g.ops[j].type != OpType::DepthwiseConv2D) ok = false;
              users.push_back(j);
            }
        if (ok && !users.empty()) {
          for (size_t j : users) {
            OpDesc& u = st_.g.ops[j];
            u.in[0] = op.in[0];
            u.pad[0] += op.pads[2];
            u.pad[2] += op.pads[3];
            u.pad[1] += op.pads[4];
            u.pad[3] += op.pads[5];
          }
          st_.g.ops.erase(st_.g.ops.begin() + long(k));
          changed = true;
          continue;
        }
      }
      // (b) per-channel constant Add after a conv-like op -> bias.
      if (op.type == OpType::Add && !op.c.empty()) {
        const int p = producer(op.in[0]);
        if (p >= 0 && conv_like(st_.g.ops[p].type) && st_.g.ops[p].act == Activation::None && readers(op.in[0]) == 1) {
          OpDesc& cv = st_.g.ops[p];
          const int cout = st_.g.values[cv.out].back();
          const ConstT& c = st_.tensors[op.c];
          if (c.numel() == size_t(cout) && c.shape.back() == cout) {
            ConstT b;
            b.shape = {cout};
            b.f = c.f;
            if (!cv.b.empty())
              for (int ch = 0; ch < cout; ++ch) b.f[ch] = st_.tensors[cv.b].f[ch] + c.f[ch];
            cv.b = st_.add_tensor(cv.b.empty() && c.shape.size() == 1 ? op.c : cv.node + "/fused_bias", b);
            cv.out = op.out;
            st_.g.ops.erase(st_.g.ops.begin() + long(k));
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
        if (p >= 0 && st_.g.ops[p].act == Activation::None && readers(op.in[0]) == 1 &&
            (conv_like(st_.g.ops[p].type) || st_.g.ops[p].type == OpType::Add || st_.g.ops[p].type == OpType::Mul ||
             st_.g.ops[p].type == OpType::AddN)) {
          OpDesc& e = st_.g.ops[p];
          e.act = fused;
          e.alpha = op.alpha;
          e.out = op.out;
          st_.g.ops.erase(st_.g.ops.begin() + long(k));
          changed = true;
          continue;
        }
      }
    }
  }
  // Renumber values densely in order of definition (inputs first), drop unused ones.
  std::vector<int> map(st_.g.values.size(), -1);
  std::vector<std::vector<int>> vals;
  auto def = [&](int v) {
    if (map[v] < 0) {
      map[v] = int(vals.size());
      vals.push_back(st_.g.values[v]);
    }
  };
  for (const nn::GraphIo& io : st_.g.inputs) def(io.value);
  for (const OpDesc& o : st_.g.ops) def(o.out);
  for (OpDesc& o : st_.g.ops) {
    for (int& i : o.in) {
      if (map[i] < 0) return Status::Error(st_.path + ": internal error: op '" + o.node + "' reads an undefined value");
      i = map[i];
    }
    o.out = map[o.out];
  }
  for (nn::GraphIo& io : st_.g.inputs) io.value = map[io.value];
  for (nn::GraphIo& io : st_.g.outputs) io.value = map[io.value];
  st_.g.values = vals;
  // Re-check every op after fusion (same code as the loader).
  for (OpDesc& o : st_.g.ops) {
    std::vector<const std::vector<int>*> ins;
    for (int v : o.in) ins.push_back(&st_.g.values[v]);
    nn::OpTensorShapes ts{st_.tshape(o.w), st_.tshape(o.b), st_.tshape(o.alpha), st_.tshape(o.c)};
    std::vector<int> shape = st_.g.values[o.out];
    Status s = nn::infer_shape(o, ins, ts, &shape);
    if (!s.ok()) return s.prepend(st_.path + ": after fusion");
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
  MTC_TRY(Json::parse_file(st_.path, &doc_, lim));
  if (const Json* fmt = doc_.find("format"))
    if (fmt->is_string() && fmt->as_string() != "graph-model")
      return Status::Error(st_.path + ": format is '" + fmt->as_string() + "', expected 'graph-model'");
  MTC_TRY(load_weights());
  MTC_TRY(build_graph());
  MTC_TRY(fuse());
  std::string src = st_.path;
  const size_t slash = src.rfind('/');
  if (slash != std::string::npos) src = src.substr(slash + 1);
  st_.g.source = src;
  ContainerWriter w("NET");
  std::set<std::string> written;
  size_t n16 = 0, n32 = 0;
  for (const OpDesc& o : st_.g.ops)
    for (const std::string* t : {&o.w, &o.b, &o.alpha, &o.c}) {
      if (t->empty() || written.count(*t)) continue;
      written.insert(*t);
      const ConstT& c = st_.tensors[*t];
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
  w.set_metadata(nn::format_graph(st_.g));
  MTC_TRY(w.write_file(out_path));
  if (summary) {
    char buf[256];
    std::snprintf(buf, sizeof buf, "%zu ops, %zu values, %zu tensors (%zu f16, %zu f32)", st_.g.ops.size(),
                  st_.g.values.size(), n16 + n32, n16, n32);
    *summary = buf;
  }
  return Status::Ok();
}

}  // namespace

Status convert_tfjs(const std::string& json_path, bool f16, const std::string& out_path, std::string* summary,
                    const std::string& outputs) {
  Converter c(json_path, f16, outputs);
  return c.run(out_path, summary);
}

}  // namespace nn
}  // namespace mtc
