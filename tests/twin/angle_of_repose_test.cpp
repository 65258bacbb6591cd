// Angle of repose (engine + generator + settle_bed): a column of 400 grains (4-6 mm) released on
// the floor of a 12 x 12 cm box at 3 RPM collapses into a heap; the heap's slope angle grows with
// the rolling friction coefficient mu_r (Zhang et al. 2017, Icarus 294, 98: rolling friction is
// what lets spheres hold a heap; the paper's sec. 5 models grain shape through it).
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <iostream>
#include <numbers>

#include "aosat/twin/grain_generator.hpp"
#include "aosat/twin/scene_config.hpp"

using namespace aosat::twin;

namespace {

std::string scene_text(double mu_r, int seed) {
  return R"([scene]
name = "repose"
threads = 1
[[material]]
name = "regolith"
e_n = 0.3
e_t = 0.5
mu_s = 0.6
mu_t = 0.1
mu_r = )" +
         std::to_string(mu_r) +
         R"(
[contact]
law = "linear"
k_n_n_per_m = 5.0   # softened: 7 % of R overlap at 4 cm/s, 0.1 % under the heap's weight
dt_factor = 20.0
[walls]
box_min_m = [-0.06, -0.06, -0.16]
box_max_m = [0.06, 0.06, -0.06]
[spin]
rpm = 3.0
[grains]
source = "gas"
velocity_rms_m_s = 0.0
seed = )" +
         std::to_string(seed) + R"(
diameter_min_m = 0.004
diameter_max_m = 0.006
region_min_m = [-0.025, -0.025, -0.16]
region_max_m = [0.025, 0.025, -0.125]
[fidelity]
grain_count = 400
)";
}

// Slope of the heap's top envelope: radial bins one mean diameter wide around the heap axis, the
// highest grain top in each, a least-squares line through the bins between 20 % and 80 % of the
// heap height.
double repose_angle_deg(const Engine& e, double floor_z) {
  const auto& x = e.positions_B();
  const auto& r = e.radii_m();
  const std::size_t n = x.size();
  double cx = 0, cy = 0, d = 0;
  for (std::size_t i = 0; i < n; ++i) {
    cx += x[i].x() / n;
    cy += x[i].y() / n;
    d += 2 * r[i] / n;
  }
  std::vector<double> top(40, floor_z);
  for (std::size_t i = 0; i < n; ++i) {
    const double rho = std::hypot(x[i].x() - cx, x[i].y() - cy);
    const auto b = static_cast<std::size_t>(rho / d);
    if (b < top.size()) top[b] = std::max(top[b], x[i].z() + r[i]);
  }
  const double h = *std::max_element(top.begin(), top.end()) - floor_z;
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int m = 0;
  for (std::size_t b = 0; b < top.size(); ++b) {
    const double z = top[b] - floor_z;
    if (z < 0.2 * h || z > 0.8 * h) continue;
    const double rho = (b + 0.5) * d;
    sx += rho;
    sy += z;
    sxx += rho * rho;
    sxy += rho * z;
    ++m;
  }
  REQUIRE(m >= 3);
  const double slope = (m * sxy - sx * sy) / (m * sxx - sx * sx);
  return std::atan(-slope) * 180 / std::numbers::pi;
}

double heap_angle(double mu_r, int seed) {
  const Scene s = parse_scene(scene_text(mu_r, seed), "repose.toml");
  Engine e = build_engine(s, build_grains(s));
  SettleCriteria c;
  c.speed_factor = 1e-3;
  c.max_speed_factor = 1e-2;
  c.hold_s = 0.5;
  // mu_r = 0 takes longest: without rolling resistance the heap creeps out for ~30 s, and when it
  // settles depends on round-off (33 s and over 40 s seen for two summation orders).
  c.max_time_s = 80.0;
  c.check_every_s = 0.25;
  const auto rep = settle_bed(e, s.box_min_B_m, s.box_max_B_m, c);
  const double angle = repose_angle_deg(e, s.box_min_B_m.z());
  std::cout << "repose: seed " << seed << ", mu_r = " << mu_r << ": angle " << angle
            << " deg, settled " << rep.settled << " at " << rep.settled_at_s << " s ("
            << e.step_count() << " steps)\n";
  CHECK(rep.settled);
  return angle;
}

}  // namespace

// One heap's angle varies by about a degree with the column's seed (and with round-off: the wall
// contacts' batched law moved seed 5's mu_r = 0 and 0.2 heaps from 2.4 and 2.6 deg to 2.7 and
// 2.4), so the angle is the mean of two columns, and mu_r steps by 0.4 (seeds 5-7: 0.8-2.7 deg at
// mu_r = 0, 3.7-5.9 at 0.4, 9.5-13.6 at 0.8).
double mean_heap_angle(double mu_r) {
  return 0.5 * (heap_angle(mu_r, 5) + heap_angle(mu_r, 6));
}

TEST_CASE("angle of repose of a poured heap grows with rolling friction mu_r") {
  const double a0 = mean_heap_angle(0.0);
  const double a1 = mean_heap_angle(0.4);
  const double a2 = mean_heap_angle(0.8);
  CHECK(a0 < a1);
  CHECK(a1 < a2);
  CHECK(a2 - a0 > 5.0);  // degrees: a clear effect, not noise
  CHECK(a0 > 0.0);
  CHECK(a2 < 60.0);
}
