// Analytic truth models shared by the instruments and exported for accuracy tests.
#include <algorithm>
#include <cmath>

#include "aosat/emulator/truth.hpp"

namespace aosat::emulator {

namespace {

// Rate and angle within one spin segment, tau seconds after its start: a linear ramp at
// ramp_rad_s2 from omega0 to the target, then constant (rigid-body spin about +X, ICD 5).
struct SegmentKinematics {
  double omega, omega_dot, angle;
};

SegmentKinematics kinematics(const SpinSegment& s, double tau) {
  const double delta = s.target_rad_s - s.omega0_rad_s;
  const double sign = delta >= 0 ? 1.0 : -1.0;
  const double t_ramp = s.ramp_rad_s2 > 0 ? std::abs(delta) / s.ramp_rad_s2 : 0.0;
  if (t_ramp <= 0.0) return {s.target_rad_s, 0.0, s.target_rad_s * tau};
  if (tau <= t_ramp) {
    const double a = sign * s.ramp_rad_s2;
    return {s.omega0_rad_s + a * tau, a, s.omega0_rad_s * tau + 0.5 * a * tau * tau};
  }
  const double a = sign * s.ramp_rad_s2;
  const double angle_ramp = s.omega0_rad_s * t_ramp + 0.5 * a * t_ramp * t_ramp;
  return {s.target_rad_s, 0.0, angle_ramp + s.target_rad_s * (tau - t_ramp)};
}

// Angle accumulated from the first segment's start to t.
double cumulative_angle(const std::vector<SpinSegment>& segs, double t) {
  double angle = 0.0;
  for (std::size_t i = 0; i < segs.size(); ++i) {
    const double start = segs[i].t0_s;
    if (t <= start && i > 0) break;
    const double end = (i + 1 < segs.size()) ? std::min(t, segs[i + 1].t0_s) : t;
    angle += kinematics(segs[i], end - start).angle;
  }
  return angle;
}

const SpinSegment* segment_at(const std::vector<SpinSegment>& segs, double t) {
  const SpinSegment* s = segs.empty() ? nullptr : &segs.front();
  for (const auto& seg : segs)
    if (seg.t0_s <= t) s = &seg;
  return s;
}

}  // namespace

double SpinProfile::omega_rad_s(double t_s) const {
  const SpinSegment* s = segment_at(segments, t_s);
  if (!s) return 0.0;
  return kinematics(*s, std::max(0.0, t_s - s->t0_s)).omega;
}

double SpinProfile::omega_dot_rad_s2(double t_s) const {
  const SpinSegment* s = segment_at(segments, t_s);
  if (!s || t_s < s->t0_s) return 0.0;
  return kinematics(*s, t_s - s->t0_s).omega_dot;
}

double SpinProfile::angle_rad(double t_s) const {
  if (segments.empty()) return 0.0;
  // Before the first segment the rate is that segment's initial rate.
  auto absolute = [&](double t) {
    const double t0 = segments.front().t0_s;
    if (t < t0) return segments.front().omega0_rad_s * (t - t0);
    return cumulative_angle(segments, t);
  };
  return absolute(t_s) - absolute(0.0);
}

Eigen::Quaterniond SpinProfile::q_BN(double t_s) const {
  // q_BN(t) = q_BN(0) * rot(axis_B, angle): the body turns by +angle about its own axis, so body
  // vectors map to J2000 through the extra body-fixed rotation first.
  return (q_BN0 * Eigen::Quaterniond(Eigen::AngleAxisd(angle_rad(t_s), axis_B))).normalized();
}

double BedProfile::height_m(double x_m, double y_m) const {
  double h = mean_height_m;
  for (const auto& m : modes)
    h += m.amplitude_m * std::cos(m.kx_rad_m * x_m + m.ky_rad_m * y_m + m.phase_rad);
  return h;
}

double BedProfile::height_m(double x_m, double y_m, double t_s) const {
  double h = height_m(x_m, y_m);
  for (const auto& c : craters)
    if (t_s >= c.t_s) h += c.dz_m(std::hypot(x_m - c.x_m, y_m - c.y_m));
  return h;
}

double BedCrater::dz_m(double r_m) const {
  if (radius_m <= 0 || r_m >= 2.0 * radius_m) return 0.0;
  const double q = r_m / radius_m;
  if (q <= 1.0) return rim_height_m - (depth_m + rim_height_m) * (1.0 - q * q);
  return rim_height_m / (q * q * q);
}

double ClockModel::sclk_s(double t_s) const {
  double s = sclk_at_start_s + t_s * (1.0 + drift_ppm * 1e-6);
  if (has_jump && t_s >= jump_at_s) s += jump_s;
  return s;
}

std::uint64_t ClockModel::sclk_ticks(double t_s) const {
  return static_cast<std::uint64_t>(std::floor(sclk_s(t_s) * 65536.0));
}

std::int64_t ClockModel::tai_ns(double t_s) const {
  return pass_start_tai_ns + static_cast<std::int64_t>(std::llround(t_s * 1e9));
}

double SegregationTruth::displacement_m(double diameter_m, double t_s) const {
  if (!active || !(diameter_m > 0) || !(d_ref_m > 0)) return 0.0;
  const double dt = std::clamp(t_s, t_on_s, t_off_s) - t_on_s;
  return rate_m_s * std::log(diameter_m / d_ref_m) * dt;
}

std::size_t SegregationTruth::size_class(double diameter_m) const {
  if (class_edges_m.size() < 3) return 0;
  const auto it = std::upper_bound(class_edges_m.begin() + 1, class_edges_m.end() - 1, diameter_m);
  return static_cast<std::size_t>(it - (class_edges_m.begin() + 1));
}

}  // namespace aosat::emulator
