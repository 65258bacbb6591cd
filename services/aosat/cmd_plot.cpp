// `aosat plot PASS.h5 --experiment ID [--run NAME] --out FIG.png`: one PNG of a twin run stored
// in a pass product (products/twin_match.hpp): for each observable, the telemetry with its sigma
// band against the twin (with its ensemble scatter band), and under it the normalised residual
// with chi2/dof in its title; multi-channel observables (the 142 skin taxels) as the sum (or
// mean) over channels plus a heat strip of the per-channel residual RMS. The figure itself is
// report::twin_run_figure (report/include/aosat/report/twin_figure.hpp), shared with the report.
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
#include "aosat/report/twin_figure.hpp"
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
    plots::write_png(report::twin_run_figure(run, mean, width_px), out);
    std::cout << "wrote " << out << ": experiment " << id << ", run '" << run.run_name << "', "
              << run.series.size() << " observable(s)\n";
    return kExitOk;
  } catch (const std::exception& e) {
    return failure(kCmd, e.what());
  }
}

}  // namespace aosat::cli
