// Rotating-frame (body frame B) terms of the equations of motion of a grain (private).
// In B, which turns at omega = omega_BN_B(t) about the centre of mass on the spin axis:
//   dv/dt = F/m - omega x (omega x r) - omega_dot x r - 2 omega x v        (Goldstein, ch. 4.10)
// and for the grain spin w measured relative to B (w_inertial = omega + w):
//   dw/dt = tau/I - omega x w - omega_dot.
// The velocity-dependent terms (-2 omega x v, -omega x w) are rotations: they are applied as
// exact rotations of v and w (angle 2|omega|h and |omega|h), so they do no work, and the
// position-dependent terms as kicks, in a symmetric (Strang) split that keeps the leapfrog
// second order (docs/twin_physics.md, "Rotating frame"). The position-dependent kick itself is
// written per component in kick.cpp (vectorised across grains).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

namespace aosat::twin::detail {

// The solution operator of dv/dt = -k omega x v over h: rotation of v about omega by -k|omega|h.
inline Eigen::Matrix3d frame_rotation(const Eigen::Vector3d& omega, double k_times_h) {
  const double w = omega.norm();
  if (w == 0.0) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(-w * k_times_h, omega / w).toRotationMatrix();
}

// Centrifugal potential energy per unit mass, -|omega x r|^2 / 2.
inline double centrifugal_potential_per_kg(const Eigen::Vector3d& omega,
                                           const Eigen::Vector3d& r_B) {
  return -0.5 * omega.cross(r_B).squaredNorm();
}

}  // namespace aosat::twin::detail
