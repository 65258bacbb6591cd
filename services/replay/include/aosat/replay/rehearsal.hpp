// The rehearsal of a penetrometer experiment: the experiment an operator plans (spin profile,
// PEN_CMD plan, bed height) run in the DEM twin before it is flown, with material parameters the
// operator chooses. It is the same scene a replay of the flown experiment builds
// (replay_experiment), made from the plan instead of telemetry. `aosat emulate --twin-materials`
// feeds its observables to the emulator's instruments, which closes the loop emulate -> ingest ->
// reconstruct -> replay (docs/twin_replay.md "Closed loop"). Plain data in and out.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <iosfwd>
#include <map>
#include <string>
#include <vector>

namespace aosat::replay {

// A PEN_CMD (ICD EVENT type 3): from where it is, the plate moves at speed_m_s to target_m.
struct PenCommand {
  double t_s = 0.0;  // from the experiment start
  double target_m = 0.0;
  double speed_m_s = 0.0;
};

struct RehearsalOptions {
  std::uint32_t experiment_id = 0;
  std::int64_t start_tai_ns = 0;  // the experiment start (twin t = 0 is put on this clock)
  double duration_s = 0.0;        // experiment length
  // Spin state samples (seconds from the start; B frame, rad/s), e.g. every second.
  std::vector<double> spin_t_s;
  std::vector<std::array<double, 3>> spin_omega_BN_B_rad_s;
  std::vector<PenCommand> pen_commands;  // in time order; the plate starts at home (0 m)
  double bed_top_z_m = 0.0;              // the bed the settled bed is trimmed to (z_B)
  double sample_every_s = 0.01;          // the observables' time step (PEN: 100 Hz)
  std::string preset = "preview";
  std::filesystem::path materials_file;  // [[material]] "regolith" and "wall"; empty: default
  std::filesystem::path bed_library;
  double region_half_width_m = 0.0;  // > 0: overrides the preset's region around the plate
  std::uint64_t seed = 1;            // bed seed
  int threads = 0;
  bool quiet = false;
};

struct Rehearsal {
  // On t_s = 0, sample_every_s, ... up to the experiment's end (seconds from its start):
  std::vector<double> t_s;
  std::vector<double> plate_force_n;  // resisting force (+ = compression, ICD PEN force_n)
  std::vector<double> plate_extension_m;
  std::vector<double> bed_height_m;  // the twin's bed surface z_B (as the replay measures it)
  std::map<std::string, double> material_parameters;  // the regolith's, as the twin ran them
  std::string preset, preset_description, scene_toml;
  std::filesystem::path bed_checkpoint;
  std::uint64_t bed_seed = 0, grains = 0;
  double time_scale = 1.0, wall_time_s = 0.0;
};

// Runs the planned experiment in the twin (one bed, seed `seed`). ReplayError naming the file or
// the value on bad input (unreadable materials file, no PEN_CMD, a bed outside the chamber).
Rehearsal rehearse_experiment(const RehearsalOptions& options, std::ostream& progress);

}  // namespace aosat::replay
