#include "console_daemon.hpp"

#include <malloc.h>
#include <unistd.h>

#include <cstdio>
#include <mutex>

#include "aosat/console/catalogue_link.hpp"
#include "aosat/console/server.hpp"
#include "aosat/dds/health.hpp"
#include "aosat/dds/telemetry_bridge.hpp"
#include "aosat/geometry/geometry.hpp"
#include "aosat/products/time_format.hpp"

namespace aosat::consoled {

namespace {

const char* kName = "consoled";

std::string utc_now_iso() {
  constexpr std::int64_t kJ2000FromUnixNs = (10957LL * 86400 + 43200) * 1'000'000'000LL;
  return products::tai_ns_to_utc_iso(dds::utc_now_ns() - kJ2000FromUnixNs, 0);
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

// The operator's writes: acknowledgements through the catalogue API (never a file written here),
// playback commands on DDS.
class DaemonActions final : public console::Actions {
 public:
  DaemonActions(const console::CatalogueLink& catalogue, dds::Writer<aosat_topics_ReplayControl>& w,
                dds::HealthPublisher& health)
      : catalogue_(catalogue), writer_(w), health_(health) {}

  console::ActionResult acknowledge(const std::string& id, const std::string& by) override {
    std::lock_guard lock(mutex_);
    const console::ActionResult r = catalogue_.acknowledge(id, by, utc_now_iso());
    if (r.status == 200) {
      acknowledged_ = true;
      log("anomaly " + id + " acknowledged by " + by);
    }
    return r;
  }

  console::ActionResult replay(const console::ReplayRequest& r, std::uint64_t& id) override {
    std::lock_guard lock(mutex_);
    aosat_topics_ReplayControl c{};
    c.pass_id = r.pass_id;
    id = (static_cast<std::uint64_t>(::getpid()) << 32) | ++commands_;
    c.command_id = id;
    c.t_ns = r.t_ns;
    c.to_ns = r.to_ns;
    c.speed = r.speed;
    if (r.command == "pause")
      c.command = aosat_topics_PLAYBACK_PAUSE;
    else if (r.command == "resume")
      c.command = aosat_topics_PLAYBACK_RESUME;
    else if (r.command == "step")
      c.command = aosat_topics_PLAYBACK_STEP;
    else if (r.command == "stop")
      c.command = aosat_topics_PLAYBACK_STOP;
    else if (r.command == "seek")
      c.command = aosat_topics_PLAYBACK_SEEK;
    else if (r.command == "range")
      c.command = aosat_topics_PLAYBACK_RANGE;
    else
      c.command = aosat_topics_PLAYBACK_SPEED;
    if (writer_.matched_readers() == 0)
      return {409,
              "no playback is listening for commands (pass id " + std::to_string(r.pass_id) + ")"};
    if (writer_.write(c) != dds::WriteResult::kOk)
      return {503, "the playback did not take the command in time"};
    log("playback " + std::to_string(r.pass_id) + ": " + r.command);
    return {200, "sent"};
  }

  bool take_acknowledged() {
    std::lock_guard lock(mutex_);
    return std::exchange(acknowledged_, false);
  }
  void flush_log() {
    std::lock_guard lock(mutex_);
    for (auto& line : pending_log_) health_.event(line);
    pending_log_.clear();
  }

 private:
  // Health is published from the main loop only (HealthPublisher is not thread-safe).
  void log(const std::string& s) { pending_log_.push_back(s); }
  const console::CatalogueLink& catalogue_;
  dds::Writer<aosat_topics_ReplayControl>& writer_;
  dds::HealthPublisher& health_;
  std::mutex mutex_;
  std::uint64_t commands_ = 0;
  bool acknowledged_ = false;
  std::vector<std::string> pending_log_;
};

// The skin's taxels as the model draws them: centre in B and the surface named by its normal
// (into the chamber: +Z on the floor, +Y on the -Y wall, ...), ICD section 5.
std::vector<console::TaxelSite> taxel_sites(const geometry::Laboratory& lab) {
  std::vector<console::TaxelSite> out;
  for (const auto& t : lab.taxels) {
    const Eigen::Vector3d& n = t.normal_B;
    int axis = 0;
    for (int k = 1; k < 3; ++k)
      if (std::abs(n[k]) > std::abs(n[axis])) axis = k;
    const char* names[3][2] = {
        {"+X wall", "-X wall"}, {"+Y wall", "-Y wall"}, {"ceiling", "floor"}};
    console::TaxelSite s;
    s.index = t.index;
    s.surface = names[axis][n[axis] > 0 ? 1 : 0];  // a wall's inward normal points away from it
    s.x_m = t.centre_B.x();
    s.y_m = t.centre_B.y();
    s.z_m = t.centre_B.z();
    out.push_back(s);
  }
  return out;
}

}  // namespace

Config Config::load(const std::filesystem::path& file) {
  const toml::table root = config::parse_file(file.string());
  const config::Table t(root, file.string());
  t.allow_only({"console", "health", "dds"});
  const auto base = std::filesystem::absolute(file).parent_path();
  Config c;
  c.console = console::Settings::from_table(t.sub("console"), base);
  if (auto h = t.sub_if("health")) {
    h->allow_only({"period_ms"});
    c.health_period = std::chrono::milliseconds(
        static_cast<long>(h->number_in_or("period_ms", 10.0, 60000.0, 1000.0)));
  }
  if (auto dd = t.sub_if("dds")) c.dds = dds::NodeConfig::from_table(*dd, base);
  return c;
}

int run(const Config& cfg, const std::atomic<bool>& stop) {
  const auto& s = cfg.console;
  const auto dictionary = s.dictionary.empty() ? ingest::TelemetryDictionary::embedded_default()
                                               : ingest::TelemetryDictionary::load(s.dictionary);
  const std::int64_t tai_minus_utc_ns = dictionary.time_settings().tai_minus_utc_ns;
  dds::Node node(cfg.dds);
  dds::HealthPublisher health(node, kName, cfg.health_period);
  console::ConsoleModel model(dictionary.streams(), s.capacity);
  model.set_taxel_layout(taxel_sites(geometry::nominal_laboratory()));
  dds::TelemetrySubscriber sub(node, dictionary, s.qos_class);

  auto status_topic = node.topic<aosat_topics_ReplayStatus>(dds::topic::kReplayStatus);
  auto status_reader = node.reader(status_topic);
  auto control_topic = node.topic<aosat_topics_ReplayControl>(dds::topic::kReplayControl);
  auto control_writer = node.writer(control_topic);
  auto track_topic = node.topic<aosat_topics_GrainTrack>(dds::topic::kGrainTrack);
  auto track_reader =
      s.qos_class.empty() ? node.reader(track_topic) : node.reader(track_topic, s.qos_class);
  auto anomaly_topic = node.topic<aosat_topics_Anomaly>(dds::topic::kAnomaly);
  auto anomaly_reader = node.reader(anomaly_topic);
  // The twin and the laser profiles: display QoS like the telemetry (never slows a writer).
  const auto display = [&](auto& topic) {
    return s.qos_class.empty() ? node.reader(topic) : node.reader(topic, s.qos_class);
  };
  auto twin_topic = node.topic<aosat_topics_TwinObservable>(dds::topic::kTwinObservable);
  auto twin_reader = display(twin_topic);
  auto twin_run_topic = node.topic<aosat_topics_TwinRunStatus>(dds::topic::kTwinRunStatus);
  auto twin_run_reader = node.reader(twin_run_topic);
  auto bed_topic = node.topic<aosat_topics_BedProfile>(dds::topic::kBedProfile);
  auto bed_reader = display(bed_topic);

  const console::CatalogueLink catalogue(s.catalogue);
  DaemonActions actions(catalogue, control_writer, health);
  console::ConsoleServer server(s.server, model, actions, tai_minus_utc_ns);
  server.start();
  const std::string url =
      "http://" +
      (s.server.bind.find(':') != std::string::npos ? "[" + s.server.bind + "]" : s.server.bind) +
      ":" + std::to_string(server.port()) + "/";
  std::printf("aosat-consoled: listening on %s\n", url.c_str());
  std::fflush(stdout);
  health.event("up: " + url + (s.catalogue.empty() ? "" : ", catalogue " + s.catalogue));

  dds::TelemetrySubscriber::Handlers h;
  h.sample = [&](const ingest::StreamDef& def, const ingest::Sample& x, std::uint32_t pass) {
    model.add_sample(def, x, pass, sub.source_timestamp_ns(), dds::utc_now_ns());
  };
  h.image = [&](const ingest::DecodedImage& img, std::uint32_t pass) {
    model.add_image(img, pass, sub.source_timestamp_ns());
  };
  h.time_correlation = [&](const ingest::TimeCorrelation& fit, std::uint32_t pass) {
    model.set_time_correlation(fit, pass);
  };
  h.stats = [&](const ingest::DecodeStats& st, const aosat_topics_DecodeStats& raw) {
    model.set_stats(st, raw.pass_id, raw.pass_complete, raw.t_utc_ns);
  };

  std::string shown_source;  // the source pass of the playback shown (catalogue rows)
  auto last_catalogue = std::chrono::steady_clock::now() - s.catalogue_poll;
  auto last_trim = std::chrono::steady_clock::now();
  health.set_state(aosat_topics_RUNNING);
  health.tick(true);
  while (!stop.load()) {
    sub.poll(h, std::chrono::milliseconds(50));
    status_reader.take_each([&](const aosat_topics_ReplayStatus& in, const dds_sample_info_t&) {
      console::ReplayState r;
      r.pass_id = in.pass_id;
      r.source_pass = in.source_pass;
      r.state = state_name(in.state);
      r.arrival_order = in.arrival_order;
      r.speed = in.speed;
      r.from_ns = in.from_ns;
      r.to_ns = in.to_ns;
      r.cursor_ns = in.cursor_ns;
      r.delivered = in.delivered;
      r.total = in.total;
      r.last_command_id = in.last_command_id;
      r.rounds = in.rounds;
      r.t_utc_ns = in.t_utc_ns;
      model.set_replay(r);
    });
    track_reader.take_each([&](const aosat_topics_GrainTrack& in, const dds_sample_info_t&) {
      console::TrackView t;
      t.camera = in.camera;
      t.track_id = in.track_id;
      t.diameter_m = in.diameter_m;
      for (std::uint32_t i = 0; i < in.points._length; ++i) {
        t.t_tai_ns.push_back(in.points._buffer[i].t_tai_ns);
        t.u_px.push_back(in.points._buffer[i].u_px);
        t.v_px.push_back(in.points._buffer[i].v_px);
      }
      model.add_track(t);
    });
    twin_reader.take_each([&](const aosat_topics_TwinObservable& in, const dds_sample_info_t&) {
      model.add_twin_sample({in.name, in.t_tai_ns, in.observed, in.twin, in.sigma, in.unit},
                            in.pass_id);
    });
    twin_run_reader.take_each([&](const aosat_topics_TwinRunStatus& in, const dds_sample_info_t&) {
      model.add_twin_run({in.experiment_id, in.run_name, in.preset, in.message, in.ok,
                          in.observables, in.chi2_per_dof, in.rms_residual},
                         in.pass_id);
    });
    bed_reader.take_each([&](const aosat_topics_BedProfile& in, const dds_sample_info_t&) {
      console::BedProfileView p;
      p.laser = in.laser;
      p.t_tai_ns = in.t_tai_ns;
      p.image_no = in.image_no;
      p.s0_m = in.s0_m;
      p.ds_m = in.ds_m;
      p.height_m.assign(in.height_m._buffer, in.height_m._buffer + in.height_m._length);
      model.add_bed_profile(p, in.pass_id);
    });
    anomaly_reader.take_each([&](const aosat_topics_Anomaly& in, const dds_sample_info_t&) {
      products::Anomaly a;
      // As aosat-checkd publishes it (docs/checks.md "The check daemon"): live ones provisional.
      a.id = in.id;
      a.rule = in.rule;
      a.kind = in.kind;
      a.severity = in.severity == aosat_topics_ALARM     ? "critical"
                   : in.severity == aosat_topics_WARNING ? "warning"
                                                         : "info";
      a.stream = in.stream;
      a.field = in.field;
      a.start_tai_ns = in.t_tai_ns;
      a.stop_tai_ns = in.stop_tai_ns;
      a.samples = in.samples;
      a.value = in.value;
      a.limit = in.limit;
      a.unit = in.unit;
      a.message = std::string(in.provisional ? "(live) " : "") + in.text;
      model.add_dds_anomaly(a);
    });
    const auto now = std::chrono::steady_clock::now();
    const auto replay = model.replay(std::nullopt);
    const std::string source = !s.catalogue_pass.empty() ? s.catalogue_pass
                               : replay                  ? replay->source_pass
                                                         : "";
    if (actions.take_acknowledged() || source != shown_source ||
        now - last_catalogue >= s.catalogue_poll) {
      catalogue.load(model, source);
      shown_source = source;
      last_catalogue = now;
    }
    actions.flush_log();
    // The HTTP threads build and free large JSON views and PNGs, each in its own glibc arena,
    // whose free pages glibc keeps: handing them back every few seconds keeps RSS near the live
    // heap, so RSS (the load test's measure) shows growth of what is held, not of freed memory.
    if (now - last_trim >= std::chrono::seconds(2)) {
      malloc_trim(0);
      last_trim = now;
    }
    model.set_samples_lost(sub.samples_lost());
    health.set_counter("samples_received", model.samples_received());
    health.set_counter("images_received", model.images_received());
    health.set_counter("bytes_held", model.bytes_held());
    health.set_counter("http_requests", server.requests());
    health.set_counter("http_refused", server.refused());
    health.set_counter("dds_samples_lost", sub.samples_lost());
    health.tick();
  }
  health.event("SIGTERM: stopping");
  health.set_state(aosat_topics_STOPPING);
  server.stop();
  health.tick(true);
  return 0;
}

}  // namespace aosat::consoled
