// /anomalies in the pass product and the catalogue's anomalies table: exact round trips, a
// second write replaces the first, acknowledgements persist across a re-check.
#include "aosat/products/anomalies.hpp"

#include <catch2/catch.hpp>

#include "aosat/products/catalogue.hpp"
#include "aosat/products/pass_product.hpp"
#include "product_fixtures.hpp"
#include "temp_dir.hpp"

using namespace aosat::products;

namespace {

Anomaly make(int n, const std::string& rule, std::int64_t t0) {
  Anomaly a;
  a.id = "P1-" + std::to_string(n);
  a.rule = rule;
  a.kind = "limit";
  a.severity = n % 2 ? "critical" : "warning";
  a.stream = "HK";
  a.field = "temp_c[" + std::to_string(n) + "]";
  a.start_tai_ns = t0;
  a.stop_tai_ns = t0 + 14'000'000'000;
  a.samples = 15;
  a.value = 64.125 + n;
  a.limit = 60.0;
  a.unit = "degC";
  a.message = "HK temp_c beyond its limits";
  return a;
}

void same(const Anomaly& a, const Anomaly& b) {
  CHECK(a.id == b.id);
  CHECK(a.rule == b.rule);
  CHECK(a.kind == b.kind);
  CHECK(a.severity == b.severity);
  CHECK(a.stream == b.stream);
  CHECK(a.field == b.field);
  CHECK(a.start_tai_ns == b.start_tai_ns);
  CHECK(a.stop_tai_ns == b.stop_tai_ns);
  CHECK(a.samples == b.samples);
  CHECK(a.value == b.value);
  CHECK(a.limit == b.limit);
  CHECK(a.unit == b.unit);
  CHECK(a.message == b.message);
}

}  // namespace

TEST_CASE("/anomalies round-trips exactly and a second write replaces it", "[anomalies]") {
  aosat::testing::TempDir dir("anomalies");
  const auto h5 = dir.path() / "pass.h5";
  {
    PassInfo info;
    info.pass_id = "P1";
    PassProduct p(h5, info, testing::test_streams());
    p.add_sample(testing::test_streams()[0], testing::imu_sample(0));
    p.finish();
  }
  CHECK_FALSE(has_anomalies(h5));
  CHECK_THROWS_WITH(read_anomalies(h5), Catch::Contains("no such group"));
  const std::vector<Anomaly> first = {make(1, "hk_temp", 850'435'220'000'000'000),
                                      make(2, "hk_temp", 850'435'240'000'000'000),
                                      make(3, "spin_command", 850'435'260'000'000'000)};
  write_anomalies(h5, first, {"embedded", "1.2.3", {"twin_residual: no /twin", "x: y"}});
  AnomalyRunInfo info;
  auto back = read_anomalies(h5, &info);
  REQUIRE(back.size() == 3);
  for (std::size_t i = 0; i < 3; ++i) same(back[i], first[i]);
  CHECK(info.config == "embedded");
  CHECK(info.software_version == "1.2.3");
  CHECK(info.skipped == std::vector<std::string>{"twin_residual: no /twin", "x: y"});
  write_anomalies(h5, {first[2]}, {"rules.toml", "1.2.3", {}});
  back = read_anomalies(h5, &info);
  REQUIRE(back.size() == 1);
  same(back[0], first[2]);
  CHECK(info.skipped.empty());
  write_anomalies(h5, {}, {"rules.toml", "1.2.3", {}});
  CHECK(has_anomalies(h5));
  CHECK(read_anomalies(h5).empty());
}

TEST_CASE("the catalogue's anomalies: recorded per pass, acknowledged, kept on a re-check",
          "[anomalies][catalogue]") {
  aosat::testing::TempDir dir("anomalies-cat");
  const auto db = dir.path() / "cat.sqlite";
  Catalogue cat(db);
  CHECK(cat.schema_version() == 3);
  const std::vector<Anomaly> a = {make(1, "hk_temp", 850'435'220'000'000'000),
                                  make(2, "spin_command", 850'435'240'000'000'000)};
  // The pass must be recorded first.
  CHECK_THROWS_WITH(cat.record_anomalies("P1", a, 37), Catch::Contains("not recorded"));
  PassRecord r;
  r.pass_id = "P1";
  cat.upsert_pass(r);
  cat.record_anomalies("P1", a, 37);
  auto rows = cat.anomalies("P1");
  REQUIRE(rows.size() == 2);
  same(rows[0].anomaly, a[0]);
  same(rows[1].anomaly, a[1]);
  CHECK(rows[0].start_utc == "2026-12-13T11:59:43.000000000Z");  // TAI 12:00:20, UTC = TAI - 37 s
  CHECK_FALSE(rows[0].acknowledged);
  CHECK_FALSE(cat.acknowledge_anomaly("P1-9", "ops", "2026-12-22T04:00:00Z"));
  CHECK(cat.acknowledge_anomaly("P1-2", "ops", "2026-12-22T04:00:00Z"));
  // Re-check: P1-2 raised again (same rule, stream, field, start) keeps its acknowledgement; a
  // new anomaly comes unacknowledged; P1-1 is gone.
  cat.record_anomalies("P1", {a[1], make(3, "imu_a_gyro", 850'435'250'000'000'000)}, 37);
  rows = cat.anomalies();
  REQUIRE(rows.size() == 2);
  CHECK(rows[0].anomaly.id == "P1-2");
  CHECK(rows[0].acknowledged);
  CHECK(rows[0].acknowledged_by == "ops");
  CHECK(rows[0].acknowledged_utc == "2026-12-22T04:00:00Z");
  CHECK(rows[1].anomaly.id == "P1-3");
  CHECK_FALSE(rows[1].acknowledged);
  CHECK(cat.anomalies("P2").empty());
}
