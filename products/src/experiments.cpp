// The experiments of a pass from its EVENT and HK rows (plain data, no file format here).
#include "aosat/products/experiments.hpp"

#include <algorithm>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <tuple>

namespace aosat::products {

const char* experiment_kind_name(std::uint8_t kind) {
  // ICD 0x050, EVENT type 6 EXPERIMENT.
  switch (kind) {
    case 1:
      return "settle";
    case 2:
      return "penetrometer";
    case 3:
      return "vibration";
    case 4:
      return "gas_jet";
    case 5:
      return "bead_impact";
    case 6:
      return "coupon";
    default:
      return "unknown";
  }
}

const char* experiment_bound_name(ExperimentBound bound) {
  switch (bound) {
    case ExperimentBound::kEvent:
      return "event";
    case ExperimentBound::kHk:
      return "hk";
    case ExperimentBound::kNeighbour:
      return "neighbour";
    case ExperimentBound::kPass:
      return "pass";
  }
  return "event";
}

ExperimentBound experiment_bound_from_name(const std::string& name) {
  for (auto b : {ExperimentBound::kEvent, ExperimentBound::kHk, ExperimentBound::kNeighbour,
                 ExperimentBound::kPass})
    if (name == experiment_bound_name(b)) return b;
  throw std::invalid_argument("unknown experiment bound '" + name +
                              "' (expected event, hk, neighbour or pass)");
}

namespace {

// Sorts by TAI (SCLK breaks ties, then arrival order) and keeps the first of each key.
template <typename T, typename Key>
void sort_unique(std::vector<T>& rows, Key key) {
  std::stable_sort(rows.begin(), rows.end(), [](const T& a, const T& b) {
    return std::tie(a.t_tai_ns, a.sclk_ticks) < std::tie(b.t_tai_ns, b.sclk_ticks);
  });
  std::set<decltype(key(rows.front()))> seen;
  std::vector<T> out;
  out.reserve(rows.size());
  for (auto& r : rows)
    if (seen.insert(key(r)).second) out.push_back(std::move(r));
  rows = std::move(out);
}

// An experiment being assembled from its start and stop markers (indices into the sorted
// markers; either may be missing).
struct Pairing {
  std::optional<std::size_t> start, stop;
};

// A point an end may rest on: its time, SCLK and what it is.
struct EndPoint {
  std::int64_t t_tai_ns;
  std::uint64_t sclk_ticks;
  ExperimentBound bound;
};

// Inside a window edge: a neighbour's event excludes its own instant.
bool after(std::int64_t t, const EndPoint& edge) {
  return edge.bound == ExperimentBound::kNeighbour ? t > edge.t_tai_ns : t >= edge.t_tai_ns;
}
bool before(std::int64_t t, const EndPoint& edge) {
  return edge.bound == ExperimentBound::kNeighbour ? t < edge.t_tai_ns : t <= edge.t_tai_ns;
}

bool in_range(const Experiment& e, std::int64_t t) {
  // An end resting on a neighbour's event excludes that instant: it belongs to the neighbour.
  const bool after_start =
      e.start_bound == ExperimentBound::kNeighbour ? t > e.start_tai_ns : t >= e.start_tai_ns;
  const bool before_stop =
      e.stop_bound == ExperimentBound::kNeighbour ? t < e.stop_tai_ns : t <= e.stop_tai_ns;
  return after_start && before_stop;
}

}  // namespace

std::vector<Experiment> derive_experiments(ExperimentInputs in) {
  auto& markers = in.markers;
  auto& commands = in.commands;
  auto& hk = in.hk;
  if (!markers.empty())
    sort_unique(markers, [](const ExperimentMarker& m) {
      return std::make_tuple(m.sclk_ticks, m.start, m.experiment_id, m.kind);
    });
  if (!commands.empty())
    sort_unique(commands, [](const DeviceEvent& c) {
      return std::make_tuple(c.sclk_ticks, c.type, c.name, c.fields_json);
    });
  std::stable_sort(hk.begin(), hk.end(), [](const HkMark& a, const HkMark& b) {
    return std::tie(a.t_tai_ns, a.sclk_ticks) < std::tie(b.t_tai_ns, b.sclk_ticks);
  });

  // Pair starts and stops per experiment_id, in TAI order.
  std::vector<Pairing> pairings;
  std::map<std::uint16_t, std::size_t> open;  // experiment_id -> its open pairing
  for (std::size_t i = 0; i < markers.size(); ++i) {
    const auto id = markers[i].experiment_id;
    const auto it = open.find(id);
    if (markers[i].start) {
      // A start while one of the same id is open: that one's stop was lost.
      pairings.push_back({i, std::nullopt});
      open[id] = pairings.size() - 1;
    } else if (it != open.end()) {
      pairings[it->second].stop = i;
      open.erase(it);
    } else {
      pairings.push_back({std::nullopt, i});  // its start was lost
    }
  }

  auto is_experiment_hk = [](const HkMark& h, std::uint16_t id) {
    return h.mode == kHkModeExperiment && h.experiment_id == id && id != 0;
  };
  auto marker_point = [&](std::size_t i, ExperimentBound b) {
    return EndPoint{markers[i].t_tai_ns, markers[i].sclk_ticks, b};
  };

  std::vector<Experiment> out;
  for (const auto& p : pairings) {
    Experiment e;
    const ExperimentMarker& known = markers[p.start ? *p.start : *p.stop];
    e.experiment_id = known.experiment_id;
    e.kind = known.kind;
    EndPoint start{}, stop{};
    if (p.start) start = marker_point(*p.start, ExperimentBound::kEvent);
    if (p.stop) stop = marker_point(*p.stop, ExperimentBound::kEvent);
    if (!p.start) {
      // Window: after the previous EXPERIMENT event (of another experiment) or the pass start,
      // up to the stop. The first HK sample of this experiment inside it is the start we know.
      const std::size_t k = *p.stop;
      const EndPoint edge = k > 0 ? marker_point(k - 1, ExperimentBound::kNeighbour)
                                  : EndPoint{std::min(in.pass_start_tai_ns, stop.t_tai_ns), 0,
                                             ExperimentBound::kPass};
      start = edge;
      for (const auto& h : hk) {
        if (h.t_tai_ns > stop.t_tai_ns) break;
        if (after(h.t_tai_ns, edge) && is_experiment_hk(h, e.experiment_id)) {
          start = {h.t_tai_ns, h.sclk_ticks, ExperimentBound::kHk};
          break;
        }
      }
    }
    if (!p.stop) {
      const std::size_t k = *p.start;
      const EndPoint edge =
          k + 1 < markers.size()
              ? marker_point(k + 1, ExperimentBound::kNeighbour)
              : EndPoint{std::max(in.pass_stop_tai_ns, start.t_tai_ns), 0, ExperimentBound::kPass};
      stop = edge;
      for (const auto& h : hk) {
        if (!before(h.t_tai_ns, edge)) break;
        if (h.t_tai_ns >= start.t_tai_ns && is_experiment_hk(h, e.experiment_id))
          stop = {h.t_tai_ns, h.sclk_ticks, ExperimentBound::kHk};
      }
    }
    e.start_lost = !p.start;
    e.stop_lost = !p.stop;
    e.start_tai_ns = start.t_tai_ns;
    e.start_sclk_ticks = start.sclk_ticks;
    e.start_bound = start.bound;
    e.stop_tai_ns = stop.t_tai_ns;
    e.stop_sclk_ticks = stop.sclk_ticks;
    e.stop_bound = stop.bound;
    out.push_back(std::move(e));
  }

  // Experiments whose start and stop were both lost: runs of consecutive HK samples in
  // experiment mode with one id, outside every experiment of that id, not crossing any
  // EXPERIMENT event.
  auto covered = [&](const HkMark& h) {
    return std::any_of(out.begin(), out.end(), [&](const Experiment& e) {
      return e.experiment_id == h.experiment_id && in_range(e, h.t_tai_ns);
    });
  };
  auto marker_between = [&](std::int64_t a, std::int64_t b) {
    const auto it =
        std::upper_bound(markers.begin(), markers.end(), a,
                         [](std::int64_t t, const ExperimentMarker& m) { return t < m.t_tai_ns; });
    return it != markers.end() && it->t_tai_ns < b;
  };
  std::vector<Experiment> hk_only;
  std::optional<Experiment> run;
  auto close_run = [&] {
    if (run) hk_only.push_back(std::move(*run));
    run.reset();
  };
  for (const auto& h : hk) {
    const bool qualifies = is_experiment_hk(h, h.experiment_id) && !covered(h);
    if (run && qualifies && h.experiment_id == run->experiment_id &&
        !marker_between(run->stop_tai_ns, h.t_tai_ns)) {
      run->stop_tai_ns = h.t_tai_ns;
      run->stop_sclk_ticks = h.sclk_ticks;
      continue;
    }
    close_run();
    if (!qualifies) continue;
    Experiment e;
    e.experiment_id = h.experiment_id;
    e.kind = 0;  // only EXPERIMENT events carry the kind
    e.start_lost = e.stop_lost = true;
    e.start_bound = e.stop_bound = ExperimentBound::kHk;
    e.start_tai_ns = e.stop_tai_ns = h.t_tai_ns;
    e.start_sclk_ticks = e.stop_sclk_ticks = h.sclk_ticks;
    run = std::move(e);
  }
  close_run();
  for (auto& e : hk_only) out.push_back(std::move(e));

  std::stable_sort(out.begin(), out.end(), [](const Experiment& a, const Experiment& b) {
    return std::tie(a.start_tai_ns, a.stop_tai_ns, a.experiment_id) <
           std::tie(b.start_tai_ns, b.stop_tai_ns, b.experiment_id);
  });
  for (auto& e : out)
    for (const auto& c : commands)
      if (in_range(e, c.t_tai_ns))
        e.commands.push_back({c.name, c.type, c.t_tai_ns, c.sclk_ticks, c.row, c.fields_json});
  return out;
}

}  // namespace aosat::products
