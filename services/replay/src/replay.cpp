// The synchronised twin (replay.hpp): reads the experiment from the pass product, builds its scene
// text from telemetry, takes a settled bed from the library (making it on first use), runs the
// engine on the pass's TAI clock and hands the matched series to products/.
#include "aosat/replay/replay.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <memory>
#include <numbers>
#include <ostream>
#include <sstream>

#include "aosat/geometry/geometry.hpp"
#include "aosat/products/bed_catalogue.hpp"
#include "aosat/products/experiments.hpp"
#include "aosat/products/pass_product.hpp"
#include "aosat/products/pass_tables.hpp"
#include "aosat/products/time_format.hpp"
#include "aosat/twin/checkpoint.hpp"
#include "aosat/twin/engine.hpp"
#include "aosat/twin/h5md_writer.hpp"
#include "aosat/twin/scene_config.hpp"
#include "bed_library.hpp"
#include "replay_config.hpp"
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

using toml_text::array;
using toml_text::num;
using toml_text::vec3;

double interpolate(const std::vector<double>& t, const std::vector<double>& y, double at) {
  if (t.empty()) return std::nan("");
  if (at <= t.front()) return y.front();
  if (at >= t.back()) return y.back();
  const auto it = std::upper_bound(t.begin(), t.end(), at);
  const std::size_t k = std::size_t(it - t.begin());
  const double w = (at - t[k - 1]) / (t[k] - t[k - 1]);
  return y[k - 1] + w * (y[k] - y[k - 1]);
}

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

// The twin's bed surface: in cells of `cell_m` across the box, the top of the highest grain, the
// median over the cells that hold grains (robust to a lone lofted grain).
double bed_surface_z(const twin::Engine& e, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                     double cell_m) {
  const int nx = std::max(1, int((hi.x() - lo.x()) / cell_m));
  const int ny = std::max(1, int((hi.y() - lo.y()) / cell_m));
  std::vector<double> top(std::size_t(nx * ny), -1e300);
  const auto x = e.positions_B();
  const auto r = e.radii_m();
  for (std::size_t i = 0; i < x.size(); ++i) {
    const int cx = std::clamp(int((x[i].x() - lo.x()) / cell_m), 0, nx - 1);
    const int cy = std::clamp(int((x[i].y() - lo.y()) / cell_m), 0, ny - 1);
    double& t = top[std::size_t(cy * nx + cx)];
    t = std::max(t, x[i].z() + r[i]);
  }
  std::vector<double> filled;
  for (double t : top)
    if (t > -1e299) filled.push_back(t);
  if (filled.empty()) return std::nan("");
  std::nth_element(filled.begin(), filled.begin() + long(filled.size() / 2), filled.end());
  return filled[filled.size() / 2];
}

struct RunTrace {
  std::vector<double> tau_s, plate_force_n, plate_extension_m;
  std::vector<double> bed_tau_s, bed_top_z_m;  // twin bed surface at the requested times
  std::uint64_t steps = 0, grains = 0;
  double dt_s = 0, engine_s = 0;
};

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
  const std::int64_t start = ex.start_tai_ns, stop = ex.stop_tai_ns;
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

  // ---- the region and the time axis
  const auto& pn = lab.penetrometer;
  Eigen::Vector3d box_lo = lab.chamber.min_B, box_hi = lab.chamber.max_B;
  if (preset.region_half_width_m > 0) {
    for (int a = 0; a < 2; ++a) {
      box_lo[a] = std::max(box_lo[a], pn.axis_xy_B[a] - preset.region_half_width_m);
      box_hi[a] = std::min(box_hi[a], pn.axis_xy_B[a] + preset.region_half_width_m);
    }
  }
  const double floor_z = box_lo.z();
  if (!(bed_top > floor_z + 0.005) || bed_top > box_hi.z())
    throw ReplayError(pass_name + ": laser bed height " + num(bed_top) +
                      " m lies outside the chamber's floor-to-lid range");
  // when the plate face first comes within the clearance of the bed
  double engage_s = -1;
  for (std::size_t k = 0; k < drive.t_rel_s.size(); ++k) {
    const double face_z = pn.plate_centre_B(drive.extension_m[k]).z();
    if (face_z <= bed_top + preset.idle_clearance_m) {
      engage_s = k == 0 ? drive.t_rel_s[0] : drive.t_rel_s[k - 1];
      break;
    }
  }
  const double exp_s = double(stop - start) * kNsToS;
  const double t0_s = engage_s < 0 ? exp_s : std::max(0.0, engage_s);  // rel. to start
  // the fastest push while stepped, and the time scale it allows
  double v_max = 0;
  for (std::size_t k = 1; k < drive.t_rel_s.size(); ++k)
    if (drive.t_rel_s[k] >= t0_s)
      v_max = std::max(v_max, std::abs(drive.extension_m[k] - drive.extension_m[k - 1]) /
                                  (drive.t_rel_s[k] - drive.t_rel_s[k - 1]));
  const double omega0 = std::abs(interpolate(spin_t, spin_rpm, t0_s)) * 2 * std::numbers::pi / 60;
  const double g_floor = omega0 * omega0 * std::abs(floor_z);
  const double pressure_pa = lab.grain_density_kg_m3 * g_floor * (bed_top - floor_z);
  const double inertial_speed = std::sqrt(pressure_pa / lab.grain_density_kg_m3);
  double time_scale = 1.0;
  if (v_max > 0)
    time_scale =
        std::clamp(preset.inertial_number_max * inertial_speed / v_max, 1.0, preset.time_scale_max);
  const double inertial_number = v_max > 0 ? v_max * time_scale / inertial_speed : 0.0;
  const double twin_duration_s = (exp_s - t0_s) / time_scale;

  if (!o.quiet) {
    log << "aosat twin: experiment " << ex.experiment_id << " ("
        << products::experiment_kind_name(ex.kind) << ") TAI "
        << products::tai_ns_to_utc_iso(start, 37) << " UTC"
        << " .. " << products::tai_ns_to_utc_iso(stop, 37) << " UTC"
        << ", " << exp_s << " s" << (ex.start_lost ? " [start event lost]" : "")
        << (ex.stop_lost ? " [stop event lost]" : "") << "\n"
        << preset.describe() << "  bed height " << bed_top << " m (laser, " << bed_dt
        << " s from the start); spin " << interpolate(spin_t, spin_rpm, t0_s) << " rpm (floor "
        << g_floor << " m/s^2)\n";
    if (engage_s < 0)
      log << "  the plate never comes within " << preset.idle_clearance_m
          << " m of the bed: nothing to step\n";
    else
      log << "  stepped from " << t0_s << " s (plate within " << preset.idle_clearance_m
          << " m of the bed) to " << exp_s << " s at " << time_scale
          << "x flight speed (inertial number " << inertial_number << "): " << twin_duration_s
          << " twin seconds\n";
  }

  // ---- contact stiffness: the preset's, or sized to this run's loads
  double k_n = preset.k_n_n_per_m;
  if (preset.overlap_fraction_max > 0) {
    double rpm_max = 0;
    for (double r : spin_rpm) rpm_max = std::max(rpm_max, std::abs(r));
    const double w = rpm_max * 2 * std::numbers::pi / 60;
    const double g_max = std::max(w * w * std::abs(floor_z), 1e-9);
    const double r_big = 0.5 * lab.grain_diameter_max_m;
    const double m_big =
        lab.grain_density_kg_m3 * 4.0 / 3.0 * std::numbers::pi * r_big * r_big * r_big;
    const double v2 = 2.0 * g_max * (box_hi.z() - box_lo.z()) + v_max * v_max;
    const double overlap = preset.overlap_fraction_max * r_big;
    k_n = m_big * v2 / (overlap * overlap);
  }
  if (!o.quiet) log << "  k_n " << k_n << " N/m\n";

  // ---- scene text (the same tables a hand-written scene uses: docs/twin_products.md)
  const std::string materials =
      o.materials_file.empty() ? cfg.default_materials : read_materials_file(o.materials_file);
  const std::string common =
      materials + "\n[contact]\nlaw = \"linear\"\nk_n_n_per_m = " + num(k_n) +
      "\ndt_factor = " + num(preset.dt_factor) + "\n\n[walls]\nmaterial = \"wall\"\n" +
      (preset.region_half_width_m > 0
           ? "box_min_m = " + vec3(box_lo) + "\nbox_max_m = " + vec3(box_hi) + "\n"
           : std::string()) +
      "\n[fidelity]\nstiffness_scale = " + num(preset.stiffness_scale) + "\n";
  BedRequest bed_req;
  bed_req.library = o.bed_library;
  bed_req.preset = preset;
  bed_req.common_scene = common;
  bed_req.box_lo = box_lo;
  bed_req.box_hi = box_hi;
  bed_req.bed_top_z_m = bed_top;
  bed_req.spin_rpm = interpolate(spin_t, spin_rpm, t0_s);
  bed_req.threads = o.threads;

  std::vector<double> pen_t_knots, pen_x_knots, spin_t_twin, spin_wx, spin_wy, spin_wz;
  for (std::size_t k = 0; k < drive.t_rel_s.size(); ++k) {
    const double tau = (drive.t_rel_s[k] - t0_s) / time_scale;
    if (tau < 0 && k + 1 < drive.t_rel_s.size() && drive.t_rel_s[k + 1] < t0_s) continue;
    if (!pen_t_knots.empty() && tau <= pen_t_knots.back()) continue;
    pen_t_knots.push_back(tau);
    pen_x_knots.push_back(std::clamp(drive.extension_m[k], 0.0, pn.stroke_m));
  }
  for (std::size_t k = 0; k < spin_t.size(); ++k) {
    const double tau = (spin_t[k] - t0_s) / time_scale;
    if (!spin_t_twin.empty() && tau <= spin_t_twin.back()) continue;
    spin_t_twin.push_back(tau);
    spin_wx.push_back(spin_w[k].x());
    spin_wy.push_back(spin_w[k].y());
    spin_wz.push_back(spin_w[k].z());
  }

  const int ensemble = o.ensemble > 0 ? o.ensemble : preset.ensemble;
  ReplayReport report;
  report.time_scale = time_scale;
  std::vector<RunTrace> traces;
  double bed_engine_s = 0;  // settling a bed the library did not have: engine time too
  std::string scene_text_first;
  std::vector<double> bed_times_tau;  // laser profile times inside the experiment
  std::vector<std::int64_t> bed_times_ns;
  std::vector<double> bed_observed;
  for (int cam = 0; cam < products::kCameraCount; ++cam) {
    const auto t = products::read_table(o.pass_h5, "/reconstruct/cam" + std::to_string(cam),
                                        {"bed_height_z_B"}, "bed_time_tai_ns", true);
    for (std::size_t i = 0; i < t.rows(); ++i) {
      if (t.t_tai_ns[i] < start || t.t_tai_ns[i] > stop) continue;
      bed_times_ns.push_back(t.t_tai_ns[i]);
      bed_observed.push_back(t.column("bed_height_z_B").values[i]);
    }
  }
  {  // sort the laser rows by time
    std::vector<std::size_t> idx(bed_times_ns.size());
    for (std::size_t i = 0; i < idx.size(); ++i) idx[i] = i;
    std::sort(idx.begin(), idx.end(),
              [&](auto a, auto b) { return bed_times_ns[a] < bed_times_ns[b]; });
    std::vector<std::int64_t> t2;
    std::vector<double> h2;
    for (auto i : idx) {
      t2.push_back(bed_times_ns[i]);
      h2.push_back(bed_observed[i]);
    }
    bed_times_ns = t2;
    bed_observed = h2;
    for (auto t : bed_times_ns)
      bed_times_tau.push_back((double(t - start) * kNsToS - t0_s) / time_scale);
  }

  // Twin time 0 on the pass's TAI clock (docs/twin_replay.md "One clock").
  const std::int64_t twin_t0_tai_ns = start + std::int64_t(std::llround(t0_s * 1e9));
  for (int member = 0; member < ensemble; ++member) {
    bed_req.seed = o.seed + std::uint64_t(member);
    const BedResult bed = bed_for(bed_req, o.quiet ? nullptr : &log);
    bed_engine_s += bed.engine_s;
    if (member == 0) {
      report.bed_checkpoint = bed.checkpoint;
      report.bed_made = bed.made;
    }
    std::ostringstream scene;
    scene << "[scene]\nname = \"replay_" << ex.experiment_id << "_" << preset.name
          << "\"\ndescription = \"experiment " << ex.experiment_id << " ("
          << products::experiment_kind_name(ex.kind) << ") replayed from " << pass_name
          << "; twin t = 0 at TAI " << twin_t0_tai_ns << " ns, time scale " << num(time_scale)
          << "\"\nduration_s = " << num(std::max(twin_duration_s, 0.0)) << "\n";
    if (o.threads > 0) scene << "threads = " << o.threads << "\n";
    scene << "\n"
          << common << "\n[penetrometer]\nt_s = " << array(pen_t_knots)
          << "\nextension_m = " << array(pen_x_knots)
          << "\n\n[spin]\n[spin.series]\nt_s = " << array(spin_t_twin)
          << "\nomega_x_rad_s = " << array(spin_wx) << "\nomega_y_rad_s = " << array(spin_wy)
          << "\nomega_z_rad_s = " << array(spin_wz)
          << "\n\n[grains]\nsource = \"checkpoint\"\nfile = \"" << bed.checkpoint.string()
          << "\"\nkeep_velocities = true\n";
    const std::string text = scene.str();
    if (member == 0) scene_text_first = text;

    twin::Scene sc;
    try {
      sc =
          twin::parse_scene(text, "replay scene of experiment " + std::to_string(ex.experiment_id));
    } catch (const std::exception& e) {
      throw ReplayError(std::string("the replay scene was refused: ") + e.what());
    }
    const twin::GrainSample grains = twin::build_grains(sc);
    for (std::size_t i = 0; i < grains.size(); ++i) {
      const Eigen::Vector3d& r = grains.position_B_m[i];
      const double rad = grains.radius_m[i];
      // grains touching a wall overlap it a little: allow a tenth of the radius
      if ((r.array() - 0.9 * rad < box_lo.array()).any() ||
          (r.array() + 0.9 * rad > box_hi.array()).any())
        throw ReplayError(bed.checkpoint.string() +
                          ": bed library entry does not fit the scene (grain " +
                          std::to_string(grains.id[i]) + " at " + vec3(r) + " outside the region " +
                          vec3(box_lo) + " .. " + vec3(box_hi) + ")");
    }
    twin::Engine engine = twin::build_engine(sc, grains);
    RunTrace tr;
    tr.dt_s = engine.dt_s();
    tr.grains = grains.size();
    const std::uint64_t n_steps =
        twin_duration_s > 0 ? std::uint64_t(std::ceil(twin_duration_s / tr.dt_s)) : 0;
    tr.tau_s.reserve(n_steps + 1);
    auto record = [&] {
      tr.tau_s.push_back(engine.time_s());
      tr.plate_force_n.push_back(engine.plate_resisting_force_n());
      tr.plate_extension_m.push_back(engine.plate_extension_m());
    };
    std::size_t next_bed = 0;
    auto bed_sample = [&] {
      while (next_bed < bed_times_tau.size() &&
             bed_times_tau[next_bed] <= engine.time_s() + 0.5 * tr.dt_s) {
        tr.bed_tau_s.push_back(bed_times_tau[next_bed]);
        tr.bed_top_z_m.push_back(bed_surface_z(engine, box_lo, box_hi, cfg.surface_cell_m));
        ++next_bed;
      }
    };
    // The trajectory of the first replay (H5MD, docs/twin_products.md): a frame every
    // frame_every steps and the last one, the plate observables at each frame, and in
    // /parameters what maps its twin times to the pass's TAI clock.
    std::unique_ptr<twin::H5mdWriter> traj;
    std::int64_t frame_every = 1;
    int h_plate_force = -1, h_plate_n = -1, h_plate_x = -1;
    if (member == 0 && !o.trajectory_out.empty()) {
      frame_every = std::max<std::int64_t>(1, std::llround(o.trajectory_frame_every_s / tr.dt_s));
      twin::H5mdOptions hopt;
      hopt.creator = "aosat twin --pass";
      if (!o.software_version.empty()) hopt.creator_version = o.software_version;
      try {
        traj = std::make_unique<twin::H5mdWriter>(o.trajectory_out, grains, sc.box_min_B_m,
                                                  sc.box_max_B_m, hopt);
      } catch (const std::exception& e) {
        throw ReplayError("cannot write the trajectory " + o.trajectory_out.string() + ": " +
                          e.what());
      }
      traj->set_parameter("scene_toml", text);
      traj->set_parameter("pass_file", pass_name);
      traj->set_integer_parameter("experiment_id", std::int64_t(ex.experiment_id));
      traj->set_integer_parameter("experiment_start_tai_ns", start);
      traj->set_integer_parameter("twin_t0_tai_ns", twin_t0_tai_ns);
      traj->set_number_parameter("time_scale", time_scale);
      traj->set_parameter("tai_epoch", products::kTaiEpoch);
      traj->set_parameter("time_mapping",
                          "a frame at twin time tau (s) is at TAI twin_t0_tai_ns + time_scale * "
                          "tau * 1e9 ns (docs/twin_replay.md \"One clock\")");
      traj->set_number_parameter("dt_s", tr.dt_s);
      traj->set_integer_parameter("steps", std::int64_t(n_steps));
      traj->set_integer_parameter("frame_every_steps", frame_every);
      traj->set_integer_parameter("ensemble_member", 0);
      traj->set_integer_parameter("bed_seed", std::int64_t(bed_req.seed));
      h_plate_force = traj->add_observable("penetrometer_force", {3}, "N",
                                           "force of the grains on the plate, B frame");
      h_plate_n = traj->add_observable("penetrometer_resisting_force", {}, "N",
                                       "along -direction (ICD PEN force_n, + = compression)");
      h_plate_x = traj->add_observable("penetrometer_extension", {}, "m", "rod extension");
    }
    auto write_frame = [&] {
      const auto step = static_cast<std::int64_t>(engine.step_count());
      const double t = engine.time_s();
      traj->write_frame(step, t, engine.positions_B().data(), engine.velocities_B().data(),
                        nullptr);
      const Eigen::Vector3d f = engine.plate_force_B();
      const double fn = engine.plate_resisting_force_n(), x = engine.plate_extension_m();
      traj->append_observable(h_plate_force, step, t, f.data());
      traj->append_observable(h_plate_n, step, t, &fn);
      traj->append_observable(h_plate_x, step, t, &x);
    };
    record();
    bed_sample();
    if (traj) write_frame();
    const auto e0 = Clock::now();
    const std::uint64_t chunk = std::max<std::uint64_t>(1, n_steps / 20);
    for (std::uint64_t s = 0; s < n_steps; ++s) {
      engine.step();
      record();
      bed_sample();
      if (traj && ((s + 1) % std::uint64_t(frame_every) == 0 || s + 1 == n_steps)) write_frame();
      if (!o.quiet && (s + 1) % chunk == 0)
        log << "  replay " << member + 1 << "/" << ensemble << ": " << (100 * (s + 1)) / n_steps
            << " % (" << s + 1 << " of " << n_steps << " steps, " << grains.size() << " grains, "
            << std::fixed << std::setprecision(1) << seconds_since(e0) << " s)\n"
            << std::defaultfloat;
    }
    tr.engine_s = seconds_since(e0);
    tr.steps = n_steps;
    if (traj) {
      traj->flush();
      traj.reset();  // closed before the product links to it
    }
    traces.push_back(std::move(tr));
  }

  // ---- matched series on the telemetry's own sample times
  products::TwinRun run;
  run.experiment_id = ex.experiment_id;
  run.experiment_kind = ex.kind;
  run.run_name = o.run_name;
  run.start_tai_ns = start;
  run.stop_tai_ns = stop;
  run.preset = preset.name;
  run.preset_description = preset.describe() + "  time scale " + short_num(time_scale) +
                           " (inertial number " + short_num(inertial_number) + "), stepped from " +
                           short_num(t0_s) + " s after the start; k_n " + short_num(k_n) + " N/m";
  run.scene_toml = scene_text_first;
  run.software_version = o.software_version;
  run.ensemble_size = ensemble;
  run.trajectory_file = o.trajectory_out.string();
  run.grains = traces.front().grains;
  run.steps = traces.front().steps;
  run.dt_s = traces.front().dt_s;
  {
    const twin::Scene sc = twin::parse_scene(scene_text_first, "replay scene");
    for (std::size_t m = 0; m < sc.material_names.size(); ++m) {
      if (sc.material_names[m] != "regolith") continue;
      const auto& mt = sc.engine.materials[m];
      run.material_parameters = {{"e_n", mt.e_n},
                                 {"e_t", mt.e_t},
                                 {"mu_s", mt.mu_s},
                                 {"mu_r", mt.mu_r},
                                 {"mu_t", mt.mu_t},
                                 {"beta", mt.beta},
                                 {"surface_energy_j_m2", mt.surface_energy_j_m2},
                                 {"density_kg_m3", mt.density_kg_m3}};
    }
  }
  // The twin's value of a per-step quantity at flight time t (rel. to start): before the stepped
  // span the plate is clear of everything the twin models (force 0, the drive's extension).
  auto twin_at = [&](const RunTrace& tr, const std::vector<double>& y, double t_rel,
                     double before) {
    if (t_rel < t0_s) return before;
    const double tau = (t_rel - t0_s) / time_scale;
    if (tau > tr.tau_s.back() + 0.5 * tr.dt_s) return std::nan("");
    return interpolate(tr.tau_s, y, tau);
  };
  auto ensemble_stats = [&](auto value_of, std::vector<double>& mean, std::vector<double>& sd) {
    const std::size_t n = mean.size();
    for (std::size_t i = 0; i < n; ++i) {
      double s = 0, s2 = 0;
      int k = 0;
      for (const auto& tr : traces) {
        const double v = value_of(tr, i);
        if (!std::isfinite(v)) continue;
        s += v;
        s2 += v * v;
        ++k;
      }
      mean[i] = k ? s / k : std::nan("");
      sd[i] = k > 1 ? std::sqrt(std::max(0.0, (s2 - s * s / k) / (k - 1))) : std::nan("");
    }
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
  {
    std::vector<std::int64_t> dts;
    for (std::size_t i = 1; i < force.t_tai_ns.size(); ++i)
      dts.push_back(force.t_tai_ns[i] - force.t_tai_ns[i - 1]);
    if (!dts.empty()) {
      std::vector<std::int64_t> sorted = dts;
      std::nth_element(sorted.begin(), sorted.begin() + long(sorted.size() / 2), sorted.end());
      const std::int64_t period = sorted[sorted.size() / 2];
      for (std::size_t i = 0; i < dts.size(); ++i)
        if (dts[i] > period + period / 2) {
          force.telemetry_gaps_tai_ns.push_back(force.t_tai_ns[i]);
          force.telemetry_gaps_tai_ns.push_back(force.t_tai_ns[i + 1]);
        }
    }
    extension.telemetry_gaps_tai_ns = force.telemetry_gaps_tai_ns;
  }
  force.twin.resize(force.t_tai_ns.size());
  extension.twin.resize(force.t_tai_ns.size());
  std::vector<double> f_sd(force.twin.size()), x_sd(force.twin.size());
  ensemble_stats(
      [&](const RunTrace& tr, std::size_t i) {
        const double t = double(force.t_tai_ns[i] - start) * kNsToS;
        return twin_at(tr, tr.plate_force_n, t, 0.0);
      },
      force.twin, f_sd);
  ensemble_stats(
      [&](const RunTrace& tr, std::size_t i) {
        const double t = double(force.t_tai_ns[i] - start) * kNsToS;
        return twin_at(tr, tr.plate_extension_m, t,
                       interpolate(drive.t_rel_s, drive.extension_m, t));
      },
      extension.twin, x_sd);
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
      bed.twin, b_sd);
  if (ensemble > 1) bed.twin_scatter = b_sd;
  run.series = {force, extension};
  if (!bed.t_tai_ns.empty()) run.series.push_back(bed);

  double engine_s = bed_engine_s;
  for (const auto& tr : traces) engine_s += tr.engine_s;
  run.engine_wall_time_s = engine_s;
  run.wall_time_s = seconds_since(wall0);
  try {
    products::write_twin_run(o.pass_h5, run);
  } catch (const products::ProductError& e) {
    throw ReplayError(e.what());
  }
  for (const auto& s : run.series) report.residuals.push_back(products::summarise(s));
  report.run = std::move(run);
  return report;
}

}  // namespace aosat::replay
