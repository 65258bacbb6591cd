#include "aosat/console/model.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <deque>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <set>

namespace aosat::console {

namespace {

using nlohmann::json;

// Unix seconds of 2000-01-01T12:00:00 (the project's J2000 epoch, IDL SampleMeta.t_tai_ns).
constexpr double kJ2000UnixS = 946728000.0;

template <class T>
std::size_t bytes_of(const std::vector<T>& v) {
  return v.capacity() * sizeof(T);
}

double to_physical(const ingest::FieldValue& v, double scale) {
  return std::visit([scale](auto x) { return static_cast<double>(x) * scale; }, v);
}

// The newest samples of one stream, oldest first by index(); rows in arrival order.
struct StreamRing {
  const ingest::StreamDef* def = nullptr;
  std::vector<std::string> columns, units;
  std::size_t capacity = 0;
  std::vector<std::int64_t> t_tai_ns, published_utc_ns;
  std::vector<std::uint64_t> seq;
  std::vector<float> values;  // capacity x columns
  std::size_t head = 0, n = 0;
  std::uint64_t total = 0;
  std::int64_t last_received_utc_ns = 0;

  std::size_t ncols() const { return columns.size(); }
  bool full() const { return n == capacity; }
  std::size_t index(std::size_t i) const { return full() ? (head + i) % capacity : i; }
  void clear() {
    t_tai_ns.clear();
    published_utc_ns.clear();
    seq.clear();
    values.clear();
    head = n = 0;
  }
  template <class Fill>
  void push(std::int64_t t, std::int64_t pub, std::uint64_t s, Fill&& fill) {
    std::size_t at;
    if (!full()) {
      at = n++;
      t_tai_ns.push_back(t);
      published_utc_ns.push_back(pub);
      seq.push_back(s);
      values.resize(n * ncols());
      if (full()) head = 0;
    } else {
      at = head;
      head = (head + 1) % capacity;
      t_tai_ns[at] = t;
      published_utc_ns[at] = pub;
      seq[at] = s;
    }
    fill(values.data() + at * ncols());
    ++total;
  }
};

struct StoredImage {
  std::uint64_t seq = 0;
  ingest::DecodedImage image;
  std::int64_t published_utc_ns = 0;
};

struct EventRow {
  std::uint64_t seq = 0;
  std::int64_t t_tai_ns = 0;
  std::string stream, text;
};

struct Experiment {
  std::uint32_t id = 0;
  int kind = 0;
  std::int64_t start_tai_ns = 0;
  std::optional<std::int64_t> stop_tai_ns;
};

struct StatsPoint {
  std::int64_t data_tai_ns = 0;  // newest sample time when the snapshot arrived
  std::int64_t t_utc_ns = 0;
  ingest::DecodeStats stats;
};

struct TwinPoint {
  std::int64_t t_tai_ns = 0;
  double observed = 0, twin = 0, sigma = 0;
};
struct TwinSeries {
  std::string unit;
  std::deque<TwinPoint> points;  // in arrival order (the twin publishes them in time order)
};

// A bounded FIFO: push_back, and the oldest goes when over capacity.
template <class T>
void push_bounded(std::vector<T>& v, T x, std::size_t capacity) {
  if (capacity == 0) return;
  if (v.size() >= capacity)
    v.erase(v.begin(), v.begin() + static_cast<long>(v.size() - capacity + 1));
  v.push_back(std::move(x));
}

const char* kind_name(int kind) {
  switch (kind) {
    case 1:
      return "settle";
    case 2:
      return "penetrometer";
    case 3:
      return "vibration";
    case 4:
      return "gas jet";
    case 5:
      return "bead impact";
    case 6:
      return "coupon";
    default:
      return "unknown";
  }
}

json anomaly_json(const AnomalyView& a, std::int64_t tai_minus_utc_ns) {
  const auto unix_s = [&](std::int64_t t) {
    return kJ2000UnixS + static_cast<double>(t - tai_minus_utc_ns) * 1e-9;
  };
  const auto& x = a.anomaly;
  return {{"id", x.id},
          {"rule", x.rule},
          {"kind", x.kind},
          {"severity", x.severity},
          {"stream", x.stream},
          {"field", x.field},
          {"start", unix_s(x.start_tai_ns)},
          {"stop", unix_s(x.stop_tai_ns)},
          {"start_tai_ns", x.start_tai_ns},
          {"stop_tai_ns", x.stop_tai_ns},
          {"samples", x.samples},
          {"value", x.value},
          {"limit", x.limit},
          {"unit", x.unit},
          {"message", x.message},
          {"acknowledged", a.acknowledged},
          {"acknowledged_by", a.acknowledged_by},
          {"origin", a.origin}};
}

}  // namespace

struct ConsoleModel::Impl {
  Capacities cap;
  std::vector<ingest::StreamDef> defs;
  std::map<std::string, StreamRing> streams;
  std::int64_t tai_minus_utc_ns = 37'000'000'000LL;
  std::optional<std::uint32_t> pass_id;
  std::uint64_t seq = 0;
  std::uint64_t samples_received = 0, images_received = 0, samples_lost = 0;
  std::map<int, std::vector<StoredImage>> images;
  std::vector<EventRow> events;
  std::vector<Experiment> experiments;
  std::map<std::int64_t, std::uint32_t> coverage;  // TAI second -> samples
  std::vector<StatsPoint> stats;
  bool pass_complete = false;
  std::optional<ingest::TimeCorrelation> fit;
  std::map<std::uint32_t, ReplayState> replays;
  std::map<int, std::vector<TrackView>> tracks;
  std::vector<AnomalyView> dds_anomalies, catalogue_anomalies;
  std::string catalogue_error;
  std::uint64_t anomalies_version = 1;
  std::int64_t newest_tai_ns = 0;
  std::map<std::string, TwinSeries> twin;
  std::vector<TwinRunView> twin_runs;
  std::vector<BedProfileView> profiles;
  std::vector<TaxelSite> taxel_sites;
  std::uint64_t twin_version = 1, profiles_version = 1, tracks_version = 1;

  double unix_s(std::int64_t t_tai_ns) const {
    return kJ2000UnixS + static_cast<double>(t_tai_ns - tai_minus_utc_ns) * 1e-9;
  }

  void clear_telemetry() {
    for (auto& [name, r] : streams) r.clear();
    images.clear();
    events.clear();
    experiments.clear();
    coverage.clear();
    tracks.clear();
    newest_tai_ns = 0;
    // A replay republishes the twin's and the profiles' samples with the telemetry.
    twin.clear();
    twin_runs.clear();
    profiles.clear();
    ++twin_version;
    ++profiles_version;
    ++tracks_version;
  }
  void enter_pass(std::uint32_t id) {
    if (pass_id && *pass_id == id) return;
    if (pass_id) {
      clear_telemetry();
      stats.clear();
      fit.reset();
      pass_complete = false;
      dds_anomalies.clear();
      ++anomalies_version;
    }
    pass_id = id;
  }
  // The catalogue's rows, then the DDS ones it does not hold: a stored anomaly that `aosat replay`
  // republishes is the catalogue's row (with its acknowledgement), listed once.
  std::vector<const AnomalyView*> listed_anomalies() const {
    std::vector<const AnomalyView*> out;
    std::set<std::string> ids;
    for (const auto& a : catalogue_anomalies) {
      out.push_back(&a);
      ids.insert(a.anomaly.id);
    }
    for (const auto& a : dds_anomalies)
      if (!ids.count(a.anomaly.id)) out.push_back(&a);
    return out;
  }
  void count_coverage(std::int64_t t_tai_ns) {
    const std::int64_t bin = t_tai_ns / 1'000'000'000LL;
    ++coverage[bin];
    while (coverage.size() > cap.coverage_bins) coverage.erase(coverage.begin());
  }
};

ConsoleModel::ConsoleModel(std::vector<ingest::StreamDef> defs, Capacities capacities)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.cap = capacities;
  m.defs = std::move(defs);
  for (const auto& d : m.defs) {
    StreamRing r;
    r.def = &d;
    for (const auto& f : d.fields) {
      const std::string unit = f.unit.empty() ? "1" : f.unit;
      if (f.count == 1) {
        r.columns.push_back(f.name);
        r.units.push_back(unit);
      } else {
        for (std::uint32_t i = 0; i < f.count; ++i) {
          r.columns.push_back(f.name + "[" + std::to_string(i) + "]");
          r.units.push_back(unit);
        }
      }
    }
    const std::size_t cols = std::max<std::size_t>(1, r.columns.size());
    r.capacity = std::max(m.cap.min_samples_per_stream, m.cap.values_per_stream / cols);
    m.streams.emplace(d.name, std::move(r));
  }
}

ConsoleModel::~ConsoleModel() = default;

void ConsoleModel::add_sample(const ingest::StreamDef& def, const ingest::Sample& s,
                              std::uint32_t pass_id, std::int64_t published_utc_ns,
                              std::int64_t received_utc_ns) {
  std::lock_guard lock(mutex_);
  Impl& m = *impl_;
  auto it = m.streams.find(def.name);
  if (it == m.streams.end()) return;  // a stream of another dictionary: not shown
  m.enter_pass(pass_id);
  StreamRing& r = it->second;
  const std::uint64_t seq = ++m.seq;
  r.push(s.t_tai_ns, published_utc_ns, seq, [&](float* out) {
    std::size_t c = 0;
    for (const auto& f : def.fields)
      for (std::uint32_t i = 0; i < f.count && c < s.values.size(); ++i, ++c)
        out[c] = static_cast<float>(to_physical(s.values[c], f.scale));
    for (; c < r.ncols(); ++c) out[c] = 0.0f;
  });
  r.last_received_utc_ns = received_utc_ns;
  ++m.samples_received;
  m.newest_tai_ns = std::max(m.newest_tai_ns, s.t_tai_ns);
  m.count_coverage(s.t_tai_ns);
  if (def.tag) {
    // Events: one line each, "field=value unit" in dictionary order.
    std::string text;
    std::size_t c = 0;
    for (const auto& f : def.fields) {
      for (std::uint32_t i = 0; i < f.count && c < s.values.size(); ++i, ++c) {
        char b[64];
        std::snprintf(b, sizeof b, "%g", to_physical(s.values[c], f.scale));
        text += (text.empty() ? "" : " ") + f.name + "=" + b +
                (f.unit.empty() || f.unit == "1" ? "" : " " + f.unit);
      }
    }
    push_bounded(m.events, EventRow{seq, s.t_tai_ns, def.name, text}, m.cap.events);
    if (def.name == "EVENT_EXPERIMENT" && s.values.size() >= 3) {
      const bool start = to_physical(s.values[0], 1.0) != 0.0;
      const auto id = static_cast<std::uint32_t>(to_physical(s.values[1], 1.0));
      const int kind = static_cast<int>(to_physical(s.values[2], 1.0));
      if (start) {
        push_bounded(m.experiments, Experiment{id, kind, s.t_tai_ns, std::nullopt}, 256);
      } else {
        for (auto e = m.experiments.rbegin(); e != m.experiments.rend(); ++e)
          if (e->id == id && !e->stop_tai_ns) {
            e->stop_tai_ns = s.t_tai_ns;
            break;
          }
      }
    }
  }
}

void ConsoleModel::add_image(const ingest::DecodedImage& image, std::uint32_t pass_id,
                             std::int64_t published_utc_ns) {
  std::lock_guard lock(mutex_);
  Impl& m = *impl_;
  m.enter_pass(pass_id);
  push_bounded(m.images[image.camera], StoredImage{++m.seq, image, published_utc_ns},
               m.cap.images_per_camera);
  ++m.images_received;
  m.newest_tai_ns = std::max(m.newest_tai_ns, image.t_tai_ns);
}

void ConsoleModel::set_stats(const ingest::DecodeStats& stats, std::uint32_t pass_id,
                             bool pass_complete, std::int64_t t_utc_ns) {
  std::lock_guard lock(mutex_);
  Impl& m = *impl_;
  m.enter_pass(pass_id);
  push_bounded(m.stats, StatsPoint{m.newest_tai_ns, t_utc_ns, stats}, m.cap.stats_history);
  m.pass_complete = pass_complete;
}

void ConsoleModel::set_time_correlation(const ingest::TimeCorrelation& fit, std::uint32_t pass_id) {
  std::lock_guard lock(mutex_);
  impl_->enter_pass(pass_id);
  impl_->fit = fit;
  if (fit.tai_minus_utc_ns != 0) impl_->tai_minus_utc_ns = fit.tai_minus_utc_ns;
}

void ConsoleModel::set_replay(const ReplayState& s) {
  std::lock_guard lock(mutex_);
  Impl& m = *impl_;
  auto prev = m.replays.find(s.pass_id);
  if (prev != m.replays.end() && m.pass_id && *m.pass_id == s.pass_id) {
    constexpr std::int64_t kBackwards = 500'000'000LL;
    if (s.cursor_ns < prev->second.cursor_ns - kBackwards || s.rounds != prev->second.rounds)
      m.clear_telemetry();
  }
  m.replays[s.pass_id] = s;
  while (m.replays.size() > 16) m.replays.erase(m.replays.begin());
}

void ConsoleModel::add_track(const TrackView& track) {
  std::lock_guard lock(mutex_);
  Impl& m = *impl_;
  TrackView t = track;
  const std::size_t keep = m.cap.points_per_track;
  if (t.t_tai_ns.size() > keep) {  // the newest points of a long track
    const auto drop = static_cast<long>(t.t_tai_ns.size() - keep);
    t.t_tai_ns.erase(t.t_tai_ns.begin(), t.t_tai_ns.begin() + drop);
    t.u_px.erase(t.u_px.begin(), t.u_px.begin() + drop);
    t.v_px.erase(t.v_px.begin(), t.v_px.begin() + drop);
  }
  ++m.tracks_version;  // a track may come after its camera's newest frame: redraw the overlay
  auto& v = m.tracks[t.camera];
  for (auto& x : v)
    if (x.track_id == t.track_id) {
      x = std::move(t);
      return;
    }
  push_bounded(v, std::move(t), m.cap.tracks_per_camera);
}

void ConsoleModel::add_dds_anomaly(const products::Anomaly& anomaly) {
  std::lock_guard lock(mutex_);
  Impl& m = *impl_;
  for (auto& a : m.dds_anomalies)
    if (a.anomaly.id == anomaly.id) {
      // The same anomaly again (a replay's next round): no change for the page to redraw.
      const auto& o = a.anomaly;
      const bool same = o.start_tai_ns == anomaly.start_tai_ns &&
                        o.stop_tai_ns == anomaly.stop_tai_ns && o.samples == anomaly.samples &&
                        o.value == anomaly.value && o.severity == anomaly.severity &&
                        o.message == anomaly.message;
      a.anomaly = anomaly;
      if (!same) ++m.anomalies_version;
      return;
    }
  push_bounded(m.dds_anomalies, AnomalyView{anomaly, false, "", "dds"}, m.cap.anomalies);
  ++m.anomalies_version;
}

void ConsoleModel::set_catalogue_anomalies(const std::vector<AnomalyView>& rows,
                                           const std::string& error) {
  std::lock_guard lock(mutex_);
  Impl& m = *impl_;
  std::vector<AnomalyView> kept(
      rows.begin(), rows.begin() + static_cast<long>(std::min(rows.size(), m.cap.anomalies)));
  const auto same = [](const std::vector<AnomalyView>& a, const std::vector<AnomalyView>& b) {
    if (a.size() != b.size()) return false;
    for (std::size_t i = 0; i < a.size(); ++i)
      if (a[i].anomaly.id != b[i].anomaly.id || a[i].acknowledged != b[i].acknowledged ||
          a[i].acknowledged_by != b[i].acknowledged_by)
        return false;
    return true;
  };
  if (!same(kept, m.catalogue_anomalies) || error != m.catalogue_error) ++m.anomalies_version;
  m.catalogue_anomalies = std::move(kept);
  for (auto& a : m.catalogue_anomalies) a.origin = "catalogue";
  m.catalogue_error = error;
}

void ConsoleModel::mark_acknowledged(const std::string& id, const std::string& by) {
  std::lock_guard lock(mutex_);
  for (auto* list : {&impl_->catalogue_anomalies, &impl_->dds_anomalies})
    for (auto& a : *list)
      if (a.anomaly.id == id) {
        a.acknowledged = true;
        a.acknowledged_by = by;
      }
  ++impl_->anomalies_version;
}

void ConsoleModel::set_samples_lost(std::uint64_t lost) {
  std::lock_guard lock(mutex_);
  impl_->samples_lost = lost;
}

void ConsoleModel::add_twin_sample(const TwinSample& s, std::uint32_t pass_id) {
  std::lock_guard lock(mutex_);
  Impl& m = *impl_;
  if (m.pass_id && *m.pass_id != pass_id) return;
  auto it = m.twin.find(s.name);
  if (it == m.twin.end()) {
    if (m.twin.size() >= m.cap.twin_series) return;  // bounded: names beyond it are not shown
    it = m.twin.emplace(s.name, TwinSeries{s.unit, {}}).first;
  }
  auto& pts = it->second.points;
  pts.push_back({s.t_tai_ns, s.observed, s.twin, s.sigma});
  while (pts.size() > m.cap.points_per_twin_series) pts.pop_front();
  ++m.twin_version;
}

void ConsoleModel::add_twin_run(const TwinRunView& run, std::uint32_t pass_id) {
  std::lock_guard lock(mutex_);
  Impl& m = *impl_;
  if (m.pass_id && *m.pass_id != pass_id) return;
  for (auto& r : m.twin_runs)
    if (r.experiment_id == run.experiment_id && r.run_name == run.run_name) {
      r = run;
      ++m.twin_version;
      return;
    }
  push_bounded(m.twin_runs, run, m.cap.twin_runs);
  ++m.twin_version;
}

void ConsoleModel::add_bed_profile(const BedProfileView& p, std::uint32_t pass_id) {
  std::lock_guard lock(mutex_);
  Impl& m = *impl_;
  if (m.pass_id && *m.pass_id != pass_id) return;
  push_bounded(m.profiles, p, m.cap.bed_profiles);
  ++m.profiles_version;
}

void ConsoleModel::set_taxel_layout(std::vector<TaxelSite> sites) {
  std::lock_guard lock(mutex_);
  impl_->taxel_sites = std::move(sites);
}

json ConsoleModel::twin(std::optional<std::uint32_t> experiment) const {
  std::lock_guard lock(mutex_);
  const Impl& m = *impl_;
  std::int64_t lo = std::numeric_limits<std::int64_t>::min();
  std::int64_t hi = std::numeric_limits<std::int64_t>::max();
  json experiment_json = nullptr;
  if (experiment) {
    const Experiment* e = nullptr;
    for (const auto& x : m.experiments)
      if (x.id == *experiment) e = &x;
    if (!e)
      throw ViewError{404, "experiment " + std::to_string(*experiment) +
                               " has not been seen in this pass (no EVENT_EXPERIMENT start)"};
    lo = e->start_tai_ns;
    if (e->stop_tai_ns) hi = *e->stop_tai_ns;
    experiment_json = {{"id", e->id},
                       {"kind", e->kind},
                       {"kind_name", kind_name(e->kind)},
                       {"start", m.unix_s(e->start_tai_ns)},
                       {"stop", e->stop_tai_ns ? json(m.unix_s(*e->stop_tai_ns)) : json(nullptr)}};
  }
  const auto in = [&](std::int64_t t) { return t >= lo && t <= hi; };
  json series = json::array();
  for (const auto& [name, s] : m.twin) {
    json t = json::array(), obs = json::array(), tw = json::array(), sig = json::array(),
         res = json::array();
    double sum2 = 0;
    std::size_t n = 0;
    for (const auto& p : s.points) {
      if (!in(p.t_tai_ns)) continue;
      t.push_back(m.unix_s(p.t_tai_ns));
      obs.push_back(p.observed);
      tw.push_back(p.twin);
      sig.push_back(p.sigma);
      const double r = p.observed - p.twin;
      res.push_back(r);  // NaN (a time the twin did not reach) goes out as null
      if (std::isfinite(r)) {
        sum2 += r * r;
        ++n;
      }
    }
    if (t.empty()) continue;
    series.push_back(
        {{"name", name},
         {"unit", s.unit},
         {"points", t.size()},
         {"t", t},
         {"observed", obs},
         {"twin", tw},
         {"sigma", sig},
         {"residual", res},
         {"rms_residual", n ? json(std::sqrt(sum2 / static_cast<double>(n))) : json(nullptr)}});
  }
  // Force against depth: the penetrometer's force and rod extension share their sample times
  // (both series are made from the same PEN rows, services/replay).
  json fd = {{"depth_m", json::array()},
             {"twin_depth_m", json::array()},
             {"observed_n", json::array()},
             {"twin_n", json::array()},
             {"residual_n", json::array()}};
  const auto f = m.twin.find("pen_force"), x = m.twin.find("pen_extension");
  if (f != m.twin.end() && x != m.twin.end()) {
    std::map<std::int64_t, const TwinPoint*> depth;
    for (const auto& p : x->second.points) depth[p.t_tai_ns] = &p;
    for (const auto& p : f->second.points) {
      if (!in(p.t_tai_ns)) continue;
      const auto d = depth.find(p.t_tai_ns);
      if (d == depth.end()) continue;
      fd["depth_m"].push_back(d->second->observed);
      fd["twin_depth_m"].push_back(d->second->twin);
      fd["observed_n"].push_back(p.observed);
      fd["twin_n"].push_back(p.twin);
      fd["residual_n"].push_back(p.observed - p.twin);
    }
  }
  json runs = json::array();
  for (const auto& r : m.twin_runs) {
    if (experiment && r.experiment_id != *experiment) continue;
    runs.push_back({{"experiment_id", r.experiment_id},
                    {"run_name", r.run_name},
                    {"preset", r.preset},
                    {"ok", r.ok},
                    {"observables", r.observables},
                    {"chi2_per_dof", r.chi2_per_dof},
                    {"rms_residual", r.rms_residual},
                    {"message", r.message}});
  }
  json exps = json::array();
  for (const auto& e : m.experiments)
    exps.push_back({{"id", e.id}, {"kind_name", kind_name(e.kind)}});
  return {{"experiment", experiment_json},
          {"experiments", exps},
          {"series", series},
          {"force_depth", fd},
          {"runs", runs}};
}

json ConsoleModel::taxels(std::optional<std::int64_t> at_tai_ns) const {
  std::lock_guard lock(mutex_);
  const Impl& m = *impl_;
  json out = {{"t", nullptr}, {"taxels", json::array()}};
  const auto it = m.streams.find("SKIN");
  if (it == m.streams.end()) throw ViewError{404, "the dictionary has no SKIN stream"};
  const StreamRing& r = it->second;
  // The scan: the newest, or the one nearest the time asked for.
  std::optional<std::size_t> row;
  for (std::size_t i = 0; i < r.n; ++i) {
    const std::size_t k = r.index(i);
    if (!row) {
      row = k;
    } else if (!at_tai_ns) {
      if (r.t_tai_ns[k] >= r.t_tai_ns[*row]) row = k;
    } else if (std::llabs(r.t_tai_ns[k] - *at_tai_ns) < std::llabs(r.t_tai_ns[*row] - *at_tai_ns)) {
      row = k;
    }
  }
  const auto col = [&](const std::string& name) -> std::optional<std::size_t> {
    const auto c = std::find(r.columns.begin(), r.columns.end(), name);
    if (c == r.columns.end()) return std::nullopt;
    return static_cast<std::size_t>(c - r.columns.begin());
  };
  const auto scale = col("scale_un");
  // The twin's taxels at its time nearest the scan.
  const auto twin_at = [&](int index, std::int64_t t) -> json {
    const auto s = m.twin.find("taxel_normal_force[" + std::to_string(index) + "]");
    if (s == m.twin.end() || s->second.points.empty()) return nullptr;
    const TwinPoint* best = nullptr;
    for (const auto& p : s->second.points)
      if (!best || std::llabs(p.t_tai_ns - t) < std::llabs(best->t_tai_ns - t)) best = &p;
    return best->twin;
  };
  bool any_twin = false;
  if (row) out["t"] = m.unix_s(r.t_tai_ns[*row]);
  for (const auto& site : m.taxel_sites) {
    json obs = nullptr;
    const auto c = col("fn[" + std::to_string(site.index) + "]");
    if (row && c && scale)
      obs = static_cast<double>(r.values[*row * r.ncols() + *c]) *
            static_cast<double>(r.values[*row * r.ncols() + *scale]) * 1e-6;  // uN -> N (ICD 4)
    json tw = row ? twin_at(site.index, r.t_tai_ns[*row]) : json(nullptr);
    any_twin = any_twin || !tw.is_null();
    json res = obs.is_number() && tw.is_number() ? json(obs.get<double>() - tw.get<double>())
                                                 : json(nullptr);
    out["taxels"].push_back({{"index", site.index},
                             {"surface", site.surface},
                             {"x_m", site.x_m},
                             {"y_m", site.y_m},
                             {"z_m", site.z_m},
                             {"observed_n", obs},
                             {"twin_n", tw},
                             {"residual_n", res}});
  }
  out["twin_available"] = any_twin;
  return out;
}

json ConsoleModel::bed_profiles(std::optional<int> laser) const {
  std::lock_guard lock(mutex_);
  const Impl& m = *impl_;
  json out = json::array();
  for (const auto& p : m.profiles) {
    if (laser && p.laser != *laser) continue;
    json s = json::array(), h = json::array();
    for (std::size_t i = 0; i < p.height_m.size(); ++i) {
      s.push_back(p.s0_m + p.ds_m * static_cast<double>(i));
      const double z = p.height_m[i];
      h.push_back(std::isfinite(z) ? json(z) : json(nullptr));  // not seen
    }
    out.push_back({{"laser", p.laser},
                   {"t", m.unix_s(p.t_tai_ns)},
                   {"image_no", p.image_no},
                   {"along", p.laser == 1 ? "y_m" : "x_m"},
                   {"s_m", s},
                   {"height_m", h}});
  }
  return out;
}

bool ConsoleModel::knows_stream(const std::string& name) const {
  std::lock_guard lock(mutex_);
  return impl_->streams.count(name) != 0;
}

std::vector<std::string> ConsoleModel::stream_names() const {
  std::lock_guard lock(mutex_);
  std::vector<std::string> out;
  for (const auto& d : impl_->defs) out.push_back(d.name);
  return out;
}

json ConsoleModel::streams() const {
  std::lock_guard lock(mutex_);
  json out = json::array();
  for (const auto& d : impl_->defs) {
    const StreamRing& r = impl_->streams.at(d.name);
    json cols = json::array();
    for (std::size_t c = 0; c < r.ncols(); ++c)
      cols.push_back({{"name", r.columns[c]}, {"unit", r.units[c]}});
    out.push_back({{"name", d.name},
                   {"apid", d.apid},
                   {"event", d.tag.has_value()},
                   {"columns", cols},
                   {"held", r.n},
                   {"capacity", r.capacity},
                   {"received", r.total}});
  }
  return out;
}

json ConsoleModel::samples(const std::string& stream, const std::vector<std::string>& columns,
                           std::optional<std::int64_t> from_ns, std::optional<std::int64_t> to_ns,
                           std::size_t max_points) const {
  std::lock_guard lock(mutex_);
  const Impl& m = *impl_;
  auto it = m.streams.find(stream);
  if (it == m.streams.end()) {
    std::string known;
    for (const auto& d : m.defs) known += (known.empty() ? "" : ", ") + d.name;
    throw ViewError{404, "unknown stream '" + stream + "' (known: " + known + ")"};
  }
  const StreamRing& r = it->second;
  std::vector<std::size_t> cols;
  if (columns.empty()) {
    for (std::size_t c = 0; c < r.ncols(); ++c) cols.push_back(c);
  } else {
    for (const auto& name : columns) {
      const auto c = std::find(r.columns.begin(), r.columns.end(), name);
      if (c == r.columns.end())
        throw ViewError{404, "stream '" + stream + "' has no field '" + name + "'"};
      cols.push_back(static_cast<std::size_t>(c - r.columns.begin()));
    }
  }
  std::vector<std::size_t> rows;
  for (std::size_t i = 0; i < r.n; ++i) {
    const std::size_t k = r.index(i);
    if ((from_ns && r.t_tai_ns[k] < *from_ns) || (to_ns && r.t_tai_ns[k] > *to_ns)) continue;
    rows.push_back(k);
  }
  std::stable_sort(rows.begin(), rows.end(),
                   [&](std::size_t a, std::size_t b) { return r.t_tai_ns[a] < r.t_tai_ns[b]; });
  const std::size_t stride =
      max_points == 0 ? 1 : std::max<std::size_t>(1, (rows.size() + max_points - 1) / max_points);
  json t = json::array();
  std::vector<json> vals(cols.size(), json::array());
  for (std::size_t i = 0; i < rows.size(); i += stride) {
    t.push_back(m.unix_s(r.t_tai_ns[rows[i]]));
    for (std::size_t c = 0; c < cols.size(); ++c)
      vals[c].push_back(r.values[rows[i] * r.ncols() + cols[c]]);
  }
  json out = {{"stream", stream},
              {"t", t},
              {"rows_in_range", rows.size()},
              {"stride", stride},
              {"columns", json::array()}};
  for (std::size_t c = 0; c < cols.size(); ++c)
    out["columns"].push_back(
        {{"name", r.columns[cols[c]]}, {"unit", r.units[cols[c]]}, {"values", vals[c]}});
  return out;
}

json ConsoleModel::timeline() const {
  std::lock_guard lock(mutex_);
  const Impl& m = *impl_;
  json cov = json::array();
  for (const auto& [bin, n] : m.coverage) cov.push_back({m.unix_s(bin * 1'000'000'000LL), n});
  json events = json::array();
  for (const auto& e : m.events)
    events.push_back({{"t", m.unix_s(e.t_tai_ns)}, {"stream", e.stream}, {"text", e.text}});
  json exps = json::array();
  for (const auto& e : m.experiments)
    exps.push_back({{"id", e.id},
                    {"kind", e.kind},
                    {"kind_name", kind_name(e.kind)},
                    {"start", m.unix_s(e.start_tai_ns)},
                    {"stop", e.stop_tai_ns ? json(m.unix_s(*e.stop_tai_ns)) : json(nullptr)}});
  // Losses per snapshot interval, by cause (ingest RejectCause) and frames lost in gaps, placed
  // at the newest sample time when the snapshot arrived.
  json losses = json::array();
  json totals = json::object();
  const StatsPoint* prev = nullptr;
  for (const auto& p : m.stats) {
    json by_cause = json::object();
    for (std::size_t c = 0; c < ingest::kRejectCauseCount; ++c) {
      const std::uint64_t before = prev ? prev->stats.rejected[c] : 0;
      const std::uint64_t d = p.stats.rejected[c] >= before ? p.stats.rejected[c] - before : 0;
      if (d)
        by_cause[std::string(ingest::reject_cause_name(static_cast<ingest::RejectCause>(c)))] = d;
    }
    const std::uint64_t gap_before = prev ? prev->stats.frames_lost_in_gaps : 0;
    const std::uint64_t gaps =
        p.stats.frames_lost_in_gaps >= gap_before ? p.stats.frames_lost_in_gaps - gap_before : 0;
    if (!by_cause.empty() || gaps)
      losses.push_back({{"t", p.data_tai_ns ? json(m.unix_s(p.data_tai_ns)) : json(nullptr)},
                        {"frames_lost_in_gaps", gaps},
                        {"rejected", by_cause}});
    prev = &p;
  }
  if (!m.stats.empty()) {
    const auto& s = m.stats.back().stats;
    for (std::size_t c = 0; c < ingest::kRejectCauseCount; ++c)
      totals[std::string(ingest::reject_cause_name(static_cast<ingest::RejectCause>(c)))] =
          s.rejected[c];
    totals["frames_lost_in_gaps"] = s.frames_lost_in_gaps;
  }
  json anomalies = json::array();
  for (const auto* a : m.listed_anomalies())
    anomalies.push_back(anomaly_json(*a, m.tai_minus_utc_ns));
  return {{"coverage", cov},       {"coverage_bin_s", 1}, {"events", events},
          {"experiments", exps},   {"losses", losses},    {"loss_totals", totals},
          {"anomalies", anomalies}};
}

json ConsoleModel::images() const {
  std::lock_guard lock(mutex_);
  const Impl& m = *impl_;
  json out = json::array();
  for (const auto& [cam, ring] : m.images)
    for (const auto& im : ring)
      out.push_back({{"camera", cam},
                     {"image_no", im.image.image_no},
                     {"t", m.unix_s(im.image.t_tai_ns)},
                     {"width", im.image.width},
                     {"height", im.image.height},
                     {"encoding", im.image.encoding},
                     {"exposure_us", im.image.exposure_us},
                     {"illumination", im.image.illumination},
                     {"seq", im.seq},
                     {"url", "/api/images/" + std::to_string(cam) + "/" +
                                 std::to_string(im.image.image_no) + ".png"}});
  return out;
}

json ConsoleModel::tracks(std::optional<int> camera) const {
  std::lock_guard lock(mutex_);
  const Impl& m = *impl_;
  json out = json::array();
  for (const auto& [cam, list] : m.tracks) {
    if (camera && cam != *camera) continue;
    for (const auto& t : list) {
      json ts = json::array();
      for (auto x : t.t_tai_ns) ts.push_back(m.unix_s(x));
      out.push_back({{"camera", cam},
                     {"track_id", t.track_id},
                     {"diameter_m", t.diameter_m},
                     {"t", ts},
                     {"u_px", t.u_px},
                     {"v_px", t.v_px}});
    }
  }
  return out;
}

json ConsoleModel::anomalies() const {
  std::lock_guard lock(mutex_);
  const Impl& m = *impl_;
  json list = json::array();
  for (const auto* a : m.listed_anomalies()) list.push_back(anomaly_json(*a, m.tai_minus_utc_ns));
  return {{"anomalies", list},
          {"version", m.anomalies_version},
          {"catalogue_error", m.catalogue_error}};
}

bool ConsoleModel::has_anomaly(const std::string& id) const {
  std::lock_guard lock(mutex_);
  for (const auto* l : {&impl_->catalogue_anomalies, &impl_->dds_anomalies})
    for (const auto& a : *l)
      if (a.anomaly.id == id) return true;
  return false;
}

std::optional<ReplayState> ConsoleModel::replay(std::optional<std::uint32_t> pass_id) const {
  std::lock_guard lock(mutex_);
  const Impl& m = *impl_;
  if (pass_id) {
    auto it = m.replays.find(*pass_id);
    if (it == m.replays.end()) return std::nullopt;
    return it->second;
  }
  // The playback of the pass shown, else the most recently heard one.
  if (m.pass_id) {
    auto it = m.replays.find(*m.pass_id);
    if (it != m.replays.end()) return it->second;
  }
  const ReplayState* best = nullptr;
  for (const auto& [id, s] : m.replays)
    if (!best || s.t_utc_ns > best->t_utc_ns) best = &s;
  if (!best) return std::nullopt;
  return *best;
}

std::vector<std::uint8_t> ConsoleModel::image_png(int camera, std::int64_t image_no) const {
  ingest::DecodedImage img;
  {
    std::lock_guard lock(mutex_);
    const Impl& m = *impl_;
    const StoredImage* found = nullptr;
    for (const auto& [cam, ring] : m.images) {
      if (camera >= 0 && cam != camera) continue;
      for (const auto& im : ring)
        if ((image_no < 0 || im.image.image_no == image_no) && (!found || im.seq > found->seq))
          found = &im;
    }
    if (!found)
      throw ViewError{404, "no image " +
                               (image_no < 0 ? std::string("yet") : std::to_string(image_no)) +
                               (camera >= 0 ? " of camera " + std::to_string(camera) : "") +
                               " held (the console keeps the newest " +
                               std::to_string(m.cap.images_per_camera) + " per camera)"};
    img = found->image;  // copy, encode outside the lock
  }
  const std::string what =
      "image " + std::to_string(img.image_no) + " of camera " + std::to_string(img.camera);
  static const std::uint8_t kPngSig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  if (img.encoding == 1) {
    if (img.bytes.size() < 8 || !std::equal(kPngSig, kPngSig + 8, img.bytes.begin()))
      throw ViewError{422, what + ": encoding says PNG but the bytes are not a PNG"};
    return img.bytes;
  }
  cv::Mat mat;
  if (img.encoding == 0) {
    if (img.bytes.size() != static_cast<std::size_t>(img.width) * img.height || img.width == 0)
      throw ViewError{422, what + ": raw mono8 " + std::to_string(img.width) + "x" +
                               std::to_string(img.height) + " needs " +
                               std::to_string(static_cast<std::size_t>(img.width) * img.height) +
                               " bytes, has " + std::to_string(img.bytes.size())};
    mat = cv::Mat(img.height, img.width, CV_8UC1, img.bytes.data()).clone();
  } else if (img.encoding == 2) {
    mat = cv::imdecode(img.bytes, cv::IMREAD_UNCHANGED);
    if (mat.empty()) throw ViewError{422, what + ": the JPEG bytes cannot be decoded"};
  } else {
    throw ViewError{422, what + ": unknown encoding " + std::to_string(img.encoding)};
  }
  std::vector<std::uint8_t> png;
  if (!cv::imencode(".png", mat, png)) throw ViewError{500, what + ": PNG encoding failed"};
  return png;
}

json ConsoleModel::summary() const {
  std::lock_guard lock(mutex_);
  const Impl& m = *impl_;
  json s = {{"pass_id", m.pass_id ? json(*m.pass_id) : json(nullptr)},
            {"samples_received", m.samples_received},
            {"images_received", m.images_received},
            {"dds_samples_lost", m.samples_lost},
            {"pass_complete", m.pass_complete},
            {"tai_minus_utc_s", static_cast<double>(m.tai_minus_utc_ns) * 1e-9},
            {"newest", m.newest_tai_ns ? json(m.unix_s(m.newest_tai_ns)) : json(nullptr)}};
  if (!m.stats.empty()) {
    const auto& st = m.stats.back().stats;
    s["decode"] = {{"bytes_in", st.bytes_in},
                   {"cadus_synced", st.cadus_synced},
                   {"frames_ok", st.frames_ok},
                   {"frames_lost_in_gaps", st.frames_lost_in_gaps},
                   {"packets_ok", st.packets_ok},
                   {"samples_out", st.samples_out},
                   {"images_out", st.images_out},
                   {"codeblocks_corrected", st.codeblocks_corrected},
                   {"rs_symbols_corrected", st.rs_symbols_corrected}};
  }
  if (m.fit) {
    json segs = json::array();
    for (const auto& g : m.fit->segments)
      segs.push_back({{"points", g.points},
                      {"drift_ppm", (g.rate - 1.0) * 1e6},
                      {"rms_residual_ns", g.rms_residual_ns}});
    s["time_correlation"] = segs;
  }
  json reps = json::array();
  for (const auto& [id, r] : m.replays)
    reps.push_back({{"pass_id", id},
                    {"source_pass", r.source_pass},
                    {"state", r.state},
                    {"speed", r.speed},
                    {"arrival_order", r.arrival_order},
                    {"from", m.unix_s(r.from_ns)},
                    {"to", m.unix_s(r.to_ns)},
                    {"cursor", m.unix_s(r.cursor_ns)},
                    {"delivered", r.delivered},
                    {"total", r.total},
                    {"rounds", r.rounds},
                    {"last_command_id", r.last_command_id}});
  s["replays"] = reps;
  return s;
}

json ConsoleModel::live_update(const std::vector<std::string>& subscribed, Cursor& cursor,
                               std::size_t max_rows) const {
  std::lock_guard lock(mutex_);
  const Impl& m = *impl_;
  json out = {{"type", "update"}};
  json streams = json::object();
  json counts = json::object();
  for (const auto& [name, r] : m.streams) counts[name] = r.total;
  for (const auto& name : subscribed) {
    auto it = m.streams.find(name);
    if (it == m.streams.end()) continue;
    const StreamRing& r = it->second;
    std::uint64_t& last = cursor.last_seq[name];
    // Rows are in arrival order, so sequence numbers rise along the ring: walk back from the
    // newest to the first row already sent.
    std::size_t first = r.n;
    while (first > 0 && r.seq[r.index(first - 1)] > last) --first;
    if (first == r.n) continue;
    const bool skipped = r.n - first > max_rows;
    if (skipped) first = r.n - max_rows;
    json t = json::array(), pub = json::array();
    std::vector<json> cols(r.ncols(), json::array());
    for (std::size_t i = first; i < r.n; ++i) {
      const std::size_t k = r.index(i);
      t.push_back(m.unix_s(r.t_tai_ns[k]));
      pub.push_back(static_cast<double>(r.published_utc_ns[k]) * 1e-6);  // Unix ms, as JS
      for (std::size_t c = 0; c < r.ncols(); ++c) cols[c].push_back(r.values[k * r.ncols() + c]);
    }
    last = r.seq[r.index(r.n - 1)];
    json jc = json::object();
    for (std::size_t c = 0; c < r.ncols(); ++c) jc[r.columns[c]] = std::move(cols[c]);
    streams[name] = {{"t", t}, {"published_ms", pub}, {"columns", jc}, {"skipped", skipped}};
  }
  out["streams"] = streams;
  out["counts"] = counts;
  json imgs = json::array();
  std::uint64_t newest_image = cursor.images_seq;
  for (const auto& [cam, ring] : m.images)
    for (const auto& im : ring)
      if (im.seq > cursor.images_seq) {
        imgs.push_back({{"camera", cam},
                        {"image_no", im.image.image_no},
                        {"t", m.unix_s(im.image.t_tai_ns)},
                        {"published_ms", static_cast<double>(im.published_utc_ns) * 1e-6},
                        {"url", "/api/images/" + std::to_string(cam) + "/" +
                                    std::to_string(im.image.image_no) + ".png"}});
        newest_image = std::max(newest_image, im.seq);
      }
  cursor.images_seq = newest_image;
  out["images"] = imgs;
  json evs = json::array();
  for (const auto& e : m.events)
    if (e.seq > cursor.events_seq) {
      evs.push_back({{"t", m.unix_s(e.t_tai_ns)}, {"stream", e.stream}, {"text", e.text}});
      cursor.events_seq = e.seq;
    }
  out["events"] = evs;
  out["anomalies_changed"] = m.anomalies_version != cursor.anomalies_version;
  cursor.anomalies_version = m.anomalies_version;
  out["twin_changed"] = m.twin_version != cursor.twin_version;
  cursor.twin_version = m.twin_version;
  out["profiles_changed"] = m.profiles_version != cursor.profiles_version;
  cursor.profiles_version = m.profiles_version;
  out["tracks_changed"] = m.tracks_version != cursor.tracks_version;
  cursor.tracks_version = m.tracks_version;
  json reps = json::array();
  for (const auto& [id, r] : m.replays)
    reps.push_back({{"pass_id", id},
                    {"source_pass", r.source_pass},
                    {"state", r.state},
                    {"speed", r.speed},
                    {"from", m.unix_s(r.from_ns)},
                    {"to", m.unix_s(r.to_ns)},
                    {"cursor", m.unix_s(r.cursor_ns)},
                    {"delivered", r.delivered},
                    {"total", r.total},
                    {"last_command_id", r.last_command_id},
                    {"arrival_order", r.arrival_order},
                    {"t_utc_ms", static_cast<double>(r.t_utc_ns) * 1e-6}});
  out["replays"] = reps;
  out["pass_id"] = m.pass_id ? json(*m.pass_id) : json(nullptr);
  out["newest"] = m.newest_tai_ns ? json(m.unix_s(m.newest_tai_ns)) : json(nullptr);
  return out;
}

std::size_t ConsoleModel::bytes_held() const {
  std::lock_guard lock(mutex_);
  const Impl& m = *impl_;
  std::size_t n = 0;
  for (const auto& [name, r] : m.streams)
    n += bytes_of(r.t_tai_ns) + bytes_of(r.published_utc_ns) + bytes_of(r.seq) + bytes_of(r.values);
  for (const auto& [cam, ring] : m.images)
    for (const auto& im : ring) n += im.image.bytes.capacity();
  n += m.events.size() * sizeof(EventRow) + m.coverage.size() * 48 +
       m.stats.size() * sizeof(StatsPoint);
  for (const auto& [name, s] : m.twin) n += s.points.size() * sizeof(TwinPoint) + name.size();
  for (const auto& p : m.profiles) n += bytes_of(p.height_m) + sizeof(p);
  return n;
}

std::uint64_t ConsoleModel::samples_received() const {
  std::lock_guard lock(mutex_);
  return impl_->samples_received;
}
std::uint64_t ConsoleModel::images_received() const {
  std::lock_guard lock(mutex_);
  return impl_->images_received;
}

}  // namespace aosat::console
