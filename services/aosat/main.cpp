// `aosat`: one executable, one subcommand per job (emulate, ingest, info, and twin / reconstruct
// when those modules are built). Each subcommand parses its own options and prints --help.
#include <cstring>
#include <iostream>
#include <string>

#include "cli_util.hpp"
#include "commands.hpp"

namespace {

const char* kUsage = R"(usage: aosat COMMAND [options]       (aosat COMMAND --help for each)

AOSAT+ ground segment: decode the S-band downlink of the spinning CubeSat laboratory into HDF5
pass products and a SQLite catalogue.

commands:
  emulate       emulate a pass: CADU stream to a file or over TCP (spacecraft side)
  ingest        decode a CADU stream (file or tcp://HOST:PORT) into a pass product
  info          summarize a pass product (counts per APID, losses, time coverage)
  experiments   list the experiments of a pass (product or catalogue) and their commands
  plot          draw a twin run of an experiment against its telemetry into a PNG
  check         run the anomaly checks on a pass product (writes /anomalies)
  anomalies     list the anomalies of a pass or catalogue, or acknowledge one
  report        write the static HTML report of a pass product (page + PNG figures)
)"
#ifdef AOSAT_HAVE_TWIN
                     R"(  twin          run the DEM twin of the chamber on a scene
)"
#endif
#ifdef AOSAT_HAVE_FIT
                     R"(  fit           fit the twin's material parameters to passes (mpirun -n K)
)"
#endif
#ifdef AOSAT_HAVE_PLAYBACK
                     R"(  replay        republish a stored pass on DDS (speed, range, pause, seek)
)"
#endif
#ifdef AOSAT_HAVE_RECONSTRUCT
                     R"(  reconstruct   reconstruct spin state and grain tracks from a product
)"
#endif
                     R"(
options:
  -h, --help    this text
  --version     print the version

exit status: 0 ok, 1 failure (unreadable input, I/O error), 2 bad usage
)";

}  // namespace

int main(int argc, char** argv) {
  using namespace aosat::cli;
  if (argc < 2) {
    std::cerr << kUsage;
    return kExitUsage;
  }
  const std::string command = argv[1];
  // Each subcommand sees argv[0] = its own name.
  const int sub_argc = argc - 1;
  char** sub_argv = argv + 1;
  if (command == "-h" || command == "--help" || command == "help") {
    std::cout << kUsage;
    return kExitOk;
  }
  if (command == "--version") {
    std::cout << "aosat " << AOSAT_VERSION << "\n";
    return kExitOk;
  }
  if (command == "emulate") return cmd_emulate(sub_argc, sub_argv);
  if (command == "ingest") return cmd_ingest(sub_argc, sub_argv);
  if (command == "info") return cmd_info(sub_argc, sub_argv);
  if (command == "experiments") return cmd_experiments(sub_argc, sub_argv);
  if (command == "plot") return cmd_plot(sub_argc, sub_argv);
  if (command == "check") return cmd_check(sub_argc, sub_argv, AOSAT_VERSION);
  if (command == "anomalies") return cmd_anomalies(sub_argc, sub_argv);
  if (command == "report") return cmd_report(sub_argc, sub_argv);
#ifdef AOSAT_HAVE_TWIN
  if (command == "twin") return cmd_twin(sub_argc, sub_argv);
#endif
#ifdef AOSAT_HAVE_FIT
  if (command == "fit") return cmd_fit(sub_argc, sub_argv, AOSAT_VERSION);
#endif
#ifdef AOSAT_HAVE_PLAYBACK
  if (command == "replay") return cmd_replay(sub_argc, sub_argv);
#endif
#ifdef AOSAT_HAVE_RECONSTRUCT
  if (command == "reconstruct") return cmd_reconstruct(sub_argc, sub_argv);
#endif
  std::cerr << "aosat: unknown command '" << command << "'\n(run 'aosat --help' for usage)\n";
  return kExitUsage;
}
