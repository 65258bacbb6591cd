// `aosat plot PASS.h5 --experiment ID [--run NAME] --out FIG.png`: one PNG of a twin run stored
// in a pass product (products/twin_match.hpp): for each observable, the telemetry with its sigma
// band against the twin (with its ensemble scatter band), and under it the normalised residual
// with chi2/dof in its title; multi-channel observables (the 142 skin taxels) as the sum (or
// mean) over channels plus a heat strip of the per-channel residual RMS.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <limits>
#include <string>
#include <vector>

#include "aosat/plots/chart.hpp"
#include "aosat/products/pass_product.hpp"
#include "aosat/products/twin_match.hpp"
#include "cli_util.hpp"
#include "commands.hpp"

namespace aosat::cli {
namespace {

constexpr const char* kCmd = "plot";

const char* kUsage = R"(usage: aosat plot PASS.h5 --experiment ID [--run NAME] --out FIG.png

Draws one twin run of one experiment (stored under /twin/<ID>/<NAME> of the pass product, see
docs/products.md "Twin runs") into a PNG: for each observable a panel of the telemetry (line,
with its 1-sigma band) against the twin (line, with its ensemble scatter band when an ensemble
ran), and under it a panel of the normalised residual (observed - twin) / sigma with chi2/dof in
its title. Time runs from the experiment start. Multi-channel observables (skin taxels) are drawn
as the sum over channels (or the mean, --channels mean) with a heat strip of the per-channel RMS
of observed - twin under them.

options:
  --experiment ID   the experiment id (required)
  --run NAME        the twin run (default: 'default', or the experiment's only run)
  --out FIG.png     the PNG to write (required)
  --channels sum|mean   how multi-channel observables are summarised (default sum)
  --width PX        image width in pixels (default 1400)
  -h, --help        this text

exit status: 0 ok, 1 unreadable product / no such experiment or run / unwritable PNG,
2 bad usage
)";

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// ICD section 4, APID 0x050 EVENT type 6 EXPERIMENT: kind.
std::string kind_name(int kind) {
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

plots::Figure figure_of(const products::TwinRun& run, bool mean, int width_px) {
  plots::Figure fig;
  fig.width_px = width_px;
  fig.title = "experiment " + std::to_string(run.experiment_id) + " (" +
              kind_name(run.experiment_kind) + "), preset '" + run.preset + "', run '" +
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

// --run not given: 'default' when it exists, else the experiment's only run.
std::string choose_run(const std::string& path, std::uint32_t experiment) {
  std::vector<std::string> runs;
  for (const auto& r : products::list_twin_runs(path))
    if (r.experiment_id == experiment) runs.push_back(r.run_name);
  if (runs.size() == 1) return runs.front();
  return "default";  // read_twin_run then says what exists
}

}  // namespace

int cmd_plot(int argc, char** argv) {
  Args args(argc, argv);
  std::string path, out, run_name;
  std::optional<std::int64_t> experiment;
  bool mean = false;
  int width_px = 1400;
  while (args.more()) {
    const std::string a = args.next();
    if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      return kExitOk;
    } else if (a == "--experiment") {
      const auto v = args.value();
      experiment = v ? parse_int(*v) : std::nullopt;
      if (!experiment || *experiment < 0 || *experiment > 0xFFFFFFFFLL)
        return usage_error(kCmd, "--experiment needs an experiment id (a whole number >= 0)");
    } else if (a == "--run") {
      const auto v = args.value();
      if (!v || v->empty()) return usage_error(kCmd, "--run needs a run name");
      run_name = *v;
    } else if (a == "--out") {
      const auto v = args.value();
      if (!v || v->empty()) return usage_error(kCmd, "--out needs a PNG path");
      out = *v;
    } else if (a == "--channels") {
      const auto v = args.value();
      if (!v || (*v != "sum" && *v != "mean"))
        return usage_error(kCmd, "--channels needs 'sum' or 'mean'");
      mean = *v == "mean";
    } else if (a == "--width") {
      const auto v = args.value();
      const auto w = v ? parse_int(*v) : std::nullopt;
      if (!w || *w < 400 || *w > 8000)
        return usage_error(kCmd, "--width needs a width in pixels from 400 to 8000");
      width_px = int(*w);
    } else if (a.size() > 1 && a[0] == '-') {
      return usage_error(kCmd, "unknown option '" + a + "'");
    } else if (path.empty()) {
      path = a;
    } else {
      return usage_error(kCmd, "more than one product given ('" + path + "', '" + a + "')");
    }
  }
  if (path.empty()) return usage_error(kCmd, "no product given");
  if (!experiment) return usage_error(kCmd, "--experiment is required");
  if (out.empty()) return usage_error(kCmd, "--out is required");
  try {
    const auto id = static_cast<std::uint32_t>(*experiment);
    if (run_name.empty()) run_name = choose_run(path, id);
    const products::TwinRun run = products::read_twin_run(path, id, run_name);
    if (run.series.empty())
      return failure(kCmd, "twin run '" + run.run_name + "' of experiment " + std::to_string(id) +
                               " in '" + path + "' has no matched series to plot");
    plots::write_png(figure_of(run, mean, width_px), out);
    std::cout << "wrote " << out << ": experiment " << id << ", run '" << run.run_name << "', "
              << run.series.size() << " observable(s)\n";
    return kExitOk;
  } catch (const std::exception& e) {
    return failure(kCmd, e.what());
  }
}

}  // namespace aosat::cli
