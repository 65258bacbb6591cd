// Pass scheduler of the spacecraft emulator: generates the recorded store (older science) and
// the real-time packets of one pass, then fills the link frame by frame: VC 0 real-time first,
// then playback alternating VC 1 (images) and VC 2 (science, dumped per APID in chunks so
// timestamps arrive out of order across APIDs), idle frames (VC 7) when nothing is ready.
#include "aosat/emulator/pass_emulator.hpp"

#include <algorithm>
#include <cmath>
#include <deque>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>

#include "aosat/common/toml_config.hpp"
#include "aosat/emulator/link_encoder.hpp"
#include "aosat/geometry/geometry.hpp"
#include "image_renderer.hpp"
#include "instruments.hpp"
#include "packet_encoder.hpp"

namespace aosat::emulator {

namespace {

constexpr double kRpmToRadS = 2.0 * M_PI / 60.0;
constexpr double kGroupPeriodS = 0.01;  // IMU and PEN: 100 Hz (ICD 4)
constexpr std::uint16_t kGroupPeriodUs = 10000;
constexpr int kGroupSamples = 10;         // samples per packet
constexpr double kPlaybackMarginS = 1.0;  // the store dumps a packet at least 1 s after it closed

void check(bool ok, const char* name, const std::string& bound) {
  if (!ok) throw std::invalid_argument(std::string("PassConfig.") + name + " must be " + bound);
}

}  // namespace

void PassConfig::validate() const {
  check(pass_number >= 1, "pass_number", ">= 1");
  check(redump_fraction >= 0 && redump_fraction <= 1, "redump_fraction", "in [0, 1]");
  check(pass_interval_s >= duration_s, "pass_interval_s", ">= duration_s");
  check(duration_s > 0 && duration_s <= 3600, "duration_s", "in (0, 3600] s");
  check(bit_rate_bps >= 0.25e6 && bit_rate_bps <= 2e6, "bit_rate_bps", "in [0.25e6, 2e6] (ICD 1)");
  check(sclk_at_start_s >= playback_age_s + 1 && sclk_at_start_s < 4.0e9, "sclk_at_start_s",
        "in [playback_age_s + 1, 4e9) s (u32 coarse seconds)");
  check(std::abs(sclk_drift_ppm) <= 50, "sclk_drift_ppm", "in [-50, 50] (ICD 3)");
  check(!clock_jump || std::abs(clock_jump_s) >= 1e-3, "clock_jump_s",
        "at least 1 ms in magnitude");
  check(playback_age_s >= 0, "playback_age_s", ">= 0");
  check(recorded_s > 0 && recorded_s <= 3600, "recorded_s", "in (0, 3600] s");
  check(spin_rpm >= 0.1 && spin_rpm <= 3, "spin_rpm", "in [0.1, 3] RPM (ICD 5)");
  check(spin_cmd_rpm >= 0.1 && spin_cmd_rpm <= 3, "spin_cmd_rpm", "in [0.1, 3] RPM (ICD 5)");
  check(spin_ramp_rpm_s > 0 && spin_ramp_rpm_s <= 1, "spin_ramp_rpm_s", "in (0, 1] RPM/s");
  check(skin_rate_hz >= 10 && skin_rate_hz <= 100, "skin_rate_hz", "in [10, 100] Hz (ICD 4)");
  check(image_rate_hz > 0 && image_rate_hz <= 2, "image_rate_hz", "in (0, 2] images/s");
  check(raw_image_every >= 1, "raw_image_every", ">= 1");
  check(grains <= 5000, "grains", "<= 5000");
  check(playback_chunk_packets >= 1, "playback_chunk_packets", ">= 1");
  check(!faults || !faults->truncate_to_bytes, "faults.truncate_to_bytes",
        "unset (cut the stream yourself)");
  check(experiment_kind >= 1 && experiment_kind <= 6, "experiment_kind", "in [1, 6] (ICD 0x050)");
  for (const auto apid : omit_apids)
    check(apid == kApidHk || apid == kApidImuA || apid == kApidImuB || apid == kApidAdcs ||
              apid == kApidPen || apid == kApidSkin || apid == kApidEvent || apid == kApidImage ||
              apid == kApidTimecorr,
          "omit_apids", "a list of ICD 4 APIDs");
  check(lost_camera >= -1 && lost_camera <= 3, "lost_camera", "-1 (none) or a camera 0..3");
  check(lost_camera < 0 || lost_camera_to_s > lost_camera_from_s, "lost_camera_to_s",
        "> lost_camera_from_s");
  if (experiment_physics) experiment_physics->validate();
}

namespace {

// Spin about +X: the initial rate since long before the recording, then SPIN_CMD's ramp.
std::vector<SpinSegment> spin_segments(const PassConfig& cfg) {
  const double w0 = cfg.spin_rpm * kRpmToRadS;
  std::vector<SpinSegment> segs{{-cfg.playback_age_s - 1000.0, w0, w0, 0.0}};
  SpinSegment cmd;
  cmd.t0_s = cfg.spin_cmd_at_s;
  cmd.omega0_rad_s = w0;
  cmd.target_rad_s = cfg.spin_cmd_rpm * kRpmToRadS;
  cmd.ramp_rad_s2 = cfg.spin_ramp_rpm_s * kRpmToRadS;
  // Injected anomaly: the command is sent (event, HK) but the spin does not follow it.
  if (cmd.t0_s > segs.front().t0_s && !cfg.anomalies.spin_cmd_ignored) segs.push_back(cmd);
  return segs;
}

// Bed: about 7 cm of regolith (surface near z = -0.09 m) with three gentle undulations. A
// higher bed (z = -0.075 m) crowds the LED-image grains into less volume above it, and the
// emulator-truth reconstruction test's centroid RMSE then grows from 0.4 to 2.6 px.
constexpr double kBedMeanHeightM = -0.09;
// Size segregation of a vibration pass (truth.hpp SegregationTruth): u(d) = rate ln(d / d_ref),
// about +-1.2 mm/s at the 1 and 10 mm ends, a few times the grains' random drift.
constexpr double kSegregationRateMS = 1.0e-3;

}  // namespace

// The experiment's schedule within the recording window [r0, r0 + r] (event_timeline).
ExperimentPlan plan_experiment(const PassConfig& cfg) {
  const double r0 = -cfg.playback_age_s, r = cfg.recorded_s;
  ExperimentPlan p;
  p.experiment_id = static_cast<std::uint16_t>(1 + cfg.seed % 60000);
  p.start_s = r0 + 0.05 * r;
  p.stop_s = r0 + 0.95 * r;
  p.pen_cmd_s = r0 + 0.08 * r;
  p.pen_target_m = 0.15;
  p.pen_speed_m_s = p.pen_target_m / (0.8 * r);
  p.spin.segments = spin_segments(cfg);
  p.bed_mean_height_m = kBedMeanHeightM;
  return p;
}

PassConfig parse_pass_config(const std::string& toml_text, const std::string& source_name) {
  const toml::table root = config::parse(toml_text, source_name);
  const config::Table top(root, source_name);
  top.allow_only({"pass", "anomalies"});
  PassConfig c;
  if (const auto a = top.sub_if("anomalies")) c.anomalies = parse_anomaly_injection(*a);
  const auto t = top.sub_if("pass");
  if (!t) return c;
  t->allow_only({"seed",
                 "pass_number",
                 "redump_fraction",
                 "pass_interval_s",
                 "duration_s",
                 "bit_rate_bps",
                 "pass_start_tai_ns",
                 "sclk_at_start_s",
                 "sclk_drift_ppm",
                 "clock_jump",
                 "clock_jump_at_s",
                 "clock_jump_s",
                 "playback_age_s",
                 "recorded_s",
                 "spin_rpm",
                 "spin_cmd_at_s",
                 "spin_cmd_rpm",
                 "spin_ramp_rpm_s",
                 "skin_rate_hz",
                 "image_rate_hz",
                 "raw_image_every",
                 "grains",
                 "realtime_events",
                 "playback_chunk_packets",
                 "experiment_kind",
                 "omit_apids",
                 "lost_camera",
                 "lost_camera_from_s",
                 "lost_camera_to_s",
                 "geometry_file"});
  auto uint = [&](std::string_view k, std::int64_t fallback, std::int64_t lo, std::int64_t hi) {
    const std::int64_t v = t->integer_or(k, fallback);
    if (v < lo || v > hi)
      t->fail(k, "value " + std::to_string(v) + " outside [" + std::to_string(lo) + ", " +
                     std::to_string(hi) + "]");
    return v;
  };
  c.seed = static_cast<std::uint64_t>(uint("seed", 1, 0, INT64_MAX));
  c.pass_number = static_cast<int>(uint("pass_number", c.pass_number, 1, 1000));
  c.redump_fraction = t->number_in_or("redump_fraction", 0, 1, c.redump_fraction);
  c.pass_interval_s = t->number_in_or("pass_interval_s", 0, 1e7, c.pass_interval_s);
  c.duration_s = t->number_in_or("duration_s", 1e-3, 3600, c.duration_s);
  c.bit_rate_bps = t->number_in_or("bit_rate_bps", 0.25e6, 2e6, c.bit_rate_bps);
  c.pass_start_tai_ns = t->integer_or("pass_start_tai_ns", c.pass_start_tai_ns);
  c.sclk_at_start_s = t->number_in_or("sclk_at_start_s", 0, 4e9, c.sclk_at_start_s);
  c.sclk_drift_ppm = t->number_in_or("sclk_drift_ppm", -50, 50, c.sclk_drift_ppm);
  c.clock_jump = t->boolean_or("clock_jump", c.clock_jump);
  c.clock_jump_at_s = t->number_or("clock_jump_at_s", c.clock_jump_at_s);
  c.clock_jump_s = t->number_or("clock_jump_s", c.clock_jump_s);
  c.playback_age_s = t->number_in_or("playback_age_s", 0, 1e7, c.playback_age_s);
  c.recorded_s = t->number_in_or("recorded_s", 1e-3, 3600, c.recorded_s);
  c.spin_rpm = t->number_in_or("spin_rpm", 0.1, 3, c.spin_rpm);
  c.spin_cmd_at_s = t->number_or("spin_cmd_at_s", c.spin_cmd_at_s);
  c.spin_cmd_rpm = t->number_in_or("spin_cmd_rpm", 0.1, 3, c.spin_cmd_rpm);
  c.spin_ramp_rpm_s = t->number_in_or("spin_ramp_rpm_s", 1e-6, 1, c.spin_ramp_rpm_s);
  c.skin_rate_hz = t->number_in_or("skin_rate_hz", 10, 100, c.skin_rate_hz);
  c.image_rate_hz = t->number_in_or("image_rate_hz", 1e-6, 2, c.image_rate_hz);
  c.raw_image_every =
      static_cast<std::uint32_t>(uint("raw_image_every", c.raw_image_every, 1, 1000000));
  c.grains = static_cast<std::uint32_t>(uint("grains", c.grains, 0, 5000));
  c.realtime_events = t->boolean_or("realtime_events", c.realtime_events);
  c.playback_chunk_packets = static_cast<std::uint32_t>(
      uint("playback_chunk_packets", c.playback_chunk_packets, 1, 100000));
  c.experiment_kind = static_cast<std::uint8_t>(uint("experiment_kind", c.experiment_kind, 1, 6));
  if (t->has("omit_apids"))
    for (const double apid : t->numbers("omit_apids")) {
      if (apid < 0 || apid > 0x7FF || apid != std::floor(apid))
        t->fail("omit_apids",
                "APID " + std::to_string(apid) + " is not a whole number in [0, 0x7FF]");
      c.omit_apids.push_back(static_cast<std::uint16_t>(apid));
    }
  c.lost_camera = static_cast<int>(uint("lost_camera", c.lost_camera, -1, 3));
  c.lost_camera_from_s = t->number_or("lost_camera_from_s", c.lost_camera_from_s);
  c.lost_camera_to_s = t->number_or("lost_camera_to_s", c.lost_camera_to_s);
  if (t->has("geometry_file")) {
    // Relative to the configuration file's directory, as a user writing it next to it expects.
    std::filesystem::path gp(t->string("geometry_file"));
    if (gp.is_relative()) gp = std::filesystem::path(source_name).parent_path() / gp;
    c.laboratory = geometry::load_laboratory(gp);
  }
  try {
    c.validate();
  } catch (const std::invalid_argument& e) {
    throw config::ConfigError(source_name + ": [pass]: " + e.what());
  }
  return c;
}

PassConfig load_pass_config(const std::filesystem::path& toml_file) {
  std::ifstream in(toml_file, std::ios::binary);
  if (!in) throw config::ConfigError(toml_file.string() + ": cannot open emulator configuration");
  std::ostringstream text;
  text << in.rdbuf();
  return parse_pass_config(text.str(), toml_file.string());
}

struct PassEmulator::Impl {
  struct Pending {
    double ready_s = 0.0;  // when it may be queued (real-time: its time; playback: store ready)
    EncodedPacket packet;
    bool duplicate = false;  // a copy of a packet sent before (re-dump / copy of a real-time event)
  };
  struct PendingImage {
    double ready_s = 0.0;
    std::vector<EncodedPacket> segments;
    TruthImage truth;
  };

  PassConfig cfg;
  geometry::Laboratory lab;
  PassTruth truth;
  double t_begin = 0.0;  // this pass's start in mission time
  double rec_begin = 0.0, rec_end = 0.0;
  SequenceCounters rec_seq, rt_seq;
  std::vector<Pending> realtime;
  std::size_t rt_next = 0;
  std::map<std::uint16_t, std::deque<Pending>> store;  // VC 2 playback, per APID
  std::vector<std::uint16_t> store_order;
  std::size_t rr = 0;
  std::uint32_t chunk_left = 0;
  std::deque<PendingImage> images;  // VC 1 playback
  LinkEncoder encoder;
  std::uint64_t frame_index = 0;
  bool ending = false, finished = false;
  bool vc1_turn = true;
  std::function<void(double)> progress_cb;
  int last_percent = -1;
  std::optional<FaultInjector> injector;
  FaultReport fault_report;
  std::size_t damaged_bytes_out = 0;

  explicit Impl(PassConfig c)
      : cfg(std::move(c)), lab(cfg.laboratory ? *cfg.laboratory : geometry::nominal_laboratory()) {
    cfg.validate();
    t_begin = cfg.pass_number == 1 ? 0.0 : cfg.pass_interval_s * (cfg.pass_number - 1);
    rec_begin = -cfg.playback_age_s;
    rec_end = rec_begin + cfg.recorded_s;
    build_models();
    generate_recording();
    generate_realtime();
    if (cfg.pass_number > 1) select_redumps();
    omit_apids();
    store_order = {kApidImuA, kApidImuB, kApidAdcs, kApidPen, kApidSkin, kApidEvent};
    chunk_left = cfg.playback_chunk_packets;
    if (cfg.faults) injector.emplace(*cfg.faults);
  }

  // Damages a chunk of whole CADUs in place and accumulates the report.
  void damage(std::vector<std::uint8_t>& out, std::size_t start) {
    if (!injector || out.size() == start) return;
    FaultReport r;
    std::vector<std::uint8_t> bad = injector->apply({out.data() + start, out.size() - start}, r);
    for (auto fate : r.cadus) {
      fate.out_offset += damaged_bytes_out;
      fault_report.cadus.push_back(fate);
    }
    fault_report.garbage_bytes += r.garbage_bytes;
    fault_report.bits_flipped += r.bits_flipped;
    damaged_bytes_out += bad.size();
    out.resize(start);
    out.insert(out.end(), bad.begin(), bad.end());
  }

  void build_models() {
    truth.pass_number = cfg.pass_number;
    truth.clock.pass_start_tai_ns = cfg.pass_start_tai_ns;
    truth.clock.sclk_at_start_s = cfg.sclk_at_start_s;
    truth.clock.drift_ppm = cfg.sclk_drift_ppm;
    truth.clock.has_jump = cfg.clock_jump;
    truth.clock.jump_at_s = cfg.clock_jump_at_s;
    truth.clock.jump_s = cfg.clock_jump_s;
    std::mt19937_64 rng(cfg.seed * 0x9E3779B97F4A7C15ull + 17);
    std::uniform_real_distribution<double> uni(0.0, 1.0);
    truth.spin.segments = spin_segments(cfg);
    const Eigen::Vector3d axis(uni(rng) - 0.5, uni(rng) - 0.5, uni(rng) - 0.5);
    truth.spin.q_BN0 = Eigen::Quaterniond(Eigen::AngleAxisd(uni(rng) * M_PI, axis.normalized()));
    truth.bed.mean_height_m = kBedMeanHeightM;
    for (int k = 0; k < 3; ++k) {
      const double lambda = 0.06 + 0.14 * uni(rng);
      const double dir = uni(rng) * 2 * M_PI;
      truth.bed.modes.push_back({2 * M_PI / lambda * std::cos(dir),
                                 2 * M_PI / lambda * std::sin(dir), 0.0015 + 0.0025 * uni(rng),
                                 uni(rng) * 2 * M_PI});
    }
    // Twin-driven: a level bed at the twin's surface (at the experiment start) for the LED
    // images' grains; the laser images and the skin follow the twin's surface over time.
    if (cfg.experiment_physics) {
      truth.bed.modes.clear();
      truth.bed.mean_height_m = cfg.experiment_physics->bed_height_at(plan_experiment(cfg).start_s);
    }
  }

  // Sample i of a group is taken at the packet's SCLK + i * period (SCLK time, ICD 4): in TAI
  // the spacing is the period divided by the SCLK rate.
  double sample_time(double t_packet, std::size_t i) const {
    return t_packet + static_cast<double>(i) * kGroupPeriodS / (1.0 + cfg.sclk_drift_ppm * 1e-6);
  }

  void fill_truth_times(EncodedPacket& p, double t_packet, double period_s) {
    for (std::size_t i = 0; i < p.samples.size(); ++i)
      p.samples[i].t_tai_ns = truth.clock.tai_ns(t_packet + i * period_s);
  }

  // The events of the experiment in the recording window (and SPIN_CMD wherever it falls).
  std::vector<std::pair<double, EventRecord>> event_timeline(Instruments& ins) {
    const double r = cfg.recorded_s;
    const ExperimentPlan plan = plan_experiment(cfg);
    const auto exp_id = plan.experiment_id;
    std::vector<std::pair<double, EventRecord>> ev;
    ev.emplace_back(plan.start_s, event_experiment(true, exp_id, cfg.experiment_kind));
    ev.emplace_back(rec_begin + 0.06 * r, event_light(0x0F, 0x03));
    ev.emplace_back(plan.pen_cmd_s, event_pen_cmd(static_cast<float>(plan.pen_target_m * 1e3),
                                                  static_cast<float>(plan.pen_speed_m_s * 1e3)));
    ins.set_penetrometer({plan.pen_cmd_s, plan.pen_target_m, plan.pen_speed_m_s});
    ev.emplace_back(rec_begin + 0.25 * r, event_vibrator(3, true, 40.0f, 20.0f));
    ev.emplace_back(rec_begin + 0.27 * r, event_vibrator(3, false, 40.0f, 20.0f));
    ev.emplace_back(cfg.spin_cmd_at_s, event_spin_cmd(static_cast<float>(cfg.spin_cmd_rpm)));
    const double bead_t = rec_begin + 0.5 * r;
    const float bead_gate_speed = 0.4875f;
    ev.emplace_back(bead_t, event_bead(0, 0.5f, bead_gate_speed));
    truth.bed.craters.push_back(bead_crater(ins, bead_t, bead_gate_speed));
    ev.emplace_back(rec_begin + 0.6 * r, event_gasjet(50, 600.0f));
    ev.emplace_back(rec_begin + 0.7 * r, event_door(true));
    ev.emplace_back(plan.stop_s, event_experiment(false, exp_id, cfg.experiment_kind));
    std::stable_sort(ev.begin(), ev.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    return ev;
  }

  // Injected anomaly: the stuck gyro axis repeats the first value it held in the window.
  std::optional<float> stuck_value;
  void stick_gyro_axis(int imu, double t_s, ImuSample& sample) {
    const auto& a = cfg.anomalies;
    if (!a.imu_stuck || *a.imu_stuck != imu || t_s < a.imu_stuck_from_s || t_s >= a.imu_stuck_to_s)
      return;
    if (!stuck_value) stuck_value = sample.gyro[a.imu_stuck_axis];
    sample.gyro[a.imu_stuck_axis] = *stuck_value;
  }

  // Injected anomaly: IMU B's gyro axis steps by an offset over the window.
  void offset_imu_b(int imu, double t_s, ImuSample& sample) const {
    const auto& a = cfg.anomalies;
    if (imu != 1 || a.imu_b_gyro_offset_rad_s == 0 || t_s < a.imu_b_gyro_from_s ||
        t_s >= a.imu_b_gyro_to_s)
      return;
    sample.gyro[a.imu_b_gyro_axis] += static_cast<float>(a.imu_b_gyro_offset_rad_s);
  }

  // The crater of a bead fired at t_s at the gate speed (BedCrater in truth.hpp: the model and
  // its sources). The bead flies along the muzzle axis (-Z) to the surface below the muzzle; the
  // centrifugal and Coriolis deflections over its ~0.25 s flight are below 10 um, neglected.
  BedCrater bead_crater(const Instruments& ins, double t_s, double speed_m_s) const {
    BedCrater c;
    c.x_m = lab.bead_muzzle.position_B.x();
    c.y_m = lab.bead_muzzle.position_B.y();
    const double z0 = truth.bed.height_m(c.x_m, c.y_m);
    c.t_s = t_s + std::max(0.0, lab.bead_muzzle.position_B.z() - z0) / speed_m_s;
    c.impact_speed_m_s = speed_m_s;
    c.bead_radius_m = 0.5 * lab.bead_diameter_m;
    c.bead_mass_kg = lab.bead_density_kg_m3 * 4.0 / 3.0 * M_PI * std::pow(c.bead_radius_m, 3);
    c.g_eff_m_s2 = ins.g_eff({c.x_m, c.y_m, z0}, c.t_s);
    const double pi2 = c.g_eff_m_s2 * c.bead_radius_m / (speed_m_s * speed_m_s);
    const double pi_v = 0.132 * std::pow(pi2, -0.51);  // Holsapple 1993, dry sand
    c.volume_m3 = pi_v * c.bead_mass_kg / Instruments::kBulkDensity;
    c.radius_m = 1.33 * std::cbrt(c.volume_m3);
    c.depth_m = 2.0 * c.volume_m3 / (M_PI * c.radius_m * c.radius_m);
    c.rim_height_m = c.depth_m / 3.0;
    return c;
  }

  std::vector<std::pair<double, EventRecord>> events;
  std::vector<EncodedPacket> event_packets;  // one per event, shared by VC 0 and the store

  void generate_recording() {
    Instruments ins(lab, truth.spin, truth.bed, cfg.seed);
    const auto& pen = lab.penetrometer;
    truth.penetration = {
        Instruments::kPenK1,       Instruments::kPenK2,
        Instruments::kBulkDensity, M_PI * 0.25 * pen.plate_diameter_m * pen.plate_diameter_m,
        pen.plate_diameter_m,      truth.bed.height_m(pen.axis_xy_B.x(), pen.axis_xy_B.y())};
    if (cfg.experiment_physics) ins.set_experiment_physics(&*cfg.experiment_physics);
    events = event_timeline(ins);
    for (const auto& [t, e] : events) {
      EncodedPacket p = encode_event(rec_seq, truth.clock.sclk_ticks(t), e);
      fill_truth_times(p, t, 0);
      event_packets.push_back(std::move(p));
    }
    auto& clk = truth.clock;
    // 10 Hz packet cadence for IMU (10 samples), ADCS, PEN (10 samples).
    const int n_ticks = static_cast<int>(std::floor(cfg.recorded_s * 10.0));
    for (int k = 0; k < n_ticks; ++k) {
      const double t = rec_begin + k * 0.1;
      const std::uint64_t sclk = clk.sclk_ticks(t);
      const double ready = t + 0.1 + kPlaybackMarginS;
      for (int imu = 0; imu < 2; ++imu) {
        std::vector<ImuSample> s;
        for (int i = 0; i < kGroupSamples; ++i) {
          const double ti = sample_time(t, static_cast<std::size_t>(i));
          s.push_back(ins.imu(imu, ti));
          stick_gyro_axis(imu, ti, s.back());
          offset_imu_b(imu, ti, s.back());
          if (imu == 0) {
            SpinState st;
            st.t_tai_ns = clk.tai_ns(ti);
            st.sclk_ticks = sclk + sample_offset_ticks(i, kGroupPeriodUs);
            st.omega_BN_B = truth.spin.omega_BN_B(ti);
            st.omega_dot_BN_B = truth.spin.omega_dot_BN_B(ti);
            st.q_BN = truth.spin.q_BN(ti);
            truth.spin_states.push_back(st);
          }
        }
        EncodedPacket p =
            encode_imu(rec_seq, imu == 0 ? kApidImuA : kApidImuB, sclk, kGroupPeriodUs, s);
        fill_truth_times(p, t, kGroupPeriodS / (1.0 + cfg.sclk_drift_ppm * 1e-6));
        store[p.apid].push_back({ready, std::move(p), false});
      }
      {
        EncodedPacket p = encode_adcs(rec_seq, sclk, ins.adcs(t));
        fill_truth_times(p, t, 0);
        store[kApidAdcs].push_back({ready, std::move(p), false});
      }
      {
        std::vector<PenSample> s;
        for (int i = 0; i < kGroupSamples; ++i) {
          const double ti = sample_time(t, static_cast<std::size_t>(i));
          s.push_back(ins.pen(ti));
          const auto& inj = cfg.anomalies;  // injected: a load cell offset
          if (ti >= inj.pen_force_from_s && ti < inj.pen_force_to_s)
            s.back().force_n += static_cast<float>(inj.pen_force_offset_n);
        }
        EncodedPacket p = encode_pen(rec_seq, sclk, kGroupPeriodUs, s);
        fill_truth_times(p, t, kGroupPeriodS / (1.0 + cfg.sclk_drift_ppm * 1e-6));
        store[kApidPen].push_back({ready, std::move(p), false});
      }
    }
    const int n_skin = static_cast<int>(std::floor(cfg.recorded_s * cfg.skin_rate_hz));
    for (int k = 0; k < n_skin; ++k) {
      const double t = rec_begin + k / cfg.skin_rate_hz;
      EncodedPacket p = encode_skin(rec_seq, clk.sclk_ticks(t), ins.skin(t));
      fill_truth_times(p, t, 0);
      store[kApidSkin].push_back({t + kPlaybackMarginS, std::move(p), false});
    }
    // Recorded copies of the events of the recording window.
    for (std::size_t i = 0; i < events.size(); ++i) {
      const double t = events[i].first;
      if (t < rec_begin || t >= rec_end) continue;
      const bool sent_realtime = cfg.realtime_events && t >= 0.0 && t < cfg.duration_s;
      store[kApidEvent].push_back({t + kPlaybackMarginS, event_packets[i], sent_realtime});
    }
    generate_images();
  }

  // A vibration pass (kind 3): the size-segregation drift over the experiment and its truth
  // (truth.hpp SegregationTruth), sampled every second of the experiment from every grain.
  void plan_segregation(const ImageRenderer& renderer) {
    auto& seg = truth.segregation;
    const ExperimentPlan plan = plan_experiment(cfg);
    seg.active = true;
    seg.t_on_s = plan.start_s;
    seg.t_off_s = plan.stop_s;
    seg.rate_m_s = kSegregationRateMS;
    seg.d_ref_m = std::sqrt(lab.grain_diameter_min_m * lab.grain_diameter_max_m);
    // About 56 %, 29 % and 15 % of the 1-10 mm d^-3 population (enough large grains to average).
    seg.class_edges_m = {lab.grain_diameter_min_m, 0.0015, 0.0025, lab.grain_diameter_max_m};
    const std::size_t classes = seg.class_edges_m.size() - 1;
    seg.class_grains.assign(classes, 0);
    seg.class_rate_m_s.assign(classes, 0.0);
    for (const auto& g : renderer.grains()) {
      const std::size_t c = seg.size_class(g.diameter_m);
      ++seg.class_grains[c];
      seg.class_rate_m_s[c] += g.v_B.z() + seg.rate_m_s * std::log(g.diameter_m / seg.d_ref_m);
    }
    for (std::size_t c = 0; c < classes; ++c)
      seg.class_rate_m_s[c] =
          seg.class_grains[c] ? seg.class_rate_m_s[c] / seg.class_grains[c] : NAN;
    seg.drift_trend_m_s = seg.class_rate_m_s.back() - seg.class_rate_m_s.front();
    const int steps = std::max(1, static_cast<int>(std::floor(seg.t_off_s - seg.t_on_s)));
    double st = 0, sd = 0, stt = 0, std_ = 0;
    for (int i = 0; i <= steps; ++i) {
      const double t = seg.t_on_s + (seg.t_off_s - seg.t_on_s) * i / steps;
      std::vector<double> sum(classes, 0.0);
      for (const auto& g : renderer.grains())
        sum[seg.size_class(g.diameter_m)] += renderer.grain_position_B(g, t).z();
      for (std::size_t c = 0; c < classes; ++c)
        seg.mean_height_m.push_back(seg.class_grains[c] ? sum[c] / seg.class_grains[c] : NAN);
      seg.t_s.push_back(t);
      seg.t_tai_ns.push_back(truth.clock.tai_ns(t));
      const double d =
          seg.mean_height_m[i * classes + classes - 1] - seg.mean_height_m[i * classes];
      st += t, sd += d, stt += t * t, std_ += t * d;
    }
    const double n = steps + 1.0;
    seg.trend_m_s = (n * std_ - st * sd) / (n * stt - st * st);
  }

  void generate_images() {
    ImageRenderer renderer(lab, truth.bed, cfg.seed ^ 0xA5A5A5A5ull, cfg.grains, rec_begin,
                           cfg.experiment_kind == 3 ? &truth.segregation : nullptr);
    if (cfg.experiment_kind == 3) plan_segregation(renderer);
    struct Shot {
      int camera;
      std::uint8_t illumination;
    };
    // LED images of grains and laser-line images of the bed: laser 2 (plane y = 0) seen by
    // camera 0, laser 1 (plane x = 0) seen by camera 2 (ICD 5). A vibration pass takes camera
    // 2's LED image together with camera 0's (one trigger): the stereo pair that puts grains in
    // 3D for the segregation product.
    const Shot cycle[] = {{0, 0x01}, {0, 0x04}, {1, 0x01}, {2, 0x02}, {2, 0x01}, {3, 0x01}};
    const Shot stereo_cycle[] = {{0, 0x01}, {2, 0x01}, {0, 0x04}, {1, 0x01}, {2, 0x02}, {3, 0x01}};
    const bool stereo = cfg.experiment_kind == 3;
    const int n = static_cast<int>(std::floor(cfg.recorded_s * cfg.image_rate_hz));
    for (int k = 0; k < n; ++k) {
      const int slot = stereo && k % 6 == 1 ? k - 1 : k;
      const double t = rec_begin + (slot + 0.5) / cfg.image_rate_hz;
      const Shot shot = stereo ? stereo_cycle[k % 6] : cycle[k % 6];
      if (shot.camera == cfg.lost_camera && t >= cfg.lost_camera_from_s && t < cfg.lost_camera_to_s)
        continue;  // lost on board: never downlinked
      const geometry::Camera& cam = lab.camera(shot.camera);
      TruthImage ti;
      ti.camera = static_cast<std::uint8_t>(shot.camera);
      ti.image_no = static_cast<std::uint32_t>(k + 1);
      ti.illumination = shot.illumination;
      ti.exposure_us = shot.illumination == 0x01 ? 2000 : 5000;
      ti.encoding = (k % cfg.raw_image_every == cfg.raw_image_every - 1) ? 0 : (k % 2 == 0 ? 1 : 2);
      ti.width = static_cast<std::uint16_t>(cam.width_px);
      ti.height = static_cast<std::uint16_t>(cam.height_px);
      const std::uint64_t noise_seed = cfg.seed * 1000003ull + static_cast<std::uint64_t>(k);
      // twin-driven: the laser draws the twin's (level) bed surface at the image's time
      BedProfile twin_bed;
      if (cfg.experiment_physics) twin_bed.mean_height_m = cfg.experiment_physics->bed_height_at(t);
      cv::Mat img = shot.illumination == 0x01
                        ? renderer.render_led(cam, t, noise_seed, ti.grains)
                        : renderer.render_laser(cam, lab.laser(shot.illumination == 0x02 ? 1 : 2),
                                                t, noise_seed, ti.laser_line,
                                                cfg.experiment_physics ? &twin_bed : nullptr);
      ti.bytes = ImageRenderer::encode(img, ti.encoding);
      ti.sclk_ticks = truth.clock.sclk_ticks(t);
      ti.t_tai_ns = truth.clock.tai_ns(t);
      ImageHeader h{ti.camera,   ti.image_no, ti.exposure_us, ti.illumination,
                    ti.encoding, ti.width,    ti.height};
      PendingImage pi;
      pi.ready_s = t + kPlaybackMarginS;
      pi.segments = encode_image(rec_seq, ti.sclk_ticks, h, ti.bytes);
      ti.segments = static_cast<std::uint32_t>(pi.segments.size());
      pi.truth = std::move(ti);
      images.push_back(std::move(pi));
    }
  }

  void generate_realtime() {
    auto& clk = truth.clock;
    const double t_end = t_begin + cfg.duration_s;
    std::mt19937_64 rng(cfg.seed * 31 + static_cast<std::uint64_t>(cfg.pass_number));
    std::normal_distribution<double> gauss(0.0, 1.0);
    std::uint32_t generated = 0;
    double soc = 0.82;
    for (double t = t_begin; t < t_end; t += 1.0) {
      HkRecord r;
      r.mode = 3;  // downlink
      r.experiment_id = static_cast<std::uint16_t>(1 + cfg.seed % 60000);
      soc -= 2e-5;
      r.battery_soc = static_cast<float>(soc);
      r.battery_v = static_cast<float>(7.2 + 1.2 * soc + 0.01 * gauss(rng));
      const double base[6] = {18.0, 18.5, 19.0, 18.2, 24.0, 21.0};
      for (int i = 0; i < 6; ++i) r.temp_c[i] = static_cast<float>(base[i] + 0.05 * gauss(rng));
      const auto& inj = cfg.anomalies;  // injected: a temperature beyond its limit
      if (inj.hk_temp_channel && t >= inj.hk_temp_from_s && t < inj.hk_temp_to_s)
        r.temp_c[*inj.hk_temp_channel] += static_cast<float>(inj.hk_temp_offset_c);
      r.spin_cmd_rpm = static_cast<float>(t >= cfg.spin_cmd_at_s ? cfg.spin_cmd_rpm : cfg.spin_rpm);
      r.store_used_mb =
          static_cast<float>(std::max(0.0, 40.0 * (1.0 - (t - t_begin) / cfg.duration_s)));
      // Packets generated on board so far: real-time ones plus the recorded ones closed by now
      // (all recording windows lie before this pass in pass 2+).
      generated += 1;  // HK packets so far, this one included
      std::uint64_t recorded = static_cast<std::uint64_t>(std::floor((t - t_begin) / 10.0)) + 1;
      for (const auto& e : events) recorded += e.first <= t ? 1 : 0;  // TIMECORR above, events
      for (const auto& [apid, q] : store) {
        if (apid == kApidEvent) continue;  // counted once above
        for (const auto& p : q) recorded += p.ready_s - kPlaybackMarginS <= t ? 1 : 0;
      }
      for (const auto& im : images)
        recorded += im.ready_s - kPlaybackMarginS <= t ? im.segments.size() : 0;
      r.packets_generated = static_cast<std::uint32_t>(generated + recorded);
      r.sw_errors = 0;
      EncodedPacket p = encode_hk(rt_seq, clk.sclk_ticks(t), r);
      fill_truth_times(p, t, 0);
      realtime.push_back({t, std::move(p), false});
    }
    // TIMECORR at 0.1 Hz at PPS edges (whole TAI seconds); SCLK latched at the same edge.
    for (double t = t_begin; t < t_end; t += 10.0) {
      const auto& inj = cfg.anomalies;  // injected: a bad GPS fix offsets the reported TAI
      const bool off = t >= inj.timecorr_offset_from_s && t < inj.timecorr_offset_to_s;
      const auto offset_ns =
          off ? static_cast<std::int64_t>(std::llround(inj.timecorr_offset_ns)) : 0;
      EncodedPacket p = encode_timecorr(rt_seq, clk.sclk_ticks(t), clk.tai_ns(t) + offset_ns);
      fill_truth_times(p, t, 0);
      realtime.push_back({t, std::move(p), false});
    }
    if (cfg.realtime_events) {
      for (std::size_t i = 0; i < events.size(); ++i) {
        const double t = events[i].first;
        if (t >= t_begin && t < t_end) realtime.push_back({t, event_packets[i], false});
      }
    }
    std::stable_sort(realtime.begin(), realtime.end(),
                     [](const Pending& a, const Pending& b) { return a.ready_s < b.ready_s; });
  }

  // APIDs the configuration leaves out are never generated: drop them from every queue.
  void omit_apids() {
    const auto omitted = [&](std::uint16_t apid) {
      return std::find(cfg.omit_apids.begin(), cfg.omit_apids.end(), apid) != cfg.omit_apids.end();
    };
    for (auto& [apid, q] : store)
      if (omitted(apid)) q.clear();
    realtime.erase(std::remove_if(realtime.begin(), realtime.end(),
                                  [&](const Pending& p) { return omitted(p.packet.apid); }),
                   realtime.end());
    if (omitted(kApidImage)) images.clear();
  }

  // Pass 2+: the store dumps again the earliest part of what pass 1 dumped.
  void select_redumps() {
    for (auto& [apid, q] : store) {
      const auto keep = static_cast<std::size_t>(std::ceil(cfg.redump_fraction * q.size()));
      q.resize(std::min(keep, q.size()));
      for (auto& p : q) {
        p.duplicate = true;
        p.ready_s = t_begin;
      }
    }
    const auto keep = static_cast<std::size_t>(std::ceil(cfg.redump_fraction * images.size()));
    images.resize(std::min(keep, images.size()));
    for (auto& im : images) {
      im.truth.redump = true;
      im.ready_s = t_begin;
    }
  }

  void queue(std::uint8_t vc, Pending& p) {
    encoder.queue_packet(vc, p.packet.bytes);
    TruthPacket tp{
        p.packet.apid,
        vc,
        static_cast<std::uint16_t>(((p.packet.bytes[2] & 0x3F) << 8) | p.packet.bytes[3]),
        p.packet.sclk_ticks,
        p.duplicate,
        p.packet.bytes.size()};
    truth.packets.push_back(tp);
    ++truth.packets_per_apid[p.packet.apid];
    if (p.duplicate) ++truth.packets_redumped;
    for (auto& s : p.packet.samples) {
      s.vc = vc;
      s.redump = p.duplicate;
      s.packet_index = truth.packets.size() - 1;
      truth.samples.push_back(std::move(s));
    }
  }

  bool pull_science(double t) {
    for (std::size_t tries = 0; tries <= store_order.size(); ++tries) {
      auto& q = store[store_order[rr]];
      if (chunk_left > 0 && !q.empty() && q.front().ready_s <= t) {
        queue(kVcScience, q.front());
        q.pop_front();
        --chunk_left;
        return true;
      }
      rr = (rr + 1) % store_order.size();
      chunk_left = cfg.playback_chunk_packets;
    }
    return false;
  }

  bool pull_image(double t) {
    if (images.empty() || images.front().ready_s > t) return false;
    PendingImage& im = images.front();
    for (auto& seg : im.segments) {
      Pending p{im.ready_s, std::move(seg), im.truth.redump};
      queue(kVcImages, p);
    }
    im.truth.vc = kVcImages;
    if (im.truth.redump) ++truth.images_redumped;
    truth.images.push_back(std::move(im.truth));
    images.pop_front();
    return true;
  }

  static constexpr std::uint8_t kVcRealTime = 0, kVcImages = 1, kVcScience = 2, kVcIdle = 7;
  static constexpr std::size_t kFrameData = 1107;

  void report_progress(double fraction) {
    const int pct = static_cast<int>(std::floor(fraction * 100.0));
    if (pct != last_percent && progress_cb) {
      last_percent = pct;
      progress_cb(std::min(1.0, fraction));
    }
  }

  // One frame slot; false once the pass is over.
  bool next_frame(std::vector<std::uint8_t>& out) {
    if (finished) return false;
    const double t = t_begin + static_cast<double>(frame_index) * 1279.0 * 8.0 / cfg.bit_rate_bps;
    if (!ending && t >= t_begin + cfg.duration_s) ending = true;
    if (!ending) {
      while (rt_next < realtime.size() && realtime[rt_next].ready_s <= t)
        queue(kVcRealTime, realtime[rt_next++]);
      while (encoder.pending_bytes(kVcScience) < kFrameData && pull_science(t)) {
      }
      while (encoder.pending_bytes(kVcImages) < kFrameData && pull_image(t)) {
      }
      report_progress((t - t_begin) / cfg.duration_s);
    }
    const bool has0 = encoder.pending_bytes(kVcRealTime) > 0;
    const bool has1 = encoder.pending_bytes(kVcImages) > 0;
    const bool has2 = encoder.pending_bytes(kVcScience) > 0;
    if (ending && !has0 && !has1 && !has2) {
      finish();
      return false;
    }
    std::uint8_t vc = kVcIdle;
    if (has0)
      vc = kVcRealTime;
    else if (has1 && has2)
      vc = (vc1_turn = !vc1_turn) ? kVcImages : kVcScience;
    else if (has1)
      vc = kVcImages;
    else if (has2)
      vc = kVcScience;
    const std::size_t frame_start = out.size();
    encoder.emit_frame(vc, out);
    // Injected burst of frame loss: the CADU is sent but never received.
    const auto& inj = cfg.anomalies;
    if (inj.drop_burst_s > 0 && t >= inj.drop_burst_from_s &&
        t < inj.drop_burst_from_s + inj.drop_burst_s)
      out.resize(frame_start);
    // Injected RS symbol errors: the CADU is 4 sync bytes then 5 codewords interleaved symbol by
    // symbol (131.0-B 4.3: symbol j of codeword i at i + 5 j); n symbols wrong in each.
    if (inj.rs_errors_s > 0 && t >= inj.rs_errors_from_s &&
        t < inj.rs_errors_from_s + inj.rs_errors_s && out.size() == frame_start + 1279) {
      for (int j = 0; j < inj.rs_symbol_errors; ++j)
        for (int i = 0; i < 5; ++i) out[frame_start + 4 + i + 5 * (7 * j + 3)] ^= 0x5A;
      ++truth.rs_damaged_cadus;
    }
    ++truth.cadus;
    if (vc == kVcIdle) ++truth.idle_cadus;
    ++frame_index;
    return true;
  }

  void finish() {
    finished = true;
    truth.packets_left_in_store = 0;
    for (const auto& [apid, q] : store) truth.packets_left_in_store += q.size();
    for (const auto& im : images) truth.packets_left_in_store += im.segments.size();
    last_percent = -1;
    report_progress(1.0);
  }
};

PassEmulator::PassEmulator(PassConfig config) : impl_(std::make_unique<Impl>(std::move(config))) {}
PassEmulator::~PassEmulator() = default;

const PassConfig& PassEmulator::config() const {
  return impl_->cfg;
}

bool PassEmulator::next_chunk(std::vector<std::uint8_t>& out, std::size_t max_bytes) {
  const std::size_t start = out.size();
  while (out.size() - start < max_bytes) {
    if (!impl_->next_frame(out)) break;
  }
  impl_->damage(out, start);
  return !impl_->finished || out.size() > start;
}

void PassEmulator::write_to_file(const std::filesystem::path& path) {
  std::ofstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error(path.string() + ": cannot open for writing");
  std::vector<std::uint8_t> buf;
  while (true) {
    buf.clear();
    const bool more = next_chunk(buf, 1279 * 256);
    f.write(reinterpret_cast<const char*>(buf.data()), static_cast<std::streamsize>(buf.size()));
    if (!f) throw std::runtime_error(path.string() + ": write failed");
    if (!more || buf.empty()) break;
  }
}

std::vector<std::uint8_t> PassEmulator::run_to_bytes() {
  std::vector<std::uint8_t> out;
  while (next_chunk(out, 1279 * 1024)) {
    if (done()) break;
  }
  return out;
}

bool PassEmulator::done() const {
  return impl_->finished;
}

double PassEmulator::progress() const {
  if (impl_->finished) return 1.0;
  const double t = static_cast<double>(impl_->frame_index) * seconds_per_cadu();
  return std::min(1.0, t / impl_->cfg.duration_s);
}

void PassEmulator::set_progress_callback(std::function<void(double)> callback) {
  impl_->progress_cb = std::move(callback);
}

const PassTruth& PassEmulator::truth() const {
  return impl_->truth;
}

const FaultReport& PassEmulator::fault_report() const {
  return impl_->fault_report;
}

}  // namespace aosat::emulator
