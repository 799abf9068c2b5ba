// weights_tool inspect FILE — prints a container's header, its tensor table and, for a .mtcnet,
// the op graph (one line per op: type, output value and shape, inputs, weights, attributes).
#include <cstdio>
#include <string>

#include "core/container.h"
#include "nn/graph.h"
#include "tool.h"

using namespace mtc;

namespace {

int run_inspect(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: weights_tool inspect FILE\n");
    return 2;
  }
  Container c;
  Status s = Container::open_file(argv[1], &c);
  if (!s.ok()) {
    std::fprintf(stderr, "weights_tool inspect: %s\n", s.message().c_str());
    return 1;
  }
  std::printf("%s: kind '%s', version %u, %zu tensors, %zu bytes of metadata\n", argv[1], c.kind(), c.version(),
              c.tensors().size(), c.metadata().size());
  uint64_t total = 0;
  std::printf("\ntensors:\n  %-4s %-5s %-18s %10s  %s\n", "#", "dtype", "shape", "bytes", "name");
  for (size_t i = 0; i < c.tensors().size(); ++i) {
    const TensorView& t = c.tensors()[i];
    std::printf("  %-4zu %-5s %-18s %10llu  %s\n", i, dtype_name(t.dtype), t.shape_string().c_str(),
                (unsigned long long)t.byte_size, t.name.c_str());
    total += t.byte_size;
  }
  std::printf("  total %llu bytes\n", (unsigned long long)total);
  if (std::string(c.kind()) != "NET") return 0;
  nn::GraphDesc g;
  s = nn::parse_graph(c.metadata(), c.label(), &g);
  if (!s.ok()) {
    std::fprintf(stderr, "weights_tool inspect: %s\n", s.message().c_str());
    return 1;
  }
  std::printf("\ngraph (source %s): %zu ops, %zu values\n", g.source.c_str(), g.ops.size(), g.values.size());
  for (const nn::GraphIo& io : g.inputs)
    std::printf("  input  v%d %s  %s\n", io.value, nn::dims_to_string(g.values[io.value]).c_str(), io.name.c_str());
  for (const nn::GraphIo& io : g.outputs)
    std::printf("  output v%d %s  %s (node %s)\n", io.value, nn::dims_to_string(g.values[io.value]).c_str(),
                io.name.c_str(), io.node.c_str());
  std::printf("\nops:\n");
  for (size_t i = 0; i < g.ops.size(); ++i) {
    const nn::OpDesc& o = g.ops[i];
    std::string ins;
    for (int v : o.in) ins += (ins.empty() ? "v" : ",v") + std::to_string(v);
    std::string extra;
    if (o.type == nn::OpType::Conv2D || o.type == nn::OpType::DepthwiseConv2D || o.type == nn::OpType::Conv2DTranspose ||
        o.type == nn::OpType::MaxPool)
      extra += " k" + std::to_string(o.k[0]) + "x" + std::to_string(o.k[1]) + " s" + std::to_string(o.s[0]) + " pad " +
               std::to_string(o.pad[0]) + "," + std::to_string(o.pad[1]) + "," + std::to_string(o.pad[2]) + "," +
               std::to_string(o.pad[3]);
    if (o.act != nn::Activation::None) extra += std::string(" +") + nn::activation_name(o.act);
    if (!o.b.empty()) extra += " +bias";
    std::printf("  %-4zu %-16s v%-4d %-18s <- %-12s%s\n", i, nn::op_type_name(o.type), o.out,
                nn::dims_to_string(g.values[o.out]).c_str(), ins.c_str(), extra.c_str());
  }
  return 0;
}

wt::Registrar reg{"inspect", "print a container's tensor table and (for .mtcnet) its op list", &run_inspect};

}  // namespace
