// `aosat emulate`: the spacecraft side of a pass (emulator::PassEmulator) as a CADU byte stream,
// to a file (with its FILE.json sidecar: first-byte TAI and bit rate) or served over TCP on
// 127.0.0.1:PORT to one client, as a ground-station front end would, optionally through the
// fault injector (--ber, --drop).
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <variant>
#include <vector>

#include "aosat/emulator/fault_injection.hpp"
#include "aosat/emulator/pass_emulator.hpp"
#include "aosat/products/raw_archive.hpp"
#ifdef AOSAT_HAVE_TWIN
#include "aosat/replay/rehearsal.hpp"
#include "aosat/replay/replay.hpp"
#endif
#include "cli_util.hpp"
#include "commands.hpp"

namespace aosat::cli {
namespace {

constexpr const char* kCmd = "emulate";

const char* kUsage = R"(usage: aosat emulate (--out FILE | --tcp PORT) [options]

Emulates one ground-station pass of AOSAT+ (ICD sections 1-5): housekeeping, IMUs, ADCS,
penetrometer, tactile skin, events and images, real time on VC 0 and store playback on VC 1/2,
as the CADU stream a ground-station front end delivers.

options:
  --out FILE        write the CADU stream to FILE (and FILE.json: first-byte TAI, bit rate)
  --tcp PORT        listen on 127.0.0.1:PORT, serve the stream to the first client, then exit
                    (PORT 0: any free port, printed on stderr and in --port-file)
  --port-file FILE  write the listening port number to FILE (with --tcp)
  --duration S      pass length in seconds of emulated time (default 600)
  --seed N          seed of every random choice (default 1)
  --ber X           bit error rate injected on the stream (default 0)
  --drop X          probability that a CADU is lost whole (a frame-count gap; default 0)
  --realtime        stream at the link bit rate (with --tcp; default: as fast as possible)
  --rate-x K        stream at K times the link bit rate (with --tcp)
  --bit-rate BPS    link bit rate, 0.25e6 .. 2e6 (default 1e6)
  --second-pass     emulate pass 2: an orbit later, re-dumping part of pass 1's playback
  --config FILE     emulator settings ([pass] table, configs/emulator.toml format)
  --truth FILE      write the ground truth counts (packets per APID, samples per stream,
                    images) and every EVENT sent as JSON
  --twin-materials FILE
                    twin-driven mode: the penetrometer experiment is first run in the DEM twin
                    with the [[material]] tables "regolith" and "wall" of FILE (the format of
                    'aosat twin --materials'); the PEN force and the bed surface the laser images
                    show come from that run (emulator/README.md "Twin-driven mode"); --truth
                    then records the materials and the twin's observables
  --twin-preset NAME
                    fidelity preset of that run: preview (default), standard, science
  --twin-region-half-width M
                    half-width of the region modelled around the plate (default: the preset's)
  --twin-seed N     bed seed of that run (default 1000 + --seed: not a seed a replay uses by
                    default, so a replay never runs the emulator's own bed)
  --twin-bed-library DIR
                    settled beds (default $AOSAT_BED_LIBRARY, else ~/.cache/aosat/beds)
  --twin-threads N  OpenMP threads of that run
  --quiet           no progress on stderr
  -h, --help        this text

exit status: 0 done, 1 failure (I/O, client went away), 2 bad usage
)";

struct Options {
  std::string out, port_file, config, truth;
  std::string twin_materials, twin_preset = "preview", twin_bed_library;
  double twin_region_half_width_m = 0.0;
  std::optional<std::uint64_t> twin_seed;
  int twin_threads = 0;
  std::optional<int> tcp_port;
  std::optional<double> duration_s, bit_rate_bps;
  std::optional<std::uint64_t> seed;
  double ber = 0.0;
  double drop = 0.0;
  double rate_x = 0.0;  // 0: as fast as possible
  bool second_pass = false;
  bool quiet = false;
};

// Writes everything or throws, naming the peer.
void send_all(int fd, const std::uint8_t* data, std::size_t n) {
  while (n > 0) {
    const ssize_t k = ::send(fd, data, n, MSG_NOSIGNAL);
    if (k < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error(std::string("client connection lost: ") + std::strerror(errno));
    }
    data += k;
    n -= static_cast<std::size_t>(k);
  }
}

nlohmann::json truth_json(const emulator::PassTruth& t, const emulator::PassConfig& cfg,
                          const nlohmann::json& twin) {
  using nlohmann::json;
  std::map<std::string, std::uint64_t> samples, samples_redump;
  std::map<std::string, std::uint16_t> stream_apid;
  for (const auto& s : t.samples) {
    ++samples[s.stream];
    if (s.redump) ++samples_redump[s.stream];
    stream_apid[s.stream] = s.apid;
  }
  // Re-sent packets (the same event on VC 0 and VC 2, re-dumps of an earlier pass) are
  // duplicates a receiver drops: count them apart so "unique" is what a product should hold.
  std::map<std::uint16_t, std::uint64_t> redumped;
  for (const auto& p : t.packets)
    if (p.redump) ++redumped[p.apid];
  json apids = json::object();
  for (const auto& [apid, n] : t.packets_per_apid) {
    char key[8];
    std::snprintf(key, sizeof key, "0x%03X", apid);
    apids[key] = {{"packets", n}, {"packets_redump", redumped[apid]}};
  }
  json streams = json::object();
  for (const auto& [name, n] : samples)
    streams[name] = {
        {"apid", stream_apid[name]}, {"samples", n}, {"samples_redump", samples_redump[name]}};
  std::map<std::string, std::uint64_t> cams;
  for (const auto& im : t.images) ++cams["cam" + std::to_string(im.camera)];
  // Every EVENT sample sent (ICD 0x050), in queue order: what `aosat experiments` is checked
  // against. Values are raw, in ICD field order (f32 held exactly as double).
  json events = json::array();
  for (const auto& s : t.samples) {
    if (s.apid != 0x050) continue;
    json values = json::array();
    for (const auto& v : s.values) std::visit([&](auto x) { values.push_back(x); }, v);
    events.push_back({{"stream", s.stream},
                      {"sclk_ticks", s.sclk_ticks},
                      {"t_tai_ns", s.t_tai_ns},
                      {"vc", s.vc},
                      {"redump", s.redump},
                      {"values", values}});
  }
  // The bed's craters (BEAD impacts) and the penetrometer's resistance model: the truth of the
  // experiment science products (docs/reconstruct.md).
  json craters = json::array();
  for (const auto& c : t.bed.craters)
    craters.push_back({{"t_tai_ns", t.clock.tai_ns(c.t_s)},
                       {"x_m", c.x_m},
                       {"y_m", c.y_m},
                       {"diameter_m", 2.0 * c.radius_m},
                       {"depth_m", c.depth_m},
                       {"rim_height_m", c.rim_height_m},
                       {"volume_m3", c.volume_m3},
                       {"impact_speed_m_s", c.impact_speed_m_s},
                       {"g_eff_m_s2", c.g_eff_m_s2},
                       {"bead_mass_kg", c.bead_mass_kg}});
  const auto& pen = t.penetration;
  const json penetration = {{"k1", pen.k1},
                            {"k2", pen.k2},
                            {"bulk_density_kg_m3", pen.bulk_density_kg_m3},
                            {"plate_area_m2", pen.plate_area_m2},
                            {"plate_diameter_m", pen.plate_diameter_m},
                            {"surface_z_m", pen.surface_z_m}};
  // A vibration pass: the size segregation (truth.hpp SegregationTruth), null otherwise.
  json segregation = nullptr;
  if (const auto& sg = t.segregation; sg.active)
    segregation = {{"t_on_tai_ns", t.clock.tai_ns(sg.t_on_s)},
                   {"t_off_tai_ns", t.clock.tai_ns(sg.t_off_s)},
                   {"rate_m_s", sg.rate_m_s},
                   {"d_ref_m", sg.d_ref_m},
                   {"class_edges_m", sg.class_edges_m},
                   {"class_grains", sg.class_grains},
                   {"time_tai_ns", sg.t_tai_ns},
                   {"mean_height_m", sg.mean_height_m},
                   {"trend_m_s", sg.trend_m_s},
                   {"class_rate_m_s", sg.class_rate_m_s},
                   {"drift_trend_m_s", sg.drift_trend_m_s}};
  return {{"pass_number", t.pass_number},
          {"seed", cfg.seed},
          {"craters", craters},
          {"penetration", penetration},
          {"segregation", segregation},
          {"duration_s", cfg.duration_s},
          {"bit_rate_bps", cfg.bit_rate_bps},
          {"apids", apids},
          {"streams", streams},
          {"images",
           {{"total", t.images.size()}, {"redumped", t.images_redumped}, {"by_camera", cams}}},
          {"events", events},
          {"packets_total", t.packets.size()},
          {"packets_redumped", t.packets_redumped},
          {"packets_left_in_store", t.packets_left_in_store},
          {"cadus", t.cadus},
          {"idle_cadus", t.idle_cadus},
          {"rs_damaged_cadus", t.rs_damaged_cadus},
          {"twin", twin}};
}

int parse_options(int argc, char** argv, Options& o, bool& help) {
  Args args(argc, argv);
  while (args.more()) {
    const std::string a = args.next();
    if (a == "-h" || a == "--help") {
      help = true;
      return kExitOk;
    } else if (a == "--quiet") {
      o.quiet = true;
    } else if (a == "--realtime") {
      o.rate_x = 1.0;
    } else if (a == "--second-pass") {
      o.second_pass = true;
    } else if (a == "--twin-materials" || a == "--twin-bed-library" || a == "--twin-preset") {
      const auto v = args.value();
      if (!v || v->empty()) return usage_error(kCmd, a + " needs a value");
      (a == "--twin-materials" ? o.twin_materials
       : a == "--twin-preset"  ? o.twin_preset
                               : o.twin_bed_library) = *v;
    } else if (a == "--twin-seed" || a == "--twin-threads") {
      const auto v = args.value();
      const auto p = v ? parse_int(*v) : std::nullopt;
      if (!p || *p < 0 || (a == "--twin-threads" && (*p < 1 || *p > 1024)))
        return usage_error(kCmd, a == "--twin-seed" ? "--twin-seed needs a whole number >= 0"
                                                    : "--twin-threads needs 1..1024");
      if (a == "--twin-seed")
        o.twin_seed = static_cast<std::uint64_t>(*p);
      else
        o.twin_threads = static_cast<int>(*p);
    } else if (a == "--twin-region-half-width") {
      const auto v = args.value();
      const auto d = v ? parse_double(*v) : std::nullopt;
      if (!d || *d <= 0 || *d > 0.2)
        return usage_error(kCmd, "--twin-region-half-width needs a length in (0, 0.2] m");
      o.twin_region_half_width_m = *d;
    } else if (a == "--out" || a == "--port-file" || a == "--config" || a == "--truth") {
      const auto v = args.value();
      if (!v || v->empty()) return usage_error(kCmd, a + " needs a file name");
      (a == "--out"         ? o.out
       : a == "--port-file" ? o.port_file
       : a == "--config"    ? o.config
                            : o.truth) = *v;
    } else if (a == "--tcp") {
      const auto v = args.value();
      const auto p = v ? parse_int(*v) : std::nullopt;
      if (!p || *p < 0 || *p > 65535) return usage_error(kCmd, "--tcp needs a port in 0..65535");
      o.tcp_port = static_cast<int>(*p);
    } else if (a == "--seed") {
      const auto v = args.value();
      const auto p = v ? parse_int(*v) : std::nullopt;
      if (!p || *p < 0) return usage_error(kCmd, "--seed needs a whole number >= 0");
      o.seed = static_cast<std::uint64_t>(*p);
    } else if (a == "--duration" || a == "--ber" || a == "--drop" || a == "--rate-x" ||
               a == "--bit-rate") {
      const auto v = args.value();
      const auto d = v ? parse_double(*v) : std::nullopt;
      if (!d) return usage_error(kCmd, a + " needs a number");
      if (a == "--duration") {
        if (*d <= 0 || *d > 3600) return usage_error(kCmd, "--duration must be in (0, 3600] s");
        o.duration_s = *d;
      } else if (a == "--ber") {
        if (*d < 0 || *d > 0.5) return usage_error(kCmd, "--ber must be in [0, 0.5]");
        o.ber = *d;
      } else if (a == "--drop") {
        if (*d < 0 || *d > 0.5) return usage_error(kCmd, "--drop must be in [0, 0.5]");
        o.drop = *d;
      } else if (a == "--rate-x") {
        if (*d <= 0) return usage_error(kCmd, "--rate-x must be > 0");
        o.rate_x = *d;
      } else {
        o.bit_rate_bps = *d;
      }
    } else {
      return usage_error(kCmd, "unknown argument '" + a + "'");
    }
  }
  if (o.out.empty() == !o.tcp_port.has_value())
    return usage_error(kCmd, "give exactly one of --out FILE or --tcp PORT");
  if (!o.port_file.empty() && !o.tcp_port) return usage_error(kCmd, "--port-file needs --tcp");
  if (o.rate_x > 0 && !o.tcp_port) return usage_error(kCmd, "--realtime/--rate-x need --tcp");
  if (o.twin_materials.empty() &&
      (o.twin_seed || o.twin_threads > 0 || !o.twin_bed_library.empty() ||
       o.twin_region_half_width_m > 0 || o.twin_preset != "preview"))
    return usage_error(kCmd, "the --twin-* options need --twin-materials FILE");
  return -1;
}

// Twin-driven mode: the pass's penetrometer experiment as planned (emulator::plan_experiment)
// rehearsed in the twin (replay::rehearse_experiment), its observables handed to the emulator as
// tables, and recorded with the materials for the truth file. nullopt (message printed) on a
// failure.
std::optional<emulator::ExperimentPhysics> rehearse(const Options& o,
                                                    const emulator::PassConfig& cfg,
                                                    nlohmann::json& truth) {
#ifdef AOSAT_HAVE_TWIN
  const emulator::ExperimentPlan plan = emulator::plan_experiment(cfg);
  replay::RehearsalOptions r;
  r.experiment_id = plan.experiment_id;
  r.start_tai_ns =
      cfg.pass_start_tai_ns + static_cast<std::int64_t>(std::llround(plan.start_s * 1e9));
  r.duration_s = plan.stop_s - plan.start_s;
  // the spin rate every second (it changes on minutes), a second beyond either end
  for (double t = -1.0; t <= r.duration_s + 1.0; t += 1.0) {
    const Eigen::Vector3d w = plan.spin.omega_BN_B(plan.start_s + t);
    r.spin_t_s.push_back(t);
    r.spin_omega_BN_B_rad_s.push_back({w.x(), w.y(), w.z()});
  }
  r.pen_commands = {{plan.pen_cmd_s - plan.start_s, plan.pen_target_m, plan.pen_speed_m_s}};
  r.bed_top_z_m = plan.bed_mean_height_m;
  r.preset = o.twin_preset;
  r.materials_file = o.twin_materials;
  r.bed_library = o.twin_bed_library.empty() ? default_bed_library()
                                             : std::filesystem::path(o.twin_bed_library);
  r.region_half_width_m = o.twin_region_half_width_m;
  r.seed = o.twin_seed ? *o.twin_seed : 1000 + cfg.seed;
  r.threads = o.twin_threads;
  r.quiet = o.quiet;
  replay::Rehearsal run;
  try {
    run = replay::rehearse_experiment(r, std::cerr);
  } catch (const replay::ReplayError& e) {
    failure(kCmd, std::string("twin-driven mode: ") + e.what());
    return std::nullopt;
  }
  emulator::ExperimentPhysics p;
  p.description = "penetrometer experiment " + std::to_string(plan.experiment_id) +
                  " run in the twin (preset " + run.preset + ", bed seed " +
                  std::to_string(run.bed_seed) + ", materials " + o.twin_materials + ")";
  std::vector<std::int64_t> t_tai_ns;
  for (std::size_t k = 0; k < run.t_s.size(); ++k) {
    p.t_s.push_back(plan.start_s + run.t_s[k]);
    t_tai_ns.push_back(r.start_tai_ns + static_cast<std::int64_t>(std::llround(run.t_s[k] * 1e9)));
  }
  p.plate_force_n = run.plate_force_n;
  p.bed_height_m = run.bed_height_m;
  truth = {{"description", p.description},
           {"materials_file", o.twin_materials},
           {"material_parameters", run.material_parameters},
           {"experiment_id", plan.experiment_id},
           {"preset", run.preset},
           {"preset_description", run.preset_description},
           {"bed_seed", run.bed_seed},
           {"bed_checkpoint", run.bed_checkpoint.string()},
           {"grains", run.grains},
           {"time_scale", run.time_scale},
           {"wall_time_s", run.wall_time_s},
           {"scene_toml", run.scene_toml},
           {"observables",
            {{"t_tai_ns", t_tai_ns},
             {"pen_force_n", run.plate_force_n},
             {"pen_extension_m", run.plate_extension_m},
             {"bed_height_z_B_m", run.bed_height_m}}}};
  return p;
#else
  (void)cfg;
  (void)truth;
  failure(kCmd, "--twin-materials " + o.twin_materials +
                    ": this build has no twin (aosat_twin): twin-driven mode is unavailable");
  return std::nullopt;
#endif
}

}  // namespace

int cmd_emulate(int argc, char** argv) {
  Options o;
  bool help = false;
  if (const int rc = parse_options(argc, argv, o, help); rc >= 0 || help) {
    if (help) std::cout << kUsage;
    return help ? kExitOk : rc;
  }
  int listen_fd = -1, client_fd = -1;
  auto close_fds = [&] {
    if (client_fd >= 0) ::close(client_fd);
    if (listen_fd >= 0) ::close(listen_fd);
  };
  try {
    emulator::PassConfig cfg;
    if (!o.config.empty()) cfg = emulator::load_pass_config(o.config);
    if (o.seed) cfg.seed = *o.seed;
    if (o.duration_s) {
      cfg.duration_s = *o.duration_s;
      cfg.recorded_s = *o.duration_s;
    }
    if (o.bit_rate_bps) cfg.bit_rate_bps = *o.bit_rate_bps;
    if (o.second_pass) cfg.pass_number = 2;
    try {
      cfg.validate();
    } catch (const std::invalid_argument& e) {
      return usage_error(kCmd, e.what());
    }
    const std::int64_t start_tai_ns =
        cfg.pass_start_tai_ns +
        static_cast<std::int64_t>(cfg.pass_interval_s * (cfg.pass_number - 1) * 1e9);
    nlohmann::json twin_truth;  // null unless twin-driven
    if (!o.twin_materials.empty()) {
      const auto physics = rehearse(o, cfg, twin_truth);
      if (!physics) return kExitFailure;
      cfg.experiment_physics = *physics;
    }
    emulator::PassEmulator emu(cfg);
    std::optional<emulator::FaultInjector> faults;
    if (o.ber > 0 || o.drop > 0) {
      emulator::FaultConfig fc;
      fc.seed = cfg.seed ^ 0x5eedfa17ull;
      fc.bit_error_rate = o.ber;
      fc.drop_probability = o.drop;
      faults.emplace(fc);
    }
    char pass_id[64];
    std::snprintf(pass_id, sizeof pass_id, "EMU-S%llu-P%d",
                  static_cast<unsigned long long>(cfg.seed), cfg.pass_number);

    std::ofstream file;
    if (!o.out.empty()) {
      products::RawArchive::write_meta(
          o.out, {start_tai_ns, cfg.bit_rate_bps, "emulator", pass_id, "aosat emulate"});
      file.open(o.out, std::ios::binary | std::ios::trunc);
      if (!file) return failure(kCmd, "cannot create '" + o.out + "': " + std::strerror(errno));
    } else {
      listen_fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
      const int one = 1;
      ::setsockopt(listen_fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
      sockaddr_in addr{};
      addr.sin_family = AF_INET;
      addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
      addr.sin_port = htons(static_cast<std::uint16_t>(*o.tcp_port));
      if (listen_fd < 0 ||
          ::bind(listen_fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 ||
          ::listen(listen_fd, 1) != 0) {
        const std::string err = std::strerror(errno);
        close_fds();
        return failure(kCmd,
                       "cannot listen on 127.0.0.1:" + std::to_string(*o.tcp_port) + ": " + err);
      }
      socklen_t len = sizeof addr;
      ::getsockname(listen_fd, reinterpret_cast<sockaddr*>(&addr), &len);
      const int port = ntohs(addr.sin_port);
      if (!o.port_file.empty()) {
        const std::string tmp = o.port_file + ".tmp";
        std::ofstream(tmp) << port << "\n";
        std::rename(tmp.c_str(), o.port_file.c_str());  // readers never see a partial number
      }
      if (!o.quiet) std::cerr << "aosat emulate: listening on 127.0.0.1:" << port << std::endl;
      client_fd = ::accept4(listen_fd, nullptr, nullptr, SOCK_CLOEXEC);
      if (client_fd < 0) {
        const std::string err = std::strerror(errno);
        close_fds();
        return failure(kCmd, "accept failed on 127.0.0.1:" + std::to_string(port) + ": " + err);
      }
    }

    const auto started = std::chrono::steady_clock::now();
    const double bytes_per_s = o.rate_x > 0 ? cfg.bit_rate_bps / 8.0 * o.rate_x : 0.0;
    int last_pct = -10;
    std::uint64_t sent = 0;
    std::vector<std::uint8_t> chunk, damaged;
    emulator::FaultReport report;
    // Chunks of 16 CADUs (about 20 ms at 1 Mbit/s) keep real-time pacing smooth.
    const std::size_t chunk_bytes = 1279 * (bytes_per_s > 0 ? 16 : 256);
    for (;;) {
      chunk.clear();
      const bool more = emu.next_chunk(chunk, chunk_bytes);
      if (!chunk.empty()) {
        const std::vector<std::uint8_t>* out = &chunk;
        if (faults) {
          damaged = faults->apply(chunk, report);
          out = &damaged;
        }
        if (bytes_per_s > 0) {
          const auto due = started + std::chrono::duration<double>(double(sent) / bytes_per_s);
          std::this_thread::sleep_until(due);
        }
        if (file.is_open()) {
          file.write(reinterpret_cast<const char*>(out->data()),
                     static_cast<std::streamsize>(out->size()));
          if (!file) throw std::runtime_error("cannot write '" + o.out + "'");
        } else {
          send_all(client_fd, out->data(), out->size());
        }
        sent += out->size();
      }
      const int pct = static_cast<int>(emu.progress() * 100.0);
      if (!o.quiet && pct >= last_pct + 10) {
        std::fprintf(stderr, "aosat emulate: %3d%% of %.0f s, %llu bytes\n", pct, cfg.duration_s,
                     static_cast<unsigned long long>(sent));
        last_pct = pct;
      }
      if (!more || emu.done()) break;
    }
    if (file.is_open()) {
      file.close();
      if (!file) throw std::runtime_error("cannot write '" + o.out + "'");
    }
    close_fds();
    client_fd = listen_fd = -1;
    if (!o.truth.empty()) {
      std::ofstream t(o.truth);
      t << truth_json(emu.truth(), cfg, twin_truth).dump(2) << "\n";
      if (!t) return failure(kCmd, "cannot write '" + o.truth + "'");
    }
    if (!o.quiet)
      std::fprintf(stderr, "aosat emulate: pass %s done: %llu bytes, %llu packets, %zu images\n",
                   pass_id, static_cast<unsigned long long>(sent),
                   static_cast<unsigned long long>(emu.truth().packets.size()),
                   emu.truth().images.size());
    return kExitOk;
  } catch (const std::exception& e) {
    close_fds();
    return failure(kCmd, e.what());
  }
}

}  // namespace aosat::cli
