// The incremental per-field rules (field_monitor.hpp): an anomaly comes out as soon as its run
// is over (not only at the pass end), and LiveFieldChecks fed decoded samples (the form
// aosat-checkd gets them over DDS) raises exactly what run_checks raises on the product made of
// the same samples.
#include <catch2/catch.hpp>

#include "aosat/checks/checks.hpp"
#include "aosat/checks/field_monitor.hpp"
#include "aosat/products/pass_product.hpp"
#include "temp_dir.hpp"

using namespace aosat;

namespace {

constexpr std::int64_t kT0 = 850435200'000'000'000;
std::int64_t t_of(double s) {
  return kT0 + static_cast<std::int64_t>(s * 1e9);
}

checks::FieldRule battery_rule() {
  checks::FieldRule r;
  r.name = "pwr_battery";
  r.stream = "PWR";
  r.field = "battery_v";
  r.warning.max = 8.5;
  r.critical.max = 8.7;
  r.max_rate_per_s = 0.5;
  r.stuck_samples = 5;
  r.max_gap_s = 1.5;
  r.where = "test:1";
  return r;
}

ingest::StreamDef pwr_stream() {
  ingest::StreamDef d{"PWR", 0x011, std::nullopt, {}};
  // Raw i16 in 1 mV: the scale is applied as the product applies it.
  d.fields.push_back({"battery_v", ingest::ScalarType::kI16, 1, "V", 0.001, {}, {}, ""});
  return d;
}

// battery_v in mV at 1 Hz: a warning/critical excursion at rows 5..7, a 1 V step at row 12, rows
// 15..24 identical, row 26 missing.
std::vector<ingest::Sample> samples() {
  std::vector<ingest::Sample> out;
  for (int i = 0; i < 30; ++i) {
    if (i == 26) continue;
    std::int64_t mv = 8000 + i;
    if (i == 5 || i == 6) mv = 8600;
    if (i == 7) mv = 8800;
    if (i >= 12) mv -= 1000;
    if (i >= 15 && i <= 24) mv = 7000;
    ingest::Sample s;
    s.sclk_ticks = static_cast<std::uint64_t>(i) << 16;
    s.t_tai_ns = t_of(i);
    s.from.sequence_count = static_cast<std::uint16_t>(i);
    s.values = {ingest::FieldValue{mv}};
    out.push_back(s);
  }
  return out;
}

}  // namespace

TEST_CASE("FieldMonitor reports a limit excursion when it ends, before the pass end",
          "[checks][field_monitor]") {
  checks::FieldMonitor m(battery_rule(), 1, "V");
  const double v[] = {8.0, 8.6, 8.8, 8.0};
  for (int i = 0; i < 3; ++i) m.add(t_of(i), &v[i]);
  // Still beyond its limit at row 2: nothing reported yet besides the rate of the step.
  for (const auto& a : m.take()) CHECK(a.kind != "limit");
  m.add(t_of(3), &v[3]);
  auto out = m.take();
  const auto limit =
      std::find_if(out.begin(), out.end(), [](auto& a) { return a.kind == "limit"; });
  REQUIRE(limit != out.end());
  CHECK(limit->severity == "critical");
  CHECK(limit->start_tai_ns == t_of(1));
  CHECK(limit->stop_tai_ns == t_of(2));
  CHECK(limit->samples == 2);
  CHECK(limit->value == 8.8);
  CHECK(limit->limit == 8.7);
  // The step back (-0.8 V/s at row 3) is a rate violation still open: finish() closes it.
  m.finish();
  const auto rest = m.take();
  REQUIRE(rest.size() == 1);
  CHECK(rest[0].kind == "rate");
  CHECK(rest[0].start_tai_ns == t_of(3));
  CHECK(rest[0].value == Approx(-0.8));
}

TEST_CASE("FieldMonitor refuses an element beyond the field's width", "[checks][field_monitor]") {
  auto r = battery_rule();
  r.elements = {3};
  CHECK_THROWS_WITH(checks::FieldMonitor(r, 3, "V"),
                    Catch::Contains("test:1") && Catch::Contains("element 3"));
}

TEST_CASE("LiveFieldChecks on decoded samples raises what run_checks raises on the product",
          "[checks][field_monitor]") {
  aosat::testing::TempDir dir("field-monitor");
  checks::CheckConfig cfg;
  cfg.fields.push_back(battery_rule());
  // The pass-level rules have nothing to see in this product.
  cfg.pass.spin_enabled = cfg.pass.pen_enabled = cfg.pass.imu_pair_enabled = false;
  cfg.pass.twin_enabled = cfg.pass.dictionary_range_enabled = false;
  cfg.pass.clock_jump.reset();
  const auto def = pwr_stream();
  checks::LiveFieldChecks live(cfg, {def});
  std::vector<products::Anomaly> live_out;
  products::PassInfo info;
  info.pass_id = "LIVE-1";
  const auto h5 = dir.path() / "pass.h5";
  {
    products::PassProduct p(h5, info, {def});
    for (const auto& s : samples()) {
      live.add(def, s);
      for (auto& a : live.take()) live_out.push_back(a);
      p.add_sample(def, s);
    }
    p.finish();
  }
  live.finish();
  for (auto& a : live.take()) live_out.push_back(a);
  CHECK(live.samples_checked() == 29);
  const auto report = checks::run_checks(h5, cfg);
  std::vector<products::Anomaly> batch;
  for (const auto& a : report.anomalies)
    if (a.rule == "pwr_battery") batch.push_back(a);
  // limit (rows 5..7), rate (into the excursion at 5, out of it at 8, the 1 V step at 12),
  // stuck (15..24), cadence (25 -> 27).
  REQUIRE(batch.size() == 6);
  REQUIRE(live_out.size() == batch.size());
  const auto key = [](const products::Anomaly& a) {
    return std::make_tuple(a.start_tai_ns, a.kind, a.stop_tai_ns, a.samples, a.value, a.limit,
                           a.severity, a.message);
  };
  std::sort(live_out.begin(), live_out.end(), [&](auto& a, auto& b) { return key(a) < key(b); });
  std::sort(batch.begin(), batch.end(), [&](auto& a, auto& b) { return key(a) < key(b); });
  for (std::size_t i = 0; i < batch.size(); ++i) {
    INFO(batch[i].message);
    CHECK(key(live_out[i]) == key(batch[i]));
  }
}

TEST_CASE("LiveFieldChecks skips samples without TAI and older ones, and names unknown fields",
          "[checks][field_monitor]") {
  checks::CheckConfig cfg;
  cfg.fields.push_back(battery_rule());
  const auto def = pwr_stream();
  checks::LiveFieldChecks live(cfg, {def});
  auto s = samples();
  auto untimed = s[0];
  untimed.t_tai_ns = 0;
  live.add(def, untimed);
  live.add(def, s[3]);
  live.add(def, s[2]);
  CHECK(live.samples_untimed() == 1);
  CHECK(live.samples_out_of_order() == 1);
  CHECK(live.samples_checked() == 1);
  auto bad = cfg;
  bad.fields[0].field = "battery_mv";
  CHECK_THROWS_WITH(checks::LiveFieldChecks(bad, {def}),
                    Catch::Contains("test:1") && Catch::Contains("no field 'battery_mv'"));
}
