// The chamber's devices as a scene writes them (twin/src/scene_config.cpp), run in the engine: a
// [[bead]] leaves the muzzle at its time and flies v (t - t_s) exactly while it touches nothing,
// a [[vibrator]] command moves its own patch from its time on, the [door] holds the stowed grains
// until it opens, and a [gas_jet] pulse pushes only while the valve is open.
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <string>

#include "aosat/twin/lammps_data.hpp"
#include "aosat/twin/scene_config.hpp"
#include "temp_dir.hpp"

using namespace aosat::twin;

namespace {

// A scene in the nominal chamber, no spin, no field unless `tables` gives one, whose grains are
// `grains` (written to a LAMMPS data file that the destructor removes).
struct DeviceScene {
  std::filesystem::path file;
  Scene scene;
  GrainSample grains;

  DeviceScene(const std::string& name, const GrainSample& g, const std::string& tables) {
    file = aosat::testing::process_temp_root() /
           ("aosat_scene_devices_" + name + "_" + std::to_string(::getpid()) + ".data");
    write_lammps_data(file, g, Eigen::Vector3d(-0.1, -0.1, -0.16), Eigen::Vector3d(0.1, 0.1, 0.04));
    // Soft contacts (k_n = 10 N/m) for a long time step: dt = t_c / 50 = 42 us for two beads.
    const std::string text = R"([scene]
name = ")" + name + R"("
[[material]]
name = "regolith"
e_n = 0.5
[[material]]
name = "aluminium"
density_kg_m3 = 2700.0
[contact]
k_n_n_per_m = 10.0
[grains]
source = "lammps"
file = ")" + file.string() + "\"\n" +
                             tables;
    scene = parse_scene(text, name + ".toml");
    grains = build_grains(scene);
  }
  ~DeviceScene() { std::filesystem::remove(file); }
  DeviceScene(const DeviceScene&) = delete;
  DeviceScene& operator=(const DeviceScene&) = delete;
};

GrainSample one_grain(const Eigen::Vector3d& r_B, double radius_m = 0.002) {
  GrainSample g;
  g.push(1, 0, radius_m, 3000.0, r_B, Eigen::Vector3d::Zero());
  return g;
}

}  // namespace

TEST_CASE("scene devices: a bead flies v (t - t_s) from the muzzle along -Z, exactly") {
  const double t_fire = 0.01234, speed = 0.5;
  // One regolith grain far from the bead's path.
  DeviceScene d("bead", one_grain({0.05, -0.05, -0.15}),
                "[[bead]]\nindex = 7\nt_s = 0.01234\nspeed_m_s = 0.5\n");
  Engine e = build_engine(d.scene, d.grains);
  const double dt = e.dt_s();
  const Eigen::Vector3d muzzle(-0.05, 0.05, 0.03);  // ICD section 5
  const double radius = 0.00125;
  bool seen = false;
  double worst_m = 0.0;
  // 0.2 s: 0.1 m of flight, half the way to the floor (z = -0.16 m).
  while (e.time_s() < 0.2) {
    e.step();
    const double t = e.time_s();
    if (t < t_fire) {
      REQUIRE(e.grain_count() == 1);
      continue;
    }
    REQUIRE(e.grain_count() == 2);
    if (!seen) {
      seen = true;
      CHECK(t - dt < t_fire);  // it enters at the end of the step that holds t_s
      CHECK(e.radii_m()[1] == radius);
      CHECK(e.masses_kg()[1] ==
            Approx(2700.0 * 4.0 / 3.0 * std::numbers::pi * std::pow(radius, 3)).epsilon(1e-15));
      CHECK(e.materials()[1] == 1);  // "aluminium"
    }
    const Eigen::Vector3d x = e.positions_B()[1];
    // No force on it (no field, no spin, no contact): the velocity is the muzzle's, bit for bit.
    REQUIRE(e.velocities_B()[1] == Eigen::Vector3d(0, 0, -speed));
    REQUIRE(x.x() == muzzle.x());
    REQUIRE(x.y() == muzzle.y());
    worst_m = std::max(worst_m, std::abs(x.z() - (muzzle.z() - speed * (t - t_fire))));
  }
  CHECK(seen);
  // Round-off only: ~5,000 drifts of 21 um, and the engine's clock summed over as many steps.
  INFO("largest departure from v (t - t_s): " << worst_m << " m");
  CHECK(worst_m < 1e-13);
  CHECK(e.positions_B()[1].z() == Approx(muzzle.z() - speed * (e.time_s() - t_fire)));
}

TEST_CASE("scene devices: a vibrator command moves its own patch from its time on") {
  const double r = 0.002, gap = 1e-6, amp = 2e-5, f = 40.0, t_on = 0.0101;
  // Vibrator 3 is the first on the +X wall (0.10, -0.05, -0.14), vibrator 4 the next (y = 0).
  // A grain 1 um off each patch: the patches are at rest, so nothing touches.
  GrainSample g;
  g.push(1, 0, r, 3000.0, {0.10 - r - gap, -0.05, -0.14}, Eigen::Vector3d::Zero());
  g.push(2, 0, r, 3000.0, {0.10 - r - gap, 0.0, -0.14}, Eigen::Vector3d::Zero());
  DeviceScene d("vibrator", g,
                "[[vibrator]]\nid = 3\nt_s = [0.0101, 0.2]\non = [true, false]\n"
                "freq_hz = [40.0, 40.0]\namplitude_m = [2.0e-5, 2.0e-5]\n");
  Engine e = build_engine(d.scene, d.grains);
  const double dt = e.dt_s();
  double t_first = -1.0;
  while (e.time_s() < t_on + 0.5 / f) {
    e.step();
    const bool moving = e.velocities_B()[0] != Eigen::Vector3d::Zero();
    if (moving && t_first < 0) t_first = e.time_s();
    if (e.time_s() < t_on) REQUIRE_FALSE(moving);
  }
  // u(t) = A sin(2 pi f (t - t_on)) reaches the 1 um gap at t_on + asin(gap / A) / (2 pi f)
  // (0.2 ms); the contact starts up to a step early (the engine's half-step dashpot window).
  const double t_touch = t_on + std::asin(gap / amp) / (2 * std::numbers::pi * f);
  CHECK(t_first >= t_touch - dt);
  CHECK(t_first <= t_touch + dt);
  CHECK(-e.velocities_B()[0].x() > 0.2 * amp * 2 * std::numbers::pi * f);  // kicked off the wall
  CHECK(e.velocities_B()[1] == Eigen::Vector3d::Zero());  // vibrator 4 had no command
  CHECK(e.positions_B()[1] == d.grains.position_B_m[1]);
}

TEST_CASE("scene devices: the door holds the stowed grains until it opens") {
  const double r = 0.002, g = 1.0, t_open = 0.05;
  // Stowed above a door at z = -0.10 (normal +Z), pulled down by a 1 m/s^2 field.
  DeviceScene d("door", one_grain({0.0, 0.0, -0.10 + r}, r),
                "[door]\npoint_m = [0.0, 0.0, -0.10]\nnormal = [0.0, 0.0, 1.0]\n"
                "open_t_s = 0.05\n[field]\nuniform_acceleration_m_s2 = [0.0, 0.0, -1.0]\n");
  REQUIRE(d.scene.door_plane == 6);
  Engine e = build_engine(d.scene, d.grains);
  const double dt = e.dt_s();
  // Resting on the door: it carries the grain's weight (k_n = 10 N/m: 10 um of overlap).
  while (e.time_s() + dt < t_open) e.step();
  const double weight_n = e.masses_kg()[0] * g;
  CHECK(e.positions_B()[0].z() > -0.10 + r - 2 * weight_n / 10.0);
  CHECK(-e.plane_forces_B()[6].z() > 0.5 * weight_n);
  // Open: no force on it from the next pass on, and the grain falls freely through the plane.
  e.step(2);
  CHECK(e.plane_forces_B()[6] == Eigen::Vector3d::Zero());
  const double v0 = e.velocities_B()[0].z(), t0 = e.time_s();
  while (e.time_s() < 0.2) e.step();
  CHECK(e.velocities_B()[0].z() == Approx(v0 - g * (e.time_s() - t0)).epsilon(1e-9));
  CHECK(e.positions_B()[0].z() < -0.10 - r);  // below the open door (fell 11 mm)
  CHECK(e.plane_forces_B()[6] == Eigen::Vector3d::Zero());
}

TEST_CASE("scene devices: a gas-jet pulse pushes only while the valve is open") {
  const double r = 0.002, depth = 0.03;
  // 3 cm below the nozzle (0.05, -0.05, 0.03) on its axis.
  DeviceScene d("gas_jet", one_grain({0.05, -0.05, 0.03 - depth}, r),
                "[gas_jet]\nt_s = [0.02]\nvalve_open_s = [0.01]\ntank_pa = [600.0]\n");
  Engine e = build_engine(d.scene, d.grains);
  const GasJetPulseDef jet = d.scene.engine.gas_jets.at(0);
  while (e.time_s() + e.dt_s() < jet.t_open_s) {  // every force pass before the valve opens
    e.step();
    REQUIRE(e.velocities_B()[0] == Eigen::Vector3d::Zero());
  }
  e.step();  // its first force pass at t >= t_open_s
  CHECK(e.velocities_B()[0].z() < 0.0);
  while (e.time_s() < 0.035) e.step();
  const Eigen::Vector3d v = e.velocities_B()[0];
  // p pi r^2 / m integrated over the pulse's blow-down, at the starting distance (the grain
  // moves 0.3 mm of its 30 mm during the pulse).
  const double q = depth / jet.length_scale_m;
  const double a0 = jet.pressure_pa / (1 + q * q) * std::numbers::pi * r * r / e.masses_kg()[0];
  const double dv = a0 * jet.decay_time_s * (1 - std::exp(-jet.open_s / jet.decay_time_s));
  CHECK(-v.z() == Approx(dv).epsilon(0.05));
  CHECK(v.x() == 0.0);
  e.step(10);  // closed: the grain coasts
  CHECK(e.velocities_B()[0] == v);
}

TEST_CASE("scene devices: a vibrator period of too few time steps is refused at build") {
  // dt = 134 us here: 5 kHz is 1.5 steps a period.
  DeviceScene d("vibrator_fast", one_grain({0.0, 0.0, -0.1}),
                "[[vibrator]]\nid = 0\nt_s = [0.0]\non = [true]\nfreq_hz = [5000.0]\n"
                "amplitude_m = [1.0e-6]\n");
  CHECK_THROWS_WITH(
      build_engine(d.scene, d.grains),
      Catch::Contains("[[vibrator]] id 0 at 5000 Hz") && Catch::Contains("fewer than 20"));
}
