// The figure of one twin run (twin_figure.hpp), moved here from `aosat plot` so the static report
// draws the same figure.
#include "aosat/report/twin_figure.hpp"

#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

namespace aosat::report {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

}  // namespace

// ICD section 4, APID 0x050 EVENT type 6 EXPERIMENT: kind.
std::string experiment_kind_name(int kind) {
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
      return "kind " + std::to_string(kind);
  }
}

namespace {

std::string format_number(double v) {
  if (!std::isfinite(v)) return "n/a";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

std::string with_unit(const std::string& what, const std::string& unit) {
  return unit.empty() ? what : what + " [" + unit + "]";
}

// One observable reduced to one value per time: the series itself, or the sum or mean over its
// channels (NaN at a time where any channel is missing: a partial sum would look like a drop).
struct Reduced {
  std::vector<double> observed, sigma, twin, scatter;  // scatter empty: no ensemble
};

Reduced reduce(const products::MatchedSeries& s, bool mean) {
  const std::size_t n = s.t_tai_ns.size(), c = s.channels;
  const bool ensemble = !s.twin_scatter.empty();
  Reduced r;
  r.observed.assign(n, 0.0);
  r.sigma.assign(n, 0.0);
  r.twin.assign(n, 0.0);
  if (ensemble) r.scatter.assign(n, 0.0);
  const double scale = mean ? 1.0 / double(c) : 1.0;
  for (std::size_t i = 0; i < n; ++i) {
    double var_o = 0.0, var_t = 0.0;
    for (std::size_t k = 0; k < c; ++k) {
      const std::size_t j = i * c + k;
      r.observed[i] += s.observed[j];
      r.twin[i] += s.twin[j];
      var_o += s.observed_sigma[j] * s.observed_sigma[j];
      if (ensemble) var_t += s.twin_scatter[j] * s.twin_scatter[j];
    }
    // Sensor noise is independent between channels; the ensemble scatter of the sum is taken
    // the same way (the run stores no per-member values to do better), as the title says.
    r.observed[i] *= scale;
    r.twin[i] *= scale;
    r.sigma[i] = std::sqrt(var_o) * scale;
    if (ensemble) r.scatter[i] = std::sqrt(var_t) * scale;
  }
  return r;
}

// Per-channel RMS of observed - twin over the times where both exist (NaN: none).
std::vector<double> channel_rms(const products::MatchedSeries& s) {
  const std::size_t n = s.t_tai_ns.size(), c = s.channels;
  std::vector<double> sum(c, 0.0);
  std::vector<std::size_t> count(c, 0);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t k = 0; k < c; ++k) {
      const double r = s.observed[i * c + k] - s.twin[i * c + k];
      if (std::isnan(r)) continue;
      sum[k] += r * r;
      ++count[k];
    }
  std::vector<double> out(c, kNaN);
  for (std::size_t k = 0; k < c; ++k)
    if (count[k] > 0) out[k] = std::sqrt(sum[k] / double(count[k]));
  return out;
}

void add_panels(plots::Figure& fig, const products::MatchedSeries& s,
                const std::vector<double>& t_s, bool mean) {
  using plots::Band;
  using plots::Panel;
  using plots::Series;
  namespace palette = plots::palette;
  const products::ResidualSummary summary = products::summarise(s);
  const bool multi = s.channels > 1;
  const Reduced r = reduce(s, mean);
  const std::string how = multi ? std::string(mean ? " (mean" : " (sum") + " over " +
                                      std::to_string(s.channels) + " channels)"
                                : std::string();

  Panel data;
  data.title = s.name + how + ": " + s.description;
  data.y_title = with_unit(s.name, s.unit);
  std::vector<double> lo(r.observed.size()), hi(r.observed.size());
  for (std::size_t i = 0; i < lo.size(); ++i) {
    lo[i] = r.observed[i] - r.sigma[i];
    hi[i] = r.observed[i] + r.sigma[i];
  }
  data.bands.push_back(Band{"telemetry +-1 sigma", t_s, lo, hi, palette::kBlue, 0.22});
  if (!r.scatter.empty()) {
    std::vector<double> tlo(r.twin.size()), thi(r.twin.size());
    for (std::size_t i = 0; i < tlo.size(); ++i) {
      tlo[i] = r.twin[i] - r.scatter[i];
      thi[i] = r.twin[i] + r.scatter[i];
    }
    data.bands.push_back(Band{"twin ensemble +-1 sd", t_s, tlo, thi, palette::kOrange, 0.25});
  }
  // The twin first, the telemetry over it: the measurement is never hidden by the model.
  data.series.push_back(Series{"twin", t_s, r.twin, palette::kOrange});
  data.series.push_back(Series{"telemetry (" + s.source + ")", t_s, r.observed, palette::kBlue});
  data.height_px = 240;
  fig.panels.push_back(std::move(data));

  Panel res;
  std::vector<double> z(r.observed.size());
  for (std::size_t i = 0; i < z.size(); ++i) {
    const double sigma = std::sqrt(r.sigma[i] * r.sigma[i] +
                                   (r.scatter.empty() ? 0.0 : r.scatter[i] * r.scatter[i]));
    z[i] = sigma > 0.0 ? (r.observed[i] - r.twin[i]) / sigma : kNaN;
  }
  res.title = std::string("normalised residual") +
              (multi ? (mean ? " of the mean" : " of the sum") : "") +
              ": chi2/dof = " + format_number(summary.chi2_per_dof) + " over " +
              std::to_string(summary.points) + (multi ? " entries of all channels" : " points") +
              ", RMS(obs - twin) = " + format_number(summary.rms_residual) + " " + s.unit + ", " +
              std::to_string(summary.gaps) + " without telemetry";
  res.y_title = "(obs-twin)/sigma";
  // Markers show where the samples are while they can be told apart; beyond a few hundred they
  // would only thicken the line.
  const auto style = z.size() <= 400 ? plots::Style::kLineAndMarkers : plots::Style::kLine;
  res.series.push_back(Series{"", t_s, z, palette::kPurple, style, 1, 2});
  res.horizontal_lines = {0.0, -1.0, 1.0};
  res.legend = false;
  res.height_px = 130;
  fig.panels.push_back(std::move(res));

  if (multi) {
    Panel heat;
    heat.title = "per-channel RMS of observed - twin";
    heat.heat = plots::HeatStrip{channel_rms(s), with_unit("RMS", s.unit), "channel"};
    heat.height_px = 28;
    heat.legend = false;
    fig.panels.push_back(std::move(heat));
  }
}

}  // namespace

plots::Figure twin_run_figure(const products::TwinRun& run, bool mean, int width_px) {
  plots::Figure fig;
  fig.width_px = width_px;
  fig.title = "experiment " + std::to_string(run.experiment_id) + " (" +
              experiment_kind_name(run.experiment_kind) + "), preset '" + run.preset + "', run '" +
              run.run_name + "'" +
              (run.ensemble_size > 1 ? ", ensemble of " + std::to_string(run.ensemble_size)
                                     : std::string()) +
              ", " + std::to_string(run.grains) + " grains";
  fig.x_title = "time since the experiment start [s]";
  const double duration_s = double(run.stop_tai_ns - run.start_tai_ns) * 1e-9;
  if (duration_s > 0) fig.x_range = {0.0, duration_s};
  for (const auto& s : run.series) {
    std::vector<double> t_s(s.t_tai_ns.size());
    for (std::size_t i = 0; i < t_s.size(); ++i)
      t_s[i] = double(s.t_tai_ns[i] - run.start_tai_ns) * 1e-9;
    add_panels(fig, s, t_s, mean);
  }
  return fig;
}

}  // namespace aosat::report
