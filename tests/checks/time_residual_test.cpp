// The time-correlation residual rule (run_checks.cpp check_time_correlation) on an emulated pass
// whose TIMECORR points at 20 s and 30 s report a TAI 150 us late ([anomalies] timecorr_offset_*):
// below ingest's clock-jump threshold (200 us), so the points stay in one segment and its RMS
// residual grows. One anomaly over the segment (TIMECORR 0 s .. 50 s), no clock jump.
#include "injected_pass.hpp"

using namespace aosat::testing::injected;

TEST_CASE("a bad GPS fix on two TIMECORR points raises time_residual once", "[checks][time]") {
  aosat::testing::TempDir dir("checks-timeres");
  const auto p = check_pass(dir, "timeres",
                            "timecorr_offset_ns = 150000.0\ntimecorr_offset_from_s = 15.0\n"
                            "timecorr_offset_to_s = 35.0\n");
  INFO(p.check.dump(1));
  CHECK(rule_counts(p.check) == std::map<std::string, int>{{"time_residual", 1}});
  const auto a = by_rule(p.check, "time_residual").at(0);
  CHECK(a.at("severity") == "warning");
  CHECK(a.at("samples") == 6);
  CHECK(std::llabs(start_of(a) - tai(0)) < kMs);
  CHECK(std::llabs(stop_of(a) - tai(50)) < kMs);
  // Offsets (0, 0, 150, 150, 0, 0) us at x = 0..5: the least-squares line is flat at 50 us, the
  // residuals (-50, -50, 100, 100, -50, -50) us, RMS sqrt(30000 / 6) = 70.7 us; the SCLK tick
  // (15.3 us, latched at the PPS edge) adds a few us.
  CHECK(a.at("value").get<double>() == Approx(std::sqrt(30000.0 / 6.0) * 1e3).margin(8e3));
}

TEST_CASE("a clean pass's time correlation residual is the SCLK quantisation", "[checks][time]") {
  aosat::testing::TempDir dir("checks-timeres-clean");
  const auto p = check_pass(dir, "clean", "timecorr_offset_ns = 0.0\n");
  CHECK(p.check.at("anomalies").empty());
}
