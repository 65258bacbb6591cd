// Incremental per-field rules (field_monitor.hpp). The state of each rule is what a pass over
// the TAI-sorted rows keeps between two rows: the open run of violations (limits, rate), the
// current run of identical values (stuck) and the previous sample time (rate, cadence).
#include "aosat/checks/field_monitor.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <optional>
#include <variant>

#include "rule_parts.hpp"

namespace aosat::checks {

using detail::Merger;
using detail::num;
using detail::proto;
using products::Anomaly;

namespace {

// One element of the field: every rule's state.
struct ElementState {
  std::string fname, label;
  std::unique_ptr<Merger> limits, rate;
  // stuck: the current run of identical values
  bool run_open = false;
  double run_value = 0.0;
  std::int64_t run_start = 0, run_last = 0;
  std::size_t run_len = 0;
};

}  // namespace

struct FieldMonitor::Impl {
  FieldRule rule;
  std::string unit;
  std::vector<Anomaly> out;
  std::vector<std::size_t> elements;
  std::vector<ElementState> state;
  std::size_t row = 0;
  bool has_prev = false;
  std::int64_t prev_t = 0;
  std::vector<double> prev_values;  // by element index into `elements`

  void close_stuck(ElementState& s) {
    if (!s.run_open) return;
    s.run_open = false;
    const auto& r = rule;
    const double dur = (s.run_last - s.run_start) * 1e-9;
    const bool by_count = r.stuck_samples && s.run_len >= *r.stuck_samples;
    const bool by_time = r.stuck_s && s.run_len >= 2 && dur >= *r.stuck_s;
    if (!by_count && !by_time) return;
    Anomaly a = proto(r.name, "stuck", r.stream, s.fname, unit);
    a.severity = severity_name(r.stuck_severity);
    a.start_tai_ns = s.run_start;
    a.stop_tai_ns = s.run_last;
    a.samples = s.run_len;
    a.value = s.run_value;
    a.limit = by_count ? static_cast<double>(*r.stuck_samples) : *r.stuck_s;
    a.message =
        s.label + " stuck at " + num(s.run_value) + " " + unit + " for " +
        std::to_string(s.run_len) + " samples (" + num(dur) + " s; limit " +
        (by_count ? std::to_string(*r.stuck_samples) + " samples" : num(*r.stuck_s) + " s") + ")";
    out.push_back(a);
  }
};

FieldMonitor::FieldMonitor(const FieldRule& r, std::size_t width, std::string unit)
    : impl_(std::make_unique<Impl>()) {
  auto& m = *impl_;
  m.rule = r;
  m.unit = std::move(unit);
  m.elements = r.elements;
  if (m.elements.empty())
    for (std::size_t e = 0; e < width; ++e) m.elements.push_back(e);
  for (std::size_t e : m.elements) {
    if (e >= width)
      throw CheckError(r.where + ": rule '" + r.name + "': element " + std::to_string(e) + " of " +
                       r.field + " (it has " + std::to_string(width) + ")");
    ElementState s;
    s.fname = width > 1 ? r.field + "[" + std::to_string(e) + "]" : r.field;
    s.label = r.stream + " " + s.fname;
    if (r.warning.set() || r.critical.set())
      s.limits = std::make_unique<Merger>(m.out, proto(r.name, "limit", r.stream, s.fname, m.unit),
                                          s.label + " beyond its limits");
    if (r.max_rate_per_s)
      s.rate =
          std::make_unique<Merger>(m.out, proto(r.name, "rate", r.stream, s.fname, m.unit + "/s"),
                                   s.label + " changes too fast");
    m.state.push_back(std::move(s));
  }
  m.prev_values.assign(m.elements.size(), 0.0);
}

FieldMonitor::~FieldMonitor() = default;
FieldMonitor::FieldMonitor(FieldMonitor&&) noexcept = default;
FieldMonitor& FieldMonitor::operator=(FieldMonitor&&) noexcept = default;

void FieldMonitor::add(std::int64_t t, const double* values) {
  auto& m = *impl_;
  const auto& r = m.rule;
  const std::size_t i = m.row++;
  for (std::size_t k = 0; k < m.elements.size(); ++k) {
    ElementState& s = m.state[k];
    const double x = values[m.elements[k]];
    if (s.limits) {
      const bool crit = r.critical.set() && !r.critical.contains(x);
      const bool warn = r.warning.set() && !r.warning.contains(x);
      if (crit || warn) {
        const Band& b = crit ? r.critical : r.warning;
        const bool low = b.min && x < *b.min;
        const double lim = low ? *b.min : (b.max ? *b.max : *b.min);
        s.limits->add(i, t, x, lim, std::abs(x - lim),
                      crit ? Severity::kCritical : Severity::kWarning);
      } else {
        s.limits->close();  // the run is over: report it now, not at the pass end
      }
    }
    if (s.rate && m.has_prev) {
      const double dt = (t - m.prev_t) * 1e-9;
      const double rate = dt > 0 ? (x - m.prev_values[k]) / dt : 0.0;
      if (dt > 0 && std::abs(rate) > *r.max_rate_per_s)
        s.rate->add(i, t, rate, *r.max_rate_per_s, std::abs(rate) - *r.max_rate_per_s,
                    r.rate_severity);
      else
        s.rate->close();
    }
    if (r.stuck_samples || r.stuck_s) {
      // Runs of identical values (exact: a live sensor's noise never repeats a float).
      if (s.run_open && x == s.run_value) {
        ++s.run_len;
        s.run_last = t;
      } else {
        m.close_stuck(s);
        s.run_open = true;
        s.run_value = x;
        s.run_start = s.run_last = t;
        s.run_len = 1;
      }
    }
    if (r.max_gap_s && k == 0 && m.has_prev) {
      // Cadence: a gap is the interval between the samples around it; one anomaly each.
      const double gap = (t - m.prev_t) * 1e-9;
      if (gap > *r.max_gap_s) {
        Anomaly a = proto(r.name, "cadence", r.stream, r.field, "s");
        a.severity = severity_name(r.gap_severity);
        a.start_tai_ns = m.prev_t;
        a.stop_tai_ns = t;
        a.samples = 1;
        a.value = gap;
        a.limit = *r.max_gap_s;
        a.message = r.stream + ": no sample for " + num(gap) + " s (expected at most " +
                    num(*r.max_gap_s) + " s)";
        m.out.push_back(a);
      }
    }
    m.prev_values[k] = x;
  }
  m.has_prev = true;
  m.prev_t = t;
}

void FieldMonitor::finish() {
  auto& m = *impl_;
  for (auto& s : m.state) {
    if (s.limits) s.limits->close();
    if (s.rate) s.rate->close();
    m.close_stuck(s);
  }
}

std::vector<Anomaly> FieldMonitor::take() {
  std::vector<Anomaly> v;
  v.swap(impl_->out);
  return v;
}

// ---- LiveFieldChecks ---------------------------------------------------------------------------

namespace {
double physical(const ingest::FieldValue& v, double scale) {
  return std::visit([&](auto x) { return static_cast<double>(x) * scale; }, v);
}
}  // namespace

struct LiveFieldChecks::Impl {
  struct Bound {
    std::size_t offset = 0, width = 1;  // into Sample::values
    double scale = 1.0;
    FieldMonitor monitor;
  };
  std::map<std::string, std::vector<Bound>> by_stream;
  std::map<std::string, std::int64_t> last_t;
  std::vector<double> buf;
  std::uint64_t checked = 0, out_of_order = 0, untimed = 0;
};

LiveFieldChecks::LiveFieldChecks(const CheckConfig& config,
                                 const std::vector<ingest::StreamDef>& streams)
    : impl_(std::make_unique<Impl>()) {
  for (const auto& r : config.fields) {
    const auto s = std::find_if(streams.begin(), streams.end(),
                                [&](const auto& d) { return d.name == r.stream; });
    if (s == streams.end())
      throw CheckError(r.where + ": rule '" + r.name +
                       "': the telemetry dictionary has no stream '" + r.stream + "'");
    std::size_t offset = 0;
    const ingest::FieldDef* field = nullptr;
    for (const auto& f : s->fields) {
      if (f.name == r.field) {
        field = &f;
        break;
      }
      offset += f.count;
    }
    if (!field)
      throw CheckError(r.where + ": rule '" + r.name + "': stream '" + r.stream +
                       "' of the telemetry dictionary has no field '" + r.field + "'");
    impl_->by_stream[r.stream].push_back(
        {offset, field->count, field->scale, FieldMonitor(r, field->count, field->unit)});
  }
}

LiveFieldChecks::~LiveFieldChecks() = default;

void LiveFieldChecks::add(const ingest::StreamDef& stream, const ingest::Sample& sample) {
  auto& m = *impl_;
  const auto it = m.by_stream.find(stream.name);
  if (it == m.by_stream.end()) return;
  if (sample.t_tai_ns == 0) {  // decoded before the first TIMECORR point: no TAI yet
    ++m.untimed;
    return;
  }
  auto last = m.last_t.find(stream.name);
  if (last != m.last_t.end() && sample.t_tai_ns < last->second) {
    ++m.out_of_order;
    return;
  }
  m.last_t[stream.name] = sample.t_tai_ns;
  ++m.checked;
  for (auto& b : it->second) {
    if (b.offset + b.width > sample.values.size()) continue;  // a malformed sample: not ours
    m.buf.resize(b.width);
    for (std::size_t k = 0; k < b.width; ++k)
      m.buf[k] = physical(sample.values[b.offset + k], b.scale);
    b.monitor.add(sample.t_tai_ns, m.buf.data());
  }
}

void LiveFieldChecks::finish() {
  for (auto& [name, binds] : impl_->by_stream)
    for (auto& b : binds) b.monitor.finish();
}

std::vector<Anomaly> LiveFieldChecks::take() {
  std::vector<Anomaly> all;
  for (auto& [name, binds] : impl_->by_stream)
    for (auto& b : binds)
      for (auto& a : b.monitor.take()) all.push_back(std::move(a));
  return all;
}

std::uint64_t LiveFieldChecks::samples_checked() const {
  return impl_->checked;
}
std::uint64_t LiveFieldChecks::samples_out_of_order() const {
  return impl_->out_of_order;
}
std::uint64_t LiveFieldChecks::samples_untimed() const {
  return impl_->untimed;
}

}  // namespace aosat::checks
