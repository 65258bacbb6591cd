// The console's HTTP side (aosat-consoled, docs/console.md): JSON views of the ConsoleModel,
// server-sent events for live updates, PNG frames, the static front end, and the two writes an
// operator makes (acknowledge an anomaly, command a playback), which it validates and hands to
// Actions (the daemon wires those to the catalogue and to DDS). cpp-httplib (Debian
// libcpp-httplib-dev) does the HTTP; this file knows nothing of DDS.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "aosat/console/model.hpp"

namespace aosat::console {

// An IPv4 network (a.b.c.d/len) or IPv6 loopback, for the peer check.
struct Network {
  bool v6_loopback = false;
  std::uint32_t address = 0, mask = 0;
  static Network parse(const std::string& cidr);  // throws std::invalid_argument naming it
};
// True when addr (as the socket reports it: "127.0.0.1", "::1", "::ffff:127.0.0.1") is in one of
// the networks.
bool address_allowed(const std::string& addr, const std::vector<Network>& allowed);
bool is_loopback_host(const std::string& bind);  // 127.0.0.0/8, ::1, localhost

struct ServerConfig {
  std::string bind = "127.0.0.1";
  int port = 8642;       // 0 = any free port (tests)
  std::string web_root;  // folder of the built front end ("" = none: a page says how to build)
  std::size_t max_body_bytes = 16 * 1024;  // larger request bodies: 413
  std::vector<Network> allowed_peers = {Network::parse("127.0.0.0/8"), Network::parse("::1")};
  // Loopback binding: refuse a Host header naming anything but the loopback (DNS rebinding).
  bool check_host = true;
  int push_period_ms = 100;
  std::size_t max_rows_per_push = 4000;
  std::size_t max_live_clients = 8;
};

struct ActionResult {
  int status = 200;  // HTTP status
  std::string message;
};

// A playback command as the page sends it (times on the Unix UTC scale of every view).
struct ReplayRequest {
  std::uint32_t pass_id = 0;
  std::string command;     // pause, resume, step, stop, seek, speed, range
  std::int64_t t_ns = 0;   // seek target / range start on the playback's clock (TAI or ERT ns)
  std::int64_t to_ns = 0;  // range end, inclusive, on the same clock
  double speed = 1.0;
};

class Actions {
 public:
  virtual ~Actions() = default;
  virtual ActionResult acknowledge(const std::string& anomaly_id, const std::string& by) = 0;
  // Returns the command id sent (ReplayStatus.last_command_id once the playback applied it).
  virtual ActionResult replay(const ReplayRequest& request, std::uint64_t& command_id) = 0;
};

class ConsoleServer {
 public:
  // Binds (throws std::runtime_error naming the address when it cannot); serves from start().
  ConsoleServer(const ServerConfig& config, ConsoleModel& model, Actions& actions,
                std::int64_t tai_minus_utc_ns);
  ~ConsoleServer();
  int port() const;
  void start();  // a thread of its own
  void stop();   // ends live streams, joins
  std::uint64_t requests() const;
  std::uint64_t refused() const;  // peer or Host refused

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace aosat::console
