// Synthetic spin pass for reconstruct tests and benches: a known omega(t) (steady spin about
// body +X with a small cross-axis part, and optional linear ramps for commanded spin changes),
// integrated to an attitude, sampled by two IMUs and the ADCS with the noise, bias, gap and
// spike faults a test asks for. Truth is analytic, so errors are measured against exact values.
#pragma once

#include <cmath>
#include <random>
#include <vector>

#include "aosat/geometry/geometry.hpp"
#include "aosat/reconstruct/spin_smoother.hpp"

namespace aosat::reconstruct::testing {

constexpr double kRpm = 2.0 * M_PI / 60.0;

struct Ramp {
  double t0_s, t1_s, rpm0, rpm1;
};

struct SpinSynthDef {
  double duration_s = 120.0;
  double rpm = 0.25;
  std::vector<Ramp> ramps;  // spin changes (rpm is continuous, linear inside a ramp)
  Eigen::Vector3d cross_axis_radps{2e-4, -1e-4, 0};  // y, z components (x unused)
  double imu_rate_hz = 100.0, adcs_rate_hz = 10.0;
  double gyro_sigma = 1e-4, accel_sigma = 1e-3, rate_sigma = 5e-4, att_sigma = 1e-4;
  Eigen::Vector3d gyro_bias[2] = {{3e-4, -2e-4, 1e-4}, {-1e-4, 2.5e-4, -3e-4}};
  Eigen::Vector3d accel_bias[2] = {{1e-3, -5e-4, 2e-4}, {-2e-4, 8e-4, -6e-4}};
  double gap_t0_s = -1, gap_t1_s = -1;  // IMU and ADCS silent inside
  double spike_fraction = 0.0;          // IMU samples replaced by a large spike
  unsigned seed = 1;
};

struct SpinSynth {
  std::vector<ImuSample> imu[2];
  std::vector<AdcsSample> adcs;
  std::vector<SpinCommand> commands;
  std::vector<std::pair<double, Eigen::Quaterniond>> truth_q_NB;  // at the ADCS rate, gaps too
  SpinSynthDef def;

  double rpm_at(double t) const {
    double rpm = def.rpm;
    for (const auto& r : def.ramps) {
      if (t >= r.t1_s)
        rpm = r.rpm1;
      else if (t > r.t0_s)
        rpm = r.rpm0 + (r.rpm1 - r.rpm0) * (t - r.t0_s) / (r.t1_s - r.t0_s);
    }
    return rpm;
  }
  Eigen::Vector3d omega(double t) const {
    return {rpm_at(t) * kRpm, def.cross_axis_radps.y(), def.cross_axis_radps.z()};
  }
  Eigen::Vector3d omega_dot(double t) const {
    for (const auto& r : def.ramps)
      if (t > r.t0_s && t < r.t1_s) return {(r.rpm1 - r.rpm0) * kRpm / (r.t1_s - r.t0_s), 0, 0};
    return Eigen::Vector3d::Zero();
  }
};

inline SpinSynth make_spin_pass(const geometry::Laboratory& lab, const SpinSynthDef& def) {
  SpinSynth s;
  s.def = def;
  std::mt19937 rng(def.seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  // Explicit return type: "auto" would return an Eigen expression over a dead temporary.
  auto noise3 = [&](double sigma) -> Eigen::Vector3d {
    return Eigen::Vector3d(n01(rng), n01(rng), n01(rng)) * sigma;
  };
  for (const auto& r : def.ramps) s.commands.push_back({r.t0_s, r.rpm1});
  Eigen::Quaterniond q(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()));
  const double dt = 1e-3;  // truth integration step
  const int per_imu = static_cast<int>(std::lround(1.0 / (def.imu_rate_hz * dt)));
  const int per_adcs = static_cast<int>(std::lround(1.0 / (def.adcs_rate_hz * dt)));
  const long steps = std::lround(def.duration_s / dt);
  for (long k = 0; k <= steps; ++k) {
    const double t = k * dt;
    const bool gap = t >= def.gap_t0_s && t < def.gap_t1_s;
    if (k % per_imu == 0 && !gap) {
      for (int i = 0; i < 2; ++i) {
        const auto& imu = lab.imus[i];
        const Eigen::Vector3d w = s.omega(t), al = s.omega_dot(t), r = imu.position_B;
        ImuSample m;
        m.t_s = t;
        m.gyro_radps = imu.R_sensor_from_B * w + def.gyro_bias[i] + noise3(def.gyro_sigma);
        m.accel_mps2 = imu.R_sensor_from_B * (w.cross(w.cross(r)) + al.cross(r)) +
                       def.accel_bias[i] + noise3(def.accel_sigma);
        if (def.spike_fraction > 0 && u01(rng) < def.spike_fraction) m.gyro_radps.x() += 0.05;
        s.imu[i].push_back(m);
      }
    }
    if (k % per_adcs == 0) s.truth_q_NB.emplace_back(t, q);
    if (k % per_adcs == 0 && !gap) {
      AdcsSample a;
      a.t_s = t;
      const Eigen::Vector3d e = noise3(def.att_sigma);
      // Named axis: a ?: between a vector and Eigen's UnitX() expression dangles (ASan).
      Eigen::Vector3d axis = Eigen::Vector3d::UnitX();
      if (e.norm() > 0) axis = e.normalized();
      a.q_NB = (q * Eigen::Quaterniond(Eigen::AngleAxisd(e.norm(), axis))).normalized();
      a.rate_B_radps = s.omega(t) + noise3(def.rate_sigma);
      s.adcs.push_back(a);
    }
    // Midpoint rotation over dt: q_NB(t+dt) = q_NB(t) Exp(omega(t+dt/2) dt), body-frame rate.
    const Eigen::Vector3d phi = s.omega(t + 0.5 * dt) * dt;
    q = (q * Eigen::Quaterniond(Eigen::AngleAxisd(phi.norm(), phi.normalized()))).normalized();
  }
  return s;
}

}  // namespace aosat::reconstruct::testing
