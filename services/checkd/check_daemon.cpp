#include "check_daemon.hpp"

#include <cmath>
#include <map>
#include <thread>

#include "aosat/checks/checks.hpp"
#include "aosat/checks/field_monitor.hpp"
#include "aosat/common/toml_config.hpp"
#include "aosat/dds/anomaly_bridge.hpp"
#include "aosat/dds/health.hpp"
#include "aosat/dds/pass_names.hpp"
#include "aosat/dds/telemetry_bridge.hpp"
#include "aosat/products/pass_product.hpp"

namespace aosat::checkd {

namespace {
const char* kName = "checkd";

std::int64_t utc_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// A live anomaly and the final one it is (same rule, kind, stream, field and samples; TAI
// within the difference between the fit in force when decoded and the product's final fit).
bool same_anomaly(const products::Anomaly& live, const products::Anomaly& fin) {
  constexpr std::int64_t kTaiToleranceNs = 1'000'000;
  return live.rule == fin.rule && live.kind == fin.kind && live.stream == fin.stream &&
         live.field == fin.field && live.samples == fin.samples &&
         std::llabs(live.start_tai_ns - fin.start_tai_ns) <= kTaiToleranceNs &&
         std::llabs(live.stop_tai_ns - fin.stop_tai_ns) <= kTaiToleranceNs;
}
}  // namespace

Config Config::load(const std::filesystem::path& file) {
  const toml::table root = config::parse_file(file.string());
  const config::Table t(root, file.string());
  t.allow_only({"checkd", "health", "dds"});
  const auto base = std::filesystem::absolute(file).parent_path();
  const auto resolve = [&](const std::string& s) -> std::string {
    if (s.empty() || std::filesystem::path(s).is_absolute()) return s;
    return (base / s).lexically_normal().string();
  };
  Config c;
  const config::Table a = t.sub("checkd");
  a.allow_only({"pass_name", "dictionary", "checks", "pass_id", "replay", "finish_idle_s",
                "product_wait_s", "exit_after_pass"});
  c.pass_name = a.string_or("pass_name", c.pass_name);
  c.dictionary = resolve(a.string_or("dictionary", ""));
  c.checks = resolve(a.string_or("checks", ""));
  if (a.has("pass_id")) {
    const std::int64_t pid = a.integer_or("pass_id", 0);
    if (pid < 0 || pid > 0xFFFFFFFFll) a.fail("pass_id", "must be 0..4294967295");
    c.pass_id = static_cast<std::uint32_t>(pid);
  }
  c.replay = a.boolean_or("replay", false);
  c.finish_idle = std::chrono::milliseconds(
      static_cast<long>(a.number_in_or("finish_idle_s", 0.1, 3600.0, 2.0) * 1000.0));
  c.product_wait = std::chrono::milliseconds(
      static_cast<long>(a.number_in_or("product_wait_s", 0.0, 86400.0, 120.0) * 1000.0));
  c.exit_after_pass = a.boolean_or("exit_after_pass", true);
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
  const checks::CheckConfig rules =
      cfg.checks.empty() ? checks::default_check_config() : checks::load_check_config(cfg.checks);
  checks::LiveFieldChecks live(rules, dictionary.streams());  // rule errors: before joining DDS
  const std::int64_t started_utc_ns = utc_now_ns();

  dds::Node node(cfg.dds);
  dds::HealthPublisher health(node, kName, cfg.health_period);
  dds::TelemetrySubscriber sub(node, dictionary);
  auto anomaly_topic = node.topic<aosat_topics_Anomaly>(dds::topic::kAnomaly);
  auto anomaly_writer = node.writer(anomaly_topic);
  auto run_topic = node.topic<aosat_topics_AnomalyRun>(dds::topic::kAnomalyRun);
  auto run_writer = node.writer(run_topic);
  auto product_topic = node.topic<aosat_topics_ProductStatus>(dds::topic::kProductStatus);
  auto product_reader = node.reader(product_topic);
  health.event("up: " + std::to_string(rules.fields.size()) + " field rules (" + rules.source +
               ")");

  std::optional<std::uint32_t> pass_id = cfg.pass_id;
  // "{pass_id}" in pass_name: this pass's (known from the config, else from the first data).
  std::string pass_name = pass_id ? dds::for_pass(cfg.pass_name, *pass_id) : cfg.pass_name;
  std::vector<products::Anomaly> live_raised;
  // Live ids number each rule's anomalies apart: a rule watches one stream, whose samples come
  // in order, so a restarted daemon (fed the pass again from the writers' history) gives each
  // anomaly the id it had. A count over all rules would not: topics are not ordered with one
  // another, and the same id could name another anomaly after a restart.
  std::map<std::string, std::size_t> live_per_rule;
  std::uint64_t write_timeouts = 0;
  const auto publish = [&](const products::Anomaly& a, bool provisional) {
    aosat_topics_Anomaly msg;
    dds::to_dds(a, pass_id.value_or(0), pass_name, kName, provisional, msg);
    if (anomaly_writer.write(msg) == dds::WriteResult::kTimeout) ++write_timeouts;
  };
  const auto publish_live = [&]() {
    for (auto& a : live.take()) {
      a.id = pass_name + "-live-" + a.rule + "-" + std::to_string(++live_per_rule[a.rule]);
      publish(a, true);
      live_raised.push_back(std::move(a));
    }
  };

  bool pass_complete = false;
  auto last_data = std::chrono::steady_clock::now();
  dds::TelemetrySubscriber::Handlers h;
  std::uint64_t foreign = 0;
  h.accept = [&](std::uint32_t pid, bool replay) {
    // One pass per run: the configured one, else the first seen (no other pass mixes in).
    const bool ours = replay == cfg.replay && (!pass_id || pid == *pass_id);
    if (!ours) ++foreign;
    if (ours && !pass_id) {
      pass_id = pid;
      pass_name = dds::for_pass(cfg.pass_name, pid);
    }
    return ours;
  };
  h.sample = [&](const ingest::StreamDef& def, const ingest::Sample& s, std::uint32_t) {
    last_data = std::chrono::steady_clock::now();
    live.add(def, s);
  };
  h.image = [&](const ingest::DecodedImage&, std::uint32_t) {
    last_data = std::chrono::steady_clock::now();
  };
  h.stats = [&](const ingest::DecodeStats&, const aosat_topics_DecodeStats& raw) {
    if (raw.pass_complete && !pass_complete) {
      pass_complete = true;
      health.event("ingestd reports pass complete");
    }
  };
  std::optional<aosat_topics_ProductStatus> product;
  const auto poll_product = [&]() {
    product_reader.take_each([&](const aosat_topics_ProductStatus& st, const dds_sample_info_t&) {
      // Of our pass: finished after this daemon started, or announced for our pass name (a
      // restart after the announcement: the archiver's history repeats it, and waits for us).
      if (st.t_utc_ns < started_utc_ns && std::string(st.pass_name) != pass_name) return;
      if (pass_id && st.pass_id != *pass_id) return;
      product = st;
    });
  };
  const auto counters = [&]() {
    health.set_counter("samples_checked", live.samples_checked());
    health.set_counter("samples_out_of_order", live.samples_out_of_order());
    health.set_counter("samples_untimed", live.samples_untimed());
    health.set_counter("live_anomalies", live_raised.size());
    health.set_counter("foreign_dropped", foreign);
    health.set_counter("write_timeouts", write_timeouts);
    health.set_counter("dds_samples_lost", sub.samples_lost());
  };

  health.set_state(aosat_topics_RUNNING);
  health.tick(true);
  // 1. The pass as it arrives: per-field rules live.
  while (!stop.load()) {
    sub.poll(h, std::chrono::milliseconds(100));
    publish_live();
    poll_product();
    counters();
    health.tick();
    if (pass_complete && std::chrono::steady_clock::now() - last_data >= cfg.finish_idle) break;
  }
  live.finish();
  publish_live();
  if (stop.load()) {
    health.event("SIGTERM before the pass end: " + std::to_string(live_raised.size()) +
                 " live anomalies published, no final check");
    health.set_state(aosat_topics_STOPPING);
    counters();
    health.tick(true);
    anomaly_writer.wait_for_acks(std::chrono::seconds(2));
    return 0;
  }
  health.event("pass over: " + std::to_string(live_raised.size()) +
               " live anomalies; waiting for the archiver's product");
  // 2. The finished product: every rule, final ids.
  const auto wait_until = std::chrono::steady_clock::now() + cfg.product_wait;
  while (!product && !stop.load() && std::chrono::steady_clock::now() < wait_until) {
    poll_product();
    if (!product) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    counters();
    health.tick();
  }
  if (!product) {
    health.set_state(aosat_topics_DEGRADED);
    health.event(stop.load() ? "SIGTERM while waiting for the product: no final check"
                             : "no ProductStatus from the archiver within product_wait_s: no "
                               "final check");
    counters();
    health.tick(true);
    anomaly_writer.wait_for_acks(std::chrono::seconds(2));
    return stop.load() ? 0 : 1;
  }
  const std::string product_path = product->product_path;
  checks::CheckReport report;
  try {
    report = checks::run_checks(product_path, rules);
  } catch (const std::exception& e) {
    health.set_state(aosat_topics_DEGRADED);
    health.event(std::string("final check of ") + product_path + " failed: " + e.what());
    health.tick(true);
    return 1;
  }
  for (const auto& a : report.anomalies) publish(a, false);
  // How many live anomalies the final check raised again (the per-field rules on the same
  // samples; a difference means samples that reached the archive but not this daemon, or the
  // reverse).
  std::uint64_t matched = 0;
  for (const auto& l : live_raised)
    for (const auto& f : report.anomalies)
      if (same_anomaly(l, f)) {
        ++matched;
        break;
      }
  aosat_topics_AnomalyRun r{};
  r.pass_id = product->pass_id;
  dds::copy_bounded(r.pass_name, std::string(product->pass_name));
  dds::copy_bounded(r.product_path, product_path);
  r.anomalies = static_cast<std::uint32_t>(report.anomalies.size());
  r.live_anomalies = static_cast<std::uint32_t>(live_raised.size());
  dds::copy_bounded(r.config, rules.source);
  dds::copy_bounded(r.software_version, std::string("aosat-checkd ") + AOSAT_VERSION);
  std::string skipped;
  for (const auto& s : report.skipped) skipped += (skipped.empty() ? "" : "\n") + s;
  dds::copy_bounded(r.skipped, skipped);
  anomaly_writer.wait_for_acks(std::chrono::seconds(5));
  run_writer.write(r);
  run_writer.wait_for_acks(std::chrono::seconds(5));
  health.set_counter("final_anomalies", report.anomalies.size());
  health.set_counter("live_matched_final", matched);
  counters();
  health.event("final check of " + product_path + ": " + std::to_string(report.anomalies.size()) +
               " anomalies (" + std::to_string(report.evaluated.size()) + " rules evaluated, " +
               std::to_string(report.skipped.size()) + " skipped); " + std::to_string(matched) +
               " of " + std::to_string(live_raised.size()) + " live anomalies confirmed");
  health.set_state(aosat_topics_STOPPING);
  health.tick(true);
  // Stay while the archiver may still be reading (transient-local history dies with us).
  if (!cfg.exit_after_pass)
    while (!stop.load()) std::this_thread::sleep_for(std::chrono::milliseconds(200));
  return 0;
}

}  // namespace aosat::checkd
