// aosat-consoled: the operator's web console (docs/console.md). DDS in (the topics aosat-ingestd
// and `aosat replay` publish: telemetry, images, decode statistics, time correlation,
// ReplayStatus; grain tracks and anomalies when a service publishes them) -> the bounded
// ConsoleModel -> HTTP on loopback (ConsoleServer). Writes: ReplayControl on DDS, anomaly
// acknowledgements through the products/ catalogue API. Config: configs/consoled.toml.
#pragma once

#include <atomic>
#include <chrono>
#include <filesystem>

#include "aosat/console/settings.hpp"
#include "aosat/dds/qos_config.hpp"

namespace aosat::consoled {

struct Config {
  console::Settings console;
  std::chrono::milliseconds health_period{1000};
  dds::NodeConfig dds;
  static Config load(const std::filesystem::path& file);
};

// Serves until stop is set (SIGTERM/SIGINT). Prints "aosat-consoled: listening on http://..."
// on stdout once it serves (a test or a script waits for that line).
int run(const Config& config, const std::atomic<bool>& stop);

}  // namespace aosat::consoled
