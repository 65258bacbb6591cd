// Spin-state reconstruction from the whole pass: both IMUs (gyro + accelerometer, whose
// centripetal signal at known positions measures omega), the ADCS attitude and rate, and the
// SPIN_CMD events. A multiplicative extended Kalman filter (Lefferts, Markley & Shuster 1982,
// J. Guidance 5(5):417) runs forward, then a Rauch-Tung-Striebel pass (Rauch, Tung & Striebel
// 1965, AIAA J. 3(8):1445) runs backward over the stored filter states, because the ground holds
// the whole pass and a smoother uses the future samples as well as the past ones.
//
// Plain inputs (sample arrays in seconds since any epoch the caller chooses), plain outputs; this
// header knows nothing of packets or files. Frames: B body (= chamber), N J2000. Quaternions are
// q_NB: they rotate body vectors into J2000 (v_N = q_NB * v_B), the ICD's "body to J2000".
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "aosat/geometry/geometry.hpp"

namespace aosat::reconstruct {

struct ImuSample {
  double t_s = 0.0;
  Eigen::Vector3d gyro_radps = Eigen::Vector3d::Zero();  // sensor axes
  Eigen::Vector3d accel_mps2 = Eigen::Vector3d::Zero();  // specific force, sensor axes
};

struct AdcsSample {
  double t_s = 0.0;
  Eigen::Quaterniond q_NB = Eigen::Quaterniond::Identity();
  Eigen::Vector3d rate_B_radps = Eigen::Vector3d::Zero();
  bool star_tracker_valid = true;  // ICD status bit0; attitude is used only when set
};

struct SpinCommand {
  double t_s = 0.0;
  double target_rpm = 0.0;
};

// Noise model and tuning; sigma values are per raw sample. The defaults are the AOSAT+ sensor
// specification as the emulator models it (emulator/src/instruments.cpp: gyro white noise
// 2e-5 rad/s per 100 Hz sample, biases ~5e-5 rad/s, accelerometer 2e-6 m/s^2, star tracker
// 2e-5 rad, ADCS rate 2e-5 rad/s); replace them with the flight data-sheet values.
struct SpinSmootherDef {
  double step_s = 0.1;                    // filter step; IMU samples are binned per step
  double gyro_sigma_radps = 2e-5;         // white noise per gyro sample
  double accel_sigma_mps2 = 2e-6;         // white noise per accelerometer sample
  double adcs_rate_sigma_radps = 2e-5;    // ADCS rate (its own estimate, taken as unbiased)
  double adcs_attitude_sigma_rad = 2e-5;  // star-tracker attitude, per axis
  double gyro_bias_prior_radps = 5e-4;    // initial bias uncertainty (10x the spec)
  double accel_bias_prior_mps2 = 1e-4;
  double gyro_bias_walk = 1e-7;   // rad/s/sqrt(s): bias instability as random walk
  double accel_bias_walk = 1e-7;  // m/s^2/sqrt(s)
  // omega_dot is a random walk (no inertia needed): q in rad/s^2 per sqrt(s). Quiet spin vs a
  // commanded spin change, where the wheels or torquers apply an unknown torque profile.
  double alpha_walk_quiet = 1e-7;
  double alpha_walk_manoeuvre = 2e-4;
  double manoeuvre_window_s = 180.0;  // after a SPIN_CMD the manoeuvre noise applies this long
  // A torque switching on or off is a step in omega_dot. It happens at the SPIN_CMD time and
  // when the spin reaches the commanded rate; there the filter adds this jerk impulse (1 sigma,
  // rad/s^2) so omega_dot re-converges at once instead of lagging behind the random walk.
  double alpha_impulse_radps2 = 5e-3;
  double outlier_mad_k = 5.0;  // per-bin rejection of spikes beyond k x MAD (per axis)
  double gate_chi2 = 30.0;     // innovation gate (chi^2, 3 dof) for a whole bin / sample
};

// What the smoother knows at one time. Covariance order: [attitude error (3), omega_B (3),
// omega_dot_B (3), gyro bias A (3), gyro bias B (3), accel bias A (3), accel bias B (3)].
struct SpinState {
  static constexpr int kN = 21;
  using Cov = Eigen::Matrix<double, kN, kN>;
  double t_s = 0.0;
  Eigen::Quaterniond q_NB = Eigen::Quaterniond::Identity();
  Eigen::Vector3d omega_B_radps = Eigen::Vector3d::Zero();
  Eigen::Vector3d omega_dot_B_radps2 = Eigen::Vector3d::Zero();
  Eigen::Vector3d gyro_bias_radps[2] = {Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  Eigen::Vector3d accel_bias_mps2[2] = {Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  Cov P = Cov::Identity();

  Eigen::Vector3d sigma(int block) const { return P.diagonal().segment<3>(3 * block).cwiseSqrt(); }
  // 1-sigma of |omega| from the omega block, linearised along omega.
  double omega_norm_sigma() const;
};

// Apparent acceleration of a point fixed in B (or moving with velocity v_B): the negative of
// the frame's acceleration, a = -omega x (omega x r) - omega_dot x r - 2 omega x v (centrifugal,
// Euler, Coriolis), with its covariance from the omega/omega_dot blocks.
struct EffectiveAcceleration {
  Eigen::Vector3d a_B_mps2 = Eigen::Vector3d::Zero();
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  double norm_sigma() const;  // 1-sigma of |a|, linearised
};
EffectiveAcceleration effective_acceleration(
    const SpinState& s, const Eigen::Vector3d& r_B_m,
    const Eigen::Vector3d& v_B_mps = Eigen::Vector3d::Zero());

struct SpinSmootherStats {
  std::size_t imu_samples_used[2] = {0, 0};
  std::size_t imu_samples_rejected[2] = {0, 0};  // spikes (MAD) and non-finite values
  std::size_t adcs_used = 0;
  std::size_t adcs_rejected = 0;  // gated or non-finite
  std::size_t bins_gated = 0;     // whole IMU bins rejected by the innovation gate
  std::size_t empty_steps = 0;    // steps with no measurement (gaps)
};

struct SpinSolution {
  std::vector<SpinState> states;  // smoothed, one per step, increasing time
  SpinSmootherStats stats;
  // Interpolated state at t (linear in omega, omega_dot, biases, slerp on attitude); the
  // covariance is the nearer step's. Throws std::out_of_range outside the solution's span.
  SpinState at(double t_s) const;
  bool empty() const { return states.empty(); }
};

// Inputs: IMU_A and IMU_B samples (any order; non-finite samples are counted and skipped),
// ADCS samples and SPIN_CMD events. The laboratory gives the IMU positions and axes.
// Throws std::invalid_argument naming the problem when nothing can be solved (no samples,
// bad tuning values).
SpinSolution smooth_spin(const geometry::Laboratory& lab, std::vector<ImuSample> imu_a,
                         std::vector<ImuSample> imu_b, std::vector<AdcsSample> adcs,
                         const std::vector<SpinCommand>& commands, const SpinSmootherDef& def = {});

// Forward filter only (same model), for comparison with the smoother in tests and benches.
SpinSolution filter_spin(const geometry::Laboratory& lab, std::vector<ImuSample> imu_a,
                         std::vector<ImuSample> imu_b, std::vector<AdcsSample> adcs,
                         const std::vector<SpinCommand>& commands, const SpinSmootherDef& def = {});

}  // namespace aosat::reconstruct
