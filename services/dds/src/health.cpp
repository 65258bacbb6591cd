#include "aosat/dds/health.hpp"

#include <unistd.h>

#include <cstdio>
#include <ctime>

namespace aosat::dds {

std::int64_t utc_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

void log_line(const std::string& daemon, const std::string& text) {
  const std::int64_t ns = utc_now_ns();
  const std::time_t s = static_cast<std::time_t>(ns / 1000000000);
  std::tm tm{};
  gmtime_r(&s, &tm);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y-%m-%dT%H:%M:%S", &tm);
  // One fprintf per line so lines of concurrent daemons sharing a terminal do not interleave.
  std::fprintf(stderr, "%s.%03dZ %s: %s\n", stamp, static_cast<int>((ns / 1000000) % 1000),
               daemon.c_str(), text.c_str());
  std::fflush(stderr);
}

namespace {
std::string host_name() {
  char buf[256] = {};
  if (gethostname(buf, sizeof buf - 1) != 0) return "unknown";
  return buf;
}
}  // namespace

HealthPublisher::HealthPublisher(const Node& node, std::string daemon,
                                 std::chrono::milliseconds period)
    : daemon_(std::move(daemon)),
      host_(host_name()),
      period_(period),
      topic_(node.topic<aosat_topics_Health>(topic::kHealth)),
      writer_(node.writer(topic_)) {}

void HealthPublisher::set_counter(const std::string& name, std::uint64_t value) {
  for (auto& [n, v] : counters_) {
    if (n == name) {
      v = value;
      return;
    }
  }
  counters_.emplace_back(name, value);
}

void HealthPublisher::event(const std::string& text) {
  last_event_ = text;
  log_line(daemon_, text);
}

bool HealthPublisher::tick(bool force) {
  const auto now = std::chrono::steady_clock::now();
  if (!force && heartbeat_ > 0 && now - last_ < period_) return false;
  last_ = now;
  ++heartbeat_;
  aosat_topics_Health h{};
  copy_bounded(h.daemon, daemon_);
  copy_bounded(h.host, host_);
  h.pid = static_cast<std::uint32_t>(getpid());
  h.heartbeat = heartbeat_;
  h.t_utc_ns = utc_now_ns();
  h.state = state_;
  copy_bounded(h.last_event, last_event_);
  std::vector<aosat_topics_Counter> cs;
  // The IDL bounds the list at 32 counters; more would be a programming error in a daemon.
  for (std::size_t i = 0; i < counters_.size() && i < 32; ++i) {
    aosat_topics_Counter c{};
    copy_bounded(c.name, counters_[i].first);
    c.value = counters_[i].second;
    cs.push_back(c);
  }
  h.counters._length = static_cast<std::uint32_t>(cs.size());
  h.counters._maximum = static_cast<std::uint32_t>(cs.size());
  h.counters._buffer = cs.data();
  h.counters._release = false;  // our vector owns the buffer
  writer_.write(h);
  return true;
}

}  // namespace aosat::dds
