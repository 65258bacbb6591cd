// `aosat fit PASS.h5 [PASS2.h5 ...] --experiments ID,... --params e_n,mu_s,...`: fits the twin's
// regolith parameters to the telemetry of one or more passes (docs/fit.md). Wiring: the replay
// (services/replay) makes each ensemble member's matched series, the fit library (fit/) turns
// them into one chi2 and runs BOBYQA and the uncertainty, products/ keeps the evaluation record
// (SQLite) and writes /fits/<name> and the fitted run into /twin. Under `mpirun -n K` the members
// of every evaluation are shared out over the ranks (fit/ranks.hpp).
#include <toml++/toml.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "aosat/common/toml_config.hpp"
#include "aosat/fit/fit.hpp"
#include "aosat/fit/ranks.hpp"
#include "aosat/plots/chart.hpp"
#include "aosat/products/experiments.hpp"
#include "aosat/products/fit_record.hpp"
#include "aosat/products/pass_product.hpp"
#include "aosat/products/pass_tables.hpp"
#include "aosat/products/twin_match.hpp"
#include "aosat/replay/replay.hpp"
#include "cli_util.hpp"
#include "commands.hpp"

namespace aosat::cli {
namespace {

const char* kUsage =
    R"(usage: aosat fit PASS.h5 [PASS2.h5 ...] --experiments ID,... --params P,... [options]
       aosat fit PASS.h5 ... --plan --experiments ID,... --params P,... [--at P=V,...]

Fits the regolith's material parameters of the DEM twin to the telemetry of the passes: every
evaluation replays each experiment on an ensemble of beds (the same bed seeds every time), and
scores the normalised residuals of every matched observable (PEN force, rod extension, bed
height), the sensor sigma combined with the ensemble's bed-to-bed scatter. BOBYQA (NLopt) finds
the minimum; a quadratic fitted to the evaluations around it gives the covariance, 1- and
2-sigma intervals and correlations; a parameter the data do not constrain gets its bounds as
its interval and a note. Every evaluation is recorded in SQLite: a fit started again after a
kill resumes without repeating finished evaluations. The report goes into each pass product's
/fits/<name>, the best run into /twin/<ID>/fit-<name> (docs/fit.md).
Under 'mpirun -n K aosat fit ...' the ensemble members are shared out over K ranks; the result
is bit for bit that of one process.

--plan: no fit; the Fisher information of the experiments from finite differences of the twin's
observables at --at says which parameters they constrain and the expected 1-sigma of each.

options:
  --experiments LIST  experiment ids (each in every pass that has it), required
  --params LIST       parameters to fit: e_n, e_t, mu_s, mu_r, mu_t, surface_energy_j_m2
  --materials FILE    TOML with [[material]] "regolith" and "wall": the values not fitted,
                      required
  --bounds FILE       TOML: [mu_s] lower = 0.2, upper = 1.2 (default bounds: docs/fit.md)
  --start LIST        P=V,... start of the search (default the middle of the bounds)
  --preset NAME       preview | standard | science (default preview)
  --region-half-width M  the region around the plate axis (default: the preset's)
  --ensemble N        beds per evaluation (default 6; at least 2, 6 or more advised)
  --seed N            bed seed of member 0; member m uses N + m (default 1)
  --name NAME         the fit's name (default "fit"): /fits/NAME, run fit-NAME
  --record FILE       evaluation record (default FIRST_PASS.fit-NAME.sqlite)
  --max-evaluations N optimiser evaluations at most (default 30)
  --xtol X            stop when a step is below X of each range (default 1e-3)
  --hessian-step X    design step around the optimum, fraction of each range (default 0.05)
  --sigma-floor LIST  SERIES=FRACTION,...: sigma floor as a fraction of the series' largest
                      |observed| (default pen_force=0.02)
  --at LIST           P=V,...: where --plan evaluates (default the middle of the bounds)
  --bed-library DIR   settled beds (default $AOSAT_BED_LIBRARY, else ~/.cache/aosat/beds)
  --threads N         OpenMP threads per rank (default 1)
  --quiet             no progress on stderr
  -h, --help          this text

exit status: 0 done, 1 failure (bad parameter range, experiment without observables, passes of
different spacecraft configurations, unreadable input), 2 bad usage
)";

constexpr int kKindPenetrometer = 2;

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == sep) {
      out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  out.push_back(cur);
  return out;
}

std::string g17(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}
std::string g6(double v) {
  std::ostringstream os;
  os << std::setprecision(6) << v;
  return os.str();
}

// P=V,... -> map; false on a malformed entry.
bool parse_assignments(const std::string& s, std::map<std::string, double>& out) {
  for (const auto& item : split(s, ',')) {
    const auto eq = item.find('=');
    if (eq == std::string::npos) return false;
    const auto v = parse_double(item.substr(eq + 1));
    if (!v) return false;
    out[item.substr(0, eq)] = *v;
  }
  return true;
}

struct Options {
  std::vector<std::filesystem::path> passes;
  std::vector<std::uint32_t> experiment_ids;
  std::vector<std::string> params;
  std::filesystem::path materials, bounds, record, bed_library;
  std::map<std::string, double> start, at, floors;
  std::string preset = "preview", name = "fit";
  double region_half_width_m = 0, xtol = 1e-3, hessian_step = 0.05;
  int ensemble = 6, max_evaluations = 30, threads = 1;
  std::uint64_t seed = 1;
  bool plan = false, quiet = false;
};

// One experiment of one pass, and what its replay returned the first time this rank ran it.
struct Target {
  std::filesystem::path pass;
  products::Experiment experiment;
  std::string label;  // "pass.h5:ID"
  bool have_template = false;
  products::TwinRun run_template;  // series structure, observed and sigma (twin of one bed)
};

// The [[material]] tables of the base file with the regolith's fitted values replaced; numbers
// written with 17 digits so that the twin runs exactly the evaluated values.
std::string materials_with(const std::string& base_file, const std::vector<std::string>& names,
                           const std::vector<double>& x) {
  const toml::table doc = config::parse_file(base_file);
  const auto* arr = doc["material"].as_array();
  if (!arr) throw fit::FitError(base_file + ": no [[material]] tables");
  std::ostringstream os;
  bool regolith = false;
  for (const auto& node : *arr) {
    const auto* t = node.as_table();
    if (!t) continue;
    const bool is_regolith =
        t->get("name") && t->get("name")->value_or(std::string()) == "regolith";
    regolith = regolith || is_regolith;
    std::map<std::string, std::string> kv;
    for (const auto& [k, v] : *t) {
      const std::string key(k.str());
      if (v.is_string())
        kv[key] = "\"" + *v.value<std::string>() + "\"";
      else if (v.is_floating_point() || v.is_integer())
        kv[key] = g17(*v.value<double>());
      else if (v.is_boolean())
        kv[key] = *v.value<bool>() ? "true" : "false";
      else
        throw fit::FitError(base_file + ": material key '" + key + "' is not a scalar");
    }
    if (is_regolith)
      for (std::size_t i = 0; i < names.size(); ++i) kv[names[i]] = g17(x[i]);
    os << "[[material]]\n";
    for (const auto& [k, v] : kv) {
      std::string val = v;
      // a TOML float, never an integer (density 3000 -> 3000.0)
      if (k != "name" && val.find_first_of(".eEn\"tf") == std::string::npos) val += ".0";
      os << k << " = " << val << "\n";
    }
    os << "\n";
  }
  if (!regolith) throw fit::FitError(base_file + ": no [[material]] named \"regolith\"");
  return os.str();
}

std::string config_fingerprint(const Options& o, const std::vector<fit::Parameter>& ps,
                               const std::string& base_materials_text) {
  std::ostringstream os;
  os << "passes=";
  for (const auto& p : o.passes) os << std::filesystem::absolute(p).string() << ";";
  os << " experiments=";
  for (auto id : o.experiment_ids) os << id << ";";
  os << " params=";
  for (const auto& p : ps) os << p.name << "[" << g17(p.lower) << "," << g17(p.upper) << "];";
  os << " start=";
  for (const auto& [k, v] : o.start) os << k << "=" << g17(v) << ";";
  os << " preset=" << o.preset << " region=" << g17(o.region_half_width_m)
     << " ensemble=" << o.ensemble << " seed=" << o.seed << " xtol=" << g17(o.xtol)
     << " max_evaluations=" << o.max_evaluations << " hessian_step=" << g17(o.hessian_step)
     << " floors=";
  for (const auto& [k, v] : o.floors) os << k << "=" << g17(v) << ";";
  os << " materials_hash=" << std::hash<std::string>{}(base_materials_text);
  return os.str();
}

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

// The residual figure: one panel per series of every experiment, r against time.
std::vector<std::uint8_t> residual_png(const std::vector<Target>& targets,
                                       const fit::Residuals& res, const std::string& title) {
  plots::Figure fig;
  fig.title = title;
  fig.x_title = "time since the experiment start [s]";
  std::size_t k = 0;
  for (const auto& t : targets) {
    for (const auto& s : t.run_template.series) {
      if (k >= res.series.size()) break;
      const auto& r = res.series[k++];
      plots::Panel p;
      p.title = t.label + " " + s.name + ": chi2/dof " +
                g6(r.points ? r.chi2 / double(r.points) : 0.0) + " over " +
                std::to_string(r.points);
      p.y_title = "residual / sigma";
      plots::Series line;
      line.label = "(observed - twin) / sigma";
      line.style = plots::Style::kScatter;
      line.marker_radius_px = 1;
      for (std::size_t i = 0; i < s.t_tai_ns.size() && i < r.normalised.size(); ++i) {
        line.x.push_back(double(s.t_tai_ns[i] - t.experiment.start_tai_ns) * 1e-9);
        line.y.push_back(r.normalised[i]);
      }
      p.series.push_back(line);
      p.horizontal_lines = {-2.0, 0.0, 2.0};
      p.height_px = 160;
      fig.panels.push_back(p);
    }
  }
  if (fig.panels.empty()) return {};
  const plots::Rendered img = plots::render(fig);
  std::vector<std::uint8_t> png;
  cv::imencode(".png", img.bgr, png);
  return png;
}

}  // namespace

int cmd_fit(int argc, char** argv, const char* version) {
  fit::Ranks ranks(&argc, &argv);
  // only rank 0 talks; every rank takes the same decisions
  std::ostream& log = ranks.root() ? std::cerr : *new std::ostringstream;  // NOLINT: lives to exit
  auto fail = [&](const std::string& m) {
    if (ranks.root()) std::cerr << "aosat fit: " << m << "\n";
    return kExitFailure;
  };
  auto usage = [&](const std::string& m) {
    if (ranks.root()) std::cerr << "aosat fit: " << m << "\n(run 'aosat fit --help' for usage)\n";
    return kExitUsage;
  };
  Options o;
  Args args(argc, argv);
  while (args.more()) {
    const std::string a = args.next();
    if (a == "-h" || a == "--help") {
      if (ranks.root()) std::cout << kUsage;
      return kExitOk;
    }
    if (a == "--plan") {
      o.plan = true;
      continue;
    }
    if (a == "--quiet") {
      o.quiet = true;
      continue;
    }
    if (a.rfind("--", 0) != 0) {
      o.passes.emplace_back(a);
      continue;
    }
    const auto v = args.value();
    if (!v) return usage(a + " needs a value");
    if (a == "--experiments") {
      for (const auto& s : split(*v, ',')) {
        const auto id = parse_int(s);
        if (!id || *id < 0 || *id > 65535) return usage("--experiments: '" + s + "' is not an id");
        o.experiment_ids.push_back(std::uint32_t(*id));
      }
    } else if (a == "--params") {
      for (const auto& s : split(*v, ',')) o.params.push_back(s);
    } else if (a == "--materials") {
      o.materials = *v;
    } else if (a == "--bounds") {
      o.bounds = *v;
    } else if (a == "--record") {
      o.record = *v;
    } else if (a == "--bed-library") {
      o.bed_library = *v;
    } else if (a == "--preset") {
      o.preset = *v;
    } else if (a == "--name") {
      o.name = *v;
      if (o.name.empty() || o.name.find_first_of("/ ") != std::string::npos)
        return usage("--name: no '/' or spaces");
    } else if (a == "--start" || a == "--at" || a == "--sigma-floor") {
      auto& m = a == "--start" ? o.start : (a == "--at" ? o.at : o.floors);
      if (!parse_assignments(*v, m)) return usage(a + " needs NAME=VALUE,...");
    } else if (a == "--region-half-width" || a == "--xtol" || a == "--hessian-step") {
      const auto d = parse_double(*v);
      if (!d || !(*d > 0)) return usage(a + " needs a number > 0");
      (a == "--xtol"           ? o.xtol
       : a == "--hessian-step" ? o.hessian_step
                               : o.region_half_width_m) = *d;
      if (a == "--hessian-step" && *d > 0.25) return usage("--hessian-step: at most 0.25");
    } else if (a == "--ensemble" || a == "--max-evaluations" || a == "--threads" || a == "--seed") {
      const auto n = parse_int(*v);
      if (!n || *n < 0) return usage(a + " needs a whole number");
      if (a == "--ensemble") {
        if (*n < 2 || *n > 64) return usage("--ensemble needs 2..64 (6 or more advised)");
        o.ensemble = int(*n);
      } else if (a == "--max-evaluations") {
        if (*n < 1) return usage("--max-evaluations needs >= 1");
        o.max_evaluations = int(*n);
      } else if (a == "--threads") {
        if (*n < 1 || *n > 1024) return usage("--threads needs 1..1024");
        o.threads = int(*n);
      } else {
        o.seed = std::uint64_t(*n);
      }
    } else {
      return usage("unknown option '" + a + "'");
    }
  }
  if (o.passes.empty()) return usage("at least one PASS.h5 is needed");
  if (o.experiment_ids.empty()) return usage("--experiments ID,... is required");
  if (o.params.empty()) return usage("--params P,... is required");
  if (o.materials.empty()) return usage("--materials FILE is required (the values not fitted)");
  if (o.bed_library.empty()) o.bed_library = default_bed_library();
  if (o.record.empty()) o.record = o.passes.front().string() + ".fit-" + o.name + ".sqlite";
  if (ranks.size() > o.ensemble)
    return fail(std::to_string(ranks.size()) + " ranks for an ensemble of " +
                std::to_string(o.ensemble) + ": give at most one rank per bed");

  try {
    // ---- parameters, their bounds and physical ranges (nothing is written before all checks)
    std::vector<fit::Parameter> ps;
    std::set<std::string> seen;
    for (const auto& n : o.params) {
      if (!seen.insert(n).second) return fail("parameter " + n + " given twice");
      ps.push_back(fit::default_bounds(n));
    }
    if (!o.bounds.empty()) {
      const toml::table doc = config::parse_file(o.bounds.string());
      const config::Table root(doc, o.bounds.string());
      for (const auto& [k, v] : root.raw())
        if (!seen.count(std::string(k.str())))
          return fail(o.bounds.string() + ": [" + std::string(k.str()) +
                      "] is not one of --params (" +
                      [&] {
                        std::string l;
                        for (const auto& n : o.params) l += (l.empty() ? "" : ", ") + n;
                        return l;
                      }() +
                      ")");
      for (auto& p : ps) {
        if (!root.has(p.name)) continue;
        const auto t = root.sub(p.name);
        t.allow_only({"lower", "upper"});
        if (t.has("lower")) p.lower = t.number("lower");
        if (t.has("upper")) p.upper = t.number("upper");
      }
    }
    for (const auto& p : ps) fit::check_physical(p);
    for (const auto* m : {&o.start, &o.at})
      for (const auto& [k, v] : *m) {
        if (!seen.count(k)) return fail("--start/--at: " + k + " is not one of --params");
        fit::check_physical_value(k, v);
        for (const auto& p : ps)
          if (p.name == k && (v < p.lower || v > p.upper))
            return fail(k + " = " + g6(v) + " is outside its bounds [" + g6(p.lower) + ", " +
                        g6(p.upper) + "]");
      }
    const std::vector<double> probe = [&] {
      std::vector<double> x;
      for (const auto& p : ps) x.push_back(0.5 * (p.lower + p.upper));
      return x;
    }();
    const std::string base_materials = materials_with(o.materials.string(), {}, {});
    (void)replay::preset_named(o.preset);

    // ---- passes: one spacecraft configuration
    std::string config0;
    for (const auto& pass : o.passes) {
      const products::ProductSummary s = products::read_summary(pass);
      // the spacecraft configuration a pass was decoded with: its telemetry dictionary (the
      // packets, fields and scales of ICD 4; a pass missing some streams is the same craft)
      const std::string cfg =
          "telemetry dictionary '" + std::filesystem::path(s.dictionary).filename().string() + "'";
      if (config0.empty()) {
        config0 = cfg;
      } else if (cfg != config0) {
        return fail(pass.string() + " is of another spacecraft configuration than " +
                    o.passes.front().string() + " (" + cfg + " against " + config0 +
                    "): one fit takes passes of one configuration");
      }
    }
    // ---- experiments: each id in the passes that have it; each with observables
    std::vector<Target> targets;
    for (auto id : o.experiment_ids) {
      bool found = false;
      for (const auto& pass : o.passes) {
        for (const auto& e : products::read_experiments(pass)) {
          if (e.experiment_id != id) continue;
          found = true;
          const std::string label = pass.filename().string() + ":" + std::to_string(id);
          if (e.kind != kKindPenetrometer)
            return fail("experiment " + label + " (" + products::experiment_kind_name(e.kind) +
                        ") has no observable the twin replays (the replay builds penetrometer "
                        "scenes only so far, docs/twin_replay.md)");
          const auto pen =
              products::read_table(pass, "/telemetry/PEN", {"force_n"}, "time_tai_ns", true);
          std::size_t n = 0;
          for (auto t : pen.t_tai_ns) n += (t >= e.start_tai_ns && t <= e.stop_tai_ns);
          if (n < 2)
            return fail("experiment " + label + " has no observables: " + std::to_string(n) +
                        " PEN sample(s) in its span");
          targets.push_back({pass, e, label, false, {}});
        }
      }
      if (!found) return fail("experiment " + std::to_string(id) + " is in none of the passes");
    }
    if (o.ensemble < 6 && ranks.root())
      log << "aosat fit: warning: an ensemble of " << o.ensemble
          << " beds; a correct model scores chi2/dof " << fit::expected_chi2_per_dof(o.ensemble)
          << " on average (6 or more beds advised)\n";

    // ---- one evaluation: every (experiment, member) replay, shared over the ranks
    const std::filesystem::path work = std::filesystem::path(o.record.string() + ".work") /
                                       ("rank" + std::to_string(ranks.rank()));
    std::filesystem::create_directories(work);
    const std::filesystem::path mat_file = work / "materials.toml";
    const int n_members = o.ensemble;
    const int n_tasks = int(targets.size()) * n_members;
    fit::ObjectiveOptions obj_opts;
    for (const auto& [k, v] : o.floors) obj_opts.floor_fraction_of_peak[k] = v;
    std::vector<double> current_x;
    auto replay_task = [&](int task) -> std::vector<double> {
      Target& t = targets[std::size_t(task / n_members)];
      const int member = task % n_members;
      replay::ReplayOptions ro;
      ro.pass_h5 = t.pass;
      ro.experiment_id = t.experiment.experiment_id;
      ro.preset = o.preset;
      ro.materials_file = mat_file;
      ro.bed_library = o.bed_library;
      ro.run_name = "fit-" + o.name;
      ro.threads = o.threads;
      ro.ensemble = 1;
      ro.region_half_width_m = o.region_half_width_m;
      ro.seed = o.seed + std::uint64_t(member);
      ro.quiet = true;
      ro.write_product = false;
      ro.software_version = std::string("aosat ") + version;
      std::ostringstream sink;
      const replay::ReplayReport r = replay::replay_experiment(ro, sink);
      if (!t.have_template) {
        t.run_template = r.run;
        t.have_template = true;
      }
      std::vector<double> flat;
      for (const auto& s : r.run.series) flat.insert(flat.end(), s.twin.begin(), s.twin.end());
      return flat;
    };
    auto ensure_templates = [&] {
      // a resumed fit served every evaluation from the record: one replay of member 0 per
      // experiment gives the series structure (times, observed, sigma) for the report
      for (std::size_t i = 0; i < targets.size(); ++i)
        if (!targets[i].have_template) {
          std::ofstream(mat_file) << materials_with(o.materials.string(), o.params, probe);
          (void)replay_task(int(i) * n_members);
        }
    };
    // members -> SeriesEnsemble per (experiment, series)
    auto ensembles = [&](const std::vector<std::vector<double>>& flat) {
      std::vector<fit::SeriesEnsemble> out;
      for (std::size_t e = 0; e < targets.size(); ++e) {
        const Target& t = targets[e];
        std::size_t off = 0;
        for (const auto& s : t.run_template.series) {
          fit::SeriesEnsemble se;
          se.experiment = t.label;
          se.name = s.name;
          se.observed = s.observed;
          se.observed_sigma = s.observed_sigma;
          for (int m = 0; m < n_members; ++m) {
            const auto& f = flat[e * std::size_t(n_members) + std::size_t(m)];
            if (f.size() < off + s.observed.size())
              throw fit::FitError(t.label + ": ensemble member " + std::to_string(m) +
                                  " returned other series than member 0");
            se.members.emplace_back(f.begin() + long(off),
                                    f.begin() + long(off + s.observed.size()));
          }
          off += s.observed.size();
          out.push_back(std::move(se));
        }
      }
      return out;
    };
    // the recorded payload (mean, scatter of every series) -> SeriesEnsemble
    auto summarised = [&](const std::vector<double>& payload) {
      std::vector<fit::SeriesEnsemble> out;
      std::size_t off = 0;
      for (const auto& t : targets)
        for (const auto& s : t.run_template.series) {
          fit::SeriesEnsemble se;
          se.experiment = t.label;
          se.name = s.name;
          se.observed = s.observed;
          se.observed_sigma = s.observed_sigma;
          se.ensemble = n_members;
          const std::size_t n = s.observed.size();
          if (payload.size() < off + 2 * n)
            throw fit::FitError(o.record.string() +
                                ": a recorded evaluation is shorter than the "
                                "series it should hold");
          se.mean.assign(payload.begin() + long(off), payload.begin() + long(off + n));
          se.scatter.assign(payload.begin() + long(off + n), payload.begin() + long(off + 2 * n));
          off += 2 * n;
          out.push_back(std::move(se));
        }
      return out;
    };

    // ---- plan
    if (o.plan) {
      std::vector<double> at;
      for (std::size_t i = 0; i < ps.size(); ++i)
        at.push_back(o.at.count(ps[i].name) ? o.at.at(ps[i].name) : probe[i]);
      int evaluation = 0;
      const auto wall0 = std::chrono::steady_clock::now();
      const fit::Predictor predict = [&](const std::vector<double>& x) {
        std::ofstream(mat_file) << materials_with(o.materials.string(), o.params, x);
        const auto flat = ranks.share(n_tasks, replay_task);
        const auto se = ensembles(flat);
        fit::Prediction p;
        for (const auto& s : se) {
          const fit::EnsembleStats st = fit::ensemble_stats(s.members);
          double peak = 0;
          for (double v : s.observed)
            if (std::isfinite(v)) peak = std::max(peak, std::abs(v));
          const auto f = obj_opts.floor_fraction_of_peak.find(s.name);
          const double floor = f == obj_opts.floor_fraction_of_peak.end() ? 0 : f->second * peak;
          for (std::size_t i = 0; i < st.mean.size(); ++i) {
            const double sd = std::isfinite(st.scatter[i]) ? st.scatter[i] : 0.0;
            const double so = s.observed_sigma[i];
            p.model.push_back(st.mean[i]);
            p.sigma.push_back(
                std::sqrt(so * so + (1.0 + 1.0 / n_members) * sd * sd + floor * floor));
          }
        }
        if (!o.quiet) log << "aosat fit --plan: evaluation " << ++evaluation << " done\n";
        return p;
      };
      const fit::Plan pl = fit::plan(ps, at, predict, o.hessian_step);
      if (ranks.root()) {
        std::cout
            << "plan: " << targets.size() << " experiment(s), ensemble " << n_members
            << " beds (seeds " << o.seed << ".." << o.seed + std::uint64_t(n_members) - 1 << "), "
            << pl.evaluations << " evaluations, "
            << g6(std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count())
            << " s\n";
        std::cout
            << "parameter        at           expected 1-sigma   bounds            constrained\n";
        for (std::size_t i = 0; i < ps.size(); ++i) {
          std::cout << std::left << std::setw(16) << ps[i].name << " " << std::setw(12)
                    << g6(pl.at[i]) << " " << std::setw(18)
                    << (pl.constrained[i] ? g6(pl.sigma[i]) : "-") << " [" << g6(ps[i].lower)
                    << ", " << g6(ps[i].upper) << "]   " << (pl.constrained[i] ? "yes" : "NO")
                    << std::right << "\n";
          if (!pl.notes[i].empty()) std::cout << "  note: " << pl.notes[i] << "\n";
        }
        if (ps.size() > 1) {
          std::cout << "expected correlation:\n";
          for (std::size_t i = 0; i < ps.size(); ++i) {
            std::cout << "  " << std::left << std::setw(10) << ps[i].name << std::right;
            for (std::size_t j = 0; j < ps.size(); ++j)
              std::cout << " " << std::setw(8) << std::setprecision(3) << pl.correlation[i][j];
            std::cout << std::setprecision(6) << "\n";
          }
        }
      }
      return kExitOk;
    }

    // ---- the fit
    const auto wall0 = std::chrono::steady_clock::now();
    std::unique_ptr<products::FitRecord> record;
    std::string record_error;
    if (ranks.root()) {
      try {
        record = std::make_unique<products::FitRecord>(o.record, o.name,
                                                       config_fingerprint(o, ps, base_materials));
      } catch (const std::exception& e) {
        record_error = e.what();
      }
    }
    ranks.broadcast(record_error);
    if (!record_error.empty()) return fail(record_error);
    std::int64_t index = 0;
    std::uint64_t served = 0, computed = 0;
    std::map<std::size_t, std::vector<double>> payloads;  // evaluation index -> payload (root)
    const fit::Objective objective = [&](const std::vector<double>& x, const std::string& stage) {
      const auto t0 = std::chrono::steady_clock::now();
      fit::Evaluation ev;
      ev.x = x;
      // rank 0 looks in the record: {found, chi2, points}
      std::vector<double> known;
      if (ranks.root()) {
        if (const auto rec = record->find(x)) {
          known = {1.0, rec->chi2, double(rec->points)};
          payloads[std::size_t(index)] = rec->payload;
        } else {
          known = {0.0, 0.0, 0.0};
        }
      }
      ranks.broadcast(known);
      std::string how;
      if (known[0] == 1.0) {
        ev.chi2 = known[1];
        ev.points = std::uint64_t(known[2]);
        ++served;
        how = "from the record";
      } else {
        std::ofstream(mat_file) << materials_with(o.materials.string(), o.params, x);
        const auto flat = ranks.share(n_tasks, replay_task);
        const auto se = ensembles(flat);
        const fit::Residuals res = fit::residuals(se, obj_opts);
        ev.chi2 = res.chi2;
        ev.points = res.points;
        ++computed;
        if (ranks.root()) {
          products::RecordedEvaluation rec;
          rec.index = index;
          rec.x = x;
          rec.chi2 = ev.chi2;
          rec.points = ev.points;
          rec.stage = stage;
          rec.wall_time_s =
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
          for (const auto& s : se) {
            const auto st = fit::ensemble_stats(s.members);
            rec.payload.insert(rec.payload.end(), st.mean.begin(), st.mean.end());
            rec.payload.insert(rec.payload.end(), st.scatter.begin(), st.scatter.end());
          }
          payloads[std::size_t(index)] = rec.payload;
          record->add(rec);
        }
        how =
            g6(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()) + " s";
      }
      if (!o.quiet) {
        log << "aosat fit: evaluation " << index << " (" << stage << ")";
        for (std::size_t i = 0; i < ps.size(); ++i) log << " " << ps[i].name << "=" << g6(x[i]);
        log << ": chi2 " << g6(ev.chi2) << " over " << ev.points << " (" << how << ")\n";
      }
      ++index;
      return ev;
    };
    fit::FitOptions fo;
    for (const auto& p : ps)
      if (o.start.count(p.name)) fo.start.push_back(o.start.at(p.name));
    if (!fo.start.empty() && fo.start.size() != ps.size())
      return fail("--start: give every parameter or none");
    fo.xtol = o.xtol;
    fo.max_evaluations = o.max_evaluations;
    fo.hessian_step = o.hessian_step;
    const fit::FitResult fr = fit::fit(ps, objective, fo);
    const double wall_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();

    if (ranks.root()) {
      // the evaluation that won, its series, the fitted run
      std::size_t best_i = 0;
      for (std::size_t i = 0; i < fr.evaluations.size(); ++i)
        if (fr.evaluations[i].x == fr.best) {
          best_i = i;
          break;
        }
      ensure_templates();
      const auto se = summarised(payloads.at(best_i));
      const fit::Residuals res = fit::residuals(se, obj_opts);
      const auto& u = fr.uncertainty;
      std::cout << "fit '" << o.name << "': " << fr.evaluations.size() << " evaluations ("
                << computed << " run, " << served << " from the record), " << g6(wall_s) << " s, "
                << ranks.size() << " rank(s), ensemble " << n_members << " beds (seeds " << o.seed
                << ".." << o.seed + std::uint64_t(n_members) - 1 << "); " << fr.stop_reason << "\n";
      std::cout << "chi2 " << g6(fr.chi2) << " over " << fr.points << " points: chi2/dof "
                << g6(fr.chi2 / double(fr.points))
                << " (a correct model: " << g6(fit::expected_chi2_per_dof(n_members)) << ")\n";
      std::cout << "parameter        best                   sigma        1-sigma interval        "
                   "2-sigma interval\n";
      std::string result_text;
      for (std::size_t i = 0; i < ps.size(); ++i) {
        std::cout << std::left << std::setw(16) << ps[i].name << " " << std::setw(22)
                  << g17(fr.best[i]) << " " << std::setw(12)
                  << (u.constrained[i] ? g6(u.sigma[i]) : "unconstrained") << " ["
                  << g6(u.lower1[i]) << ", " << g6(u.upper1[i]) << "]   [" << g6(u.lower2[i])
                  << ", " << g6(u.upper2[i]) << "]" << std::right << "\n";
        if (!u.notes[i].empty()) std::cout << "  note: " << u.notes[i] << "\n";
        result_text += (result_text.empty() ? "" : "; ") + ps[i].name + " = " + g6(fr.best[i]) +
                       (u.constrained[i] ? " +- " + g6(u.sigma[i]) : " (unconstrained)");
      }
      if (ps.size() > 1) {
        std::cout << "correlation:\n";
        for (std::size_t i = 0; i < ps.size(); ++i) {
          std::cout << "  " << std::left << std::setw(10) << ps[i].name << std::right;
          for (std::size_t j = 0; j < ps.size(); ++j)
            std::cout << " " << std::setw(8) << std::setprecision(3) << u.correlation[i][j];
          std::cout << std::setprecision(6) << "\n";
        }
      }
      for (const auto& s : res.series)
        std::cout << "  " << s.experiment << " " << std::left << std::setw(14) << s.name
                  << std::right << " chi2/dof " << g6(s.points ? s.chi2 / double(s.points) : 0)
                  << " over " << s.points << " (sigma floor " << g6(s.sigma_floor) << ")\n";

      // the report and the fitted run, into every pass
      products::FitReport rep;
      rep.name = o.name;
      rep.method =
          "NLopt LN_BOBYQA (Powell 2009) on the parameters scaled to their bounds; "
          "uncertainty: least-squares quadratic of the evaluations within 2.5 design "
          "steps, covariance 2 H^-1";
      rep.parameter_names = o.params;
      for (std::size_t i = 0; i < ps.size(); ++i) {
        rep.lower_bound.push_back(ps[i].lower);
        rep.upper_bound.push_back(ps[i].upper);
        rep.constrained.push_back(u.constrained[i] ? 1 : 0);
        for (std::size_t j = 0; j < ps.size(); ++j) {
          rep.covariance.push_back(u.covariance[i][j]);
          rep.correlation.push_back(u.correlation[i][j]);
        }
      }
      rep.best = fr.best;
      rep.sigma = u.sigma;
      rep.lower_1sigma = u.lower1;
      rep.upper_1sigma = u.upper1;
      rep.lower_2sigma = u.lower2;
      rep.upper_2sigma = u.upper2;
      rep.notes = u.notes;
      rep.chi2 = fr.chi2;
      rep.points = fr.points;
      rep.expected_chi2_per_dof = fit::expected_chi2_per_dof(n_members);
      rep.ensemble = n_members;
      for (int m = 0; m < n_members; ++m) rep.bed_seeds.push_back(o.seed + std::uint64_t(m));
      rep.preset = o.preset;
      for (const auto& p : o.passes) rep.passes += (rep.passes.empty() ? "" : ";") + p.string();
      for (const auto& t : targets)
        rep.experiments += (rep.experiments.empty() ? "" : ";") + t.label;
      rep.stop_reason = fr.stop_reason;
      rep.record_file = o.record.string();
      rep.software_version = std::string("aosat ") + version;
      rep.wall_time_s = wall_s;
      rep.ranks = ranks.size();
      rep.fitted_run = "fit-" + o.name;
      for (const auto& e : fr.evaluations) {
        rep.evaluation_x.insert(rep.evaluation_x.end(), e.x.begin(), e.x.end());
        rep.evaluation_chi2.push_back(e.chi2);
        rep.evaluation_stage.push_back(e.stage);
      }
      for (const auto& s : res.series) {
        rep.series_names.push_back(s.experiment + " " + s.name);
        rep.series_chi2.push_back(s.chi2);
        rep.series_points.push_back(s.points);
      }
      rep.residual_png = residual_png(targets, res, "fit " + o.name + ": " + result_text);
      std::size_t k = 0;
      for (auto& t : targets) {
        products::TwinRun run = t.run_template;
        run.run_name = "fit-" + o.name;
        run.ensemble_size = n_members;
        for (std::size_t i = 0; i < ps.size(); ++i)
          run.material_parameters[ps[i].name] = fr.best[i];
        run.preset_description += "fit " + o.name + ": best of " +
                                  std::to_string(fr.evaluations.size()) + " evaluations\n";
        for (auto& s : run.series) {
          s.twin = se[k].mean;
          s.twin_scatter = se[k].scatter;
          ++k;
        }
        products::write_twin_run(t.pass, run);
      }
      for (const auto& p : o.passes) products::write_fit_report(p, rep);
      products::FitSummaryRow row;
      row.name = o.name;
      row.passes = rep.passes;
      row.experiments = rep.experiments;
      for (const auto& p : ps) row.parameters += (row.parameters.empty() ? "" : ",") + p.name;
      row.preset = o.preset;
      row.created_utc = utc_now();
      row.chi2 = fr.chi2;
      row.points = fr.points;
      row.evaluations = fr.evaluations.size();
      row.ensemble = n_members;
      row.result_text = result_text;
      record->add_summary(row);
      std::cout << "written: /fits/" << o.name << " and /twin/<ID>/fit-" << o.name << " in";
      for (const auto& p : o.passes) std::cout << " " << p.string();
      std::cout << "; record " << o.record.string() << "\n";
    }
    std::error_code ec;
    std::filesystem::remove_all(work, ec);
    std::filesystem::remove(work.parent_path(), ec);  // only once every rank's folder is gone
    return kExitOk;
  } catch (const std::exception& e) {
    return fail(e.what());
  }
}

}  // namespace aosat::cli
