// check_time_step_restitution (twin/src/time_step_check.cpp): the restitution the engine's time
// step gives, simulated. At the smallest allowed factor (t_c / dt = 10) a pair of e_n = 0.3 comes
// out about 6 % low and the check warns; at the default 50 it is within 1 % and it does not. The
// probe's figure is checked against an independent measurement of the same collision
// (twin_test_support.hpp) and against the converged restitution at a tiny step.
#include <catch2/catch.hpp>
#include <cmath>

#include "aosat/twin/time_step_check.hpp"
#include "twin_test_support.hpp"

using namespace aosat::twin;

namespace {

EngineDef damped_def(NormalLaw law, double dt_factor) {
  EngineDef def;
  def.materials[0].e_n = 0.3;
  def.contact.law = law;
  def.contact.k_n_n_per_m = 1000.0;
  def.contact.dt_factor = dt_factor;
  // Mindlin's tangential period shortens the Hertz step by sqrt((2/7) / (4 G*/E*)) (0.58 here):
  // at t_c/10 the normal contact would get ~21 steps (-2.1 %, still warned). The constant k_t
  // keeps the step on the normal contact this test is about.
  def.contact.hertz_tangential = HertzTangential::constant;
  def.planes.push_back(PlaneWallDef{"floor", {0, 0, 0}, {0, 0, 1}, 0});
  return def;
}

}  // namespace

TEST_CASE("time-step check: at dt factor 10, e_n = 0.3 comes out over 1 % low and it warns",
          "[twin][time_step]") {
  for (NormalLaw law : {NormalLaw::linear, NormalLaw::hertz}) {
    Engine e(damped_def(law, 10.0));
    e.add_grain({{0, 0, 0.01}, {0, 0, 0}, {0, 0, 0}, 0.001, 0});
    const TimeStepReport rep = check_time_step_restitution(e);
    INFO(rep.summary());
    REQUIRE(rep.pairs.size() == 2);  // grain-grain and grain-floor
    CHECK(rep.dt_factor == Approx(10.0).epsilon(1e-12));
    CHECK(rep.dt_s == e.dt_s());
    const RestitutionCheck& w = rep.worst_pair();
    CHECK_FALSE(w.wall);  // the lighter pair (m_red = m / 2): the fewest steps per contact
    CHECK(w.target_e_n == 0.3);
    // Measured: -6.4 % (linear) and -6.2 % (Hertz) with the law of this writing.
    CHECK(w.relative_error < -0.03);
    CHECK(w.relative_error > -0.15);
    CHECK(w.steps_per_contact == Approx(11.0).epsilon(0.15));
    CHECK(rep.warn());
    CHECK_THAT(rep.summary(), Catch::Contains("warning") && Catch::Contains("dt_factor"));
  }
}

TEST_CASE("time-step check: at dt factor 50 it is within 1 % and does not warn",
          "[twin][time_step]") {
  for (NormalLaw law : {NormalLaw::linear, NormalLaw::hertz}) {
    Engine e(damped_def(law, 50.0));
    e.add_grain({{0, 0, 0.01}, {0, 0, 0}, {0, 0, 0}, 0.001, 0});
    const TimeStepReport rep = check_time_step_restitution(e);
    INFO(rep.summary());
    REQUIRE(rep.pairs.size() == 2);
    for (const RestitutionCheck& c : rep.pairs) {
      CHECK(std::abs(c.relative_error) < kRestitutionWarnRelative);
      CHECK(c.relative_error < 0.0);  // still resolved from below
    }
    CHECK_FALSE(rep.warn());
    CHECK_THAT(rep.summary(), !Catch::Contains("warning"));
  }
}

TEST_CASE("time-step check: the probe agrees with an independent run and converges to e_n",
          "[twin][time_step]") {
  // The probe's grain pair against the same collision run by the collision tests' helper at the
  // same dt (1 mm grains, the engine's dt at factor 10).
  Engine e(damped_def(NormalLaw::linear, 10.0));
  e.add_grain({{0, 0, 0.01}, {0, 0, 0}, {0, 0, 0}, 0.001, 0});
  const RestitutionCheck probe = check_time_step_restitution(e).pairs.at(0);
  EngineDef free_def = damped_def(NormalLaw::linear, 10.0);
  free_def.planes.clear();
  free_def.contact.dt_s = e.dt_s();
  Engine pair(free_def);
  const double r = 0.001, v0 = 0.05;
  pair.add_grain({{-r - 1e-4, 0, 0}, {0.5 * v0, 0, 0}, {0, 0, 0}, r, 0});
  pair.add_grain({{r + 1e-4, 0, 0}, {-0.5 * v0, 0, 0}, {0, 0, 0}, r, 0});
  const auto independent = test::measure_head_on(pair, v0);
  // The linear law is scale-free in speed; where the contact starts within a step moves e by a
  // fraction of a per cent at 11 steps per contact.
  CHECK(probe.measured_e_n == Approx(independent.restitution).epsilon(0.01));
  // A tiny step: the law's own e_n.
  Engine fine(damped_def(NormalLaw::linear, 2000.0));
  fine.add_grain({{0, 0, 0.01}, {0, 0, 0}, {0, 0, 0}, 0.001, 0});
  for (const RestitutionCheck& c : check_time_step_restitution(fine).pairs)
    CHECK(c.measured_e_n == Approx(0.3).epsilon(1e-4));
}

TEST_CASE("time-step check: every material pair, the most damped one reported",
          "[twin][time_step]") {
  EngineDef def = damped_def(NormalLaw::linear, 20.0);
  def.materials[0].name = "regolith";
  def.materials[0].e_n = 0.9;
  MaterialDef bead;
  bead.name = "bead";
  bead.e_n = 0.2;
  def.materials.push_back(bead);
  Engine e(def);
  e.add_grain({{0, 0, 0.01}, {0, 0, 0}, {0, 0, 0}, 0.001, 0});
  e.add_grain({{0.01, 0, 0.01}, {0, 0, 0}, {0, 0, 0}, 0.002, 1});
  const TimeStepReport rep = check_time_step_restitution(e);
  INFO(rep.summary());
  // regolith-regolith, regolith-bead, regolith-wall, bead-bead, bead-wall(regolith)
  REQUIRE(rep.pairs.size() == 5);
  CHECK(rep.pairs[1].name == "regolith-bead");
  CHECK(rep.pairs[1].target_e_n == Approx(std::sqrt(0.9 * 0.2)).epsilon(1e-15));  // mixing
  CHECK(rep.pairs[4].name == "bead-wall(regolith)");
  // The lightest, most damped pairs lose most; the elastic regolith pair least.
  CHECK(std::abs(rep.pairs[0].relative_error) < std::abs(rep.worst_pair().relative_error));
  CHECK(rep.worst_pair().name.find("bead") != std::string::npos);
}

TEST_CASE("time-step check: an engine with no grains and no min_radius_m is refused",
          "[twin][time_step]") {
  Engine e(damped_def(NormalLaw::linear, 50.0));
  CHECK_THROWS_AS(check_time_step_restitution(e), DefError);
}
