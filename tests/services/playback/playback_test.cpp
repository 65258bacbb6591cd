// PassPlayback (`aosat replay`) on a private DDS domain over loopback: a stored pass replayed at
// max speed delivers every sample and image exactly once, in the requested order (generation or
// arrival); paced runs take span / speed of wall time (within 5 %); pause holds delivery, resume
// continues, seek jumps, step delivers one record; an aosat-archiverd fed by `aosat replay`
// writes a product whose /telemetry, /events and /images equal the stored one's (h5diff).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <set>
#include <thread>
#include <tuple>

#include "../dds/dds_test_util.hpp"
#include "../dds/process_util.hpp"
#include "aosat/dds/telemetry_bridge.hpp"
#include "aosat/playback/pass_playback.hpp"
#include "aosat/products/pass_product.hpp"
#include "aosat/products/pass_reader.hpp"
#include "temp_dir.hpp"

namespace fs = std::filesystem;
using namespace aosat;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

namespace {

const std::string kBin = AOSAT_BINARY_DIR;
const std::string kAosat = kBin + "/services/aosat/aosat";
const std::string kArchiverd = kBin + "/services/archiverd/aosat-archiverd";

constexpr std::int64_t kT0 = 800'000'000'000'000'000LL;  // 2025-05-09, TAI ns since J2000
constexpr std::uint64_t kSclk0 = 65536ull * 100000;
constexpr double kPassS = 30.0;

// A value inside the field's dictionary range, of the decoder's FieldValue alternative.
ingest::FieldValue value_for(const ingest::FieldDef& f, std::size_t i, std::size_t j) {
  const auto k = static_cast<std::int64_t>(i * 7 + j * 3);
  if (f.min && f.max) {
    const auto lo = static_cast<std::int64_t>(*f.min), hi = static_cast<std::int64_t>(*f.max);
    const std::int64_t v = lo + k % (hi - lo + 1);
    if (f.type == ingest::ScalarType::kF32 || f.type == ingest::ScalarType::kF64)
      return static_cast<double>(static_cast<float>(*f.min + (*f.max - *f.min) * (k % 97) / 96.0));
    return v < 0 ? ingest::FieldValue{v} : ingest::FieldValue{static_cast<std::uint64_t>(v)};
  }
  switch (f.type) {
    case ingest::ScalarType::kF32:
      return static_cast<double>(static_cast<float>(0.37 * static_cast<double>(k) - 12.5));
    case ingest::ScalarType::kF64:
      return 0.37 * static_cast<double>(k) - 12.5;
    case ingest::ScalarType::kI8:
    case ingest::ScalarType::kI16:
      return std::int64_t{k % 200 - 100};
    case ingest::ScalarType::kI32:
    case ingest::ScalarType::kI64:
      return std::int64_t{k * 1000 - 5000};
    default:
      return static_cast<std::uint64_t>(k % 250);
  }
}

// A 30 s pass of every dictionary stream at its own rate. Every 5th sample of a stream came
// from the on-board store (VC 1) 20 s late, so arrival order differs from generation order.
struct StoredPass {
  fs::path path;
  std::map<std::string, std::size_t> samples_per_stream;
  std::size_t images = 0;
};

StoredPass make_pass(const fs::path& path, const ingest::TelemetryDictionary& dict) {
  StoredPass out{path, {}, 0};
  ingest::TimeCorrelation fit;
  fit.tai_minus_utc_ns = 37'000'000'000LL;
  fit.segments.push_back({kSclk0, kT0, 1.0, kSclk0, kSclk0 + 65536ull * 30, 31, 0.0});
  products::PassProduct p(path, {"AOSAT-TEST-PLAYBACK", "lab", "test", "embedded", 37},
                          dict.streams());
  const std::map<std::string, double> rate_hz = {{"IMU_A", 100}, {"IMU_B", 100}, {"PEN", 50},
                                                 {"ADCS", 10},   {"HK", 1},      {"TIMECORR", 1},
                                                 {"SKIN", 2}};
  for (const auto& def : dict.streams()) {
    const double hz = def.tag ? 0.2 : (rate_hz.count(def.name) ? rate_hz.at(def.name) : 1.0);
    const auto n = static_cast<std::size_t>(kPassS * hz);
    std::map<std::uint8_t, std::uint16_t> seq;  // per VC: consecutive, so nothing is "missing"
    for (std::size_t i = 0; i < n; ++i) {
      ingest::Sample s;
      s.sclk_ticks = kSclk0 + static_cast<std::uint64_t>(std::llround(65536.0 * (i + 0.5) / hz));
      s.t_tai_ns = fit.to_tai_ns(s.sclk_ticks);
      const bool stored = i % 5 == 4;
      s.from.vc = stored ? 1 : 0;
      s.from.playback = stored;
      s.from.t_ert_ns = s.t_tai_ns + (stored ? 20'000'000'000LL : 100'000'000LL);
      s.from.sequence_count = seq[s.from.vc]++;
      for (const auto& f : def.fields)
        for (std::uint32_t j = 0; j < f.count; ++j) s.values.push_back(value_for(f, i, j));
      p.add_sample(def, s);
    }
    out.samples_per_stream[def.name] = n;
  }
  for (std::uint32_t no = 0; no < 12; ++no) {
    ingest::DecodedImage img;
    img.camera = static_cast<std::uint8_t>(no % 4);
    img.image_no = no;
    img.exposure_us = 500 + no;
    img.illumination = static_cast<std::uint8_t>(no % 8);
    img.encoding = no % 3 == 0 ? 1 : 0;
    img.width = 32;
    img.height = 24;
    const std::size_t bytes = img.encoding == 0 ? 32u * 24u : 300u + no;
    for (std::size_t b = 0; b < bytes; ++b)
      img.bytes.push_back(static_cast<std::uint8_t>((b * 31 + no) & 0xFF));
    img.sclk_ticks = kSclk0 + 65536ull * (2 * no + 1);
    img.t_tai_ns = fit.to_tai_ns(img.sclk_ticks);
    img.from = {img.t_tai_ns + 3'000'000'000LL, 2, true, static_cast<std::uint16_t>(no)};
    p.add_image(img);
  }
  out.images = 12;
  ingest::DecodeStats st;
  st.bytes_in = 4'000'000;
  st.frames_ok = 3900;
  st.packets_ok = 2000;
  st.rejects(ingest::RejectCause::kCrc) = 2;
  p.set_stats(st);
  p.set_time_correlation(fit);
  p.finish();
  return out;
}

// What a subscriber got from one playback, in delivery order per stream.
struct Delivered {
  std::map<std::string, std::vector<ingest::Sample>> by_stream;
  std::vector<ingest::DecodedImage> images;
  std::vector<Clock::time_point> arrival;  // every sample's and image's arrival time
  bool pass_complete = false;
  std::size_t samples() const {
    std::size_t n = 0;
    for (const auto& [_, v] : by_stream) n += v.size();
    return n;
  }
  dds::TelemetrySubscriber::Handlers handlers(std::uint32_t pass_id) {
    dds::TelemetrySubscriber::Handlers h;
    h.accept = [pass_id](std::uint32_t id, bool replay) { return replay && id == pass_id; };
    h.sample = [this](const ingest::StreamDef& d, const ingest::Sample& s, std::uint32_t) {
      by_stream[d.name].push_back(s);
      arrival.push_back(Clock::now());
    };
    h.image = [this](const ingest::DecodedImage& i, std::uint32_t) {
      images.push_back(i);
      arrival.push_back(Clock::now());
    };
    h.stats = [this](const ingest::DecodeStats&, const aosat_topics_DecodeStats& raw) {
      pass_complete = pass_complete || raw.pass_complete;
    };
    return h;
  }
};

// The stored pass in a given order: per stream the (sequence count, SCLK) of each sample.
std::map<std::string, std::vector<std::pair<std::uint16_t, std::uint64_t>>> expected_order(
    const fs::path& path, const ingest::TelemetryDictionary& dict, products::PassOrder order,
    std::optional<std::int64_t> from = {}, std::optional<std::int64_t> to = {}) {
  products::PassReader r(path, dict.streams());
  std::vector<std::vector<ingest::Sample>> samples;
  for (std::size_t s = 0; s < r.streams().size(); ++s) samples.push_back(r.samples(s));
  const auto images = r.images();
  std::map<std::string, std::vector<std::pair<std::uint16_t, std::uint64_t>>> out;
  for (const auto& rec : products::PassReader::timeline(samples, images, order)) {
    if (rec.is_image() || (from && rec.t_ns < *from) || (to && rec.t_ns > *to)) continue;
    const auto& s = samples[rec.stream][rec.index];
    out[r.streams()[rec.stream].name].push_back({s.from.sequence_count, s.sclk_ticks});
  }
  return out;
}

std::map<std::string, std::vector<std::pair<std::uint16_t, std::uint64_t>>> got_order(
    const Delivered& d) {
  std::map<std::string, std::vector<std::pair<std::uint16_t, std::uint64_t>>> out;
  for (const auto& [name, v] : d.by_stream)
    for (const auto& s : v) out[name].push_back({s.from.sequence_count, s.sclk_ticks});
  return out;
}

// A playback in a thread (on the test's participant: one domain per process, so one Node);
// joined, stopped first if need be, at the end.
struct Running {
  playback::PassPlayback pb;
  std::atomic<bool> stop{false};
  playback::Result result;
  std::thread thread;
  Running(const dds::Node& node, const ingest::TelemetryDictionary& dict, const fs::path& p,
          const playback::Options& o)
      : pb(node, dict, p, o) {}
  void start() {
    thread = std::thread([this] { result = pb.run(stop); });
  }
  void join() {
    if (thread.joinable()) thread.join();
  }
  ~Running() {
    stop = true;
    join();
  }
};

void poll_until(dds::TelemetrySubscriber& sub, dds::TelemetrySubscriber::Handlers& h,
                const std::function<bool()>& done, std::chrono::milliseconds timeout) {
  const auto end = Clock::now() + timeout;
  while (!done() && Clock::now() < end) sub.poll(h, 10ms);
}

bool under_sanitizer() {
  const char* v = std::getenv("AOSAT_UNDER_SANITIZER");
  return v != nullptr && *v != '\0' && *v != '0';
}

}  // namespace

TEST_CASE("at max speed every stored sample and image arrives once, in the requested order",
          "[playback]") {
  aosat::testing::TempDir dir("playback");
  const auto dict = ingest::TelemetryDictionary::embedded_default();
  const StoredPass pass = make_pass(dir.path() / "pass.h5", dict);
  dds::Node node(dds::test::loopback_config());
  dds::TelemetrySubscriber sub(node, dict);
  std::uint32_t pass_id = 0x80000100;
  for (auto order : {products::PassOrder::kGeneration, products::PassOrder::kArrival}) {
    INFO((order == products::PassOrder::kGeneration ? "generation" : "arrival"));
    playback::Options o;
    o.order = order;
    o.speed = 0.0;
    o.pass_id = ++pass_id;
    Delivered d;
    auto h = d.handlers(o.pass_id);
    Running run(node, dict, pass.path, o);
    std::size_t total = 0;
    for (const auto& [_, n] : pass.samples_per_stream) total += n;
    REQUIRE(run.pb.records() == total + pass.images);
    run.start();
    poll_until(
        sub, h,
        [&] { return d.samples() >= total && d.images.size() >= pass.images && d.pass_complete; },
        20s);
    run.join();
    sub.poll(h, 200ms);  // a duplicate would show now
    REQUIRE(run.result.delivered == total + pass.images);
    REQUIRE(run.result.write_timeouts == 0);
    REQUIRE(d.pass_complete);
    // Exactly once: per stream the count and the set of identities (SampleId) match the product.
    for (const auto& [name, n] : pass.samples_per_stream) {
      INFO(name);
      std::set<dds::SampleId> ids;
      for (const auto& s : d.by_stream[name])
        ids.insert({name, s.from.sequence_count, s.sclk_ticks});
      REQUIRE(d.by_stream[name].size() == n);
      REQUIRE(ids.size() == n);
    }
    REQUIRE(d.images.size() == pass.images);
    // In order: each stream's deliveries follow the order's clock (DDS keeps one writer's order).
    const auto expected = expected_order(pass.path, dict, order);
    REQUIRE(got_order(d) == expected);
    for (const auto& [name, v] : d.by_stream)
      for (std::size_t i = 1; i < v.size(); ++i) {
        const bool by_tai = order == products::PassOrder::kGeneration;
        REQUIRE((by_tai ? v[i - 1].t_tai_ns : v[i - 1].from.t_ert_ns) <=
                (by_tai ? v[i].t_tai_ns : v[i].from.t_ert_ns));
      }
  }
  // The two orders really differ (stored samples came in 20 s late), so the check above can fail.
  REQUIRE(expected_order(pass.path, dict, products::PassOrder::kGeneration)["IMU_A"] !=
          expected_order(pass.path, dict, products::PassOrder::kArrival)["IMU_A"]);
}

TEST_CASE("a paced replay takes span / speed of wall time (within 5 %), at 10x and at 1x",
          "[playback]") {
  aosat::testing::TempDir dir("playback");
  const auto dict = ingest::TelemetryDictionary::embedded_default();
  const StoredPass pass = make_pass(dir.path() / "pass.h5", dict);
  dds::Node node(dds::test::loopback_config());
  dds::TelemetrySubscriber sub(node, dict);
  struct Case {
    double speed;
    std::int64_t from_s, to_s;
  };
  std::uint32_t pass_id = 0x80000200;
  for (const Case c : {Case{10.0, 5, 10}, Case{10.0, 5, 25}, Case{1.0, 10, 12}}) {
    INFO("speed " << c.speed);
    playback::Options o;
    o.speed = c.speed;
    o.from_ns = kT0 + c.from_s * 1'000'000'000LL;
    o.to_ns = kT0 + c.to_s * 1'000'000'000LL;
    o.pass_id = ++pass_id;
    Delivered d;
    auto h = d.handlers(o.pass_id);
    Running run(node, dict, pass.path, o);
    const auto expected = expected_order(pass.path, dict, o.order, o.from_ns, o.to_ns);
    std::size_t want = 0;
    for (const auto& [_, v] : expected) want += v.size();
    std::this_thread::sleep_for(300ms);  // discovery, so the first sample is not from history
    run.start();
    poll_until(
        sub, h, [&] { return d.samples() >= want && d.pass_complete; }, 30s);
    run.join();
    REQUIRE(got_order(d) == expected);
    const double span_s = static_cast<double>(run.pb.last_ns() - run.pb.first_ns()) * 1e-9;
    const double wall_s =
        std::chrono::duration<double>(d.arrival.back() - d.arrival.front()).count();
    INFO("span " << span_s << " s, wall " << wall_s << " s");
    REQUIRE(span_s > 0.98 * static_cast<double>(c.to_s - c.from_s));
    if (!under_sanitizer()) REQUIRE(std::abs(wall_s - span_s / c.speed) <= 0.05 * span_s / c.speed);
  }
}

TEST_CASE("pause holds delivery, resume continues, seek jumps, step delivers one record, stop ends",
          "[playback]") {
  aosat::testing::TempDir dir("playback");
  const auto dict = ingest::TelemetryDictionary::embedded_default();
  const StoredPass pass = make_pass(dir.path() / "pass.h5", dict);
  dds::Node node(dds::test::loopback_config());
  dds::TelemetrySubscriber sub(node, dict);
  playback::Options o;
  o.speed = 2.0;
  o.pass_id = 0x80000300;
  o.status_period = 50ms;
  Delivered d;
  auto h = d.handlers(o.pass_id);
  playback::PlaybackRemote remote(node, o.pass_id);
  Running run(node, dict, pass.path, o);
  run.start();
  const auto applied = [&](std::uint64_t id) {
    return remote.wait_for(
        [id](const aosat_topics_ReplayStatus& s) { return s.last_command_id >= id; }, 5s);
  };
  // Commands are volatile: wait until the playback's control reader is matched.
  const auto until = Clock::now() + 5s;
  while (!remote.playback_matched() && Clock::now() < until) std::this_thread::sleep_for(10ms);
  REQUIRE(remote.playback_matched());
  poll_until(
      sub, h, [&] { return d.samples() > 200; }, 10s);
  REQUIRE(d.samples() > 200);

  // Pause: once confirmed (and what was in flight drained), nothing more arrives.
  auto st = applied(remote.send(aosat_topics_PLAYBACK_PAUSE));
  REQUIRE(st);
  REQUIRE(st->state == aosat_topics_PLAYBACK_PAUSED);
  const auto end_drain = Clock::now() + 200ms;
  while (Clock::now() < end_drain) sub.poll(h, 10ms);
  const std::size_t at_pause = d.samples();
  const auto end_hold = Clock::now() + 700ms;
  while (Clock::now() < end_hold) sub.poll(h, 10ms);
  REQUIRE(d.samples() == at_pause);

  // Resume: delivery goes on from where it stopped (the next sample follows the last one).
  const std::int64_t last_before = d.by_stream["IMU_A"].back().t_tai_ns;
  REQUIRE(applied(remote.send(aosat_topics_PLAYBACK_RESUME)));
  poll_until(
      sub, h, [&] { return d.samples() > at_pause + 100; }, 5s);
  REQUIRE(d.samples() > at_pause + 100);
  const auto& imu = d.by_stream["IMU_A"];
  REQUIRE(imu.back().t_tai_ns > last_before);

  // Seek while paused, then resume: the first sample of every stream after it is at/after the
  // target, and there is no gap before the next one (seek jumps, not skips further).
  REQUIRE(applied(remote.send(aosat_topics_PLAYBACK_PAUSE)));
  const std::int64_t target = kT0 + 20'000'000'000LL;
  st = applied(remote.send(aosat_topics_PLAYBACK_SEEK, target));
  REQUIRE(st);
  REQUIRE(st->cursor_ns == target);
  const auto end_drain2 = Clock::now() + 200ms;
  while (Clock::now() < end_drain2) sub.poll(h, 10ms);
  std::map<std::string, std::size_t> mark;
  for (const auto& [name, v] : d.by_stream) mark[name] = v.size();
  REQUIRE(applied(remote.send(aosat_topics_PLAYBACK_RESUME)));
  poll_until(
      sub, h, [&] { return d.by_stream["IMU_A"].size() > mark["IMU_A"] + 20; }, 5s);
  REQUIRE(d.by_stream["IMU_A"].size() > mark["IMU_A"]);
  const auto& after = d.by_stream["IMU_A"][mark["IMU_A"]];
  REQUIRE(after.t_tai_ns >= target);
  REQUIRE(after.t_tai_ns < target + 20'000'000LL);  // IMU at 100 Hz: the first sample due

  // Step: paused, each step is exactly one more record.
  st = applied(remote.send(aosat_topics_PLAYBACK_PAUSE));
  REQUIRE(st);
  const auto end_drain3 = Clock::now() + 200ms;
  while (Clock::now() < end_drain3) sub.poll(h, 10ms);
  const auto delivered_before = applied(remote.send(aosat_topics_PLAYBACK_SPEED, 0, 2.0));
  REQUIRE(delivered_before);
  const std::size_t before_step = d.samples() + d.images.size();
  st = applied(remote.send(aosat_topics_PLAYBACK_STEP));
  REQUIRE(st);
  poll_until(
      sub, h, [&] { return d.samples() + d.images.size() > before_step; }, 2s);
  sub.poll(h, 300ms);
  REQUIRE(d.samples() + d.images.size() == before_step + 1);
  const auto stepped = remote.wait_for(
      [&](const aosat_topics_ReplayStatus& s) {
        return s.delivered == delivered_before->delivered + 1;
      },
      2s);
  REQUIRE(stepped);

  // Stop: run() returns, stopped, and says so on the status topic.
  remote.send(aosat_topics_PLAYBACK_STOP);
  run.join();
  REQUIRE(run.result.stopped);
  REQUIRE(remote.wait_for(
      [](const aosat_topics_ReplayStatus& s) { return s.state == aosat_topics_PLAYBACK_STOPPED; },
      2s));
}

TEST_CASE("an archiver fed by aosat replay writes the stored pass's telemetry, events and images",
          "[playback][multiprocess]") {
  aosat::testing::TempDir dir("playback");
  const auto dict = ingest::TelemetryDictionary::embedded_default();
  const StoredPass pass = make_pass(dir.path() / "pass.h5", dict);
  const std::uint32_t domain = dds::test::private_domain_id();
  const std::string dds_table = "[dds]\ndomain_id = " + std::to_string(domain) +
                                "\ncyclone_config = \"" + std::string(AOSAT_SOURCE_DIR) +
                                "/deploy/cyclonedds-loopback.xml\"\n";
  const fs::path archived = dir.path() / "out" / "archived.h5";
  std::ofstream(dir.path() / "archiverd.toml")
      << "[archiverd]\nproduct = \"out/archived.h5\"\npass_name = \"AOSAT-TEST-PLAYBACK\"\n"
      << "flush_interval_s = 0.2\nfinish_idle_s = 1.0\npass_id = 4242\nreplay = true\n"
      << "[health]\nperiod_ms = 200\n"
      << dds_table;
  std::ofstream(dir.path() / "playback.toml") << "[playback]\nack_timeout_s = 20\n" << dds_table;
  const auto out = [&](const char* name) { return (dir.path() / name).string(); };
  dds::test::Child archiverd({kArchiverd, out("archiverd.toml")}, out("archiverd.out"),
                             out("archiverd.err"));
  INFO("archiverd: " << archiverd.err());
  // The archiver creates its product after its readers: once it exists the readers are there.
  const auto until = Clock::now() + 10s;
  while (!fs::exists(archived) && Clock::now() < until) std::this_thread::sleep_for(20ms);
  REQUIRE(fs::exists(archived));
  std::this_thread::sleep_for(300ms);
  dds::test::Child replay({kAosat, "replay", pass.path.string(), "--max", "--pass-id", "4242",
                           "--config", out("playback.toml")},
                          out("replay.out"), out("replay.err"));
  INFO("replay: " << replay.err());
  REQUIRE(replay.wait(30s) == 0);
  REQUIRE(archiverd.wait(30s) == 0);
  for (const char* group :
       {"/telemetry", "/events", "/images", "/time_correlation", "/experiments"}) {
    const std::string cmd =
        "h5diff '" + pass.path.string() + "' '" + archived.string() + "' " + group + " " + group;
    INFO(cmd);
    REQUIRE(std::system(cmd.c_str()) == 0);
  }
  const auto summary = products::read_summary(archived);
  REQUIRE(summary.complete);
  REQUIRE(summary.link_counters.at("bytes_in") == 4'000'000);
  REQUIRE(summary.rejected_by_cause.at("crc") == 2);
}

TEST_CASE("aosat replay: bad input is a clear error naming it, exit 1 (data) or 2 (usage)",
          "[playback][cli]") {
  aosat::testing::TempDir dir("playback");
  const auto out = [&](const char* name) { return (dir.path() / name).string(); };
  const auto run = [&](std::vector<std::string> args) {
    args.insert(args.begin(), {kAosat, "replay"});
    dds::test::Child c(args, out("cli.out"), out("cli.err"));
    const auto rc = c.wait(20s);
    std::ifstream f(out("cli.err"));
    return std::pair{rc.value_or(-1), std::string(std::istreambuf_iterator<char>(f), {})};
  };
  std::ofstream(dir.path() / "corrupt.h5") << "not an HDF5 file at all";
  auto [rc, err] = run({out("corrupt.h5"), "--max"});
  REQUIRE(rc == 1);
  REQUIRE_THAT(err, Catch::Contains("corrupt.h5") && Catch::Contains("not an HDF5 file"));
  std::tie(rc, err) = run({out("absent.h5")});
  REQUIRE(rc == 1);
  REQUIRE_THAT(err, Catch::Contains("absent.h5"));
  std::tie(rc, err) = run({out("absent.h5"), "--speed", "-1"});
  REQUIRE(rc == 2);
  REQUIRE_THAT(err, Catch::Contains("--speed"));
  std::tie(rc, err) = run({out("absent.h5"), "--speed", "2", "--max"});
  REQUIRE(rc == 2);
  std::tie(rc, err) = run({out("absent.h5"), "--order", "sideways"});
  REQUIRE(rc == 2);
  REQUIRE_THAT(err, Catch::Contains("sideways"));
  std::ofstream(dir.path() / "bad.toml") << "[playback]\nspeed = 3\n";
  std::tie(rc, err) = run({out("absent.h5"), "--config", out("bad.toml")});
  REQUIRE(rc == 2);
  REQUIRE_THAT(err, Catch::Contains("bad.toml") && Catch::Contains("speed"));
  const auto dict = ingest::TelemetryDictionary::embedded_default();
  const StoredPass pass = make_pass(dir.path() / "pass.h5", dict);
  std::tie(rc, err) = run({pass.path.string(), "--from", "yesterday"});
  REQUIRE(rc == 2);
  REQUIRE_THAT(err, Catch::Contains("yesterday"));
  std::tie(rc, err) =
      run({pass.path.string(), "--from", "2030-01-01T00:00:00Z", "--to", "2029-01-01T00:00:00Z"});
  REQUIRE(rc == 2);
  REQUIRE_THAT(err, Catch::Contains("--from is after --to"));
}
