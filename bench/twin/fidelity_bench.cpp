// fidelity_bench: cost and error of the twin's fidelity knobs (docs/twin_fidelity.md) on one
// physical sample: 2000 grains of 1-10 mm (d^-3, 57 g of regolith) settled at 0.25 RPM in a
// 4 x 4 cm box at the chamber floor (softened linear contacts, k_n = 0.1 N/m at scale 1).
// Each row applies knobs, settles the bed (settle_bed: mean speed < 1e-3 sqrt(g d), fastest grain
// < 1e-2 sqrt(g d), held 5 s) and reports grains, dt, steps, wall time, grain-steps, settling
// time, bed height and packing fraction; errors are against the first (finest) row.
// Usage: fidelity_bench [OUT.txt]
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "aosat/twin/grain_generator.hpp"
#include "aosat/twin/scene_config.hpp"

using namespace aosat::twin;

namespace {
struct Row {
  const char* name;
  double keep_min_m, coarse, stiffness;
};

std::string scene(const Row& r) {
  char buf[2048];
  std::snprintf(buf, sizeof buf, R"([scene]
name = "fidelity"
threads = 1
[[material]]
name = "regolith"
e_n = 0.3
e_t = 0.5
mu_s = 0.6
mu_r = 0.2
mu_t = 0.1
[contact]
law = "linear"
k_n_n_per_m = 0.1
dt_factor = 20.0
[walls]
box_min_m = [-0.02, -0.02, -0.16]
box_max_m = [0.02, 0.02, -0.08]
[spin]
rpm = 0.25
[grains]
source = "gas"
velocity_rms_m_s = 0.0
seed = 11
physical_count = 2000
region_min_m = [-0.02, -0.02, -0.16]
region_max_m = [0.02, 0.02, -0.11]
[fidelity]
keep_diameter_min_m = %.6g
coarse_grain_factor = %.6g
stiffness_scale = %.6g
)",
                r.keep_min_m, r.coarse, r.stiffness);
  return buf;
}
}  // namespace

int main(int argc, char** argv) {
  const std::vector<Row> rows = {
      {"reference: keep >= 2 mm", 0.002, 1.0, 1.0},
      {"keep >= 3 mm", 0.003, 1.0, 1.0},
      {"keep >= 4 mm", 0.004, 1.0, 1.0},
      {"keep >= 2 mm, coarse x1.5", 0.002, 1.5, 1.0},
      {"keep >= 2 mm, stiffness x0.25", 0.002, 1.0, 0.25},
      {"keep >= 2 mm, stiffness x4", 0.002, 1.0, 4.0},
  };
  std::string table;
  char line[512];
  std::snprintf(line, sizeof line, "%-30s %6s %9s %8s %8s %10s %8s %7s %7s %7s %7s\n", "knobs",
                "grains", "dt_s", "steps", "wall_s", "grain-stp", "settle_s", "h_mm", "phi", "dphi",
                "dh_%");
  table += line;
  double phi0 = 0, h0 = 0;
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const Scene s = parse_scene(scene(rows[k]), "fidelity.toml");
    GeneratorReport gen;
    const GrainSample g = build_grains(s, &gen);
    Engine e = build_engine(s, g);
    SettleCriteria c;
    c.hold_s = 5.0;
    c.max_time_s = 400.0;
    c.check_every_s = 0.5;
    const auto t0 = std::chrono::steady_clock::now();
    const auto rep = settle_bed(e, s.box_min_B_m, s.box_max_B_m, c);
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (k == 0) {
      phi0 = rep.packing_fraction;
      h0 = rep.bed_height_m;
    }
    std::snprintf(
        line, sizeof line, "%-30s %6zu %9.3e %8llu %8.2f %10.3e %8.1f%s %7.2f %7.3f %7.3f %7.1f\n",
        rows[k].name, e.grain_count(), e.dt_s(), static_cast<unsigned long long>(e.step_count()),
        wall, double(e.grain_count()) * double(e.step_count()), rep.settled_at_s,
        rep.settled ? "" : "*", rep.bed_height_m * 1e3, rep.packing_fraction,
        rep.packing_fraction - phi0, 100 * (rep.bed_height_m - h0) / h0);
    table += line;
    std::fputs(line, stdout);
    std::fflush(stdout);
  }
  table +=
      "# * = not settled within 400 s; physical sample: 2000 grains, 1-10 mm, mass kept by the "
      "knobs\n";
  if (argc > 1) {
    if (FILE* f = std::fopen(argv[1], "w")) {
      std::fputs(table.c_str(), f);
      std::fclose(f);
    }
  }
  return 0;
}
