// weights_tool: converts third-party assets into mtc's container files.
//   weights_tool convert MODEL.json -o OUT.mtcnet [--dtype f16|f32]   TFJS graph model -> .mtcnet
//   weights_tool inspect FILE                                         op list and tensor table
//   weights_tool emit-c FILE -o OUT.c --symbol NAME                   the file as a const C array
//   weights_tool build-body ... -o models/body.mtcmodel              the open total-body model
// Each subcommand lives in weights_tool/<name>.cpp and registers in weights_tool/tool.h.
#include <cstdio>
#include <cstring>

#include "tool.h"

int main(int argc, char** argv) {
  if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "help")) {
    std::printf("usage: weights_tool COMMAND [options]\ncommands:\n");
    for (const wt::Command& c : wt::commands()) std::printf("  %-12s %s\n", c.name, c.summary);
    return argc < 2 ? 2 : 0;
  }
  for (const wt::Command& c : wt::commands())
    if (!std::strcmp(argv[1], c.name)) return c.run(argc - 1, argv + 1);
  std::fprintf(stderr, "weights_tool: unknown command '%s'\n", argv[1]);
  return 2;
}
