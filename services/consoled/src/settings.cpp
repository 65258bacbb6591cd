#include "aosat/console/settings.hpp"

#include <sstream>
#include <stdexcept>

namespace aosat::console {

Settings Settings::from_table(const config::Table& t, const std::filesystem::path& base) {
  t.allow_only({"bind", "port", "web_root", "allow_remote", "allowed_peers", "max_body_bytes",
                "push_period_ms", "max_rows_per_push", "max_live_clients", "catalogue",
                "catalogue_pass", "catalogue_poll_s", "dictionary", "qos_class", "capacity",
                "check_host"});
  const auto resolve = [&](const std::string& s) -> std::string {
    if (s.empty() || std::filesystem::path(s).is_absolute()) return s;
    return (base / s).lexically_normal().string();
  };
  Settings c;
  auto& s = c.server;
  s.bind = t.string_or("bind", s.bind);
  s.port = static_cast<int>(t.number_in_or("port", 0, 65535, s.port));
  s.web_root = resolve(t.string_or("web_root", ""));
  const bool allow_remote = t.boolean_or("allow_remote", false);
  if (!is_loopback_host(s.bind) && !allow_remote)
    t.fail("bind", "'" + s.bind +
                       "' is not a loopback address; the console binds to loopback unless "
                       "allow_remote = true (then put it behind TLS and a login, docs/console.md)");
  if (t.has("allowed_peers")) {
    s.allowed_peers.clear();
    std::stringstream ss(t.string("allowed_peers"));
    std::string item;
    while (std::getline(ss, item, ',')) {
      item.erase(0, item.find_first_not_of(' '));
      item.erase(item.find_last_not_of(' ') + 1);
      if (item.empty()) continue;
      try {
        s.allowed_peers.push_back(Network::parse(item));
      } catch (const std::invalid_argument& e) {
        t.fail("allowed_peers", e.what());
      }
    }
    if (s.allowed_peers.empty()) t.fail("allowed_peers", "names no network");
  }
  s.check_host = t.boolean_or("check_host", true);
  s.max_body_bytes = static_cast<std::size_t>(
      t.number_in_or("max_body_bytes", 256, 1 << 20, static_cast<double>(s.max_body_bytes)));
  s.push_period_ms = static_cast<int>(t.number_in_or("push_period_ms", 10, 5000, s.push_period_ms));
  s.max_rows_per_push = static_cast<std::size_t>(
      t.number_in_or("max_rows_per_push", 10, 1e6, static_cast<double>(s.max_rows_per_push)));
  s.max_live_clients = static_cast<std::size_t>(
      t.number_in_or("max_live_clients", 1, 64, static_cast<double>(s.max_live_clients)));
  c.catalogue = resolve(t.string_or("catalogue", ""));
  c.catalogue_pass = t.string_or("catalogue_pass", "");
  c.catalogue_poll = std::chrono::milliseconds(
      static_cast<long>(t.number_in_or("catalogue_poll_s", 0.1, 3600, 2.0) * 1000));
  c.dictionary = resolve(t.string_or("dictionary", ""));
  c.qos_class = t.string_or("qos_class", c.qos_class);
  if (auto k = t.sub_if("capacity")) {
    k->allow_only({"values_per_stream", "min_samples_per_stream", "images_per_camera", "events",
                   "anomalies", "tracks_per_camera", "points_per_track", "stats_history",
                   "coverage_bins", "twin_series", "points_per_twin_series", "twin_runs",
                   "bed_profiles"});
    auto& cap = c.capacity;
    const auto n = [&](const char* key, std::size_t& v, double lo, double hi) {
      v = static_cast<std::size_t>(k->number_in_or(key, lo, hi, static_cast<double>(v)));
    };
    n("values_per_stream", cap.values_per_stream, 1000, 1e8);
    n("min_samples_per_stream", cap.min_samples_per_stream, 1, 1e6);
    n("images_per_camera", cap.images_per_camera, 1, 1000);
    n("events", cap.events, 10, 1e6);
    n("anomalies", cap.anomalies, 10, 1e6);
    n("tracks_per_camera", cap.tracks_per_camera, 1, 1e5);
    n("points_per_track", cap.points_per_track, 2, 1e5);
    n("stats_history", cap.stats_history, 10, 1e6);
    n("coverage_bins", cap.coverage_bins, 10, 1e6);
    n("twin_series", cap.twin_series, 1, 1e5);
    n("points_per_twin_series", cap.points_per_twin_series, 2, 1e6);
    n("twin_runs", cap.twin_runs, 1, 1e4);
    n("bed_profiles", cap.bed_profiles, 1, 1e5);
  }
  return c;
}

}  // namespace aosat::console
