#include "reconstruct_daemon.hpp"

#include <cmath>
#include <map>
#include <thread>

#include "aosat/dds/health.hpp"
#include "aosat/dds/pass_names.hpp"
#include "aosat/dds/reconstruct_bridge.hpp"
#include "aosat/dds/telemetry_bridge.hpp"
#include "aosat/geometry/geometry.hpp"
#include "aosat/products/pass_product.hpp"
#include "aosat/reconstruction/live_reconstruction.hpp"
#include "aosat/reconstruction/pass_reconstruction.hpp"

namespace aosat::reconstructd {

namespace {
const char* kName = "reconstructd";

// The smoothed spin table as SpinState samples, one per smoother step.
void publish_spin(dds::Writer<aosat_topics_SpinState>& w, const products::SpinTable& s,
                  std::uint32_t pass_id) {
  for (std::size_t i = 0; i < s.time_tai_ns.size(); ++i)
    w.write(dds::spin_state_of(s, i, pass_id, false));
}

// One GrainTrack per track of a camera's table (rows grouped by track id, in row order).
std::size_t publish_tracks(dds::Writer<aosat_topics_GrainTrack>& w, const products::CameraTables& c,
                           std::uint32_t pass_id) {
  std::map<std::uint32_t, std::vector<aosat_topics_TrackPoint>> tracks;
  for (std::size_t i = 0; i < c.track_id.size(); ++i) {
    aosat_topics_TrackPoint p{};
    p.t_tai_ns = c.track_time_tai_ns[i];
    for (int k = 0; k < 3; ++k) p.r_B_m[k] = static_cast<float>(c.track_r_B[3 * i + k]);
    p.u_px = static_cast<float>(c.track_pixel[2 * i]);
    p.v_px = static_cast<float>(c.track_pixel[2 * i + 1]);
    tracks[static_cast<std::uint32_t>(c.track_id[i])].push_back(p);
  }
  for (auto& [id, points] : tracks) {
    aosat_topics_GrainTrack o{};
    o.camera = static_cast<std::uint8_t>(c.camera);
    o.track_id = id;
    o.pass_id = pass_id;
    o.diameter_m = NAN;  // the tracker measures radii in pixels only (track_radius)
    o.points._buffer = points.data();
    o.points._length = o.points._maximum = static_cast<std::uint32_t>(points.size());
    o.points._release = false;
    w.write(o);
  }
  return tracks.size();
}

}  // namespace

Config Config::load(const std::filesystem::path& file) {
  const toml::table root = config::parse_file(file.string());
  const config::Table t(root, file.string());
  t.allow_only({"reconstructd", "health", "dds"});
  const auto base = std::filesystem::absolute(file).parent_path();
  const auto resolve = [&](const std::string& s) -> std::string {
    if (s.empty() || std::filesystem::path(s).is_absolute()) return s;
    return (base / s).lexically_normal().string();
  };
  Config c;
  const config::Table r = t.sub("reconstructd");
  r.allow_only({"product", "geometry", "dictionary", "pass_id", "replay", "live_period_s",
                "live_window_s", "finish_idle_s", "product_wait_s", "exit_after_pass"});
  c.product = resolve(r.string("product"));
  c.geometry = resolve(r.string_or("geometry", ""));
  c.dictionary = resolve(r.string_or("dictionary", ""));
  if (r.has("pass_id")) {
    const std::int64_t pid = r.integer_or("pass_id", 0);
    if (pid < 0 || pid > 0xFFFFFFFFll) r.fail("pass_id", "must be 0..4294967295");
    c.pass_id = static_cast<std::uint32_t>(pid);
  }
  c.replay = r.boolean_or("replay", false);
  const auto ms = [](double s) { return std::chrono::milliseconds(static_cast<long>(s * 1000.0)); };
  c.live_period = ms(r.number_in_or("live_period_s", 0.05, 3600.0, 1.0));
  c.live_window_s = r.number_in_or("live_window_s", 1.0, 3600.0, 20.0);
  c.finish_idle = ms(r.number_in_or("finish_idle_s", 0.1, 3600.0, 2.0));
  c.product_wait = ms(r.number_in_or("product_wait_s", 1.0, 36000.0, 120.0));
  c.exit_after_pass = r.boolean_or("exit_after_pass", true);
  if (auto h = t.sub_if("health")) {
    h->allow_only({"period_ms"});
    c.health_period = std::chrono::milliseconds(
        static_cast<long>(h->number_in_or("period_ms", 10.0, 60000.0, 1000.0)));
  }
  if (auto dd = t.sub_if("dds")) c.dds = dds::NodeConfig::from_table(*dd, base);
  return c;
}

int run(const Config& cfg, const std::atomic<bool>& stop) {
  const auto dictionary = cfg.dictionary.empty()
                              ? ingest::TelemetryDictionary::embedded_default()
                              : ingest::TelemetryDictionary::load(cfg.dictionary);
  const geometry::Laboratory lab = cfg.geometry.empty() ? geometry::nominal_laboratory()
                                                        : geometry::load_laboratory(cfg.geometry);
  dds::Node node(cfg.dds);
  dds::HealthPublisher health(node, kName, cfg.health_period);
  dds::TelemetrySubscriber sub(node, dictionary);
  auto spin_topic = node.topic<aosat_topics_SpinState>(dds::topic::kSpinState);
  auto spin_writer = node.writer(spin_topic);
  auto bed_topic = node.topic<aosat_topics_BedProfile>(dds::topic::kBedProfile);
  auto bed_writer = node.writer(bed_topic);
  auto track_topic = node.topic<aosat_topics_GrainTrack>(dds::topic::kGrainTrack);
  auto track_writer = node.writer(track_topic);
  dds::ReconstructPublisher results(node);
  health.event("up: product " + cfg.product + ", live spin every " +
               std::to_string(cfg.live_period.count()) + " ms over " +
               std::to_string(cfg.live_window_s) + " s");

  reconstruction::LiveSpin live(cfg.live_window_s);
  std::string logged_error;  // the live filter's last failure, logged once
  std::uint32_t pass_id = cfg.pass_id.value_or(0);
  bool pass_complete = false;
  std::uint64_t samples = 0, images = 0, live_states = 0, bed_profiles = 0;
  auto last_data = std::chrono::steady_clock::now();
  auto last_live = last_data;

  dds::TelemetrySubscriber::Handlers h;
  // One pass per run: the configured one, else the first seen (another pass's data never mix in).
  std::optional<std::uint32_t> our_pass = cfg.pass_id;
  h.accept = [&](std::uint32_t pid, bool replay) {
    const bool ours = replay == cfg.replay && (!our_pass || pid == *our_pass);
    if (ours && !our_pass) our_pass = pid;
    if (ours) pass_id = pid;
    return ours;
  };
  h.sample = [&](const ingest::StreamDef& def, const ingest::Sample& s, std::uint32_t) {
    last_data = std::chrono::steady_clock::now();
    live.add(def, s);
    ++samples;
  };
  h.image = [&](const ingest::DecodedImage& img, std::uint32_t) {
    last_data = std::chrono::steady_clock::now();
    ++images;
    for (const auto& p : reconstruction::bed_profiles(img, lab)) {
      std::vector<float> height(p.height_m.begin(), p.height_m.end());
      aosat_topics_BedProfile o{};
      o.laser = static_cast<std::uint8_t>(p.laser);
      o.pass_id = pass_id;
      o.t_tai_ns = p.t_tai_ns;
      o.image_no = p.image_no;
      o.s0_m = static_cast<float>(p.s0_m);
      o.ds_m = static_cast<float>(p.ds_m);
      o.height_m._buffer = height.data();
      o.height_m._length = o.height_m._maximum = static_cast<std::uint32_t>(height.size());
      o.height_m._release = false;
      bed_writer.write(o);
      ++bed_profiles;
    }
  };
  h.stats = [&](const ingest::DecodeStats&, const aosat_topics_DecodeStats& raw) {
    if (raw.pass_complete && !pass_complete) {
      pass_complete = true;
      health.event("ingestd reports pass complete");
    }
  };
  health.set_state(aosat_topics_RUNNING);
  health.tick(true);
  while (!stop.load()) {
    sub.poll(h, std::chrono::milliseconds(100));
    const auto now = std::chrono::steady_clock::now();
    if (now - last_live >= cfg.live_period && live.has_new()) {
      if (const auto st = live.estimate(lab)) {
        aosat_topics_SpinState o{};
        o.pass_id = pass_id;
        o.t_tai_ns = st->t_tai_ns;
        for (int k = 0; k < 4; ++k) o.q_BN[k] = st->q_BN[k];
        for (int k = 0; k < 3; ++k) {
          o.omega_BN_B_rad_s[k] = st->omega_BN_B_radps[k];
          o.omega_dot_BN_B_rad_s2[k] = st->omega_dot_BN_B_radps2[k];
          o.sigma_omega_rad_s[k] = st->sigma_omega_radps[k];
        }
        o.g_floor_m_s2 = st->g_floor_mps2;
        spin_writer.write(o);
        ++live_states;
        logged_error.clear();
      } else if (live.last_error() != logged_error) {
        logged_error = live.last_error();
        health.event("live spin: no estimate yet: " + logged_error);
      }
      last_live = std::chrono::steady_clock::now();
      health.set_counter("samples_received", samples);
      health.set_counter("images_received", images);
      health.set_counter("live_spin_states", live_states);
      health.set_counter("bed_profiles", bed_profiles);
    }
    health.tick();
    if (pass_complete && now - last_data >= cfg.finish_idle) break;
  }
  if (stop.load()) {
    health.set_state(aosat_topics_STOPPING);
    health.event("SIGTERM: stopping before the pass end (no final reconstruction)");
    health.tick(true);
    return 0;
  }

  // Pass end: the final reconstruction is computed from the archiver's finished product (its
  // name with "{pass_id}" made this pass's, as the archiver names it).
  const std::string product = dds::for_pass(cfg.product, pass_id);
  health.event("pass end: " + std::to_string(samples) + " samples and " + std::to_string(images) +
               " images received, " + std::to_string(live_states) + " live spin states and " +
               std::to_string(bed_profiles) + " bed profiles published; waiting for the " +
               "finished product " + product);
  const auto wait_end = std::chrono::steady_clock::now() + cfg.product_wait;
  std::string product_pass;
  for (;;) {
    try {
      const auto summary = products::read_summary(product);
      if (summary.complete) {
        product_pass = summary.pass_id;
        break;
      }
    } catch (const products::ProductError&) {
      // not there yet, or being renamed into place by the archiver's finish
    }
    if (stop.load() || std::chrono::steady_clock::now() >= wait_end) {
      health.set_state(aosat_topics_DEGRADED);
      health.event("no finished product " + product + " in time: no final reconstruction");
      health.tick(true);
      return 1;
    }
    health.tick();
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  const auto t0 = std::chrono::steady_clock::now();
  const auto data = reconstruction::read_pass(product);
  const auto r = reconstruction::reconstruct_pass(data, lab, "aosat-reconstructd");
  for (const auto& w : r.warnings) health.event(w);
  if (r.tables.spin) publish_spin(spin_writer, *r.tables.spin, pass_id);
  std::size_t tracks = 0;
  for (const auto& c : r.tables.cameras) tracks += publish_tracks(track_writer, c, pass_id);
  dds::PassResult result{pass_id, cfg.replay, product_pass, r.tables, r.science};
  const bool sent = results.publish(result);
  const double took_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  health.set_counter("grain_tracks", tracks);
  health.event(std::string(sent ? "published" : "could not publish") + " the reconstruction of " +
               product_pass + " (" + std::to_string(took_s) + " s): " + r.summary_line());
  results.wait_for_acks(std::chrono::seconds(10));
  health.set_state(aosat_topics_STOPPING);
  health.tick(true);
  if (!cfg.exit_after_pass) {
    while (!stop.load()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      health.tick();
    }
  }
  return sent ? 0 : 1;
}

}  // namespace aosat::reconstructd
