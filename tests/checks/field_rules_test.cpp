// The per-field rules on a hand-written product with known values: limits with two severities
// merged into one anomaly per excursion, rate of change, stuck by count and by time, cadence
// gaps; and a rule naming a field the product lacks fails with the rule's file:line.
#include <catch2/catch.hpp>

#include "aosat/checks/checks.hpp"
#include "aosat/products/pass_product.hpp"
#include "temp_dir.hpp"

using namespace aosat;

namespace {

constexpr std::int64_t kT0 = 850435200'000'000'000;
std::int64_t t_of(double s) {
  return kT0 + static_cast<std::int64_t>(s * 1e9);
}

// A power stream (not named HK: the experiments table reads HK's mode and experiment_id):
// battery_v (f32), 1 Hz, 30 rows.
// battery_v: 8.0 V, a warning excursion at rows 5..6 (8.6), critical at 7 (8.8), back at 8;
// a 1 V step at row 12 (rate); rows 15..24 identical (stuck, by count 5 and by time); row 26
// missing (a 2 s gap between rows 25 and 27).
std::filesystem::path make_product(const std::filesystem::path& dir) {
  ingest::StreamDef hk{"PWR", 0x011, std::nullopt, {}};
  hk.fields.push_back({"battery_v", ingest::ScalarType::kF32, 1, "V", 1.0, {}, {}, ""});
  const auto h5 = dir / "pass.h5";
  products::PassInfo info;
  info.pass_id = "FIELD-1";
  products::PassProduct p(h5, info, {hk});
  for (int i = 0; i < 30; ++i) {
    if (i == 26) continue;
    double v = 8.0 + 0.001 * i;  // changes every row: never stuck by accident
    if (i == 5 || i == 6) v = 8.6;
    if (i == 7) v = 8.8;
    if (i >= 12) v -= 1.0;
    if (i >= 15 && i <= 24) v = 7.0;
    ingest::Sample s;
    s.sclk_ticks = static_cast<std::uint64_t>(i) << 16;
    s.t_tai_ns = t_of(i);
    s.values = {v};
    p.add_sample(hk, s);
  }
  p.finish();
  return h5;
}

}  // namespace

TEST_CASE("field rules raise one anomaly per run with the worst value and its limit",
          "[checks][field]") {
  aosat::testing::TempDir dir("field-rules");
  const auto h5 = make_product(dir.path());
  const auto config = checks::parse_check_config(R"([[field]]
name = "battery"
stream = "PWR"
field = "battery_v"
warning_max = 8.5
critical_max = 8.7
max_rate_per_s = 0.5
stuck_samples = 5
max_gap_s = 1.5
)",
                                                 "rules.toml");
  const auto report = checks::run_checks(h5, config);
  std::map<std::string, std::vector<products::Anomaly>> by_kind;
  for (const auto& a : report.anomalies)
    if (a.rule == "battery") by_kind[a.kind].push_back(a);
  // Limits: rows 5..7 are one excursion, critical for its worst sample (8.8 > 8.7).
  REQUIRE(by_kind["limit"].size() == 1);
  const auto& lim = by_kind["limit"][0];
  CHECK(lim.start_tai_ns == t_of(5));
  CHECK(lim.stop_tai_ns == t_of(7));
  CHECK(lim.samples == 3);
  CHECK(lim.severity == "critical");
  CHECK(static_cast<float>(lim.value) == 8.8f);
  CHECK(lim.limit == 8.7);
  // Rate: into and out of the excursion (0.6 V/s up at 5, 0.8 down at 8 after 8.8 at 7, the
  // rows 5 -> 6 -> 7 rise 0 then 0.2 V/s), the 1 V step at 12, the step to 7.0 V at 15 (-0.015
  // V/s: no) and out of the stuck run at 25 (+0.025: no).
  REQUIRE(by_kind["rate"].size() == 3);
  CHECK(by_kind["rate"][0].start_tai_ns == t_of(5));
  CHECK(by_kind["rate"][1].start_tai_ns == t_of(8));
  CHECK(by_kind["rate"][2].start_tai_ns == t_of(12));
  CHECK(by_kind["rate"][2].value == Approx(-0.999).margin(1e-5));
  // Stuck: rows 15..24, 10 identical samples.
  REQUIRE(by_kind["stuck"].size() == 1);
  CHECK(by_kind["stuck"][0].start_tai_ns == t_of(15));
  CHECK(by_kind["stuck"][0].stop_tai_ns == t_of(24));
  CHECK(by_kind["stuck"][0].samples == 10);
  CHECK(by_kind["stuck"][0].value == 7.0);
  // Cadence: the missing row 26.
  REQUIRE(by_kind["cadence"].size() == 1);
  CHECK(by_kind["cadence"][0].start_tai_ns == t_of(25));
  CHECK(by_kind["cadence"][0].stop_tai_ns == t_of(27));
  CHECK(by_kind["cadence"][0].value == Approx(2.0));
}

TEST_CASE("stuck by time: identical for stuck_s seconds", "[checks][field]") {
  aosat::testing::TempDir dir("field-stuck");
  const auto h5 = make_product(dir.path());
  const auto config = checks::parse_check_config(
      "[[field]]\nstream = \"PWR\"\nfield = \"battery_v\"\nstuck_s = 9.0\n", "rules.toml");
  const auto report = checks::run_checks(h5, config);
  std::vector<products::Anomaly> stuck;
  for (const auto& a : report.anomalies)
    if (a.kind == "stuck") stuck.push_back(a);
  REQUIRE(stuck.size() == 1);  // rows 15..24 span 9 s; rows 5..6 (8.6 twice) span 1 s
  CHECK(stuck[0].rule == "PWR.battery_v");
  CHECK(stuck[0].limit == 9.0);
}

TEST_CASE("a rule naming a field the product lacks fails, naming the rule's file:line",
          "[checks][field]") {
  aosat::testing::TempDir dir("field-missing");
  const auto h5 = make_product(dir.path());
  const auto config = checks::parse_check_config(
      "[pass]\nclock_jump = \"off\"\n\n[[field]]\nstream = \"PWR\"\nfield = \"battery_vv\"\n"
      "max_gap_s = 2\n",
      "rules.toml");
  CHECK_THROWS_WITH(checks::run_checks(h5, config),
                    Catch::Contains("rules.toml:4") && Catch::Contains("battery_vv"));
  const auto no_stream = checks::parse_check_config(
      "[[field]]\nstream = \"PWRR\"\nfield = \"battery_v\"\nmax_gap_s = 2\n", "rules.toml");
  CHECK_THROWS_WITH(checks::run_checks(h5, no_stream),
                    Catch::Contains("rules.toml:1") && Catch::Contains("no stream 'PWRR'"));
}
