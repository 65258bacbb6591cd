// The penetrometer scene of an experiment built from plain inputs and run in the twin
// (scene_run.hpp): shared by the replay of a pass and the emulator's rehearsal.
#include "scene_run.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <memory>
#include <numbers>
#include <ostream>
#include <sstream>

#include "aosat/geometry/geometry.hpp"
#include "aosat/products/pass_product.hpp"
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

}  // namespace

double interpolate(const std::vector<double>& t, const std::vector<double>& y, double at) {
  if (t.empty()) return std::nan("");
  if (at <= t.front()) return y.front();
  if (at >= t.back()) return y.back();
  const auto it = std::upper_bound(t.begin(), t.end(), at);
  const std::size_t k = std::size_t(it - t.begin());
  const double w = (at - t[k - 1]) / (t[k] - t[k - 1]);
  return y[k - 1] + w * (y[k] - y[k - 1]);
}

double SceneRun::at(const RunTrace& tr, const std::vector<double>& y, double t_rel,
                    double before) const {
  if (t_rel < t0_s) return before;
  const double tau = (t_rel - t0_s) / time_scale;
  if (tau > tr.tau_s.back() + 0.5 * tr.dt_s) return std::nan("");
  return interpolate(tr.tau_s, y, tau);
}

SceneRun run_penetrometer_scene(const SceneInputs& in, std::ostream& log) {
  const Preset& preset = in.preset;
  const ReplayConfig cfg = load_replay_config();
  const geometry::Laboratory lab = geometry::nominal_laboratory();
  SceneRun out;
  // spin about the chamber's axis, rpm (logs, bed key, k_n)
  const std::vector<double>& spin_t = in.spin_t_s;
  std::vector<double> spin_rpm;
  for (const auto& w : in.spin_omega_BN_B)
    spin_rpm.push_back(w.dot(lab.spin_axis_B) * 60.0 / (2.0 * std::numbers::pi));
  if (spin_t.empty() || spin_t.size() != in.spin_omega_BN_B.size())
    throw ReplayError(in.source + ": no spin state for the experiment");
  if (in.drive_t_s.size() < 2 || in.drive_t_s.size() != in.drive_extension_m.size())
    throw ReplayError(in.source + ": fewer than two plate knots: nothing drives the plate");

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
  if (!(in.bed_top_z_m > floor_z + 0.005) || in.bed_top_z_m > box_hi.z())
    throw ReplayError(in.source + ": bed height " + num(in.bed_top_z_m) + " m (" +
                      in.bed_top_origin + ") lies outside the chamber's floor-to-lid range");
  // when the plate face first comes within the clearance of the bed
  double engage_s = -1;
  for (std::size_t k = 0; k < in.drive_t_s.size(); ++k) {
    const double face_z = pn.plate_centre_B(in.drive_extension_m[k]).z();
    if (face_z <= in.bed_top_z_m + preset.idle_clearance_m) {
      engage_s = k == 0 ? in.drive_t_s[0] : in.drive_t_s[k - 1];
      break;
    }
  }
  const double exp_s = in.duration_s;
  const double t0_s = engage_s < 0 ? exp_s : std::max(0.0, engage_s);  // rel. to start
  // the fastest push while stepped, and the time scale it allows
  double v_max = 0;
  for (std::size_t k = 1; k < in.drive_t_s.size(); ++k)
    if (in.drive_t_s[k] >= t0_s)
      v_max = std::max(v_max, std::abs(in.drive_extension_m[k] - in.drive_extension_m[k - 1]) /
                                  (in.drive_t_s[k] - in.drive_t_s[k - 1]));
  const double omega0 = std::abs(interpolate(spin_t, spin_rpm, t0_s)) * 2 * std::numbers::pi / 60;
  const double g_floor = omega0 * omega0 * std::abs(floor_z);
  const double pressure_pa = lab.grain_density_kg_m3 * g_floor * (in.bed_top_z_m - floor_z);
  const double inertial_speed = std::sqrt(pressure_pa / lab.grain_density_kg_m3);
  const TimeScale chosen = choose_time_scale(preset, v_max, inertial_speed);
  const double time_scale = chosen.scale;
  const double inertial_number = chosen.inertial_number;
  if (!chosen.warning.empty()) log << "  " << chosen.warning << "\n";
  const double twin_duration_s = (exp_s - t0_s) / time_scale;

  if (!in.quiet) {
    log << preset.describe() << "  bed height " << in.bed_top_z_m << " m (" << in.bed_top_origin
        << "); spin " << interpolate(spin_t, spin_rpm, t0_s) << " rpm (floor " << g_floor
        << " m/s^2)\n";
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
  if (!in.quiet) log << "  k_n " << k_n << " N/m\n";

  // ---- scene text (the same tables a hand-written scene uses: docs/twin_products.md)
  const std::string& materials = in.materials;
  const std::string common =
      materials + "\n[contact]\nlaw = \"linear\"\nk_n_n_per_m = " + num(k_n) +
      "\ndt_factor = " + num(preset.dt_factor) + "\n\n[walls]\nmaterial = \"wall\"\n" +
      (preset.region_half_width_m > 0
           ? "box_min_m = " + vec3(box_lo) + "\nbox_max_m = " + vec3(box_hi) + "\n"
           : std::string()) +
      "\n[fidelity]\nstiffness_scale = " + num(preset.stiffness_scale) + "\n";
  BedRequest bed_req;
  bed_req.library = in.bed_library;
  bed_req.preset = preset;
  bed_req.common_scene = common;
  bed_req.box_lo = box_lo;
  bed_req.box_hi = box_hi;
  bed_req.bed_top_z_m = in.bed_top_z_m;
  bed_req.spin_rpm = interpolate(spin_t, spin_rpm, t0_s);
  bed_req.threads = in.threads;
  bed_req.surface_cell_m = cfg.surface_cell_m;

  std::vector<double> pen_t_knots, pen_x_knots, spin_t_twin, spin_wx, spin_wy, spin_wz;
  for (std::size_t k = 0; k < in.drive_t_s.size(); ++k) {
    const double tau = (in.drive_t_s[k] - t0_s) / time_scale;
    if (tau < 0 && k + 1 < in.drive_t_s.size() && in.drive_t_s[k + 1] < t0_s) continue;
    if (!pen_t_knots.empty() && tau <= pen_t_knots.back()) continue;
    pen_t_knots.push_back(tau);
    pen_x_knots.push_back(std::clamp(in.drive_extension_m[k], 0.0, pn.stroke_m));
  }
  for (std::size_t k = 0; k < spin_t.size(); ++k) {
    const double tau = (spin_t[k] - t0_s) / time_scale;
    if (!spin_t_twin.empty() && tau <= spin_t_twin.back()) continue;
    spin_t_twin.push_back(tau);
    spin_wx.push_back(in.spin_omega_BN_B[k].x());
    spin_wy.push_back(in.spin_omega_BN_B[k].y());
    spin_wz.push_back(in.spin_omega_BN_B[k].z());
  }

  const int ensemble = std::max(1, in.ensemble);
  if (!in.bed_checkpoint.empty() && ensemble != 1)
    throw ReplayError(in.source + ": a given bed (" + in.bed_checkpoint.string() +
                      ") is one bed: the ensemble must be 1, not " + std::to_string(ensemble));
  out.duration_s = exp_s;
  out.t0_s = t0_s;
  out.time_scale = time_scale;
  out.inertial_number = inertial_number;
  out.k_n_n_per_m = k_n;
  std::vector<RunTrace>& traces = out.traces;
  double bed_engine_s = 0;  // settling a bed the library did not have: engine time too
  std::string scene_text_first;
  std::vector<double> bed_times_tau;  // when the bed surface is sampled, twin time
  for (double t : in.bed_sample_t_s) bed_times_tau.push_back((t - t0_s) / time_scale);

  // Twin time 0 on the pass's TAI clock (docs/twin_replay.md "One clock").
  const std::int64_t twin_t0_tai_ns = in.start_tai_ns + std::int64_t(std::llround(t0_s * 1e9));
  out.twin_t0_tai_ns = twin_t0_tai_ns;
  for (int member = 0; member < ensemble; ++member) {
    bed_req.seed = in.seed + std::uint64_t(member);
    BedResult bed;
    if (!in.bed_checkpoint.empty()) {
      if (!std::filesystem::exists(in.bed_checkpoint))
        throw ReplayError(in.bed_checkpoint.string() + ": no such bed checkpoint");
      bed.checkpoint = in.bed_checkpoint;
      if (!in.quiet) log << "  bed: " << bed.checkpoint.string() << " (given)\n";
    } else {
      bed = bed_for(bed_req, in.quiet ? nullptr : &log);
    }
    bed_engine_s += bed.engine_s;
    if (member == 0) {
      out.bed_checkpoint = bed.checkpoint;
      out.bed_made = bed.made;
    }
    std::ostringstream scene;
    scene << "[scene]\nname = \"" << in.scene_name << "\"\ndescription = \"" << in.description
          << "; twin t = 0 at TAI " << twin_t0_tai_ns << " ns, time scale " << num(time_scale)
          << "\"\nduration_s = " << num(std::max(twin_duration_s, 0.0)) << "\n";
    if (in.threads > 0) scene << "threads = " << in.threads << "\n";
    scene << "\n"
          << common << preset_fidelity_keys(preset, g_floor)
          << "\n[penetrometer]\nt_s = " << array(pen_t_knots)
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
          twin::parse_scene(text, "replay scene of experiment " + std::to_string(in.experiment_id));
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
    tr.bed_seed = bed_req.seed;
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
    if (member == 0 && !in.trajectory_out.empty()) {
      frame_every = std::max<std::int64_t>(1, std::llround(in.trajectory_frame_every_s / tr.dt_s));
      twin::H5mdOptions hopt;
      hopt.creator = in.trajectory_creator;
      if (!in.software_version.empty()) hopt.creator_version = in.software_version;
      try {
        traj = std::make_unique<twin::H5mdWriter>(in.trajectory_out, grains, sc.box_min_B_m,
                                                  sc.box_max_B_m, hopt);
      } catch (const std::exception& e) {
        throw ReplayError("cannot write the trajectory " + in.trajectory_out.string() + ": " +
                          e.what());
      }
      traj->set_parameter("scene_toml", text);
      traj->set_parameter("pass_file", in.trajectory_source_file);
      traj->set_integer_parameter("experiment_id", std::int64_t(in.experiment_id));
      traj->set_integer_parameter("experiment_start_tai_ns", in.start_tai_ns);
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
      if (!in.quiet && (s + 1) % chunk == 0)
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

  out.scene_text = scene_text_first;
  out.engine_s = bed_engine_s;
  for (const auto& tr : traces) out.engine_s += tr.engine_s;
  out.preset_description = preset.describe() + "  time scale " + short_num(time_scale) +
                           " (inertial number " + short_num(inertial_number) + "), stepped from " +
                           short_num(t0_s) + " s after the start; k_n " + short_num(k_n) + " N/m";
  {
    const twin::Scene sc = twin::parse_scene(scene_text_first, "replay scene");
    for (std::size_t m = 0; m < sc.material_names.size(); ++m) {
      if (sc.material_names[m] != "regolith") continue;
      const auto& mt = sc.engine.materials[m];
      out.material_parameters = {{"e_n", mt.e_n},
                                 {"e_t", mt.e_t},
                                 {"mu_s", mt.mu_s},
                                 {"mu_r", mt.mu_r},
                                 {"mu_t", mt.mu_t},
                                 {"beta", mt.beta},
                                 {"surface_energy_j_m2", mt.surface_energy_j_m2},
                                 {"density_kg_m3", mt.density_kg_m3}};
    }
  }
  return out;
}

}  // namespace aosat::replay
