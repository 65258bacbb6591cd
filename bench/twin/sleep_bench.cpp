// sleep_bench: where the time of a settled bed pushed at one corner goes, with and without
// sleeping grains (EngineDef::sleep). The scene is the one of tests/twin/sleeping_grains_test.cpp
// (300 grains of 1.0-1.4 mm radius settled in a 3 x 3 cm box under g, the plate pushed 1.5 mm
// into one corner at 1 cm/s); each seed runs awake and asleep back to back in this process, so
// their ratio is measured in the same spell of a shared machine. Reports the push's wall time
// and its phases (EngineStats), the integrated grain-steps and the plate force's RMS difference.
// Usage: twin_sleep_bench [OUT.txt] [SEEDS=3]
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "aosat/twin/engine.hpp"

using namespace aosat::twin;

namespace {

constexpr double kBox_m = 0.030, kG = 9.81, kSettle_s = 0.40, kPushEnd_s = 0.55;

EngineDef box_def(bool sleep) {
  EngineDef def;
  def.threads = 1;
  def.materials[0].e_n = 0.1;
  def.materials[0].mu_s = 0.5;
  def.contact.dt_factor = 20.0;
  def.uniform_acceleration_B_m_s2 = Eigen::Vector3d(0, 0, -kG);
  auto plane = [&](const Eigen::Vector3d& p, const Eigen::Vector3d& n) {
    def.planes.push_back(PlaneWallDef{"", p, n, 0});
  };
  plane({0, 0, 0}, {0, 0, 1});
  plane({0, 0, 0}, {1, 0, 0});
  plane({kBox_m, 0, 0}, {-1, 0, 0});
  plane({0, 0, 0}, {0, 1, 0});
  plane({0, kBox_m, 0}, {0, -1, 0});
  def.plate.enabled = true;
  def.plate.home_centre_B = Eigen::Vector3d(0.005, 0.005, 0.012);
  def.plate.direction_B = Eigen::Vector3d(0, 0, -1);
  def.plate.radius_m = 0.0045;
  def.plate.t_s = {0.0, 0.15, 0.35, kSettle_s, kPushEnd_s};
  def.plate.extension_m = {0.0, 0.0, 0.004, 0.004, 0.0055};
  if (sleep) {
    def.sleep.enabled = true;
    def.sleep.acceleration_m_s2 = 0.2;
    def.sleep.wake_acceleration_m_s2 = 2.0 * kG;
    def.sleep.field_change_m_s2 = 0.2;
    def.sleep.after_s = 0.01;
  }
  return def;
}

std::vector<GrainDef> bed(unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<GrainDef> out;
  for (int layer = 0; layer < 3; ++layer)
    for (int a = 0; a < 10; ++a)
      for (int b = 0; b < 10; ++b) {
        GrainDef g;
        g.radius_m = 0.0010 + 0.0004 * u(rng);
        g.position_B =
            Eigen::Vector3d(0.0015 + 0.003 * a + 0.0002 * (u(rng) - 0.5),
                            0.0015 + 0.003 * b + 0.0002 * (u(rng) - 0.5), 0.0016 + 0.0032 * layer);
        out.push_back(g);
      }
  return out;
}

struct Run {
  double wall_s = 0, kick_s = 0, pair_s = 0, walls_s = 0, neigh_s = 0;
  std::uint64_t integrated = 0, grain_steps = 0;
  std::vector<double> force;
};

Run push(unsigned seed, bool sleep) {
  Engine e(box_def(sleep));
  e.add_grains(bed(seed));
  const double dt = e.dt_s();
  e.step(std::uint64_t(std::llround(kSettle_s / dt)));
  const EngineStats s0 = e.stats();
  const auto n = std::uint64_t(std::llround((kPushEnd_s - kSettle_s) / dt));
  Run r;
  const auto t0 = std::chrono::steady_clock::now();
  const std::uint64_t per = n / 10;
  for (int w = 0; w < 10; ++w) {
    double sum = 0;
    for (std::uint64_t k = 0; k < per; ++k) {
      e.step();
      sum += e.plate_resisting_force_n();
    }
    r.force.push_back(sum / double(per));
  }
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const EngineStats s1 = e.stats();
  r.kick_s = s1.kick_drift_s - s0.kick_drift_s;
  r.pair_s = s1.pair_s - s0.pair_s;
  r.walls_s = s1.wall_s - s0.wall_s;
  r.neigh_s = s1.neighbour_s - s0.neighbour_s;
  r.integrated = s1.integrated_grain_steps - s0.integrated_grain_steps;
  r.grain_steps = 10 * per * e.grain_count();
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  const char* out_path = argc > 1 ? argv[1] : nullptr;
  const int seeds = argc > 2 ? std::atoi(argv[2]) : 3;
  std::string text =
      "# seed  mode    push_wall_s  kick_s   pair_s   walls_s  neigh_s  grain-steps  saved_x  "
      "wall_time_x  force_rms_diff_n\n";
  char line[512];
  for (int s = 1; s <= seeds; ++s) {
    const Run a = push(unsigned(s), false);
    const Run b = push(unsigned(s), true);
    double d = 0;
    for (std::size_t k = 0; k < a.force.size(); ++k) d += std::pow(a.force[k] - b.force[k], 2);
    d = std::sqrt(d / double(a.force.size()));
    for (const Run* r : {&a, &b}) {
      const bool asleep = r == &b;
      std::snprintf(line, sizeof line,
                    "%6d  %-6s  %11.3f  %7.3f  %7.3f  %7.3f  %7.3f  %11llu  %7.1f  %11.2f  %.3g\n",
                    s, asleep ? "sleep" : "awake", r->wall_s, r->kick_s, r->pair_s, r->walls_s,
                    r->neigh_s, static_cast<unsigned long long>(r->integrated),
                    double(r->grain_steps) / double(std::max<std::uint64_t>(1, r->integrated)),
                    a.wall_s / r->wall_s, asleep ? d : 0.0);
      text += line;
      std::fputs(line, stdout);
      std::fflush(stdout);
    }
  }
  if (out_path) {
    if (FILE* f = std::fopen(out_path, "a")) {
      std::fputs(text.c_str(), f);
      std::fclose(f);
    }
  }
  return 0;
}
