// Scene configuration (twin/src/scene_config.cpp): the shipped scenes parse, every section maps
// to the engine definition, and bad input names file:line:key.
#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <numbers>

#include "aosat/common/toml_config.hpp"
#include "aosat/twin/scene_config.hpp"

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
    CHECK(s.engine.planes.size() == 6);
    CHECK(s.engine.taxels.size() == 142);
    ++n;
  }
  CHECK(n >= 3);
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
