// LAMMPS data reader/writer (twin/src/lammps_data.cpp): a small hand-written sphere file, the
// peer benchmark's bed20k file, an exact write/read round trip, and malformed files.
#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>

#include "aosat/twin/lammps_data.hpp"
#include "temp_dir.hpp"

using namespace aosat::twin;

namespace {
const char* kSmall = R"(LAMMPS data file via write_data, version 29 Sep 2021, timestep = 0

3 atoms
2 atom types

-0.001 0.101 xlo xhi
-0.001 0.101 ylo yhi
-0.001 0.201 zlo zhi

Atoms # sphere

7 1 0.002 3000 0.01 0.02 0.03 0 0 0
2 2 0.004 2700 0.05 0.05 0.05
5 1 0.010 3000.0 0.08 0.07 0.06 0 0 0

Velocities

2 0.1 0.2 0.3 1 2 3
7 -0.01 0 0 0 0 0.5
5 0 0 -1e-3 0 0 0
)";
}  // namespace

TEST_CASE("lammps data: sphere atoms and velocities are read, sorted by id, SI units") {
  auto d = parse_lammps_data(kSmall, "small.data");
  REQUIRE(d.grains.size() == 3);
  CHECK(d.atom_types == 2);
  CHECK(d.has_velocities);
  CHECK(d.box_lo_m.x() == -0.001);
  CHECK(d.box_hi_m.z() == 0.201);
  CHECK(d.grains.id[0] == 2);
  CHECK(d.grains.id[1] == 5);
  CHECK(d.grains.id[2] == 7);
  CHECK(d.grains.material[0] == 1);  // type 2 -> material 1
  CHECK(d.grains.radius_m[0] == 0.002);
  CHECK(d.grains.density_kg_m3[0] == 2700);
  CHECK(d.grains.position_B_m[2] == Eigen::Vector3d(0.01, 0.02, 0.03));
  CHECK(d.grains.velocity_B_m_s[0] == Eigen::Vector3d(0.1, 0.2, 0.3));
  CHECK(d.grains.omega_B_rad_s[0] == Eigen::Vector3d(1, 2, 3));
  CHECK(d.grains.omega_B_rad_s[2] == Eigen::Vector3d(0, 0, 0.5));
  const double m5 = 3000 * std::numbers::pi / 6 * 1e-6;  // d = 1 cm
  CHECK(d.grains.mass_kg(1) == Approx(m5).epsilon(1e-14));
}

TEST_CASE("lammps data: write then read is an exact round trip") {
  auto d = parse_lammps_data(kSmall, "small.data");
  const auto path = aosat::testing::process_temp_root() / "aosat_lammps_roundtrip.data";
  write_lammps_data(path, d.grains, d.box_lo_m, d.box_hi_m, d.atom_types);
  auto e = read_lammps_data(path);
  REQUIRE(e.grains.size() == d.grains.size());
  for (std::size_t i = 0; i < d.grains.size(); ++i) {
    CHECK(e.grains.id[i] == d.grains.id[i]);
    CHECK(e.grains.radius_m[i] == d.grains.radius_m[i]);
    CHECK(e.grains.position_B_m[i] == d.grains.position_B_m[i]);
    CHECK(e.grains.velocity_B_m_s[i] == d.grains.velocity_B_m_s[i]);
    CHECK(e.grains.omega_B_rad_s[i] == d.grains.omega_B_rad_s[i]);
  }
  std::filesystem::remove(path);
}

TEST_CASE("lammps data: the peer benchmark bed20k file has 20000 grains of 1 to 10 mm") {
  const std::filesystem::path file =
      std::string(AOSAT_SOURCE_DIR) + "/../shared/bench/lammps/data/bed20k.data";
  if (!std::filesystem::exists(file)) {
    WARN("skipped: " << file << " not found");
    return;
  }
  auto d = read_lammps_data(file);
  REQUIRE(d.grains.size() == 20000);
  double dmin = 1, dmax = 0;
  for (double r : d.grains.radius_m) {
    dmin = std::min(dmin, 2 * r);
    dmax = std::max(dmax, 2 * r);
  }
  CHECK(dmin >= 0.001 * (1 - 1e-6));
  CHECK(dmax <= 0.010 * (1 + 1e-6));
  // the bed lies in the lower 4 cm (the data file's cell)
  CHECK(d.grains.upper_B_m().z() <= 0.041);
}

TEST_CASE("lammps data: malformed files give errors naming file and line") {
  auto error_of = [](const std::string& text) {
    try {
      parse_lammps_data(text, "bad.data");
    } catch (const LammpsDataError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string head =
      "title\n\n1 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\n\n";
  CHECK_THAT(error_of(head + "Atoms # sphere\n\n1 1 0.002 3000 0.5 0.5\n"),
             Catch::Contains("bad.data:11:") && Catch::Contains("7 or 10 fields"));
  CHECK_THAT(error_of(head + "Atoms # sphere\n\n1 1 0.002 3000 0.5 0.5 zz\n"),
             Catch::Contains("bad.data:11:") && Catch::Contains("'zz'"));
  CHECK_THAT(error_of(head + "Atoms # atomic\n\n1 1 0.5 0.5 0.5\n"), Catch::Contains("not sphere"));
  CHECK_THAT(error_of(head + "Atoms # sphere\n\n1 3 0.002 3000 0.5 0.5 0.5\n"),
             Catch::Contains("atom type 3 outside 1..1"));
  CHECK_THAT(error_of(head + "Atoms # sphere\n\n1 1 -0.002 3000 0.5 0.5 0.5\n"),
             Catch::Contains("diameter must be positive"));
  CHECK_THAT(error_of(head + "Atoms # sphere\n\n"), Catch::Contains("has 0 lines"));
  CHECK_THAT(error_of("title\n\n1 atoms\n0 1 xlo xhi\n"), Catch::Contains("ylo"));
  CHECK_THAT(
      error_of(head +
               "Atoms # sphere\n\n1 1 0.002 3000 0.5 0.5 0.5\n\nVelocities\n\n9 0 0 0 0 0 0\n"),
      Catch::Contains("unknown atom id 9"));
  CHECK_THAT(error_of(""), Catch::Contains("empty file"));
  CHECK_THAT(error_of("t\n\n1 atoms\nbanana\n"), Catch::Contains("bad.data:4:"));
  CHECK_THROWS_AS(read_lammps_data("/nonexistent/x.data"), LammpsDataError);
}
