// The overlap and inertial-number limits (stability_limits.hpp): the overlap estimate equals the
// closed forms (linear v sqrt(m / k), Hertz (5 m v^2 / 4 K)^(2/5), static F / k), agrees with the
// largest overlap a simulated impact reaches, and a stiffness scale that pushes it past the limit
// is refused with the figure and the limit in the message.
#include <catch2/catch.hpp>
#include <cmath>
#include <numbers>

#include "aosat/twin/contact_kernels.hpp"
#include "aosat/twin/engine.hpp"
#include "aosat/twin/stability_limits.hpp"

using namespace aosat::twin;

namespace {

constexpr double kR = 0.002;

EngineDef floor_def(bool hertz, double stiffness_scale) {
  EngineDef def;
  def.materials[0].e_n = 0.9;
  def.contact.stiffness_scale = stiffness_scale;
  def.contact.k_n_n_per_m = 100.0;
  if (hertz) {
    def.contact.law = NormalLaw::hertz;
    def.materials[0].youngs_modulus_pa = 1e7;
  }
  def.planes.push_back(PlaneWallDef{"floor", {0, 0, 0}, {0, 0, 1}, 0});
  return def;
}

// The deepest overlap of a grain dropped on the floor at v (simulated).
double simulated_peak_overlap(bool hertz, double v) {
  EngineDef def = floor_def(hertz, 1.0);
  def.contact.hertz_reference_speed_m_s = v;
  def.contact.dt_factor = 200.0;
  Engine e(def);
  e.add_grain({{0, 0, kR + 1e-7}, {0, 0, -v}, {0, 0, 0}, kR, 0});
  double deepest = 0.0;
  for (int k = 0; k < 20000 && !(e.velocities_B()[0].z() > 0 && e.positions_B()[0].z() > kR); ++k) {
    e.step();
    deepest = std::max(deepest, kR - e.positions_B()[0].z());
  }
  return deepest;
}

}  // namespace

TEST_CASE("overlap estimate: closed forms, and within a few per cent of a simulated impact",
          "[twin][stability][overlap]") {
  for (const bool hertz : {false, true}) {
    Engine e(floor_def(hertz, 1.0));
    e.add_grain({{0, 0, 0.01}, {0, 0, 0}, {0, 0, 0}, kR, 0});
    const double m = e.masses_kg()[0];
    const double v = 0.1;
    ContactLoads impact;
    impact.impact_speed_m_s = v;
    const OverlapEstimate est = estimate_largest_overlap(e, impact, 1.0);
    const PairParameters pp = e.pair_parameters(0, 0);
    const double k_h = kernels::hertz_stiffness(pp.e_star_pa, kR);
    const double want = hertz ? std::pow(1.25 * m * v * v / k_h, 0.4) : v * std::sqrt(m / 100.0);
    INFO((hertz ? "Hertz" : "linear") << ": estimate " << est.fraction * kR << " m");
    CHECK(est.fraction * kR == Approx(want).epsilon(1e-12));
    CHECK(est.radius_m == kR);
    // Damping (e_n 0.9) only lowers the peak: the estimate is an upper bound, and close.
    const double sim = simulated_peak_overlap(hertz, v);
    CHECK(sim <= want);
    CHECK(sim >= 0.9 * want);

    ContactLoads bed;
    bed.field_m_s2 = 0.01;
    bed.bed_height_m = 0.1;
    const double load =
        m / (4.0 / 3.0 * std::numbers::pi * kR * kR * kR) * 0.01 * 0.1 * std::numbers::pi * kR * kR;
    const double want_static = hertz ? std::pow(load / k_h, 2.0 / 3.0) : load / 100.0;
    CHECK(estimate_largest_overlap(e, bed).fraction * kR == Approx(want_static).epsilon(1e-12));
  }
}

TEST_CASE("a stiffness scale that makes overlaps exceed the limit is refused, naming both",
          "[twin][stability][overlap]") {
  ContactLoads loads;
  loads.impact_speed_m_s = 0.05;
  // Linear: at scale 1, k_n = 100 N/m, 0.05 m/s on a 2 mm grain: 2.4 % of its radius; at scale
  // 0.01 ten times that.
  Engine ok(floor_def(false, 1.0));
  ok.add_grain({{0, 0, 0.01}, {0, 0, 0}, {0, 0, 0}, kR, 0});
  CHECK_NOTHROW(require_overlap_within(ok, loads));
  Engine soft(floor_def(false, 0.01));  // 16 % of the radius
  soft.add_grain({{0, 0, 0.01}, {0, 0, 0}, {0, 0, 0}, kR, 0});
  const OverlapEstimate est = estimate_largest_overlap(soft, loads);
  CHECK(est.exceeded());
  const double m = soft.masses_kg()[0];
  CHECK(est.fraction == Approx(0.05 * std::sqrt(m / 1.0) / kR).epsilon(1e-12));
  CHECK(est.fraction > 0.2);
  CHECK_THROWS_AS(require_overlap_within(soft, loads), DefError);
  CHECK_THROWS_WITH(require_overlap_within(soft, loads),
                    Catch::Contains("limit 5 %") && Catch::Contains("impact at 0.05 m/s") &&
                        Catch::Contains("2 mm"));
  char figure[32];
  std::snprintf(figure, sizeof figure, "overlap %.3g %%", 100.0 * est.fraction);
  CHECK_THROWS_WITH(require_overlap_within(soft, loads), Catch::Contains(figure));
}

TEST_CASE("scene loads: bead speed, plate speed and free fall under the spin's field",
          "[twin][stability][overlap]") {
  EngineDef def = floor_def(false, 1.0);
  def.spin = SpinStateSeries::ramp_rpm(0.0, 1.0, 1.0, 3.0, Eigen::Vector3d::UnitX());
  BeadShotDef bead;
  bead.velocity_B = Eigen::Vector3d(0, 0, -0.7);
  def.beads.push_back(bead);
  Engine e(def);
  e.add_grain({{0, 0, -0.10}, {0, 0, 0}, {0, 0, 0}, kR, 0});
  e.add_grain({{0, 0, -0.16}, {0, 0, 0}, {0, 0, 0}, kR, 0});
  const ContactLoads l = scene_contact_loads(e);
  const double w = rpm_to_rad_s(3.0);
  CHECK(l.field_m_s2 == Approx(w * w * 0.16));
  CHECK(l.bed_height_m == Approx(0.06));
  CHECK(l.impact_speed_m_s == Approx(0.7));  // above sqrt(2 a h) = 0.014 m/s
}

TEST_CASE("inertial number I = gamma_dot d / sqrt(P / rho)", "[twin][stability][inertial]") {
  CHECK(inertial_number(2.0, 0.001, 3000.0 * 0.01, 3000.0) == Approx(2.0 * 0.001 / 0.1));
  CHECK(inertial_number(0.0, 0.001, 0.0, 3000.0) == 0.0);
  CHECK(std::isinf(inertial_number(1.0, 0.001, 0.0, 3000.0)));
}
