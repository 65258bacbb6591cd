// The RS-correction rule (run_checks.cpp check_link, docs/checks.md) on an emulated pass whose
// CADUs sent over [20, 30) s carry symbol errors in every codeword ([anomalies] rs_errors_*):
// raised once, as a warning, over the pass, with the corrected fraction the emulator made.
#include "injected_pass.hpp"

using namespace aosat::testing::injected;

TEST_CASE("RS symbol errors over 10 s of a 60 s pass raise rs_corrected once", "[checks][rs]") {
  aosat::testing::TempDir dir("checks-rs");
  const auto p =
      check_pass(dir, "rs", "rs_errors_from_s = 20.0\nrs_errors_s = 10.0\nrs_symbol_errors = 4\n");
  INFO(p.check.dump(1));
  // Every damaged codeword is corrected (4 of 16 correctable symbols): nothing else is lost.
  CHECK(rule_counts(p.check) == std::map<std::string, int>{{"rs_corrected", 1}});
  const auto a = by_rule(p.check, "rs_corrected").at(0);
  const double damaged = p.truth.at("rs_damaged_cadus").get<double>();
  const double cadus = p.truth.at("cadus").get<double>();
  // 10 s at 1 Mbit/s: 10 / 10.232 ms = 977 or 978 CADUs.
  CHECK(damaged >= 977);
  CHECK(damaged <= 978);
  CHECK(a.at("value").get<double>() == Approx(damaged / cadus).epsilon(1e-12));
  CHECK(a.at("severity") == "warning");  // about 16 %: above 5 %, below 50 %
  CHECK(a.at("limit").get<double>() == 0.05);
  // A link-level rule is dated by the whole pass: the product's first and last sample.
  CHECK(start_of(a) < tai(-69.9));
  CHECK(stop_of(a) > tai(59.0));
}

TEST_CASE("RS symbol errors over 1 s stay under the warning", "[checks][rs]") {
  aosat::testing::TempDir dir("checks-rs-low");
  const auto p =
      check_pass(dir, "rs", "rs_errors_from_s = 20.0\nrs_errors_s = 1.0\nrs_symbol_errors = 16\n");
  INFO(p.check.dump(1));
  CHECK(p.truth.at("rs_damaged_cadus").get<int>() >= 97);
  CHECK(p.check.at("anomalies").empty());  // 98 of ~5900 codeblocks: 1.7 % < 5 %
}
