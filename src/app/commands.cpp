#include "app/commands.h"

namespace mtc {
namespace app {
std::vector<Command>& commands() {
  static std::vector<Command> list;
  return list;
}
}  // namespace app
}  // namespace mtc
