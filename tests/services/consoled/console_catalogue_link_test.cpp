// CatalogueLink (services/consoled): the console lists a catalogue's anomalies read-only and
// acknowledges through the catalogue API; the acknowledgement is read back from SQLite. A corrupt
// or missing catalogue is a clear message naming the file, and the file is left byte for byte as
// it was (a missing one is not created).
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "aosat/console/catalogue_link.hpp"
#include "aosat/ingest/telemetry_decoder.hpp"
#include "aosat/products/catalogue.hpp"
#include "temp_dir.hpp"

using namespace aosat;

namespace {

std::string bytes_of(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), {}};
}

console::ConsoleModel model() {
  return console::ConsoleModel(ingest::TelemetryDictionary::embedded_default().streams(), {});
}

}  // namespace

TEST_CASE("anomalies are listed from the catalogue and acknowledged through it",
          "[console][catalogue]") {
  aosat::testing::TempDir dir("console-catalogue");
  const auto path = dir / "cat.sqlite";
  {
    products::Catalogue cat(path);
    products::PassRecord rec;
    rec.pass_id = "EMU-T-1";
    cat.upsert_pass(rec);
    products::Anomaly a;
    a.id = "EMU-T-1-1";
    a.rule = "hk_temp_avionics";
    a.severity = "critical";
    a.stream = "HK";
    a.field = "temp_c[4]";
    a.start_tai_ns = 850435200'000'000'000LL;
    a.stop_tai_ns = a.start_tai_ns + 7'000'000'000LL;
    a.message = "HK temp_c[4] beyond its limits";
    cat.record_anomalies("EMU-T-1", {a}, 37);
  }
  const console::CatalogueLink link(path.string());
  auto m = model();
  link.load(m, "EMU-T-1");
  const auto listed = m.anomalies();
  REQUIRE(listed["anomalies"].size() == 1);
  CHECK(listed["anomalies"][0]["id"] == "EMU-T-1-1");
  CHECK(listed["anomalies"][0]["acknowledged"] == false);
  CHECK(listed["catalogue_error"] == "");

  const std::string before = bytes_of(path);
  const auto unknown = link.acknowledge("EMU-T-1-9", "ops", "2026-12-22T08:00:00Z");
  CHECK(unknown.status == 404);
  CHECK(bytes_of(path) == before);  // nothing written for a refused acknowledgement

  const auto ok = link.acknowledge("EMU-T-1-1", "ops", "2026-12-22T08:00:00Z");
  CHECK(ok.status == 200);
  products::Catalogue back(path, products::CatalogueAccess::kReadOnly);
  const auto rows = back.anomalies("EMU-T-1");
  REQUIRE(rows.size() == 1);
  CHECK(rows[0].acknowledged);
  CHECK(rows[0].acknowledged_by == "ops");
  link.load(m, "EMU-T-1");
  CHECK(m.anomalies()["anomalies"][0]["acknowledged_by"] == "ops");
}

TEST_CASE("a corrupt or missing catalogue is a clear error and is left as it was",
          "[console][catalogue]") {
  aosat::testing::TempDir dir("console-catalogue");
  SECTION("corrupt") {
    const auto path = dir / "cat.sqlite";
    std::ofstream(path, std::ios::binary) << std::string(4096, '\x5a');
    const std::string before = bytes_of(path);
    const console::CatalogueLink link(path.string());
    auto m = model();
    link.load(m, "");
    const std::string err = m.anomalies()["catalogue_error"];
    INFO(err);
    CHECK(err.rfind("catalogue " + path.string() + ": ", 0) == 0);
    CHECK(m.anomalies()["anomalies"].empty());
    const auto r = link.acknowledge("X-1", "ops", "2026-12-22T08:00:00Z");
    INFO(r.message);
    CHECK(r.status == 503);
    CHECK(r.message.find(path.string()) != std::string::npos);
    CHECK(bytes_of(path) == before);
  }
  SECTION("missing") {
    const auto path = dir / "none.sqlite";
    const console::CatalogueLink link(path.string());
    auto m = model();
    link.load(m, "");
    CHECK(m.anomalies()["catalogue_error"] ==
          "catalogue " + path.string() + " does not exist (yet)");
    CHECK(link.acknowledge("X-1", "ops", "now").status == 503);
    CHECK_FALSE(std::filesystem::exists(path));
  }
  SECTION("none configured") {
    CHECK(console::CatalogueLink("").acknowledge("X-1", "ops", "now").status == 409);
  }
}
