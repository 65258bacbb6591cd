// `aosat twin` (services/aosat/cmd_twin.cpp) end to end on a three-grain scene: /parameters holds
// the engine's numbers as HDF5 doubles, bit for bit; the contact count and the contact network
// come out as docs/twin_products.md says; the time-step restitution check is printed, and warns
// at dt factor 10.
#include <hdf5.h>
#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <string>
#include <type_traits>
#include <vector>

#include "aosat/twin/scene_config.hpp"
#include "aosat/twin/time_step_check.hpp"
#include "run_process.hpp"

using namespace aosat::testing;

namespace {

// Grain 0 on the floor of the box (z = -0.16 m), grain 1 on top of it, grain 2 apart; the
// spin's centrifugal field (10 RPM: 0.17 m/s^2 at the floor) presses the first two down. Their
// overlaps are those of rest (floor 2 m a / k = 4.35e-9 m, pair m a / k = 2.16e-9 m), so the
// contacts hold for the whole run.
const char* kGrains = R"(LAMMPS data file

3 atoms
1 atom types

-0.02 0.02 xlo xhi
-0.02 0.02 ylo yhi
-0.16 -0.12 zlo zhi

Atoms # sphere

1 1 0.002 3000 0 0 -0.159000004354659
2 1 0.002 3000 0 0 -0.157000006518208
3 1 0.002 3000 0.01 0 -0.14
)";

std::string scene(const std::string& contact, const std::string& output) {
  return R"([scene]
name = "cli contacts"

[[material]]
name = "regolith"
e_n = 0.3

[contact]
)" + contact +
         R"(

[walls]
box_min_m = [-0.02, -0.02, -0.16]
box_max_m = [0.02, 0.02, -0.12]

[spin]
rpm = 10.0

[grains]
source = "lammps"
file = "grains.data"

[output]
frame_every_steps = 100
)" + output +
         "\n";
}

void write(const std::filesystem::path& p, const std::string& text) {
  std::ofstream(p) << text;
}

hid_t open_h5(const std::filesystem::path& p) {
  const hid_t f = H5Fopen(p.string().c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  REQUIRE(f >= 0);
  return f;
}

template <class T>
T scalar_attr(hid_t f, const char* name, hid_t mem_type) {
  const hid_t g = H5Gopen2(f, "parameters", H5P_DEFAULT);
  REQUIRE(g >= 0);
  const hid_t a = H5Aopen(g, name, H5P_DEFAULT);
  REQUIRE(a >= 0);
  const hid_t t = H5Aget_type(a);
  CHECK(H5Tget_class(t) == (std::is_same_v<T, double> ? H5T_FLOAT : H5T_INTEGER));
  T v{};
  H5Aread(a, mem_type, &v);
  H5Tclose(t);
  H5Aclose(a);
  H5Gclose(g);
  return v;
}

template <class T>
std::vector<T> dataset(hid_t f, const char* path, hid_t mem_type) {
  const hid_t d = H5Dopen2(f, path, H5P_DEFAULT);
  REQUIRE(d >= 0);
  const hid_t sp = H5Dget_space(d);
  std::vector<T> v(std::size_t(H5Sget_simple_extent_npoints(sp)));
  if (!v.empty()) H5Dread(d, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  H5Sclose(sp);
  H5Dclose(d);
  return v;
}

bool same_bits(double a, double b) {
  return std::memcmp(&a, &b, sizeof a) == 0;
}

}  // namespace

TEST_CASE("aosat twin: /parameters numbers are the engine's bit for bit, and the contacts recorded") {
  const auto dir = scratch_dir("twin-params");
  write(dir / "grains.data", kGrains);
  write(dir / "s.toml", scene("dt_s = 3.53e-6", "contact_network = true"));
  const auto out = dir / "t.h5";
  const auto r = run(
      {AOSAT_EXE, "twin", (dir / "s.toml").string(), "--out", out.string(), "--steps", "300"}, dir);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.err, Catch::Contains("head-on restitution at this step"));
  CHECK_THAT(r.err, !Catch::Contains("warning"));

  // The engine the CLI built, built again here from the same scene.
  using namespace aosat::twin;
  const Scene sc = load_scene(dir / "s.toml");
  const Engine engine = build_engine(sc, build_grains(sc));
  const hid_t f = open_h5(out);
  const double dt = scalar_attr<double>(f, "dt_s", H5T_NATIVE_DOUBLE);
  CHECK(same_bits(dt, 3.53e-6));
  CHECK(same_bits(dt, engine.dt_s()));
  CHECK(same_bits(scalar_attr<double>(f, "contact_time_s", H5T_NATIVE_DOUBLE),
                  engine.contact_time_s()));
  CHECK(same_bits(scalar_attr<double>(f, "dt_factor", H5T_NATIVE_DOUBLE),
                  engine.contact_time_s() / engine.dt_s()));
  CHECK(scalar_attr<std::int64_t>(f, "steps", H5T_NATIVE_INT64) == 300);
  CHECK(scalar_attr<std::int64_t>(f, "frame_every_steps", H5T_NATIVE_INT64) == 100);
  const TimeStepReport check = check_time_step_restitution(engine);
  CHECK(same_bits(scalar_attr<double>(f, "restitution_check_relative_error", H5T_NATIVE_DOUBLE),
                  check.worst_pair().relative_error));

  // Counts: from the first frame after the start (the engine has no force pass at step 0).
  CHECK(dataset<std::int64_t>(f, "observables/contact_count/step", H5T_NATIVE_INT64) ==
        std::vector<std::int64_t>{100, 200, 300});
  CHECK(dataset<std::int64_t>(f, "observables/contact_count/value", H5T_NATIVE_INT64) ==
        std::vector<std::int64_t>{1, 1, 1, 1, 1, 1});
  // The network: per frame the pair (0, 1) and grain 0 on the floor (wall 0).
  CHECK(dataset<std::int64_t>(f, "contact_network/step", H5T_NATIVE_INT64) ==
        std::vector<std::int64_t>{100, 200, 300});
  CHECK(dataset<std::int64_t>(f, "contact_network/offset", H5T_NATIVE_INT64) ==
        std::vector<std::int64_t>{0, 2, 4});
  CHECK(dataset<std::int64_t>(f, "contact_network/count", H5T_NATIVE_INT64) ==
        std::vector<std::int64_t>{2, 2, 2});
  CHECK(dataset<std::int64_t>(f, "contact_network/i", H5T_NATIVE_INT64) ==
        std::vector<std::int64_t>{0, 0, 0, 0, 0, 0});
  CHECK(dataset<std::int64_t>(f, "contact_network/j", H5T_NATIVE_INT64) ==
        std::vector<std::int64_t>{1, -1, 1, -1, 1, -1});
  CHECK(dataset<std::int32_t>(f, "contact_network/wall", H5T_NATIVE_INT32) ==
        std::vector<std::int32_t>{-1, 0, -1, 0, -1, 0});
  const auto fn = dataset<double>(f, "contact_network/force_normal", H5T_NATIVE_DOUBLE);
  REQUIRE(fn.size() == 18);
  // At rest in the centrifugal field w^2 |z|: grain 1 presses grain 0 down with m a1, the floor
  // pushes grain 0 up with m (a0 + a1).
  const double w = 10.0 * 2.0 * M_PI / 60.0, m = engine.masses_kg()[0];
  const double a0 = w * w * 0.159, a1 = w * w * 0.157;
  for (int row = 0; row < 6; ++row) {
    // Along z (the Coriolis force of their small vertical motion tilts the pair a hair in y).
    CHECK(std::abs(fn[3 * row]) + std::abs(fn[3 * row + 1]) < 1e-6 * m * a1);
    CHECK(fn[3 * row + 2] == Approx(row % 2 == 0 ? -m * a1 : m * (a0 + a1)).epsilon(1e-3));
  }
  H5Fclose(f);

  // Without contact_network: no group (the count stays).
  write(dir / "s2.toml", scene("dt_s = 3.53e-6", ""));
  const auto out2 = dir / "t2.h5";
  REQUIRE(run({AOSAT_EXE, "twin", (dir / "s2.toml").string(), "--out", out2.string(), "--steps",
               "100", "--quiet"},
              dir)
              .exit_code == 0);
  const hid_t f2 = open_h5(out2);
  CHECK(H5Lexists(f2, "contact_network", H5P_DEFAULT) == 0);
  CHECK(H5Lexists(f2, "observables/contact_count", H5P_DEFAULT) > 0);
  H5Fclose(f2);
  // --contact-network turns it on.
  REQUIRE(run({AOSAT_EXE, "twin", (dir / "s2.toml").string(), "--out", out2.string(), "--steps",
               "100", "--quiet", "--contact-network"},
              dir)
              .exit_code == 0);
  const hid_t f3 = open_h5(out2);
  CHECK(H5Lexists(f3, "contact_network", H5P_DEFAULT) > 0);
  H5Fclose(f3);
  std::filesystem::remove_all(dir);
}

TEST_CASE("aosat twin: at dt factor 10 the restitution error is printed with a warning") {
  const auto dir = scratch_dir("twin-dt-warning");
  write(dir / "grains.data", kGrains);
  write(dir / "s.toml", scene("dt_factor = 10", ""));
  const auto out = dir / "t.h5";
  const auto r = run({AOSAT_EXE, "twin", (dir / "s.toml").string(), "--out", out.string(),
                      "--steps", "10", "--quiet"},
                     dir);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  // --quiet keeps the warning (and only it).
  CHECK_THAT(r.err, Catch::Contains("warning: the time step misses the restitution of "
                                    "regolith-regolith by -6."));
  CHECK_THAT(r.err, !Catch::Contains("steps per contact"));
  const hid_t f = open_h5(out);
  CHECK(scalar_attr<double>(f, "restitution_check_relative_error", H5T_NATIVE_DOUBLE) < -0.03);
  H5Fclose(f);
  std::filesystem::remove_all(dir);
}
