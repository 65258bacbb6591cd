// Scene configuration of the twin (configs/twin/*.toml), read with aosat::config::Table so every
// unknown key is rejected with file:line:key. A scene names: the laboratory geometry, the
// materials and contact law, the spin (constant RPM or a time series), a uniform field, the
// chamber's devices on a time axis (penetrometer, vibrators, gas jet, bead deployer, door: the
// ICD EVENT packets), the grains (generated gas, checkpoint or LAMMPS data file), the fidelity
// knobs and the output cadence.
// Every key, its unit and default: docs/twin_products.md ("Scene files").
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "aosat/geometry/geometry.hpp"
#include "aosat/twin/defs.hpp"
#include "aosat/twin/engine.hpp"
#include "aosat/twin/grain_generator.hpp"
#include "aosat/twin/grain_sample.hpp"

namespace aosat::twin {

enum class GrainSource { gas, checkpoint, lammps };

struct GrainsConfig {
  GrainSource source = GrainSource::gas;
  GasDef gas;                  // source = gas (fidelity knobs live in gas.fidelity)
  std::filesystem::path file;  // source = checkpoint | lammps (resolved against the scene's folder)
  Eigen::Vector3d offset_B_m = Eigen::Vector3d::Zero();  // added to file positions
  int material = 0;                                      // lammps: material of atom type 1
  bool keep_velocities = true;                           // file sources
  // > 0: GrainSample::sort_spatially on cells of this size (m) after the offset, the order the
  // engine runs fastest in (and the benchmark driver's); 0: the source's order.
  double sort_cell_m = 0.0;
};

struct OutputConfig {
  // Trajectory cadence: every N steps, or every S seconds (rounded to steps once dt is known);
  // 0 for both: first and last frame only.
  std::int64_t frame_every_steps = 0;
  double frame_every_s = 0.0;
  std::int64_t observables_every_steps = 0;  // 0: with every frame
  bool velocity = true;
  bool omega = false;
  bool taxels = true;
  bool penetrometer = true;
  bool energy = true;
  bool contact_count = true;                // /observables/contact_count (grain-grain, grain-wall)
  bool contact_network = false;             // /contact_network: every contact of every frame
  std::int64_t checkpoint_every_steps = 0;  // 0: only at the end (if --checkpoint is given)
};

struct Scene {
  std::string name;
  std::string description;
  std::filesystem::path file;  // where it was read from ("" for text)
  std::string text;            // the TOML text, stored in outputs and checkpoints
  geometry::Laboratory lab;
  // The closed box the grains live in: the chamber, or [walls] box_min_m/box_max_m.
  Eigen::Vector3d box_min_B_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d box_max_B_m = Eigen::Vector3d::Zero();
  // Everything the engine and the chamber's devices need: walls (and the [door] as the plane
  // engine.planes[door_plane]), plate, vibrator commands, gas-jet pulses, beads, spin and field.
  EngineDef engine;
  int door_plane = -1;  // index into engine.planes; -1: no [door]
  GrainsConfig grains;
  OutputConfig output;
  double duration_s = 0.0;  // default run length; 0 = must be given on the command line
  std::vector<std::string> material_names;
};

// Throws config::ConfigError naming file:line:key for a bad or unknown key, and DefError for a
// value the engine refuses (validate() is run on the assembled EngineDef).
Scene load_scene(const std::filesystem::path& file);
Scene parse_scene(const std::string& text, const std::string& source_name,
                  const std::filesystem::path& base_dir = {});

// Resolves the grain source: runs the generator or reads the file (errors name the file).
GrainSample build_grains(const Scene& scene, GeneratorReport* report = nullptr);

// Engine with the scene's walls and grains added.
Engine build_engine(const Scene& scene, const GrainSample& grains);

}  // namespace aosat::twin
