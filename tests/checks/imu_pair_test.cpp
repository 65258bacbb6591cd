// The IMU pair rule (run_checks.cpp check_imu_pair) on an emulated pass whose IMU_B gyro z reads
// 0.01 rad/s high over [-40, -30) s ([anomalies] imu_b_gyro_*): ten times the allowed 1 s mean
// difference, so one anomaly over the 1 s windows that overlap the step.
#include "injected_pass.hpp"

using namespace aosat::testing::injected;

TEST_CASE("an IMU_B gyro bias step raises imu_a_vs_b once", "[checks][imu]") {
  aosat::testing::TempDir dir("checks-imu");
  const auto p = check_pass(dir, "imu",
                            "imu_b_gyro_axis = 2\nimu_b_gyro_offset_rad_s = 0.01\n"
                            "imu_b_gyro_from_s = -40.0\nimu_b_gyro_to_s = -30.0\n");
  INFO(p.check.dump(1));
  CHECK(rule_counts(p.check) == std::map<std::string, int>{{"imu_a_vs_b", 1}});
  const auto a = by_rule(p.check, "imu_a_vs_b").at(0);
  CHECK(a.at("field") == "gyro[2]");
  // A - B: the worst window holds the whole step (the biases of the pair differ by ~1e-4).
  CHECK(a.at("value").get<double>() == Approx(-0.01).margin(3e-4));
  CHECK(a.at("limit").get<double>() == -1e-3);
  // Windows start at the first IMU sample (-70 s) every 1 s: the first flagged window starts
  // within one window of -40 s, the last within one window of -31 s.
  const std::int64_t window = 1000 * kMs + kSamplePeriod;
  CHECK(std::llabs(start_of(a) - tai(-40)) <= window);
  CHECK(std::llabs(stop_of(a) - tai(-31)) <= window);
  CHECK(a.at("samples").get<int>() >= 9);
  CHECK(a.at("samples").get<int>() <= 11);
}
