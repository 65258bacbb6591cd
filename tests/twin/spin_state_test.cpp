// Spin-state series: piecewise-linear omega(t), omega_dot as the segment slope, held outside.
#include <catch2/catch.hpp>
#include <cmath>

#include "aosat/twin/defs.hpp"
#include "aosat/twin/spin_state.hpp"

using namespace aosat::twin;

TEST_CASE("spin state interpolates omega and gives the slope as omega_dot", "[twin][spin]") {
  const auto s = SpinStateSeries::ramp_rpm(10.0, 0.0, 20.0, 3.0, Eigen::Vector3d::UnitX());
  const double w3 = 3.0 * 2.0 * M_PI / 60.0;
  CHECK(s.at(0.0).omega_BN_B_rad_s.norm() == 0.0);
  CHECK(s.at(0.0).omega_dot_BN_B_rad_s2.norm() == 0.0);
  CHECK(s.at(15.0).omega_BN_B_rad_s.x() == Approx(0.5 * w3));
  CHECK(s.at(15.0).omega_dot_BN_B_rad_s2.x() == Approx(w3 / 10.0));
  CHECK(s.at(25.0).omega_BN_B_rad_s.x() == Approx(w3));
  CHECK(s.at(25.0).omega_dot_BN_B_rad_s2.norm() == 0.0);
  const auto c = SpinStateSeries::constant_rpm(0.25, Eigen::Vector3d(2, 0, 0));
  CHECK(c.at(1e6).omega_BN_B_rad_s.x() == Approx(0.25 * 2 * M_PI / 60));
  CHECK(rpm_to_rad_s(60.0) == Approx(2 * M_PI));
  SpinStateSeries bad;
  bad.t_s = {0.0};
  CHECK_THROWS_AS(bad.validate(), DefError);
}
