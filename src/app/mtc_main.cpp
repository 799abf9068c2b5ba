// mtc command line: `mtc COMMAND ...`. Each command lives in app/cmd_<name>.cpp and registers in
// app/commands.h.
#include <cstdio>
#include <cstring>

#include "app/commands.h"

int main(int argc, char** argv) {
  if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h") || !std::strcmp(argv[1], "help")) {
    std::fprintf(stdout, "usage: mtc COMMAND [options]\ncommands:\n");
    for (const mtc::app::Command& c : mtc::app::commands()) std::fprintf(stdout, "  %-14s %s\n", c.name, c.summary);
    return argc < 2 ? 2 : 0;
  }
  for (const mtc::app::Command& c : mtc::app::commands())
    if (!std::strcmp(argv[1], c.name)) return c.run(argc - 1, argv + 1);
  std::fprintf(stderr, "mtc: unknown command '%s' (try: mtc help)\n", argv[1]);
  return 2;
}
