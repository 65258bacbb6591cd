// The scene format can write the benchmark driver's uniform-field case by hand: the peer scene
// of bench/twin/twin_bench.cpp (--model hooke --force gravity: the LAMMPS peer's closed box, its
// material and contact law, a uniform 1e-3 m/s^2 along -z, grains in spatial order) written as a
// scene text with [field] uniform_acceleration_m_s2 gives the driver's state hash, bit for bit.
#include <catch2/catch.hpp>
#include <cstdint>
#include <filesystem>
#include <string>

#include "aosat/twin/lammps_data.hpp"
#include "aosat/twin/scene_config.hpp"
#include "run_process.hpp"

using namespace aosat::twin;

namespace {

// 500 grains of 1.8 to 2.2 mm radius on a 4.1 mm lattice 2 mm off the peer box's floor and walls
// (in the peer's coordinates, [0, 0.1] x [0, 0.1] x [0, 0.2] m): the larger neighbours overlap by
// up to 0.3 mm, as do the larger grains and the walls: pairs, walls and the field act from the
// start.
GrainSample peer_grains() {
  GrainSample g;
  std::uint64_t lcg = 12345;
  const auto uniform = [&lcg] {  // Knuth's MMIX LCG: a fixed sequence, no library dependence
    lcg = lcg * 6364136223846793005ull + 1442695040888963407ull;
    return double(lcg >> 11) * 0x1.0p-53;
  };
  int id = 1;
  for (int k = 0; k < 5; ++k)
    for (int j = 0; j < 10; ++j)
      for (int i = 0; i < 10; ++i) {
        const double r = 0.0018 + 0.0004 * uniform();
        const Eigen::Vector3d x(0.002 + 0.0041 * i, 0.002 + 0.0041 * j, 0.002 + 0.0041 * k);
        const Eigen::Vector3d v(0.02 * (uniform() - 0.5), 0.02 * (uniform() - 0.5),
                                0.02 * (uniform() - 0.5));
        g.push(id++, 0, r, 3000.0, x, v);
      }
  return g;
}

// The driver's peer_def(hooke, gravity) as a scene: its box shifted by (0, -0.05, 0), material
// "peer", the hooke law with dt = 1.5e-5 s, rolling, twisting and cohesion off, one thread, the
// grains sorted on 4 mm cells after the shift (the driver's default --sort-cell 0.004).
std::string peer_scene(const std::filesystem::path& data, bool field) {
  return R"([scene]
name = "peer_hooke_gravity"
threads = 1

[[material]]
name = "peer"
density_kg_m3 = 3000.0
e_n = 0.8
e_t = 0.8
mu_s = 0.5
mu_r = 0.0
mu_t = 0.0
youngs_modulus_pa = 1.6e5
poisson_ratio = 0.25

[contact]
law = "hooke"
k_n_n_per_m = 40.0
dt_s = 1.5e-5

[walls]
box_min_m = [0.0, -0.05, 0.0]
box_max_m = [0.1, 0.05, 0.2]

[fidelity]
rolling = false
twisting = false
cohesion = false

[grains]
source = "lammps"
file = ")" +
         data.string() +
         R"("
offset_m = [0.0, -0.05, 0.0]
sort_cell_m = 0.004
)" + (field ? "\n[field]\nuniform_acceleration_m_s2 = [0.0, 0.0, -1.0e-3]\n" : "");
}

std::uint64_t scene_hash(const std::string& text, long steps) {
  const Scene s = parse_scene(text, "peer_hooke_gravity.toml");
  Engine e = build_engine(s, build_grains(s));
  e.step(1);  // the driver's untimed first step, then its timed ones
  e.step(static_cast<std::uint64_t>(steps));
  CHECK(e.stats().touching_pairs > 50);  // a run with contacts, not only free flight
  CHECK(e.stats().wall_contacts > 50);
  return e.state_hash();
}

}  // namespace

TEST_CASE("scene bench peer: [field] reproduces twin_bench --force gravity bit for bit") {
  const auto dir = aosat::testing::scratch_dir("twin_scene_bench_peer");
  const auto data = dir / "peer.data";
  write_lammps_data(data, peer_grains(), Eigen::Vector3d(-0.001, -0.001, -0.001),
                    Eigen::Vector3d(0.101, 0.101, 0.201));
  const long steps = 300;
  const auto run = aosat::testing::run(
      {AOSAT_TWIN_BENCH_EXE, "--data", data.string(), "--model", "hooke", "--force", "gravity",
       "--steps", std::to_string(steps), "--threads", "1"},
      dir);
  INFO(run.out << run.err);
  REQUIRE(run.exit_code == 0);
  const auto at = run.out.find("state_hash=");
  REQUIRE(at != std::string::npos);
  const std::uint64_t bench = std::stoull(run.out.substr(at + 11, 16), nullptr, 16);
  const std::uint64_t with_field = scene_hash(peer_scene(data, true), steps);
  CHECK(with_field == bench);
  // The key is what makes it the uniform-field case: without it the run differs.
  CHECK(scene_hash(peer_scene(data, false), steps) != bench);
  std::filesystem::remove_all(dir);
}
