// The replay's settings (configs/replay.toml, embedded as the default) and the materials
// file of `--materials` (private to the replay library).
#pragma once

#include <filesystem>
#include <string>

namespace aosat::replay {

struct ReplayConfig {
  double pen_force_sigma_n = 0, pen_position_sigma_m = 0, bed_height_sigma_m = 0;
  double drive_step_s = 1.0, drive_gap_s = 0.5, spin_step_s = 1.0;
  double surface_cell_m = 0.005;
  double scatter_pool_s = 1.0;    // the ensemble scatter is pooled over +- this (replay.cpp)
  std::string default_materials;  // the [[material]] tables, as TOML text
};

ReplayConfig load_replay_config();
// The file's text if it holds [[material]] tables "regolith" and "wall" (and nothing else);
// ReplayError naming the file otherwise.
std::string read_materials_file(const std::filesystem::path& file);

}  // namespace aosat::replay
