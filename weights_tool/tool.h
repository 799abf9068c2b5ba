// weights_tool/tool.h — subcommand registry (same pattern as src/app/commands.h).
#pragma once
#include <vector>

namespace wt {
struct Command {
  const char* name;
  const char* summary;
  int (*run)(int argc, char** argv);
};
inline std::vector<Command>& commands() {
  static std::vector<Command> list;
  return list;
}
struct Registrar {
  Registrar(const char* name, const char* summary, int (*run)(int, char**)) {
    commands().push_back(Command{name, summary, run});
  }
};
}  // namespace wt
