// Private: simple physical models of the AOSAT+ instruments with seeded noise (emulator/README.md
// lists the models and their sources). Times t_s are seconds from the emulator's origin (pass 1
// start); everything is in the body frame B unless named otherwise.
#pragma once

#include <random>

#include "aosat/emulator/pass_emulator.hpp"
#include "aosat/emulator/truth.hpp"
#include "aosat/geometry/geometry.hpp"
#include "packet_encoder.hpp"

namespace aosat::emulator {

struct PenetrometerCommand {
  double t_s = 0.0;
  double target_m = 0.0;
  double speed_m_s = 0.0;
};

class Instruments {
 public:
  Instruments(const geometry::Laboratory& lab, const SpinProfile& spin, const BedProfile& bed,
              std::uint64_t seed);

  void set_penetrometer(PenetrometerCommand cmd) { pen_cmd_ = cmd; }
  // Twin-driven mode: PEN force and the skin's bed surface from these tables (not owned).
  void set_experiment_physics(const ExperimentPhysics* physics) { physics_ = physics; }
  // Effective (centrifugal) acceleration magnitude at r_B, omega^2 times the distance from the
  // spin axis (ICD 5).
  double g_eff(const Eigen::Vector3d& r_B, double t_s) const;

  ImuSample imu(int index, double t_s);  // 0 = IMU_A, 1 = IMU_B
  AdcsRecord adcs(double t_s);
  PenSample pen(double t_s);
  SkinRecord skin(double t_s);
  double pen_extension_m(double t_s) const;
  double pen_force_n(double t_s) const;  // noiseless model

  // Accelerometer truth at r_B: omega x (omega x r) + omega_dot x r (a point fixed in B).
  Eigen::Vector3d specific_force_B(const Eigen::Vector3d& r_B, double t_s) const;

  static constexpr double kBulkDensity = 3000.0 * 0.55;  // grain density x packing (ICD 5)
  static constexpr double kSkinScaleUn = 0.01;           // micro-newtons per LSB
  // Penetration resistance, quasi-static: F = A rho g_eff (k1 d + k2 d^2 / D_plate), linear in
  // depth as in the depth-dependent resistance of Brzinski et al. (PRL 111, 168002, 2013), plus
  // a quadratic term for the growing displaced volume; k1, k2 dimensionless. PassTruth carries
  // them (penetration) for the accuracy tests.
  static constexpr double kPenK1 = 12.0;
  static constexpr double kPenK2 = 3.0;

 private:
  double normal(double sigma) { return sigma * gauss_(rng_); }
  const geometry::Laboratory& lab_;
  const SpinProfile& spin_;
  const BedProfile& bed_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> gauss_{0.0, 1.0};
  std::array<Eigen::Vector3d, 2> gyro_bias_;
  PenetrometerCommand pen_cmd_{};
  const ExperimentPhysics* physics_ = nullptr;
};

}  // namespace aosat::emulator
