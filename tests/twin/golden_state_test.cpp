// Golden state hash: a small fixed scene run a fixed number of steps on one thread must end in
// exactly the state it ended in when the constant below was recorded, so that any change of the
// engine's results is seen (the determinism test only compares thread counts and restarts with
// each other, which a change that alters every run alike passes).
//
// When a change of results is intended (a new contact term, another summation order, a fixed
// bug), run this test, check that the change is the one meant (the physics tests still pass, and
// bench/run_twin_bench.sh rows are as expected), copy the hash the failure prints (`got 0x...`)
// into the case's constant and say in the commit message why the results changed. The hash
// covers the bit patterns of every grain's position, velocity and angular velocity and the time
// (Engine::state_hash, FNV-1a); the engine is built without FMA contraction in its force and kick
// passes and picks its AVX2 or generic clones so that both round alike, so the constant holds for
// every build type on x86-64.
#include <catch2/catch.hpp>
#include <cstdio>
#include <string>

#include "aosat/geometry/geometry.hpp"
#include "aosat/twin/chamber.hpp"
#include "aosat/twin/engine.hpp"
#include "polydisperse_support.hpp"

using namespace aosat::twin;

namespace {

std::string hex(std::uint64_t h) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "0x%016llx", static_cast<unsigned long long>(h));
  return buf;
}

// 400 polydisperse grains (r 1-10 mm) with a 2 cm/s dispersion in the nominal chamber at 3 RPM,
// with cohesion, the penetrometer plate moving and every contact term on.
std::uint64_t golden_run(NormalLaw law) {
  EngineDef def;
  def.threads = 1;
  def.contact.law = law;
  def.materials[0].surface_energy_j_m2 = 0.01;
  def.spin = SpinStateSeries::constant_rpm(3.0, Eigen::Vector3d::UnitX());
  add_chamber_walls(def, aosat::geometry::nominal_laboratory(), 0);
  def.plate.enabled = true;
  def.plate.home_centre_B = Eigen::Vector3d(0.0, 0.0, -0.105);
  def.plate.t_s = {0.0, 1.0};
  def.plate.extension_m = {0.0, 0.05};
  Engine e(def);
  e.add_grains(test::polydisperse(400, 0.001, {-0.1, -0.1, -0.16}, {0.1, 0.1, -0.11}, 11, 0.02));
  e.step(300);
  return e.state_hash();
}

}  // namespace

TEST_CASE("golden state hash: linear law", "[twin][golden]") {
  constexpr std::uint64_t kGolden = 0x052e02b46f874207;
  const std::uint64_t h = golden_run(NormalLaw::linear);
  INFO("got " << hex(h) << ", recorded " << hex(kGolden)
              << " (tests/twin/golden_state_test.cpp says when to update it)");
  CHECK(h == kGolden);
}

TEST_CASE("golden state hash: Hertz-Mindlin law", "[twin][golden]") {
  constexpr std::uint64_t kGolden = 0x9241454821f36a8d;
  const std::uint64_t h = golden_run(NormalLaw::hertz);
  INFO("got " << hex(h) << ", recorded " << hex(kGolden)
              << " (tests/twin/golden_state_test.cpp says when to update it)");
  CHECK(h == kGolden);
}
