// configs/checks.toml parsing: the embedded default loads, every error names file:line:key.
#include <catch2/catch.hpp>

#include "aosat/checks/checks.hpp"
#include "aosat/common/toml_config.hpp"

using namespace aosat;
using aosat::checks::parse_check_config;

namespace {
std::string error_of(const std::string& text) {
  try {
    (void)parse_check_config(text, "rules.toml");
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST_CASE("the embedded default check config loads with its field rules", "[checks][config]") {
  const auto c = checks::default_check_config();
  CHECK(c.source == "embedded");
  REQUIRE(c.fields.size() >= 10);
  const auto it = std::find_if(c.fields.begin(), c.fields.end(),
                               [](const auto& r) { return r.name == "hk_temp_avionics"; });
  REQUIRE(it != c.fields.end());
  CHECK(it->stream == "HK");
  CHECK(it->field == "temp_c");
  CHECK(it->elements == std::vector<std::size_t>{4});
  CHECK(*it->critical.max == 60.0);
  CHECK(*it->warning.max == 50.0);
  CHECK(c.pass.spin_tolerance_fraction == 0.05);
  CHECK(c.pass.clock_jump == checks::Severity::kCritical);
}

TEST_CASE("a field rule reads every key and names its file:line", "[checks][config]") {
  const auto c = parse_check_config(R"(
[pass]
clock_jump = "off"

[[field]]
name = "battery"
stream = "HK"
field = "battery_v"
warning_min = 6.8
critical_max = 8.7
max_rate_per_s = 0.5
rate_severity = "critical"
stuck_samples = 5
max_gap_s = 2.0
)",
                                    "rules.toml");
  REQUIRE(c.fields.size() == 1);
  const auto& r = c.fields[0];
  CHECK(r.where == "rules.toml:5");
  CHECK(*r.warning.min == 6.8);
  CHECK_FALSE(r.warning.max);
  CHECK(*r.critical.max == 8.7);
  CHECK(*r.max_rate_per_s == 0.5);
  CHECK(r.rate_severity == checks::Severity::kCritical);
  CHECK(*r.stuck_samples == 5);
  CHECK(*r.max_gap_s == 2.0);
  CHECK_FALSE(c.pass.clock_jump);
}

TEST_CASE("check config errors name file, line and key", "[checks][config]") {
  CHECK_THAT(error_of("[spin]\ntolerance = 0.1\n"),
             Catch::Contains("rules.toml:") && Catch::Contains("tolerance"));
  CHECK_THAT(error_of("[pass]\nframe_loss_warning = 2.0\n"),
             Catch::Contains("rules.toml:2") && Catch::Contains("frame_loss_warning"));
  CHECK_THAT(error_of("[[field]]\nstream = \"HK\"\nfield = \"mode\"\nmax_gap_s = 2\n"
                      "gap_severity = \"fatal\"\n"),
             Catch::Contains("rules.toml:5") && Catch::Contains("gap_severity") &&
                 Catch::Contains("fatal"));
  CHECK_THAT(error_of("[[field]]\nstream = \"HK\"\nfield = \"mode\"\nmax_gap = 2\n"),
             Catch::Contains("rules.toml:") && Catch::Contains("max_gap"));
  CHECK_THAT(error_of("[[field]]\nstream = \"HK\"\nfield = \"mode\"\n"),
             Catch::Contains("checks nothing"));
  CHECK_THAT(error_of("[[field]]\nstream = \"HK\"\nfield = \"temp_c\"\nwarning_max = 40\n"
                      "critical_max = 30\n"),
             Catch::Contains("rules.toml:5") && Catch::Contains("critical_max"));
  CHECK_THAT(
      error_of("[[field]]\nname = \"a\"\nstream = \"HK\"\nfield = \"mode\"\nmax_gap_s = 2\n"
               "[[field]]\nname = \"a\"\nstream = \"HK\"\nfield = \"mode\"\nmax_gap_s = 3\n"),
      Catch::Contains("rules.toml:6") && Catch::Contains("declared twice"));
  CHECK_THAT(error_of("[twin\n"), Catch::Contains("rules.toml:1"));
}
