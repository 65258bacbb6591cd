// Built only when the emulator library is not part of this build (see CMakeLists.txt).
#include "cli_util.hpp"
#include "commands.hpp"

namespace aosat::cli {

int cmd_emulate(int, char**) {
  return failure("emulate", "this build has no emulator library (emulator/ sources missing)");
}

}  // namespace aosat::cli
