// The [console] table of configs/consoled.toml (docs/console.md): HTTP binding and limits, the
// model's capacities, the catalogue the anomalies come from. A non-loopback bind is refused
// unless allow_remote says so, and then only the allowed_peers networks are answered.
#pragma once

#include <chrono>
#include <filesystem>
#include <string>

#include "aosat/common/toml_config.hpp"
#include "aosat/console/model.hpp"
#include "aosat/console/server.hpp"

namespace aosat::console {

struct Settings {
  ServerConfig server;
  Capacities capacity;
  std::string catalogue;       // SQLite catalogue (anomalies, acknowledgements); "" = none
  std::string catalogue_pass;  // pass whose anomalies are listed; "" = the playback's source
  std::chrono::milliseconds catalogue_poll{2000};
  std::string dictionary;          // "" = embedded
  std::string qos_class = "display";  // reader QoS for telemetry ("" = each topic's own class)
  // Reads [console] (and [console.capacity]); relative paths against base_dir. Throws
  // config::ConfigError naming file, table and key.
  static Settings from_table(const config::Table& console, const std::filesystem::path& base_dir);
};

}  // namespace aosat::console
