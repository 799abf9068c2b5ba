// nn/tfjs_import.h — TFJS graph model -> .mtcnet, the core of `weights_tool convert`.
//
// Reads a TensorFlow.js graph model (model.json: modelTopology.node + weightsManifest; the .bin
// shards named by the manifest, next to the json) and writes one .mtcnet container (kind "NET\0",
// core/container.h) whose metadata is the op graph in the text form of nn/graph.h.
//
// What the conversion does, in order:
//  1. Loads every weight of the manifest (float32, int32, or float32 stored as float16 through
//     "quantization": {"dtype": "float16"}); other quantizations are refused by name.
//  2. Walks the nodes reachable from the signature outputs, batch fixed to 1. Constants and
//     shape-only ops (Shape, StridedSlice, Pack, Reshape/Add/Mul of constants) are evaluated
//     here; Identity is dropped; TF's SAME padding is resolved into explicit pad=.
//  3. Fusion: a zero Pad of H/W feeding only convolutions becomes their padding; a per-channel
//     constant Add after a conv/matmul becomes (part of) its bias; Relu/Relu6/Sigmoid/Tanh/Prelu
//     after a conv/matmul becomes its fused activation — each only when the intermediate value
//     has no other reader.
//  4. Writes weights (f16 when --dtype f16 and every value is exactly representable, which is
//     the case for the TFJS float16 weights; otherwise f32) in order of first use.
// Each supported TF op is one entry of the op table (nn/tfjs_ops.h); an op we do not support
// stops the conversion with its type, its node's name and the list of supported ops.
#pragma once
#include <string>

#include "core/status.h"

namespace mtc {
namespace nn {

// Converts JSON_PATH (+ its shards) into OUT_PATH. F16: store weights as float16 when exact.
// SUMMARY (optional) receives "N ops, N values, N tensors (...)". OUTPUTS (optional, comma-
// separated tensor names): convert the graph up to these tensors instead of the signature's
// outputs, each output named by its tensor (a net whose decoding the graph does with ops mtc
// does not run, such as MoveNet MultiPose's top-k and gathers, is converted up to its heads and
// decoded in C++).
Status convert_tfjs(const std::string& json_path, bool f16, const std::string& out_path, std::string* summary,
                    const std::string& outputs = std::string());

}  // namespace nn
}  // namespace mtc
