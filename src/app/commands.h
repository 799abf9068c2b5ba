// app/commands.h — the registry of `mtc` subcommands. A module adds a command by defining
//   static mtc::app::Registrar reg{"name", "one-line summary", &run_fn};
// in its app/cmd_<name>.cpp; run_fn gets argv with argv[0] == "name" and returns the exit code
// (0 ok, 1 a failure with a message on stderr, 2 a usage error).
#pragma once
#include <vector>

namespace mtc {
namespace app {

struct Command {
  const char* name;
  const char* summary;
  int (*run)(int argc, char** argv);
};

std::vector<Command>& commands();

struct Registrar {
  Registrar(const char* name, const char* summary, int (*run)(int, char**)) {
    commands().push_back(Command{name, summary, run});
  }
};

}  // namespace app
}  // namespace mtc
