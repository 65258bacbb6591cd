#include "archive_daemon.hpp"

#include <thread>

#include "anomaly_store.hpp"

#include <optional>
#include <set>

#include "aosat/dds/health.hpp"
#include "aosat/dds/pass_names.hpp"
#include "aosat/dds/telemetry_bridge.hpp"
#include "aosat/products/pass_archiver.hpp"
#include "aosat/products/pass_product.hpp"
#include "reconstruct_results.hpp"

namespace aosat::archiverd {

namespace {
const char* kName = "archiverd";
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
                "reconstruct_wait_s", "anomalies_wait_s"});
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
  c.reconstruct_wait = std::chrono::milliseconds(
      static_cast<long>(a.number_in_or("reconstruct_wait_s", 0.0, 36000.0, 0.0) * 1000.0));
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
  // One pass, one product. With "{pass_id}" in the names (docs/deploy.md) the product is made
  // once the pass is known: from the configured pass_id at once, else from the first pass whose
  // data arrive that is not archived yet (a finished product of it exists: a run restarted after
  // its pass sees that pass again in ingestd's history, and leaves it alone).
  const bool per_pass = dds::names_pass(cfg.product) || dds::names_pass(cfg.pass_name) ||
                        dds::names_pass(cfg.missing_report);
  std::string product = cfg.product, pass_name = cfg.pass_name, missing_report = cfg.missing_report;
  products::ArchiveTarget target;
  target.catalogue = cfg.catalogue;
  target.create_parent_dirs = true;
  if (const auto* header = dictionary.image_header()) target.image_header_fields = header->fields;
  std::optional<products::PassArchiver> archive;
  // Later stages' results written into the finished product, each in its own file.
  std::optional<ReconstructResults> reconstruct;
  const auto open_pass = [&](std::optional<std::uint32_t> pass_id) {
    if (pass_id) {
      product = dds::for_pass(cfg.product, *pass_id);
      pass_name = dds::for_pass(cfg.pass_name, *pass_id);
      missing_report = dds::for_pass(cfg.missing_report, *pass_id);
    }
    target.product = product;
    target.info = {pass_name, cfg.station, "aosat-archiverd " AOSAT_VERSION,
                   products::dictionary_label(cfg.dictionary), tai_minus_utc_s};
    archive.emplace(target, dictionary.streams());
    if (cfg.reconstruct_wait.count() > 0) reconstruct.emplace(node, pass_name, cfg.replay);
  };
  if (!per_pass || cfg.pass_id) open_pass(cfg.pass_id);
  health.event("up: product " + (archive ? product : cfg.product + " (per pass)") +
               (cfg.catalogue.empty() ? "" : ", catalogue " + cfg.catalogue));

  // The rejection log by the ingest run's numbering: a restarted ingest daemon republishes the
  // log of its raw archive from index 0 again.
  std::set<std::uint64_t> rejections_seen;
  bool pass_complete = false;
  std::uint32_t restarts = 0;
  auto last_data = std::chrono::steady_clock::now();
  auto last_flush = last_data;

  dds::TelemetrySubscriber::Handlers h;
  std::uint64_t foreign = 0;  // data of another pass, or live/replayed when the other is wanted
  std::optional<std::uint32_t> dds_pass_id = cfg.pass_id;
  std::set<std::uint32_t> passes_refused;  // logged once each
  const auto finished_product_of = [&](std::uint32_t pass_id) {
    try {
      return products::read_summary(dds::for_pass(cfg.product, pass_id)).complete;
    } catch (const products::ProductError&) {
      return false;  // none, or one a crashed run left incomplete: archived again afresh
    }
  };
  h.accept = [&](std::uint32_t pass_id, bool replay) {
    if (replay != cfg.replay) {
      ++foreign;
      return false;
    }
    if (dds_pass_id && pass_id == *dds_pass_id) return true;
    if (dds_pass_id) {
      // Another pass while this one is archived: refused, never mixed into this product.
      ++foreign;
      if (passes_refused.insert(pass_id).second)
        health.event("refusing the data of DDS pass " + std::to_string(pass_id) +
                     ": this run archives pass " + std::to_string(*dds_pass_id) + " into " +
                     product + " (one product per pass" +
                     (per_pass ? "; the next run archives pass " + std::to_string(pass_id)
                               : "; set a pass_id, or {pass_id} in product") +
                     ")");
      return false;
    }
    if (passes_refused.count(pass_id) != 0) {  // archived already (below)
      ++foreign;
      return false;
    }
    if (per_pass && finished_product_of(pass_id)) {
      ++foreign;
      passes_refused.insert(pass_id);
      health.event("DDS pass " + std::to_string(pass_id) + " is archived already (" +
                   dds::for_pass(cfg.product, pass_id) + " is finished): left alone");
      return false;
    }
    dds_pass_id = pass_id;
    if (!archive) open_pass(pass_id);
    health.event("archiving DDS pass " + std::to_string(pass_id) + " (" + pass_name + ") into " +
                 product);
    return true;
  };
  h.sample = [&](const ingest::StreamDef& def, const ingest::Sample& s, std::uint32_t) {
    last_data = std::chrono::steady_clock::now();
    archive->add_sample(def, s);
  };
  h.image = [&](const ingest::DecodedImage& img, std::uint32_t) {
    last_data = std::chrono::steady_clock::now();
    archive->add_image(img);
  };
  h.time_correlation = [&](const ingest::TimeCorrelation& fit, std::uint32_t) {
    archive->set_time_correlation(fit);
  };
  h.rejection = [&](ingest::RejectCause cause, const std::string& context, std::int64_t t_ert_ns,
                    std::uint64_t index, std::uint32_t) {
    last_data = std::chrono::steady_clock::now();
    if (rejections_seen.insert(index).second) archive->add_rejection(cause, context, t_ert_ns);
  };
  h.stats = [&](const ingest::DecodeStats& s, const aosat_topics_DecodeStats& raw) {
    archive->set_stats(s);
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
    if (reconstruct) reconstruct->poll();
    const auto now = std::chrono::steady_clock::now();
    if (archive && now - last_flush >= cfg.flush_interval) {
      const auto w = archive->flush();
      health.set_counter("samples_archived", w.samples);
      health.set_counter("images_archived", w.images);
      health.set_counter("rejections_logged", w.rejections_logged);
      health.set_counter("duplicates_dropped", archive->duplicates());
      health.set_counter("foreign_dropped", foreign);
      health.set_counter("dds_samples_lost", sub.samples_lost());
      last_flush = now;
    }
    health.tick();
    if (pass_complete && cfg.exit_after_pass && now - last_data >= cfg.finish_idle) break;
  }
  if (stop.load()) health.event("SIGTERM: finishing the product");
  health.set_state(aosat_topics_STOPPING);
  if (!archive) {
    health.event("stopped before any pass arrived: no product written");
    health.tick(true);
    return 0;
  }

  const products::ArchiveResult result = archive->finish(pass_complete);
  try {
    products::write_missing_report(missing_report, pass_name, result, restarts);
  } catch (const products::ProductError& e) {
    health.event(e.what());
  }
  health.event(
      "product " + product + " finished: " + std::to_string(result.samples) + " samples, " +
      std::to_string(result.images) + " images, " + std::to_string(result.duplicates) +
      " duplicates dropped, " + std::to_string(result.missing_packet_count) + " packets and " +
      std::to_string(result.missing_image_count) + " images missing (" + missing_report + ")");
  health.tick(true);
  if (reconstruct) {
    try {
      health.event(reconstruct->write_into(product, cfg.reconstruct_wait, stop));
    } catch (const std::exception& e) {
      health.set_state(aosat_topics_DEGRADED);
      health.event(std::string("cannot write /reconstruct: ") + e.what());
      health.tick(true);
      return 1;
    }
    health.tick(true);
  }
  // The later stages work from the finished (and, when configured, reconstructed) product:
  // announce it, then store the final anomalies of aosat-checkd when configured to wait for them
  // (anomaly_store.hpp). /reconstruct is written first so that aosat-twind, which replays from
  // the announced product, finds the spin state it needs.
  const bool store_anomalies = cfg.anomalies_wait.count() > 0;
  anomaly_store.announce(dds_pass_id.value_or(0), pass_name, product, cfg.catalogue,
                         result.complete(), store_anomalies);
  if (store_anomalies) {
    const auto until = std::chrono::steady_clock::now() + cfg.anomalies_wait;
    bool have = false;
    while (!(have = anomaly_store.poll(pass_name)) && std::chrono::steady_clock::now() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      health.tick();
    }
    if (have) {
      std::optional<products::Catalogue> catalogue;
      if (!cfg.catalogue.empty()) catalogue.emplace(cfg.catalogue);
      const std::size_t n = anomaly_store.store(pass_name, product,
                                                catalogue ? &*catalogue : nullptr, tai_minus_utc_s);
      health.set_counter("anomalies_stored", n);
      health.event("stored " + std::to_string(n) + " anomalies of aosat-checkd in " + product +
                   (catalogue ? " and " + cfg.catalogue : ""));
    } else {
      health.set_state(aosat_topics_DEGRADED);
      health.event(
          "no final anomalies from aosat-checkd within anomalies_wait_s: /anomalies not written");
    }
    // Done with the product: the stages that write into it (aosat-twind) may open it now.
    anomaly_store.announce(dds_pass_id.value_or(0), pass_name, product, cfg.catalogue,
                           result.complete(), false);
    health.event("product " + product + " announced final (no more writes by the archiver)");
    health.tick(true);
  }
  anomaly_store.wait_for_acks(std::chrono::seconds(2));
  return 0;
}

}  // namespace aosat::archiverd
