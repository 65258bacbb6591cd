// Spacecraft emulator of one ground-station pass (ICD sections 3-5): instruments with seeded
// noise, hand-written packet serialisation per APID from the ICD (not from ingest's dictionary:
// the two cross-check), real-time VC 0, playback of older recorded science on VC 2 and images on
// VC 1 (out of order across APIDs), idle fill, and a CADU stream through LinkEncoder.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "aosat/emulator/anomaly_injection.hpp"
#include "aosat/emulator/fault_injection.hpp"
#include "aosat/emulator/truth.hpp"
#include "aosat/geometry/geometry.hpp"

namespace aosat::emulator {

// Tabulated physics of the pass's penetrometer experiment, from a twin run (`aosat emulate
// --twin-materials`: replay::rehearse_experiment). Where given it replaces the analytic models
// (emulator/README.md "Twin-driven mode"): the PEN force, and the bed surface that the laser
// images are drawn at and the skin's columns stand on (a level bed at that height). Linear
// interpolation between the samples; before the first and after the last the end values hold.
// The emulator knows nothing of the twin: these are plain numbers.
struct ExperimentPhysics {
  std::vector<double> t_s;            // emulator time (s from pass 1 start), ascending
  std::vector<double> plate_force_n;  // noiseless PEN force_n (+ = compression)
  std::vector<double> bed_height_m;   // bed surface z_B
  std::string description;            // where the numbers come from (for the truth file)

  double plate_force_at(double t_s) const;
  double bed_height_at(double t_s) const;
  void validate() const;  // throws std::invalid_argument naming the field
};

// Units in the names; ranges are checked by validate() (and by the TOML loader).
struct PassConfig {
  std::uint64_t seed = 1;
  int pass_number = 1;              // 2+: re-dumps part of pass 1's playback (duplicates)
  double redump_fraction = 0.3;     // of pass 1's playback packets, in pass 2+
  double pass_interval_s = 5400.0;  // start of pass 2+ after pass 1's start (about an orbit)
  double duration_s = 600.0;        // 10 min LEO pass
  double bit_rate_bps = 1.0e6;      // 0.25 .. 2 Mbit/s (ICD 1)
  // Time origin of the whole emulated mission (t = 0): the start of pass 1.
  std::int64_t pass_start_tai_ns = 850435200000000000;  // 2026-12-13T12:00:00 TAI (J2000 TAI ns)
  double sclk_at_start_s = 31536000.0;  // SCLK reading at pass start (about a year after epoch)
  double sclk_drift_ppm = 20.0;         // |drift| <= 50 ppm (ICD 3)
  bool clock_jump = false;
  double clock_jump_at_s = 300.0;  // pass time of the jump
  double clock_jump_s = 0.5;       // SCLK step
  // Recorded science played back in this pass: recorded over
  // [-playback_age_s, -playback_age_s + recorded_s] (seconds from pass start).
  double playback_age_s = 120.0;
  double recorded_s = 600.0;     // default = duration
  double spin_rpm = 0.25;        // commanded at the start
  double spin_cmd_at_s = 120.0;  // SPIN_CMD time (pass time; negative = in the recording)
  double spin_cmd_rpm = 0.5;
  double spin_ramp_rpm_s = 0.005;
  double skin_rate_hz = 10.0;         // 10 .. 100 (ICD 4)
  double image_rate_hz = 0.5;         // about 0.5 .. 2
  std::uint32_t raw_image_every = 8;  // every Nth image raw, the others PNG/JPEG alternately
  std::uint32_t grains = 60;          // grains rendered in LED images
  bool realtime_events = true;        // events of the pass time also on VC 0
  std::uint32_t playback_chunk_packets = 20;  // store dump granularity per APID
  // Channel faults applied to the CADU stream as it is produced (FaultInjector, seeded);
  // truncate_to_bytes is not supported here (cut the stream yourself).
  std::optional<FaultConfig> faults;
  // Anomalies injected on purpose for the checks (anomaly_injection.hpp; [anomalies] table).
  AnomalyInjection anomalies;
  // Kind of the pass's experiment (its EXPERIMENT start/stop events, ICD 0x050): 1 settle,
  // 2 penetrometer, 3 vibration, 4 gas jet, 5 bead impact, 6 coupon. The device commands of the
  // timeline (PEN_CMD, BEAD, ...) are issued whatever the kind.
  std::uint8_t experiment_kind = 2;
  // APIDs left out of the link altogether (never generated on board), e.g. 0x020, 0x021, 0x022
  // for a pass without IMU and ADCS samples (images only).
  std::vector<std::uint16_t> omit_apids;
  // Images of camera lost_camera (0..3; -1: none) recorded in [lost_camera_from_s,
  // lost_camera_to_s) are lost: never downlinked (their image numbers stay unused).
  int lost_camera = -1;
  double lost_camera_from_s = 0.0, lost_camera_to_s = 0.0;
  // The laboratory the pass is made in; the nominal one of ICD 5 when empty (TOML key
  // geometry_file: a configs/geometry.toml-style file).
  std::optional<geometry::Laboratory> laboratory;
  // The penetrometer experiment's physics from a twin run instead of the analytic models.
  std::optional<ExperimentPhysics> experiment_physics;

  void validate() const;  // throws std::invalid_argument naming the parameter and the bound
};

// The pass's penetrometer experiment as the emulator will fly it (its EVENTs): what a rehearsal
// of it in the twin needs. Times are emulator time (s from pass 1 start).
struct ExperimentPlan {
  std::uint16_t experiment_id = 0;
  double start_s = 0.0, stop_s = 0.0;  // EVENT_EXPERIMENT start and stop
  double pen_cmd_s = 0.0, pen_target_m = 0.0, pen_speed_m_s = 0.0;  // the one PEN_CMD
  SpinProfile spin;                // the spin rate profile (attitude not drawn)
  double bed_mean_height_m = 0.0;  // the analytic bed's mean surface height z_B
};
ExperimentPlan plan_experiment(const PassConfig& config);

// Reads configs/emulator.toml ([pass] table, every key optional, and the optional [anomalies]
// table; unknown keys rejected with file:line:key); values not given keep PassConfig's defaults.
PassConfig load_pass_config(const std::filesystem::path& toml_file);
PassConfig parse_pass_config(const std::string& toml_text, const std::string& source_name);

class PassEmulator {
 public:
  explicit PassEmulator(PassConfig config);
  ~PassEmulator();
  PassEmulator(const PassEmulator&) = delete;
  PassEmulator& operator=(const PassEmulator&) = delete;

  const PassConfig& config() const;
  // Appends whole CADUs (1279 bytes each) to out until at least max_bytes were added or the pass
  // is over; returns false once nothing more is to come. Stream at the link rate with
  // seconds_per_cadu(), or as fast as possible.
  bool next_chunk(std::vector<std::uint8_t>& out, std::size_t max_bytes = 1279 * 64);
  // Runs the whole pass into a file / into memory.
  void write_to_file(const std::filesystem::path& path);
  std::vector<std::uint8_t> run_to_bytes();

  bool done() const;
  double progress() const;  // 0..1, pass time
  // Called with the fraction done (0..1) about every 1 % of the pass, and with 1.0 at the end.
  void set_progress_callback(std::function<void(double)> callback);
  double seconds_per_cadu() const { return 1279.0 * 8.0 / config().bit_rate_bps; }

  // Grows as the pass runs; complete once done().
  const PassTruth& truth() const;
  // With PassConfig::faults: what the injector did to every CADU so far (offsets in the
  // damaged stream as delivered).
  const FaultReport& fault_report() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace aosat::emulator
