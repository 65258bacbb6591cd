// The daemons end to end, as separate processes over loopback (deploy/cyclonedds-loopback.xml):
// station (dds_test_station, an emulated pass at 10x the link rate) -> aosat-ingestd ->
// aosat-archiverd, plus checking subscribers in this process. Checks: every sample the emulator
// sent arrives exactly once per APID, in the product too; a subscriber joining mid-pass gets the
// whole pass (transient-local durability, configs/qos.toml); after SIGKILL of the ingest daemon
// and a restart, the product holds every sample once and its missing report names exactly the
// packets that never reached the archive; SIGTERM stops the daemons cleanly.
#include <hdf5.h>
#include <catch2/catch.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <utility>

#include "aosat/dds/telemetry_bridge.hpp"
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
const std::string kStation = kBin + "/tests/services/dds/dds_test_station";
const std::string kIngestd = kBin + "/services/ingestd/aosat-ingestd";
const std::string kArchiverd = kBin + "/services/archiverd/aosat-archiverd";
constexpr double kRateX = 10.0;
constexpr double kPassS = 40.0;  // streamed in 4 s at 10x

using Key = std::tuple<std::string, std::uint16_t, std::uint8_t, std::uint16_t, std::uint64_t>;

struct Truth {
  std::multiset<Key> samples;  // stream, apid, vc, seq, sclk
  std::set<std::tuple<int, std::uint32_t, std::uint64_t>> images;
  std::set<std::tuple<std::uint16_t, std::uint8_t, std::uint16_t>> packets;
  std::map<std::string, std::size_t> per_stream;
};

Truth read_truth(const fs::path& f) {
  std::ifstream in(f);
  const auto j = nlohmann::json::parse(in);
  Truth t;
  for (const auto& s : j["samples"]) {
    t.samples.insert({s[0].get<std::string>(), s[1].get<std::uint16_t>(), s[2].get<std::uint8_t>(),
                      s[3].get<std::uint16_t>(), s[4].get<std::uint64_t>()});
    ++t.per_stream[s[0].get<std::string>()];
  }
  for (const auto& i : j["images"]) {
    t.images.insert({i[0].get<int>(), i[1].get<std::uint32_t>(), i[2].get<std::uint64_t>()});
  }
  for (const auto& p : j["packets"]) {
    t.packets.insert(
        {p[0].get<std::uint16_t>(), p[1].get<std::uint8_t>(), p[2].get<std::uint16_t>()});
  }
  return t;
}

// What a subscriber saw: every delivery, so duplicates show.
struct Seen {
  std::multiset<Key> samples;
  std::multiset<std::tuple<int, std::uint32_t, std::uint64_t>> images;
  std::map<std::string, std::size_t> per_stream;
  bool pass_complete = false;
  std::uint32_t restarts = 0;
  dds::TelemetrySubscriber::Handlers handlers() {
    dds::TelemetrySubscriber::Handlers h;
    h.sample = [this](const ingest::StreamDef& d, const ingest::Sample& s, std::uint32_t) {
      samples.insert({d.name, d.apid, s.from.vc, s.from.sequence_count, s.sclk_ticks});
      ++per_stream[d.name];
    };
    h.image = [this](const ingest::DecodedImage& i, std::uint32_t) {
      images.insert({i.camera, i.image_no, i.sclk_ticks});
    };
    h.stats = [this](const ingest::DecodeStats&, const aosat_topics_DecodeStats& raw) {
      pass_complete = pass_complete || raw.pass_complete;
      restarts = raw.restarts;
    };
    return h;
  }
  std::set<Key> unique() const { return {samples.begin(), samples.end()}; }
};

struct Setup {
  fs::path dir;
  std::uint32_t domain;
  explicit Setup(const std::string& name)
      : dir(aosat::testing::process_temp_root() /
            ("aosat_" + name + "_" + std::to_string(getpid()))),
        domain(private_domain_id()) {
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  ~Setup() { fs::remove_all(dir); }
  std::string dds_table() const {
    return "[dds]\ndomain_id = " + std::to_string(domain) + "\ncyclone_config = \"" +
           std::string(AOSAT_SOURCE_DIR) + "/deploy/cyclonedds-loopback.xml\"\n";
  }
  void write_configs(int port) const {
    std::ofstream(dir / "ingestd.toml")
        << "[ingestd]\nsource = \"tcp://127.0.0.1:" << port << "\"\nconnect_timeout_s = 10\n"
        << "pass_id = 7\npass_name = \"TEST-PASS\"\nraw_archive = \"raw/pass.cadu\"\n"
        << "stats_period_ms = 200\n[health]\nperiod_ms = 200\n"
        << dds_table();
    std::ofstream(dir / "archiverd.toml")
        << "[archiverd]\nproduct = \"out/pass.h5\"\ncatalogue = \"out/catalogue.sqlite\"\n"
        << "pass_name = \"TEST-PASS\"\nflush_interval_s = 0.5\nfinish_idle_s = 2.0\n"
        << "[health]\nperiod_ms = 200\n"
        << dds_table();
  }
  int wait_port(Child& station) const {
    const auto end = Clock::now() + 60s;  // the emulator renders the pass's images first
    while (Clock::now() < end) {
      std::ifstream pf(dir / "port");
      int port = 0;
      if (pf >> port && port > 0) return port;
      if (station.wait(0ms)) return -1;
      std::this_thread::sleep_for(20ms);
    }
    return -1;
  }
};

// The identity of every sample the product holds, read from its own columns (docs/products.md).
std::multiset<Key> read_archived(const fs::path& product, const products::ProductSummary& summary) {
  std::multiset<Key> out;
  const hid_t file = H5Fopen(product.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  REQUIRE(file >= 0);
  const auto column = [&](const std::string& path, hid_t type, void* data, std::size_t n) {
    const hid_t ds = H5Dopen2(file, path.c_str(), H5P_DEFAULT);
    REQUIRE(ds >= 0);
    const hid_t space = H5Dget_space(ds);
    REQUIRE(H5Sget_simple_extent_npoints(space) == static_cast<hssize_t>(n));
    REQUIRE(H5Dread(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) >= 0);
    H5Sclose(space);
    H5Dclose(ds);
  };
  for (const auto& st : summary.streams) {
    const std::size_t n = st.samples;
    std::vector<std::uint64_t> sclk(n);
    std::vector<std::uint8_t> vc(n);
    std::vector<std::uint16_t> seq(n);
    column(st.group + "/sclk_ticks", H5T_NATIVE_UINT64, sclk.data(), n);
    column(st.group + "/vc", H5T_NATIVE_UINT8, vc.data(), n);
    column(st.group + "/sequence_count", H5T_NATIVE_UINT16, seq.data(), n);
    for (std::size_t i = 0; i < n; ++i) out.insert({st.name, st.apid, vc[i], seq[i], sclk[i]});
  }
  H5Fclose(file);
  return out;
}

}  // namespace

TEST_CASE("10x pass: every sample arrives once, a mid-pass subscriber gets the whole pass",
          "[dds][multiprocess]") {
  Setup s("dds_pipeline");
  Child station({kStation, (s.dir / "port").string(), (s.dir / "truth.json").string(),
                 std::to_string(kRateX), std::to_string(kPassS)},
                (s.dir / "station.out").string(), (s.dir / "station.err").string());
  const int port = s.wait_port(station);
  REQUIRE(port > 0);
  s.write_configs(port);

  dds::Node node(loopback_config(s.domain));
  const auto dict = ingest::TelemetryDictionary::embedded_default();
  dds::TelemetrySubscriber checker(node, dict);
  Seen seen;
  auto h = seen.handlers();
  Child archiverd({kArchiverd, (s.dir / "archiverd.toml").string()},
                  (s.dir / "archiverd.out").string(), (s.dir / "archiverd.err").string());
  Child ingestd({kIngestd, (s.dir / "ingestd.toml").string()}, (s.dir / "ingestd.out").string(),
                (s.dir / "ingestd.err").string());
  INFO("ingestd: " << ingestd.err() << "archiverd: " << archiverd.err());

  // Join with a second subscriber once about half of the pass went by.
  const auto t_start = Clock::now();
  while (Clock::now() - t_start < 2s) checker.poll(h, 50ms);
  const std::size_t before_late = seen.samples.size();
  dds::TelemetrySubscriber late(node, dict);
  Seen late_seen;
  auto lh = late_seen.handlers();

  REQUIRE(station.wait(60s) == 0);
  const Truth truth = read_truth(s.dir / "truth.json");
  REQUIRE(truth.samples.size() > 10000);
  const auto end = Clock::now() + 30s;
  while ((seen.samples.size() < truth.samples.size() || seen.images.size() < truth.images.size() ||
          late_seen.samples.size() < truth.samples.size() ||
          late_seen.images.size() < truth.images.size() || !seen.pass_complete) &&
         Clock::now() < end) {
    checker.poll(h, 20ms);
    late.poll(lh, 20ms);
  }
  std::this_thread::sleep_for(300ms);  // anything extra (a duplicate) would show now
  checker.poll(h, 10ms);
  late.poll(lh, 10ms);

  CHECK(before_late > 0);
  CHECK(before_late < truth.samples.size());  // the late subscriber really joined mid-pass
  // Exactly once, per APID and identity.
  CHECK(seen.per_stream == truth.per_stream);
  CHECK((seen.samples == truth.samples));
  CHECK(seen.images.size() == truth.images.size());
  CHECK((std::set(seen.images.begin(), seen.images.end()) == truth.images));
  // Transient-local: the late joiner got the pass from its first sample, not only the rest.
  CHECK(late_seen.per_stream == truth.per_stream);
  CHECK((late_seen.samples == truth.samples));
  CHECK(late_seen.images.size() == truth.images.size());
  CHECK(checker.samples_lost() == 0);

  // The archiver finishes by itself once the pass is complete and quiet.
  REQUIRE(archiverd.wait(30s) == 0);
  const auto summary = products::read_summary(s.dir / "out/pass.h5");
  CHECK(summary.complete);
  std::map<std::string, std::size_t> archived;
  for (const auto& st : summary.streams) archived[st.name] = st.samples;
  CHECK(archived == truth.per_stream);
  CHECK(summary.images == truth.images.size());
  // The archiver's end of pass writes the experiments table too (PassProduct::finish,
  // Catalogue::record_pass): the experiment whose EXPERIMENT start and stop the station sent.
  std::set<std::uint64_t> experiment_sclk;
  for (const auto& k : truth.samples)
    if (std::get<0>(k) == "EVENT_EXPERIMENT") experiment_sclk.insert(std::get<4>(k));
  REQUIRE(experiment_sclk.size() == 2);
  CHECK(summary.experiments_stored);
  REQUIRE(summary.experiments.size() == 1);
  CHECK(summary.experiments[0].start_sclk_ticks == *experiment_sclk.begin());
  CHECK(summary.experiments[0].stop_sclk_ticks == *experiment_sclk.rbegin());
  CHECK_FALSE(summary.experiments[0].start_lost);
  CHECK_FALSE(summary.experiments[0].stop_lost);
  CHECK(summary.experiments[0].commands.size() >= 5);
  const products::Catalogue catalogue(s.dir / "out/catalogue.sqlite",
                                      products::CatalogueAccess::kReadOnly);
  CHECK(catalogue.experiments("TEST-PASS") == summary.experiments);
  std::ifstream rep(s.dir / "out/pass.h5.missing.json");
  const auto report = nlohmann::json::parse(rep);
  CHECK(report["missing_packet_count"] == 0);
  CHECK(report["missing_image_count"] == 0);
  CHECK(report["duplicates_dropped"] == 0);
  CHECK(report["complete"] == true);

  // SIGTERM: the ingest daemon stops cleanly.
  ingestd.signal(SIGTERM);
  CHECK(ingestd.wait(10s) == 0);
  CHECK(ingestd.err().find("SIGTERM: stopping") != std::string::npos);
}

TEST_CASE("SIGKILL of the ingest daemon mid-pass: restart resumes, nothing twice, gaps named",
          "[dds][multiprocess]") {
  Setup s("dds_sigkill");
  Child station({kStation, (s.dir / "port").string(), (s.dir / "truth.json").string(),
                 std::to_string(kRateX), std::to_string(kPassS)},
                (s.dir / "station.out").string(), (s.dir / "station.err").string());
  const int port = s.wait_port(station);
  REQUIRE(port > 0);
  s.write_configs(port);

  dds::Node node(loopback_config(s.domain));
  const auto dict = ingest::TelemetryDictionary::embedded_default();
  dds::TelemetrySubscriber checker(node, dict);
  Seen seen;
  auto h = seen.handlers();
  Child archiverd({kArchiverd, (s.dir / "archiverd.toml").string()},
                  (s.dir / "archiverd.out").string(), (s.dir / "archiverd.err").string());
  Child ingestd({kIngestd, (s.dir / "ingestd.toml").string()}, (s.dir / "ingestd.out").string(),
                (s.dir / "ingestd.err").string());
  const auto t_start = Clock::now();
  while (Clock::now() - t_start < 1500ms) checker.poll(h, 50ms);
  ingestd.signal(SIGKILL);
  REQUIRE(ingestd.wait(5s) == 128 + SIGKILL);
  const std::size_t at_kill = seen.samples.size();
  for (int i = 0; i < 5; ++i) checker.poll(h, 50ms);
  Child restarted({kIngestd, (s.dir / "ingestd.toml").string()}, (s.dir / "ingestd2.out").string(),
                  (s.dir / "ingestd2.err").string());
  INFO("ingestd (restarted): " << restarted.err() << "archiverd: " << archiverd.err());

  REQUIRE(station.wait(60s) == 0);
  const Truth truth = read_truth(s.dir / "truth.json");
  const auto end = Clock::now() + 30s;
  while (!seen.pass_complete && Clock::now() < end) checker.poll(h, 20ms);
  REQUIRE(seen.pass_complete);
  // Topics are not ordered with one another: the statistics saying "complete" can be read before
  // the last samples. Keep reading while the archiver finishes, then until the topics are quiet.
  std::optional<int> archiver_rc;
  while (!(archiver_rc = archiverd.wait(0ms)) && Clock::now() < end + 30s) checker.poll(h, 20ms);
  for (auto n = seen.samples.size(), quiet = std::size_t{0}; quiet < 10; ++quiet) {
    checker.poll(h, 50ms);
    if (seen.samples.size() != n) n = seen.samples.size(), quiet = 0;
  }
  REQUIRE(archiver_rc == 0);
  CHECK(seen.restarts == 1);
  CHECK(at_kill > 0);

  // The restart republished what the raw archive held: the checker saw duplicates...
  const std::set<Key> unique = seen.unique();
  CHECK(seen.samples.size() > unique.size());
  // ... the archive holds each sample once, and exactly the distinct samples delivered.
  const auto summary = products::read_summary(s.dir / "out/pass.h5");
  const std::multiset<Key> archived_all = read_archived(s.dir / "out/pass.h5", summary);
  const std::set<Key> archived(archived_all.begin(), archived_all.end());
  CHECK(archived_all.size() == archived.size());
  std::map<std::string, std::size_t> archived_count, distinct_count;
  for (const auto& k : archived) ++archived_count[std::get<0>(k)];
  for (const auto& k : unique) ++distinct_count[std::get<0>(k)];
  CHECK(archived_count == distinct_count);
  CHECK((archived == unique));
  // Nothing that was not sent.
  for (const auto& k : archived) REQUIRE(truth.samples.count(k) == 1);

  // Exactly the packets that never arrived are reported: per (APID, VC), truth packets between
  // the first and last archived sequence count = archived packets + reported missing, disjoint.
  std::ifstream rep(s.dir / "out/pass.h5.missing.json");
  const auto report = nlohmann::json::parse(rep);
  std::set<std::tuple<std::uint16_t, std::uint8_t, std::uint16_t>> archived_packets, missing;
  for (const auto& k : archived) {
    archived_packets.insert({std::get<1>(k), std::get<2>(k), std::get<3>(k)});
  }
  for (const auto& m : report["missing_packets"]) {
    for (std::uint64_t q = m["first_seq"]; q <= m["last_seq"]; ++q) {
      missing.insert({m["apid"].get<std::uint16_t>(), m["vc"].get<std::uint8_t>(),
                      static_cast<std::uint16_t>(q)});
    }
  }
  std::map<std::pair<std::uint16_t, std::uint8_t>, std::pair<std::uint16_t, std::uint16_t>> span;
  for (const auto& [a, v, q] : archived_packets) {
    auto [it, fresh] = span.try_emplace({a, v}, q, q);
    it->second.first = std::min(it->second.first, q);
    it->second.second = std::max(it->second.second, q);
  }
  std::size_t sent_in_span = 0;
  for (const auto& [a, v, q] : truth.packets) {
    if (a == 0x060) continue;  // image segments: accounted for by image numbers
    const auto it = span.find({a, v});
    if (it == span.end() || q < it->second.first || q > it->second.second) continue;
    ++sent_in_span;
    const bool in_archive = archived_packets.count({a, v, q}) > 0;
    const bool reported = missing.count({a, v, q}) > 0;
    INFO("APID " << a << " VC " << int(v) << " seq " << q);
    REQUIRE(in_archive != reported);
  }
  for (const auto& m : missing) REQUIRE(truth.packets.count(m) == 1);  // no invented losses
  CHECK(sent_in_span == archived_packets.size() + missing.size());
  INFO("missing packets: " << missing.size());
  CHECK(report["missing_packet_count"].get<std::size_t>() == missing.size());

  restarted.signal(SIGTERM);
  CHECK(restarted.wait(10s) == 0);
}

// One archive path (products::PassArchiver): a lossy pass (1 % of CADUs dropped on the link:
// frame gaps, rejected packets, incomplete images) through ingestd -> DDS -> archiverd gives the
// product that `aosat ingest` makes of ingestd's raw archive: h5diff finds no difference in any
// dataset or attribute but the root's, and of the root's only software_version differs. The
// rejection log (Rejection topic) and the configured dictionary's name cross DDS.
#ifdef AOSAT_EXE
TEST_CASE("a lossy pass through ingestd and archiverd equals aosat ingest of its raw archive",
          "[dds][multiprocess][archive]") {
  Setup s("dds_same_product");
  Child station({kStation, (s.dir / "port").string(), (s.dir / "truth.json").string(),
                 std::to_string(kRateX), "20", "0.01"},
                (s.dir / "station.out").string(), (s.dir / "station.err").string());
  const int port = s.wait_port(station);
  REQUIRE(port > 0);
  const std::string dictionary =
      std::string(AOSAT_SOURCE_DIR) + "/configs/telemetry_dictionary.toml";
  std::ofstream(s.dir / "ingestd.toml")
      << "[ingestd]\nsource = \"tcp://127.0.0.1:" << port << "\"\nconnect_timeout_s = 10\n"
      << "pass_id = 9\npass_name = \"SAME-PASS\"\nraw_archive = \"raw/pass.cadu\"\n"
      << "dictionary = \"" << dictionary << "\"\nstats_period_ms = 200\n"
      << s.dds_table();
  std::ofstream(s.dir / "archiverd.toml")
      << "[archiverd]\nproduct = \"out/pass.h5\"\npass_name = \"SAME-PASS\"\n"
      << "dictionary = \"" << dictionary << "\"\nflush_interval_s = 0.5\nfinish_idle_s = 1.5\n"
      << s.dds_table();
  Child archiverd({kArchiverd, (s.dir / "archiverd.toml").string()},
                  (s.dir / "archiverd.out").string(), (s.dir / "archiverd.err").string());
  Child ingestd({kIngestd, (s.dir / "ingestd.toml").string()}, (s.dir / "ingestd.out").string(),
                (s.dir / "ingestd.err").string());
  INFO("ingestd: " << ingestd.err() << "archiverd: " << archiverd.err());
  REQUIRE(station.wait(60s) == 0);
  REQUIRE(archiverd.wait(60s) == 0);
  ingestd.signal(SIGTERM);
  CHECK(ingestd.wait(10s) == 0);

  const fs::path dds_product = s.dir / "out/pass.h5";
  const fs::path cli_product = s.dir / "cli.h5";
  Child ingest({AOSAT_EXE, "ingest", (s.dir / "raw/pass.cadu").string(), "--out",
                cli_product.string(), "--dictionary", dictionary, "--quiet"},
               (s.dir / "ingest.out").string(), (s.dir / "ingest.err").string());
  REQUIRE(ingest.wait(60s) == 0);

  const auto a = products::read_summary(cli_product);
  const auto b = products::read_summary(dds_product);
  REQUIRE(a.complete);
  REQUIRE(b.complete);
  // The pass really was lossy and its rejections were logged (both paths log the same rows).
  std::uint64_t rejected = 0;
  for (const auto& [cause, n] : a.rejected_by_cause) rejected += n;
  CHECK(a.link_counters.at("frames_lost_in_gaps") > 0);
  CHECK(rejected > 0);
  CHECK(a.rejections_logged > 0);
  CHECK(b.rejections_logged == a.rejections_logged);
  CHECK(b.dictionary == dictionary);
  CHECK(a.dictionary == b.dictionary);
  CHECK(a.pass_id == b.pass_id);
  CHECK(a.station == b.station);
  CHECK(a.tai_minus_utc_s == b.tai_minus_utc_s);
  CHECK(a.software_version != b.software_version);  // the one attribute that may differ
  // Every object and attribute below the root (the root's attributes were compared above).
  CHECK(h5ls_objects(cli_product, "", s.dir) == h5ls_objects(dds_product, "", s.dir));
  require_h5diff_equal(
      "--exclude-attribute / '" + cli_product.string() + "' '" + dds_product.string() + "'", s.dir);
}
#endif

#ifdef AOSAT_EXE
// aosat-reconstructd on loopback: while the pass arrives it publishes live SpinState and the
// BedProfile of laser images; killed (SIGKILL) mid-pass and started again it recovers (the final
// reconstruction reads the archiver's finished product); at the pass end its reconstruction,
// written by aosat-archiverd, equals `aosat reconstruct` of that product: h5diff with no
// tolerance (-d 0) finds no difference under /reconstruct, attributes of its datasets included.
TEST_CASE("reconstructd, killed and restarted mid-pass: /reconstruct equals aosat reconstruct",
          "[dds][multiprocess][reconstructd]") {
  const std::string kReconstructd = kBin + "/services/reconstructd/aosat-reconstructd";
  Setup s("dds_reconstructd");
  // 4x: the 40 s pass streams for 10 s, so the kill lands mid-pass.
  Child station({kStation, (s.dir / "port").string(), (s.dir / "truth.json").string(), "4",
                 std::to_string(kPassS)},
                (s.dir / "station.out").string(), (s.dir / "station.err").string());
  const int port = s.wait_port(station);
  REQUIRE(port > 0);
  s.write_configs(port);
  {
    std::ifstream in(s.dir / "archiverd.toml");
    std::string text(std::istreambuf_iterator<char>(in), {});
    const auto at = text.find("[health]");
    text.insert(at, "reconstruct_wait_s = 120\n");
    std::ofstream(s.dir / "archiverd.toml") << text;
  }
  std::ofstream(s.dir / "reconstructd.toml")
      << "[reconstructd]\nproduct = \"out/pass.h5\"\nlive_period_s = 0.5\nfinish_idle_s = 1.0\n"
      << "[health]\nperiod_ms = 200\n"
      << s.dds_table();

  dds::Node node(loopback_config(s.domain));
  auto spin_topic = node.topic<aosat_topics_SpinState>(dds::topic::kSpinState);
  auto spin_reader = node.reader(spin_topic);
  auto bed_topic = node.topic<aosat_topics_BedProfile>(dds::topic::kBedProfile);
  auto bed_reader = node.reader(bed_topic);
  std::size_t spin_states = 0, bed_profiles = 0;
  const auto drain = [&] {
    spin_states += spin_reader.take_each([](const auto&, const auto&) {}, 100000);
    bed_profiles += bed_reader.take_each([](const auto&, const auto&) {}, 100000);
  };

  Child archiverd({kArchiverd, (s.dir / "archiverd.toml").string()},
                  (s.dir / "archiverd.out").string(), (s.dir / "archiverd.err").string());
  Child reconstructd({kReconstructd, (s.dir / "reconstructd.toml").string()},
                     (s.dir / "reconstructd.out").string(), (s.dir / "reconstructd.err").string());
  Child ingestd({kIngestd, (s.dir / "ingestd.toml").string()}, (s.dir / "ingestd.out").string(),
                (s.dir / "ingestd.err").string());
  // Kill it once its first live SpinState arrived, while the station still streams.
  const auto t_start = Clock::now();
  while (spin_states == 0 && Clock::now() - t_start < 60s) {
    drain();
    std::this_thread::sleep_for(20ms);
  }
  CHECK_FALSE(station.wait(0ms).has_value());  // mid-pass
  const std::size_t live_before_kill = spin_states;
  reconstructd.signal(SIGKILL);
  REQUIRE(reconstructd.wait(5s) == 128 + SIGKILL);
  Child restarted({kReconstructd, (s.dir / "reconstructd.toml").string()},
                  (s.dir / "reconstructd2.out").string(), (s.dir / "reconstructd2.err").string());
  INFO("archiverd: " << archiverd.err() << "reconstructd (restarted): " << restarted.err());
  REQUIRE(station.wait(60s) == 0);
  const auto t_pass_end = Clock::now();
  std::optional<int> rc;
  while (!(rc = archiverd.wait(0ms)) && Clock::now() < t_pass_end + 150s) {
    drain();
    std::this_thread::sleep_for(50ms);
  }
  REQUIRE(rc == 0);
  CHECK(restarted.wait(20s) == 0);
  drain();
  ingestd.signal(SIGTERM);
  CHECK(ingestd.wait(10s) == 0);
  CHECK(live_before_kill > 0);  // live SpinState while the pass was arriving
  CHECK(bed_profiles > 0);
  CHECK(archiverd.err().find("wrote /reconstruct from aosat-reconstructd") != std::string::npos);
  const double pass_end_to_reconstruct_s =
      std::chrono::duration<double>(Clock::now() - t_pass_end).count();
  std::printf(
      "reconstructd: %zu SpinState samples (%zu live before the kill), %zu bed profiles; "
      "station done -> archiver done with /reconstruct %.1f s\n",
      spin_states, live_before_kill, bed_profiles, pass_end_to_reconstruct_s);

  const fs::path product = s.dir / "out/pass.h5";
  const fs::path cli = s.dir / "cli.h5";
  fs::copy_file(product, cli);
  Child reconstruct({AOSAT_EXE, "reconstruct", cli.string()}, (s.dir / "rc.out").string(),
                    (s.dir / "rc.err").string());
  REQUIRE(reconstruct.wait(120s) == 0);
  // Everything but the attributes of the /reconstruct group itself (software names the writer);
  // outside /reconstruct the two files are copies.
  CHECK(h5ls_objects(product, "/reconstruct", s.dir) == h5ls_objects(cli, "/reconstruct", s.dir));
  require_h5diff_equal(
      "-d 0 --exclude-attribute /reconstruct '" + product.string() + "' '" + cli.string() + "'",
      s.dir);
  const auto spin_state = [](const fs::path& f) {
    const hid_t file = H5Fopen(f.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    REQUIRE(file >= 0);
    const hid_t a = H5Aopen_by_name(file, "/reconstruct", "spin_state", H5P_DEFAULT, H5P_DEFAULT);
    REQUIRE(a >= 0);
    const hid_t t = H5Aget_type(a);
    std::string v(H5Tget_size(t), '\0');
    H5Aread(a, t, v.data());
    H5Tclose(t);
    H5Aclose(a);
    H5Fclose(file);
    return v;
  };
  CHECK(spin_state(product) == spin_state(cli));
  CHECK(spin_state(product).rfind("smoothed", 0) == 0);
}
#endif
