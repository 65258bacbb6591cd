// The synchronised twin: one experiment of a pass product replayed in the DEM twin on the pass's
// own TAI clock, its observables sampled at the telemetry's own sample times and stored beside the
// telemetry as a matched product (/twin/<experiment_id>/<run_name>, products/twin_match.hpp).
// Wiring of three modules that know nothing of each other: products/ (reads the pass, writes the
// matched product and the bed catalogue), twin/ (the engine, fed a scene text built here from
// telemetry), and the experiment's fidelity preset. docs/twin_replay.md.
#pragma once

#include <cstdint>
#include <filesystem>
#include <iosfwd>
#include <stdexcept>
#include <string>
#include <vector>

#include "aosat/products/twin_match.hpp"

namespace aosat::replay {

class ReplayError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A fidelity preset: what the scene of an experiment models (docs/twin_replay.md "Presets").
struct Preset {
  std::string name;
  // Region: a box around the action (half-width across the plate axis, m); 0 = the whole chamber.
  double region_half_width_m = 0.0;
  double keep_diameter_min_m = 0.0;  // grains below this diameter are left out (0: all)
  double stiffness_scale = 1.0;      // EngineDef contact stiffness_scale
  double k_n_n_per_m = 40.0;         // linear normal stiffness before stiffness_scale
  // > 0: k_n instead sized to the run's own loads, so that the largest grain falling the height
  // of the region at the largest floor acceleration of the experiment overlaps by at most this
  // fraction of its radius: k_n = m v^2 / (f r)^2, v^2 = 2 g h (Schwartz et al. 2012 sec. 2.2
  // size k_n the same way, from the largest expected speed and an overlap of ~1 %).
  double overlap_fraction_max = 0.0;
  double dt_factor = 50.0;  // steps per contact time
  // Quasi-static pushes run faster by this factor while the inertial number I = gamma_dot d /
  // sqrt(P / rho) stays below inertial_number_max (GDR MiDi 2004); results are mapped back to
  // the flight time axis. 1 = flight speed.
  double inertial_number_max = 1e-3;
  double time_scale_max = 1.0;
  // The twin is stepped from when the plate comes within this distance of the bed top (before,
  // the plate touches nothing the twin models and its force is exactly 0).
  double idle_clearance_m = 0.01;
  // Sleeping grains (twin EngineDef::sleep; docs/twin_physics.md "Sleeping grains"): resting
  // grains stop being integrated until a contact begins or ends or the force on them passes
  // wake_field_multiple times the floor's field (2 = "2 g-equivalent": a plate's load on a jammed
  // bed is many grain weights, and waking on less would wake the whole bed; the displacement a
  // sleeper forgoes is m a_wake / k_n). They fall asleep below sleep_field_fraction of that
  // field; a spin change of that size wakes them too.
  bool sleep = false;
  double wake_field_multiple = 2.0;
  double sleep_field_fraction = 0.02;
  int ensemble = 1;              // replays on different beds (bed-to-bed scatter)
  double settle_s = 400.0;       // longest bed settling (twin s) when the library makes one
  std::string describe() const;  // one line per choice, printed and stored with the run
};
// "preview", "standard" or "science"; throws ReplayError listing the names otherwise.
Preset preset_named(const std::string& name);
// The preset's recipe for one experiment kind (products::experiment_kind_name: "penetrometer",
// "bead_impact", ...): what that scene needs. A bead impact is a fast, inertial event: no time
// scaling, a region around the impact point. Throws ReplayError for a kind no recipe exists for.
Preset preset_for(const std::string& name, const std::string& experiment_kind);
// The [fidelity] keys the preset adds to a replay scene whose floor field is field_m_s2 (the
// sleep switch and its thresholds), appended to the scene's [fidelity] table; empty when sleep is
// off.
std::string preset_fidelity_keys(const Preset& preset, double field_m_s2);

// The time scale of a quasi-static push (docs/twin_physics.md "Stability limits"): the largest
// factor <= preset.time_scale_max keeping the inertial number I = v / sqrt(P / rho) of the push
// (shear rate v / d over a grain) at or below preset.inertial_number_max. A preset bound above
// twin::kInertialNumberCollisional (0.1, collisional flow) is refused (ReplayError naming both);
// a push that passes the bound at flight speed already runs at 1x with a warning.
struct TimeScale {
  double scale = 1.0;
  double inertial_number = 0.0;  // of the push at that scale
  std::string warning;           // empty, or what passes which bound
};
TimeScale choose_time_scale(const Preset& preset, double push_speed_m_s, double inertial_speed_m_s);

struct ReplayOptions {
  std::filesystem::path pass_h5;
  std::uint32_t experiment_id = 0;
  std::string preset = "preview";
  std::filesystem::path materials_file;  // TOML with [[material]] "regolith" (and "wall")
  std::filesystem::path bed_library;     // folder of settled beds + beds.sqlite
  // A settled-bed checkpoint to replay on instead of a library bed (one replay: ensemble 1);
  // e.g. the bed a rehearsal ran, so that replay and rehearsal differ by their inputs alone.
  std::filesystem::path bed_checkpoint;
  std::string run_name = "default";
  // optional H5MD trajectory of the first replay (ensemble member 0), linked from the run
  std::filesystem::path trajectory_out;
  double trajectory_frame_every_s = 1.0;  // twin time between its frames (s)
  int threads = 0;
  int ensemble = 0;                  // 0: the preset's
  double region_half_width_m = 0.0;  // > 0: overrides the preset's region around the plate
  std::uint64_t seed = 1;
  bool quiet = false;
  std::string software_version;  // stored with the run
  // false: the run is only returned, the product is not touched (a fit's evaluations: the
  // fit writes its best run itself, and MPI ranks never write the same file)
  bool write_product = true;
};

struct ReplayReport {
  products::TwinRun run;
  std::vector<products::ResidualSummary> residuals;
  std::filesystem::path bed_checkpoint;
  bool bed_made = false;  // the library had no bed for this key and made one
  double time_scale = 1.0;
};

// Replays the experiment and writes /twin/<experiment_id>/<run_name> into the pass product.
// Throws ReplayError naming the file and what is missing (no /reconstruct/spin, unknown
// experiment id, a bed library entry that does not fit the scene, ...); nothing is written then.
ReplayReport replay_experiment(const ReplayOptions& options, std::ostream& progress);

}  // namespace aosat::replay
