// Spin state of the chamber: angular velocity of the body frame B relative to inertial N, in B
// components (omega_BN_B), as a time series. The twin takes it as a plain input (from the
// reconstruct spin-state smoother or a commanded profile).
#pragma once

#include <Eigen/Core>
#include <vector>

namespace aosat::twin {

struct SpinSample {
  Eigen::Vector3d omega_BN_B_rad_s = Eigen::Vector3d::Zero();
  Eigen::Vector3d omega_dot_BN_B_rad_s2 = Eigen::Vector3d::Zero();
};

// Piecewise-linear omega(t) through the samples; omega_dot is the slope of the segment (so the
// Euler term is consistent with the interpolated omega) unless omega_dot is given per sample, in
// which case it is interpolated linearly as well. Before the first sample and after the last the
// first / last omega is held with zero omega_dot.
struct SpinStateSeries {
  std::vector<double> t_s;                             // strictly increasing
  std::vector<Eigen::Vector3d> omega_BN_B_rad_s;       // same length as t_s
  std::vector<Eigen::Vector3d> omega_dot_BN_B_rad_s2;  // empty, or same length as t_s

  static SpinStateSeries constant(const Eigen::Vector3d& omega_BN_B_rad_s);
  // Spin about axis_B (unit) at rpm.
  static SpinStateSeries constant_rpm(double rpm, const Eigen::Vector3d& axis_B);
  // Linear ramp from rpm0 at t0_s to rpm1 at t1_s about axis_B.
  static SpinStateSeries ramp_rpm(double t0_s, double rpm0, double t1_s, double rpm1,
                                  const Eigen::Vector3d& axis_B);

  bool empty() const { return t_s.empty(); }
  SpinSample at(double t_s) const;
  // Throws DefError (defs.hpp) naming the first bad sample.
  void validate() const;
};

double rpm_to_rad_s(double rpm);

}  // namespace aosat::twin
