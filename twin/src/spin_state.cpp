// Spin-state series: piecewise-linear interpolation of omega_BN_B(t) (spin_state.hpp).
#include "aosat/twin/spin_state.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

#include "aosat/twin/defs.hpp"

namespace aosat::twin {

double rpm_to_rad_s(double rpm) {
  return rpm * 2.0 * std::numbers::pi / 60.0;
}

SpinStateSeries SpinStateSeries::constant(const Eigen::Vector3d& omega_BN_B_rad_s) {
  SpinStateSeries s;
  s.t_s = {0.0};
  s.omega_BN_B_rad_s = {omega_BN_B_rad_s};
  return s;
}

SpinStateSeries SpinStateSeries::constant_rpm(double rpm, const Eigen::Vector3d& axis_B) {
  return constant(axis_B.normalized() * rpm_to_rad_s(rpm));
}

SpinStateSeries SpinStateSeries::ramp_rpm(double t0_s, double rpm0, double t1_s, double rpm1,
                                          const Eigen::Vector3d& axis_B) {
  SpinStateSeries s;
  const Eigen::Vector3d a = axis_B.normalized();
  s.t_s = {t0_s, t1_s};
  s.omega_BN_B_rad_s = {a * rpm_to_rad_s(rpm0), a * rpm_to_rad_s(rpm1)};
  return s;
}

SpinSample SpinStateSeries::at(double t) const {
  SpinSample out;
  if (t_s.empty()) return out;
  if (t_s.size() == 1 || t <= t_s.front()) {
    out.omega_BN_B_rad_s = omega_BN_B_rad_s.front();
    if (!omega_dot_BN_B_rad_s2.empty() && t_s.size() == 1)
      out.omega_dot_BN_B_rad_s2 = omega_dot_BN_B_rad_s2.front();
    return out;
  }
  if (t >= t_s.back()) {
    out.omega_BN_B_rad_s = omega_BN_B_rad_s.back();
    return out;
  }
  const auto it = std::upper_bound(t_s.begin(), t_s.end(), t);
  const std::size_t k = static_cast<std::size_t>(it - t_s.begin()) - 1;
  const double h = t_s[k + 1] - t_s[k];
  const double u = (t - t_s[k]) / h;
  out.omega_BN_B_rad_s = (1.0 - u) * omega_BN_B_rad_s[k] + u * omega_BN_B_rad_s[k + 1];
  if (omega_dot_BN_B_rad_s2.empty()) {
    out.omega_dot_BN_B_rad_s2 = (omega_BN_B_rad_s[k + 1] - omega_BN_B_rad_s[k]) / h;
  } else {
    out.omega_dot_BN_B_rad_s2 =
        (1.0 - u) * omega_dot_BN_B_rad_s2[k] + u * omega_dot_BN_B_rad_s2[k + 1];
  }
  return out;
}

void SpinStateSeries::validate() const {
  auto fail = [](const std::string& m) { throw DefError("spin: " + m); };
  if (omega_BN_B_rad_s.size() != t_s.size()) {
    std::ostringstream os;
    os << "omega_BN_B_rad_s has " << omega_BN_B_rad_s.size() << " samples but t_s has "
       << t_s.size();
    fail(os.str());
  }
  if (!omega_dot_BN_B_rad_s2.empty() && omega_dot_BN_B_rad_s2.size() != t_s.size())
    fail("omega_dot_BN_B_rad_s2 must be empty or have as many samples as t_s");
  for (std::size_t i = 0; i < t_s.size(); ++i) {
    if (!std::isfinite(t_s[i]) || !omega_BN_B_rad_s[i].allFinite()) {
      fail("sample " + std::to_string(i) + " is not finite");
    }
    if (i > 0 && !(t_s[i] > t_s[i - 1])) {
      std::ostringstream os;
      os << "t_s[" << i << "] = " << t_s[i] << " must be > t_s[" << i - 1 << "] = " << t_s[i - 1];
      fail(os.str());
    }
  }
}

}  // namespace aosat::twin
