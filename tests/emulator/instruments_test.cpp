// Instrument models against closed-form values: spin kinematics, centripetal and Euler
// acceleration at the IMUs, regolith weight on the skin, penetrometer force law, clock model.
#include <catch2/catch.hpp>
#include <cmath>

#include "aosat/geometry/geometry.hpp"
#include "instruments.hpp"

using namespace aosat;
using namespace aosat::emulator;

namespace {
constexpr double kRpm = 2.0 * M_PI / 60.0;
SpinProfile ramp_profile() {
  SpinProfile s;
  s.segments.push_back({-100.0, 0.25 * kRpm, 0.25 * kRpm, 0.0});
  s.segments.push_back({10.0, 0.25 * kRpm, 0.5 * kRpm, 0.005 * kRpm});  // 50 s ramp
  return s;
}
}  // namespace

TEST_CASE("spin profile: ramp rate, angle integral and attitude", "[instruments]") {
  const SpinProfile s = ramp_profile();
  CHECK(s.omega_rad_s(0.0) == Approx(0.25 * kRpm));
  CHECK(s.omega_rad_s(35.0) == Approx(0.375 * kRpm));
  CHECK(s.omega_dot_rad_s2(35.0) == Approx(0.005 * kRpm));
  CHECK(s.omega_rad_s(100.0) == Approx(0.5 * kRpm));
  CHECK(s.omega_dot_rad_s2(100.0) == 0.0);
  // Angle: 10 s at w0, 50 s ramp (mean 0.375 RPM), 40 s at 0.5 RPM.
  const double expected = (10 * 0.25 + 50 * 0.375 + 40 * 0.5) * kRpm;
  CHECK(s.angle_rad(100.0) == Approx(expected).epsilon(1e-12));
  CHECK(s.angle_rad(-20.0) == Approx(-20 * 0.25 * kRpm).epsilon(1e-12));
  // q_BN turns about body X: body +Y maps to a vector rotated by the angle within N.
  const Eigen::Vector3d y0 = s.q_BN(0.0) * Eigen::Vector3d::UnitY();
  const Eigen::Vector3d y1 = s.q_BN(100.0) * Eigen::Vector3d::UnitY();
  CHECK(std::acos(std::clamp(y0.dot(y1), -1.0, 1.0)) ==
        Approx(std::fmod(expected, 2 * M_PI) > M_PI ? 2 * M_PI - std::fmod(expected, 2 * M_PI)
                                                    : std::fmod(expected, 2 * M_PI))
            .epsilon(1e-9));
}

TEST_CASE("accelerometer truth is centripetal plus Euler acceleration", "[instruments]") {
  const auto lab = geometry::nominal_laboratory();
  const SpinProfile s = ramp_profile();
  BedProfile bed;
  Instruments ins(lab, s, bed, 1);
  const Eigen::Vector3d r_a(0.0, 0.08, 0.10);  // IMU_A (ICD 5)
  const double w = s.omega_rad_s(35.0), wd = s.omega_dot_rad_s2(35.0);
  const Eigen::Vector3d a = ins.specific_force_B(r_a, 35.0);
  // w x (w x r) = -w^2 r_perp for spin about X; Euler wd x r = wd (0, -z, y).
  CHECK(a.x() == Approx(0.0).margin(1e-15));
  CHECK(a.y() == Approx(-w * w * 0.08 - wd * 0.10).epsilon(1e-12));
  CHECK(a.z() == Approx(-w * w * 0.10 + wd * 0.08).epsilon(1e-12));
  // ICD 5: at 0.25 RPM the floor sees about 1.1e-4 m/s^2.
  CHECK(ins.g_eff({0.0, 0.0, -0.16}, 0.0) == Approx(1.1e-4).epsilon(0.02));
  // Noisy samples average to the truth.
  double sum_gx = 0, sum_ay = 0;
  const int n = 2000;
  for (int k = 0; k < n; ++k) {
    const auto m = ins.imu(0, 0.0);
    sum_gx += m.gyro[0];
    sum_ay += m.accel[1];
  }
  CHECK(sum_gx / n == Approx(0.25 * kRpm).margin(3e-4));  // within the seeded bias
  CHECK(sum_ay / n == Approx(-std::pow(0.25 * kRpm, 2) * 0.08).margin(2e-7));
}

TEST_CASE("floor taxels carry the weight of the regolith column", "[instruments]") {
  const auto lab = geometry::nominal_laboratory();
  SpinProfile s;
  s.segments.push_back({-100.0, 1.0 * kRpm, 1.0 * kRpm, 0.0});
  BedProfile bed;
  bed.mean_height_m = -0.09;  // flat, 7 cm deep
  Instruments ins(lab, s, bed, 2);
  const int n = 400;
  double mean_fn = 0;
  const int taxel = 60;
  for (int k = 0; k < n; ++k) mean_fn += ins.skin(0.0).fn[taxel];
  mean_fn /= n;
  const auto& tx = lab.taxels[taxel];
  const double g = std::pow(1.0 * kRpm, 2) * std::hypot(tx.centre_B.y(), tx.centre_B.z());
  const double expected_n = Instruments::kBulkDensity * 0.07 * tx.size_m * tx.size_m * g;
  CHECK(mean_fn * Instruments::kSkinScaleUn * 1e-6 == Approx(expected_n).epsilon(0.01));
}

TEST_CASE("penetrometer force is zero above the bed and grows with depth", "[instruments]") {
  const auto lab = geometry::nominal_laboratory();
  SpinProfile s;
  s.segments.push_back({-100.0, 1.0 * kRpm, 1.0 * kRpm, 0.0});
  BedProfile bed;
  bed.mean_height_m = -0.09;
  Instruments ins(lab, s, bed, 3);
  ins.set_penetrometer({0.0, 0.15, 0.001});  // 1 mm/s to 150 mm
  // Surface at z = -0.09: the plate (home z = 0.03) touches it after 120 mm = 120 s.
  CHECK(ins.pen_force_n(119.0) == 0.0);
  CHECK(ins.pen_extension_m(130.0) == Approx(0.130));
  const double f1 = ins.pen_force_n(130.0), f2 = ins.pen_force_n(140.0);
  CHECK(f1 > 0);
  CHECK(f2 > 2.0 * f1);               // linear plus quadratic in depth
  CHECK(ins.pen(200.0).status == 0);  // target reached
  CHECK(ins.pen(60.0).status == 1);   // extending
}

TEST_CASE("the clock model drifts, truncates to ticks and jumps", "[instruments]") {
  ClockModel c;
  c.sclk_at_start_s = 1000.0;
  c.drift_ppm = 50.0;
  c.has_jump = true;
  c.jump_at_s = 100.0;
  c.jump_s = 0.5;
  CHECK(c.sclk_s(10.0) == Approx(1010.0005).epsilon(1e-15));
  CHECK(c.sclk_ticks(0.0) == 1000ull * 65536);
  CHECK(c.sclk_s(100.0) - c.sclk_s(99.999) == Approx(0.5 + 0.001 * (1 + 50e-6)).epsilon(1e-9));
}
