// Numerical stability at the extremes of the mission: 0.1 and 3 RPM, e_n 0.05 and 0.99, a 10:1
// size ratio, a spin-up from 0 to 3 RPM: no grain leaves the chamber and the energy does not
// blow up. A time step above the stability limit is refused with an error that states the limit.
#include <catch2/catch.hpp>
#include <cmath>

#include "aosat/geometry/geometry.hpp"
#include "aosat/twin/chamber.hpp"
#include "aosat/twin/engine.hpp"
#include "polydisperse_support.hpp"

using namespace aosat::twin;

namespace {

struct Outcome {
  bool all_inside = true;
  double ke0 = 0, ke_max = 0, bound = 0;
};

Outcome run(const SpinStateSeries& spin, double e_n, double omega_max) {
  EngineDef def;
  def.materials[0].e_n = e_n;
  def.contact.k_n_n_per_m = 20.0;  // softened (fidelity knob) so a second of settling is cheap
  def.spin = spin;
  const auto lab = aosat::geometry::nominal_laboratory();
  add_chamber_walls(def, lab, 0);
  Engine e(def);
  e.add_grains(test::polydisperse(400, 0.0005, lab.chamber.min_B, lab.chamber.max_B, 3, 0.05));
  Outcome o;
  const auto energy = [&] {
    const auto t = e.energy();
    return t.kinetic_translational_j + t.kinetic_rotational_j;
  };
  o.ke0 = energy();
  // Energy available: initial kinetic plus the whole centrifugal potential drop to the floor
  // corner (farthest point from the spin axis), plus the overlaps present at the start.
  double m_total = 0;
  for (double m : e.masses_kg()) m_total += m;
  const double r_far2 = 0.10 * 0.10 + 0.16 * 0.16;
  o.bound = o.ke0 + 0.5 * m_total * omega_max * omega_max * r_far2 + e.energy().spring_normal_j;
  for (int block = 0; block < 20; ++block) {
    e.step(500);
    o.ke_max = std::max(o.ke_max, energy());
  }
  for (std::size_t i = 0; i < e.grain_count(); ++i) {
    const auto& x = e.positions_B()[i];
    const double r = e.radii_m()[i];
    if (!(lab.chamber.min_B.array() - r <= x.array()).all() ||
        !(x.array() <= lab.chamber.max_B.array() + r).all() || !x.allFinite())
      o.all_inside = false;
  }
  return o;
}

}  // namespace

TEST_CASE("extreme spin rates and restitutions stay in the chamber without energy blow-up",
          "[twin][stability]") {
  const Eigen::Vector3d ax = Eigen::Vector3d::UnitX();
  for (double rpm : {0.1, 3.0}) {
    for (double e_n : {0.05, 0.99}) {
      const Outcome o = run(SpinStateSeries::constant_rpm(rpm, ax), e_n, rpm_to_rad_s(rpm));
      INFO(rpm << " RPM, e_n " << e_n << ": KE0 " << o.ke0 << " KE max " << o.ke_max << " bound "
               << o.bound);
      CHECK(o.all_inside);
      CHECK(o.ke_max <= o.bound);
    }
  }
  const Outcome up = run(SpinStateSeries::ramp_rpm(0.0, 0.0, 5.0, 3.0, ax), 0.5, rpm_to_rad_s(3.0));
  CHECK(up.all_inside);
  CHECK(up.ke_max <= up.bound);
}

TEST_CASE("a time step above the stability limit is refused with the limit in the message",
          "[twin][stability]") {
  EngineDef def;
  def.contact.k_n_n_per_m = 1000.0;
  Engine probe(def);
  probe.add_grain({{0, 0, 0}, {0, 0, 0}, {0, 0, 0}, 0.001, 0});
  const double limit = probe.max_stable_dt_s();
  const double m_red = 0.5 * probe.masses_kg()[0];
  CHECK(limit == Approx(M_PI * std::sqrt(m_red / 1000.0) / 10.0).epsilon(1e-12));

  def.contact.dt_s = 2.0 * limit;
  Engine e(def);
  e.add_grain({{0, 0, 0}, {0, 0, 0}, {0, 0, 0}, 0.001, 0});
  std::ostringstream want;
  want.precision(6);
  want << "above the stability limit " << limit << " s";
  CHECK_THROWS_AS(e.step(), DefError);
  CHECK_THROWS_WITH(e.step(), Catch::Contains(want.str()));

  def.contact.dt_s = 0.5 * limit;  // accepted
  Engine ok(def);
  ok.add_grain({{0, 0, 0}, {0, 0, 0}, {0, 0, 0}, 0.001, 0});
  CHECK_NOTHROW(ok.step());
  CHECK(ok.dt_s() == 0.5 * limit);
  // A grain added later that would need a smaller step is refused too.
  CHECK_THROWS_WITH(ok.add_grain({{0.1, 0, 0}, {0, 0, 0}, {0, 0, 0}, 0.0001, 0}),
                    Catch::Contains("needs a time step <="));
}
