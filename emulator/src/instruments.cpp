#include "instruments.hpp"

#include <algorithm>
#include <cmath>

namespace aosat::emulator {

namespace {
// Noise levels (1 sigma per sample), chosen so the physical signal at 0.25 RPM stays visible.
constexpr double kGyroNoise = 2.0e-5;         // rad/s, white, per 100 Hz sample
constexpr double kGyroBias = 5.0e-5;          // rad/s, constant per IMU and axis (seeded)
constexpr double kAccelNoise = 2.0e-6;        // m/s^2
constexpr double kImuTempNoise = 0.02;        // degC
constexpr double kAttitudeNoise = 2.0e-5;     // rad, star-tracker-grade
constexpr double kPenPositionNoise = 1.0e-5;  // m
constexpr double kPenForceNoise = 2.0e-8;     // N
constexpr double kSkinNoiseLsb = 1.5;
// Lateral (wall) pressure coefficient at rest, Jaky's K0 = 1 - sin(phi) with phi about 30 deg.
constexpr double kWallK0 = 0.5;
}  // namespace

Instruments::Instruments(const geometry::Laboratory& lab, const SpinProfile& spin,
                         const BedProfile& bed, std::uint64_t seed)
    : lab_(lab), spin_(spin), bed_(bed), rng_(seed) {
  for (auto& b : gyro_bias_)
    b = Eigen::Vector3d(normal(kGyroBias), normal(kGyroBias), normal(kGyroBias));
}

double Instruments::g_eff(const Eigen::Vector3d& r_B, double t_s) const {
  const double w = spin_.omega_rad_s(t_s);
  const Eigen::Vector3d& a = spin_.axis_B;
  const Eigen::Vector3d r_perp = r_B - a * a.dot(r_B);
  return w * w * r_perp.norm();
}

Eigen::Vector3d Instruments::specific_force_B(const Eigen::Vector3d& r_B, double t_s) const {
  const Eigen::Vector3d w = spin_.omega_BN_B(t_s);
  const Eigen::Vector3d wd = spin_.omega_dot_BN_B(t_s);
  return w.cross(w.cross(r_B)) + wd.cross(r_B);
}

ImuSample Instruments::imu(int index, double t_s) {
  const geometry::Imu& g = lab_.imus.at(static_cast<std::size_t>(index));
  const Eigen::Vector3d w = g.R_sensor_from_B * (spin_.omega_BN_B(t_s) + gyro_bias_[index]);
  const Eigen::Vector3d a = g.R_sensor_from_B * specific_force_B(g.position_B, t_s);
  ImuSample s;
  for (int k = 0; k < 3; ++k) {
    s.gyro[k] = static_cast<float>(w[k] + normal(kGyroNoise));
    s.accel[k] = static_cast<float>(a[k] + normal(kAccelNoise));
  }
  const double temp = 21.0 + index * 1.5 + 0.3 * std::sin(t_s / 300.0) + normal(kImuTempNoise);
  s.temp_centi_c = static_cast<std::int16_t>(std::lround(temp * 100.0));
  return s;
}

AdcsRecord Instruments::adcs(double t_s) {
  Eigen::Quaterniond q = spin_.q_BN(t_s);
  const Eigen::Vector3d e(normal(kAttitudeNoise), normal(kAttitudeNoise), normal(kAttitudeNoise));
  q = (q * Eigen::Quaterniond(1.0, 0.5 * e.x(), 0.5 * e.y(), 0.5 * e.z())).normalized();
  if (q.w() < 0) q.coeffs() *= -1.0;  // one hemisphere, w >= 0
  AdcsRecord r;
  r.q = {static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z()),
         static_cast<float>(q.w())};
  const Eigen::Vector3d w = spin_.omega_BN_B(t_s);
  for (int k = 0; k < 3; ++k) r.rate[k] = static_cast<float>(w[k] + normal(kGyroNoise));
  r.status = 0x01;  // star tracker valid, wheels not saturated
  return r;
}

double Instruments::pen_extension_m(double t_s) const {
  if (pen_cmd_.speed_m_s <= 0 || t_s <= pen_cmd_.t_s) return 0.0;
  const double target = std::min(pen_cmd_.target_m, lab_.penetrometer.stroke_m);
  return std::min(target, pen_cmd_.speed_m_s * (t_s - pen_cmd_.t_s));
}

double Instruments::pen_force_n(double t_s) const {
  if (physics_) return physics_->plate_force_at(t_s);
  const auto& p = lab_.penetrometer;
  const Eigen::Vector3d plate = p.plate_centre_B(pen_extension_m(t_s));
  const double surface = bed_.height_m(plate.x(), plate.y(), t_s);
  const double depth = surface - plate.z();
  if (depth <= 0) return 0.0;
  const double area = M_PI * 0.25 * p.plate_diameter_m * p.plate_diameter_m;
  return area * kBulkDensity * g_eff(plate, t_s) *
         (Instruments::kPenK1 * depth + Instruments::kPenK2 * depth * depth / p.plate_diameter_m);
}

PenSample Instruments::pen(double t_s) {
  PenSample s;
  const double ext = pen_extension_m(t_s);
  s.position_mm = static_cast<float>((ext + normal(kPenPositionNoise)) * 1e3);
  s.force_n = static_cast<float>(pen_force_n(t_s) + normal(kPenForceNoise));
  const double target = std::min(pen_cmd_.target_m, lab_.penetrometer.stroke_m);
  if (pen_cmd_.speed_m_s > 0 && t_s > pen_cmd_.t_s && ext < target)
    s.status = 1;
  else if (pen_cmd_.speed_m_s > 0 && ext >= lab_.penetrometer.stroke_m)
    s.status = 3;
  else
    s.status = 0;
  return s;
}

SkinRecord Instruments::skin(double t_s) {
  SkinRecord r;
  r.scale_un = static_cast<float>(kSkinScaleUn);
  const double lsb_n = kSkinScaleUn * 1e-6;
  const double floor_z = lab_.chamber.min_B.z();
  const double wd = spin_.omega_dot_rad_s2(t_s);
  auto to_lsb = [&](double force_n) {
    const double v = std::round(force_n / lsb_n + normal(kSkinNoiseLsb));
    return static_cast<std::int16_t>(std::clamp(v, -32768.0, 32767.0));
  };
  for (std::size_t i = 0; i < kTaxels && i < lab_.taxels.size(); ++i) {
    const geometry::Taxel& tx = lab_.taxels[i];
    const double area = tx.size_m * tx.size_m;
    const double surface = physics_ ? physics_->bed_height_at(t_s)
                                    : bed_.height_m(tx.centre_B.x(), tx.centre_B.y(), t_s);
    double fn = 0, fs_tangential = 0;
    if (i < 132) {
      // Floor: weight of the regolith column above the taxel in the local effective gravity.
      const double column = std::max(0.0, surface - floor_z);
      const double mass = kBulkDensity * column * area;
      fn = mass * g_eff(tx.centre_B, t_s);
      // Euler acceleration omega_dot x r drags the column along the floor while the spin changes.
      fs_tangential = mass * wd * std::hypot(tx.centre_B.y(), tx.centre_B.z());
    } else {
      // -Y wall: lateral pressure K0 rho g (h - z) on the taxel below the surface.
      const double head = std::max(0.0, surface - tx.centre_B.z());
      fn = kWallK0 * kBulkDensity * g_eff(tx.centre_B, t_s) * head * area;
    }
    r.fn[i] = to_lsb(fn);
    r.fs1[i] = to_lsb(0.0);
    r.fs2[i] = to_lsb(fs_tangential);
  }
  return r;
}

}  // namespace aosat::emulator
