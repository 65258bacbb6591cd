// Matched telemetry and twin products: one replay of one experiment in the DEM twin, side by side
// with what was downlinked, on the telemetry's own TAI sample times, stored in the pass product
// under /twin/<experiment_id>/<run_name>/ (docs/products.md "Twin runs"). Plain data in and out:
// whoever made the run (aosat twin --pass, aosat-twind, a fit) hands a TwinRun to write_twin_run;
// products/ alone knows the HDF5 layout.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace aosat::products {

// One observable: a telemetry stream's field (or a quantity derived from telemetry, e.g. the bed
// height from laser images) against the twin's value of the same quantity at the same times.
// Values are row-major [time][channel]; NaN marks "no value" (a telemetry gap, or a time the
// twin did not simulate). Nothing is interpolated into a gap.
struct MatchedSeries {
  std::string name;         // e.g. "pen_force", "taxel_normal_force", "bed_height"
  std::string unit;         // SI, e.g. "N", "m"
  std::string description;  // one line: what, where from, frame
  std::string source;       // telemetry origin, e.g. "/telemetry/PEN field force_n"
  std::size_t channels = 1;
  std::vector<std::string> channel_names;  // empty, or one per channel (e.g. taxel ids)
  std::vector<std::int64_t> t_tai_ns;      // the telemetry sample times
  std::vector<double> observed;            // telemetry value
  std::vector<double> observed_sigma;      // its 1-sigma uncertainty (sensor noise)
  std::vector<double> twin;                // the twin at the same time (ensemble mean)
  std::vector<double> twin_scatter;        // ensemble standard deviation; empty: one run
  // Spans (start, stop TAI ns, pairs flattened) in which the telemetry has no sample although the
  // stream was running: lost packets, a stream gap. No entry of the arrays above is invented
  // for them; the twin was driven across them by the commands alone.
  std::vector<std::int64_t> telemetry_gaps_tai_ns;
};

// Residual statistics of one series, over the entries where observed and twin both exist:
// r = (observed - twin) / sqrt(observed_sigma^2 + twin_scatter^2).
struct ResidualSummary {
  std::string name, unit;
  std::uint64_t points = 0;   // entries with both values
  std::uint64_t gaps = 0;     // entries without telemetry
  double rms_residual = 0.0;  // of observed - twin, in unit
  double chi2_per_dof = 0.0;  // mean r^2
  double max_abs_normalised = 0.0;
};
ResidualSummary summarise(const MatchedSeries& s);

struct TwinRun {
  std::uint32_t experiment_id = 0;
  int experiment_kind = 0;           // ICD EVENT EXPERIMENT kind (1 settle .. 6 coupon)
  std::string run_name = "default";  // a second run of the same name replaces the first
  std::int64_t start_tai_ns = 0;     // twin t = 0 is this TAI instant (the experiment start)
  std::int64_t stop_tai_ns = 0;
  std::map<std::string, double> material_parameters;  // e.g. e_n, e_t, mu_s, mu_r, mu_t, ...
  std::string preset;                                 // fidelity preset name
  std::string preset_description;                     // what the preset chose (printed and stored)
  std::string scene_toml;                             // the scene text the twin ran
  std::string software_version;
  double wall_time_s = 0.0;         // whole replay
  double engine_wall_time_s = 0.0;  // of which inside the engine's steps (bed settling included)
  std::uint64_t grains = 0, steps = 0;
  double dt_s = 0.0;
  int ensemble_size = 1;        // replays on different beds behind twin / twin_scatter
  std::string trajectory_file;  // H5MD trajectory of the run (external link), may be empty
  std::vector<MatchedSeries> series;
  // What the data lacked (attributes and a dataset of the run; absent in older products: false,
  // empty). The experiment's EXPERIMENT start / stop event was lost: start_tai_ns / stop_tai_ns
  // are then the range the data allow (products/experiments.hpp).
  bool start_lost = false, stop_lost = false;
  // Spans (start, stop TAI ns, pairs flattened) inside the run without an IMU sample of either
  // IMU: the spin state there is the smoother's propagation (/reconstruct/spin), not a
  // measurement.
  std::vector<std::int64_t> imu_gaps_tai_ns;
};

// Writes run into /twin/<experiment_id>/<run_name> of the (finished) pass product at pass_h5,
// replacing a group of the same name. Throws ProductError naming the file and what failed.
void write_twin_run(const std::filesystem::path& pass_h5, const TwinRun& run);

struct TwinRunSummary {
  std::uint32_t experiment_id = 0;
  std::string run_name, preset;
  std::vector<ResidualSummary> residuals;
};
std::vector<TwinRunSummary> list_twin_runs(const std::filesystem::path& pass_h5);
TwinRun read_twin_run(const std::filesystem::path& pass_h5, std::uint32_t experiment_id,
                      const std::string& run_name = "default");

}  // namespace aosat::products
