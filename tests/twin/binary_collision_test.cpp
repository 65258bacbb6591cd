// Head-on binary collisions against closed-form results: restitution e_n (1%) and contact time
// (2%) for the linear spring-dashpot (t_c = pi / sqrt(k/m - (c/2m)^2)) and the Hertz law with
// viscoelastic damping (elastic limit t_c = 2.868 (m^2 / (R* E*^2 v))^(1/5), Johnson 1985).
#include <catch2/catch.hpp>
#include <cmath>

#include "aosat/twin/contact_kernels.hpp"
#include "aosat/twin/engine.hpp"
#include "twin_test_support.hpp"

using namespace aosat::twin;

namespace {

EngineDef two_grain_def(NormalLaw law, double e_n) {
  EngineDef def;
  def.materials[0].e_n = e_n;
  def.materials[0].mu_s = 0.0;
  def.contact.law = law;
  def.contact.k_n_n_per_m = 2000.0;
  return def;
}

}  // namespace

TEST_CASE("linear law: restitution and contact time match the damped oscillator",
          "[twin][collision]") {
  const double r = 0.004, v0 = 0.05;
  for (double e_n : {0.05, 0.2, 0.5, 0.8, 0.95, 0.99}) {
    Engine e(two_grain_def(NormalLaw::linear, e_n));
    e.add_grain({{-r - 1e-4, 0, 0}, {0.5 * v0, 0, 0}, {0, 0, 0}, r, 0});
    e.add_grain({{r + 1e-4, 0, 0}, {-0.5 * v0, 0, 0}, {0, 0, 0}, r, 0});
    const double m = e.masses_kg()[0], m_red = 0.5 * m;
    const double c = kernels::linear_damping_n_s_per_m(2000.0, m_red, e_n);
    const double t_c = kernels::linear_contact_time_s(2000.0, m_red, c);
    const auto res = test::measure_head_on(e, v0);
    INFO("e_n = " << e_n << " measured e = " << res.restitution << " t = " << res.duration_s
                  << " t_c = " << t_c);
    CHECK(res.restitution == Approx(e_n).epsilon(0.01));
    CHECK(res.duration_s == Approx(t_c).epsilon(0.02));
    // The engine sizes dt on the undamped contact time of this (stiffest, lightest) pair.
    const double t_c0 = M_PI * std::sqrt(m_red / 2000.0);
    CHECK(e.contact_time_s() == Approx(t_c0).epsilon(1e-12));
    CHECK(e.dt_s() == Approx(t_c0 / 50.0).epsilon(1e-12));
  }
}

TEST_CASE("unequal grains and a grain on a wall keep the requested restitution",
          "[twin][collision]") {
  for (double e_n : {0.1, 0.7, 0.98}) {
    EngineDef def = two_grain_def(NormalLaw::linear, e_n);
    Engine e(def);
    const double r0 = 0.001, r1 = 0.005, v0 = 0.02;
    e.add_grain({{-r0 - 1e-4, 0, 0}, {v0, 0, 0}, {0, 0, 0}, r0, 0});
    e.add_grain({{r1 + 1e-4, 0, 0}, {0, 0, 0}, {0, 0, 0}, r1, 0});
    const auto res = test::measure_head_on(e, v0);
    CHECK(res.restitution == Approx(e_n).epsilon(0.01));
  }
  for (double e_n : {0.1, 0.7, 0.98}) {
    EngineDef def = two_grain_def(NormalLaw::linear, e_n);
    def.planes.push_back(PlaneWallDef{"floor", {0, 0, 0}, {0, 0, 1}, 0});
    Engine e(def);
    const double r = 0.003, v0 = 0.03;
    e.add_grain({{0, 0, r + 1e-4}, {0, 0, -v0}, {0, 0, 0}, r, 0});
    for (int k = 0; k < 100000 && !(e.positions_B()[0].z() > r + 2e-4); ++k) e.step();
    CHECK(e.velocities_B()[0].z() / v0 == Approx(e_n).epsilon(0.01));
  }
}

TEST_CASE("Hertz law: dimensionless collision and restitution inversion", "[twin][collision]") {
  // Elastic: T* = 2.868 / (3/4)^(2/5) with our time scale (m / K)^(2/5) v^(-1/5).
  const auto el = kernels::hertz_dimensionless_collision(0.0);
  CHECK(el.restitution == Approx(1.0).epsilon(1e-6));
  CHECK(el.duration == Approx(2.868 / std::pow(0.75, 0.4)).epsilon(2e-3));
  for (double e_n : {0.05, 0.3, 0.6, 0.9, 0.99}) {
    const double alpha = kernels::hertz_alpha_for_restitution(e_n);
    CHECK(kernels::hertz_dimensionless_collision(alpha).restitution == Approx(e_n).epsilon(1e-6));
  }
}

TEST_CASE("Hertz law: restitution and contact time of engine collisions", "[twin][collision]") {
  const double r = 0.004;
  for (double e_n : {0.05, 0.2, 0.5, 0.8, 0.95, 0.99}) {
    for (double v0 : {0.01, 0.3}) {
      EngineDef def = two_grain_def(NormalLaw::hertz, e_n);
      def.materials[0].youngs_modulus_pa = 1e7;
      def.contact.hertz_reference_speed_m_s = v0;
      Engine e(def);
      e.add_grain({{-r - 1e-5, 0, 0}, {0.5 * v0, 0, 0}, {0, 0, 0}, r, 0});
      e.add_grain({{r + 1e-5, 0, 0}, {-0.5 * v0, 0, 0}, {0, 0, 0}, r, 0});
      const PairParameters p = e.pair_parameters(0, 0);
      const double m_red = 0.5 * e.masses_kg()[0];
      const double k_h = kernels::hertz_stiffness(p.e_star_pa, 0.5 * r);
      const double t_star = kernels::hertz_dimensionless_collision(p.hertz_alpha).duration;
      const double t_c = t_star * kernels::hertz_time_scale_s(k_h, m_red, v0);
      const auto res = test::measure_head_on(e, v0);
      INFO("e_n = " << e_n << " v0 = " << v0 << " e = " << res.restitution
                    << " t = " << res.duration_s << " t_c = " << t_c);
      CHECK(res.restitution == Approx(e_n).epsilon(0.01));
      CHECK(res.duration_s == Approx(t_c).epsilon(0.02));
      if (e_n >= 0.99) {
        // Closed form of the elastic Hertz impact (Johnson 1985, eq. 11.24).
        const double t_el =
            2.868 * std::pow(m_red * m_red / (0.5 * r * p.e_star_pa * p.e_star_pa * v0), 0.2);
        CHECK(res.duration_s == Approx(t_el).epsilon(0.02));
      }
    }
  }
}
