// The penetrometer rule (run_checks.cpp check_penetrometer) on an emulated pass whose load cell
// reads 5 mN high over [-69, -67) s ([anomalies] pen_force_*), while the rod is still at home
// (it leaves at -65.2 s): one pen_home_force anomaly over those PEN samples.
#include "injected_pass.hpp"

using namespace aosat::testing::injected;

TEST_CASE("a load cell offset with the rod at home raises pen_force_stroke once", "[checks][pen]") {
  aosat::testing::TempDir dir("checks-pen");
  const auto p = check_pass(dir, "pen",
                            "pen_force_offset_n = 0.005\npen_force_from_s = -69.0\n"
                            "pen_force_to_s = -67.0\n");
  INFO(p.check.dump(1));
  CHECK(rule_counts(p.check) == std::map<std::string, int>{{"pen_force_stroke", 1}});
  const auto a = by_rule(p.check, "pen_force_stroke").at(0);
  CHECK(a.at("kind") == "pen_home_force");
  CHECK(a.at("field") == "force_n");
  CHECK(a.at("limit").get<double>() == 1e-3);
  CHECK(a.at("value").get<double>() == Approx(0.005).margin(1e-6));  // the noise is 2e-8 N
  // 100 Hz: 200 samples, the first and last within one sample period of the window's ends.
  CHECK(std::llabs(start_of(a) - tai(-69)) <= kSamplePeriod);
  CHECK(std::llabs(stop_of(a) - tai(-67)) <= kSamplePeriod);
  CHECK(a.at("samples").get<int>() >= 199);
  CHECK(a.at("samples").get<int>() <= 201);
}

TEST_CASE("a load cell offset during the stroke is not a home-force anomaly", "[checks][pen]") {
  // With the rod out the plate may touch the bed: the rule cannot tell an offset from regolith.
  aosat::testing::TempDir dir("checks-pen-out");
  const auto p = check_pass(dir, "pen",
                            "pen_force_offset_n = 0.005\npen_force_from_s = -50.0\n"
                            "pen_force_to_s = -45.0\n");
  INFO(p.check.dump(1));
  CHECK(p.check.at("anomalies").empty());
}
