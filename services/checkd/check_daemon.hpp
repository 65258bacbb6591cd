// aosat-checkd: the automated anomaly checks (checks/, docs/checks.md) on a pass as it arrives
// over DDS. Wiring only:
// - every decoded sample goes through checks::LiveFieldChecks (the per-field rules: limits,
//   rate, stuck, cadence); each anomaly is published on the Anomaly topic as soon as it is over,
//   provisional (id "<pass_name>-live-<rule>-<n>", the n-th of its rule; TAI from the fit in
//   force when it was decoded);
// - at the pass end (the ingest daemon reports it complete and nothing new arrived for
//   finish_idle), once the archiver announces the finished product (ProductStatus), the whole
//   rule set runs on that product (checks::run_checks, the pass-level rules included) and its
//   anomalies are published final, with the ids `aosat check` gives, then one AnomalyRun. The
//   archiver stores the final ones (/anomalies, the catalogue's anomalies table).
// The pass-level rules need the finished product (the final time-correlation fit, the link
// counters, the whole PEN and IMU series): they run once, on what the archive holds.
// Config: configs/checkd.toml.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include "aosat/dds/qos_config.hpp"

namespace aosat::checkd {

struct Config {
  std::string pass_name = "AOSAT-PASS";  // names the provisional ids
  std::string dictionary;                // "" = embedded
  std::string checks;                    // "" = embedded configs/checks.toml
  std::optional<std::uint32_t> pass_id;  // only this DDS pass id (none: any)
  bool replay = false;                   // check a replay (aosat replay) instead of live data
  std::chrono::milliseconds finish_idle{2000};
  // How long to wait for the archiver's ProductStatus after the pass end; then give up (the
  // live anomalies stay the only ones, health DEGRADED).
  std::chrono::milliseconds product_wait{120000};
  bool exit_after_pass = true;
  std::chrono::milliseconds health_period{1000};
  dds::NodeConfig dds;
  static Config load(const std::filesystem::path& file);
};

int run(const Config& config, const std::atomic<bool>& stop);

}  // namespace aosat::checkd
