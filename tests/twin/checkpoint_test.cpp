// Checkpoints (twin/src/checkpoint.cpp): N steps straight and N/2 + checkpoint file + restart +
// N/2 give the same state bit for bit, contact histories included; corrupt files are refused.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>

#include "aosat/twin/checkpoint.hpp"
#include "aosat/twin/scene_config.hpp"
#include "temp_dir.hpp"

using namespace aosat::twin;

namespace {
// A small, busy scene: 300 grains of 2-10 mm at 5 cm/s in a 4 cm box at 3 RPM, softened contacts.
const char* kScene = R"([scene]
name = "checkpoint_test"
threads = 1
[[material]]
name = "regolith"
e_n = 0.5
mu_s = 0.5
mu_r = 0.1
mu_t = 0.1
[contact]
law = "linear"
k_n_n_per_m = 0.4
[walls]
box_min_m = [-0.02, -0.02, -0.16]
box_max_m = [0.02, 0.02, -0.12]
[spin]
rpm = 3.0
[grains]
source = "gas"
velocity_rms_m_s = 0.05
seed = 3
[fidelity]
keep_diameter_min_m = 0.002
grain_count = 300
)";

std::filesystem::path tmp(const char* name) {
  return aosat::testing::process_temp_root() / name;
}
}  // namespace

TEST_CASE("checkpoint: restart is bit-identical to the straight run, contact history included") {
  const Scene scene = parse_scene(kScene, "checkpoint_test.toml");
  const GrainSample grains = build_grains(scene);
  const std::uint64_t n = 1200;

  Engine straight = build_engine(scene, grains);
  straight.step(n);

  Engine first = build_engine(scene, grains);
  first.step(n / 2);
  // Contacts exist at the checkpoint, so the tangential/rolling histories are really carried.
  REQUIRE(first.stats().touching_pairs + first.stats().wall_contacts > 0);
  INFO("contacts at the checkpoint: " << first.stats().touching_pairs << " grain-grain, "
                                      << first.stats().wall_contacts << " wall");
  const auto file = tmp("aosat_twin_restart.ckpt");
  save_checkpoint(file, first, scene.text, grains.id);

  const Checkpoint ck = load_checkpoint(file);
  CHECK(ck.step == n / 2);
  CHECK(ck.time_s == first.time_s());
  CHECK(ck.scene_text == scene.text);
  CHECK(ck.grains.size() == grains.size());
  CHECK(ck.grains.position_B_m == first.positions_B());
  Engine resumed = build_engine(scene, ck.grains);
  restore(resumed, ck);
  CHECK(resumed.serialize() == first.serialize());
  resumed.step(n - n / 2);

  CHECK(resumed.step_count() == straight.step_count());
  CHECK(resumed.time_s() == straight.time_s());
  CHECK(resumed.positions_B() == straight.positions_B());
  CHECK(resumed.velocities_B() == straight.velocities_B());
  CHECK(resumed.angular_velocities_B() == straight.angular_velocities_B());
  CHECK(resumed.state_hash() == straight.state_hash());
  // The whole serialized state (forces, contact springs, wall slots) matches byte for byte.
  CHECK(resumed.serialize() == straight.serialize());
  std::filesystem::remove(file);
}

TEST_CASE("checkpoint: restart with 2 threads continues the 1-thread run bit for bit") {
  const Scene scene = parse_scene(kScene, "checkpoint_test.toml");
  const GrainSample grains = build_grains(scene);
  Engine straight = build_engine(scene, grains);
  straight.set_threads(1);
  straight.step(600);
  Engine first = build_engine(scene, grains);
  first.set_threads(1);
  first.step(300);
  const auto file = tmp("aosat_twin_threads.ckpt");
  save_checkpoint(file, first, scene.text);
  Engine resumed = build_engine(scene, grains);
  restore(resumed, load_checkpoint(file));
  resumed.set_threads(2);
  resumed.step(300);
  CHECK(resumed.state_hash() == straight.state_hash());
  CHECK(resumed.positions_B() == straight.positions_B());
  std::filesystem::remove(file);
}

TEST_CASE("checkpoint: corrupt, truncated and foreign files give clear errors") {
  const Scene scene = parse_scene(kScene, "checkpoint_test.toml");
  const GrainSample grains = build_grains(scene);
  Engine e = build_engine(scene, grains);
  e.step(10);
  const auto file = tmp("aosat_twin_corrupt.ckpt");
  save_checkpoint(file, e, scene.text);
  std::vector<char> bytes;
  {
    std::ifstream in(file, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  auto write = [&](const std::vector<char>& b) {
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out.write(b.data(), std::streamsize(b.size()));
  };
  auto flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x40;
  write(flipped);
  CHECK_THROWS_WITH(load_checkpoint(file), Catch::Contains("CRC mismatch"));
  write(std::vector<char>(bytes.begin(), bytes.begin() + bytes.size() * 2 / 3));
  CHECK_THROWS_WITH(load_checkpoint(file), Catch::Contains("truncated"));
  write(std::vector<char>{'n', 'o', 'p', 'e', ' ', 'n', 'o', 'p', 'e', 0, 0, 0, 0, 0, 0, 0});
  CHECK_THROWS_WITH(load_checkpoint(file), Catch::Contains("not a twin checkpoint"));
  write(bytes);
  // A checkpoint of one scene does not restore into an engine of another (different materials).
  std::string other_text = kScene;
  other_text.replace(other_text.find("e_n = 0.5"), 9, "e_n = 0.9");
  const Scene other = parse_scene(other_text, "other.toml");
  Engine foreign = build_engine(other, grains);
  CHECK_THROWS_WITH(restore(foreign, load_checkpoint(file)), Catch::Contains("does not fit"));
  CHECK_THROWS_WITH(load_checkpoint(tmp("aosat_missing.ckpt")), Catch::Contains("cannot open"));
  std::filesystem::remove(file);
}
