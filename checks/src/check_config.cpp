// configs/checks.toml -> CheckConfig (checks.hpp). Every key is declared here with its default;
// unknown keys are rejected with file:line:key (aosat::config).
#include <fstream>
#include <sstream>

#include "aosat/checks/checks.hpp"
#include "aosat/common/toml_config.hpp"

namespace aosat::embedded {
extern const char* const checks_toml;
}

namespace aosat::checks {

const char* severity_name(Severity s) {
  return s == Severity::kCritical ? "critical" : "warning";
}

namespace {

Severity severity(const config::Table& t, std::string_view key, Severity fallback) {
  if (!t.has(key)) return fallback;
  const std::string v = t.string(key);
  if (v == "warning") return Severity::kWarning;
  if (v == "critical") return Severity::kCritical;
  t.fail(key, "'" + v + "' is neither \"warning\" nor \"critical\"");
}

std::optional<double> opt_number(const config::Table& t, std::string_view key,
                                 std::optional<double> fallback, double lo, double hi) {
  if (!t.has(key)) return fallback;
  return t.number_in(key, lo, hi);
}

FieldRule parse_field(const config::Table& t, const std::string& source) {
  t.allow_only({"name", "stream", "field", "elements", "warning_min", "warning_max", "critical_min",
                "critical_max", "max_rate_per_s", "rate_severity", "stuck_samples", "stuck_s",
                "stuck_severity", "max_gap_s", "gap_severity"});
  FieldRule r;
  r.stream = t.string("stream");
  r.field = t.string("field");
  r.name = t.string_or("name", r.stream + "." + r.field);
  {
    std::string w = config::where(t.raw(), source, "field");
    r.where = w.substr(0, w.rfind(':'));  // "file:line"
  }
  if (t.has("elements")) {
    for (double e : t.numbers("elements")) {
      if (e < 0 || e != static_cast<double>(static_cast<std::size_t>(e)))
        t.fail("elements", "must be whole numbers >= 0");
      r.elements.push_back(static_cast<std::size_t>(e));
    }
  }
  const double big = 1e300;
  r.warning.min = opt_number(t, "warning_min", std::nullopt, -big, big);
  r.warning.max = opt_number(t, "warning_max", std::nullopt, -big, big);
  r.critical.min = opt_number(t, "critical_min", std::nullopt, -big, big);
  r.critical.max = opt_number(t, "critical_max", std::nullopt, -big, big);
  if (r.warning.min && r.warning.max && *r.warning.min > *r.warning.max)
    t.fail("warning_max", "is below warning_min");
  if (r.critical.min && r.critical.max && *r.critical.min > *r.critical.max)
    t.fail("critical_max", "is below critical_min");
  if (r.critical.min && r.warning.min && *r.critical.min > *r.warning.min)
    t.fail("critical_min", "is inside the warning band (above warning_min)");
  if (r.critical.max && r.warning.max && *r.critical.max < *r.warning.max)
    t.fail("critical_max", "is inside the warning band (below warning_max)");
  r.max_rate_per_s = opt_number(t, "max_rate_per_s", std::nullopt, 0, big);
  r.rate_severity = severity(t, "rate_severity", r.rate_severity);
  if (t.has("stuck_samples")) {
    const auto n = t.integer("stuck_samples");
    if (n < 2) t.fail("stuck_samples", "must be at least 2");
    r.stuck_samples = static_cast<std::size_t>(n);
  }
  r.stuck_s = opt_number(t, "stuck_s", std::nullopt, 0, big);
  r.stuck_severity = severity(t, "stuck_severity", r.stuck_severity);
  r.max_gap_s = opt_number(t, "max_gap_s", std::nullopt, 0, big);
  r.gap_severity = severity(t, "gap_severity", r.gap_severity);
  if (!r.warning.set() && !r.critical.set() && !r.max_rate_per_s && !r.stuck_samples &&
      !r.stuck_s && !r.max_gap_s)
    t.fail("field", "rule '" + r.name + "' checks nothing (no limits, rate, stuck or gap)");
  return r;
}

}  // namespace

CheckConfig parse_check_config(const std::string& text, const std::string& source_name) {
  const toml::table root = config::parse(text, source_name);
  const config::Table top(root, source_name);
  top.allow_only({"pass", "spin", "penetrometer", "imu_pair", "twin", "dictionary_range", "field"});
  CheckConfig c;
  c.source = source_name;
  PassRules& p = c.pass;
  if (const auto t = top.sub_if("pass")) {
    t->allow_only({"frame_loss_warning", "frame_loss_critical", "frame_loss_merge_s",
                   "rs_corrected_warning", "rs_corrected_critical", "time_residual_warning_ns",
                   "time_residual_critical_ns", "clock_jump"});
    p.frame_loss_warning = opt_number(*t, "frame_loss_warning", p.frame_loss_warning, 0, 1);
    p.frame_loss_critical = opt_number(*t, "frame_loss_critical", p.frame_loss_critical, 0, 1);
    p.frame_loss_merge_s = t->number_in_or("frame_loss_merge_s", 0, 1e6, p.frame_loss_merge_s);
    p.rs_corrected_warning = opt_number(*t, "rs_corrected_warning", p.rs_corrected_warning, 0, 1);
    p.rs_corrected_critical =
        opt_number(*t, "rs_corrected_critical", p.rs_corrected_critical, 0, 1);
    p.time_residual_warning_ns =
        opt_number(*t, "time_residual_warning_ns", p.time_residual_warning_ns, 0, 1e12);
    p.time_residual_critical_ns =
        opt_number(*t, "time_residual_critical_ns", p.time_residual_critical_ns, 0, 1e12);
    if (t->has("clock_jump")) {
      if (t->string("clock_jump") == "off")
        p.clock_jump.reset();
      else
        p.clock_jump = severity(*t, "clock_jump", Severity::kCritical);
    }
  }
  if (const auto t = top.sub_if("spin")) {
    t->allow_only({"enabled", "tolerance_fraction", "min_ramp_rpm_s", "settle_s", "severity"});
    p.spin_enabled = t->boolean_or("enabled", p.spin_enabled);
    p.spin_tolerance_fraction =
        t->number_in_or("tolerance_fraction", 1e-6, 10, p.spin_tolerance_fraction);
    p.spin_min_ramp_rpm_s = t->number_in_or("min_ramp_rpm_s", 1e-6, 10, p.spin_min_ramp_rpm_s);
    p.spin_settle_s = t->number_in_or("settle_s", 0, 1e5, p.spin_settle_s);
    p.spin_severity = severity(*t, "severity", p.spin_severity);
  }
  if (const auto t = top.sub_if("penetrometer")) {
    t->allow_only({"enabled", "home_mm", "home_force_n", "stroke_mm", "severity"});
    p.pen_enabled = t->boolean_or("enabled", p.pen_enabled);
    p.pen_home_mm = t->number_in_or("home_mm", 0, 1e3, p.pen_home_mm);
    p.pen_home_force_n = t->number_in_or("home_force_n", 0, 1e6, p.pen_home_force_n);
    p.pen_stroke_mm = t->number_in_or("stroke_mm", 0, 1e4, p.pen_stroke_mm);
    p.pen_severity = severity(*t, "severity", p.pen_severity);
  }
  if (const auto t = top.sub_if("imu_pair")) {
    t->allow_only({"enabled", "max_gyro_difference_rad_s", "window_s", "severity"});
    p.imu_pair_enabled = t->boolean_or("enabled", p.imu_pair_enabled);
    p.imu_max_gyro_difference_rad_s =
        t->number_in_or("max_gyro_difference_rad_s", 0, 100, p.imu_max_gyro_difference_rad_s);
    p.imu_window_s = t->number_in_or("window_s", 1e-3, 1e4, p.imu_window_s);
    p.imu_pair_severity = severity(*t, "severity", p.imu_pair_severity);
  }
  if (const auto t = top.sub_if("twin")) {
    t->allow_only({"enabled", "n_sigma", "merge_s", "severity"});
    p.twin_enabled = t->boolean_or("enabled", p.twin_enabled);
    p.twin_n_sigma = t->number_in_or("n_sigma", 0.1, 1e6, p.twin_n_sigma);
    p.twin_merge_s = t->number_in_or("merge_s", 0, 1e6, p.twin_merge_s);
    p.twin_severity = severity(*t, "severity", p.twin_severity);
  }
  if (const auto t = top.sub_if("dictionary_range")) {
    t->allow_only({"enabled", "severity"});
    p.dictionary_range_enabled = t->boolean_or("enabled", p.dictionary_range_enabled);
    p.dictionary_range_severity = severity(*t, "severity", p.dictionary_range_severity);
  }
  for (const auto& f : top.array_of_tables("field"))
    c.fields.push_back(parse_field(f, source_name));
  for (std::size_t i = 0; i < c.fields.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (c.fields[i].name == c.fields[j].name)
        throw config::ConfigError(c.fields[i].where + ": name: rule '" + c.fields[i].name +
                                  "' declared twice (first at " + c.fields[j].where + ")");
  return c;
}

CheckConfig load_check_config(const std::filesystem::path& path) {
  std::ifstream f(path);
  if (!f) throw config::ConfigError(path.string() + ": cannot open check config");
  std::stringstream ss;
  ss << f.rdbuf();
  return parse_check_config(ss.str(), path.string());
}

CheckConfig default_check_config() {
  CheckConfig c = parse_check_config(embedded::checks_toml, "configs/checks.toml");
  c.source = "embedded";
  return c;
}

}  // namespace aosat::checks
