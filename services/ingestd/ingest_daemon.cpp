#include "ingest_daemon.hpp"

#include <condition_variable>
#include <deque>
#include <fstream>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include "aosat/dds/health.hpp"
#include "aosat/dds/pass_names.hpp"
#include "aosat/dds/telemetry_bridge.hpp"
#include "aosat/ingest/byte_source.hpp"
#include "aosat/ingest/receiver.hpp"
#include "aosat/products/raw_archive.hpp"

namespace aosat::ingestd {

namespace {
const char* kName = "ingestd";

std::int64_t now_tai_ns(std::int64_t tai_minus_utc_ns) {
  // 2000-01-01T12:00:00 as a Unix time is 946728000 s (J2000 epoch of every *_tai_ns).
  return dds::utc_now_ns() - 946'728'000LL * 1'000'000'000LL + tai_minus_utc_ns;
}

// Chunks read by a thread, so the main loop keeps beating, publishing statistics and noticing
// SIGTERM while the station is silent (a blocking read cannot be woken portably).
class Pump {
 public:
  explicit Pump(std::unique_ptr<ingest::ByteSource> src) : src_(std::move(src)) {
    thread_ = std::thread([this] { loop(); });
  }
  ~Pump() {
    // The reader may be blocked in read(): it is left to die with the process.
    thread_.detach();
  }
  // Waits up to timeout; returns false once the stream ended and everything was taken.
  bool take(std::vector<std::uint8_t>& out, std::chrono::milliseconds timeout) {
    std::unique_lock lk(mu_);
    cv_.wait_for(lk, timeout, [&] { return !queue_.empty() || ended_; });
    out.clear();
    while (!queue_.empty()) {
      out.insert(out.end(), queue_.front().begin(), queue_.front().end());
      queue_.pop_front();
    }
    return !(ended_ && out.empty());
  }
  std::string error() {
    std::lock_guard lk(mu_);
    return error_;
  }

 private:
  void loop() {
    std::vector<std::uint8_t> buf(64 * 1024);
    for (;;) {
      std::size_t n = 0;
      try {
        n = src_->read(buf);
      } catch (const std::exception& e) {
        std::lock_guard lk(mu_);
        error_ = e.what();
        n = 0;
      }
      std::lock_guard lk(mu_);
      if (n == 0) {
        ended_ = true;
        cv_.notify_all();
        return;
      }
      queue_.emplace_back(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n));
      cv_.notify_all();
    }
  }
  std::unique_ptr<ingest::ByteSource> src_;
  std::thread thread_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::vector<std::uint8_t>> queue_;
  bool ended_ = false;
  std::string error_;
};

// The pass this run handles when pass_id = "auto": the previous run's pass if it did not end (a
// crash or a stop mid-pass: resumed from its raw archive, as with a fixed pass id), else a new
// one numbered by the UTC second now (one more than the last id if that is not later, so two
// passes never share an id).
std::uint32_t choose_pass_id(const std::filesystem::path& state) {
  std::uint32_t last = 0;
  std::string how;
  if (!state.empty()) std::ifstream(state) >> last >> how;
  if (how == "open") return last;
  const auto now_s = static_cast<std::uint32_t>(dds::utc_now_ns() / 1'000'000'000LL);
  return now_s > last ? now_s : last + 1;
}

void write_pass_state(const std::filesystem::path& state, std::uint32_t pass_id, bool ended) {
  if (state.empty()) return;
  const auto tmp = state.string() + ".tmp";
  {
    std::ofstream out(tmp);
    out << pass_id << (ended ? " ended\n" : " open\n");
    if (!out) throw std::runtime_error("cannot write the pass state " + tmp);
  }
  std::filesystem::rename(tmp, state);  // whole or not at all: a crash never leaves half a line
}

std::vector<std::uint8_t> read_all(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

}  // namespace

Config Config::load(const std::filesystem::path& file) {
  const toml::table root = config::parse_file(file.string());
  const config::Table t(root, file.string());
  t.allow_only({"ingestd", "health", "dds"});
  const auto base = std::filesystem::absolute(file).parent_path();
  const auto resolve = [&](const std::string& s) -> std::string {
    if (s.empty() || std::filesystem::path(s).is_absolute()) return s;
    return (base / s).lexically_normal().string();
  };
  Config c;
  const config::Table d = t.sub("ingestd");
  d.allow_only({"source", "connect_timeout_s", "pass_id", "pass_name", "station", "raw_archive",
                "bit_rate_bps", "dictionary", "stats_period_ms", "exit_after_pass"});
  c.source = d.string_or("source", c.source);
  if (c.source.rfind("tcp://", 0) != 0) c.source = resolve(c.source);
  c.connect_timeout_s = d.number_in_or("connect_timeout_s", 0.1, 3600.0, c.connect_timeout_s);
  if (d.has("pass_id") && d.raw()["pass_id"].is_string()) {
    if (d.string("pass_id") != "auto") d.fail("pass_id", "must be \"auto\" or 0..4294967295");
    c.auto_pass_id = true;
  } else {
    const std::int64_t pid = d.integer_or("pass_id", 1);
    if (pid < 0 || pid > 0xFFFFFFFFll) d.fail("pass_id", "must be \"auto\" or 0..4294967295");
    c.pass_id = static_cast<std::uint32_t>(pid);
  }
  c.pass_name = d.string_or("pass_name", c.pass_name);
  c.station = d.string_or("station", c.station);
  c.raw_archive = resolve(d.string_or("raw_archive", ""));
  // ICD 1: 0.25 to 2 Mbit/s commandable.
  c.bit_rate_bps = d.number_in_or("bit_rate_bps", 2.5e5, 2.0e6, c.bit_rate_bps);
  c.dictionary = resolve(d.string_or("dictionary", ""));
  c.stats_period = std::chrono::milliseconds(
      static_cast<long>(d.number_in_or("stats_period_ms", 10.0, 60000.0, 1000.0)));
  c.exit_after_pass = d.boolean_or("exit_after_pass", false);
  if (auto h = t.sub_if("health")) {
    h->allow_only({"period_ms"});
    c.health_period = std::chrono::milliseconds(
        static_cast<long>(h->number_in_or("period_ms", 10.0, 60000.0, 1000.0)));
  }
  if (auto dd = t.sub_if("dds")) c.dds = dds::NodeConfig::from_table(*dd, base);
  if (c.auto_pass_id) {
    // Every pass its own name and raw archive: one name for all would resume the last pass.
    if (!dds::names_pass(c.pass_name))
      d.fail("pass_name", "must contain {pass_id} when pass_id = \"auto\"");
    if (!c.raw_archive.empty() && !dds::names_pass(c.raw_archive))
      d.fail("raw_archive", "must contain {pass_id} when pass_id = \"auto\"");
    if (dds::names_pass(std::filesystem::path(c.raw_archive).parent_path().string()))
      d.fail("raw_archive", "{pass_id} may name the file only, not its folder");
  }
  return c;
}

std::filesystem::path Config::pass_state() const {
  if (raw_archive.empty()) return {};
  return std::filesystem::path(raw_archive).parent_path() / "ingestd.pass";
}

int run(const Config& configured, const std::atomic<bool>& stop) {
  // The pass of this run, and its names with "{pass_id}" expanded.
  Config cfg = configured;
  if (cfg.auto_pass_id) {
    if (!cfg.raw_archive.empty())
      std::filesystem::create_directories(std::filesystem::path(cfg.raw_archive).parent_path());
    cfg.pass_id = choose_pass_id(cfg.pass_state());
    write_pass_state(cfg.pass_state(), cfg.pass_id, false);
  }
  cfg.pass_name = dds::for_pass(cfg.pass_name, cfg.pass_id);
  cfg.raw_archive = dds::for_pass(cfg.raw_archive, cfg.pass_id);
  const auto dictionary = cfg.dictionary.empty()
                              ? ingest::TelemetryDictionary::embedded_default()
                              : ingest::TelemetryDictionary::load(cfg.dictionary);
  const std::int64_t tai_minus_utc_ns = dictionary.time_settings().tai_minus_utc_ns;
  dds::Node node(cfg.dds);
  dds::HealthPublisher health(node, kName, cfg.health_period);
  dds::TelemetryPublisher publisher(node, dictionary, cfg.pass_id);
  // A reader that does not keep up (a restarted archiver catching up on the pass from the
  // writers' history) blocks a write past its max_blocking_ms: write it again rather than drop
  // it, which every reader would miss. The bytes are in the raw archive already and the link is
  // read into memory by the Pump thread meanwhile; SIGTERM gives up (then counted as dropped).
  publisher.set_stall_handler([&] {
    health.set_state(aosat_topics_DEGRADED);
    health.set_counter("write_stalls", publisher.write_stalls());
    health.event("DDS write blocked (a reader is not keeping up): writing it again (" +
                 std::to_string(publisher.write_stalls()) + " stalls so far)");
    health.tick(true);
    return !stop.load();
  });
  health.event("up: pass " + std::to_string(cfg.pass_id) + " (" + cfg.pass_name +
               (cfg.auto_pass_id ? ", pass_id auto" : "") + "), source " + cfg.source +
               ", domain " + std::to_string(cfg.dds.domain_id) +
               (cfg.dds.security.enabled ? ", DDS Security on" : ""));

  // Resume: what the raw archive of this pass already holds is decoded and published again.
  std::vector<std::uint8_t> previous;
  std::optional<products::RawArchiveMeta> old_meta;
  std::uint32_t restarts = 0;
  if (!cfg.raw_archive.empty() && std::filesystem::exists(cfg.raw_archive)) {
    old_meta = products::RawArchive::read_meta(cfg.raw_archive);
    if (old_meta && old_meta->pass_id == cfg.pass_name) {
      previous = read_all(cfg.raw_archive);
      const auto counter = cfg.raw_archive + ".restarts";
      std::ifstream(counter) >> restarts;
      ++restarts;
      std::ofstream(counter) << restarts;
    } else {
      old_meta.reset();
    }
  }
  products::RawArchiveMeta meta;
  meta.t_start_tai_ns = old_meta ? old_meta->t_start_tai_ns : now_tai_ns(tai_minus_utc_ns);
  meta.bit_rate_bps = cfg.bit_rate_bps;
  meta.station = cfg.station;
  meta.pass_id = cfg.pass_name;
  meta.source = cfg.source;
  std::optional<products::RawArchive> raw;
  if (!cfg.raw_archive.empty()) {
    std::filesystem::create_directories(std::filesystem::path(cfg.raw_archive).parent_path());
    raw.emplace(cfg.raw_archive, meta);  // truncates: the previous bytes are appended again
  }

  ingest::LinkDecoderConfig link;
  link.clock.t_start_tai_ns = meta.t_start_tai_ns;
  link.clock.bit_rate_bps = meta.bit_rate_bps;
  ingest::Receiver receiver(link, dictionary, publisher);
  auto last_stats = std::chrono::steady_clock::now();
  const auto publish_status = [&](bool complete) {
    const auto s = receiver.stats();
    publisher.publish_stats(s, complete, restarts);
    health.set_counter("bytes_in", s.bytes_in);
    health.set_counter("frames_ok", s.frames_ok);
    health.set_counter("packets_ok", s.packets_ok);
    health.set_counter("samples_published", publisher.samples_published());
    health.set_counter("images_published", publisher.images_published());
    health.set_counter("write_timeouts", publisher.write_timeouts());
    health.set_counter("write_stalls", publisher.write_stalls());
    std::uint64_t rejected = 0;
    for (auto r : s.rejected) rejected += r;
    health.set_counter("rejected", rejected);
    health.set_counter("restarts", restarts);
    last_stats = std::chrono::steady_clock::now();
  };
  if (!previous.empty()) {
    health.event("resuming pass " + cfg.pass_name + " (restart " + std::to_string(restarts) +
                 "): republishing " + std::to_string(previous.size()) +
                 " bytes from the raw archive");
    raw->append(previous);
    raw->sync();
    receiver.push(previous);
    publish_status(false);
  }
  health.set_state(aosat_topics_RUNNING);
  health.tick(true);

  std::unique_ptr<ingest::ByteSource> source;
  try {
    source = ingest::open_byte_source(
        cfg.source, std::chrono::milliseconds(static_cast<long>(cfg.connect_timeout_s * 1000.0)));
  } catch (const std::exception& e) {
    health.set_state(aosat_topics_DEGRADED);
    health.event(std::string("cannot open source: ") + e.what());
    health.tick(true);
    return 1;
  }
  health.event("connected to " + source->describe());
  Pump pump(std::move(source));
  std::vector<std::uint8_t> chunk;
  std::uint64_t timeouts_logged = 0, stalls_seen = 0;
  bool ended = false;
  while (!stop.load()) {
    if (!ended && !pump.take(chunk, std::chrono::milliseconds(100))) {
      ended = true;
      receiver.finish();
      if (raw) raw->sync();
      publish_status(true);
      // The next run starts a new pass (pass_id = "auto"): this one is whole in its raw archive.
      if (cfg.auto_pass_id) write_pass_state(cfg.pass_state(), cfg.pass_id, true);
      const auto err = pump.error();
      health.event("pass " + cfg.pass_name +
                   " complete: " + std::to_string(receiver.stats().bytes_in) + " bytes, " +
                   std::to_string(publisher.samples_published()) + " samples, " +
                   std::to_string(publisher.images_published()) + " images published" +
                   (err.empty() ? "" : " (stream ended on error: " + err + ")"));
      health.tick(true);
      if (cfg.exit_after_pass) break;
    }
    if (ended) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (!chunk.empty()) {
      if (raw) raw->append(chunk);
      receiver.push(chunk);
      chunk.clear();
    }
    if (publisher.write_stalls() > stalls_seen && publisher.write_timeouts() == timeouts_logged) {
      stalls_seen = publisher.write_stalls();
      health.set_state(aosat_topics_RUNNING);
      health.event("DDS writes flow again after " + std::to_string(stalls_seen) +
                   " stalls; nothing dropped");
    }
    if (publisher.write_timeouts() > timeouts_logged) {
      timeouts_logged = publisher.write_timeouts();
      health.set_state(aosat_topics_DEGRADED);
      health.event("DDS write timed out (a reader is not keeping up): " +
                   std::to_string(timeouts_logged) + " samples not published");
    }
    if (!ended && std::chrono::steady_clock::now() - last_stats >= cfg.stats_period) {
      if (raw) raw->sync();
      publish_status(false);
    }
    health.tick();
  }
  if (stop.load()) {
    health.set_state(aosat_topics_STOPPING);
    if (raw) raw->sync();
    if (!ended) publish_status(false);
    health.event("SIGTERM: stopping (raw archive synced, " +
                 std::to_string(publisher.samples_published()) + " samples published)");
    health.tick(true);
  }
  return 0;
}

}  // namespace aosat::ingestd
