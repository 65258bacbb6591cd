// `aosat twin --pass PASS.h5 --experiment ID [--preset NAME] [--materials FILE] ...`: replays one
// experiment of a pass product in the DEM twin on the pass's own clock and writes the matched
// product into the pass (/twin/<ID>/<run>; docs/twin_replay.md). Wiring of aosat_replay.
#include <cmath>
#include <cstdlib>
#include <iomanip>
#include <iostream>
#include <string>

#include "aosat/replay/replay.hpp"
#include "cli_util.hpp"
#include "commands.hpp"

namespace aosat::cli {
namespace {

const char* kUsage = R"(usage: aosat twin --pass PASS.h5 --experiment ID [options]

Replays one experiment of a reconstructed pass product in the DEM twin, on the pass's own TAI
clock: spin from /reconstruct/spin, the plate driven by the measured PEN position, the bed from
the bed library (made on first use) trimmed to the laser bed height at the experiment start.
Every observable is sampled at the telemetry's own sample times and written beside it into the
pass product, /twin/<ID>/<run> (docs/twin_replay.md, docs/products.md "Twin runs").

options:
  --pass FILE         the pass product (finished, reconstructed), required
  --experiment ID     experiment id (see 'aosat experiments PASS.h5'), required
  --preset NAME       preview | standard | science (default preview)
  --materials FILE    TOML with [[material]] "regolith" and "wall" (default: configs/replay.toml)
  --bed-library DIR   settled beds (default $AOSAT_BED_LIBRARY, else ~/.cache/aosat/beds)
  --run NAME          name of the run in the product (default "default"; replaces a run of the
                      same name)
  --ensemble N        replays on N different beds (default: the preset's)
  --region-half-width M  the region around the plate axis, half its width in m (default: the
                      preset's; the plate, 10 mm in radius, must fit)
  --seed N            bed seed of the first replay (default 1)
  --bed FILE          replay on this settled-bed checkpoint instead of a library bed (e.g. the
                      one a rehearsal ran: truth.json twin.bed_checkpoint); with --ensemble 1
  --trajectory FILE   also write the first replay's H5MD trajectory to FILE (grain positions and
                      velocities, the plate's force and extension), linked from the run as
                      /twin/<ID>/<run>/trajectory; its /parameters twin_t0_tai_ns and time_scale
                      put frame time tau at TAI twin_t0_tai_ns + time_scale * tau
                      (docs/twin_replay.md "One clock")
  --frame-every S     twin time between trajectory frames, s (default 1; the first and the last
                      step are always written)
  --threads N         OpenMP threads
  --quiet             no progress on stderr
  -h, --help          this text

exit status: 0 done, 1 failure (missing /reconstruct, unknown experiment, ...), 2 bad usage
)";

int usage_error(const std::string& m) {
  std::cerr << "aosat twin: " << m << "\n(run 'aosat twin --help' for usage)\n";
  return 2;
}

bool parse_u64(const char* s, std::uint64_t& out) {
  char* end = nullptr;
  const unsigned long long v = std::strtoull(s, &end, 10);
  if (end == s || *end != '\0' || s[0] == '-') return false;
  out = v;
  return true;
}

}  // namespace

int cmd_twin_replay(int argc, char** argv, const char* version) {
  replay::ReplayOptions o;
  bool have_id = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> const char* { return i + 1 < argc ? argv[++i] : nullptr; };
    if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      return 0;
    } else if (a == "--quiet") {
      o.quiet = true;
    } else if (a == "--pass" || a == "--materials" || a == "--bed-library" || a == "--run" ||
               a == "--preset" || a == "--trajectory" || a == "--bed") {
      const char* v = value();
      if (!v) return usage_error(a + " needs a value");
      if (a == "--pass") o.pass_h5 = v;
      if (a == "--materials") o.materials_file = v;
      if (a == "--bed-library") o.bed_library = v;
      if (a == "--run") o.run_name = v;
      if (a == "--preset") o.preset = v;
      if (a == "--trajectory") o.trajectory_out = v;
      if (a == "--bed") o.bed_checkpoint = v;
    } else if (a == "--region-half-width") {
      const char* v = value();
      char* end = nullptr;
      const double w = v ? std::strtod(v, &end) : 0.0;
      if (!v || end == v || *end != '\0' || !(w > 0.0) || w > 0.2)
        return usage_error("--region-half-width needs metres in (0, 0.2]");
      o.region_half_width_m = w;
    } else if (a == "--frame-every") {
      const char* v = value();
      char* end = nullptr;
      const double s = v ? std::strtod(v, &end) : 0.0;
      if (!v || end == v || *end != '\0' || !(s > 0.0) || !std::isfinite(s))
        return usage_error("--frame-every needs seconds > 0");
      o.trajectory_frame_every_s = s;
    } else if (a == "--experiment" || a == "--ensemble" || a == "--seed" || a == "--threads") {
      const char* v = value();
      std::uint64_t n = 0;
      if (!v || !parse_u64(v, n)) return usage_error(a + " needs a whole number");
      if (a == "--experiment") {
        if (n > 65535) return usage_error("--experiment: ids are 16-bit (ICD EVENT EXPERIMENT)");
        o.experiment_id = std::uint32_t(n);
        have_id = true;
      }
      if (a == "--ensemble") {
        if (n < 1 || n > 64) return usage_error("--ensemble needs 1..64");
        o.ensemble = int(n);
      }
      if (a == "--seed") o.seed = n;
      if (a == "--threads") {
        if (n < 1 || n > 1024) return usage_error("--threads needs 1..1024");
        o.threads = int(n);
      }
    } else {
      return usage_error("unknown option '" + a + "'");
    }
  }
  if (o.pass_h5.empty()) return usage_error("--pass PASS.h5 is required");
  if (!have_id) return usage_error("--experiment ID is required");
  if (o.bed_library.empty()) o.bed_library = default_bed_library();
  o.software_version = std::string("aosat ") + version;
  try {
    const replay::ReplayReport r = replay::replay_experiment(o, std::cerr);
    std::cout << "experiment " << r.run.experiment_id << " replayed (" << r.run.preset << ", "
              << r.run.grains << " grains, " << r.run.steps << " steps of " << r.run.dt_s
              << " s, ensemble " << r.run.ensemble_size << ", " << std::fixed
              << std::setprecision(1) << r.run.wall_time_s << " s, " << std::setprecision(1)
              << (r.run.wall_time_s > 0
                      ? 100.0 * (r.run.wall_time_s - r.run.engine_wall_time_s) / r.run.wall_time_s
                      : 0.0)
              << " % outside the engine)\n"
              << std::defaultfloat;
    std::cout << "residuals (observed - twin):\n";
    for (const auto& s : r.residuals)
      std::cout << "  " << std::left << std::setw(14) << s.name << std::right << " points "
                << s.points << ", gaps " << s.gaps << ", rms " << s.rms_residual << " " << s.unit
                << ", chi2/dof " << s.chi2_per_dof << "\n";
    std::cout << "written: " << o.pass_h5.string() << " /twin/" << r.run.experiment_id << "/"
              << r.run.run_name << "; figure: aosat plot " << o.pass_h5.string() << " --experiment "
              << r.run.experiment_id << " --out FIG.png\n";
    if (!o.trajectory_out.empty()) std::cout << "trajectory: " << o.trajectory_out.string() << "\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "aosat twin: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace aosat::cli
