// aosat-checkd on loopback, as separate processes: `aosat emulate --tcp` (a 60 s pass with
// anomalies injected, emulator [anomalies], at 10x) -> aosat-ingestd -> aosat-archiverd and
// aosat-checkd. The final anomalies checkd publishes, and what archiverd stores from them in
// /anomalies and the catalogue, are exactly those `aosat check` raises on the archived product
// (same ids, rules, TAI ranges, values); every live (provisional) per-field anomaly published
// during the pass is one of them, to 1 ms (the fit in force when decoded against the final one).
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>

#include "aosat/dds/anomaly_bridge.hpp"
#include "aosat/dds/topics.hpp"
#include "aosat/products/anomalies.hpp"
#include "aosat/products/catalogue.hpp"
#include "dds_test_util.hpp"
#include "process_util.hpp"
#include "temp_dir.hpp"

namespace fs = std::filesystem;
using namespace aosat;
using namespace aosat::dds::test;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

namespace {

const std::string kBin = AOSAT_BINARY_DIR;
const std::string kAosat = kBin + "/services/aosat/aosat";
const std::string kIngestd = kBin + "/services/ingestd/aosat-ingestd";
const std::string kArchiverd = kBin + "/services/archiverd/aosat-archiverd";
const std::string kCheckd = kBin + "/services/checkd/aosat-checkd";

// As tests/checks/emulated_pass_test.cpp: science recorded over [-70, -10] s; a temperature
// beyond its limit (per-field, live), a stuck gyro axis (per-field, live), and a load cell offset
// with the rod at home (a pass-level rule: only in the final check).
const char* kEmulator = R"([pass]
seed = 4
duration_s = 60.0
recorded_s = 60.0
playback_age_s = 70.0
spin_cmd_at_s = -60.0
spin_cmd_rpm = 0.3
image_rate_hz = 0.1
[anomalies]
hk_temp_channel = 4
hk_temp_offset_c = 40.0
hk_temp_from_s = 20.0
hk_temp_to_s = 35.0
imu_stuck = 0
imu_stuck_axis = 1
imu_stuck_from_s = -40.0
imu_stuck_to_s = -30.0
pen_force_offset_n = 0.005
pen_force_from_s = -69.0
pen_force_to_s = -67.0
)";

bool same(const products::Anomaly& a, const products::Anomaly& b) {
  return a.id == b.id && a.rule == b.rule && a.kind == b.kind && a.severity == b.severity &&
         a.stream == b.stream && a.field == b.field && a.start_tai_ns == b.start_tai_ns &&
         a.stop_tai_ns == b.stop_tai_ns && a.samples == b.samples && a.value == b.value &&
         a.limit == b.limit && a.unit == b.unit && a.message == b.message;
}

products::Anomaly from_json(const nlohmann::json& j) {
  products::Anomaly a;
  a.id = j.at("id");
  a.rule = j.at("rule");
  a.kind = j.at("kind");
  a.severity = j.at("severity");
  a.stream = j.at("stream");
  a.field = j.at("field");
  a.start_tai_ns = j.at("start_tai_ns");
  a.stop_tai_ns = j.at("stop_tai_ns");
  a.samples = j.at("samples");
  a.value = j.at("value");
  a.limit = j.at("limit");
  a.unit = j.at("unit");
  a.message = j.at("message");
  return a;
}

}  // namespace

TEST_CASE("checkd on loopback raises what aosat check raises on the archived product",
          "[dds][multiprocess][checkd]") {
  aosat::testing::TempDir tmp("checkd-pipeline");
  const fs::path dir = tmp.path();
  const std::uint32_t domain = private_domain_id();
  const std::string dds_table = "[dds]\ndomain_id = " + std::to_string(domain) +
                                "\ncyclone_config = \"" + std::string(AOSAT_SOURCE_DIR) +
                                "/deploy/cyclonedds-loopback.xml\"\n";
  std::ofstream(dir / "emulator.toml") << kEmulator;
  Child station({kAosat, "emulate", "--tcp", "0", "--port-file", (dir / "port").string(),
                 "--rate-x", "10", "--config", (dir / "emulator.toml").string(), "--quiet"},
                (dir / "station.out").string(), (dir / "station.err").string());
  int port = 0;
  for (auto end = Clock::now() + 60s; Clock::now() < end && port <= 0;) {
    std::ifstream pf(dir / "port");
    if (!(pf >> port)) port = 0;
    if (port <= 0) std::this_thread::sleep_for(20ms);
  }
  REQUIRE(port > 0);
  std::ofstream(dir / "ingestd.toml") << "[ingestd]\nsource = \"tcp://127.0.0.1:" << port
                                      << "\"\nconnect_timeout_s = 10\npass_id = 3\n"
                                      << "pass_name = \"CHK-PASS\"\nraw_archive = \"pass.cadu\"\n"
                                      << "stats_period_ms = 200\n"
                                      << dds_table;
  std::ofstream(dir / "archiverd.toml")
      << "[archiverd]\nproduct = \"pass.h5\"\ncatalogue = \"catalogue.sqlite\"\n"
      << "pass_name = \"CHK-PASS\"\nfinish_idle_s = 2.0\nanomalies_wait_s = 60\n"
      << "[health]\nperiod_ms = 200\n"
      << dds_table;
  std::ofstream(dir / "checkd.toml") << "[checkd]\npass_name = \"CHK-PASS\"\nfinish_idle_s = 2.0\n"
                                     << "product_wait_s = 60\n[health]\nperiod_ms = 200\n"
                                     << dds_table;

  // An operator's display: every Anomaly and AnomalyRun published.
  dds::Node node(loopback_config(domain));
  auto atopic = node.topic<aosat_topics_Anomaly>(dds::topic::kAnomaly);
  auto areader = node.reader(atopic);
  auto rtopic = node.topic<aosat_topics_AnomalyRun>(dds::topic::kAnomalyRun);
  auto rreader = node.reader(rtopic);
  std::vector<products::Anomaly> live, final_dds;
  std::optional<aosat_topics_AnomalyRun> run;
  const auto take = [&]() {
    areader.take_each(
        [&](const aosat_topics_Anomaly& a, const dds_sample_info_t&) {
          (a.provisional ? live : final_dds).push_back(dds::from_dds(a));
          CHECK(a.pass_id == 3);
          CHECK(std::string(a.pass_name) == "CHK-PASS");
        },
        std::size_t{1} << 20);
    rreader.take_each([&](const aosat_topics_AnomalyRun& r, const dds_sample_info_t&) { run = r; });
  };

  Child checkd({kCheckd, (dir / "checkd.toml").string()}, (dir / "checkd.out").string(),
               (dir / "checkd.err").string());
  Child archiverd({kArchiverd, (dir / "archiverd.toml").string()}, (dir / "archiverd.out").string(),
                  (dir / "archiverd.err").string());
  Child ingestd({kIngestd, (dir / "ingestd.toml").string()}, (dir / "ingestd.out").string(),
                (dir / "ingestd.err").string());
  INFO("checkd: " << checkd.err() << "archiverd: " << archiverd.err()
                  << "ingestd: " << ingestd.err());
  // The live anomalies arrive while the pass is still streaming (the station not done yet).
  std::size_t live_before_end = 0;
  for (auto end = Clock::now() + 90s; Clock::now() < end && station.running();) {
    take();
    live_before_end = live.size();
    if (station.wait(50ms)) break;
  }
  for (auto end = Clock::now() + 90s; Clock::now() < end && !run;) {
    take();
    std::this_thread::sleep_for(50ms);
  }
  REQUIRE(run);
  REQUIRE(checkd.wait(20s) == 0);
  REQUIRE(archiverd.wait(30s) == 0);
  take();
  ingestd.signal(SIGTERM);
  CHECK(ingestd.wait(10s) == 0);
  CHECK(live_before_end >= 1);

  // What archiverd stored, before `aosat check` replaces it.
  const fs::path h5 = dir / "pass.h5";
  REQUIRE(products::has_anomalies(h5));
  products::AnomalyRunInfo stored_info;
  const auto stored = products::read_anomalies(h5, &stored_info);
  const products::Catalogue cat(dir / "catalogue.sqlite", products::CatalogueAccess::kReadOnly);
  const auto cat_rows = cat.anomalies("CHK-PASS");

  Child check({kAosat, "check", h5.string(), "--json"}, (dir / "check.out").string(),
              (dir / "check.err").string());
  REQUIRE(check.wait(60s) == 0);
  std::ifstream co(dir / "check.out");
  const auto cli = nlohmann::json::parse(co);
  std::vector<products::Anomaly> expected;
  for (const auto& j : cli.at("anomalies")) expected.push_back(from_json(j));
  INFO(cli.dump(1));

  // Three injections: hk_temp_avionics, imu_a_gyro (stuck), pen_force_stroke.
  std::map<std::string, int> rules;
  for (const auto& a : expected) ++rules[a.rule];
  CHECK(rules == std::map<std::string, int>{
                     {"hk_temp_avionics", 1}, {"imu_a_gyro", 1}, {"pen_force_stroke", 1}});
  CHECK(run->anomalies == expected.size());
  CHECK(run->live_anomalies == live.size());
  CHECK(std::string(run->product_path) == fs::absolute(h5).string());
  REQUIRE(final_dds.size() == expected.size());
  REQUIRE(stored.size() == expected.size());
  REQUIRE(cat_rows.size() == expected.size());
  std::map<std::string, products::Anomaly> by_id;
  for (const auto& a : final_dds) by_id[a.id] = a;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    INFO(expected[i].id << " " << expected[i].message);
    CHECK(same(stored[i], expected[i]));
    CHECK(same(cat_rows[i].anomaly, expected[i]));
    REQUIRE(by_id.count(expected[i].id));
    CHECK(same(by_id[expected[i].id], expected[i]));
  }
  // The checker's skipped rules travel with the run.
  CHECK(stored_info.skipped == cli.at("skipped").get<std::vector<std::string>>());

  // Live: the per-field ones, each confirmed by the final check within 1 ms.
  REQUIRE(live.size() == 2);
  for (const auto& l : live) {
    INFO(l.id << " " << l.message);
    CHECK(l.id.rfind("CHK-PASS-live-", 0) == 0);
    bool found = false;
    for (const auto& f : expected)
      found = found ||
              (f.rule == l.rule && f.kind == l.kind && f.field == l.field &&
               f.samples == l.samples && std::llabs(f.start_tai_ns - l.start_tai_ns) <= 1'000'000 &&
               std::llabs(f.stop_tai_ns - l.stop_tai_ns) <= 1'000'000);
    CHECK(found);
  }
  CHECK(checkd.err().find("2 of 2 live anomalies confirmed") != std::string::npos);
}

TEST_CASE("checkd refuses a bad config or rule file, naming file and key", "[dds][checkd]") {
  aosat::testing::TempDir tmp("checkd-config");
  const fs::path bad = tmp.path() / "checkd.toml";
  std::ofstream(bad) << "[checkd]\npass_name = \"X\"\nfinish_idle = 3\n";
  Child c1({kCheckd, bad.string()}, (tmp.path() / "c1.out").string(),
           (tmp.path() / "c1.err").string());
  CHECK(c1.wait(20s) == 2);
  CHECK(c1.err().find(bad.string()) != std::string::npos);
  CHECK(c1.err().find("finish_idle") != std::string::npos);
  // A rule naming a field the dictionary lacks: refused before joining DDS, with file:line.
  const fs::path rules = tmp.path() / "rules.toml";
  std::ofstream(rules) << "[[field]]\nname = \"r\"\nstream = \"HK\"\nfield = \"no_such\"\n"
                       << "warning_max = 1.0\n";
  const fs::path good = tmp.path() / "checkd2.toml";
  std::ofstream(good) << "[checkd]\nchecks = \"" << rules.string() << "\"\n";
  Child c2({kCheckd, good.string()}, (tmp.path() / "c2.out").string(),
           (tmp.path() / "c2.err").string());
  CHECK(c2.wait(20s) == 1);
  CHECK(c2.err().find(rules.string() + ":") != std::string::npos);
  CHECK(c2.err().find("no field 'no_such'") != std::string::npos);
}
