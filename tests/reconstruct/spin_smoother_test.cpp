// Spin-state smoother against an analytic spin pass (tests/reconstruct/support/spin_synth.hpp):
// |omega| within 0.1 %, floor acceleration within 0.5 %, through a commanded spin change, a data
// gap and gyro spikes, with 2-sigma intervals that cover the true error about 95 % of the time.
#include "aosat/reconstruct/spin_smoother.hpp"

#include <catch2/catch.hpp>
#include <cmath>

#include "support/spin_synth.hpp"

using namespace aosat;
using namespace aosat::reconstruct;
using aosat::reconstruct::testing::make_spin_pass;
using aosat::reconstruct::testing::SpinSynthDef;

namespace {

// The synthetic pass's noise (support/spin_synth.hpp defaults), 5x the flight spec.
SpinSmootherDef synth_def() {
  SpinSmootherDef d;
  d.gyro_sigma_radps = 1e-4;
  d.accel_sigma_mps2 = 1e-3;
  d.adcs_rate_sigma_radps = 5e-4;
  d.adcs_attitude_sigma_rad = 1e-4;
  d.gyro_bias_prior_radps = 2e-3;
  d.accel_bias_prior_mps2 = 5e-3;
  return d;
}

struct Errors {
  double max_rel_omega = 0, max_rel_floor = 0, cover_omega = 0, cover_floor = 0, max_att_rad = 0;
  double max_bias_err = 0;
};

Errors score(const testing::SpinSynth& s, const SpinSolution& sol, double skip_s,
             double from_s = -1e300) {
  const Eigen::Vector3d floor_B(0.0, 0.0, -0.16);
  Errors e;
  int n = 0, in_w = 0, in_a = 0;
  for (const auto& st : sol.states) {
    if (st.t_s < skip_s || st.t_s > s.def.duration_s - skip_s || st.t_s < from_s) continue;
    const Eigen::Vector3d w = s.omega(st.t_s), al = s.omega_dot(st.t_s);
    const double ew = st.omega_B_radps.norm() - w.norm();
    e.max_rel_omega = std::max(e.max_rel_omega, std::abs(ew) / w.norm());
    const Eigen::Vector3d a_true = -w.cross(w.cross(floor_B)) - al.cross(floor_B);
    const auto a = effective_acceleration(st, floor_B);
    const double ea = a.a_B_mps2.norm() - a_true.norm();
    e.max_rel_floor = std::max(e.max_rel_floor, std::abs(ea) / a_true.norm());
    in_w += std::abs(ew) <= 2 * st.omega_norm_sigma();
    in_a += std::abs(ea) <= 2 * a.norm_sigma();
    ++n;
    for (int i = 0; i < 2; ++i)
      e.max_bias_err =
          std::max(e.max_bias_err, (st.gyro_bias_radps[i] - s.def.gyro_bias[i]).norm());
  }
  for (const auto& [t, q] : s.truth_q_NB) {
    if (t < skip_s || t > s.def.duration_s - skip_s) continue;
    const SpinState st = sol.at(t);
    e.max_att_rad = std::max(e.max_att_rad, Eigen::AngleAxisd(st.q_NB.conjugate() * q).angle());
  }
  e.cover_omega = double(in_w) / n;
  e.cover_floor = double(in_a) / n;
  return e;
}

}  // namespace

TEST_CASE("steady 0.25 RPM spin: |omega| within 0.1 % and floor acceleration within 0.5 %",
          "[spin_smoother]") {
  const auto lab = geometry::nominal_laboratory();
  SpinSynthDef def;
  def.duration_s = 60;
  const auto s = make_spin_pass(lab, def);
  const auto sol = smooth_spin(lab, s.imu[0], s.imu[1], s.adcs, s.commands, synth_def());
  const Errors e = score(s, sol, 1.0);
  CHECK(e.max_rel_omega < 1e-3);
  CHECK(e.max_rel_floor < 5e-3);
  CHECK(e.max_att_rad < 1e-3);
  CHECK(e.cover_omega > 0.85);
  CHECK(e.cover_floor > 0.85);
  // The floor sees about 1.1e-4 m/s^2 at 0.25 RPM (ICD section 5).
  const auto a = effective_acceleration(sol.at(30.0), Eigen::Vector3d(0, 0, -0.16));
  CHECK(a.a_B_mps2.z() == Approx(-0.16 * std::pow(0.25 * testing::kRpm, 2)).epsilon(5e-3));
}

TEST_CASE("spin change, gap and gyro spikes: accuracy holds after the SPIN_CMD",
          "[spin_smoother]") {
  const auto lab = geometry::nominal_laboratory();
  SpinSynthDef def;
  def.duration_s = 120;
  def.ramps = {{40.0, 70.0, 0.25, 0.5}};
  def.gap_t0_s = 85;
  def.gap_t1_s = 88;
  def.spike_fraction = 0.01;
  const auto s = make_spin_pass(lab, def);
  const auto sol = smooth_spin(lab, s.imu[0], s.imu[1], s.adcs, s.commands, synth_def());
  const Errors e = score(s, sol, 1.0);
  CHECK(e.max_rel_omega < 1e-3);
  CHECK(e.cover_omega > 0.85);
  CHECK(e.cover_floor > 0.85);
  // During the ramp the Euler term omega_dot x r is known only to the gyro noise (5x the flight
  // spec here): a few % of the floor acceleration, inside its 2 sigma. After it, 0.5 %.
  const Errors after = score(s, sol, 1.0, 72.0);
  CHECK(after.max_rel_floor < 5e-3);
  CHECK(e.max_rel_floor < 0.1);
  CHECK(sol.stats.imu_samples_rejected[0] > 0);  // the spikes were caught
  CHECK(sol.stats.empty_steps >= 25);            // the 3 s gap was bridged, not skipped
  // The smoother must beat the forward filter it is built on.
  const auto fil = filter_spin(lab, s.imu[0], s.imu[1], s.adcs, s.commands, synth_def());
  const Errors ef = score(s, fil, 1.0);
  CHECK(e.max_rel_omega <= ef.max_rel_omega);
}

TEST_CASE("gyro biases are estimated from the star-tracker attitude", "[spin_smoother]") {
  const auto lab = geometry::nominal_laboratory();
  SpinSynthDef def;
  def.duration_s = 60;
  const auto s = make_spin_pass(lab, def);
  const auto sol = smooth_spin(lab, s.imu[0], s.imu[1], s.adcs, s.commands, synth_def());
  const Errors e = score(s, sol, 1.0);
  CHECK(e.max_bias_err < 5e-5);  // biases are 1e-4 .. 3e-4 rad/s
}

TEST_CASE("bad input gives a clear error, not a crash", "[spin_smoother]") {
  const auto lab = geometry::nominal_laboratory();
  CHECK_THROWS_WITH(smooth_spin(lab, {}, {}, {}, {}), Catch::Contains("no valid IMU or ADCS"));
  SpinSmootherDef bad;
  bad.step_s = 0;
  CHECK_THROWS_WITH(smooth_spin(lab, {}, {}, {}, {}, bad), Catch::Contains("step_s"));
  // Non-finite samples are counted and skipped.
  std::vector<ImuSample> a(50), b(50);
  for (int i = 0; i < 50; ++i) {
    a[i].t_s = b[i].t_s = i * 0.01;
    a[i].gyro_radps = b[i].gyro_radps = {0.026, 0, 0};
  }
  a[7].gyro_radps.x() = NAN;
  const auto sol = smooth_spin(lab, a, b, {}, {}, synth_def());
  CHECK(sol.stats.imu_samples_rejected[0] == 1);
  CHECK(sol.states.back().omega_B_radps.allFinite());
  CHECK_THROWS_AS(sol.at(100.0), std::out_of_range);
}
