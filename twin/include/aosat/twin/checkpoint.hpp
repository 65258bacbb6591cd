// Checkpoint files of the twin: the engine's exact state (Engine::serialize: grains, time, step,
// contact histories) for bit-identical restart, plus the grains as plain arrays and the scene
// text, so a checkpoint is also a grain source for another scene (a settled bed re-used at a new
// spin rate, without contact history).
//
// File layout (little-endian, written by this module; no library offers "opaque bytes + CRC"):
//   magic "AOSATCKP" (8 bytes), format version u32 = 1, section count u32, then per section:
//   tag (8 bytes, NUL-padded), length u64, CRC-32 (IEEE 802.3) u32 of the payload, payload.
//   Sections: "scene" (TOML text), "grains" (GrainSample arrays), "engine" (Engine::serialize),
//   "meta" (time_s f64, step u64).
// A truncated or corrupt file is a CheckpointError naming the file and section, never a crash.
#pragma once

#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "aosat/twin/engine.hpp"
#include "aosat/twin/grain_sample.hpp"

namespace aosat::twin {

class CheckpointError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Checkpoint {
  std::string scene_text;  // TOML of the scene that produced it (may be empty)
  GrainSample grains;      // state at the checkpoint; ids as given when saved
  std::vector<std::uint8_t> engine_state;
  double time_s = 0;
  std::uint64_t step = 0;
};

// Grains of an engine as a sample (ids = engine index + 1 unless ids is given, one per grain).
GrainSample grains_of(const Engine& engine, const std::vector<std::int64_t>& ids = {});
// The other way: one GrainDef per grain of the sample, for Engine::add_grains.
std::vector<GrainDef> grain_defs_of(const GrainSample& grains);

void save_checkpoint(const std::filesystem::path& file, const Engine& engine,
                     const std::string& scene_text, const std::vector<std::int64_t>& ids = {});
Checkpoint load_checkpoint(const std::filesystem::path& file);
// Restores an engine built from the same EngineDef as the one saved (bit-identical continuation).
void restore(Engine& engine, const Checkpoint& checkpoint);

std::uint32_t crc32(const std::uint8_t* data, std::size_t n);

}  // namespace aosat::twin
