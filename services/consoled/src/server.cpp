#include "aosat/console/server.hpp"

#include <arpa/inet.h>
#include <httplib.h>

#include <cmath>
#include <condition_variable>
#include <filesystem>
#include <regex>
#include <sstream>
#include <stdexcept>
#include <thread>

namespace aosat::console {

namespace {

using nlohmann::json;
constexpr double kJ2000UnixS = 946728000.0;

void send_json(httplib::Response& res, const json& body, int status = 200) {
  res.status = status;
  res.set_header("Cache-Control", "no-store");
  res.set_content(body.dump(), "application/json");
}
void send_error(httplib::Response& res, int status, const std::string& message) {
  send_json(res, {{"error", message}, {"status", status}}, status);
}

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

// A query number, or ViewError 400 naming the parameter.
double query_number(const httplib::Request& req, const std::string& name) {
  const std::string v = req.get_param_value(name);
  std::size_t used = 0;
  double x = 0;
  try {
    x = std::stod(v, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != v.size() || !std::isfinite(x))
    throw ViewError{400, "parameter '" + name + "' is not a number: '" + v + "'"};
  return x;
}

bool printable(const std::string& s) {
  for (unsigned char c : s)
    if (c < 0x20 || c == 0x7F) return false;
  return true;
}

}  // namespace

Network Network::parse(const std::string& cidr) {
  Network n;
  if (cidr == "::1" || cidr == "::1/128") {
    n.v6_loopback = true;
    return n;
  }
  const auto slash = cidr.find('/');
  const std::string addr = cidr.substr(0, slash);
  int len = 32;
  if (slash != std::string::npos) {
    try {
      std::size_t used = 0;
      len = std::stoi(cidr.substr(slash + 1), &used);
      if (used != cidr.size() - slash - 1) len = -1;
    } catch (const std::exception&) {
      len = -1;
    }
  }
  in_addr a{};
  if (len < 0 || len > 32 || inet_pton(AF_INET, addr.c_str(), &a) != 1)
    throw std::invalid_argument("'" + cidr + "' is not an IPv4 network a.b.c.d/len or ::1");
  n.mask = len == 0 ? 0u : 0xFFFFFFFFu << (32 - len);
  n.address = ntohl(a.s_addr) & n.mask;
  return n;
}

bool address_allowed(const std::string& addr_in, const std::vector<Network>& allowed) {
  std::string addr = addr_in;
  if (addr.rfind("::ffff:", 0) == 0) addr = addr.substr(7);  // IPv4-mapped IPv6
  in_addr a{};
  const bool v4 = inet_pton(AF_INET, addr.c_str(), &a) == 1;
  in6_addr a6{};
  const bool v6_lo =
      !v4 && inet_pton(AF_INET6, addr.c_str(), &a6) == 1 && IN6_IS_ADDR_LOOPBACK(&a6);
  for (const auto& n : allowed) {
    if (n.v6_loopback && v6_lo) return true;
    if (!n.v6_loopback && v4 && (ntohl(a.s_addr) & n.mask) == n.address) return true;
  }
  return false;
}

bool is_loopback_host(const std::string& bind) {
  if (bind == "localhost" || bind == "::1") return true;
  in_addr a{};
  return inet_pton(AF_INET, bind.c_str(), &a) == 1 && (ntohl(a.s_addr) >> 24) == 127;
}

struct ConsoleServer::Impl {
  ServerConfig cfg;
  ConsoleModel& model;
  Actions& actions;
  std::int64_t tai_minus_utc_ns;
  httplib::Server svr;
  int port = 0;
  std::thread thread;
  std::atomic<bool> stopping{false};
  std::atomic<std::size_t> live_clients{0};
  std::atomic<std::uint64_t> requests{0}, refused{0};
  std::mutex wake_mutex;
  std::condition_variable wake;
  bool loopback_bind = true;

  std::int64_t to_clock_ns(double unix_s) const {
    return static_cast<std::int64_t>(std::llround((unix_s - kJ2000UnixS) * 1e9)) + tai_minus_utc_ns;
  }

  // Host header of a loopback-bound console: only loopback names (a page from elsewhere that
  // resolves its own name to 127.0.0.1 must not reach the console: DNS rebinding).
  bool host_ok(const httplib::Request& req) const {
    if (!cfg.check_host || !loopback_bind) return true;
    std::string host = req.get_header_value("Host");
    if (host.empty()) return true;  // HTTP/1.0 client: the peer check already passed
    if (host.front() == '[') {
      const auto close = host.find(']');
      host = host.substr(1, close == std::string::npos ? std::string::npos : close - 1);
    } else if (const auto colon = host.rfind(':'); colon != std::string::npos) {
      host = host.substr(0, colon);
    }
    return is_loopback_host(host);
  }

  json body_json(const httplib::Request& req) const {
    const std::string type = req.get_header_value("Content-Type");
    if (type.rfind("application/json", 0) != 0)
      throw ViewError{415, "request body must be application/json (got '" + type + "')"};
    try {
      json j = json::parse(req.body);
      if (!j.is_object()) throw ViewError{400, "request body must be a JSON object"};
      return j;
    } catch (const json::parse_error& e) {
      throw ViewError{400, std::string("malformed JSON: ") + e.what()};
    }
  }

  template <class F>
  httplib::Server::Handler guarded(F f) {
    return [f](const httplib::Request& req, httplib::Response& res) {
      try {
        f(req, res);
      } catch (const ViewError& e) {
        send_error(res, e.status, e.message);
      } catch (const json::exception& e) {
        send_error(res, 400, std::string("bad request: ") + e.what());
      } catch (const std::exception& e) {
        send_error(res, 500, std::string("internal error: ") + e.what());
      }
    };
  }

  void routes();
  void live(const httplib::Request& req, httplib::Response& res);
};

void ConsoleServer::Impl::routes() {
  svr.set_payload_max_length(cfg.max_body_bytes);
  svr.new_task_queue = [n = cfg.max_live_clients + 8] { return new httplib::ThreadPool(n); };
  svr.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
    ++requests;
    if (!address_allowed(req.remote_addr, cfg.allowed_peers)) {
      ++refused;
      send_error(res, 403,
                 "requests from " + req.remote_addr +
                     " are refused: this console accepts only its allowed peers "
                     "(config [console] allowed_peers)");
      return httplib::Server::HandlerResponse::Handled;
    }
    if (!host_ok(req)) {
      ++refused;
      send_error(res, 403,
                 "Host '" + req.get_header_value("Host") +
                     "' refused: a console bound to loopback answers only to a "
                     "loopback name");
      return httplib::Server::HandlerResponse::Handled;
    }
    return httplib::Server::HandlerResponse::Unhandled;
  });
  svr.set_error_handler([](const httplib::Request& req, httplib::Response& res) {
    if (!res.body.empty()) return;  // a handler's own error
    if (res.status == 413)
      send_error(res, 413, "request body too large");
    else if (res.status == 404)
      send_error(res, 404, "no such resource: " + req.path);
    else
      send_error(res, res.status, "HTTP error " + std::to_string(res.status));
  });
  svr.set_exception_handler(
      [](const httplib::Request&, httplib::Response& res, std::exception_ptr ep) {
        try {
          std::rethrow_exception(ep);
        } catch (const std::exception& e) {
          send_error(res, 500, std::string("internal error: ") + e.what());
        } catch (...) {
          send_error(res, 500, "internal error");
        }
      });

  svr.Get("/api/summary",
          guarded([this](const auto&, auto& res) { send_json(res, model.summary()); }));
  svr.Get("/api/streams",
          guarded([this](const auto&, auto& res) { send_json(res, model.streams()); }));
  svr.Get(R"(/api/streams/([^/]+))", guarded([this](const httplib::Request& req, auto& res) {
            const std::string stream = req.matches[1];
            std::optional<std::int64_t> from, to;
            if (req.has_param("from")) from = to_clock_ns(query_number(req, "from"));
            if (req.has_param("to")) to = to_clock_ns(query_number(req, "to"));
            std::size_t max_points = 5000;
            if (req.has_param("max_points")) {
              const double m = query_number(req, "max_points");
              if (m < 1 || m > 100000) throw ViewError{400, "max_points must be 1..100000"};
              max_points = static_cast<std::size_t>(m);
            }
            send_json(res, model.samples(stream, split_list(req.get_param_value("fields")), from,
                                         to, max_points));
          }));
  svr.Get("/api/timeline",
          guarded([this](const auto&, auto& res) { send_json(res, model.timeline()); }));
  svr.Get("/api/images",
          guarded([this](const auto&, auto& res) { send_json(res, model.images()); }));
  svr.Get(R"(/api/images/(\d{1,3})/(latest|\d{1,10})\.png)",
          guarded([this](const httplib::Request& req, auto& res) {
            const int camera = std::stoi(req.matches[1]);
            const std::string no = req.matches[2];
            const auto png = model.image_png(camera, no == "latest" ? -1 : std::stoll(no));
            res.set_header("Cache-Control", no == "latest" ? "no-store" : "max-age=3600");
            res.set_content(reinterpret_cast<const char*>(png.data()), png.size(), "image/png");
          }));
  svr.Get("/api/tracks", guarded([this](const httplib::Request& req, auto& res) {
            std::optional<int> cam;
            if (req.has_param("camera")) cam = static_cast<int>(query_number(req, "camera"));
            send_json(res, model.tracks(cam));
          }));
  svr.Get("/api/twin", guarded([this](const httplib::Request& req, auto& res) {
            std::optional<std::uint32_t> experiment;
            if (req.has_param("experiment")) {
              const double e = query_number(req, "experiment");
              if (e < 0 || e > 65535 || e != std::floor(e))
                throw ViewError{400, "experiment must be an id 0..65535"};
              experiment = static_cast<std::uint32_t>(e);
            }
            send_json(res, model.twin(experiment));
          }));
  svr.Get("/api/taxels", guarded([this](const httplib::Request& req, auto& res) {
            std::optional<std::int64_t> at;
            if (req.has_param("t")) at = to_clock_ns(query_number(req, "t"));
            send_json(res, model.taxels(at));
          }));
  svr.Get("/api/bed_profiles", guarded([this](const httplib::Request& req, auto& res) {
            std::optional<int> laser;
            if (req.has_param("laser")) {
              const double l = query_number(req, "laser");
              if (l != 1 && l != 2) throw ViewError{400, "laser must be 1 or 2"};
              laser = static_cast<int>(l);
            }
            send_json(res, model.bed_profiles(laser));
          }));
  svr.Get("/api/anomalies",
          guarded([this](const auto&, auto& res) { send_json(res, model.anomalies()); }));
  svr.Post(
      "/api/anomalies/ack", guarded([this](const httplib::Request& req, auto& res) {
        const json j = body_json(req);
        if (!j.contains("id") || !j["id"].is_string() || !j.contains("by") || !j["by"].is_string())
          throw ViewError{400, "an acknowledgement needs {\"id\": string, \"by\": string}"};
        const std::string id = j["id"], by = j["by"];
        if (by.empty() || by.size() > 64 || !printable(by))
          throw ViewError{400, "'by' must be 1..64 printable characters"};
        if (id.empty() || id.size() > 128 || !printable(id))
          throw ViewError{400, "'id' must be 1..128 printable characters"};
        if (!model.has_anomaly(id))
          throw ViewError{404, "no anomaly '" + id + "' in the console's list"};
        const ActionResult r = actions.acknowledge(id, by);
        if (r.status == 200) model.mark_acknowledged(id, by);
        send_json(
            res,
            {{"id", id}, {"by", by}, {"message", r.message}, {"acknowledged", r.status == 200}},
            r.status);
      }));
  svr.Get("/api/replay",
          guarded([this](const auto&, auto& res) { send_json(res, model.summary()["replays"]); }));
  svr.Post("/api/replay", guarded([this](const httplib::Request& req, auto& res) {
             const json j = body_json(req);
             if (!j.contains("command") || !j["command"].is_string())
               throw ViewError{400, "a playback command needs {\"command\": string}"};
             ReplayRequest r;
             r.command = j["command"];
             static const std::vector<std::string> kCommands = {"pause", "resume", "step", "stop",
                                                                "seek",  "speed",  "range"};
             if (std::find(kCommands.begin(), kCommands.end(), r.command) == kCommands.end())
               throw ViewError{400, "unknown playback command '" + r.command +
                                        "' (pause, resume, step, stop, seek, speed, range)"};
             std::optional<ReplayState> target;
             if (j.contains("pass_id")) {
               if (!j["pass_id"].is_number_unsigned())
                 throw ViewError{400, "'pass_id' must be a non-negative integer"};
               target = model.replay(j["pass_id"].get<std::uint32_t>());
               if (!target)
                 throw ViewError{404, "no playback with pass id " +
                                          std::to_string(j["pass_id"].get<std::uint64_t>())};
             } else {
               target = model.replay(std::nullopt);
               if (!target) throw ViewError{409, "no playback heard on DDS yet (aosat replay)"};
             }
             r.pass_id = target->pass_id;
             if (r.command == "seek") {
               if (!j.contains("t") || !j["t"].is_number() || !std::isfinite(j["t"].get<double>()))
                 throw ViewError{400, "seek needs {\"t\": Unix seconds (UTC)}"};
               r.t_ns = to_clock_ns(j["t"].get<double>());
             }
             if (r.command == "range") {
               const auto finite = [&](const char* k) {
                 return j.contains(k) && j[k].is_number() && std::isfinite(j[k].get<double>());
               };
               if (!finite("from") || !finite("to"))
                 throw ViewError{400, "range needs {\"from\": Unix s, \"to\": Unix s} (UTC)"};
               if (j["from"].get<double>() > j["to"].get<double>())
                 throw ViewError{400, "range: 'from' is after 'to'"};
               r.t_ns = to_clock_ns(j["from"].get<double>());
               r.to_ns = to_clock_ns(j["to"].get<double>());
             }
             if (r.command == "speed") {
               if (!j.contains("speed") || !j["speed"].is_number())
                 throw ViewError{400, "speed needs {\"speed\": number}"};
               r.speed = j["speed"];
               if (!std::isfinite(r.speed) || r.speed < 0 || r.speed > 1000)
                 throw ViewError{400, "speed must be 0 (as fast as possible) .. 1000"};
             }
             std::uint64_t id = 0;
             const ActionResult a = actions.replay(r, id);
             send_json(res,
                       {{"pass_id", r.pass_id},
                        {"command", r.command},
                        {"command_id", id},
                        {"message", a.message}},
                       a.status);
           }));
  svr.Get("/api/live", [this](const httplib::Request& req, httplib::Response& res) {
    try {
      live(req, res);
    } catch (const ViewError& e) {
      send_error(res, e.status, e.message);
    }
  });
  svr.Get(R"(/api/.*)", [](const httplib::Request& req, httplib::Response& res) {
    send_error(res, 404, "no such resource: " + req.path);
  });
  const bool have_web = !cfg.web_root.empty() &&
                        std::filesystem::exists(std::filesystem::path(cfg.web_root) / "index.html");
  if (have_web) {
    svr.set_mount_point("/", cfg.web_root);
  } else {
    const std::string why =
        cfg.web_root.empty() ? "no web_root configured" : "no index.html in " + cfg.web_root;
    svr.Get("/", [why](const httplib::Request&, httplib::Response& res) {
      res.status = 503;
      res.set_content("<!doctype html><title>AOSAT+ console</title><p>Front end not built (" + why +
                          "): run <code>npm ci</code> in services/consoled/web, then build the "
                          "aosat_console_web target (docs/console.md).",
                      "text/html");
    });
  }
}

void ConsoleServer::Impl::live(const httplib::Request& req, httplib::Response& res) {
  const auto subscribed = split_list(req.get_param_value("streams"));
  for (const auto& s : subscribed)
    if (!model.knows_stream(s)) throw ViewError{404, "unknown stream '" + s + "'"};
  if (live_clients.load() >= cfg.max_live_clients)
    throw ViewError{503, "too many live clients (" + std::to_string(cfg.max_live_clients) + ")"};
  // The compiled cpp-httplib gzips any text/* chunked body the client accepts compressed, and
  // its deflate stream buffers: an event would wait for kilobytes of others. Live updates are
  // small and frequent, so this response is sent uncompressed (the request is ours to edit:
  // httplib passes its own non-const object by const reference).
  const_cast<httplib::Request&>(req).headers.erase("Accept-Encoding");
  res.set_header("Cache-Control", "no-store");
  res.set_header("X-Accel-Buffering", "no");
  ++live_clients;
  auto cursor = std::make_shared<ConsoleModel::Cursor>();
  auto first = std::make_shared<bool>(true);
  res.set_chunked_content_provider(
      "text/event-stream",
      [this, subscribed, cursor, first](std::size_t, httplib::DataSink& sink) {
        if (stopping.load()) return false;
        if (!*first) {
          std::unique_lock lock(wake_mutex);
          wake.wait_for(lock, std::chrono::milliseconds(cfg.push_period_ms),
                        [this] { return stopping.load(); });
          if (stopping.load()) return false;
        }
        *first = false;
        json u = model.live_update(subscribed, *cursor, cfg.max_rows_per_push);
        u["sent_ms"] = static_cast<double>(std::chrono::duration_cast<std::chrono::microseconds>(
                                               std::chrono::system_clock::now().time_since_epoch())
                                               .count()) *
                       1e-3;
        const std::string msg = "event: update\ndata: " + u.dump() + "\n\n";
        return sink.write(msg.data(), msg.size());
      },
      [this](bool) { --live_clients; });
}

ConsoleServer::ConsoleServer(const ServerConfig& config, ConsoleModel& model, Actions& actions,
                             std::int64_t tai_minus_utc_ns)
    : impl_(new Impl{config, model, actions, tai_minus_utc_ns}) {
  Impl& m = *impl_;
  m.loopback_bind = is_loopback_host(config.bind);
  m.routes();
  if (config.port == 0) {
    m.port = m.svr.bind_to_any_port(config.bind);
    if (m.port < 0) m.port = 0;
  } else {
    m.port = m.svr.bind_to_port(config.bind, config.port) ? config.port : 0;
  }
  if (m.port <= 0)
    throw std::runtime_error("cannot listen on " + config.bind + ":" + std::to_string(config.port) +
                             " (address in use or not local)");
}

ConsoleServer::~ConsoleServer() {
  stop();
}

int ConsoleServer::port() const {
  return impl_->port;
}

void ConsoleServer::start() {
  impl_->thread = std::thread([this] { impl_->svr.listen_after_bind(); });
}

void ConsoleServer::stop() {
  if (!impl_) return;
  impl_->stopping.store(true);
  impl_->wake.notify_all();
  impl_->svr.stop();
  if (impl_->thread.joinable()) impl_->thread.join();
}

std::uint64_t ConsoleServer::requests() const {
  return impl_->requests.load();
}
std::uint64_t ConsoleServer::refused() const {
  return impl_->refused.load();
}

}  // namespace aosat::console
