// `aosat twin SCENE.toml --out TRAJ.h5 [--steps N | --duration S] [--threads N]
//                       [--checkpoint FILE] [--restart FILE] [--contact-network]`
// Runs the DEM twin on a scene (configs/twin/*.toml) and writes an H5MD trajectory with the wall,
// taxel, energy and contact-count time series and, on request, the contact network
// (docs/twin_products.md). Before the run it measures what the time step costs in restitution
// (check_time_step_restitution) and warns above 1 %. Progress goes to stderr.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "aosat/common/toml_config.hpp"
#include "aosat/twin/checkpoint.hpp"
#include "aosat/twin/engine.hpp"
#include "aosat/twin/h5md_writer.hpp"
#include "aosat/twin/scene_config.hpp"
#include "aosat/twin/stability_limits.hpp"
#include "aosat/twin/time_step_check.hpp"
#include "commands.hpp"

namespace aosat::cli {
namespace {

const char* kUsage = R"(usage: aosat twin SCENE.toml --out TRAJ.h5 [options]
       aosat twin --pass PASS.h5 --experiment ID [--preset NAME] ...   (aosat twin --pass --help)

Runs the soft-sphere DEM twin of the spinning chamber on a scene file (configs/twin/*.toml) and
writes the trajectory as H5MD 1.1 (docs/twin_products.md).

options:
  --out FILE          trajectory output (HDF5 / H5MD), required
  --steps N           number of time steps to run
  --duration S        simulated seconds to run (rounded up to whole steps)
                      (default: [scene] duration_s)
  --threads N         OpenMP threads (default: [scene] threads, else OpenMP's default)
  --checkpoint FILE   write a checkpoint here at the end (and every
                      [output] checkpoint_every_steps)
  --restart FILE      continue bit-identically from a checkpoint of the same scene
  --contact-network   write every frame's contacts to /contact_network (as
                      [output] contact_network = true)
  --quiet             no progress on stderr (warnings still)
  -h, --help          this text

exit status: 0 done, 1 failure (bad scene, unreadable file, ...), 2 bad usage
)";

struct Options {
  std::string scene, out, checkpoint, restart;
  std::optional<std::int64_t> steps;
  std::optional<double> duration_s;
  std::optional<int> threads;
  bool quiet = false;
  bool contact_network = false;
};

int usage_error(const std::string& message) {
  std::cerr << "aosat twin: " << message << "\n(run 'aosat twin --help' for usage)\n";
  return 2;
}

bool parse_int(const char* s, std::int64_t& out) {
  char* end = nullptr;
  const long long v = std::strtoll(s, &end, 10);
  if (end == s || *end != '\0') return false;
  out = v;
  return true;
}

bool parse_double(const char* s, double& out) {
  char* end = nullptr;
  const double v = std::strtod(s, &end);
  if (end == s || *end != '\0' || !std::isfinite(v)) return false;
  out = v;
  return true;
}

}  // namespace

int cmd_twin(int argc, char** argv) {
  for (int i = 1; i < argc; ++i)
    if (std::string(argv[i]) == "--pass") return cmd_twin_replay(argc, argv, AOSAT_VERSION);
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](const char* what) -> const char* {
      if (i + 1 >= argc) return nullptr;
      (void)what;
      return argv[++i];
    };
    if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      return 0;
    } else if (a == "--quiet") {
      o.quiet = true;
    } else if (a == "--contact-network") {
      o.contact_network = true;
    } else if (a == "--out" || a == "--checkpoint" || a == "--restart") {
      const char* v = value(a.c_str());
      if (!v) return usage_error(a + " needs a file name");
      (a == "--out" ? o.out : a == "--checkpoint" ? o.checkpoint : o.restart) = v;
    } else if (a == "--steps") {
      const char* v = value("N");
      std::int64_t n = 0;
      if (!v || !parse_int(v, n) || n < 0) return usage_error("--steps needs a whole number >= 0");
      o.steps = n;
    } else if (a == "--duration") {
      const char* v = value("S");
      double d = 0;
      if (!v || !parse_double(v, d) || d < 0) return usage_error("--duration needs seconds >= 0");
      o.duration_s = d;
    } else if (a == "--threads") {
      const char* v = value("N");
      std::int64_t n = 0;
      if (!v || !parse_int(v, n) || n < 1 || n > 1024)
        return usage_error("--threads needs a number in 1..1024");
      o.threads = static_cast<int>(n);
    } else if (!a.empty() && a[0] == '-') {
      return usage_error("unknown option '" + a + "'");
    } else if (o.scene.empty()) {
      o.scene = a;
    } else {
      return usage_error("more than one scene file given ('" + o.scene + "', '" + a + "')");
    }
  }
  if (o.scene.empty()) return usage_error("no scene file given");
  if (o.out.empty()) return usage_error("--out TRAJ.h5 is required");
  if (o.steps && o.duration_s) return usage_error("give --steps or --duration, not both");

  try {
    using namespace aosat::twin;
    const Scene scene = load_scene(o.scene);
    GrainSample grains;
    std::optional<Checkpoint> ck;
    if (!o.restart.empty()) {
      ck = load_checkpoint(o.restart);
      if (!ck->scene_text.empty() && ck->scene_text != scene.text)
        std::cerr << "aosat twin: warning: " << o.restart
                  << " was written by a different scene text than " << o.scene << "\n";
      grains = ck->grains;
    } else {
      GeneratorReport report;
      grains = build_grains(scene, &report);
      // Spatial order (slabs, Z-order within) for cache locality and compact per-thread blocks
      // (docs/twin_physics.md); the trajectory's particles/<group>/id keeps each grain's identity.
      if (grains.size() > 1) {
        double r_sum = 0.0;
        for (double r : grains.radius_m) r_sum += r;
        grains.sort_spatially(4.0 * r_sum / double(grains.size()));
      }
      if (!o.quiet && scene.grains.source == GrainSource::gas)
        std::fprintf(stderr,
                     "aosat twin: generated %lld grains (physical %lld, %.4g kg), solid "
                     "fraction %.3f, d %.4g..%.4g m\n",
                     static_cast<long long>(report.simulated_count),
                     static_cast<long long>(report.physical_count), report.simulated_mass_kg,
                     report.solid_fraction, report.simulated_sizes.diameter_min_m,
                     report.simulated_sizes.diameter_max_m);
    }
    Engine engine = build_engine(scene, grains);
    if (ck) restore(engine, *ck);
    if (o.threads) engine.set_threads(*o.threads);
    const double dt = engine.dt_s();
    // What this time step costs in restitution, simulated with the engine (per material pair a
    // collision of two grains: some t_c / dt steps, a few dozen at the default factor).
    const TimeStepReport time_step = check_time_step_restitution(engine);
    if (!o.quiet || time_step.warn()) {
      std::string text = time_step.summary();
      for (std::size_t a = 0, b; a < text.size(); a = b + 1) {
        b = text.find('\n', a);
        if (b == std::string::npos) b = text.size();
        const std::string line = text.substr(a, b - a);
        if (!o.quiet || line.rfind("warning", 0) == 0) std::cerr << "aosat twin: " << line << "\n";
      }
    }

    // How deep the scene's loads press its (possibly softened) contacts (stability_limits.hpp):
    // past kOverlapFractionMax of a radius the soft-sphere model no longer holds.
    const OverlapEstimate overlap = estimate_largest_overlap(engine, scene_contact_loads(engine));
    if (overlap.exceeded()) std::cerr << "aosat twin: warning: " << overlap.message() << "\n";

    std::int64_t steps = 0;
    if (o.steps) {
      steps = *o.steps;
    } else {
      const double d = o.duration_s ? *o.duration_s : scene.duration_s;
      if (!(d > 0))
        return usage_error(
            "no run length: give --steps or --duration (the scene has no duration_s)");
      steps = static_cast<std::int64_t>(std::ceil(d / dt - 1e-9));
    }

    const auto& out = scene.output;
    std::int64_t frame_every = out.frame_every_steps;
    if (out.frame_every_s > 0)
      frame_every = std::max<std::int64_t>(1, std::llround(out.frame_every_s / dt));
    std::int64_t obs_every =
        out.observables_every_steps > 0 ? out.observables_every_steps : frame_every;

    H5mdOptions hopt;
    hopt.write_velocity = out.velocity;
    hopt.write_omega = out.omega;
    H5mdWriter writer(o.out, grains, scene.box_min_B_m, scene.box_max_B_m, hopt);
    writer.set_parameter("scene_toml", scene.text);
    writer.set_parameter("scene_file", o.scene);
    if (!o.restart.empty()) writer.set_parameter("restart_from", o.restart);
    // Numbers as numbers (HDF5 doubles and int64), every bit kept.
    writer.set_number_parameter("dt_s", dt);
    writer.set_number_parameter("contact_time_s", engine.contact_time_s());
    writer.set_number_parameter("dt_factor", time_step.dt_factor);
    writer.set_integer_parameter("steps", steps);
    writer.set_integer_parameter("frame_every_steps", frame_every);
    writer.set_integer_parameter("observables_every_steps", obs_every);
    if (!time_step.pairs.empty()) {
      const RestitutionCheck& w = time_step.worst_pair();
      writer.set_parameter("restitution_check_pair", w.name);
      writer.set_number_parameter("restitution_check_e_n", w.target_e_n);
      writer.set_number_parameter("restitution_check_simulated", w.measured_e_n);
      writer.set_number_parameter("restitution_check_relative_error", w.relative_error);
    }

    const auto& def = engine.def();
    const int h_spin = writer.add_observable("omega_BN_B", {3}, "rad s-1",
                                             "chamber spin rate, body frame B relative to J2000");
    const int h_wall =
        writer.add_observable("chamber_wall_force", {def.planes.size(), 3}, "N",
                              "force of the grains on each chamber plane (floor, ceiling, -X, "
                              "+X, -Y, +Y), B frame");
    int h_plate = -1, h_plate_n = -1, h_plate_x = -1, h_taxel = -1, h_energy = -1, h_contacts = -1;
    if (out.penetrometer && def.plate.enabled) {
      h_plate = writer.add_observable("penetrometer_force", {3}, "N",
                                      "force of the grains on the plate, B frame");
      h_plate_n = writer.add_observable("penetrometer_resisting_force", {}, "N",
                                        "along -direction (ICD PEN force_n, + = compression)");
      h_plate_x = writer.add_observable("penetrometer_extension", {}, "m", "rod extension");
    }
    if (out.taxels && !def.taxels.empty())
      h_taxel = writer.add_observable("taxel_force", {def.taxels.size(), 3}, "N",
                                      "per taxel: normal (compression > 0), shear1, shear2");
    if (out.energy)
      h_energy = writer.add_observable(
          "energy", {6}, "J",
          "kinetic translational, kinetic rotational, centrifugal potential, normal springs, "
          "tangential springs, total (rotating frame)");
    if (out.contact_count)
      h_contacts = writer.add_count_observable(
          "contact_count", {2},
          "contacts at the step (overlap > 0): grain-grain, grain-wall (planes and plate)");
    const bool network = out.contact_network || o.contact_network;
    if (network) {
      std::vector<std::string> wall_names;
      for (const auto& p : def.planes) wall_names.push_back(p.name);
      if (def.plate.enabled) wall_names.push_back(def.plate.name);
      writer.enable_contact_network(wall_names);
    }

    // The engine has contacts only after a force pass: a run's first frame has none to list.
    auto record_frame = [&] {
      const auto step = static_cast<std::int64_t>(engine.step_count());
      writer.write_frame(step, engine.time_s(), engine.positions_B().data(),
                         engine.velocities_B().data(), engine.angular_velocities_B().data());
      if (network && engine.has_contacts()) {
        ContactFrame cf;
        for (const ContactRecord& c : engine.contacts()) {
          cf.i.push_back(c.i);
          cf.j.push_back(c.wall < 0 ? std::int64_t(c.j) : -1);
          cf.wall.push_back(c.wall);
          cf.overlap_m.push_back(c.overlap_m);
          cf.force_normal_B_n.push_back(c.force_normal_B_n);
          cf.force_tangential_B_n.push_back(c.force_tangential_B_n);
        }
        writer.append_contacts(step, engine.time_s(), cf);
      }
    };
    auto record_observables = [&] {
      const auto step = static_cast<std::int64_t>(engine.step_count());
      const double t = engine.time_s();
      const auto spin = engine.spin_at(t);
      writer.append_observable(h_spin, step, t, spin.omega_BN_B_rad_s.data());
      std::vector<double> wf;
      for (const auto& f : engine.plane_forces_B()) wf.insert(wf.end(), f.data(), f.data() + 3);
      writer.append_observable(h_wall, step, t, wf.data());
      if (h_plate >= 0) {
        const Eigen::Vector3d f = engine.plate_force_B();
        writer.append_observable(h_plate, step, t, f.data());
        const double fn = engine.plate_resisting_force_n(), x = engine.plate_extension_m();
        writer.append_observable(h_plate_n, step, t, &fn);
        writer.append_observable(h_plate_x, step, t, &x);
      }
      if (h_taxel >= 0) {
        std::vector<double> tf;
        for (const auto& f : engine.taxel_forces()) tf.insert(tf.end(), {f.fn_n, f.fs1_n, f.fs2_n});
        writer.append_observable(h_taxel, step, t, tf.data());
      }
      if (h_energy >= 0) {
        const auto e = engine.energy();
        const double v[6] = {e.kinetic_translational_j, e.kinetic_rotational_j,
                             e.centrifugal_potential_j, e.spring_normal_j,
                             e.spring_tangential_j,     e.total_j()};
        writer.append_observable(h_energy, step, t, v);
      }
      if (h_contacts >= 0 && engine.has_contacts()) {
        const ContactCounts c = engine.contact_counts();
        const std::int64_t v[2] = {std::int64_t(c.grain_grain), std::int64_t(c.grain_wall)};
        writer.append_observable(h_contacts, step, t, v);
      }
    };

    if (!o.quiet)
      std::fprintf(stderr,
                   "aosat twin: scene '%s', %zu grains, dt %.4g s (t_c %.4g s), %lld steps "
                   "(%.4g s simulated), frames every %lld steps\n",
                   scene.name.c_str(), engine.grain_count(), dt, engine.contact_time_s(),
                   static_cast<long long>(steps), double(steps) * dt,
                   static_cast<long long>(frame_every));
    record_frame();
    record_observables();

    const auto wall_start = std::chrono::steady_clock::now();
    auto last_report = wall_start;
    std::int64_t done = 0;
    bool frame_written = true, observables_written = true;
    while (done < steps) {
      // Advance to the next output event (frame, observable, checkpoint) or the end.
      std::int64_t chunk = steps - done;
      const auto sc = static_cast<std::int64_t>(engine.step_count());
      for (std::int64_t every : {frame_every, obs_every, out.checkpoint_every_steps})
        if (every > 0) chunk = std::min(chunk, every - sc % every);
      chunk = std::min<std::int64_t>(chunk, 1000);  // keep progress and Ctrl-C responsive
      engine.step(static_cast<std::uint64_t>(chunk));
      done += chunk;
      const auto now_step = static_cast<std::int64_t>(engine.step_count());
      frame_written = false;
      observables_written = false;
      if (frame_every > 0 && now_step % frame_every == 0) {
        record_frame();
        frame_written = true;
      }
      if (obs_every > 0 && now_step % obs_every == 0) {
        record_observables();
        observables_written = true;
      }
      if (out.checkpoint_every_steps > 0 && now_step % out.checkpoint_every_steps == 0 &&
          !o.checkpoint.empty())
        save_checkpoint(o.checkpoint, engine, scene.text, grains.id);
      const auto now = std::chrono::steady_clock::now();
      if (!o.quiet && (now - last_report > std::chrono::seconds(2) || done == steps)) {
        const double el = std::chrono::duration<double>(now - wall_start).count();
        const double rate = double(done) / std::max(el, 1e-9);
        std::fprintf(stderr,
                     "aosat twin: step %lld/%lld (%.1f %%), t = %.4g s, %.3g steps/s, %.3g "
                     "grain-steps/s, %zu contacts, ETA %.0f s\n",
                     static_cast<long long>(done), static_cast<long long>(steps),
                     100.0 * double(done) / double(steps), engine.time_s(), rate,
                     rate * double(engine.grain_count()), engine.stats().touching_pairs,
                     double(steps - done) / std::max(rate, 1e-9));
        last_report = now;
      }
    }
    if (!frame_written) record_frame();
    if (!observables_written) record_observables();
    writer.flush();
    if (!o.checkpoint.empty()) {
      save_checkpoint(o.checkpoint, engine, scene.text, grains.id);
      if (!o.quiet)
        std::fprintf(stderr, "aosat twin: checkpoint written to %s\n", o.checkpoint.c_str());
    }
    if (!o.quiet) std::fprintf(stderr, "aosat twin: trajectory written to %s\n", o.out.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "aosat twin: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace aosat::cli
