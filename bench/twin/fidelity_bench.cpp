// fidelity_bench: cost and error of the twin's fidelity knobs (docs/twin_fidelity.md) on one
// physical sample: 2000 grains of 1-10 mm (d^-3, 57 g of regolith) settled at 0.25 RPM in a
// 4 x 4 cm box at the chamber floor (softened linear contacts, k_n = 0.1 N/m at scale 1).
// Each row applies knobs, settles the bed (settle_bed: mean speed < 1e-3 sqrt(g d), fastest grain
// < 1e-2 sqrt(g d), held 5 s) and reports grains, dt, steps, wall time, grain-steps, settling
// time, bed height and packing fraction, as means over four pours with their scatter; errors
// are against the first (finest) row.
// Usage: fidelity_bench [OUT.txt]
#include <algorithm>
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

std::string scene(const Row& r, int seed) {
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
seed = %d
physical_count = 2000
region_min_m = [-0.02, -0.02, -0.16]
region_max_m = [0.02, 0.02, -0.11]
[fidelity]
keep_diameter_min_m = %.6g
coarse_grain_factor = %.6g
stiffness_scale = %.6g
)",
                seed, r.keep_min_m, r.coarse, r.stiffness);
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
  // Each row is settled from kSeeds different random gases: one pour is one realisation, and the
  // scatter between pours (the +- columns, one standard deviation) is what a knob's change must
  // exceed to be an error rather than chance.
  constexpr int kSeeds = 4;
  std::string table;
  char line[512];
  std::snprintf(line, sizeof line, "%-30s %6s %9s %9s %8s %10s %8s %14s %14s %7s %7s\n", "knobs",
                "grains", "dt_s", "steps", "wall_s", "grain-stp", "settle_s", "h_mm", "phi", "dphi",
                "dh_%");
  table += line;
  double phi0 = 0, h0 = 0;
  for (std::size_t k = 0; k < rows.size(); ++k) {
    double steps = 0, wall = 0, grain_steps = 0, settle = 0, h = 0, h2 = 0, phi = 0, phi2 = 0;
    std::size_t grains = 0;
    double dt = 0;
    bool all_settled = true;
    for (int seed = 11; seed < 11 + kSeeds; ++seed) {
      const Scene s = parse_scene(scene(rows[k], seed), "fidelity.toml");
      GeneratorReport gen;
      const GrainSample g = build_grains(s, &gen);
      Engine e = build_engine(s, g);
      SettleCriteria c;
      c.hold_s = 5.0;
      c.max_time_s = 400.0;
      c.check_every_s = 0.5;
      const auto t0 = std::chrono::steady_clock::now();
      const auto rep = settle_bed(e, s.box_min_B_m, s.box_max_B_m, c);
      wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      grains = e.grain_count();
      dt = e.dt_s();
      steps += double(e.step_count());
      grain_steps += double(e.grain_count()) * double(e.step_count());
      settle += rep.settled_at_s;
      all_settled = all_settled && rep.settled;
      h += rep.bed_height_m * 1e3;
      h2 += rep.bed_height_m * 1e3 * rep.bed_height_m * 1e3;
      phi += rep.packing_fraction;
      phi2 += rep.packing_fraction * rep.packing_fraction;
    }
    const double n = kSeeds;
    const auto sd = [n](double sum, double sum2) {
      return std::sqrt(std::max(0.0, (sum2 - sum * sum / n) / (n - 1.0)));
    };
    const double h_mean = h / n, phi_mean = phi / n;
    if (k == 0) {
      phi0 = phi_mean;
      h0 = h_mean;
    }
    char h_txt[32], phi_txt[32];
    std::snprintf(h_txt, sizeof h_txt, "%.2f+-%.2f", h_mean, sd(h, h2));
    std::snprintf(phi_txt, sizeof phi_txt, "%.3f+-%.3f", phi_mean, sd(phi, phi2));
    std::snprintf(
        line, sizeof line, "%-30s %6zu %9.3e %9.0f %8.2f %10.3e %8.1f%s %14s %14s %7.3f %7.1f\n",
        rows[k].name, grains, dt, steps / n, wall / n, grain_steps / n, settle / n,
        all_settled ? "" : "*", h_txt, phi_txt, phi_mean - phi0, 100 * (h_mean - h0) / h0);
    table += line;
    std::fputs(line, stdout);
    std::fflush(stdout);
  }
  table +=
      "# means over 4 pours (seeds 11-14), +- one standard deviation between pours; steps, wall_s, "
      "grain-stp and settle_s per pour; dphi, dh_% against the first row's means\n"
      "# * = a pour not settled within 400 s; physical sample: 2000 grains, 1-10 mm, mass kept "
      "by the knobs\n";
  if (argc > 1) {
    if (FILE* f = std::fopen(argv[1], "w")) {
      std::fputs(table.c_str(), f);
      std::fclose(f);
    }
  }
  return 0;
}
