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
#include "aosat/dds/reconstruct_bridge.hpp"
#include "aosat/dds/telemetry_bridge.hpp"
#include "aosat/playback/pass_playback.hpp"
#include "aosat/products/anomalies.hpp"
#include "aosat/products/pass_product.hpp"
#include "aosat/products/pass_reader.hpp"
#include "aosat/products/reconstruct_product.hpp"
#include "aosat/products/twin_match.hpp"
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
  // As aosat ingest writes it: the image header's ranges on the image tables.
  products::PassProduct p(path, {"AOSAT-TEST-PLAYBACK", "lab", "test", "embedded", 37},
                          dict.streams(), dict.image_header()->fields);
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
    // Wall time is read at the first and last arrival in this polling thread, so one scheduling
    // delay of that thread (tens of ms on two cores shared with a twin test under ctest -j) is in
    // the figure: 5 % is held where the expected wall time is long enough (>= 1.5 s) for that to
    // stay well inside it; the 0.5 s case checks order and span only.
    const double expected_wall_s = span_s / c.speed;
    if (!under_sanitizer() && expected_wall_s >= 1.5)
      REQUIRE(std::abs(wall_s - expected_wall_s) <= 0.05 * expected_wall_s);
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

// ---- stored results of the later stages (reconstruct, twin, checks) ----

namespace {

constexpr std::int64_t kSecond = 1'000'000'000LL;

// Reconstruct, twin and check results of the test pass, stored as the stages store them.
struct StoredResultsFixture {
  products::ReconstructTables tables;
  products::TwinRun twin;
  std::vector<products::Anomaly> anomalies;
};

StoredResultsFixture add_results(const fs::path& path) {
  StoredResultsFixture f;
  f.tables.software = "test";
  f.tables.spin_state = "smoothed";
  products::SpinTable s;
  for (int i = 0; i < 60; ++i) {  // 2 Hz over the 30 s pass
    s.time_tai_ns.push_back(kT0 + kSecond / 4 + i * kSecond / 2);
    const double w = 0.5 + 0.001 * i;
    for (double v : {0.001 * i, -0.002 * i, w}) s.omega_BN_B.push_back(v);
    for (double v : {1e-4, 2e-4, 3e-4 + 1e-6 * i}) s.omega_BN_B_sigma.push_back(v);
    for (double v : {0.0, 0.0, 0.001}) s.omega_dot_BN_B.push_back(v);
    for (double v : {1e-5, 1e-5, 1e-5}) s.omega_dot_BN_B_sigma.push_back(v);
    const double half = 0.5 * w * 0.5 * i;
    for (double v : {0.0, 0.0, std::sin(half), std::cos(half)}) s.q_BN.push_back(v);
    for (double v : {1e-3, 1e-3, 1e-3}) s.attitude_sigma.push_back(v);
    for (double v : {0.0, 0.0, -0.16 * w * w}) s.floor_acceleration_B.push_back(v);
    s.floor_acceleration_sigma.push_back(1e-4);
  }
  for (int k = 0; k < 2; ++k) {
    s.gyro_bias[k].assign(3 * s.time_tai_ns.size(), 1e-5 * (k + 1));
    s.gyro_bias_sigma[k].assign(3 * s.time_tai_ns.size(), 1e-6);
  }
  s.sample_counts = {3000, 3000, 0, 1, 300, 0};
  s.model = "test spin model";
  f.tables.spin = s;
  products::CameraTables cam;
  cam.camera = 2;
  // Three tracks of four points each (one point per image, 1 s apart), rows interleaved.
  for (int frame = 0; frame < 4; ++frame)
    for (int id = 0; id < 3; ++id) {
      cam.track_time_tai_ns.push_back(kT0 + (3 + 5 * id + frame) * kSecond);
      cam.track_id.push_back(id + 1);
      cam.track_pixel.push_back(100.0 + 10 * frame + id);
      cam.track_pixel.push_back(200.0 - 5 * frame - id);
      cam.track_radius.push_back(3.0);
      for (double v : {0.01 * id, 0.002 * frame, -0.1}) cam.track_r_B.push_back(v);
    }
  // Laser 1 (s = y) evenly sampled; laser 2 (s = x) unevenly, so it is resampled.
  products::ProfilePoints p1{7, 1, kT0 + 14 * kSecond, {}};
  for (int i = 0; i < 5; ++i)
    for (double v : {0.0, -0.04 + 0.02 * i, -0.12 + 0.001 * i * i}) p1.points_B_m.push_back(v);
  products::ProfilePoints p2{9, 2, kT0 + 18 * kSecond, {}};
  for (double x : {-0.03, -0.02, 0.01, 0.03})
    for (double v : {x, 0.0, -0.11 + 0.1 * x}) p2.points_B_m.push_back(v);
  cam.profiles = {p1, p2};
  for (const auto& p : cam.profiles) {
    cam.bed_time_tai_ns.push_back(p.time_tai_ns);
    cam.bed_height_z_B.push_back(-0.12);
    cam.bed_laser.push_back(p.laser);
    cam.bed_image_no.push_back(p.image_no);
  }
  f.tables.cameras.push_back(cam);
  products::write_reconstruct(path, f.tables);

  f.twin.experiment_id = 3;
  f.twin.experiment_kind = 2;
  f.twin.run_name = "default";
  f.twin.start_tai_ns = kT0 + 10 * kSecond;
  f.twin.stop_tai_ns = kT0 + 20 * kSecond;
  f.twin.preset = "fast";
  f.twin.wall_time_s = 12.5;
  products::MatchedSeries force;
  force.name = "pen_force";
  force.unit = "N";
  for (int i = 0; i < 10; ++i) {
    force.t_tai_ns.push_back(kT0 + 10 * kSecond + i * kSecond);
    force.observed.push_back(0.1 * i);
    force.observed_sigma.push_back(0.03);
    force.twin.push_back(0.1 * i + 0.02);
    force.twin_scatter.push_back(0.04);
  }
  products::MatchedSeries taxels;
  taxels.name = "taxel_normal_force";
  taxels.unit = "N";
  taxels.channels = 2;
  taxels.channel_names = {"wall+X/0", "wall+X/1"};
  for (int i = 0; i < 4; ++i) {
    taxels.t_tai_ns.push_back(kT0 + 12 * kSecond + i * kSecond);
    for (int ch = 0; ch < 2; ++ch) {
      taxels.observed.push_back(0.01 * i + ch);
      taxels.observed_sigma.push_back(0.001);
      taxels.twin.push_back(0.01 * i + ch + 0.005);
    }
  }
  f.twin.series = {force, taxels};
  products::write_twin_run(path, f.twin);

  products::Anomaly a;
  a.id = "AOSAT-TEST-PLAYBACK-1";
  a.rule = "hk_temp_limits";
  a.kind = "limit";
  a.severity = "critical";
  a.stream = "HK";
  a.field = "temp_c[4]";
  a.start_tai_ns = kT0 + 4 * kSecond;
  a.stop_tai_ns = kT0 + 6 * kSecond;
  a.samples = 3;
  a.value = 71.5;
  a.limit = 60.0;
  a.unit = "degC";
  a.message = "avionics temperature above 60 degC";
  f.anomalies.push_back(a);
  a.id = "AOSAT-TEST-PLAYBACK-2";
  a.severity = "warning";
  a.start_tai_ns = a.stop_tai_ns = kT0 + 22 * kSecond;
  a.samples = 1;
  a.value = 61.0;
  f.anomalies.push_back(a);
  products::write_anomalies(path, f.anomalies, {"embedded", "test", {}});
  return f;
}

// Every sample of the later stages' topics that a playback of one pass id published.
struct ResultReaders {
  std::uint32_t pass_id;
  dds::Topic<aosat_topics_SpinState> spin_t;
  dds::Reader<aosat_topics_SpinState> spin_r;
  dds::Topic<aosat_topics_GrainTrack> track_t;
  dds::Reader<aosat_topics_GrainTrack> track_r;
  dds::Topic<aosat_topics_BedProfile> bed_t;
  dds::Reader<aosat_topics_BedProfile> bed_r;
  dds::Topic<aosat_topics_TwinObservable> obs_t;
  dds::Reader<aosat_topics_TwinObservable> obs_r;
  dds::Topic<aosat_topics_TwinRunStatus> run_t;
  dds::Reader<aosat_topics_TwinRunStatus> run_r;
  dds::Topic<aosat_topics_Anomaly> anomaly_t;
  dds::Reader<aosat_topics_Anomaly> anomaly_r;
  dds::ReconstructSubscriber reconstruction;

  struct Got {
    std::vector<aosat_topics_SpinState> spin;
    std::vector<Clock::time_point> spin_at;
    struct Track {
      std::uint8_t camera;
      std::uint32_t id;
      std::vector<aosat_topics_TrackPoint> points;
    };
    std::vector<Track> tracks;
    struct Bed {
      aosat_topics_BedProfile head;
      std::vector<float> h;
    };
    std::vector<Bed> beds;
    std::vector<aosat_topics_TwinObservable> observables;
    std::vector<aosat_topics_TwinRunStatus> runs;
    std::vector<aosat_topics_Anomaly> anomalies;
    std::vector<dds::PassResult> reconstructions;
    std::size_t not_flagged_replay = 0;
  } got;

  ResultReaders(const dds::Node& n, std::uint32_t id)
      : pass_id(id),
        spin_t(n.topic<aosat_topics_SpinState>(dds::topic::kSpinState)),
        spin_r(n.reader(spin_t)),
        track_t(n.topic<aosat_topics_GrainTrack>(dds::topic::kGrainTrack)),
        track_r(n.reader(track_t)),
        bed_t(n.topic<aosat_topics_BedProfile>(dds::topic::kBedProfile)),
        bed_r(n.reader(bed_t)),
        obs_t(n.topic<aosat_topics_TwinObservable>(dds::topic::kTwinObservable)),
        obs_r(n.reader(obs_t)),
        run_t(n.topic<aosat_topics_TwinRunStatus>(dds::topic::kTwinRunStatus)),
        run_r(n.reader(run_t)),
        anomaly_t(n.topic<aosat_topics_Anomaly>(dds::topic::kAnomaly)),
        anomaly_r(n.reader(anomaly_t)),
        reconstruction(n) {}

  // Samples of this playback's pass id; those without the replay flag are counted as wrong.
  template <class T>
  bool ours(const T& s) {
    if (s.pass_id != pass_id) return false;
    if (!s.replay) ++got.not_flagged_replay;
    return s.replay;
  }
  void poll() {
    spin_r.take_each([&](const aosat_topics_SpinState& s, const dds_sample_info_t&) {
      if (!ours(s)) return;
      got.spin.push_back(s);
      got.spin_at.push_back(Clock::now());
    });
    track_r.take_each([&](const aosat_topics_GrainTrack& s, const dds_sample_info_t&) {
      if (!ours(s)) return;
      got.tracks.push_back(
          {s.camera, s.track_id, {s.points._buffer, s.points._buffer + s.points._length}});
    });
    bed_r.take_each([&](const aosat_topics_BedProfile& s, const dds_sample_info_t&) {
      if (!ours(s)) return;
      got.beds.push_back({s, {s.height_m._buffer, s.height_m._buffer + s.height_m._length}});
    });
    obs_r.take_each([&](const aosat_topics_TwinObservable& s, const dds_sample_info_t&) {
      if (ours(s)) got.observables.push_back(s);
    });
    run_r.take_each([&](const aosat_topics_TwinRunStatus& s, const dds_sample_info_t&) {
      if (ours(s)) got.runs.push_back(s);
    });
    anomaly_r.take_each([&](const aosat_topics_Anomaly& s, const dds_sample_info_t&) {
      if (ours(s)) got.anomalies.push_back(s);
    });
    for (auto& r : reconstruction.take(std::chrono::milliseconds(0)))
      if (r.pass_id == pass_id && r.replay) got.reconstructions.push_back(std::move(r));
  }
};

}  // namespace

TEST_CASE("stored reconstruct, twin and check results are replayed on their topics, flagged replay",
          "[playback][results]") {
  aosat::testing::TempDir dir("playback");
  const auto dict = ingest::TelemetryDictionary::embedded_default();
  const StoredPass pass = make_pass(dir.path() / "pass.h5", dict);
  const StoredResultsFixture stored = add_results(pass.path);
  dds::Node node(dds::test::loopback_config());
  playback::Options o;
  o.speed = 0.0;
  o.pass_id = 0x80000500;
  ResultReaders readers(node, o.pass_id);
  Running run(node, dict, pass.path, o);
  std::size_t telemetry = pass.images;
  for (const auto& [_, n] : pass.samples_per_stream) telemetry += n;
  // 60 spin rows, 3 tracks, 2 profiles, 10 + 4 x 2 observables, 1 run end, 2 anomalies.
  REQUIRE(run.pb.records() == telemetry + 60 + 3 + 2 + 18 + 1 + 2);
  std::this_thread::sleep_for(300ms);  // discovery
  run.start();
  auto& got = readers.got;
  const auto done = [&] {
    return got.spin.size() >= 60 && got.tracks.size() >= 3 && got.beds.size() >= 2 &&
           got.observables.size() >= 18 && got.runs.size() >= 1 && got.anomalies.size() >= 2 &&
           !got.reconstructions.empty();
  };
  const auto end = Clock::now() + 20s;
  while (!done() && Clock::now() < end) {
    readers.poll();
    std::this_thread::sleep_for(10ms);
  }
  run.join();
  std::this_thread::sleep_for(200ms);
  readers.poll();  // a duplicate would show now
  REQUIRE(got.not_flagged_replay == 0);

  // Spin: every smoothed row once, in TAI order, values as stored.
  const auto& s = *stored.tables.spin;
  REQUIRE(got.spin.size() == 60);
  for (std::size_t i = 0; i < got.spin.size(); ++i) {
    REQUIRE(got.spin[i].t_tai_ns == s.time_tai_ns[i]);
    REQUIRE(got.spin[i].omega_BN_B_rad_s[2] == s.omega_BN_B[3 * i + 2]);
    REQUIRE(got.spin[i].q_BN[3] == s.q_BN[4 * i + 3]);
    REQUIRE(got.spin[i].sigma_omega_rad_s[2] == s.omega_BN_B_sigma[3 * i + 2]);
    REQUIRE(got.spin[i].g_floor_m_s2 == Approx(0.16 * std::pow(0.5 + 0.001 * i, 2)));
  }
  // Tracks: one per id with its points in stored order.
  REQUIRE(got.tracks.size() == 3);
  const auto& cam = stored.tables.cameras[0];
  for (const auto& t : got.tracks) {
    REQUIRE(t.camera == 2);
    REQUIRE(t.points.size() == 4);
    for (std::size_t k = 0; k < 4; ++k) {
      const std::size_t row = k * 3 + (t.id - 1);
      REQUIRE(t.points[k].t_tai_ns == cam.track_time_tai_ns[row]);
      REQUIRE(t.points[k].u_px == static_cast<float>(cam.track_pixel[2 * row]));
      REQUIRE(t.points[k].v_px == static_cast<float>(cam.track_pixel[2 * row + 1]));
      REQUIRE(t.points[k].r_B_m[1] == static_cast<float>(cam.track_r_B[3 * row + 1]));
    }
  }
  // Bed profiles: uniform grid between the first and last point; heights equal at the points.
  REQUIRE(got.beds.size() == 2);
  const auto& b1 = got.beds[0];
  REQUIRE(b1.head.laser == 1);
  REQUIRE(b1.head.image_no == 7);
  REQUIRE(b1.head.t_tai_ns == kT0 + 14 * kSecond);
  REQUIRE(b1.head.s0_m == Approx(-0.04));
  REQUIRE(b1.head.ds_m == Approx(0.02));
  REQUIRE(b1.h.size() == 5);
  for (int i = 0; i < 5; ++i) REQUIRE(b1.h[i] == Approx(-0.12 + 0.001 * i * i));
  const auto& b2 = got.beds[1];
  REQUIRE(b2.head.laser == 2);
  REQUIRE(b2.head.s0_m == Approx(-0.03));
  REQUIRE(b2.head.ds_m == Approx(0.02));  // (0.03 - -0.03) / 3
  REQUIRE(b2.h.size() == 4);
  for (int i = 0; i < 4; ++i) {
    const double x = -0.03 + 0.02 * i;
    REQUIRE(b2.h[i] == Approx(-0.11 + 0.1 * x).margin(1e-6));  // z linear in x: exact
  }
  // Twin: every (time, channel) as observed / twin / sigma, then the run's end.
  REQUIRE(got.observables.size() == 18);
  std::size_t forces = 0, taxel0 = 0;
  for (const auto& ob : got.observables) {
    const std::string name = ob.name;
    if (name == "pen_force") {
      const std::size_t i = forces++;
      REQUIRE(ob.t_tai_ns == kT0 + (10 + static_cast<std::int64_t>(i)) * kSecond);
      REQUIRE(ob.observed == Approx(0.1 * i));
      REQUIRE(ob.twin == Approx(0.1 * i + 0.02));
      REQUIRE(ob.sigma == Approx(0.05));  // 0.03 and 0.04 in quadrature
      REQUIRE(std::string(ob.unit) == "N");
    } else if (name == "taxel_normal_force[wall+X/0]") {
      ++taxel0;
      REQUIRE(ob.twin - ob.observed == Approx(0.005));
    } else {
      REQUIRE(name == "taxel_normal_force[wall+X/1]");
      REQUIRE(ob.observed >= 1.0);
    }
  }
  REQUIRE(forces == 10);
  REQUIRE(taxel0 == 4);
  REQUIRE(got.runs.size() == 1);
  REQUIRE(got.runs[0].experiment_id == 3);
  REQUIRE(got.runs[0].observables == 18);
  REQUIRE(std::string(got.runs[0].pass_name) == "AOSAT-TEST-PLAYBACK");
  REQUIRE(got.runs[0].rms_residual == Approx(0.02));
  REQUIRE(got.runs[0].chi2_per_dof == Approx(0.16));  // (0.02 / 0.05)^2
  // Anomalies: the final ones, ids as stored.
  REQUIRE(got.anomalies.size() == 2);
  REQUIRE(std::string(got.anomalies[0].id) == "AOSAT-TEST-PLAYBACK-1");
  REQUIRE(got.anomalies[0].severity == aosat_topics_ALARM);
  REQUIRE(got.anomalies[0].value == 71.5);
  REQUIRE(got.anomalies[0].stop_tai_ns == kT0 + 6 * kSecond);
  REQUIRE_FALSE(got.anomalies[0].provisional);
  REQUIRE(std::string(got.anomalies[1].id) == "AOSAT-TEST-PLAYBACK-2");
  // The whole reconstruction once, at the end of the range, tables exact.
  REQUIRE(got.reconstructions.size() == 1);
  const auto& rec = got.reconstructions[0];
  REQUIRE(rec.product_pass == "AOSAT-TEST-PLAYBACK");
  REQUIRE(rec.tables.spin);
  REQUIRE(rec.tables.spin->time_tai_ns == s.time_tai_ns);
  REQUIRE(rec.tables.spin->q_BN == s.q_BN);
  REQUIRE(rec.tables.spin->sample_counts == s.sample_counts);
  REQUIRE(rec.tables.cameras.size() == 1);
  REQUIRE(rec.tables.cameras[0].track_pixel == cam.track_pixel);
  REQUIRE(rec.tables.cameras[0].profiles.size() == 2);
  REQUIRE(rec.tables.cameras[0].profiles[1].points_B_m == cam.profiles[1].points_B_m);
}

TEST_CASE("stored results are paced on the replay clock at their TAI times",
          "[playback][results]") {
  aosat::testing::TempDir dir("playback");
  const auto dict = ingest::TelemetryDictionary::embedded_default();
  const StoredPass pass = make_pass(dir.path() / "pass.h5", dict);
  const StoredResultsFixture stored = add_results(pass.path);
  dds::Node node(dds::test::loopback_config());
  playback::Options o;
  o.speed = 10.0;
  o.from_ns = kT0 + 5 * kSecond;
  o.to_ns = kT0 + 25 * kSecond;
  o.pass_id = 0x80000600;
  ResultReaders readers(node, o.pass_id);
  Running run(node, dict, pass.path, o);
  std::this_thread::sleep_for(300ms);
  run.start();
  const auto end = Clock::now() + 10s;
  while (readers.got.spin.size() < 40 && Clock::now() < end) {
    readers.poll();
    std::this_thread::sleep_for(2ms);
  }
  run.join();
  readers.poll();
  const auto& got = readers.got;
  // Rows at 5.25 .. 24.75 s: 40 of them; the anomaly over at 6 s and the one at 22 s.
  REQUIRE(got.spin.size() == 40);
  REQUIRE(got.spin.front().t_tai_ns == kT0 + 5 * kSecond + kSecond / 4);
  REQUIRE(got.anomalies.size() == 2);
  const double span_s =
      static_cast<double>(got.spin.back().t_tai_ns - got.spin.front().t_tai_ns) * 1e-9;
  const double wall_s =
      std::chrono::duration<double>(got.spin_at.back() - got.spin_at.front()).count();
  INFO("spin span " << span_s << " s on the pass clock, " << wall_s << " s wall at 10x");
  if (!under_sanitizer()) REQUIRE(std::abs(wall_s - span_s / 10.0) <= 0.05 * span_s / 10.0);
}

TEST_CASE("a range command re-selects what is played; a range holding nothing is refused",
          "[playback][results]") {
  aosat::testing::TempDir dir("playback");
  const auto dict = ingest::TelemetryDictionary::embedded_default();
  const StoredPass pass = make_pass(dir.path() / "pass.h5", dict);
  add_results(pass.path);
  dds::Node node(dds::test::loopback_config());
  dds::TelemetrySubscriber sub(node, dict);
  playback::Options o;
  o.speed = 0.0;
  o.step = true;  // paused: nothing goes out before the range is set
  o.pass_id = 0x80000700;
  o.status_period = 50ms;
  Delivered d;
  auto h = d.handlers(o.pass_id);
  ResultReaders readers(node, o.pass_id);
  playback::PlaybackRemote remote(node, o.pass_id);
  Running run(node, dict, pass.path, o);
  const std::size_t whole = run.pb.records();
  const std::int64_t first = run.pb.first_ns();
  run.start();
  const auto until = Clock::now() + 5s;
  while (!remote.playback_matched() && Clock::now() < until) std::this_thread::sleep_for(10ms);
  REQUIRE(remote.playback_matched());
  const auto applied = [&](std::uint64_t id) {
    return remote.wait_for(
        [id](const aosat_topics_ReplayStatus& s) { return s.last_command_id >= id; }, 5s);
  };
  // from > to, and a range after the pass's end: refused, the whole pass stays selected.
  for (auto [from, to] : {std::pair{kT0 + 12 * kSecond, kT0 + 10 * kSecond},
                          std::pair{kT0 + 100 * kSecond, kT0 + 200 * kSecond}}) {
    const auto st = applied(remote.send(aosat_topics_PLAYBACK_RANGE, from, 0.0, to));
    REQUIRE(st);
    REQUIRE(st->total == whole);
    REQUIRE(st->from_ns == first);
  }
  // [10 s, 12 s]: exactly the records of that range, from its start, then finished.
  const std::int64_t from = kT0 + 10 * kSecond, to = kT0 + 12 * kSecond;
  auto st = applied(remote.send(aosat_topics_PLAYBACK_RANGE, from, 0.0, to));
  REQUIRE(st);
  REQUIRE(st->state == aosat_topics_PLAYBACK_PAUSED);
  REQUIRE(st->from_ns >= from);
  REQUIRE(st->to_ns <= to);
  REQUIRE(st->cursor_ns == st->from_ns);
  const auto expected = expected_order(pass.path, dict, o.order, from, to);
  std::size_t want = 0;
  for (const auto& [_, v] : expected) want += v.size();
  // Images at 1, 3, .. s: 11 s; spin rows at 10.25 .. 11.75 s: 4; observables: pen_force at 10,
  // 11, 12 s and two taxels at 12 s; the track of id 2 ends at 11 s.
  const std::size_t images = 1, spin = 4, observables = 5, tracks = 1;
  REQUIRE(st->total == want + images + spin + observables + tracks);
  REQUIRE(applied(remote.send(aosat_topics_PLAYBACK_RESUME)));
  REQUIRE(remote.wait_for(
      [](const aosat_topics_ReplayStatus& s) { return s.state == aosat_topics_PLAYBACK_FINISHED; },
      10s));
  const auto end = Clock::now() + 2s;
  while (Clock::now() < end && !(d.samples() >= want && readers.got.spin.size() >= spin)) {
    sub.poll(h, 10ms);
    readers.poll();
  }
  sub.poll(h, 200ms);
  readers.poll();
  REQUIRE(got_order(d) == expected);
  REQUIRE(d.images.size() == images);
  REQUIRE(readers.got.spin.size() == spin);
  REQUIRE(readers.got.observables.size() == observables);
  REQUIRE(readers.got.tracks.size() == tracks);
  REQUIRE(readers.got.anomalies.empty());
  remote.send(aosat_topics_PLAYBACK_STOP);
  run.join();
}
