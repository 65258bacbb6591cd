#include "archive_daemon.hpp"

#include <thread>

#include "anomaly_store.hpp"

#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>

#include "aosat/dds/health.hpp"
#include "aosat/dds/telemetry_bridge.hpp"
#include "aosat/products/catalogue.hpp"
#include "aosat/products/pass_product.hpp"

namespace aosat::archiverd {

namespace {
const char* kName = "archiverd";

struct Range {
  std::uint64_t first, last;
};

// Holes between the smallest and largest value seen (values unwrapped by the caller).
std::vector<Range> holes(const std::set<std::uint64_t>& seen) {
  std::vector<Range> out;
  std::optional<std::uint64_t> prev;
  for (std::uint64_t v : seen) {
    if (prev && v > *prev + 1) out.push_back({*prev + 1, v - 1});
    prev = v;
  }
  return out;
}

std::string hex_apid(std::uint16_t apid) {
  char b[8];
  std::snprintf(b, sizeof b, "0x%03X", apid);
  return b;
}

}  // namespace

Config Config::load(const std::filesystem::path& file) {
  const toml::table root = config::parse_file(file.string());
  const config::Table t(root, file.string());
  t.allow_only({"archiverd", "health", "dds"});
  const auto base = std::filesystem::absolute(file).parent_path();
  const auto resolve = [&](const std::string& s) -> std::string {
    if (s.empty() || std::filesystem::path(s).is_absolute()) return s;
    return (base / s).lexically_normal().string();
  };
  Config c;
  const config::Table a = t.sub("archiverd");
  a.allow_only({"product", "catalogue", "missing_report", "pass_name", "station", "dictionary",
                "flush_interval_s", "finish_idle_s", "exit_after_pass", "pass_id", "replay",
                "anomalies_wait_s"});
  c.product = resolve(a.string("product"));
  c.catalogue = resolve(a.string_or("catalogue", ""));
  c.missing_report = resolve(a.string_or("missing_report", ""));
  if (c.missing_report.empty()) c.missing_report = c.product + ".missing.json";
  c.pass_name = a.string_or("pass_name", c.pass_name);
  c.station = a.string_or("station", c.station);
  c.dictionary = resolve(a.string_or("dictionary", ""));
  c.flush_interval = std::chrono::milliseconds(
      static_cast<long>(a.number_in_or("flush_interval_s", 0.01, 3600.0, 1.0) * 1000.0));
  c.finish_idle = std::chrono::milliseconds(
      static_cast<long>(a.number_in_or("finish_idle_s", 0.1, 3600.0, 2.0) * 1000.0));
  c.exit_after_pass = a.boolean_or("exit_after_pass", true);
  if (a.has("pass_id")) {
    const std::int64_t pid = a.integer_or("pass_id", 0);
    if (pid < 0 || pid > 0xFFFFFFFFll) a.fail("pass_id", "must be 0..4294967295");
    c.pass_id = static_cast<std::uint32_t>(pid);
  }
  c.replay = a.boolean_or("replay", false);
  c.anomalies_wait = std::chrono::milliseconds(
      static_cast<long>(a.number_in_or("anomalies_wait_s", 0.0, 86400.0, 0.0) * 1000.0));
  if (auto h = t.sub_if("health")) {
    h->allow_only({"period_ms"});
    c.health_period = std::chrono::milliseconds(
        static_cast<long>(h->number_in_or("period_ms", 10.0, 60000.0, 1000.0)));
  }
  if (auto dd = t.sub_if("dds")) c.dds = dds::NodeConfig::from_table(*dd, base);
  return c;
}

int run(const Config& cfg, const std::atomic<bool>& stop) {
  const auto dictionary = cfg.dictionary.empty()
                              ? ingest::TelemetryDictionary::embedded_default()
                              : ingest::TelemetryDictionary::load(cfg.dictionary);
  const std::int64_t tai_minus_utc_s = dictionary.time_settings().tai_minus_utc_ns / 1000000000;
  dds::Node node(cfg.dds);
  dds::HealthPublisher health(node, kName, cfg.health_period);
  dds::TelemetrySubscriber sub(node, dictionary);
  AnomalyStore anomaly_store(node);
  if (!std::filesystem::path(cfg.product).parent_path().empty()) {
    std::filesystem::create_directories(std::filesystem::path(cfg.product).parent_path());
  }
  products::PassInfo info{cfg.pass_name, cfg.station, "aosat-archiverd", "embedded",
                          tai_minus_utc_s};
  products::PassProduct product(cfg.product, info, dictionary.streams());
  std::optional<products::Catalogue> catalogue;
  products::PassRecord record;
  record.pass_id = cfg.pass_name;
  record.station = cfg.station;
  record.product_path = std::filesystem::absolute(cfg.product).string();
  record.tai_minus_utc_s = tai_minus_utc_s;
  if (!cfg.catalogue.empty()) {
    catalogue.emplace(cfg.catalogue);
    catalogue->upsert_pass(record);  // "incomplete" until finished
  }
  health.event("up: product " + cfg.product +
               (cfg.catalogue.empty() ? "" : ", catalogue " + cfg.catalogue));

  std::set<dds::SampleId> seen;
  std::set<std::tuple<int, std::uint32_t, std::uint64_t>> images_seen;
  std::map<std::pair<std::uint16_t, std::uint8_t>, std::set<std::uint64_t>> seq_seen;
  std::set<std::uint64_t> image_numbers;
  std::uint64_t archived = 0, images = 0, duplicates = 0;
  std::optional<ingest::DecodeStats> last_stats;
  bool pass_complete = false;
  std::uint32_t restarts = 0;
  auto last_data = std::chrono::steady_clock::now();
  auto last_flush = last_data;

  dds::TelemetrySubscriber::Handlers h;
  std::uint64_t foreign = 0;  // data of another pass, or live/replayed when the other is wanted
  std::optional<std::uint32_t> dds_pass_id = cfg.pass_id;
  h.accept = [&](std::uint32_t pass_id, bool replay) {
    const bool ours = replay == cfg.replay && (!cfg.pass_id || pass_id == *cfg.pass_id);
    if (!ours) ++foreign;
    if (ours && !dds_pass_id) dds_pass_id = pass_id;
    return ours;
  };
  h.sample = [&](const ingest::StreamDef& def, const ingest::Sample& s, std::uint32_t) {
    last_data = std::chrono::steady_clock::now();
    if (!seen.insert({def.name, s.from.sequence_count, s.sclk_ticks}).second) {
      ++duplicates;
      return;
    }
    seq_seen[{def.apid, s.from.vc}].insert(s.from.sequence_count);
    product.add_sample(def, s);
    ++archived;
  };
  h.image = [&](const ingest::DecodedImage& img, std::uint32_t) {
    last_data = std::chrono::steady_clock::now();
    if (!images_seen.insert({img.camera, img.image_no, img.sclk_ticks}).second) {
      ++duplicates;
      return;
    }
    image_numbers.insert(img.image_no);
    product.add_image(img);
    ++images;
  };
  h.time_correlation = [&](const ingest::TimeCorrelation& fit, std::uint32_t) {
    product.set_time_correlation(fit);
  };
  h.stats = [&](const ingest::DecodeStats& s, const aosat_topics_DecodeStats& raw) {
    last_stats = s;
    product.set_stats(s);
    restarts = raw.restarts;
    if (raw.pass_complete && !pass_complete) {
      pass_complete = true;
      health.event("ingestd reports pass complete (" + std::to_string(s.samples_out) +
                   " samples decoded)");
    }
  };
  health.set_state(aosat_topics_RUNNING);
  health.tick(true);
  while (!stop.load()) {
    sub.poll(h, std::chrono::milliseconds(100));
    const auto now = std::chrono::steady_clock::now();
    if (now - last_flush >= cfg.flush_interval) {
      const auto w = product.flush();
      health.set_counter("samples_archived", w.samples);
      health.set_counter("images_archived", w.images);
      health.set_counter("duplicates_dropped", duplicates);
      health.set_counter("foreign_dropped", foreign);
      health.set_counter("dds_samples_lost", sub.samples_lost());
      last_flush = now;
    }
    health.tick();
    if (pass_complete && cfg.exit_after_pass && now - last_data >= cfg.finish_idle) break;
  }
  if (stop.load()) health.event("SIGTERM: finishing the product");
  health.set_state(aosat_topics_STOPPING);

  // What never arrived: holes in the sequence counts per (APID, VC), and in the image numbers.
  // Sequence counts are mod 16384 (133.0-B); a pass holds far fewer packets of one APID than
  // that, so a jump of more than half the range is a wrap and is unwrapped first.
  nlohmann::json report;
  report["pass"] = cfg.pass_name;
  report["samples_archived"] = archived;
  report["images_archived"] = images;
  report["duplicates_dropped"] = duplicates;
  report["ingest_restarts"] = restarts;
  report["missing_packets"] = nlohmann::json::array();
  std::uint64_t missing_packets = 0;
  for (const auto& [key, counts] : seq_seen) {
    std::set<std::uint64_t> unwrapped;
    const std::uint64_t lo = *counts.begin(), hi = *counts.rbegin();
    const bool wraps = hi - lo > 8192;
    for (std::uint64_t c : counts) unwrapped.insert(wraps && c < 8192 ? c + 16384 : c);
    for (const Range& r : holes(unwrapped)) {
      report["missing_packets"].push_back({{"apid", key.first},
                                           {"vc", key.second},
                                           {"first_seq", r.first % 16384},
                                           {"last_seq", r.last % 16384},
                                           {"count", r.last - r.first + 1}});
      missing_packets += r.last - r.first + 1;
      product.add_rejection(ingest::RejectCause::kFrameGap,
                            "archiverd: APID " + hex_apid(key.first) + " VC " +
                                std::to_string(key.second) + " packets seq " +
                                std::to_string(r.first % 16384) + ".." +
                                std::to_string(r.last % 16384) + " never arrived",
                            0);
    }
  }
  report["missing_images"] = nlohmann::json::array();
  std::uint64_t missing_images = 0;
  for (const Range& r : holes(image_numbers)) {
    report["missing_images"].push_back({{"first_image_no", r.first}, {"last_image_no", r.last}});
    missing_images += r.last - r.first + 1;
    product.add_rejection(ingest::RejectCause::kBadLength,
                          "archiverd: images " + std::to_string(r.first) + ".." +
                              std::to_string(r.last) + " never arrived",
                          0);
  }
  report["missing_packet_count"] = missing_packets;
  report["missing_image_count"] = missing_images;
  report["complete"] = pass_complete && missing_packets == 0 && missing_images == 0;
  if (last_stats) product.set_stats(*last_stats);
  product.flush();
  product.finish();
  {
    std::ofstream f(cfg.missing_report);
    f << report.dump(2) << "\n";
    if (!f) health.event("cannot write missing report " + cfg.missing_report);
  }
  const auto summary = products::read_summary(cfg.product);
  if (catalogue) {
    record.status = summary.complete && pass_complete ? "complete" : "incomplete";
    record.start_tai_ns = summary.start_tai_ns;
    record.stop_tai_ns = summary.stop_tai_ns;
    if (last_stats) {
      record.bytes = last_stats->bytes_in;
      record.frames = last_stats->frames_ok;
      record.packets = last_stats->packets_ok;
    }
    catalogue->record_pass(record, summary);
  }
  // The later stages work from the finished product: announce it, then store the final
  // anomalies of aosat-checkd when configured to wait for them (anomaly_store.hpp).
  anomaly_store.announce(dds_pass_id.value_or(0), cfg.pass_name, cfg.product, cfg.catalogue,
                         summary.complete && pass_complete);
  if (cfg.anomalies_wait.count() > 0) {
    const auto until = std::chrono::steady_clock::now() + cfg.anomalies_wait;
    bool have = false;
    while (!(have = anomaly_store.poll(cfg.pass_name)) &&
           std::chrono::steady_clock::now() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      health.tick();
    }
    if (have) {
      const std::size_t n = anomaly_store.store(cfg.pass_name, cfg.product,
                                                catalogue ? &*catalogue : nullptr, tai_minus_utc_s);
      health.set_counter("anomalies_stored", n);
      health.event("stored " + std::to_string(n) + " anomalies of aosat-checkd in " + cfg.product +
                   (catalogue ? " and " + cfg.catalogue : ""));
    } else {
      health.set_state(aosat_topics_DEGRADED);
      health.event(
          "no final anomalies from aosat-checkd within anomalies_wait_s: /anomalies "
          "not written");
    }
  }
  health.event("product " + cfg.product + " finished: " + std::to_string(archived) + " samples, " +
               std::to_string(images) + " images, " + std::to_string(duplicates) +
               " duplicates dropped, " + std::to_string(missing_packets) + " packets and " +
               std::to_string(missing_images) + " images missing (" + cfg.missing_report + ")");
  health.tick(true);
  return 0;
}

}  // namespace aosat::archiverd
