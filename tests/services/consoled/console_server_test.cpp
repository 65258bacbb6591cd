// ConsoleServer (services/consoled) over real HTTP on 127.0.0.1: bad requests are refused with
// a clear JSON error and change nothing (unknown stream 404, oversized body 413, malformed JSON
// 400, wrong content type 415, unknown anomaly 404, bad playback commands 400/409), requests
// from outside the allowed peers or with a foreign Host header 403, and a non-loopback bind is
// refused by the config; good requests reach Actions, and live updates arrive as server-sent
// events.
#include <catch2/catch.hpp>
#include <thread>

#include "aosat/console/server.hpp"
#include "aosat/console/settings.hpp"
#include "aosat/ingest/telemetry_decoder.hpp"

// After Eigen (via settings.hpp): httplib.h brings in resolv.h, whose _res macro breaks Eigen.
#include <arpa/inet.h>
#include <httplib.h>
#include <sys/socket.h>
#include <unistd.h>

using namespace aosat;
using nlohmann::json;
using namespace std::chrono_literals;

namespace {

constexpr std::int64_t kT0 = 850435200'000'000'000LL;

struct FakeActions : console::Actions {
  std::vector<std::pair<std::string, std::string>> acks;
  std::vector<console::ReplayRequest> commands;
  console::ActionResult acknowledge(const std::string& id, const std::string& by) override {
    acks.emplace_back(id, by);
    return {200, "ok"};
  }
  console::ActionResult replay(const console::ReplayRequest& r, std::uint64_t& id) override {
    commands.push_back(r);
    id = commands.size();
    return {200, "sent"};
  }
};

struct Fixture {
  ingest::TelemetryDictionary dict = ingest::TelemetryDictionary::embedded_default();
  console::ConsoleModel model{dict.streams(), {}};
  FakeActions actions;
  std::unique_ptr<console::ConsoleServer> server;
  explicit Fixture(console::ServerConfig cfg = {}) {
    cfg.port = 0;
    cfg.max_body_bytes = 1024;
    cfg.push_period_ms = 20;
    products::Anomaly a;
    a.id = "AOSAT-T-1";
    a.severity = "critical";
    a.rule = "hk_temp_avionics";
    model.set_catalogue_anomalies({{a, false, "", "catalogue"}}, "");
    server = std::make_unique<console::ConsoleServer>(cfg, model, actions, 37'000'000'000LL);
    server->start();
  }
  httplib::Client client() const {
    httplib::Client c("127.0.0.1", server->port());
    c.set_read_timeout(5, 0);
    return c;
  }
};

json body(const httplib::Result& r) {
  REQUIRE(r);
  return json::parse(r->body);
}

}  // namespace

TEST_CASE("bad requests get a clear JSON error and change nothing", "[console][server]") {
  Fixture f;
  auto c = f.client();
  SECTION("an unknown stream in the URL: 404 naming it") {
    auto r = c.Get("/api/streams/NOPE");
    REQUIRE(r);
    CHECK(r->status == 404);
    CHECK(body(r)["error"].get<std::string>().find("unknown stream 'NOPE'") != std::string::npos);
    r = c.Get("/api/live?streams=PEN,NOPE");
    REQUIRE(r);
    CHECK(r->status == 404);
    CHECK(body(r)["error"] == "unknown stream 'NOPE'");
    r = c.Get("/api/streams/PEN?max_points=lots");
    REQUIRE(r);
    CHECK(r->status == 400);
    CHECK(body(r)["error"] == "parameter 'max_points' is not a number: 'lots'");
    r = c.Get("/api/nothing/here");
    REQUIRE(r);
    CHECK(r->status == 404);
  }
  SECTION("an oversized request body: 413") {
    const std::string big(4096, 'x');
    auto r =
        c.Post("/api/anomalies/ack", "{\"id\":\"" + big + "\",\"by\":\"me\"}", "application/json");
    REQUIRE(r);
    CHECK(r->status == 413);
    CHECK(f.actions.acks.empty());
  }
  SECTION("malformed JSON: 400; wrong type: 415; missing fields: 400") {
    auto r = c.Post("/api/anomalies/ack", "{\"id\": \"AOSAT-T-1\", \"by\": ", "application/json");
    REQUIRE(r);
    CHECK(r->status == 400);
    CHECK(body(r)["error"].get<std::string>().rfind("malformed JSON", 0) == 0);
    r = c.Post("/api/anomalies/ack", "id=AOSAT-T-1&by=me", "application/x-www-form-urlencoded");
    REQUIRE(r);
    CHECK(r->status == 415);
    r = c.Post("/api/anomalies/ack", "{\"id\": \"AOSAT-T-1\"}", "application/json");
    REQUIRE(r);
    CHECK(r->status == 400);
    r = c.Post("/api/anomalies/ack", "[1, 2]", "application/json");
    REQUIRE(r);
    CHECK(r->status == 400);
    CHECK(f.actions.acks.empty());
  }
  SECTION("an unknown anomaly: 404, nothing acknowledged") {
    auto r =
        c.Post("/api/anomalies/ack", R"({"id": "AOSAT-T-9", "by": "ops"})", "application/json");
    REQUIRE(r);
    CHECK(r->status == 404);
    CHECK(body(r)["error"] == "no anomaly 'AOSAT-T-9' in the console's list");
    CHECK(f.actions.acks.empty());
  }
  SECTION("playback commands: unknown 400, no playback 409, bad speed 400") {
    auto r = c.Post("/api/replay", R"({"command": "rewind"})", "application/json");
    REQUIRE(r);
    CHECK(r->status == 400);
    r = c.Post("/api/replay", R"({"command": "pause"})", "application/json");
    REQUIRE(r);
    CHECK(r->status == 409);
    console::ReplayState s;
    s.pass_id = 77;
    f.model.set_replay(s);
    r = c.Post("/api/replay", R"({"command": "speed", "speed": -2})", "application/json");
    REQUIRE(r);
    CHECK(r->status == 400);
    r = c.Post("/api/replay", R"({"command": "seek"})", "application/json");
    REQUIRE(r);
    CHECK(r->status == 400);
    r = c.Post("/api/replay", R"({"command": "range", "from": 10})", "application/json");
    REQUIRE(r);
    CHECK(r->status == 400);
    r = c.Post("/api/replay", R"({"command": "range", "from": 20, "to": 10})", "application/json");
    REQUIRE(r);
    CHECK(r->status == 400);
    CHECK(body(r)["error"] == "range: 'from' is after 'to'");
    CHECK(f.actions.commands.empty());
  }
  SECTION("twin, taxel and profile views: bad parameters 400, an unseen experiment 404") {
    auto r = c.Get("/api/twin?experiment=abc");
    REQUIRE(r);
    CHECK(r->status == 400);
    r = c.Get("/api/twin?experiment=5");
    REQUIRE(r);
    CHECK(r->status == 404);
    CHECK(body(r)["error"].get<std::string>().find("experiment 5") != std::string::npos);
    r = c.Get("/api/bed_profiles?laser=3");
    REQUIRE(r);
    CHECK(r->status == 400);
    r = c.Get("/api/taxels?t=soon");
    REQUIRE(r);
    CHECK(r->status == 400);
  }
}

TEST_CASE("good requests reach the actions with what the operator asked", "[console][server]") {
  Fixture f;
  auto c = f.client();
  auto r = c.Post("/api/anomalies/ack", R"({"id": "AOSAT-T-1", "by": "ops"})", "application/json");
  REQUIRE(r);
  CHECK(r->status == 200);
  REQUIRE(f.actions.acks.size() == 1);
  CHECK(f.actions.acks[0] == std::pair<std::string, std::string>{"AOSAT-T-1", "ops"});
  CHECK(body(c.Get("/api/anomalies"))["anomalies"][0]["acknowledged_by"] == "ops");

  console::ReplayState s;
  s.pass_id = 77;
  f.model.set_replay(s);
  // Seek to a Unix UTC time: the playback gets TAI ns since J2000 (TAI - UTC = 37 s).
  const double unix_s = 946728000.0 + (kT0 - 37'000'000'000LL) * 1e-9 + 12.5;
  r = c.Post("/api/replay", json{{"command", "seek"}, {"t", unix_s}}.dump(), "application/json");
  REQUIRE(r);
  CHECK(r->status == 200);
  REQUIRE(f.actions.commands.size() == 1);
  CHECK(f.actions.commands[0].pass_id == 77);
  CHECK(f.actions.commands[0].command == "seek");
  CHECK(std::llabs(f.actions.commands[0].t_ns - (kT0 + 12'500'000'000LL)) < 1000);  // < 1 us
  // A range: both ends on the playback's clock.
  r = c.Post("/api/replay",
             json{{"command", "range"}, {"from", unix_s}, {"to", unix_s + 5.0}}.dump(),
             "application/json");
  REQUIRE(r);
  CHECK(r->status == 200);
  REQUIRE(f.actions.commands.size() == 2);
  CHECK(f.actions.commands[1].command == "range");
  CHECK(std::llabs(f.actions.commands[1].t_ns - (kT0 + 12'500'000'000LL)) < 1000);
  CHECK(std::llabs(f.actions.commands[1].to_ns - (kT0 + 17'500'000'000LL)) < 1000);
}

TEST_CASE("the twin, taxel and bed profile views are served as JSON", "[console][server][twin]") {
  Fixture f;
  auto c = f.client();
  f.model.add_twin_sample({"pen_force", kT0, 1.5, 1.25, 0.1, "N"}, 1);
  f.model.add_twin_sample({"pen_extension", kT0, 0.02, 0.02, 1e-4, "m"}, 1);
  f.model.add_bed_profile({2, kT0, 11, -0.05, 0.01, {-0.1f, -0.1f}}, 1);
  const json t = body(c.Get("/api/twin"));
  REQUIRE(t["series"].size() == 2);
  CHECK(t["force_depth"]["residual_n"][0].get<double>() == Approx(0.25));
  CHECK(t["force_depth"]["depth_m"][0].get<double>() == Approx(0.02));
  const json p = body(c.Get("/api/bed_profiles?laser=2"));
  REQUIRE(p.size() == 1);
  CHECK(p[0]["image_no"] == 11);
  CHECK(body(c.Get("/api/bed_profiles?laser=1")).empty());
  const auto r = c.Get("/api/taxels");
  REQUIRE(r);
  CHECK(r->status == 200);
  CHECK(body(r)["t"].is_null());  // no SKIN scan yet
}

TEST_CASE("only allowed peers and loopback Host names are answered", "[console][server]") {
  SECTION("a Host header naming another site (DNS rebinding): 403") {
    Fixture f;
    auto c = f.client();
    auto r = c.Get("/api/summary", {{"Host", "console.example.com"}});
    REQUIRE(r);
    CHECK(r->status == 403);
    CHECK(body(r)["error"].get<std::string>().find("console.example.com") != std::string::npos);
    r = c.Get("/api/summary", {{"Host", "localhost:8642"}});
    REQUIRE(r);
    CHECK(r->status == 200);
    CHECK(f.server->refused() == 1);
  }
  SECTION("a peer outside allowed_peers: 403 (here 127.0.0.5 against 127.0.0.1/32)") {
    console::ServerConfig cfg;
    cfg.allowed_peers = {console::Network::parse("127.0.0.1/32")};
    Fixture f(cfg);
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    REQUIRE(fd >= 0);
    sockaddr_in from{};
    from.sin_family = AF_INET;
    inet_pton(AF_INET, "127.0.0.5", &from.sin_addr);
    REQUIRE(::bind(fd, reinterpret_cast<sockaddr*>(&from), sizeof from) == 0);
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(static_cast<std::uint16_t>(f.server->port()));
    inet_pton(AF_INET, "127.0.0.1", &to.sin_addr);
    REQUIRE(::connect(fd, reinterpret_cast<sockaddr*>(&to), sizeof to) == 0);
    const std::string req =
        "GET /api/summary HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
    REQUIRE(::write(fd, req.data(), req.size()) == static_cast<ssize_t>(req.size()));
    std::string reply;
    char buf[4096];
    for (ssize_t n; (n = ::read(fd, buf, sizeof buf)) > 0;)
      reply.append(buf, static_cast<std::size_t>(n));
    ::close(fd);
    CHECK(reply.rfind("HTTP/1.1 403", 0) == 0);
    CHECK(reply.find("requests from 127.0.0.5 are refused") != std::string::npos);
    // The same server answers its allowed peer.
    auto c = f.client();
    auto r = c.Get("/api/summary");
    REQUIRE(r);
    CHECK(r->status == 200);
  }
  SECTION("address checks") {
    const std::vector<console::Network> lo = {console::Network::parse("127.0.0.0/8"),
                                              console::Network::parse("::1")};
    CHECK(console::address_allowed("127.0.0.1", lo));
    CHECK(console::address_allowed("127.9.8.7", lo));
    CHECK(console::address_allowed("::1", lo));
    CHECK(console::address_allowed("::ffff:127.0.0.1", lo));
    CHECK_FALSE(console::address_allowed("10.0.0.1", lo));
    CHECK_FALSE(console::address_allowed("::ffff:192.168.1.2", lo));
    CHECK_FALSE(console::address_allowed("fe80::1", lo));
    CHECK_FALSE(console::address_allowed("garbage", lo));
    CHECK_THROWS_WITH(console::Network::parse("10.0.0.0/33"),
                      "'10.0.0.0/33' is not an IPv4 network a.b.c.d/len or ::1");
  }
}

TEST_CASE("a non-loopback bind is refused by the config unless allow_remote", "[console][config]") {
  const auto parse = [](const std::string& text) {
    const toml::table root = toml::parse(text);
    const config::Table t(root, "consoled.toml");
    return console::Settings::from_table(t.sub("console"), "/etc/aosat");
  };
  CHECK_THROWS_WITH(parse("[console]\nbind = \"0.0.0.0\"\n"),
                    Catch::Contains("bind") && Catch::Contains("not a loopback address"));
  CHECK(parse("[console]\nbind = \"0.0.0.0\"\nallow_remote = true\n").server.bind == "0.0.0.0");
  CHECK_THROWS_WITH(parse("[console]\nallowed_peers = \"10.0.0.0/40\"\n"),
                    Catch::Contains("allowed_peers"));
  CHECK_THROWS_WITH(parse("[console]\nportt = 1\n"), Catch::Contains("portt"));
  // The shipped config reads, with its loopback defaults.
  const std::string shipped = std::string(AOSAT_CONFIG_DIR) + "/consoled.toml";
  const toml::table root = config::parse_file(shipped);
  const auto d =
      console::Settings::from_table(config::Table(root, shipped).sub("console"), AOSAT_CONFIG_DIR);
  CHECK(d.server.bind == "127.0.0.1");
  CHECK(d.server.port == 8642);
  CHECK(d.capacity.values_per_stream == 250000);
  CHECK(d.qos_class == "display");
  const auto s = parse("[console]\ncatalogue = \"cat.sqlite\"\nport = 9000\n");
  CHECK(s.catalogue == "/etc/aosat/cat.sqlite");
  CHECK(s.server.port == 9000);
  CHECK(s.server.bind == "127.0.0.1");
}

TEST_CASE("live updates arrive as server-sent events with the new samples", "[console][server]") {
  Fixture f;
  const auto* pen = f.dict.find_stream("PEN");
  REQUIRE(pen);
  ingest::Sample s;
  s.t_tai_ns = kT0;
  for (const auto& fd : pen->fields)
    for (std::uint32_t i = 0; i < fd.count; ++i)
      s.values.emplace_back(fd.type == ingest::ScalarType::kF32
                                ? ingest::FieldValue{2.5}
                                : ingest::FieldValue{std::uint64_t{1}});
  f.model.add_sample(*pen, s, 3, 1'700'000'000'000'000'000LL, 0);
  auto c = f.client();
  std::string got;
  int events = 0;
  auto r = c.Get("/api/live?streams=PEN", [&](const char* data, std::size_t n) {
    got.append(data, n);
    for (std::size_t at; (at = got.find("\n\n")) != std::string::npos;) {
      const std::string ev = got.substr(0, at);
      got.erase(0, at + 2);
      REQUIRE(ev.rfind("event: update\ndata: ", 0) == 0);
      const json u = json::parse(ev.substr(20));
      if (++events == 1) {
        REQUIRE(u["streams"]["PEN"]["t"].size() == 1);
        CHECK(u["streams"]["PEN"]["columns"]["force_n"][0] == 2.5);
        CHECK(u["streams"]["PEN"]["published_ms"][0].get<double>() == Approx(1.7e12));
        s.t_tai_ns += 20'000'000;
        f.model.add_sample(*pen, s, 3, 0, 0);
      } else if (u["streams"].contains("PEN")) {
        CHECK(u["streams"]["PEN"]["t"].size() == 1);  // only the new one
        return false;                                 // done: close the stream
      }
      if (events > 50) return false;
    }
    return true;
  });
  CHECK(events >= 2);
  CHECK(events < 50);
}
