// Reconstruct against the emulator's ground truth on a full pass (default 10 min at 0.25 RPM with
// a SPIN_CMD to 0.5 RPM): spin-state accuracy and 2-sigma coverage per phase (before, during and
// after the spin change; smoother next to the forward filter), grain detection on the LED images
// and bed height from the laser images. Prints a table and writes it to
// bench/results/reconstruct_emulator.txt.
// Usage: reconstruct_bench_emulator [duration_s] [output_file]
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "aosat/emulator/pass_emulator.hpp"
#include "aosat/reconstruct/grains.hpp"
#include "aosat/reconstruct/laser_profile.hpp"
#include "aosat/reconstruct/spin_smoother.hpp"
#include "support/from_emulator.hpp"

using namespace aosat;
using namespace aosat::reconstruct;

namespace {

struct Phase {
  const char* name;
  double t0, t1;
  double max_w = 0, sq_w = 0, max_a = 0, sq_a = 0, max_att = 0;
  int n = 0, in_w = 0, in_a = 0;
};

void score(const emulator::PassTruth& truth, const SpinSolution& sol, std::vector<Phase>& phases) {
  const Eigen::Vector3d floor_B(0, 0, -0.16);
  for (const auto& st : sol.states) {
    const Eigen::Vector3d w = truth.spin.omega_BN_B(st.t_s), al = truth.spin.omega_dot_BN_B(st.t_s);
    const Eigen::Vector3d a_true = -w.cross(w.cross(floor_B)) - al.cross(floor_B);
    const auto a = effective_acceleration(st, floor_B);
    const double ew = st.omega_B_radps.norm() - w.norm();
    const double ea = a.a_B_mps2.norm() - a_true.norm();
    const double att = Eigen::AngleAxisd(st.q_NB.conjugate() * truth.spin.q_BN(st.t_s)).angle();
    for (auto& p : phases) {
      if (st.t_s < p.t0 || st.t_s >= p.t1) continue;
      p.max_w = std::max(p.max_w, std::abs(ew) / w.norm());
      p.sq_w += ew * ew / w.squaredNorm();
      p.max_a = std::max(p.max_a, std::abs(ea) / a_true.norm());
      p.sq_a += ea * ea / a_true.squaredNorm();
      p.max_att = std::max(p.max_att, att);
      p.in_w += std::abs(ew) <= 2 * st.omega_norm_sigma();
      p.in_a += std::abs(ea) <= 2 * a.norm_sigma();
      ++p.n;
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  const double duration = argc > 1 ? std::atof(argv[1]) : 600.0;
  const std::string out_path =
      argc > 2 ? argv[2]
               : std::string(AOSAT_SOURCE_DIR) + "/bench/results/reconstruct_emulator.txt";
  emulator::PassConfig cfg;
  cfg.duration_s = duration;
  cfg.recorded_s = duration;
  cfg.playback_age_s = 0.2 * duration;
  cfg.spin_cmd_at_s = 0.2 * duration;  // inside the recording [-0.2 T, 0.8 T]
  const auto t_start = std::chrono::steady_clock::now();
  emulator::PassEmulator em(cfg);
  (void)em.run_to_bytes();
  const auto& truth = em.truth();
  const double t_emul =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();

  std::ostringstream o;
  o << "# reconstruct vs emulator truth: " << duration << " s recording at " << cfg.spin_rpm
    << " RPM, SPIN_CMD to " << cfg.spin_cmd_rpm << " RPM at t = " << cfg.spin_cmd_at_s << " s ("
    << cfg.spin_ramp_rpm_s << " RPM/s ramp), emulator seed " << cfg.seed << "\n";
  o << "# emulation took " << t_emul << " s\n\n";

  const auto lab = geometry::nominal_laboratory();
  const auto in = testing::spin_inputs(truth);
  const double ramp_end =
      cfg.spin_cmd_at_s + (cfg.spin_cmd_rpm - cfg.spin_rpm) / cfg.spin_ramp_rpm_s;
  const double rec0 = -cfg.playback_age_s, rec1 = rec0 + cfg.recorded_s;
  for (int smoother = 1; smoother >= 0; --smoother) {
    const auto t0 = std::chrono::steady_clock::now();
    const SpinSolution sol = smoother
                                 ? smooth_spin(lab, in.imu[0], in.imu[1], in.adcs, in.commands)
                                 : filter_spin(lab, in.imu[0], in.imu[1], in.adcs, in.commands);
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::vector<Phase> phases{{"before SPIN_CMD", rec0 + 1.0, cfg.spin_cmd_at_s},
                              {"during ramp", cfg.spin_cmd_at_s, ramp_end},
                              {"after ramp", ramp_end, rec1 - 1.0},
                              {"whole pass", rec0 + 1.0, rec1 - 1.0}};
    score(truth, sol, phases);
    char line[400];
    o << "## spin state, " << (smoother ? "MEKF + RTS smoother" : "forward MEKF only") << " ("
      << in.imu[0].size() << " + " << in.imu[1].size() << " IMU samples, " << in.adcs.size()
      << " ADCS, " << in.commands.size() << " SPIN_CMD; " << dt << " s)\n";
    o << "| phase | steps | max abs(omega) err | rms | max floor accel err | rms | 2-sigma cover "
         "omega | 2-sigma cover accel | max attitude err (urad) |\n";
    o << "| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
    for (const auto& p : phases) {
      std::snprintf(line, sizeof line,
                    "| %s | %d | %.2e | %.2e | %.2e | %.2e | %.1f %% | %.1f %% | %.1f |\n", p.name,
                    p.n, p.max_w, std::sqrt(p.sq_w / std::max(p.n, 1)), p.max_a,
                    std::sqrt(p.sq_a / std::max(p.n, 1)), 100.0 * p.in_w / std::max(p.n, 1),
                    100.0 * p.in_a / std::max(p.n, 1), p.max_att * 1e6);
      o << line;
    }
    o << "(errors relative; goal: abs(omega) < 1e-3, floor acceleration < 5e-3, cover about 95 "
         "%)\n\n";
  }

  // Grains on LED images and bed height on laser images.
  double sq = 0, size_err = 0;
  std::size_t truth_n = 0, found = 0, dets = 0, led = 0, laser = 0, prof_pts = 0;
  double worst_h = 0, sq_h = 0;
  for (const auto& im : truth.images) {
    if (im.redump) continue;
    const auto dec = decode_image(im.encoding, im.width, im.height, im.bytes);
    if (!dec.ok()) {
      o << "decode failed: " << dec.error << "\n";
      continue;
    }
    if (!im.grains.empty() || (im.illumination & 1)) {
      ++led;
      DetectorDef dd;
      dd.psf_sigma_px = 0.8;  // the renderer's blur
      const auto det = detect_grains(dec.image, dd);
      dets += det.size();
      for (const auto& g : im.grains) {
        // Only fully visible, unoccluded-looking grains: inside the frame by their radius.
        if (!g.in_view || g.pixel.x() < g.radius_px || g.pixel.y() < g.radius_px ||
            g.pixel.x() > im.width - 1 - g.radius_px || g.pixel.y() > im.height - 1 - g.radius_px)
          continue;
        ++truth_n;
        double best = std::max(1.5, 0.5 * g.radius_px);
        const Detection* bd = nullptr;
        for (const auto& d : det) {
          const double r = std::hypot(d.x_px - g.pixel.x(), d.y_px - g.pixel.y());
          if (r < best) best = r, bd = &d;
        }
        if (!bd) continue;
        ++found;
        sq += best * best;
        size_err += std::abs(bd->radius_px - g.radius_px) / std::max(g.radius_px, 1.0);
      }
    }
    if (!im.laser_line.empty()) {
      const int lid = (im.illumination & 2) ? 1 : 2;
      const auto& cam = lab.camera(im.camera);
      const auto& sheet = lab.laser(lid);
      try {
        const auto prof =
            triangulate_profile(extract_laser_line(dec.image), cam, sheet, lab.chamber);
        if (prof.empty()) continue;
        ++laser;
        const Eigen::Vector3d u = sheet_axis_B(sheet);
        for (const auto& tp : im.laser_line) {
          const double s = u.dot(tp.position_B);
          if (s < prof.s_m.front() || s > prof.s_m.back()) continue;
          const double e = prof.z_at(s) - tp.position_B.z();
          worst_h = std::max(worst_h, std::abs(e));
          sq_h += e * e;
          ++prof_pts;
        }
      } catch (const std::exception& e) {
        o << "laser image camera " << int(im.camera) << ": " << e.what() << "\n";
      }
    }
  }
  char line[400];
  o << "## grains on LED images (truth: drawn discs; matched within max(1.5 px, radius/2))\n";
  o << "| images | truth grains | found | detections | centroid rmse (px) | mean abs size err |\n| "
       "--- | --- | --- | --- | --- | --- |\n";
  std::snprintf(line, sizeof line, "| %zu | %zu | %.1f %% | %zu | %.3f | %.1f %% |\n\n", led,
                truth_n, 100.0 * found / std::max<std::size_t>(truth_n, 1), dets,
                std::sqrt(sq / std::max<std::size_t>(found, 1)),
                100.0 * size_err / std::max<std::size_t>(found, 1));
  o << line;
  o << "## bed height from laser images (goal within 0.5 mm)\n";
  o << "| laser images | truth points compared | rms err (mm) | max err (mm) |\n| --- | --- | --- "
       "| --- |\n";
  std::snprintf(line, sizeof line, "| %zu | %zu | %.4f | %.4f |\n", laser, prof_pts,
                1e3 * std::sqrt(sq_h / std::max<std::size_t>(prof_pts, 1)), 1e3 * worst_h);
  o << line;
  std::fputs(o.str().c_str(), stdout);
  std::ofstream f(out_path);
  f << o.str();
  if (!f) {
    std::fprintf(stderr, "cannot write %s\n", out_path.c_str());
    return 1;
  }
  return 0;
}
