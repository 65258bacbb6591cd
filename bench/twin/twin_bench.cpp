// twin_bench: the twin engine on the LAMMPS peer scene of ../shared/bench/lammps (README there):
// closed box [0, 0.1] x [0, 0.1] x [0, 0.2] m with six walls of the grain contact law, one
// material (3000 kg/m^3, friction 0.5), initial state from a LAMMPS data file, and either
//   hooke:  linear spring-dashpot k_n = 40 N/m, k_t = 2/7 k_n, e_n = 0.8, dt = 1.5e-5 s
//   hertz:  Hertz-Mindlin E = 1.6e5 Pa, nu = 0.25, e_n = 0.8, dt = 3e-5 s
// in a field of 1e-3 m/s^2 at the floor:
//   rotframe: spin about an axis parallel to x through (y, z) = (0.05, 0.30) m (LAMMPS
//             force_rotframe.lmp), centrifugal + Coriolis; the engine's axis passes through the
//             body origin, so the box is shifted by (0, -0.05, -0.30) m.
//   gravity:  a uniform 1e-3 m/s^2 along -z (EngineDef::uniform_acceleration_B_m_s2), no spin.
// Differences from LAMMPS kept on purpose (the twin's own model): damping from e_n per pair
// (LAMMPS hooke uses a constant gamma_n), rolling and twisting friction off to match the peer.
// Timing: one untimed step (neighbour build, like LAMMPS's setup), then N timed steps.
// Prints one line: "RESULT key=value ..."; peak RSS from getrusage.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <memory>
#include <string>
#include <vector>

#include "aosat/twin/checkpoint.hpp"
#include "aosat/twin/engine.hpp"
#include "aosat/twin/lammps_data.hpp"

using namespace aosat::twin;

namespace {

int usage() {
  std::fprintf(
      stderr,
      "usage: twin_bench --data FILE --model hooke|hertz --force gravity|rotframe "
      "--steps N [--threads T] [--skin F | --skin-m M] [--settle-out FILE --settle-steps N]\n"
      "  --skin: Verlet skin as a fraction of the smallest radius (EngineDef default)\n"
      "  --skin-m: Verlet skin in metres (LAMMPS's neighbor skin, for a run at equal skin)\n"
      "  --sort-cell M: sort the grains spatially on cells of M metres first (0: file order)\n"
      "  --settle-out: instead of timing, settle the grains (restitution 0.1, field x100 for "
      "40%% of the steps, then x30, x10, x3, x1) and write a LAMMPS data file of the "
      "jammed bed\n");
  return 2;
}

struct Args {
  std::string data, model = "hooke", force = "rotframe", settle_out;
  long steps = 1000, settle_steps = 0;
  int threads = 1;
  double skin_over_min_radius = EngineDef{}.skin_over_min_radius;
  double skin_m = 0.0;         // > 0: the skin in metres (overrides skin_over_min_radius)
  bool sort = true;            // grains in spatial order (GrainSample::sort_spatially)
  double sort_cell_m = 0.004;  // about two mean grain diameters
};

EngineDef peer_def(const Args& a, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                   double field_scale) {
  EngineDef def;
  MaterialDef m;
  m.name = "peer";
  m.density_kg_m3 = 3000;
  m.e_n = 0.8;
  m.e_t = 0.8;
  m.mu_s = 0.5;
  m.mu_r = 0;
  m.mu_t = 0;
  m.youngs_modulus_pa = 1.6e5;
  m.poisson_ratio = 0.25;
  def.materials = {m};
  def.contact.rolling = false;
  def.contact.twisting = false;
  def.contact.cohesion = false;
  def.contact.k_t_over_k_n = 2.0 / 7.0;
  if (a.model == "hooke") {
    def.contact.law = NormalLaw::linear;
    def.contact.k_n_n_per_m = 40.0;
    def.contact.dt_s = 1.5e-5;
  } else {
    def.contact.law = NormalLaw::hertz;
    def.contact.dt_s = 3e-5;
    // Work-around: the engine (twin-core) sizes its stability limit from the linear k_n even for
    // the Hertz law (1000 N/m default: t_c = 8.8e-5 s for 1 mm pairs, refusing the peer's 3e-5 s).
    // 40 N/m keeps its limit at 4.4e-5 s; k_n is not used by the Hertz force.
    def.contact.k_n_n_per_m = 40.0;
    def.contact.hertz_reference_speed_m_s = 0.01;
  }
  auto plane = [&](const char* name, Eigen::Vector3d p, Eigen::Vector3d n) {
    PlaneWallDef w;
    w.name = name;
    w.point_B = p;
    w.normal_B = n;
    def.planes.push_back(w);
  };
  plane("floor", lo, Eigen::Vector3d::UnitZ());
  plane("lid", hi, -Eigen::Vector3d::UnitZ());
  plane("x-", lo, Eigen::Vector3d::UnitX());
  plane("x+", hi, -Eigen::Vector3d::UnitX());
  plane("y-", lo, Eigen::Vector3d::UnitY());
  plane("y+", hi, -Eigen::Vector3d::UnitY());
  if (a.force == "rotframe") {
    // floor 0.30 m from the axis, omega so that it sees 1e-3 m/s^2
    const double omega = std::sqrt(field_scale * 1.0e-3 / 0.30);
    def.spin = SpinStateSeries::constant(Eigen::Vector3d(omega, 0, 0));
  } else {
    def.uniform_acceleration_B_m_s2 = Eigen::Vector3d(0, 0, -field_scale * 1.0e-3);
  }
  def.skin_over_min_radius = a.skin_over_min_radius;
  def.threads = a.threads;
  return def;
}

// Settling field, as a multiple of the benchmark's 1e-3 m/s^2: the 4 cm bed falls in about
// 0.9 s and hits at under 0.1 m/s, so the k_n = 40 N/m contacts of the largest grains overlap by
// about a tenth of their radius at impact and 0.3 % at rest. Settling restitution 0.1: the bed
// loses its energy in a few collisions (the timed runs then use the peer's 0.8 on a bed at rest).
constexpr double kSettleFieldScale = 100.0;
constexpr double kSettleRestitution = 0.1;

long peak_rss_kib() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss;
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    auto next = [&]() -> const char* { return i + 1 < argc ? argv[++i] : nullptr; };
    const std::string k = argv[i];
    const char* v = nullptr;
    if (k == "-h" || k == "--help") return usage();
    if (!(v = next())) return usage();
    if (k == "--data")
      a.data = v;
    else if (k == "--model")
      a.model = v;
    else if (k == "--force")
      a.force = v;
    else if (k == "--steps")
      a.steps = std::atol(v);
    else if (k == "--threads")
      a.threads = std::atoi(v);
    else if (k == "--sort-cell")
      a.sort_cell_m = std::atof(v), a.sort = a.sort_cell_m > 0;
    else if (k == "--skin")
      a.skin_over_min_radius = std::atof(v);
    else if (k == "--skin-m")
      a.skin_m = std::atof(v);
    else if (k == "--settle-out")
      a.settle_out = v;
    else if (k == "--settle-steps")
      a.settle_steps = std::atol(v);
    else
      return usage();
  }
  if (a.data.empty() || (a.model != "hooke" && a.model != "hertz") ||
      (a.force != "gravity" && a.force != "rotframe") || a.steps < 1 || a.threads < 1 ||
      a.skin_m < 0.0)
    return usage();
  try {
    auto d = read_lammps_data(a.data);
    GrainSample g = std::move(d.grains);
    // Box of in.chamber: [0, 0.1] x [0, 0.1] x [0, 0.2]; the axis frame puts the spin axis at
    // the origin: shift by (0, -0.05, -z_floor_from_axis).
    const double r_floor = a.force == "rotframe" ? 0.30 : 0.0;
    const Eigen::Vector3d shift(0, -0.05, -r_floor);
    const Eigen::Vector3d lo = Eigen::Vector3d(0, 0, 0) + shift;
    const Eigen::Vector3d hi = Eigen::Vector3d(0.1, 0.1, 0.2) + shift;
    g.translate(shift);
    if (a.sort) g.sort_spatially(a.sort_cell_m);
    const double r_min = *std::min_element(g.radius_m.begin(), g.radius_m.end());
    // The engine's skin is skin_over_min_radius x the smallest radius.
    if (a.skin_m > 0.0) a.skin_over_min_radius = a.skin_m / r_min;
    const bool settle = !a.settle_out.empty();
    EngineDef def = peer_def(a, lo, hi, settle ? kSettleFieldScale : 1.0);
    if (settle) def.materials[0].e_n = def.materials[0].e_t = kSettleRestitution;
    def.min_radius_m = r_min;
    def.max_radius_m = *std::max_element(g.radius_m.begin(), g.radius_m.end());
    Engine e(def);
    e.add_grains(grain_defs_of(g));

    if (settle) {
      // Compact in a field kSettleFieldScale x the benchmark's, then unload in steps down to the
      // benchmark field (x30, x10, x3, x1: a sudden drop lets the compressed contacts spring the
      // bed apart), and keep the jammed bed as a LAMMPS data file for both codes.
      const long compaction_steps = a.settle_steps * 4 / 10;
      e.step(static_cast<std::uint64_t>(compaction_steps));
      std::printf("COMPACTED contacts_per_grain=%.2f\n",
                  2.0 * double(e.stats().touching_pairs) / double(e.grain_count()));
      std::unique_ptr<Engine> current;
      Engine* last = &e;
      for (const double scale : {30.0, 10.0, 3.0, 1.0}) {
        EngineDef stage = peer_def(a, lo, hi, scale);
        stage.materials[0].e_n = stage.materials[0].e_t = kSettleRestitution;
        stage.min_radius_m = def.min_radius_m;
        stage.max_radius_m = def.max_radius_m;
        auto next = std::make_unique<Engine>(stage);
        next->add_grains(grain_defs_of(grains_of(*last)));
        next->step(static_cast<std::uint64_t>((a.settle_steps - compaction_steps) / 4));
        std::printf("UNLOADED field_x=%.0f contacts_per_grain=%.2f\n", scale,
                    2.0 * double(next->stats().touching_pairs) / double(next->grain_count()));
        current = std::move(next);
        last = current.get();
      }
      Engine& e2 = *current;
      auto out = grains_of(e2, g.id);
      out.translate(-shift);
      double v2 = 0;
      for (const auto& v : out.velocity_B_m_s) v2 += v.squaredNorm();
      write_lammps_data(a.settle_out, out, Eigen::Vector3d(-0.001, -0.001, -0.001),
                        Eigen::Vector3d(0.101, 0.101, 0.201));
      std::printf(
          "SETTLED grains=%zu rms_speed_m_s=%.3e top_m=%.4f contacts=%zu contacts_per_grain=%.2f\n",
          out.size(), std::sqrt(v2 / double(out.size())), out.upper_B_m().z(),
          e2.stats().touching_pairs, 2.0 * double(e2.stats().touching_pairs) / double(out.size()));
      return 0;
    }

    e.step(1);  // untimed: first neighbour build (LAMMPS times it in setup, outside the loop)
    const auto t0 = std::chrono::steady_clock::now();
    e.step(static_cast<std::uint64_t>(a.steps));
    const double loop_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double ps = double(g.size()) * double(a.steps) / loop_s;
    std::printf(
        "RESULT grains=%zu steps=%ld threads=%d loop_s=%.4f psteps_per_s=%.4e rss_kib=%ld "
        "skin_m=%.4e contacts=%zu candidates=%zu rebuilds=%llu kick_s=%.3f pair_s=%.3f "
        "wall_s=%.3f neighbour_s=%.3f state_hash=%016llx\n",
        g.size(), a.steps, a.threads, loop_s, ps, peak_rss_kib(),
        def.skin_over_min_radius * def.min_radius_m, e.stats().touching_pairs,
        e.stats().candidate_pairs, static_cast<unsigned long long>(e.stats().neighbour_rebuilds),
        e.stats().kick_drift_s, e.stats().pair_s, e.stats().wall_s, e.stats().neighbour_s,
        static_cast<unsigned long long>(e.state_hash()));
    return 0;
  } catch (const std::exception& ex) {
    std::fprintf(stderr, "twin_bench: %s\n", ex.what());
    return 1;
  }
}
