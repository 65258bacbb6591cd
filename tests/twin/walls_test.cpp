// Walls and instruments: the penetrometer plate reports the force it carries, taxels split a
// contact force into normal and shear, a vibrator patch kicks a grain resting against it, the
// gas-jet pulse pushes grains in its cone with p pi r^2, and scheduled beads enter on time.
#include <catch2/catch.hpp>
#include <cmath>

#include "aosat/geometry/geometry.hpp"
#include "aosat/twin/chamber.hpp"
#include "aosat/twin/engine.hpp"

using namespace aosat::twin;

namespace {

EngineDef chamber_def() {
  EngineDef def;
  def.contact.k_n_n_per_m = 1000.0;
  add_chamber_walls(def, aosat::geometry::nominal_laboratory(), 0);
  return def;
}

}  // namespace

TEST_CASE("chamber walls come from the geometry: 6 planes, 12 vibrators, 142 taxels",
          "[twin][walls]") {
  const EngineDef def = chamber_def();
  CHECK(def.planes.size() == 6u);
  CHECK(def.vibrators.size() == 12u);
  CHECK(def.taxels.size() == 142u);
  CHECK(def.taxels[0].plane_wall == floor_z_min);
  CHECK(def.taxels[141].plane_wall == wall_y_min);
  CHECK(def.plate.radius_m == Approx(0.010));
}

TEST_CASE("penetrometer plate pressing a grain on the floor reports the floor's load",
          "[twin][walls][plate]") {
  EngineDef def = chamber_def();
  def.materials[0].e_n = 0.3;
  const double r = 0.005;
  // Grain under the plate axis at (0.05, 0.05) on the floor; the plate comes down to squeeze it
  // by 0.2 mm, then holds.
  const double z_top = -0.16 + 2 * r;
  const double ext_touch = 0.03 - z_top;
  def.plate.enabled = true;
  def.plate.t_s = {0.0, 1.0, 2.0};
  def.plate.extension_m = {ext_touch - 0.001, ext_touch + 0.0002, ext_touch + 0.0002};
  Engine e(def);
  e.add_grain({{0.05, 0.05, -0.16 + r}, {0, 0, 0}, {0, 0, 0}, r, 0});
  const auto n_hold = std::uint64_t(3.0 / e.dt_s());
  e.step(n_hold);
  const double k = def.contact.k_n_n_per_m;
  // Series of two springs (plate-grain, grain-floor): each carries k * overlap; total squeeze 0.2
  // mm.
  CHECK(e.plate_resisting_force_n() == Approx(k * 0.0001).epsilon(0.02));
  CHECK(e.plate_force_B().z() == Approx(k * 0.0001).epsilon(0.02));
  CHECK(-e.plane_forces_B()[floor_z_min].z() == Approx(e.plate_resisting_force_n()).epsilon(1e-3));
  CHECK(e.plate_extension_m() == Approx(ext_touch + 0.0002));
}

TEST_CASE("a taxel reports normal and shear of the grain load on it", "[twin][walls][taxel]") {
  EngineDef def = chamber_def();
  def.materials[0].mu_s = 1.0;
  Engine e(def);
  const double r = 0.003;
  // Taxel 0 is at the -X,-Y corner of the floor grid: centre (-0.055, -0.05, -0.16).
  const Eigen::Vector3d c = def.taxels[0].centre_B;
  // Pressed 0.1 mm into the floor and sliding along +X at 1 mm/s.
  e.add_grain({{c.x(), c.y(), -0.16 + r - 1e-4}, {0.001, 0, 0}, {0, 0, 0}, r, 0});
  e.step();
  const TaxelForce tf = e.taxel_forces()[0];
  const Eigen::Vector3d on_floor = e.plane_forces_B()[floor_z_min];
  CHECK(tf.fn_n > 0.0);
  CHECK(tf.fn_n == Approx(-on_floor.z()).epsilon(1e-12));
  CHECK(tf.fs1_n == Approx(on_floor.dot(def.taxels[0].shear1_B)).epsilon(1e-12));
  CHECK(tf.fs2_n == Approx(on_floor.dot(def.taxels[0].shear2_B)).margin(1e-15));
  CHECK(tf.fs1_n > 0.0);  // the sliding grain drags the skin along +X
  double others = 0;
  for (std::size_t k = 1; k < e.taxel_forces().size(); ++k)
    others += std::abs(e.taxel_forces()[k].fn_n);
  CHECK(others == 0.0);
}

TEST_CASE("a vibrator patch kicks a grain resting against it when on", "[twin][walls][vibrator]") {
  const double r = 0.004;
  for (bool on : {false, true}) {
    EngineDef def = chamber_def();
    def.materials[0].e_n = 0.9;
    const VibratorDef& v0 = def.vibrators[0];
    const double amp = 50e-6, f = 100.0;
    def.vibrators[0].commands = {VibratorCommand{0.0, on, f, amp}};
    Engine e(def);
    const Eigen::Vector3d n = def.planes[v0.plane_wall].normal_B;
    e.add_grain({v0.centre_B + n * r, {0, 0, 0}, {0, 0, 0}, r, 0});
    e.step(std::uint64_t(0.05 / e.dt_s()));
    const double away = e.velocities_B()[0].dot(n);
    if (on) {
      CHECK(away > 0.2 * amp * 2 * M_PI * f);
    } else {
      CHECK(std::abs(away) < 1e-12);
    }
  }
}

TEST_CASE("gas-jet pulse pushes a grain in its cone with p pi r^2", "[twin][walls][gasjet]") {
  EngineDef def;
  GasJetPulseDef jet;
  jet.t_open_s = 0.0;
  jet.open_s = 0.1;
  def.gas_jets.push_back(jet);
  Engine e(def);
  const double r = 0.002;
  const double d = 0.02;
  e.add_grain({jet.nozzle_B + jet.direction_B * d, {0, 0, 0}, {0, 0, 0}, r, 0});
  e.add_grain({jet.nozzle_B + Eigen::Vector3d(0.03, 0, -0.01),
               {0, 0, 0},
               {0, 0, 0},
               r,
               0});  // outside the cone
  e.step();
  const double m = e.masses_kg()[0];
  const double p = jet.pressure_pa / (1 + (d / jet.length_scale_m) * (d / jet.length_scale_m));
  // Leapfrog: half a kick from the force at t = 0, half from t = dt (decayed by exp(-dt/tau)).
  const double dv =
      0.5 * e.dt_s() * p * M_PI * r * r / m * (1.0 + std::exp(-e.dt_s() / jet.decay_time_s));
  CHECK(e.velocities_B()[0].dot(jet.direction_B) == Approx(dv).epsilon(1e-3));
  CHECK(e.velocities_B()[1].norm() == 0.0);
}

TEST_CASE("a scheduled bead enters at its time with its velocity", "[twin][walls][bead]") {
  EngineDef def = chamber_def();
  def.materials.push_back(MaterialDef{.name = "aluminium", .density_kg_m3 = 2700.0});
  Engine e(def);
  e.add_grain({{0, 0, -0.15}, {0, 0, 0}, {0, 0, 0}, 0.002, 0});
  const auto lab = aosat::geometry::nominal_laboratory();
  const double dt = e.dt_s();
  e.schedule_grain(
      10.5 * dt,
      {lab.bead_muzzle.position_B, lab.bead_muzzle.direction_B * 0.5, {0, 0, 0}, 0.00125, 1});
  e.step(10);
  CHECK(e.grain_count() == 1u);
  e.step();
  REQUIRE(e.grain_count() == 2u);
  CHECK(e.materials()[1] == 1);
  CHECK(e.masses_kg()[1] == Approx(2700.0 * 4.0 / 3.0 * M_PI * std::pow(0.00125, 3)));
  CHECK(e.velocities_B()[1].z() == Approx(-0.5).epsilon(1e-9));
}

TEST_CASE("a scheduled grain flies freely from its time to the end of its step",
          "[twin][walls][bead]") {
  EngineDef def = chamber_def();
  Engine e(def);
  e.add_grain({{0, 0, -0.15}, {0, 0, 0}, {0, 0, 0}, 0.002, 0});
  const double dt = e.dt_s();
  const Eigen::Vector3d muzzle(-0.05, 0.05, 0.03), v(0.0, 0.0, -0.8);
  const double t_s = 3.3 * dt;
  e.schedule_grain(t_s, {muzzle, v, {0, 0, 0}, 0.00125, 0});
  e.step(4);  // ends at 4 dt, 0.7 dt after t_s
  REQUIRE(e.grain_count() == 2u);
  CHECK(e.positions_B()[1].z() == Approx(muzzle.z() + v.z() * (4 * dt - t_s)).epsilon(1e-15));
  CHECK(e.positions_B()[1].x() == muzzle.x());
  // A time already past is refused rather than flown over whole steps.
  CHECK_THROWS_WITH(e.schedule_grain(2 * dt, {muzzle, v, {0, 0, 0}, 0.00125, 0}),
                    Catch::Contains("before the engine's time"));
}

TEST_CASE("EngineDef beads are scheduled once and survive a restart", "[twin][walls][bead]") {
  EngineDef def = chamber_def();
  def.materials.push_back(MaterialDef{.name = "aluminium", .density_kg_m3 = 2700.0});
  BeadShotDef bead;
  bead.index = 2;
  bead.material = 1;
  bead.velocity_B = {0.0, 0.0, -0.3};
  def.beads = {bead};
  Engine sizing(def);  // the time step, sized for the bead too (it does not depend on t_s)
  sizing.add_grain({{0, 0, -0.15}, {0, 0, 0}, {0, 0, 0}, 0.002, 0});
  def.beads[0].t_s = 20.5 * sizing.dt_s();
  Engine e(def);
  e.add_grain({{0, 0, -0.15}, {0, 0, 0}, {0, 0, 0}, 0.002, 0});
  e.step(10);
  CHECK(e.grain_count() == 1u);
  const auto state = e.serialize();
  Engine restarted(def);  // schedules the bead too; the state's schedule replaces it
  restarted.deserialize(state);
  e.step(20);
  restarted.step(20);
  REQUIRE(e.grain_count() == 2u);
  CHECK(restarted.grain_count() == 2u);
  CHECK(e.masses_kg()[1] == Approx(2700.0 * 4.0 / 3.0 * M_PI * std::pow(0.00125, 3)));
  CHECK(e.velocities_B()[1] == Eigen::Vector3d(0, 0, -0.3));
  CHECK(restarted.state_hash() == e.state_hash());
}

TEST_CASE("a door plane holds a grain until it opens, then touches nothing",
          "[twin][walls][door]") {
  EngineDef def = chamber_def();
  def.uniform_acceleration_B_m_s2 = {0, 0, -1.0};
  PlaneWallDef door;
  door.name = "door";
  door.point_B = {0, 0, -0.10};
  door.normal_B = Eigen::Vector3d::UnitZ();
  door.open_at_s = 0.02;
  def.planes.push_back(door);
  Engine e(def);
  const double r = 0.002;
  e.add_grain({{0, 0, -0.10 + r}, {0, 0, 0}, {0, 0, 0}, r, 0});
  while (e.time_s() + e.dt_s() < door.open_at_s) e.step();
  CHECK(-e.plane_forces_B()[6].z() > 0.0);  // loaded by the grain
  CHECK(e.plane_forces_B()[floor_z_min] == Eigen::Vector3d::Zero());
  e.step();
  CHECK(e.plane_forces_B()[6] == Eigen::Vector3d::Zero());  // open: no contact
  CHECK(e.stats().wall_contacts == 0u);
  while (e.time_s() < 0.2) e.step();
  CHECK(e.positions_B()[0].z() < -0.10 - r);
}
