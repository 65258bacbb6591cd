// Reconstruct against the emulator's ground truth on a short pass (40 s recording, 0.25 RPM with a
// SPIN_CMD to 0.3 RPM): spin state within 0.1 % (|omega|) and 0.5 % (floor acceleration) with
// honest 2-sigma intervals, grains found at subpixel accuracy in the LED images, and the bed
// height within 0.5 mm from the laser images. The full 10-minute figures are in
// bench/results/reconstruct_emulator.txt.
#include <catch2/catch.hpp>
#include <cmath>

#include "aosat/emulator/pass_emulator.hpp"
#include "aosat/reconstruct/grains.hpp"
#include "aosat/reconstruct/laser_profile.hpp"
#include "aosat/reconstruct/spin_smoother.hpp"
#include "support/from_emulator.hpp"

using namespace aosat;
using namespace aosat::reconstruct;

namespace {
const emulator::PassTruth& short_pass() {
  static emulator::PassTruth truth = [] {
    emulator::PassConfig cfg;
    cfg.duration_s = 40;
    cfg.recorded_s = 40;
    cfg.playback_age_s = 10;  // recording spans [-10, 30] s
    cfg.spin_cmd_at_s = 5;
    cfg.spin_cmd_rpm = 0.3;  // 10 s ramp at 0.005 RPM/s
    cfg.image_rate_hz = 1.0;
    emulator::PassEmulator em(cfg);
    (void)em.run_to_bytes();
    return em.truth();
  }();
  return truth;
}
}  // namespace

TEST_CASE("spin state matches the emulator's truth through a SPIN_CMD", "[emulator_truth]") {
  const auto& truth = short_pass();
  const auto lab = geometry::nominal_laboratory();
  const auto in = testing::spin_inputs(truth);
  REQUIRE(in.imu[0].size() > 3000);
  REQUIRE(in.commands.size() >= 1);
  const auto sol = smooth_spin(lab, in.imu[0], in.imu[1], in.adcs, in.commands);
  const Eigen::Vector3d floor_B(0, 0, -0.16);
  double max_w = 0, max_a = 0;
  int n = 0, cover_w = 0, cover_a = 0;
  for (const auto& st : sol.states) {
    if (st.t_s < -9 || st.t_s > 29) continue;
    const Eigen::Vector3d w = truth.spin.omega_BN_B(st.t_s), al = truth.spin.omega_dot_BN_B(st.t_s);
    const Eigen::Vector3d a_true = -w.cross(w.cross(floor_B)) - al.cross(floor_B);
    const auto a = effective_acceleration(st, floor_B);
    const double ew = st.omega_B_radps.norm() - w.norm(), ea = a.a_B_mps2.norm() - a_true.norm();
    max_w = std::max(max_w, std::abs(ew) / w.norm());
    max_a = std::max(max_a, std::abs(ea) / a_true.norm());
    cover_w += std::abs(ew) <= 2 * st.omega_norm_sigma();
    cover_a += std::abs(ea) <= 2 * a.norm_sigma();
    ++n;
  }
  INFO("max |omega| err " << max_w << ", max floor err " << max_a);
  CHECK(max_w < 1e-3);
  CHECK(max_a < 5e-3);
  CHECK(double(cover_w) / n > 0.9);
  CHECK(double(cover_a) / n > 0.9);
}

TEST_CASE("grains and bed height from the emulator's images", "[emulator_truth]") {
  const auto& truth = short_pass();
  const auto lab = geometry::nominal_laboratory();
  std::size_t grains = 0, found = 0, profiles = 0, points = 0;
  double sq = 0, worst_h = 0;
  for (const auto& im : truth.images) {
    const auto dec = decode_image(im.encoding, im.width, im.height, im.bytes);
    REQUIRE(dec.ok());
    if (!im.grains.empty()) {
      DetectorDef dd;
      dd.psf_sigma_px = 0.8;
      const auto det = detect_grains(dec.image, dd);
      for (const auto& g : im.grains) {
        if (!g.in_view || g.pixel.x() < g.radius_px || g.pixel.y() < g.radius_px ||
            g.pixel.x() > im.width - 1 - g.radius_px || g.pixel.y() > im.height - 1 - g.radius_px)
          continue;
        ++grains;
        double best = std::max(1.5, 0.5 * g.radius_px);
        bool hit = false;
        for (const auto& d : det) {
          const double r = std::hypot(d.x_px - g.pixel.x(), d.y_px - g.pixel.y());
          if (r < best) best = r, hit = true;
        }
        if (hit) ++found, sq += best * best;
      }
    }
    if (!im.laser_line.empty()) {
      const auto& sheet = lab.laser((im.illumination & 2) ? 1 : 2);
      const auto prof = triangulate_profile(extract_laser_line(dec.image), lab.camera(im.camera),
                                            sheet, lab.chamber);
      if (prof.empty()) continue;
      ++profiles;
      const Eigen::Vector3d u = sheet_axis_B(sheet);
      for (const auto& tp : im.laser_line) {
        const double s = u.dot(tp.position_B);
        if (s < prof.s_m.front() || s > prof.s_m.back()) continue;
        worst_h = std::max(worst_h, std::abs(prof.z_at(s) - tp.position_B.z()));
        ++points;
      }
    }
  }
  INFO("grains " << grains << " found " << found << " rmse " << std::sqrt(sq / found)
                 << " px; profiles " << profiles << " worst height error " << worst_h * 1e3
                 << " mm");
  REQUIRE(grains > 50);
  CHECK(double(found) / grains > 0.9);
  CHECK(std::sqrt(sq / found) < 1.0);
  REQUIRE(profiles > 0);
  CHECK(points > 100);
  CHECK(worst_h < 0.5e-3);
}
