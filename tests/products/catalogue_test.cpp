// Catalogue: schema created idempotently with a version; pass rows, APIDs, losses, statistics.
#include "aosat/products/catalogue.hpp"

#include <sqlite3.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include "temp_dir.hpp"

using namespace aosat::products;

namespace {
std::filesystem::path temp_db(const std::string& name) {
  auto p = aosat::testing::process_temp_root() /
           ("aosat-catalogue-" + std::to_string(::getpid()) + "-" + name);
  std::filesystem::remove(p);
  return p;
}

ProductSummary summary_fixture() {
  ProductSummary s;
  s.streams.push_back(
      {"IMU_A", "/telemetry/IMU_A", 0x020, 6000, 600, 1'000'000'000, 60'990'000'000});
  s.streams.push_back({"HK", "/telemetry/HK", 0x010, 600, 600, 1'000'000'000, 600'000'000'000});
  s.rejected_by_cause = {{"crc", 3}, {"duplicate", 12}, {"rs_uncorrectable", 0}};
  s.link_counters = {{"bytes_in", 9'000'000}, {"frames_ok", 7000}};
  s.images = 17;
  return s;
}
}  // namespace

TEST_CASE("catalogue records a pass with its APIDs, losses and statistics", "[catalogue]") {
  const auto path = temp_db("pass.sqlite");
  PassRecord r;
  r.pass_id = "P1";
  r.start_tai_ns = 851'774'400'000'000'000LL;  // 2026-12-28T00:00:00 TAI-ish, any value
  r.stop_tai_ns = r.start_tai_ns + 600'000'000'000LL;
  r.station = "lab";
  r.product_path = "/out/p1.h5";
  r.raw_path = "/out/p1.cadu";
  r.bytes = 9'000'000;
  r.frames = 7000;
  r.packets = 1200;
  {
    Catalogue cat(path);
    CHECK(cat.schema_version() == kCatalogueSchemaVersion);
    cat.upsert_pass(r);  // at ingest start: incomplete
    CHECK(cat.find_pass("P1")->status == "incomplete");
    r.status = "complete";
    cat.record_pass(r, summary_fixture());
    cat.record_pass(r, summary_fixture());  // recording twice replaces, never duplicates
  }
  Catalogue cat(path);  // reopening an existing catalogue is idempotent
  CHECK(cat.schema_version() == kCatalogueSchemaVersion);
  const auto p = cat.find_pass("P1");
  REQUIRE(p);
  CHECK(p->status == "complete");
  CHECK(p->bytes == 9'000'000);
  CHECK(p->frames == 7000);
  CHECK(p->packets == 1200);
  CHECK(p->stop_tai_ns - p->start_tai_ns == 600'000'000'000LL);
  CHECK(p->product_path == "/out/p1.h5");
  const auto apids = cat.apids_seen("P1");
  REQUIRE(apids.size() == 2);
  CHECK(apids[0].apid == 0x010);
  CHECK(apids[0].stream == "HK");
  CHECK(apids[1].stream == "IMU_A");
  CHECK(apids[1].samples == 6000);
  CHECK(apids[1].packets == 600);
  CHECK(apids[1].last_tai_ns == 60'990'000'000);
  const auto losses = cat.losses("P1");
  REQUIRE(losses.size() == 3);
  CHECK(losses[0].cause == "crc");
  CHECK(losses[0].count == 3);
  CHECK(losses[1].count == 12);
  CHECK(cat.statistic("P1", "bytes_in") == 9'000'000u);
  CHECK(cat.statistic("P1", "images") == 17u);
  CHECK_FALSE(cat.statistic("P1", "nope"));
  CHECK(cat.passes().size() == 1);
}

TEST_CASE("catalogue UTC columns follow TAI - 37 s", "[catalogue]") {
  const auto path = temp_db("utc.sqlite");
  Catalogue cat(path);
  PassRecord r;
  r.pass_id = "EPOCH";
  r.start_tai_ns = 0;  // 2000-01-01T12:00:00 TAI
  r.stop_tai_ns = 37'000'000'000LL;
  cat.upsert_pass(r);
  const auto p = cat.find_pass("EPOCH");
  CHECK(p->start_utc == "2000-01-01T11:59:23.000000000Z");
  CHECK(p->stop_utc == "2000-01-01T12:00:00.000000000Z");
}

TEST_CASE("catalogue errors name the file", "[catalogue]") {
  CHECK_THROWS_WITH(Catalogue("/nonexistent-dir/cat.sqlite"),
                    Catch::Contains("/nonexistent-dir/cat.sqlite"));
  const auto path = temp_db("newer.sqlite");
  {
    sqlite3* db = nullptr;
    sqlite3_open(path.c_str(), &db);
    sqlite3_exec(db, "PRAGMA user_version = 99", nullptr, nullptr, nullptr);
    sqlite3_close(db);
  }
  CHECK_THROWS_WITH(Catalogue(path), Catch::Contains("schema version 99"));
  Catalogue ok(temp_db("status.sqlite"));
  PassRecord bad;
  bad.pass_id = "X";
  bad.status = "done";
  CHECK_THROWS_WITH(ok.upsert_pass(bad), Catch::Contains("status 'done'"));
}
