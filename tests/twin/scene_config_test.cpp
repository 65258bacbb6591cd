// Scene configuration (twin/src/scene_config.cpp): the shipped scenes parse, every section maps
// to the engine definition (the device tables and the field with exact values), and bad input
// names file:line:key.
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <numbers>

#include "aosat/common/toml_config.hpp"
#include "aosat/twin/lammps_data.hpp"
#include "aosat/twin/scene_config.hpp"
#include "temp_dir.hpp"

using namespace aosat::twin;

namespace {
const std::string kMinimal = R"([scene]
name = "t"

[[material]]
name = "regolith"

[grains]
source = "gas"
)";

std::string error_of(const std::string& text) {
  try {
    parse_scene(text, "s.toml");
  } catch (const std::exception& e) {
    return e.what();
  }
  return "no error";
}
}  // namespace

TEST_CASE("scene: every shipped configs/twin scene parses") {
  const std::filesystem::path dir = std::string(AOSAT_CONFIG_DIR) + "/twin";
  int n = 0;
  for (const auto& f : std::filesystem::directory_iterator(dir)) {
    if (f.path().extension() != ".toml") continue;
    INFO(f.path());
    Scene s = load_scene(f.path());
    CHECK_FALSE(s.name.empty());
    CHECK(s.engine.planes.size() == (s.door_plane < 0 ? 6u : 7u));  // the chamber (+ a door)
    CHECK(s.engine.taxels.size() == 142);
    ++n;
  }
  CHECK(n >= 4);
}

TEST_CASE("scene: the shipped devices scene builds its grains on the door's stowed side") {
  const Scene s = load_scene(std::string(AOSAT_CONFIG_DIR) + "/twin/devices_3rpm.toml");
  REQUIRE(s.door_plane == 6);
  CHECK(s.engine.planes[6].open_at_s == 0.5);
  CHECK(s.engine.beads.size() == 2);
  CHECK(s.engine.gas_jets.size() == 2);
  CHECK(s.engine.vibrators[3].commands.size() == 2);
  const GrainSample g = build_grains(s);
  CHECK(g.size() == 2000);
  for (std::size_t i = 0; i < g.size(); ++i)
    REQUIRE(g.position_B_m[i].z() - g.radius_m[i] >= -0.06);
  Engine e = build_engine(s, g);
  e.step(10);
  CHECK(e.grain_count() == 2000);
}

TEST_CASE("scene: the Fig. 2 scene spins at 0.25 RPM about +X with the paper's gas") {
  Scene s = load_scene(std::string(AOSAT_CONFIG_DIR) + "/twin/fig2_gas_025rpm.toml");
  const auto w = s.engine.spin.at(10.0).omega_BN_B_rad_s;
  CHECK(w.x() == Approx(0.25 * 2 * std::numbers::pi / 60).epsilon(1e-12));
  CHECK(w.y() == 0);
  CHECK(s.grains.source == GrainSource::gas);
  CHECK(s.grains.gas.physical_grain_count == 100000);
  CHECK(s.grains.gas.velocity_rms_m_s == 0.01);
  CHECK(s.grains.gas.sizes.diameter_min_m == 0.001);  // from the geometry (ICD section 5)
  CHECK(s.grains.gas.sizes.exponent == -3.0);
  CHECK(s.engine.contact.law == NormalLaw::linear);
  CHECK(s.engine.contact.k_n_n_per_m == 40.0);
  CHECK(s.material_names == std::vector<std::string>{"regolith", "wall"});
  CHECK(s.engine.planes[0].material == 1);  // walls are "wall"
  CHECK(s.output.frame_every_s == 1.0);
}

TEST_CASE("scene: spin series and penetrometer motion reach the engine definition") {
  Scene s = load_scene(std::string(AOSAT_CONFIG_DIR) + "/twin/penetrometer_3rpm.toml");
  CHECK(s.engine.spin.at(5.0).omega_BN_B_rad_s.x() ==
        Approx((0.25 + 0.5 * 2.75) * 2 * std::numbers::pi / 60).epsilon(1e-12));
  CHECK(s.engine.spin.at(100.0).omega_BN_B_rad_s.x() == Approx(3.0 * 2 * std::numbers::pi / 60));
  CHECK(s.engine.plate.enabled);
  CHECK(s.engine.plate.extension_m.back() == 0.18);
  CHECK(s.grains.source == GrainSource::checkpoint);
  CHECK(s.grains.file.filename() == "bed_025rpm.ckpt");
  CHECK(s.grains.file.parent_path().filename() == "twin");  // resolved against the scene folder
}

TEST_CASE("scene: fidelity knobs go to the generator and the contact model") {
  Scene s = parse_scene(kMinimal + R"(
[fidelity]
keep_diameter_min_m = 0.002
coarse_grain_factor = 2.0
grain_count = 300
stiffness_scale = 0.1
rolling = false
coriolis = false
)",
                        "s.toml");
  CHECK(s.grains.gas.fidelity.keep_diameter_min_m == 0.002);
  CHECK(s.grains.gas.fidelity.coarse_grain_factor == 2.0);
  CHECK(s.grains.gas.fidelity.grain_count == 300);
  CHECK(s.engine.contact.stiffness_scale == 0.1);
  CHECK_FALSE(s.engine.contact.rolling);
  CHECK_FALSE(s.engine.coriolis);
  auto g = build_grains(s);
  CHECK(g.size() == 300);
  for (double r : g.radius_m) CHECK(2 * r >= 0.004 - 1e-15);  // 2 mm kept minimum, x2 coarse
}

TEST_CASE("scene: a spin series of whole omega vectors reaches the engine exactly") {
  const Scene s = parse_scene(kMinimal +
                                  "[spin.series]\nt_s = [0.0, 2.0]\n"
                                  "omega_x_rad_s = [0.026, 0.052]\n"
                                  "omega_y_rad_s = [1e-4, -2e-4]\n"
                                  "omega_z_rad_s = [0.0, 3e-5]\n",
                              "s.toml");
  REQUIRE(s.engine.spin.t_s.size() == 2);
  CHECK(s.engine.spin.omega_BN_B_rad_s[0] == Eigen::Vector3d(0.026, 1e-4, 0.0));
  CHECK(s.engine.spin.omega_BN_B_rad_s[1] == Eigen::Vector3d(0.052, -2e-4, 3e-5));
  // piecewise linear between the samples, omega_dot the slope
  const auto mid = s.engine.spin.at(1.0);
  CHECK(mid.omega_BN_B_rad_s.y() == Approx(-0.5e-4).epsilon(1e-12));
  CHECK(mid.omega_dot_BN_B_rad_s2.x() == Approx(0.013).epsilon(1e-12));
  CHECK_THAT(error_of(kMinimal + "[spin.series]\nt_s = [0.0, 1.0]\nrpm = [1.0, 1.0]\n"
                                 "omega_x_rad_s = [0.1, 0.1]\n"),
             Catch::Contains("spin.series.rpm") && Catch::Contains("either rpm or omega"));
  CHECK_THAT(error_of(kMinimal + "[spin.series]\nt_s = [0.0, 1.0]\nomega_x_rad_s = [0.1, 0.1]\n"
                                 "omega_y_rad_s = [0.0, 0.0]\n"),
             Catch::Contains("spin.series.omega_z_rad_s") && Catch::Contains("all three"));
  CHECK_THAT(error_of(kMinimal + "[spin.series]\nt_s = [0.0, 1.0]\nomega_x_rad_s = [0.1]\n"
                                 "omega_y_rad_s = [0.0, 0.0]\nomega_z_rad_s = [0.0, 0.0]\n"),
             Catch::Contains("spin.series.omega_x_rad_s") && Catch::Contains("one value per"));
}

TEST_CASE("scene: [fidelity] sleep and its thresholds reach EngineDef::sleep") {
  Scene off = parse_scene(kMinimal, "s.toml");
  CHECK_FALSE(off.engine.sleep.enabled);  // off by default
  Scene s = parse_scene(kMinimal + R"(
[fidelity]
sleep = true
sleep_acceleration_m_s2 = 0.002
wake_acceleration_m_s2 = 0.05
sleep_field_change_m_s2 = 0.001
sleep_speed_m_s = 1e-5
sleep_after_s = 0.2
)",
                        "s.toml");
  CHECK(s.engine.sleep.enabled);
  CHECK(s.engine.sleep.acceleration_m_s2 == 0.002);
  CHECK(s.engine.sleep.wake_acceleration_m_s2 == 0.05);
  CHECK(s.engine.sleep.field_change_m_s2 == 0.001);
  CHECK(s.engine.sleep.speed_m_s == 1e-5);
  CHECK(s.engine.sleep.after_s == 0.2);
  CHECK_THAT(error_of(kMinimal + "[fidelity]\nsleep = true\nwake_acceleration_m_s2 = 1e-4\n"),
             Catch::Contains("fidelity.wake_acceleration_m_s2") &&
                 Catch::Contains("above sleep_acceleration_m_s2"));
}

TEST_CASE("scene: unknown keys and bad values name file, line and key") {
  CHECK_THAT(error_of(kMinimal + "\n[spin]\nrpm = 1.0\nrmp = 2.0\n"),
             Catch::Contains("s.toml:12") && Catch::Contains("spin.rmp") &&
                 Catch::Contains("unknown key"));
  CHECK_THAT(error_of(kMinimal + "[contact]\nlaw = \"jkr\"\n"),
             Catch::Contains("s.toml:10") && Catch::Contains("contact.law") &&
                 Catch::Contains("linear, hooke, hertz"));
  CHECK_THAT(error_of(kMinimal + "[walls]\nmaterial = \"steel\"\n"),
             Catch::Contains("walls.material") && Catch::Contains("unknown material 'steel'"));
  CHECK_THAT(error_of(kMinimal + "[spin.series]\nt_s = [0.0, 1.0]\nrpm = [1.0]\n"),
             Catch::Contains("spin.series.rpm"));
  CHECK_THAT(error_of(kMinimal + "[spin.series]\nt_s = [1.0, 0.5]\nrpm = [1.0, 2.0]\n"),
             Catch::Contains("strictly increasing"));
  CHECK_THAT(error_of(kMinimal + "[fidelity]\ncoarse_grain_factor = 0.5\n"),
             Catch::Contains("fidelity.coarse_grain_factor") && Catch::Contains("outside [1"));
  CHECK_THAT(error_of("[scene]\nname = \"t\"\n[grains]\n"), Catch::Contains("[[material]]"));
  CHECK_THAT(error_of(kMinimal + "file = \"x.data\"\n"),
             Catch::Contains("grains.file") && Catch::Contains("only for source"));
  CHECK_THAT(error_of("[scene]\nname = \n"),
             Catch::Contains("s.toml:2") && Catch::Contains("TOML syntax"));
  CHECK_THAT(error_of(kMinimal + "[[material]]\nname = \"regolith\"\n"),
             Catch::Contains("defined twice"));
  CHECK_THAT(error_of(kMinimal + "[penetrometer]\nt_s = [0.0]\nextension_m = [0.5]\n"),
             Catch::Contains("penetrometer.extension_m") && Catch::Contains("stroke"));
  CHECK_THROWS_WITH(load_scene("/nonexistent/scene.toml"),
                    Catch::Contains("cannot open scene file"));
}

TEST_CASE("scene: a LAMMPS grain source outside the chamber is refused with the grain id") {
  Scene s = parse_scene(R"([scene]
name = "t"
[[material]]
name = "regolith"
[grains]
source = "lammps"
file = ")" + std::string(AOSAT_SOURCE_DIR) +
                            R"(/../shared/bench/lammps/data/bed20k.data"
)",
                        "s.toml");
  if (!std::filesystem::exists(s.grains.file)) {
    WARN("skipped: " << s.grains.file << " not found");
    return;
  }
  // The peer bed lies in [0, 0.1] x [0, 0.1] x [0, 0.04]: 0.3 m down puts it below the floor.
  s.grains.offset_B_m = Eigen::Vector3d(0, 0, -0.3);
  CHECK_THROWS_WITH(build_grains(s), Catch::Contains("lies outside the chamber"));
  s.grains.offset_B_m = Eigen::Vector3d(-0.05, -0.05, -0.16);
  auto g = build_grains(s);
  CHECK(g.size() == 20000);
}

namespace {
// Every device table at once, as a run would be written from the EVENT packets of a pass.
const std::string kDevices = R"([scene]
name = "devices"

[[material]]
name = "regolith"

[[material]]
name = "aluminium"
density_kg_m3 = 2700.0

[[material]]
name = "steel"

[field]
uniform_acceleration_m_s2 = [0.25, -0.5, -9.81]

[[vibrator]]
id = 3
t_s = [1.5, 2.25]
on = [true, false]
freq_hz = [40.0, 40.0]
amplitude_m = [2.0e-5, 2.0e-5]

[[vibrator]]
id = 11
t_s = [0.5]
on = [true]
freq_hz = [120.0]
amplitude_m = [5.0e-6]

[gas_jet]
t_s = [3.0, 4.0]
valve_open_s = [0.05, 0.125]
tank_pa = [600.0, 512.5]
decay_time_s = 0.02

[[bead]]
index = 4
t_s = 5.0
speed_m_s = 0.4875

[[bead]]
index = 0
t_s = 6.5
speed_m_s = 1.0
material = "steel"

[door]
point_m = [0.0, 0.0, -0.10]
normal = [0.0, 0.0, -2.0]
open_t_s = 0.75

[grains]
source = "gas"
region_max_m = [0.10, 0.10, -0.10]
)";

std::string devices_with(const std::string& from, const std::string& to) {
  std::string text = kDevices;
  const auto at = text.find(from);
  REQUIRE(at != std::string::npos);
  return text.replace(at, from.size(), to);
}
}  // namespace

TEST_CASE("scene: [field] sets the engine's uniform acceleration exactly") {
  const Scene s = parse_scene(kDevices, "s.toml");
  CHECK(s.engine.uniform_acceleration_B_m_s2 == Eigen::Vector3d(0.25, -0.5, -9.81));
  CHECK(parse_scene(kMinimal, "s.toml").engine.uniform_acceleration_B_m_s2 ==
        Eigen::Vector3d::Zero());
}

TEST_CASE("scene: [[vibrator]] commands reach the chamber vibrator of that id") {
  const Scene s = parse_scene(kDevices, "s.toml");
  REQUIRE(s.engine.vibrators.size() == 12);
  for (const auto& v : s.engine.vibrators) {
    INFO("vibrator " << v.id);
    if (v.id == 3) {
      REQUIRE(v.commands.size() == 2);
      CHECK(v.commands[0].t_s == 1.5);
      CHECK(v.commands[0].on);
      CHECK(v.commands[0].freq_hz == 40.0);
      CHECK(v.commands[0].amplitude_m == 2.0e-5);
      CHECK(v.commands[1].t_s == 2.25);
      CHECK_FALSE(v.commands[1].on);
      // Vibrator 3 is the first on the +X wall (geometry: -X, +X, -Y, +Y, three each).
      CHECK(v.centre_B == Eigen::Vector3d(0.10, -0.05, -0.14));
      CHECK(s.engine.planes[std::size_t(v.plane_wall)].name == "wall_x_max");
    } else if (v.id == 11) {
      REQUIRE(v.commands.size() == 1);
      CHECK(v.commands[0].t_s == 0.5);
      CHECK(v.commands[0].freq_hz == 120.0);
      CHECK(v.commands[0].amplitude_m == 5.0e-6);
    } else {
      CHECK(v.commands.empty());
    }
  }
}

TEST_CASE("scene: [gas_jet] pulses are GasJetPulseDefs from the geometry's nozzle") {
  const Scene s = parse_scene(kDevices, "s.toml");
  REQUIRE(s.engine.gas_jets.size() == 2);
  const GasJetPulseDef& a = s.engine.gas_jets[0];
  const GasJetPulseDef& b = s.engine.gas_jets[1];
  CHECK(a.t_open_s == 3.0);
  CHECK(a.open_s == 0.05);
  CHECK(a.pressure_pa == 600.0);
  CHECK(b.t_open_s == 4.0);
  CHECK(b.open_s == 0.125);
  CHECK(b.pressure_pa == 512.5);
  for (const auto& p : s.engine.gas_jets) {
    CHECK(p.nozzle_B == Eigen::Vector3d(0.05, -0.05, 0.03));  // ICD section 5
    CHECK(p.direction_B == Eigen::Vector3d(0, 0, -1));
    CHECK(p.decay_time_s == 0.02);
    CHECK(p.half_angle_rad == GasJetPulseDef{}.half_angle_rad);  // the model's defaults
    CHECK(p.length_scale_m == GasJetPulseDef{}.length_scale_m);
  }
}

TEST_CASE("scene: [[bead]] shots leave the geometry's muzzle along -Z with their speed") {
  const Scene s = parse_scene(kDevices, "s.toml");
  REQUIRE(s.engine.beads.size() == 2);
  const BeadShotDef& a = s.engine.beads[0];
  const BeadShotDef& b = s.engine.beads[1];
  CHECK(a.index == 4);
  CHECK(a.t_s == 5.0);
  CHECK(a.velocity_B == Eigen::Vector3d(0, 0, -0.4875));
  CHECK(a.material == 1);  // "aluminium" when the table names none
  CHECK(b.index == 0);
  CHECK(b.t_s == 6.5);
  CHECK(b.velocity_B == Eigen::Vector3d(0, 0, -1.0));
  CHECK(b.material == 2);
  for (const auto& bead : s.engine.beads) {
    CHECK(bead.muzzle_B == Eigen::Vector3d(-0.05, 0.05, 0.03));  // ICD section 5
    CHECK(bead.radius_m == 0.5 * 0.0025);
    CHECK(bead.density_kg_m3 == 2700.0);
  }
}

TEST_CASE("scene: [door] is a seventh plane that opens at open_t_s") {
  const Scene s = parse_scene(kDevices, "s.toml");
  REQUIRE(s.engine.planes.size() == 7);
  REQUIRE(s.door_plane == 6);
  const PlaneWallDef& d = s.engine.planes[6];
  CHECK(d.name == "door");
  CHECK(d.point_B == Eigen::Vector3d(0, 0, -0.10));
  CHECK(d.normal_B == Eigen::Vector3d(0, 0, -1));  // normalised
  CHECK(d.open_at_s == 0.75);
  CHECK(d.material == 0);  // the walls' material
  for (int p = 0; p < 6; ++p) CHECK(std::isinf(s.engine.planes[std::size_t(p)].open_at_s));
  // Without open_t_s the door stays shut.
  const Scene shut =
      parse_scene(kMinimal +
                      "region_min_m = [-0.1, -0.1, -0.05]\n[door]\npoint_m = [0.0, 0.0, -0.06]\n"
                      "normal = [0.0, 0.0, 1.0]\nmaterial = \"regolith\"\n",
                  "s.toml");
  REQUIRE(shut.engine.planes.size() == 7);
  CHECK(shut.engine.planes[6].normal_B == Eigen::Vector3d(0, 0, 1));
  CHECK(std::isinf(shut.engine.planes[6].open_at_s));
  CHECK(parse_scene(kMinimal, "s.toml").door_plane == -1);
}

TEST_CASE("scene: bad device values name the table and key") {
  const auto error = [](const std::string& from, const std::string& to) {
    return error_of(devices_with(from, to));
  };
  CHECK_THAT(error("id = 3\n", "id = 12\n"), Catch::Contains("vibrator.id") &&
                                                 Catch::Contains("no vibrator 12") &&
                                                 Catch::Contains("0, 1, 2"));
  CHECK_THAT(error("id = 11\n", "id = 3\n"),
             Catch::Contains("vibrator.id") && Catch::Contains("given twice"));
  CHECK_THAT(error("t_s = [1.5, 2.25]", "t_s = [1.5, 1.5]"),
             Catch::Contains("vibrator.t_s") && Catch::Contains("strictly increasing"));
  CHECK_THAT(error("on = [true, false]", "on = [true]"),
             Catch::Contains("vibrator.on") && Catch::Contains("one value per t_s"));
  CHECK_THAT(error("on = [true, false]", "on = [1, 0]"),
             Catch::Contains("vibrator.on") && Catch::Contains("true / false"));
  CHECK_THAT(error("amplitude_m = [2.0e-5, 2.0e-5]", "amplitude_m = [20.0, 20.0]"),
             Catch::Contains("vibrator.amplitude_m") && Catch::Contains("entry 0 = 20"));
  CHECK_THAT(error("freq_hz = [40.0, 40.0]", "freq_hz = [40.0, -1.0]"),
             Catch::Contains("vibrator.freq_hz") && Catch::Contains("entry 1 = -1"));
  CHECK_THAT(error("t_s = [3.0, 4.0]", "t_s = [3.0, 3.01]"), Catch::Contains("gas_jet.t_s") &&
                                                                 Catch::Contains("has closed") &&
                                                                 Catch::Contains("one valve"));
  CHECK_THAT(error("t_s = [3.0, 4.0]", "t_s = [4.0, 3.0]"),
             Catch::Contains("gas_jet.t_s") && Catch::Contains("strictly increasing"));
  CHECK_THAT(error("valve_open_s = [0.05, 0.125]", "valve_open_s = [0.05, 70.0]"),
             Catch::Contains("gas_jet.valve_open_s") && Catch::Contains("65.535"));
  CHECK_THAT(error("tank_pa = [600.0, 512.5]", "tank_pa = [600.0]"),
             Catch::Contains("gas_jet.tank_pa") && Catch::Contains("one value per t_s"));
  CHECK_THAT(error("index = 4\n", "index = 10\n"),
             Catch::Contains("bead.index") && Catch::Contains("0..9"));
  CHECK_THAT(error("index = 4\n", "index = 0\n"),
             Catch::Contains("bead.index") && Catch::Contains("fired twice"));
  CHECK_THAT(error("speed_m_s = 0.4875", "speed_m_s = 0.05"),
             Catch::Contains("bead.speed_m_s") && Catch::Contains("outside [0.1, 1]"));
  CHECK_THAT(error("speed_m_s = 1.0", "speed_m_s = 1.5"),
             Catch::Contains("bead.speed_m_s") && Catch::Contains("outside [0.1, 1]"));
  CHECK_THAT(error("t_s = 6.5", "t_s = 4.0"),
             Catch::Contains("bead.t_s") && Catch::Contains("firing order"));
  // 0.4875 m/s clears a 2.5 mm bead in 5.13 ms.
  CHECK_THAT(error("t_s = 6.5", "t_s = 5.004"),
             Catch::Contains("bead.t_s") && Catch::Contains("still in the muzzle"));
  CHECK_THAT(error("material = \"steel\"", "material = \"lead\""),
             Catch::Contains("bead.material") && Catch::Contains("unknown material 'lead'"));
  CHECK_THAT(error("name = \"aluminium\"", "name = \"aluminum\""),
             Catch::Contains("bead.material") && Catch::Contains("\"aluminium\""));
  CHECK_THAT(error("normal = [0.0, 0.0, -2.0]", "normal = [0.0, 1.0, -1.0]"),
             Catch::Contains("door.normal") && Catch::Contains("one chamber axis"));
  CHECK_THAT(error("point_m = [0.0, 0.0, -0.10]", "point_m = [0.0, 0.0, 0.04]"),
             Catch::Contains("door.point_m") && Catch::Contains("strictly inside"));
  CHECK_THAT(error("open_t_s = 0.75", "open_t_s = -1.0"),
             Catch::Contains("door.open_t_s") && Catch::Contains("outside [0"));
  // The gas region must be on the door's stowed side (here below z = -0.10).
  CHECK_THAT(error("region_max_m = [0.10, 0.10, -0.10]", "region_max_m = [0.10, 0.10, -0.09]"),
             Catch::Contains("grains.region_max_m") && Catch::Contains("[door]"));
  // A bead fired from the far side of a door that is still shut.
  CHECK_THAT(error("open_t_s = 0.75", "open_t_s = 5.5"),
             Catch::Contains("bead.t_s") && Catch::Contains("before the door opens"));
  CHECK_THAT(error("uniform_acceleration_m_s2 = [0.25, -0.5, -9.81]",
                   "uniform_acceleration_m_s2 = [0.0, 0.0]"),
             Catch::Contains("field.uniform_acceleration_m_s2") && Catch::Contains("3 numbers"));
  CHECK_THAT(error("uniform_acceleration_m_s2 = [0.25, -0.5, -9.81]",
                   "uniform_acceleration_m_s2 = [0.0, 0.0, nan]"),
             Catch::Contains("field.uniform_acceleration_m_s2") && Catch::Contains("finite"));
  CHECK_THAT(error("[field]\n", "[field]\ng = 1.0\n"),
             Catch::Contains("field.g") && Catch::Contains("unknown key"));
  // Vibrators and the muzzle belong to the chamber, not to a [walls] box.
  CHECK_THAT(error_of(devices_with("[field]\n",
                                   "[walls]\nbox_min_m = [0.0, 0.0, -0.16]\n"
                                   "box_max_m = [0.1, 0.1, 0.0]\n[field]\n")),
             Catch::Contains("vibrator.id") && Catch::Contains("[walls] box"));
}

TEST_CASE("scene: a file grain on the far side of the door is refused with its id") {
  const auto path = aosat::testing::process_temp_root() /
                    ("aosat_scene_door_" + std::to_string(::getpid()) + ".data");
  GrainSample g;
  g.push(1, 0, 0.002, 3000.0, {0, 0, -0.15}, {0, 0, 0});  // below the door: stowed
  g.push(2, 0, 0.002, 3000.0, {0, 0, -0.05}, {0, 0, 0});  // above it
  write_lammps_data(path, g, Eigen::Vector3d(-0.1, -0.1, -0.16), Eigen::Vector3d(0.1, 0.1, 0.04));
  const std::string text = R"([scene]
name = "t"
[[material]]
name = "regolith"
[door]
point_m = [0.0, 0.0, -0.10]
normal = [0.0, 0.0, -1.0]
[grains]
source = "lammps"
file = ")" + path.string() +
                           "\"\n";
  const Scene s = parse_scene(text, "s.toml");
  CHECK_THROWS_WITH(build_grains(s), Catch::Contains("grain id 2") &&
                                         Catch::Contains("far side of the scene's [door]"));
  std::filesystem::remove(path);
}

TEST_CASE("scene: sort_cell_m puts file grains in the engine's spatial order") {
  const auto path = aosat::testing::process_temp_root() /
                    ("aosat_scene_sort_" + std::to_string(::getpid()) + ".data");
  GrainSample g;
  for (int k = 0; k < 40; ++k)  // apart along x, in reverse order
    g.push(k + 1, 0, 0.001, 3000.0, {0.09 - 0.0045 * k, 0.0, -0.1}, {0, 0, 0});
  write_lammps_data(path, g, Eigen::Vector3d(-0.1, -0.1, -0.16), Eigen::Vector3d(0.1, 0.1, 0.04));
  const std::string text = R"([scene]
name = "t"
[[material]]
name = "regolith"
[grains]
source = "lammps"
sort_cell_m = 0.004
file = ")" + path.string() +
                           "\"\n";
  const Scene s = parse_scene(text, "s.toml");
  CHECK(s.grains.sort_cell_m == 0.004);
  GrainSample expected = g;
  expected.sort_spatially(0.004);
  const GrainSample got = build_grains(s);
  CHECK(got.id == expected.id);
  CHECK(got.id.front() == 40);  // the grain at the smallest x first
  std::filesystem::remove(path);
}
