// With e_n = 1 and no friction, the Jacobi integral of the rotating frame (kinetic energy in B
// plus the centrifugal potential -m |omega x r|^2 / 2 plus the spring energies) is conserved for a
// constant spin (Goldstein, ch. 4.10; the Coriolis force does no work). The leapfrog is
// symplectic, so the energy error stays bounded: we require a drift below 1e-4 over 1e6 steps.
#include <catch2/catch.hpp>
#include <cmath>

#include "aosat/geometry/geometry.hpp"
#include "aosat/twin/chamber.hpp"
#include "aosat/twin/engine.hpp"

using namespace aosat::twin;

TEST_CASE("Jacobi energy drifts less than 1e-4 over 1e6 steps (e_n = 1, frictionless, 3 RPM)",
          "[twin][energy]") {
  EngineDef def;
  def.materials[0].e_n = 1.0;
  def.materials[0].mu_s = 0.0;
  def.contact.tangential = false;
  def.contact.rolling = false;
  def.contact.twisting = false;
  def.contact.k_n_n_per_m = 1000.0;
  def.spin = SpinStateSeries::constant_rpm(3.0, Eigen::Vector3d::UnitX());
  add_chamber_walls(def, aosat::geometry::nominal_laboratory(), 0);
  Engine e(def);
  const double r = 0.005;
  e.add_grain({{0.00, 0.00, -0.05}, {0.03, 0.02, -0.04}, {0, 0, 0}, r, 0});
  e.add_grain({{0.03, -0.02, -0.10}, {-0.02, 0.04, 0.03}, {0, 0, 0}, r, 0});
  e.add_grain({{-0.04, 0.05, -0.12}, {0.05, -0.01, 0.02}, {0, 0, 0}, 0.7 * r, 0});
  e.add_grain({{0.06, 0.06, 0.00}, {-0.04, -0.03, -0.05}, {0, 0, 0}, 1.3 * r, 0});
  const EnergyTerms e0 = e.energy();
  const double scale = e0.kinetic_translational_j + std::abs(e0.centrifugal_potential_j);
  // Drift is measured between contacts: inside a contact the leapfrog's energy differs from the
  // conserved (shadow) energy by O((omega_c dt)^2) of the contact energy, which is not drift.
  double worst = 0.0, worst_in_contact = 0.0;
  std::uint64_t in_contact = 0;
  for (int block = 0; block < 1000; ++block) {
    e.step(1000);
    const EngineStats st = e.stats();
    const double err = std::abs(e.energy().total_j() - e0.total_j()) / scale;
    if (st.touching_pairs + st.wall_contacts > 0) {
      ++in_contact;
      worst_in_contact = std::max(worst_in_contact, err);
    } else {
      worst = std::max(worst, err);
    }
  }
  INFO("worst relative drift " << worst << " (in contact: " << worst_in_contact << ", "
                               << in_contact << " samples)");
  CHECK(worst_in_contact < 1e-3);
  CHECK(e.step_count() == 1000000u);
  CHECK(worst < 1e-4);
  // The grains did bounce (walls at least), so the test exercised contacts.
  CHECK(e.stats().neighbour_rebuilds > 1u);
}
