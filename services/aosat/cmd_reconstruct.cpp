// `aosat reconstruct PRODUCT.h5`: the reconstruction of a finished pass product (spin-state
// smoother, grain tracks per camera, laser bed profiles, the science of each experiment), written
// into the same file under /reconstruct (docs/reconstruct.md). Wiring only: the product is read
// through products::PassReader, the work is aosat::reconstruction::reconstruct_pass (the code
// aosat-reconstructd runs too), and the results go back through products/.
#include <cstdio>
#include <string>

#include "aosat/geometry/geometry.hpp"
#include "aosat/reconstruction/pass_reconstruction.hpp"
#include "cli_util.hpp"
#include "commands.hpp"

namespace aosat::cli {
namespace {
constexpr const char* kCmd = "reconstruct";
}  // namespace

int cmd_reconstruct(int argc, char** argv) {
  std::string path, geometry_file;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      std::printf(
          "usage: aosat reconstruct PRODUCT.h5 [--geometry FILE]\n"
          "Reconstructs the spin state (MEKF + RTS smoother over both IMUs, ADCS and SPIN_CMD),\n"
          "grain tracks per camera, laser bed profiles and the science of each experiment\n"
          "(penetration, bead impact crater, settling) from a finished pass product, and writes\n"
          "them under /reconstruct in the same file (replacing an earlier run). A pass without\n"
          "IMU and ADCS samples gets tracks and profiles; what needs the spin state is skipped\n"
          "and marked so. --geometry: the laboratory (configs/geometry.toml form; default the\n"
          "nominal one of ICD 5). Layout: docs/reconstruct.md.\n");
      return kExitOk;
    }
    if (a == "--geometry") {
      if (i + 1 >= argc) return usage_error(kCmd, "--geometry needs a file");
      geometry_file = argv[++i];
      continue;
    }
    if (!a.empty() && a[0] == '-') return usage_error(kCmd, "unknown option " + a);
    if (!path.empty()) return usage_error(kCmd, "one product at a time");
    path = a;
  }
  if (path.empty()) return usage_error(kCmd, "missing PRODUCT.h5");
  geometry::Laboratory lab;
  try {
    lab = geometry_file.empty() ? geometry::nominal_laboratory()
                                : geometry::load_laboratory(geometry_file);
  } catch (const std::exception& e) {
    return failure(kCmd, e.what());
  }
  try {
    const auto data = reconstruction::read_pass(path);
    const auto r =
        reconstruction::reconstruct_pass(data, lab, "aosat reconstruct (aosat_reconstruct)");
    for (const auto& w : r.warnings) std::fprintf(stderr, "aosat reconstruct: %s\n", w.c_str());
    reconstruction::write_reconstruction(path, r);
    std::printf("aosat reconstruct: %s: %s\n", path.c_str(), r.summary_line().c_str());
    for (const auto& x : r.science)
      std::printf("aosat reconstruct: experiment %u (%s): %s\n", x.experiment_id,
                  x.kind_name.c_str(), x.summary.c_str());
  } catch (const std::exception& e) {
    return failure(kCmd, path + ": " + e.what());
  }
  return kExitOk;
}

}  // namespace aosat::cli
