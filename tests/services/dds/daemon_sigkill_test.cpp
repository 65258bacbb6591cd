// SIGKILL of each telemetry daemon mid-pass, then a restart, as separate processes over loopback
// (deploy/cyclonedds-loopback.xml). What must hold (issue 20): nothing archived twice and nothing
// lost that the raw archive holds. The proof is the one archive path: the product aosat-archiverd
// finishes equals, by h5diff of every dataset and attribute below the root, the product
// `aosat ingest` makes of aosat-ingestd's raw archive (a byte stream with no byte twice: the
// station resumes from the first byte the killed connection did not accept).
//  - aosat-ingestd killed: its restart republishes the raw archive; the archiver drops the copies.
//  - aosat-archiverd killed: its restart makes the product again from the transient-local
//    history of ingestd's writers (configs/qos.toml, class science: keep-all, the whole pass).
//  - aosat-checkd killed: its restart checks the pass again from the same history; the final
//    anomalies it publishes, and what the archiver stores of them, equal `aosat check --json` of
//    the product, and the live ones keep their ids (no anomaly raised twice under two ids).
#include <catch2/catch.hpp>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>

#include "aosat/dds/anomaly_bridge.hpp"
#include "aosat/dds/topics.hpp"
#include "aosat/products/anomalies.hpp"
#include "aosat/products/catalogue.hpp"
#include "aosat/products/pass_product.hpp"
#include "dds_test_util.hpp"
#include "process_util.hpp"
#include "product_compare.hpp"
#include "temp_dir.hpp"

namespace fs = std::filesystem;
using namespace aosat;
using namespace aosat::dds::test;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

namespace {

const std::string kBin = AOSAT_BINARY_DIR;
const std::string kAosat = kBin + "/services/aosat/aosat";
const std::string kStation = kBin + "/tests/services/dds/dds_test_station";
const std::string kIngestd = kBin + "/services/ingestd/aosat-ingestd";
const std::string kArchiverd = kBin + "/services/archiverd/aosat-archiverd";
const std::string kCheckd = kBin + "/services/checkd/aosat-checkd";

// One pass's folder, domain and daemon configs.
struct Station {
  aosat::testing::TempDir tmp;
  fs::path dir;
  std::uint32_t domain = private_domain_id();
  // Domain ids are few (1..200, dds_test_util.hpp): another test process may share ours. The
  // pass id, unique per process, keeps the archiver and checkd to our pass (their pass_id key).
  std::uint32_t pass_id = 100000 + static_cast<std::uint32_t>(getpid());
  Child station;
  explicit Station(const std::string& label) : tmp(label), dir(tmp.path()) {}

  std::string dds_table() const {
    return "[dds]\ndomain_id = " + std::to_string(domain) + "\ncyclone_config = \"" +
           std::string(AOSAT_SOURCE_DIR) + "/deploy/cyclonedds-loopback.xml\"\n";
  }
  Child spawn(const std::string& exe, const std::string& config, const std::string& log) const {
    return Child({exe, (dir / config).string()}, (dir / (log + ".out")).string(),
                 (dir / (log + ".err")).string());
  }
  // Waits for the station's port file (the emulator renders the pass first).
  int port() {
    for (const auto end = Clock::now() + 60s; Clock::now() < end;) {
      std::ifstream pf(dir / "port");
      int p = 0;
      if (pf >> p && p > 0) return p;
      if (station.wait(0ms)) return -1;
      std::this_thread::sleep_for(20ms);
    }
    return -1;
  }
  // dds_test_station: a 40 s pass at 10x (4 s of streaming) with 0.5 % of the CADUs lost on the
  // link, so the rejection log (numbered per ingest run) is republished across a restart too.
  void start_test_station() {
    station = Child(
        {kStation, (dir / "port").string(), (dir / "truth.json").string(), "10", "40", "0.005"},
        (dir / "station.out").string(), (dir / "station.err").string());
    const int p = port();
    REQUIRE(p > 0);
    std::ofstream(dir / "ingestd.toml")
        << "[ingestd]\nsource = \"tcp://127.0.0.1:" << p << "\"\nconnect_timeout_s = 10\n"
        << "pass_id = " << pass_id
        << "\npass_name = \"KILL-PASS\"\nraw_archive = \"raw/pass.cadu\"\n"
        << "stats_period_ms = 200\n[health]\nperiod_ms = 200\n"
        << dds_table();
    std::ofstream(dir / "archiverd.toml")
        << "[archiverd]\nproduct = \"out/pass.h5\"\ncatalogue = \"out/catalogue.sqlite\"\n"
        << "pass_id = " << pass_id << "\npass_name = \"KILL-PASS\"\n"
        << "flush_interval_s = 0.3\nfinish_idle_s = 2.0\n"
        << "[health]\nperiod_ms = 200\n"
        << dds_table();
  }
};

// The product archiverd finished equals `aosat ingest` of ingestd's raw archive: same objects and
// shapes, h5diff finds no difference below the root; of the root's attributes only the writer
// (software_version) differs. Returns the missing report.
nlohmann::json require_product_equals_raw_ingest(const Station& s) {
  const fs::path dds_product = s.dir / "out/pass.h5";
  const fs::path cli_product = s.dir / "cli.h5";
  Child ingest({kAosat, "ingest", (s.dir / "raw/pass.cadu").string(), "--out", cli_product.string(),
                "--quiet"},
               (s.dir / "ingest.out").string(), (s.dir / "ingest.err").string());
  REQUIRE(ingest.wait(60s) == 0);
  const auto a = products::read_summary(cli_product);
  const auto b = products::read_summary(dds_product);
  REQUIRE(a.complete);
  CHECK(b.complete);
  std::map<std::string, std::size_t> sa, sb;
  for (const auto& st : a.streams) sa[st.name] = st.samples;
  for (const auto& st : b.streams) sb[st.name] = st.samples;
  CHECK(sa == sb);
  CHECK(a.images == b.images);
  CHECK(a.rejections_logged > 0);  // the lossy link's rejections crossed the restart too
  CHECK(b.rejections_logged == a.rejections_logged);
  CHECK(a.pass_id == b.pass_id);
  CHECK(h5ls_objects(cli_product, "", s.dir) == h5ls_objects(dds_product, "", s.dir));
  require_h5diff_equal(
      "--exclude-attribute / '" + cli_product.string() + "' '" + dds_product.string() + "'", s.dir);
  std::ifstream rep(dds_product.string() + ".missing.json");
  return nlohmann::json::parse(rep);
}

// The catalogue holds the pass once, complete.
void require_one_complete_pass(const Station& s) {
  const products::Catalogue cat(s.dir / "out/catalogue.sqlite",
                                products::CatalogueAccess::kReadOnly);
  const auto passes = cat.passes();
  REQUIRE(passes.size() == 1);
  CHECK(passes[0].pass_id == "KILL-PASS");
  CHECK(passes[0].status == "complete");
}

std::size_t product_samples(const fs::path& product) {
  std::size_t n = 0;
  for (const auto& st : products::read_summary(product).streams) n += st.samples;
  return n;
}

}  // namespace

TEST_CASE(
    "ingestd killed mid-pass and restarted: the product equals aosat ingest of the raw "
    "archive",
    "[dds][multiprocess][sigkill]") {
  Station s("sigkill-ingestd");
  s.start_test_station();
  Child archiverd = s.spawn(kArchiverd, "archiverd.toml", "archiverd");
  Child ingestd = s.spawn(kIngestd, "ingestd.toml", "ingestd");
  // Mid-pass: once the raw archive holds about a third of the pass (5 MB), the station still
  // streaming.
  const auto raw = s.dir / "raw/pass.cadu";
  for (const auto end = Clock::now() + 30s;
       Clock::now() < end && !(fs::exists(raw) && fs::file_size(raw) > 1'500'000);)
    std::this_thread::sleep_for(20ms);
  REQUIRE(fs::exists(raw));
  const auto raw_at_kill = fs::file_size(raw);
  CHECK_FALSE(s.station.wait(0ms).has_value());
  ingestd.signal(SIGKILL);
  REQUIRE(ingestd.wait(5s) == 128 + SIGKILL);
  Child restarted = s.spawn(kIngestd, "ingestd.toml", "ingestd2");
  INFO("ingestd (restarted): " << restarted.err() << "archiverd: " << archiverd.err());
  REQUIRE(s.station.wait(60s) == 0);
  REQUIRE(archiverd.wait(60s) == 0);
  restarted.signal(SIGTERM);
  CHECK(restarted.wait(10s) == 0);
  CHECK(restarted.err().find("resuming pass KILL-PASS (restart 1)") != std::string::npos);
  CHECK(fs::file_size(raw) > raw_at_kill);

  const auto report = require_product_equals_raw_ingest(s);
  CHECK(report["ingest_restarts"] == 1);
  // The restart republished what the killed daemon had published: the archiver dropped it.
  CHECK(report["duplicates_dropped"].get<std::uint64_t>() > 0);
  require_one_complete_pass(s);
}

TEST_CASE(
    "archiverd killed mid-pass and restarted: the product equals aosat ingest of the raw "
    "archive",
    "[dds][multiprocess][sigkill]") {
  Station s("sigkill-archiverd");
  s.start_test_station();
  Child archiverd = s.spawn(kArchiverd, "archiverd.toml", "archiverd");
  Child ingestd = s.spawn(kIngestd, "ingestd.toml", "ingestd");
  INFO("ingestd: " << ingestd.err());
  // Killed once it flushed part of the pass into its product.
  const auto product = s.dir / "out/pass.h5";
  const auto raw = s.dir / "raw/pass.cadu";
  for (const auto end = Clock::now() + 30s;
       Clock::now() < end &&
       !(fs::exists(product) && fs::exists(raw) && fs::file_size(raw) > 1'500'000);)
    std::this_thread::sleep_for(20ms);
  std::this_thread::sleep_for(400ms);  // past a flush (flush_interval_s = 0.3)
  CHECK_FALSE(s.station.wait(0ms).has_value());
  archiverd.signal(SIGKILL);
  REQUIRE(archiverd.wait(5s) == 128 + SIGKILL);
  REQUIRE(fs::exists(product));
  Child restarted = s.spawn(kArchiverd, "archiverd.toml", "archiverd2");
  INFO("archiverd (restarted): " << restarted.err());
  REQUIRE(s.station.wait(60s) == 0);
  REQUIRE(restarted.wait(60s) == 0);
  ingestd.signal(SIGTERM);
  CHECK(ingestd.wait(10s) == 0);

  const auto report = require_product_equals_raw_ingest(s);
  CHECK(report["ingest_restarts"] == 0);
  CHECK(report["duplicates_dropped"] == 0);  // a fresh product: the history arrives once
  CHECK(product_samples(product) > 10000);
  require_one_complete_pass(s);
}

namespace {

// As checkd_pipeline_test: a 60 s emulated pass with three injected anomalies (a temperature
// beyond its limit and a stuck gyro axis, both raised live, and a load-cell offset with the rod
// at home, a pass-level rule).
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

products::Anomaly anomaly_from_json(const nlohmann::json& j) {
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

bool same(const products::Anomaly& a, const products::Anomaly& b) {
  return a.id == b.id && a.rule == b.rule && a.kind == b.kind && a.severity == b.severity &&
         a.stream == b.stream && a.field == b.field && a.start_tai_ns == b.start_tai_ns &&
         a.stop_tai_ns == b.stop_tai_ns && a.samples == b.samples && a.value == b.value &&
         a.limit == b.limit && a.unit == b.unit && a.message == b.message;
}

}  // namespace

// checkd killed once it raised its first live anomaly, mid-pass; restarted at once, or only once
// the archiver has announced the product (the announcement then predates the restarted daemon).
static void checkd_killed_and_restarted(bool restart_after_announcement) {
  Station s("sigkill-checkd");
  std::ofstream(s.dir / "emulator.toml") << kEmulator;
  s.station = Child({kAosat, "emulate", "--tcp", "0", "--port-file", (s.dir / "port").string(),
                     "--rate-x", "10", "--config", (s.dir / "emulator.toml").string(), "--quiet"},
                    (s.dir / "station.out").string(), (s.dir / "station.err").string());
  const int port = s.port();
  REQUIRE(port > 0);
  std::ofstream(s.dir / "ingestd.toml")
      << "[ingestd]\nsource = \"tcp://127.0.0.1:" << port << "\"\nconnect_timeout_s = 10\n"
      << "pass_id = " << s.pass_id << "\npass_name = \"KILLCHK\"\nraw_archive = \"pass.cadu\"\n"
      << "stats_period_ms = 200\n"
      << s.dds_table();
  std::ofstream(s.dir / "archiverd.toml")
      << "[archiverd]\nproduct = \"pass.h5\"\ncatalogue = \"catalogue.sqlite\"\n"
      << "pass_id = " << s.pass_id << "\npass_name = \"KILLCHK\"\n"
      << "finish_idle_s = 2.0\nanomalies_wait_s = 60\n"
      << "[health]\nperiod_ms = 200\n"
      << s.dds_table();
  std::ofstream(s.dir / "checkd.toml")
      << "[checkd]\npass_id = " << s.pass_id << "\npass_name = \"KILLCHK\"\nfinish_idle_s = 2.0\n"
      << "product_wait_s = 60\n[health]\nperiod_ms = 200\n"
      << s.dds_table();

  dds::Node node(loopback_config(s.domain));
  auto atopic = node.topic<aosat_topics_Anomaly>(dds::topic::kAnomaly);
  auto areader = node.reader(atopic);
  auto rtopic = node.topic<aosat_topics_AnomalyRun>(dds::topic::kAnomalyRun);
  auto rreader = node.reader(rtopic);
  auto ptopic = node.topic<aosat_topics_ProductStatus>(dds::topic::kProductStatus);
  auto preader = node.reader(ptopic);
  std::vector<products::Anomaly> live, final_dds;
  std::optional<aosat_topics_AnomalyRun> run;
  const auto take = [&]() {
    areader.take_each(
        [&](const aosat_topics_Anomaly& a, const dds_sample_info_t&) {
          if (a.pass_id == s.pass_id)
            (a.provisional ? live : final_dds).push_back(dds::from_dds(a));
        },
        std::size_t{1} << 20);
    rreader.take_each([&](const aosat_topics_AnomalyRun& r, const dds_sample_info_t&) {
      if (r.pass_id == s.pass_id) run = r;
    });
  };

  Child checkd = s.spawn(kCheckd, "checkd.toml", "checkd");
  Child archiverd = s.spawn(kArchiverd, "archiverd.toml", "archiverd");
  Child ingestd = s.spawn(kIngestd, "ingestd.toml", "ingestd");
  // Killed once it raised its first live anomaly, while the pass still streams.
  for (const auto end = Clock::now() + 60s; Clock::now() < end && live.empty();) {
    take();
    if (s.station.wait(0ms)) break;
    std::this_thread::sleep_for(20ms);
  }
  REQUIRE_FALSE(live.empty());
  CHECK_FALSE(s.station.wait(0ms).has_value());  // mid-pass
  checkd.signal(SIGKILL);
  REQUIRE(checkd.wait(5s) == 128 + SIGKILL);
  if (restart_after_announcement) {
    bool announced = false;
    for (const auto end = Clock::now() + 60s; Clock::now() < end && !announced;) {
      preader.take_each([&](const aosat_topics_ProductStatus& p, const dds_sample_info_t&) {
        announced = announced || (p.pass_id == s.pass_id && p.pending_writes);
      });
      std::this_thread::sleep_for(20ms);
    }
    REQUIRE(announced);  // and the archiver waits for the anomalies (anomalies_wait_s)
  }
  Child restarted = s.spawn(kCheckd, "checkd.toml", "checkd2");
  INFO("checkd (restarted): " << restarted.err() << "archiverd: " << archiverd.err());
  for (const auto end = Clock::now() + 120s; Clock::now() < end && !run;) {
    take();
    std::this_thread::sleep_for(50ms);
  }
  REQUIRE(run);
  REQUIRE(restarted.wait(20s) == 0);
  REQUIRE(archiverd.wait(30s) == 0);
  take();
  REQUIRE(s.station.wait(10s) == 0);
  ingestd.signal(SIGTERM);
  CHECK(ingestd.wait(10s) == 0);

  const fs::path h5 = s.dir / "pass.h5";
  REQUIRE(products::has_anomalies(h5));
  const auto stored = products::read_anomalies(h5);
  const products::Catalogue cat(s.dir / "catalogue.sqlite", products::CatalogueAccess::kReadOnly);
  const auto cat_rows = cat.anomalies("KILLCHK");
  Child check({kAosat, "check", h5.string(), "--json"}, (s.dir / "check.out").string(),
              (s.dir / "check.err").string());
  REQUIRE(check.wait(60s) == 0);
  std::ifstream co(s.dir / "check.out");
  const auto cli = nlohmann::json::parse(co);
  std::vector<products::Anomaly> expected;
  for (const auto& j : cli.at("anomalies")) expected.push_back(anomaly_from_json(j));
  INFO(cli.dump(1));

  REQUIRE(expected.size() == 3);  // the three injections
  CHECK(run->anomalies == expected.size());
  // Each final anomaly published once, by the restarted daemon (the killed one never got there).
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
  // Live: the restart raised the same two per-field anomalies again under the same ids (one
  // instance each for a keyed reader), both confirmed by the final check. The copies differ at
  // most by the fit in force when decoded (1 ms, as checkd_pipeline_test allows).
  const auto same_live = [](const products::Anomaly& a, const products::Anomaly& b) {
    return a.rule == b.rule && a.kind == b.kind && a.stream == b.stream && a.field == b.field &&
           a.samples == b.samples && std::llabs(a.start_tai_ns - b.start_tai_ns) <= 1'000'000 &&
           std::llabs(a.stop_tai_ns - b.stop_tai_ns) <= 1'000'000;
  };
  std::map<std::string, products::Anomaly> live_by_id;
  for (const auto& l : live) {
    INFO(l.id << " " << l.message);
    CHECK(l.id.rfind("KILLCHK-live-" + l.rule + "-", 0) == 0);
    const auto [it, fresh] = live_by_id.try_emplace(l.id, l);
    if (!fresh) CHECK(same_live(it->second, l));
    bool confirmed = false;
    for (const auto& f : expected) confirmed = confirmed || same_live(f, l);
    CHECK(confirmed);
  }
  CHECK(live.size() > live_by_id.size());  // the killed daemon's first one came again
  CHECK(live_by_id.size() == 2);
  CHECK(run->live_anomalies == 2);
  CHECK(restarted.err().find("2 of 2 live anomalies confirmed") != std::string::npos);
}

TEST_CASE("checkd killed mid-pass and restarted: its final anomalies equal aosat check",
          "[dds][multiprocess][sigkill][checkd]") {
  checkd_killed_and_restarted(false);
}

TEST_CASE("checkd killed mid-pass, restarted after the product was announced: the same anomalies",
          "[dds][multiprocess][sigkill][checkd]") {
  checkd_killed_and_restarted(true);
}
