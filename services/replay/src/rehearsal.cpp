// The rehearsal of a planned penetrometer experiment (rehearsal.hpp): the plan turned into the
// same plain inputs a replay reads from telemetry, run through the one scene builder
// (scene_run.hpp).
#include "aosat/replay/rehearsal.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ostream>
#include <sstream>

#include "aosat/geometry/geometry.hpp"
#include "aosat/replay/replay.hpp"
#include "replay_config.hpp"
#include "scene_run.hpp"

namespace aosat::replay {
namespace {

// The plate's rod extension under the commands: from home (0 m) at t = 0, each PEN_CMD moves it
// from where it is at `speed_m_s` to its target (clamped to the stroke), as the flight software
// does (ICD EVENT PEN_CMD); knots at every command, arrival and the end.
void plate_knots(const std::vector<PenCommand>& cmds, double duration_s, double stroke_m,
                 std::vector<double>& t, std::vector<double>& x) {
  t = {0.0};
  x = {0.0};
  auto add = [&](double tk, double xk) {
    if (tk <= t.back()) {
      x.back() = xk;  // same instant: the later position wins
      return;
    }
    t.push_back(tk);
    x.push_back(xk);
  };
  double pos = 0.0, since = 0.0, speed = 0.0, target = 0.0;
  auto position_at = [&](double tt) {
    if (speed <= 0) return pos;
    const double travel = speed * (tt - since);
    return target >= pos ? std::min(target, pos + travel) : std::max(target, pos - travel);
  };
  for (std::size_t c = 0; c <= cmds.size(); ++c) {
    const double next = c < cmds.size() ? std::min(cmds[c].t_s, duration_s) : duration_s;
    if (speed > 0) {
      const double reach = since + std::abs(target - pos) / speed;
      if (reach < next) add(std::max(reach, 0.0), target);
    }
    const double here = position_at(next);
    add(next, here);
    if (c == cmds.size() || cmds[c].t_s >= duration_s) break;
    pos = here;
    since = next;
    speed = cmds[c].speed_m_s;
    target = std::clamp(cmds[c].target_m, 0.0, stroke_m);
  }
}

}  // namespace

Rehearsal rehearse_experiment(const RehearsalOptions& o, std::ostream& log) {
  const auto wall0 = std::chrono::steady_clock::now();
  const std::string source = "rehearsal of experiment " + std::to_string(o.experiment_id);
  if (!(o.duration_s > 0)) throw ReplayError(source + ": the experiment has no duration");
  if (o.pen_commands.empty())
    throw ReplayError(source + ": no PEN_CMD in the plan: nothing drives the plate");
  if (!(o.sample_every_s > 0)) throw ReplayError(source + ": sample_every_s must be > 0");
  for (const auto& c : o.pen_commands)
    if (!(c.speed_m_s > 0) || !std::isfinite(c.target_m))
      throw ReplayError(source + ": a PEN_CMD at " + std::to_string(c.t_s) +
                        " s needs a speed > 0 and a target");
  if (o.spin_t_s.empty() || o.spin_t_s.size() != o.spin_omega_BN_B_rad_s.size())
    throw ReplayError(source + ": the plan has no spin profile");
  Preset preset = preset_named(o.preset);
  if (o.region_half_width_m > 0) preset.region_half_width_m = o.region_half_width_m;
  const ReplayConfig cfg = load_replay_config();
  const geometry::Laboratory lab = geometry::nominal_laboratory();

  SceneInputs in;
  in.source = source;
  in.scene_name = "rehearsal_" + std::to_string(o.experiment_id) + "_" + preset.name;
  in.description = "experiment " + std::to_string(o.experiment_id) +
                   " (penetrometer) rehearsed from its plan (PEN_CMD, spin profile)";
  in.experiment_id = o.experiment_id;
  in.start_tai_ns = o.start_tai_ns;
  in.duration_s = o.duration_s;
  in.spin_t_s = o.spin_t_s;
  for (const auto& w : o.spin_omega_BN_B_rad_s) in.spin_omega_BN_B.emplace_back(w[0], w[1], w[2]);
  {
    // The commanded path, then knots on the replay's drive grid (configs/replay.toml
    // drive_step_s) as a replay of the flown experiment has them: the twin is stepped from the
    // knot before the plate comes within the idle clearance of the bed, so sparse knots (the
    // command's start and arrival only) would start it at the command, minutes early.
    std::vector<double> t, x;
    plate_knots(o.pen_commands, o.duration_s, lab.penetrometer.stroke_m, t, x);
    for (std::size_t k = 0; double(k) * cfg.drive_step_s < o.duration_s - 1e-9; ++k) {
      const double tk = double(k) * cfg.drive_step_s;
      in.drive_t_s.push_back(tk);
      in.drive_extension_m.push_back(interpolate(t, x, tk));
    }
    in.drive_t_s.push_back(o.duration_s);
    in.drive_extension_m.push_back(interpolate(t, x, o.duration_s));
  }
  in.bed_top_z_m = o.bed_top_z_m;
  in.bed_top_origin = "the plan's";
  in.preset = preset;
  in.materials =
      o.materials_file.empty() ? cfg.default_materials : read_materials_file(o.materials_file);
  in.bed_library = o.bed_library;
  in.seed = o.seed;
  in.ensemble = 1;
  in.threads = o.threads;
  in.quiet = o.quiet;
  const auto n = std::size_t(std::floor(o.duration_s / o.sample_every_s + 1e-9)) + 1;
  std::vector<double> grid(n);
  for (std::size_t k = 0; k < n; ++k) grid[k] = double(k) * o.sample_every_s;
  in.bed_sample_t_s = grid;

  if (!o.quiet)
    log << "rehearsal: experiment " << o.experiment_id << " (penetrometer), " << o.duration_s
        << " s, " << o.pen_commands.size() << " PEN_CMD, bed seed " << o.seed << "\n";
  const SceneRun sr = run_penetrometer_scene(in, log);
  const RunTrace& tr = sr.traces.front();

  Rehearsal r;
  r.t_s = grid;
  r.plate_force_n.resize(n);
  r.plate_extension_m.resize(n);
  r.bed_height_m.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const double t = grid[k];
    r.plate_force_n[k] = sr.at(tr, tr.plate_force_n, t, 0.0);
    r.plate_extension_m[k] =
        sr.at(tr, tr.plate_extension_m, t, interpolate(in.drive_t_s, in.drive_extension_m, t));
    r.bed_height_m[k] = k < tr.bed_top_z_m.size() ? tr.bed_top_z_m[k] : std::nan("");
  }
  // The last step may end a fraction of a step before the last sample: those hold the last
  // value the twin had (the experiment is over; nothing moves any more).
  for (auto* y : {&r.plate_force_n, &r.plate_extension_m, &r.bed_height_m})
    for (std::size_t k = 1; k < n; ++k)
      if (!std::isfinite((*y)[k])) (*y)[k] = (*y)[k - 1];
  r.material_parameters = sr.material_parameters;
  r.preset = preset.name;
  r.preset_description = sr.preset_description;
  r.scene_toml = sr.scene_text;
  r.bed_checkpoint = sr.bed_checkpoint;
  r.bed_seed = tr.bed_seed;
  r.grains = tr.grains;
  r.time_scale = sr.time_scale;
  r.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return r;
}

}  // namespace aosat::replay
