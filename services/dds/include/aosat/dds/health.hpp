// Daemon health on aosat_gs_HEALTH: a heartbeat with named counters, one instance per
// (daemon, host), published from the daemon's main loop (no thread: a daemon whose loop is stuck
// stops beating, which is what a heartbeat must show). Also the one-line-per-event stderr log
// every daemon uses.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "aosat/dds/qos_config.hpp"
#include "aosat/dds/topics.hpp"

namespace aosat::dds {

// "2026-12-13T13:40:37.123Z ingestd: <text>" on stderr, one line, flushed.
void log_line(const std::string& daemon, const std::string& text);

// Wall clock, UTC ns since 1970.
std::int64_t utc_now_ns();

class HealthPublisher {
 public:
  HealthPublisher(const Node& node, std::string daemon, std::chrono::milliseconds period);

  void set_counter(const std::string& name, std::uint64_t value);
  void set_state(aosat_topics_DaemonState state) { state_ = state; }
  // Records the event as last_event and logs it (log_line).
  void event(const std::string& text);
  // Publishes when a period has passed since the last beat (or force). Returns true if it did.
  bool tick(bool force = false);
  std::uint64_t beats() const { return heartbeat_; }

 private:
  std::string daemon_;
  std::string host_;
  std::chrono::milliseconds period_;
  std::chrono::steady_clock::time_point last_{};
  std::uint64_t heartbeat_ = 0;
  aosat_topics_DaemonState state_ = aosat_topics_STARTING;
  std::string last_event_;
  std::vector<std::pair<std::string, std::uint64_t>> counters_;
  Topic<aosat_topics_Health> topic_;
  Writer<aosat_topics_Health> writer_;
};

// Copies s into a bounded IDL string (char[N]), truncating; always terminated.
template <std::size_t N>
void copy_bounded(char (&dst)[N], const std::string& s) {
  const std::size_t n = std::min(s.size(), N - 1);
  s.copy(dst, n);
  dst[n] = '\0';
}

}  // namespace aosat::dds
