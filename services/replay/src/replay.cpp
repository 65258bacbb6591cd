// The synchronised twin (replay.hpp): reads the experiment from the pass product, builds its scene
// text from telemetry, takes a settled bed from the library (making it on first use), runs the
// engine on the pass's TAI clock and hands the matched series to products/.
#include "aosat/replay/replay.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <numbers>
#include <ostream>
#include <sstream>

#include "aosat/geometry/geometry.hpp"
#include "aosat/products/experiments.hpp"
#include "aosat/products/pass_product.hpp"
#include "aosat/products/pass_tables.hpp"
#include "aosat/products/time_format.hpp"
#include "replay_config.hpp"
#include "scene_run.hpp"
#include "toml_text.hpp"

namespace aosat::replay {
namespace {

using Clock = std::chrono::steady_clock;
constexpr double kNsToS = 1e-9;
constexpr int kKindPenetrometer = 2;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// For text people read (descriptions): 6 significant digits.
std::string short_num(double v) {
  std::ostringstream os;
  os << std::setprecision(6) << v;
  return os.str();
}

using toml_text::num;

products::Experiment find_experiment(const std::filesystem::path& pass, std::uint32_t id) {
  const auto all = products::read_experiments(pass);
  std::string ids;
  for (const auto& e : all) {
    if (e.experiment_id == id) return e;
    ids += (ids.empty() ? "" : ", ") + std::to_string(e.experiment_id);
  }
  throw ReplayError(pass.string() + ": no experiment " + std::to_string(id) + " in the pass" +
                    (ids.empty() ? " (it has none)" : " (it has " + ids + ")"));
}

// The plate drive from the measured PEN position: knots every drive_step_s at the mean of the
// samples around them (the 10 um position noise of one 100 Hz sample, differentiated, would
// shake the plate at ~1 mm/s, three times its commanded speed); across a gap in the PEN rows the
// plate follows the last PEN_CMD (constant speed to its target), nothing else is assumed.
struct Drive {
  std::vector<double> t_rel_s;  // seconds since the experiment start
  std::vector<double> extension_m;
  std::vector<std::pair<double, double>> gaps_s;  // PEN gaps bridged by the command, rel. s
};

Drive plate_drive(const products::Table& pen, const products::Table& pen_cmd, std::int64_t start,
                  std::int64_t stop, double drive_step_s, double gap_s) {
  Drive d;
  const auto& pos = pen.column("position_mm").values;
  std::vector<double> t, x;
  for (std::size_t i = 0; i < pen.rows(); ++i) {
    if (pen.t_tai_ns[i] < start || pen.t_tai_ns[i] > stop) continue;
    t.push_back(double(pen.t_tai_ns[i] - start) * kNsToS);
    x.push_back(pos[i] * 1e-3);
  }
  if (t.empty()) return d;
  // window means
  double w0 = t.front();
  std::size_t i = 0;
  while (i < t.size()) {
    double sum_t = 0, sum_x = 0;
    std::size_t n = 0;
    while (i < t.size() && t[i] < w0 + drive_step_s) {
      sum_t += t[i];
      sum_x += x[i];
      ++n;
      ++i;
    }
    if (n > 0) {
      const double tk = sum_t / double(n);
      if (!d.t_rel_s.empty() && tk - d.t_rel_s.back() > gap_s) {
        // a gap: the commanded ramp from the last knot, at the last PEN_CMD's speed to its target
        const double ta = d.t_rel_s.back(), xa = d.extension_m.back();
        double speed = 0, target = xa;
        const double t_abs_a = double(start) * kNsToS + ta;
        for (std::size_t c = 0; c < pen_cmd.rows(); ++c) {
          if (double(pen_cmd.t_tai_ns[c]) * kNsToS > t_abs_a) break;
          speed = pen_cmd.column("speed_mm_s").values[c] * 1e-3;
          target = pen_cmd.column("target_mm").values[c] * 1e-3;
        }
        const double reach = speed > 0 ? ta + std::abs(target - xa) / speed : tk;
        if (reach > ta && reach < tk) {
          d.t_rel_s.push_back(reach);
          d.extension_m.push_back(target);
        }
        d.gaps_s.emplace_back(ta, tk);
      }
      d.t_rel_s.push_back(tk);
      d.extension_m.push_back(sum_x / double(n));
    }
    w0 += drive_step_s;
  }
  return d;
}

// The laser bed height nearest the instant (every camera's profiles), and how far in time it is.
std::pair<double, double> bed_height_near(const std::filesystem::path& pass, std::int64_t at_ns) {
  double best = std::nan(""), best_dt = 1e300;
  for (int cam = 0; cam < products::kCameraCount; ++cam) {
    const auto t = products::read_table(pass, "/reconstruct/cam" + std::to_string(cam),
                                        {"bed_height_z_B"}, "bed_time_tai_ns", true);
    if (t.rows() == 0) continue;
    const auto& h = t.column("bed_height_z_B").values;
    for (std::size_t i = 0; i < t.rows(); ++i) {
      const double dt = std::abs(double(t.t_tai_ns[i] - at_ns)) * kNsToS;
      if (std::isfinite(h[i]) && dt < best_dt) {
        best_dt = dt;
        best = h[i];
      }
    }
  }
  return {best, best_dt};
}

// Spans (start, stop pairs) between ascending sample times further apart than 1.5 nominal
// periods (the median spacing): lost packets, a stream gap.
std::vector<std::int64_t> gap_spans(const std::vector<std::int64_t>& t) {
  std::vector<std::int64_t> out;
  if (t.size() < 3) return out;
  std::vector<std::int64_t> dts;
  for (std::size_t i = 1; i < t.size(); ++i) dts.push_back(t[i] - t[i - 1]);
  std::vector<std::int64_t> sorted = dts;
  std::nth_element(sorted.begin(), sorted.begin() + long(sorted.size() / 2), sorted.end());
  const std::int64_t period = sorted[sorted.size() / 2];
  for (std::size_t i = 0; i < dts.size(); ++i)
    if (dts[i] > period + period / 2) {
      out.push_back(t[i]);
      out.push_back(t[i + 1]);
    }
  return out;
}

// The twin's scatter at each time from the ensemble members' deviations from their mean,
// pooled over the samples within +-pool_s (a sample variance of N - 1 degrees of freedom at one
// time makes E[1 / s^2] = (N - 1) / ((N - 3) sigma^2), so a correct model would score
// E[chi2/dof] = (1 + 1/N)(N - 1)/(N - 3): 3.75 at N = 4. Pooling over a window of
// nearly-independent rearrangements gives the variance estimate many more degrees of freedom),
// times sqrt(1 + 1/N): the spread of one more bed (the flight's) about the mean of N
// (the predictive variance of a normal sample, e.g. Gelman et al., Bayesian Data Analysis, 3rd ed.,
// sec. 3.2). values[m][i]: member m at time i (NaN: not simulated); t_ns ascending.
std::vector<double> pooled_scatter(const std::vector<std::vector<double>>& values,
                                   const std::vector<double>& mean,
                                   const std::vector<std::int64_t>& t_ns, double pool_s) {
  const std::size_t n = mean.size();
  std::vector<double> ss(n, 0.0), dof(n, 0.0), count(n, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    int k = 0;
    for (const auto& v : values)
      if (std::isfinite(v[i])) {
        ss[i] += (v[i] - mean[i]) * (v[i] - mean[i]);
        ++k;
      }
    dof[i] = k > 1 ? double(k - 1) : 0.0;
    count[i] = double(k);
  }
  std::vector<double> out(n, std::nan(""));
  const auto pool_ns = std::int64_t(std::llround(pool_s * 1e9));
  std::size_t lo = 0, hi = 0;
  double win_ss = 0, win_dof = 0;
  for (std::size_t i = 0; i < n; ++i) {
    while (hi < n && t_ns[hi] <= t_ns[i] + pool_ns) {
      win_ss += ss[hi];
      win_dof += dof[hi];
      ++hi;
    }
    while (t_ns[lo] < t_ns[i] - pool_ns) {
      win_ss -= ss[lo];
      win_dof -= dof[lo];
      ++lo;
    }
    if (count[i] < 2 || !(win_dof > 0)) continue;
    out[i] = std::sqrt(std::max(0.0, win_ss / win_dof) * (1.0 + 1.0 / count[i]));
  }
  return out;
}

}  // namespace

ReplayReport replay_experiment(const ReplayOptions& o, std::ostream& log) {
  const auto wall0 = Clock::now();
  const std::string pass_name = o.pass_h5.string();
  if (!std::filesystem::exists(o.pass_h5)) throw ReplayError(pass_name + ": no such file");
  Preset preset = preset_named(o.preset);
  if (o.region_half_width_m > 0) preset.region_half_width_m = o.region_half_width_m;
  const ReplayConfig cfg = load_replay_config();
  const geometry::Laboratory lab = geometry::nominal_laboratory();

  // ---- what the product says
  products::Experiment ex;
  try {
    ex = find_experiment(o.pass_h5, o.experiment_id);
  } catch (const products::ProductError& e) {
    throw ReplayError(e.what());
  }
  if (ex.kind != kKindPenetrometer)
    throw ReplayError(pass_name + ": experiment " + std::to_string(ex.experiment_id) + " is a " +
                      products::experiment_kind_name(ex.kind) +
                      " experiment; the replay builds penetrometer scenes only so far "
                      "(docs/twin_replay.md)");
  if (!products::has_group(o.pass_h5, "/reconstruct/spin"))
    throw ReplayError(pass_name +
                      ": no /reconstruct/spin: the pass is not reconstructed yet (run 'aosat "
                      "reconstruct " +
                      pass_name + "' first; the twin takes its spin state from there)");
  const auto spin = products::read_table(o.pass_h5, "/reconstruct/spin", {"omega_BN_B"});
  const auto pen =
      products::read_table(o.pass_h5, "/telemetry/PEN", {"position_mm", "force_n"}, "time_tai_ns");
  const auto pen_cmd = products::read_table(o.pass_h5, "/events/EVENT_PEN_CMD",
                                            {"target_mm", "speed_mm_s"}, "time_tai_ns", true);
  const std::int64_t start = ex.start_tai_ns;
  std::int64_t stop = ex.stop_tai_ns;
  if (ex.stop_lost) {
    // The stop event was lost: the experiment's range reaches to what bounds it in the data
    // (products/experiments.hpp), often the pass's end. The twin runs only as far as the plate's
    // own record goes (the last PEN row after the start): beyond it nothing says where the plate
    // was, and nothing is invented.
    std::int64_t last_pen = start;
    for (auto t : pen.t_tai_ns)
      if (t >= start && t <= stop) last_pen = std::max(last_pen, t);
    stop = last_pen;
  }
  const Drive drive = plate_drive(pen, pen_cmd, start, stop, cfg.drive_step_s, cfg.drive_gap_s);
  if (drive.t_rel_s.size() < 2)
    throw ReplayError(pass_name + ": experiment " + std::to_string(ex.experiment_id) +
                      " has fewer than two PEN samples: nothing drives the plate");
  const auto [bed_top, bed_dt] = bed_height_near(o.pass_h5, start);
  if (!std::isfinite(bed_top))
    throw ReplayError(pass_name +
                      ": no laser bed profile in /reconstruct/cam*: the bed height "
                      "the twin's bed is trimmed to is unknown");

  // spin about the chamber's axis, rpm, on the experiment's time axis
  std::vector<double> spin_t, spin_rpm;  // rpm about the chamber's axis (logs, bed key, k_n)
  std::vector<Eigen::Vector3d> spin_w;   // the whole omega_BN_B, handed to the twin
  {
    const auto& w = spin.column("omega_BN_B").values;
    const double to_rpm = 60.0 / (2.0 * std::numbers::pi);
    for (std::size_t i = 0; i < spin.rows(); ++i) {
      const double t = double(spin.t_tai_ns[i] - start) * kNsToS;
      if (t < -cfg.spin_step_s || t > double(stop - start) * kNsToS + cfg.spin_step_s) continue;
      if (!spin_t.empty() && t - spin_t.back() < cfg.spin_step_s) continue;
      const Eigen::Vector3d om(w[3 * i], w[3 * i + 1], w[3 * i + 2]);
      spin_t.push_back(t);
      spin_rpm.push_back(om.dot(lab.spin_axis_B) * to_rpm);
      spin_w.push_back(om);
    }
    if (spin_t.empty())
      throw ReplayError(pass_name + ": /reconstruct/spin has no sample within experiment " +
                        std::to_string(ex.experiment_id) + " (a gap in the IMU data?)");
  }

  // Spans without a sample of either IMU (lost packets): the smoother propagates the spin state
  // across them (/reconstruct/spin has a row every step); they are marked in the run.
  std::vector<std::int64_t> imu_gaps;
  {
    std::vector<std::int64_t> t_imu;
    for (const char* g : {"/telemetry/IMU_A", "/telemetry/IMU_B"}) {
      const auto imu = products::read_table(o.pass_h5, g, {"temp_c"}, "time_tai_ns", true);
      for (auto t : imu.t_tai_ns)
        if (t >= start && t <= stop) t_imu.push_back(t);
    }
    std::sort(t_imu.begin(), t_imu.end());
    t_imu.erase(std::unique(t_imu.begin(), t_imu.end()), t_imu.end());
    imu_gaps = gap_spans(t_imu);
  }

  SceneInputs in;
  in.source = pass_name;
  in.scene_name = "replay_" + std::to_string(ex.experiment_id) + "_" + preset.name;
  in.description = "experiment " + std::to_string(ex.experiment_id) + " (" +
                   products::experiment_kind_name(ex.kind) + ") replayed from " + pass_name;
  in.experiment_id = ex.experiment_id;
  in.start_tai_ns = start;
  in.duration_s = double(stop - start) * kNsToS;
  in.spin_t_s = spin_t;
  in.spin_omega_BN_B = spin_w;
  in.drive_t_s = drive.t_rel_s;
  in.drive_extension_m = drive.extension_m;
  in.bed_top_z_m = bed_top;
  in.bed_top_origin = "laser, " + short_num(bed_dt) + " s from the start";
  in.preset = preset;
  in.materials =
      o.materials_file.empty() ? cfg.default_materials : read_materials_file(o.materials_file);
  in.bed_library = o.bed_library;
  in.bed_checkpoint = o.bed_checkpoint;
  in.seed = o.seed;
  in.ensemble = o.ensemble > 0 ? o.ensemble : preset.ensemble;
  in.threads = o.threads;
  in.quiet = o.quiet;
  in.trajectory_out = o.trajectory_out;
  in.trajectory_frame_every_s = o.trajectory_frame_every_s;
  in.trajectory_creator = "aosat twin --pass";
  in.trajectory_source_file = pass_name;
  in.software_version = o.software_version;

  // the laser profiles inside the experiment, by time: where the twin's bed surface is sampled
  std::vector<std::int64_t> bed_times_ns;
  std::vector<double> bed_observed;
  {
    std::vector<std::pair<std::int64_t, double>> rows;
    for (int cam = 0; cam < products::kCameraCount; ++cam) {
      const auto t = products::read_table(o.pass_h5, "/reconstruct/cam" + std::to_string(cam),
                                          {"bed_height_z_B"}, "bed_time_tai_ns", true);
      for (std::size_t i = 0; i < t.rows(); ++i)
        if (t.t_tai_ns[i] >= start && t.t_tai_ns[i] <= stop)
          rows.emplace_back(t.t_tai_ns[i], t.column("bed_height_z_B").values[i]);
    }
    std::stable_sort(rows.begin(), rows.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    for (const auto& [t, h] : rows) {
      bed_times_ns.push_back(t);
      bed_observed.push_back(h);
      in.bed_sample_t_s.push_back(double(t - start) * kNsToS);
    }
  }

  if (!o.quiet)
    log << "aosat twin: experiment " << ex.experiment_id << " ("
        << products::experiment_kind_name(ex.kind) << ") TAI "
        << products::tai_ns_to_utc_iso(start, 37) << " UTC"
        << " .. " << products::tai_ns_to_utc_iso(stop, 37) << " UTC"
        << ", " << in.duration_s << " s" << (ex.start_lost ? " [start event lost]" : "")
        << (ex.stop_lost ? " [stop event lost]" : "") << "\n";
  const SceneRun sr = run_penetrometer_scene(in, log);
  const std::vector<RunTrace>& traces = sr.traces;
  const int ensemble = int(traces.size());
  ReplayReport report;
  report.time_scale = sr.time_scale;
  report.bed_checkpoint = sr.bed_checkpoint;
  report.bed_made = sr.bed_made;

  // ---- matched series on the telemetry's own sample times
  products::TwinRun run;
  run.experiment_id = ex.experiment_id;
  run.experiment_kind = ex.kind;
  run.run_name = o.run_name;
  run.start_tai_ns = start;
  run.stop_tai_ns = stop;
  run.preset = preset.name;
  run.preset_description = sr.preset_description;
  run.scene_toml = sr.scene_text;
  run.software_version = o.software_version;
  run.ensemble_size = ensemble;
  run.trajectory_file = o.trajectory_out.string();
  run.grains = traces.front().grains;
  run.steps = traces.front().steps;
  run.dt_s = traces.front().dt_s;
  run.material_parameters = sr.material_parameters;
  run.start_lost = ex.start_lost;
  run.stop_lost = ex.stop_lost;
  run.imu_gaps_tai_ns = imu_gaps;
  auto twin_at = [&](const RunTrace& tr, const std::vector<double>& y, double t_rel,
                     double before) { return sr.at(tr, y, t_rel, before); };
  // Ensemble mean and scatter (pooled_scatter) of a quantity at the series' times.
  auto ensemble_stats = [&](auto value_of, const std::vector<std::int64_t>& t_ns,
                            std::vector<double>& mean, std::vector<double>& sd) {
    const std::size_t n = mean.size();
    std::vector<std::vector<double>> values(traces.size(), std::vector<double>(n));
    for (std::size_t m = 0; m < traces.size(); ++m)
      for (std::size_t i = 0; i < n; ++i) values[m][i] = value_of(traces[m], i);
    for (std::size_t i = 0; i < n; ++i) {
      double s = 0;
      int k = 0;
      for (const auto& v : values)
        if (std::isfinite(v[i])) {
          s += v[i];
          ++k;
        }
      mean[i] = k ? s / k : std::nan("");
    }
    sd = pooled_scatter(values, mean, t_ns, cfg.scatter_pool_s);
  };
  products::MatchedSeries force, extension, bed;
  force.name = "pen_force";
  force.unit = "N";
  force.description = "penetrometer resisting force (+ = compression) on the plate";
  force.source = "/telemetry/PEN field force_n";
  extension.name = "pen_extension";
  extension.unit = "m";
  extension.description =
      "penetrometer rod extension from home (the twin's plate follows the "
      "measured position, smoothed over " +
      short_num(cfg.drive_step_s) + " s)";
  extension.source = "/telemetry/PEN field position_mm";
  const auto& f_obs = pen.column("force_n").values;
  const auto& x_obs = pen.column("position_mm").values;
  for (std::size_t i = 0; i < pen.rows(); ++i) {
    if (pen.t_tai_ns[i] < start || pen.t_tai_ns[i] > stop) continue;
    force.t_tai_ns.push_back(pen.t_tai_ns[i]);
    force.observed.push_back(f_obs[i]);
    force.observed_sigma.push_back(cfg.pen_force_sigma_n);
    extension.t_tai_ns.push_back(pen.t_tai_ns[i]);
    extension.observed.push_back(x_obs[i] * 1e-3);
    extension.observed_sigma.push_back(cfg.pen_position_sigma_m);
  }
  // Spans without PEN rows (lost packets): more than 1.5 nominal periods (the median spacing)
  // between two rows. Marked, never filled.
  force.telemetry_gaps_tai_ns = gap_spans(force.t_tai_ns);
  extension.telemetry_gaps_tai_ns = force.telemetry_gaps_tai_ns;
  force.twin.resize(force.t_tai_ns.size());
  extension.twin.resize(force.t_tai_ns.size());
  std::vector<double> f_sd(force.twin.size()), x_sd(force.twin.size());
  ensemble_stats(
      [&](const RunTrace& tr, std::size_t i) {
        const double t = double(force.t_tai_ns[i] - start) * kNsToS;
        return twin_at(tr, tr.plate_force_n, t, 0.0);
      },
      force.t_tai_ns, force.twin, f_sd);
  ensemble_stats(
      [&](const RunTrace& tr, std::size_t i) {
        const double t = double(force.t_tai_ns[i] - start) * kNsToS;
        return twin_at(tr, tr.plate_extension_m, t,
                       interpolate(drive.t_rel_s, drive.extension_m, t));
      },
      extension.t_tai_ns, extension.twin, x_sd);
  if (ensemble > 1) {
    force.twin_scatter = f_sd;
    extension.twin_scatter = x_sd;
  }
  bed.name = "bed_height";
  bed.unit = "m";
  bed.description =
      "bed surface height z_B: laser profiles (/reconstruct) against the twin's "
      "bed surface (median over " +
      short_num(cfg.surface_cell_m) + " m cells of the highest grain top)";
  bed.source = "/reconstruct/cam*/bed_height_z_B";
  bed.t_tai_ns = bed_times_ns;
  bed.observed = bed_observed;
  bed.observed_sigma.assign(bed_times_ns.size(), cfg.bed_height_sigma_m);
  bed.twin.resize(bed_times_ns.size());
  std::vector<double> b_sd(bed_times_ns.size());
  ensemble_stats(
      [&](const RunTrace& tr, std::size_t i) {
        // sampled in order during the run (the settled bed as it starts for times before the
        // stepped span); times after the run's end were not reached
        return i < tr.bed_top_z_m.size() ? tr.bed_top_z_m[i] : std::nan("");
      },
      bed.t_tai_ns, bed.twin, b_sd);
  if (ensemble > 1) bed.twin_scatter = b_sd;
  run.series = {force, extension};
  if (!bed.t_tai_ns.empty()) run.series.push_back(bed);

  const double engine_s = sr.engine_s;
  run.engine_wall_time_s = engine_s;
  run.wall_time_s = seconds_since(wall0);
  try {
    if (o.write_product) products::write_twin_run(o.pass_h5, run);
  } catch (const products::ProductError& e) {
    throw ReplayError(e.what());
  }
  for (const auto& s : run.series) report.residuals.push_back(products::summarise(s));
  report.run = std::move(run);
  return report;
}

}  // namespace aosat::replay
