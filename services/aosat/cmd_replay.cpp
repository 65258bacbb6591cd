// `aosat replay PASS.h5 ...`: a stored pass republished on DDS (services/playback,
// docs/dds.md "Playback"), and `aosat replay --send CMD` to steer a running one.
#include <csignal>
#include <iostream>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "aosat/common/toml_config.hpp"
#include "aosat/playback/pass_playback.hpp"
#include "aosat/products/time_format.hpp"
#include "cli_util.hpp"
#include "commands.hpp"

namespace aosat::cli {
namespace {

constexpr const char* kCmd = "replay";

const char* kUsage =
    R"(usage: aosat replay PASS.h5 [--from T] [--to T] [--speed X | --max] [--step] [--loop]
                    [--order generation|arrival] [--pass-id N] [--no-results] [--config FILE]
       aosat replay --send pause|resume|step|stop|seek T|speed X|range T1 T2 --pass-id N
                    [--config FILE]

Republishes a stored pass product on DDS as aosat-ingestd published it live: the same topics and
QoS classes, every sample and image, the time correlation and the decode statistics (with
pass_complete at the end of the range), flagged replay and under a pass id of its own, so an
archiver configured for a live pass never takes it (configs/archiverd.toml: pass_id, replay).
Paced at X times the pass's own clock: generation time (TAI) or arrival time (ERT). Pause,
resume, seek, step, speed and range come in on aosat_gs_REPLAY_CONTROL, the cursor goes out on
aosat_gs_REPLAY_STATUS (docs/dds.md). The results later stages stored in the product (the
reconstruction, twin runs, anomalies) go out with it on their own topics at their TAI times
(docs/console.md "Replay"). Ctrl-C or SIGTERM stops it cleanly.

options:
  --from T, --to T   range on the chosen clock, inclusive: TAI ns since J2000 (an integer) or
                     UTC ISO-8601 (2027-03-14T10:15:02.25Z)
  --speed X          X times the pass's clock (default 1)
  --max              as fast as the readers take it
  --step             start paused; each 'step' command delivers one record
  --no-results       telemetry only: not the stored reconstruction, twin runs and anomalies
                     (when live daemons recompute them from the replay)
  --loop             play the range again and again until stopped
  --order O          generation (TAI, default) or arrival (ERT)
  --pass-id N        DDS pass id of the replay (default: derived from the product's pass id,
                     with the top bit set, so never a live pass's id)
  --config FILE      [playback] dictionary, ack_timeout_s, status_period_ms and a [dds] table
                     as the daemons have (configs/playback.toml); default: embedded dictionary,
                     Cyclone's own default domain
  --send CMD [ARG..] send one command to the replay with --pass-id and print its status
  -h, --help         this text

exit status: 0 ok, 1 failure (unreadable product, DDS error, data a reader never took),
             2 bad usage or configuration
)";

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) {
  g_stop.store(true);  // only an atomic store: signal-safe
}

struct Settings {
  std::string dictionary;
  std::chrono::milliseconds ack_timeout{30000};
  std::chrono::milliseconds status_period{200};
  dds::NodeConfig dds;
};

Settings load_settings(const std::optional<std::string>& file) {
  Settings s;
  if (!file) return s;
  const toml::table root = config::parse_file(*file);
  const config::Table t(root, *file);
  t.allow_only({"playback", "dds"});
  const auto base = std::filesystem::absolute(*file).parent_path();
  if (auto p = t.sub_if("playback")) {
    p->allow_only({"dictionary", "ack_timeout_s", "status_period_ms"});
    const std::string d = p->string_or("dictionary", "");
    s.dictionary = d.empty() || std::filesystem::path(d).is_absolute()
                       ? d
                       : (base / d).lexically_normal().string();
    s.ack_timeout = std::chrono::milliseconds(
        static_cast<long>(p->number_in_or("ack_timeout_s", 0.0, 3600.0, 30.0) * 1000.0));
    s.status_period = std::chrono::milliseconds(
        static_cast<long>(p->number_in_or("status_period_ms", 10.0, 10000.0, 200.0)));
  }
  if (auto d = t.sub_if("dds")) s.dds = dds::NodeConfig::from_table(*d, base);
  return s;
}

// TAI ns as an integer, or UTC ISO-8601 text.
std::optional<std::int64_t> parse_time(const std::string& text, std::int64_t tai_minus_utc_s) {
  if (auto v = parse_int(text)) return v;
  try {
    return products::utc_iso_to_tai_ns(text, tai_minus_utc_s);
  } catch (const std::invalid_argument&) {
    return std::nullopt;
  }
}

const char* state_name(aosat_topics_PlaybackState s) {
  switch (s) {
    case aosat_topics_PLAYBACK_PLAYING:
      return "playing";
    case aosat_topics_PLAYBACK_PAUSED:
      return "paused";
    case aosat_topics_PLAYBACK_FINISHED:
      return "finished";
    case aosat_topics_PLAYBACK_STOPPED:
      return "stopped";
  }
  return "unknown";
}

int send_command(const std::vector<std::string>& send, std::optional<std::uint32_t> pass_id,
                 const Settings& settings, const ingest::TelemetryDictionary& dictionary) {
  if (!pass_id) return usage_error(kCmd, "--send needs --pass-id N (the replay's pass id)");
  const std::int64_t tai_minus_utc_s = dictionary.time_settings().tai_minus_utc_ns / 1000000000;
  aosat_topics_PlaybackCommand command{};
  std::int64_t t_ns = 0;
  double speed = 0.0;
  const std::string& what = send[0];
  const std::size_t args = what == "range" ? 2 : what == "seek" || what == "speed" ? 1 : 0;
  if (send.size() != args + 1)
    return usage_error(kCmd, "--send " + what + " takes " + std::to_string(args) + " value(s)");
  std::int64_t to_ns = 0;
  if (what == "pause") {
    command = aosat_topics_PLAYBACK_PAUSE;
  } else if (what == "resume") {
    command = aosat_topics_PLAYBACK_RESUME;
  } else if (what == "step") {
    command = aosat_topics_PLAYBACK_STEP;
  } else if (what == "stop") {
    command = aosat_topics_PLAYBACK_STOP;
  } else if (what == "seek") {
    command = aosat_topics_PLAYBACK_SEEK;
    const auto t = parse_time(send[1], tai_minus_utc_s);
    if (!t) return usage_error(kCmd, "seek: '" + send[1] + "' is neither TAI ns nor UTC ISO");
    t_ns = *t;
  } else if (what == "range") {
    command = aosat_topics_PLAYBACK_RANGE;
    const auto from = parse_time(send[1], tai_minus_utc_s);
    const auto to = parse_time(send[2], tai_minus_utc_s);
    if (!from || !to) return usage_error(kCmd, "range: times are TAI ns or UTC ISO");
    if (*from > *to) return usage_error(kCmd, "range: the start is after the end");
    t_ns = *from;
    to_ns = *to;
  } else if (what == "speed") {
    command = aosat_topics_PLAYBACK_SPEED;
    const auto x = parse_double(send[1]);
    if (!x || *x < 0.0) return usage_error(kCmd, "speed: '" + send[1] + "' is not a speed >= 0");
    speed = *x;
  } else {
    return usage_error(kCmd, "--send: unknown command '" + what + "'");
  }
  dds::Node node(settings.dds);
  playback::PlaybackRemote remote(node, *pass_id);
  // Volatile commands reach only readers matched when written: wait for the replay to be seen.
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (!remote.playback_matched() && std::chrono::steady_clock::now() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  if (!remote.playback_matched())
    return failure(kCmd, "no replay with a control reader found on the DDS domain");
  const std::uint64_t id = remote.send(command, t_ns, speed, to_ns);
  const auto st =
      remote.wait_for([&](const aosat_topics_ReplayStatus& s) { return s.last_command_id >= id; },
                      std::chrono::seconds(5));
  if (!st)
    return failure(kCmd, "the replay with pass id " + std::to_string(*pass_id) +
                             " did not confirm the command within 5 s");
  std::cout << "replay " << st->pass_id << " (" << st->source_pass << "): " << state_name(st->state)
            << ", cursor " << products::tai_ns_to_utc_iso(st->cursor_ns, tai_minus_utc_s) << " ("
            << st->cursor_ns << " ns), " << st->delivered << "/" << st->total << " records, speed "
            << (st->speed > 0 ? std::to_string(st->speed) : std::string("max")) << "\n";
  return kExitOk;
}

}  // namespace

int cmd_replay(int argc, char** argv) {
  Args args(argc, argv);
  std::optional<std::string> product, from_text, to_text, config_file;
  std::optional<std::uint32_t> pass_id;
  std::vector<std::string> send;
  playback::Options opt;
  bool have_speed = false, max = false;
  while (args.more()) {
    const std::string a = args.next();
    auto need = [&](const std::string& name) -> std::optional<std::string> {
      auto v = args.value();
      if (!v) usage_error(kCmd, name + " needs a value");
      return v;
    };
    if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      return kExitOk;
    } else if (a == "--from") {
      if (!(from_text = need(a))) return kExitUsage;
    } else if (a == "--to") {
      if (!(to_text = need(a))) return kExitUsage;
    } else if (a == "--speed") {
      const auto v = need(a);
      if (!v) return kExitUsage;
      const auto x = parse_double(*v);
      if (!x || *x <= 0.0) return usage_error(kCmd, "--speed: '" + *v + "' is not a speed > 0");
      opt.speed = *x;
      have_speed = true;
    } else if (a == "--max") {
      max = true;
    } else if (a == "--step") {
      opt.step = true;
    } else if (a == "--loop") {
      opt.loop = true;
    } else if (a == "--no-results") {
      opt.results = false;
    } else if (a == "--order") {
      const auto v = need(a);
      if (!v) return kExitUsage;
      if (*v == "generation") {
        opt.order = products::PassOrder::kGeneration;
      } else if (*v == "arrival") {
        opt.order = products::PassOrder::kArrival;
      } else {
        return usage_error(kCmd, "--order: expected generation or arrival, got '" + *v + "'");
      }
    } else if (a == "--pass-id") {
      const auto v = need(a);
      if (!v) return kExitUsage;
      const auto n = parse_int(*v);
      if (!n || *n < 0 || *n > 0xFFFFFFFFll)
        return usage_error(kCmd, "--pass-id: '" + *v + "' is not 0..4294967295");
      pass_id = static_cast<std::uint32_t>(*n);
    } else if (a == "--config") {
      if (!(config_file = need(a))) return kExitUsage;
    } else if (a == "--send") {
      const auto v = need(a);
      if (!v) return kExitUsage;
      send.push_back(*v);
      if ((*v == "seek" || *v == "speed" || *v == "range") && args.more())
        send.push_back(args.next());
      if (*v == "range" && args.more()) send.push_back(args.next());
    } else if (!a.empty() && a[0] == '-') {
      return usage_error(kCmd, "unknown option '" + a + "'");
    } else if (!product) {
      product = a;
    } else {
      return usage_error(kCmd, "more than one product given");
    }
  }
  if (have_speed && max) return usage_error(kCmd, "--speed and --max exclude each other");
  if (max) opt.speed = 0.0;
  Settings settings;
  std::optional<ingest::TelemetryDictionary> dictionary;
  try {
    settings = load_settings(config_file);
    dictionary.emplace(settings.dictionary.empty()
                           ? ingest::TelemetryDictionary::embedded_default()
                           : ingest::TelemetryDictionary::load(settings.dictionary));
  } catch (const std::exception& e) {
    return usage_error(kCmd, std::string("configuration: ") + e.what());
  }
  opt.ack_timeout = settings.ack_timeout;
  opt.status_period = settings.status_period;
  try {
    if (!send.empty()) {
      if (product) return usage_error(kCmd, "--send takes no product");
      return send_command(send, pass_id, settings, *dictionary);
    }
    if (!product) return usage_error(kCmd, "no product given");
    std::int64_t tai_minus_utc_s = 37;
    std::string source_pass;
    {
      products::PassReader probe(*product, dictionary->streams());
      tai_minus_utc_s = probe.info().tai_minus_utc_s;
      source_pass = probe.info().pass_id;
      for (const auto& g : probe.unknown_groups())
        std::cerr << "aosat replay: warning: " << g << " is not in the dictionary: not replayed\n";
    }
    for (auto [text, out] :
         {std::pair{&from_text, &opt.from_ns}, std::pair{&to_text, &opt.to_ns}}) {
      if (!*text) continue;
      const auto t = parse_time(**text, tai_minus_utc_s);
      if (!t) return usage_error(kCmd, "'" + **text + "' is neither TAI ns nor UTC ISO-8601");
      *out = *t;
    }
    if (opt.from_ns && opt.to_ns && *opt.from_ns > *opt.to_ns)
      return usage_error(kCmd, "--from is after --to");
    opt.pass_id = pass_id ? *pass_id : playback::default_pass_id(source_pass);
    std::signal(SIGTERM, on_signal);
    std::signal(SIGINT, on_signal);
    dds::Node node(settings.dds);
    playback::PassPlayback pb(node, *dictionary, *product, opt);
    const bool arrival = opt.order == products::PassOrder::kArrival;
    std::cerr << "aosat replay: " << pb.source_pass() << " as pass id " << pb.pass_id() << ": "
              << pb.records() << " records, " << (arrival ? "ERT " : "TAI ")
              << products::tai_ns_to_utc_iso(pb.first_ns(), tai_minus_utc_s) << " .. "
              << products::tai_ns_to_utc_iso(pb.last_ns(), tai_minus_utc_s) << " UTC, speed "
              << (opt.speed > 0 ? std::to_string(opt.speed) + "x" : std::string("max"))
              << (opt.step ? ", stepping" : "") << (opt.loop ? ", looping" : "") << "\n";
    const auto r = pb.run(g_stop);
    std::cerr << "aosat replay: " << (r.stopped ? "stopped" : "done") << ": " << r.delivered
              << " records published, " << r.rounds << " round(s)"
              << (r.write_timeouts ? ", " + std::to_string(r.write_timeouts) +
                                         " writes timed out on a full reader"
                                   : "")
              << (r.acknowledged ? "" : ", not every reader acknowledged") << "\n";
    return r.write_timeouts == 0 && r.acknowledged ? kExitOk : kExitFailure;
  } catch (const std::exception& e) {
    return failure(kCmd, e.what());
  }
}

}  // namespace aosat::cli
