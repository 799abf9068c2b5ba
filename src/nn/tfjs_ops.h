// nn/tfjs_ops.h — the op table of the TFJS importer (nn/tfjs_import.h): one conversion function
// per TensorFlow op name, looked up by name (a registry in the manner of ncnn's layer table).
// A conversion turns one graph node, whose inputs are already converted, into either a constant
// evaluated at conversion time (shape arithmetic, folded constants) or the value of the op(s) it
// appends to the graph of nn/graph.h. Batch is fixed to 1; tensors are NHWC.
#pragma once
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "core/json.h"
#include "core/status.h"
#include "nn/graph.h"

namespace mtc {
namespace nn {
namespace tfjs {

struct ConstT {  // a constant tensor of the TF graph: float or int data, row-major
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

// What the conversion builds, shared by the importer and the op conversions.
struct ImportState {
  std::string path;                       // the model.json (prefix of every message)
  std::map<std::string, ConstT> weights;  // weightsManifest entries by name
  std::map<std::string, ConstT> tensors;  // float weights referenced by ops, by tensor name
  GraphDesc g;                            // the graph being built
  std::vector<int> signature_input;       // the signature's input shape (one input), for unknown placeholder dims
  std::vector<int64_t> tshape(const std::string& name) const;  // empty when NAME is no tensor
  std::string add_tensor(const std::string& name, const ConstT& c);
  // Appends OP with its output shape (DECLARED, or inferred by nn::infer_shape when empty);
  // VALUE receives the new value's index.
  Status emit(OpDesc op, std::vector<int> declared, int* value);
};

// The node being converted and the checks and attribute readers its conversion uses; every
// error names the file, the node and its op.
struct OpContext {
  ImportState* st;
  const Json& node;
  const std::string& name;  // the node's name
  const std::string& op;    // its TF op type
  std::vector<Sym*> in;     // its converted inputs, in order (none for Const)

  Status err(const std::string& what) const;
  Status need(size_t n) const;                      // exactly N inputs
  Status need_act(size_t i) const;                  // input I is computed, not a constant
  Status need_const(size_t i, bool is_int) const;   // input I is an int / float constant
  std::string weight(size_t i);      // float constant input I as a weight tensor (its name)
  std::string weight_vec(size_t i);  // the same stored 1-D (a per-channel vector)
  Status strides_dil(OpDesc* o) const;  // strides and dilations [1,h,w,1]; NHWC only
  // TF padding (VALID, SAME on input shape X [1,H,W,C], EXPLICIT) as explicit pad=.
  Status padding(OpDesc* o, const std::vector<int>& x) const;
  // fused_ops of _Fused* nodes (BiasAdd, then Relu / Relu6 / Prelu / Sigmoid / Tanh), reading
  // inputs from FIRST_ARG on.
  Status fused(OpDesc* o, size_t first_arg);
  const std::vector<int>& act_value(size_t i) const;  // shape of computed input I
};

// Converts the node of CTX into R.
using OpConvert = Status (*)(OpContext& ctx, Sym& r);
// The conversion of TF op OP; nullptr when mtc does not support it.
OpConvert find_op(const std::string& op);
// The supported op names, comma-separated in table order.
const std::string& supported_ops();

}  // namespace tfjs
}  // namespace nn
}  // namespace mtc
