// Definition validation: a bad value is refused at Engine creation with a message naming the
// parameter, its value and the bound; mixing rules and overrides give the documented values.
#include <catch2/catch.hpp>
#include <cmath>

#include "aosat/twin/engine.hpp"

using namespace aosat::twin;
using Catch::Contains;

TEST_CASE("bad definitions are refused naming the parameter and the bound", "[twin][defs]") {
  {
    EngineDef d;
    d.materials[0].e_n = 1.5;
    CHECK_THROWS_WITH(Engine(d),
                      Contains("materials[0] (regolith).e_n = 1.5") && Contains("(0, 1]"));
  }
  {
    EngineDef d;
    d.materials[0].mu_s = -0.1;
    CHECK_THROWS_WITH(Engine(d), Contains("mu_s = -0.1") && Contains(">= 0"));
  }
  {
    EngineDef d;
    d.contact.dt_factor = 5;
    CHECK_THROWS_WITH(Engine(d), Contains("contact.dt_factor = 5") && Contains(">= 10"));
  }
  {
    EngineDef d;
    d.planes.push_back(PlaneWallDef{"floor", {0, 0, 0}, {0, 0, 2}, 0});
    CHECK_THROWS_WITH(Engine(d), Contains("planes[0] (floor).normal_B norm = 2"));
  }
  {
    EngineDef d;
    d.spin.t_s = {0.0, 0.0};
    d.spin.omega_BN_B_rad_s = {Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
    CHECK_THROWS_WITH(Engine(d), Contains("spin: t_s[1] = 0 must be > t_s[0]"));
  }
  {
    EngineDef d;
    d.contact.law = NormalLaw::hertz;
    d.materials[0].poisson_ratio = 0.7;
    CHECK_THROWS_WITH(Engine(d), Contains("poisson_ratio = 0.7"));
  }
  {
    EngineDef d;
    d.plate.enabled = true;
    d.plate.t_s = {0.0, 1.0};
    d.plate.extension_m = {0.0};
    CHECK_THROWS_WITH(Engine(d), Contains("plate: t_s and extension_m"));
  }
  {
    Engine e{EngineDef{}};
    CHECK_THROWS_WITH(e.add_grain({{0, 0, 0}, {0, 0, 0}, {0, 0, 0}, -1.0, 0}),
                      Contains("grain 0: radius_m = -1"));
    CHECK_THROWS_WITH(e.add_grain({{0, 0, 0}, {0, 0, 0}, {0, 0, 0}, 0.001, 3}),
                      Contains("material = 3 must be < 1"));
    CHECK_THROWS_WITH(e.step(), Contains("no grains yet"));
  }
}

TEST_CASE("pair parameters: geometric-mean mixing, series stiffness, overrides", "[twin][defs]") {
  EngineDef d;
  d.materials.push_back(
      MaterialDef{.name = "fabric", .e_n = 0.2, .mu_s = 0.9, .k_n_n_per_m = 3000.0});
  d.contact.k_n_n_per_m = 1000.0;
  PairOverride o;
  o.a = 1;
  o.b = 1;
  o.mu_s = 0.3;
  d.pair_overrides.push_back(o);
  Engine e(d);
  const PairParameters p01 = e.pair_parameters(0, 1);
  CHECK(p01.e_n == Approx(std::sqrt(0.8 * 0.2)));
  CHECK(p01.mu_s == Approx(std::sqrt(0.6 * 0.9)));
  CHECK(p01.k_n_n_per_m == Approx(2.0 * 1000.0 * 3000.0 / 4000.0));
  CHECK(e.pair_parameters(1, 0).e_n == p01.e_n);
  CHECK(e.pair_parameters(1, 1).mu_s == 0.3);
  CHECK(e.pair_parameters(1, 1).e_n == Approx(0.2));
}
