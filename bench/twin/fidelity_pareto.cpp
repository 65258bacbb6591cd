// fidelity_pareto: the Pareto plot of the fidelity bench (bench/run_fidelity_bench.sh): each
// replay's wall time (as a multiple of the flight time it replays) against its error relative to
// the reference preset, one colour per preset, one panel per observable. Reads the bench's table
// (lines "kind preset seed wall_x force_err_pct bed_err_pct", '#' comments) and writes a PNG with
// aosat::plots (the project's chart library: no plotting package is installed on the machines).
// Usage: twin_fidelity_pareto TABLE.txt OUT.png
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include "aosat/plots/chart.hpp"

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: twin_fidelity_pareto TABLE.txt OUT.png\n");
    return 1;
  }
  std::ifstream in(argv[1]);
  if (!in) {
    std::fprintf(stderr, "twin_fidelity_pareto: cannot read %s\n", argv[1]);
    return 1;
  }
  using aosat::plots::Series;
  std::map<std::string, Series> force, bed;
  const aosat::plots::Color colours[] = {
      aosat::plots::palette::kBlue, aosat::plots::palette::kOrange, aosat::plots::palette::kGreen,
      aosat::plots::palette::kRed};
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream is(line);
    std::string kind, preset;
    int seed = 0;
    double wall_x = 0, force_err = 0, bed_err = 0;
    if (!(is >> kind >> preset >> seed >> wall_x >> force_err >> bed_err)) {
      std::fprintf(stderr, "twin_fidelity_pareto: %s:%d: expected 6 columns\n", argv[1], lineno);
      return 1;
    }
    const std::string key = kind + " " + preset;
    for (auto* m : {&force, &bed}) {
      Series& s = (*m)[key];
      if (s.label.empty()) {
        s.label = key;
        s.style = aosat::plots::Style::kScatter;
        s.marker_radius_px = 5;
        s.color = colours[(m->size() - 1) % 4];
      }
    }
    force[key].x.push_back(wall_x);
    force[key].y.push_back(force_err);
    bed[key].x.push_back(wall_x);
    bed[key].y.push_back(bed_err);
  }
  aosat::plots::Figure fig;
  fig.title = "fidelity presets: wall time on 2 cores against error relative to the reference";
  fig.x_title = "wall time / flight time of the replayed push";
  aosat::plots::Panel pf, pb;
  pf.title = "penetrometer force-depth curve";
  pf.y_title = "RMS error [% of reference peak]";
  pb.title = "bed height";
  pb.y_title = "error [% of reference depth]";
  for (auto& [k, s] : force) pf.series.push_back(s);
  for (auto& [k, s] : bed) pb.series.push_back(s);
  pf.horizontal_lines = {3.0, 10.0};  // the goals for standard and preview
  pb.horizontal_lines = {3.0, 10.0};
  fig.panels = {pf, pb};
  try {
    aosat::plots::write_png(fig, argv[2]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "twin_fidelity_pareto: %s\n", e.what());
    return 1;
  }
  return 0;
}
