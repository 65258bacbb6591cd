// Automated anomaly checks of a finished pass product (issue 20 item 3): rules declared in a
// config (configs/checks.toml, the embedded default), evaluated on the product's tables read
// through products/, anomalies returned as products::Anomaly (stored by products/ in
// /anomalies and the catalogue). Knows nothing of DDS. Rules and their defaults: docs/checks.md.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "aosat/products/anomalies.hpp"

namespace aosat::checks {

class CheckError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class Severity { kWarning, kCritical };
const char* severity_name(Severity s);

// A range [min, max]; either end may be open.
struct Band {
  std::optional<double> min, max;
  bool contains(double v) const { return (!min || v >= *min) && (!max || v <= *max); }
  bool set() const { return min || max; }
};

// Rules on one field of one stream (a [[field]] table), in the field's physical unit.
struct FieldRule {
  std::string name;                          // rule name (default "<stream>.<field>")
  std::string stream;                        // e.g. "HK", "IMU_A", "EVENT_SPIN_CMD"
  std::string field;                         // dictionary field name, e.g. "temp_c"
  std::vector<std::size_t> elements;         // elements of an array field to check; empty: all
  Band warning, critical;                    // outside warning: warning; outside critical: critical
  std::optional<double> max_rate_per_s;      // |dv/dt| between consecutive samples
  std::optional<std::size_t> stuck_samples;  // this many identical samples in a row
  std::optional<double> stuck_s;             // or identical over this long
  std::optional<double> max_gap_s;           // expected cadence: no gap longer than this
  Severity rate_severity = Severity::kWarning;
  Severity stuck_severity = Severity::kWarning;
  Severity gap_severity = Severity::kWarning;
  std::string where;  // "file:line" of the rule
};

// The pass-level checks ([pass], [spin], [penetrometer], [imu_pair], [twin], [dictionary]).
struct PassRules {
  // Frame loss: frames lost in VC counter gaps / (data frames received + lost) (DecodeStats).
  std::optional<double> frame_loss_warning = 1e-3, frame_loss_critical = 1e-2;
  // Dated by the holes in the packet sequence counts of the real-time streams (VC 0 only: HK,
  // TIMECORR); holes that overlap or lie within merge_s are one anomaly.
  double frame_loss_merge_s = 10.0;
  // RS: codeblocks that needed correction / codeblocks decoded.
  std::optional<double> rs_corrected_warning = 0.05, rs_corrected_critical = 0.5;
  // Time correlation: RMS residual of a clock segment, and a new segment (clock jump).
  std::optional<double> time_residual_warning_ns = 5.0e4, time_residual_critical_ns = 2.0e5;
  std::optional<Severity> clock_jump = Severity::kCritical;
  // Spin rate (|omega|) against the last SPIN_CMD target.
  bool spin_enabled = true;
  double spin_tolerance_fraction = 0.05;
  double spin_min_ramp_rpm_s = 0.002;
  double spin_settle_s = 10.0;
  Severity spin_severity = Severity::kCritical;
  // Penetrometer: force with the rod at home, position beyond the stroke.
  bool pen_enabled = true;
  double pen_home_mm = 1.0;
  double pen_home_force_n = 1e-3;
  double pen_stroke_mm = 180.0;  // ICD 5
  Severity pen_severity = Severity::kWarning;
  // IMU A against IMU B: gyro difference per axis, averaged over imu_window_s.
  bool imu_pair_enabled = true;
  double imu_max_gyro_difference_rad_s = 1e-3;
  double imu_window_s = 1.0;
  Severity imu_pair_severity = Severity::kWarning;
  // Twin residuals beyond n sigma (from /twin runs).
  bool twin_enabled = true;
  double twin_n_sigma = 5.0;
  // Violations within merge_s of each other are one anomaly (a model that is off over a whole
  // stroke is one finding, not one per dip of its residual below the limit).
  double twin_merge_s = 10.0;
  Severity twin_severity = Severity::kWarning;
  // Rows the product flagged out of the dictionary's range (kept by ingest).
  bool dictionary_range_enabled = true;
  Severity dictionary_range_severity = Severity::kCritical;
};

struct CheckConfig {
  std::string source = "embedded";
  std::vector<FieldRule> fields;
  PassRules pass;
};

// TOML: unknown keys rejected, errors "file:line: key: message" (config::ConfigError).
CheckConfig parse_check_config(const std::string& text, const std::string& source_name);
CheckConfig load_check_config(const std::filesystem::path& path);
CheckConfig default_check_config();  // configs/checks.toml as embedded at build time

struct CheckReport {
  std::vector<products::Anomaly> anomalies;  // by start time; ids "<pass_id>-<n>"
  std::vector<std::string> evaluated;        // rules run ("hk_temp_walls", "spin_command", ...)
  std::vector<std::string> skipped;          // "rule: why"
};

// Runs every rule on the finished product. Throws CheckError naming the rule and file for a
// rule that names a stream or field the product does not have; products::ProductError for an
// unreadable product.
CheckReport run_checks(const std::filesystem::path& pass_h5, const CheckConfig& config);

}  // namespace aosat::checks
