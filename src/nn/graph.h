// nn/graph.h — the op graph of a .mtcnet file: its in-memory form, its text form (stored as the
// container's metadata) and shape inference. Shared by weights_tool (which writes it) and
// nn::Net (which reads, validates and plans it).
//
// Tensors: float32, batch 1, NHWC for rank-4 values ([1, H, W, C]); rank 2 for dense layers
// ([1, N]); rank 3 for SSD heads ([1, anchors, fields]). Units are whatever the net uses
// (inputs here are [0,1] RGB floats; see nn/preprocess.h).
//
// ================================ GRAPH TEXT (graph version 1) =================================
// The container metadata is UTF-8 text, one record per line, fields separated by one space,
// every field "key=value". The first field of a line names the record type. Lines in order:
//
//   mtcnet_graph=1                          graph format version (readers refuse newer)
//   source=<text>                           where it was converted from (informational)
//   value=<id> shape=<d0>,<d1>,...          every activation value, ids 0..n-1 in order
//   input=<id> name=<placeholder name>      graph inputs (the caller fills these)
//   output=<id> name=<signature name> node=<tensor name in the source graph>
//   op=<Type> out=<id> in=<id>[,<id>...] [attributes] node=<source node name>
//
// Ops are listed in execution order; every op reads only inputs and values written by earlier
// ops. Weight operands name container tensors (float32 or float16, converted to float32 at
// load). Attributes (absent = the default in brackets):
//   w=<tensor> b=<tensor> alpha=<tensor> c=<tensor>   weights, bias [none], PReLU slopes, constant
//   k=<kh>,<kw>  s=<sh>,<sw>  d=<dh>,<dw> [1,1]       kernel, stride, dilation
//   pad=<top>,<left>,<bottom>,<right> [0,0,0,0]       explicit zero padding (SAME already resolved)
//   act=none|relu|relu6|prelu|sigmoid|tanh [none]     fused activation after the bias (conv-like
//                                                     ops, Add/Mul/AddN; prelu slopes: alpha=)
//   pads=<before0>,<after0>,<before1>,...             Pad: per dimension of the input
//   axes=<a>,...  axis=<a>  block=<n>                 Mean / Concat / DepthToSpace
//   align_corners=0|1 half_pixel=0|1 [0]              ResizeBilinear (output size from out value)
// Op types and their tensors (shapes checked at load; "x" is in[0]):
//   Conv2D           w [kh,kw,Cin,Cout] (HWIO), b [Cout], alpha [Cout] when act=prelu
//   DepthwiseConv2D  w [kh,kw,Cin,M], out C = Cin*M, b/alpha [Cin*M]
//   Conv2DTranspose  w [kh,kw,Cout,Cin] (TF Conv2DBackpropInput filter), b [Cout]; pad = the
//                    forward conv's padding; out shape from its value
//   MatMul           x [1,K], w [K,N], b [N]
//   Add, Mul         in=a,b (same shape) or in=a c=<tensor> (c broadcast: [1], [C] or a's shape)
//   AddN             in=a,b,... same shapes
//   Relu Relu6 Sigmoid Tanh; Prelu with alpha [C]
//   MaxPool          k, s, pad (padded cells ignored)
//   Pad              pads (zero padding, any dimension)
//   ResizeBilinear   TF semantics of align_corners / half_pixel_centers
//   Reshape          same element count; out shape from its value
//   Mean             axes (of x), out shape from its value (keep_dims or not)
//   Concat           axis of the output
//   DepthToSpace     block (TF DCR order, NHWC)
// ================================================================================================
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "core/status.h"
#include "nn/kernels.h"

namespace mtc {
namespace nn {

constexpr int kGraphVersion = 1;
constexpr int kMaxValueRank = 6;

enum class OpType {
  Conv2D,
  DepthwiseConv2D,
  Conv2DTranspose,
  MatMul,
  Add,
  Mul,
  AddN,
  Relu,
  Relu6,
  Sigmoid,
  Tanh,
  Prelu,
  MaxPool,
  Pad,
  ResizeBilinear,
  Reshape,
  Mean,
  Concat,
  DepthToSpace,
};
const char* op_type_name(OpType t);
bool op_type_from_name(const std::string& s, OpType* out);
const char* activation_name(Activation a);
bool activation_from_name(const std::string& s, Activation* out);

struct OpDesc {
  OpType type = OpType::Add;
  std::string node;          // source node name, for messages
  std::vector<int> in;       // value ids
  int out = -1;              // value id
  std::string w, b, alpha, c;  // container tensor names ("" = none)
  int k[2] = {1, 1}, s[2] = {1, 1}, d[2] = {1, 1};
  int pad[4] = {0, 0, 0, 0};  // top, left, bottom, right
  Activation act = Activation::None;
  std::vector<int> pads;      // Pad
  std::vector<int> axes;      // Mean
  int axis = 0;               // Concat
  int block = 0;              // DepthToSpace
  bool align_corners = false, half_pixel = false;
};

struct GraphIo {
  int value = -1;
  std::string name;  // input: placeholder name; output: signature name
  std::string node;  // output: source tensor name
};

struct GraphDesc {
  std::string source;
  std::vector<std::vector<int>> values;  // shape of each value id
  std::vector<GraphIo> inputs, outputs;
  std::vector<OpDesc> ops;
};

std::string format_graph(const GraphDesc& g);
// LABEL (the file) names the place in messages: "<label>: graph line 12: ...".
Status parse_graph(const std::string& text, const std::string& label, GraphDesc* out);

// Shapes of the weight tensors an op names (empty vector = the tensor is absent).
struct OpTensorShapes {
  std::vector<int64_t> w, b, alpha, c;
};

// Computes the output shape of OP from its input shapes and weight shapes, checking every
// constraint (ranks, channel counts, tensor shapes: "tensor 'w' has shape [..], expected [..]").
// Ops whose output size is an attribute of the value (Reshape, ResizeBilinear, Conv2DTranspose,
// Mean) take it from *out on entry (declared) and check it for consistency.
Status infer_shape(const OpDesc& op, const std::vector<const std::vector<int>*>& in,
                   const OpTensorShapes& t, std::vector<int>* out);

std::string dims_to_string(const std::vector<int>& d);  // "[1,2,3]"
bool element_count(const std::vector<int>& d, uint64_t* out);  // false on overflow / negative

}  // namespace nn
}  // namespace mtc
