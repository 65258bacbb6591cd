#include <catch2/catch.hpp>

#include "aosat/common/toml_config.hpp"
#include "aosat/geometry/geometry.hpp"

using aosat::geometry::nominal_laboratory;

TEST_CASE("nominal laboratory matches ICD section 5", "[geometry]") {
  const auto lab = nominal_laboratory();
  CHECK(lab.chamber.min_B.z() == -0.16);
  CHECK(lab.taxels.size() == 142);
  CHECK(lab.vibrators.size() == 12);
  CHECK(lab.cameras.size() == 4);
  // Taxel 0 is the -X,-Y corner of the 12 x 11 grid centred on (0,0,-0.16) at 1 cm pitch.
  CHECK(lab.taxels[0].centre_B.x() == Approx(-0.055));
  CHECK(lab.taxels[0].centre_B.y() == Approx(-0.05));
  CHECK(lab.taxels[11].centre_B.x() == Approx(0.055));
  CHECK(lab.taxels[131].centre_B.y() == Approx(0.05));
  CHECK(lab.taxels[132].centre_B.z() == Approx(-0.155));
  CHECK(lab.taxels[141].centre_B.z() == Approx(-0.065));
  CHECK(lab.imus[1].position_B.z() == -0.17);
}

TEST_CASE("camera 0 sees the chamber centre at its principal point", "[geometry]") {
  const auto lab = nominal_laboratory();
  const auto& cam = lab.camera(0);
  Eigen::Vector2d px;
  REQUIRE(cam.project(Eigen::Vector3d(0, 0.0, -0.06), px));
  CHECK(px.x() == Approx(319.5));
  CHECK(px.y() == Approx(239.5));
  // A point lower in the chamber (-Z) appears lower in the image (+row).
  REQUIRE(cam.project(Eigen::Vector3d(0, 0.0, -0.10), px));
  CHECK(px.y() > 239.5);
  CHECK(px.y() == Approx(239.5 + 600 * 0.04 / 0.10));
  // The ray back through that pixel points at the point.
  const Eigen::Vector3d ray = cam.ray_B(px);
  CHECK((ray - (Eigen::Vector3d(0, 0.10, -0.04)).normalized()).norm() < 1e-12);
}

TEST_CASE("unknown geometry key is rejected with file, line and key", "[geometry]") {
  const std::string bad = "[chamber]\nmin_m = [0,0,0]\nmax_m = [1,1,1]\nmax_z = 3\n";
  try {
    aosat::geometry::parse_laboratory(bad, "bad.toml");
    FAIL("expected a ConfigError");
  } catch (const aosat::config::ConfigError& e) {
    CHECK(std::string(e.what()) == "bad.toml:4: chamber.max_z: unknown key");
  }
}
