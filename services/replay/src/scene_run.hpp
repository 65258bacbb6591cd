// Private: the one place that builds a penetrometer scene and runs it in the twin, from plain
// experiment inputs (spin series, plate knots, bed top, region, preset, materials, seeds). Called
// by replay_experiment (inputs read from a pass product's telemetry) and by rehearse_experiment
// (inputs from the emulator's planned commands), so a rehearsal and a replay of the same
// experiment run the same scene (docs/twin_replay.md "Closed loop").
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <iosfwd>
#include <map>
#include <string>
#include <vector>

#include "aosat/replay/replay.hpp"

namespace aosat::replay {

// What the scene is made from. Times are seconds from the experiment start.
struct SceneInputs {
  std::string source;       // where the inputs come from, for messages (a pass file, ...)
  std::string scene_name;   // [scene] name
  std::string description;  // what the run is; "; twin t = 0 at TAI ..." is appended
  std::uint32_t experiment_id = 0;
  std::int64_t start_tai_ns = 0;  // the experiment start on the TAI clock
  double duration_s = 0.0;        // experiment length
  std::vector<double> spin_t_s;   // spin state samples (may reach a little outside the span)
  std::vector<Eigen::Vector3d> spin_omega_BN_B;
  std::vector<double> drive_t_s, drive_extension_m;  // the plate's rod extension knots
  double bed_top_z_m = 0.0;                          // bed height the settled bed is trimmed to
  std::string bed_top_origin;                        // where that height comes from (logged)
  std::vector<double> bed_sample_t_s;  // ascending: when the twin's bed surface is sampled
  Preset preset;
  std::string materials;  // [[material]] tables (regolith, wall), TOML text
  std::filesystem::path bed_library;
  std::filesystem::path bed_checkpoint;  // given: member 0 starts from it, not a library bed
  std::uint64_t seed = 1;                // bed seed of member 0; member m uses seed + m
  int ensemble = 1;
  int threads = 0;
  bool quiet = false;
  // optional H5MD trajectory of member 0
  std::filesystem::path trajectory_out;
  double trajectory_frame_every_s = 1.0;
  std::string trajectory_creator, software_version, trajectory_source_file;
};

// One member's run: the plate on every step, the bed surface at the requested times.
struct RunTrace {
  std::vector<double> tau_s, plate_force_n, plate_extension_m;
  std::vector<double> bed_tau_s, bed_top_z_m;  // twin bed surface at the requested times
  std::uint64_t steps = 0, grains = 0, bed_seed = 0;
  double dt_s = 0, engine_s = 0;
};

struct SceneRun {
  std::vector<RunTrace> traces;  // one per ensemble member
  double duration_s = 0.0;       // experiment length (flight s)
  double t0_s = 0.0;             // flight time (rel. start) of twin t = 0
  double time_scale = 1.0;       // flight seconds per twin second
  double inertial_number = 0.0;
  double k_n_n_per_m = 0.0;
  std::int64_t twin_t0_tai_ns = 0;
  std::string scene_text;  // member 0's scene
  std::string preset_description;
  std::map<std::string, double> material_parameters;  // the regolith's
  std::filesystem::path bed_checkpoint;               // member 0's
  bool bed_made = false;
  double engine_s = 0.0;  // inside the engine: bed settling and every member's steps

  // The twin's value of a per-step quantity of `tr` at flight time t_rel (s from the start):
  // before twin t = 0 the plate is clear of everything the twin models (`before`), after the
  // run's end NaN.
  double at(const RunTrace& tr, const std::vector<double>& y, double t_rel, double before) const;
};

// Builds the scene of every ensemble member (a settled bed from the library, made on first use)
// and runs it. ReplayError naming `source` on inputs the twin cannot run (bed height outside the
// chamber, a library bed that does not fit, a scene the parser refuses).
SceneRun run_penetrometer_scene(const SceneInputs& in, std::ostream& log);

double interpolate(const std::vector<double>& t, const std::vector<double>& y, double at);

}  // namespace aosat::replay
