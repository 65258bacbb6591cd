// `aosat experiments PASS.h5|CATALOGUE.sqlite [--json]`: the experiments of a pass (products::
// derive_experiments, stored as /experiments in the product and the experiments tables of the
// catalogue): id, kind, start and stop, lost ends and what they rest on, and the device commands
// issued inside each. Wiring only: the table comes from products/.
#include <cstdio>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "aosat/products/catalogue.hpp"
#include "aosat/products/experiment_science.hpp"
#include "aosat/products/experiments.hpp"
#include "aosat/products/file_kind.hpp"
#include "aosat/products/pass_product.hpp"
#include "aosat/products/time_format.hpp"
#include "cli_util.hpp"
#include "commands.hpp"

namespace aosat::cli {
namespace {

constexpr const char* kCmd = "experiments";

const char* kUsage = R"(usage: aosat experiments PASS.h5|CATALOGUE.sqlite [--json] [--pass ID]

Lists the experiments of a pass: id, kind, start and stop (TAI ns and UTC), whether its start or
stop event was lost and what the range then rests on (docs/products.md, /experiments), and the
device commands issued between start and stop, and the one-line science summary of each where
`aosat reconstruct` wrote one (/reconstruct/experiments). A pass product gives its pass; a catalogue
(docs/catalogue.md) every pass it records, oldest first, or the one named by --pass. A product
of an unfinished pass has no table yet: its experiments are derived from its streams.

options:
  --json            machine-readable output (one JSON object on stdout)
  --pass ID         only the pass ID (a catalogue; a product must hold that pass)
  --tai-minus-utc S TAI - UTC in seconds for printed UTC times (default: the product's attribute,
                    or what the catalogue recorded for each pass)
  -h, --help        this text

exit status: 0 ok (also when a pass has no experiments), 1 missing or unreadable input, 2 bad usage
)";

struct PassExperiments {
  std::string pass_id;
  std::string product_path;
  bool complete = false;
  bool stored = true;  // read from a table (false: derived from an unfinished product's streams)
  std::int64_t tai_minus_utc_s = 37;
  std::vector<products::Experiment> experiments;
  // The science products of `aosat reconstruct` (/reconstruct/experiments), by experiment id.
  std::map<std::uint32_t, products::ExperimentScienceSummary> science;
};

std::string end_text(bool lost, products::ExperimentBound bound) {
  const std::string b = products::experiment_bound_name(bound);
  return lost ? "LOST (" + b + ")" : b;
}

nlohmann::json to_json(const PassExperiments& p, const std::string& where) {
  using nlohmann::json;
  const auto utc = [&](std::int64_t t) {
    return products::tai_ns_to_utc_iso(t, p.tai_minus_utc_s);
  };
  json list = json::array();
  for (std::size_t i = 0; i < p.experiments.size(); ++i) {
    const auto& e = p.experiments[i];
    json commands = json::array();
    for (const auto& c : e.commands) {
      json fields = json::parse(c.fields_json, nullptr, false);
      if (fields.is_discarded())
        throw std::runtime_error(where + ": experiment " + std::to_string(e.experiment_id) +
                                 ": command fields are not JSON: '" + c.fields_json + "'");
      commands.push_back({{"event_type", c.type},
                          {"event_name", c.name},
                          {"time_tai_ns", c.t_tai_ns},
                          {"time_utc", utc(c.t_tai_ns)},
                          {"sclk_ticks", c.sclk_ticks},
                          {"event_row", c.event_row},
                          {"fields", fields}});
    }
    json science = nullptr;
    if (const auto it = p.science.find(e.experiment_id); it != p.science.end())
      science = {{"analysis", it->second.analysis},
                 {"status", it->second.status},
                 {"summary", it->second.summary}};
    list.push_back({{"index", i},
                    {"science", science},
                    {"experiment_id", e.experiment_id},
                    {"kind", e.kind},
                    {"kind_name", products::experiment_kind_name(e.kind)},
                    {"start_tai_ns", e.start_tai_ns},
                    {"stop_tai_ns", e.stop_tai_ns},
                    {"start_utc", utc(e.start_tai_ns)},
                    {"stop_utc", utc(e.stop_tai_ns)},
                    {"duration_s", double(e.stop_tai_ns - e.start_tai_ns) * 1e-9},
                    {"start_sclk_ticks", e.start_sclk_ticks},
                    {"stop_sclk_ticks", e.stop_sclk_ticks},
                    {"start_lost", e.start_lost},
                    {"stop_lost", e.stop_lost},
                    {"start_bound", products::experiment_bound_name(e.start_bound)},
                    {"stop_bound", products::experiment_bound_name(e.stop_bound)},
                    {"commands", commands}});
  }
  return {{"pass_id", p.pass_id},
          {"product_path", p.product_path},
          {"complete", p.complete},
          {"experiments_stored", p.stored},
          {"experiments", list}};
}

void print_text(const PassExperiments& p) {
  const auto utc = [&](std::int64_t t) {
    return products::tai_ns_to_utc_iso(t, p.tai_minus_utc_s);
  };
  const std::size_t n = p.experiments.size();
  std::printf("pass %s: %zu experiment%s (%s%s)\n", p.pass_id.c_str(), n, n == 1 ? "" : "s",
              p.product_path.c_str(),
              p.stored ? "" : "; no table in the product: derived from its streams");
  if (n == 0) return;
  std::printf("%5s %6s %-16s %-30s %-30s %11s %-12s %-12s %8s\n", "index", "id", "kind",
              "start (UTC)", "stop (UTC)", "duration_s", "start", "stop", "commands");
  for (std::size_t i = 0; i < n; ++i) {
    const auto& e = p.experiments[i];
    const std::string kind = std::to_string(e.kind) + " " + products::experiment_kind_name(e.kind);
    std::printf("%5zu %6u %-16s %-30s %-30s %11.3f %-12s %-12s %8zu\n", i,
                unsigned{e.experiment_id}, kind.c_str(), utc(e.start_tai_ns).c_str(),
                utc(e.stop_tai_ns).c_str(), double(e.stop_tai_ns - e.start_tai_ns) * 1e-9,
                end_text(e.start_lost, e.start_bound).c_str(),
                end_text(e.stop_lost, e.stop_bound).c_str(), e.commands.size());
  }
  for (std::size_t i = 0; i < n; ++i) {
    const auto& e = p.experiments[i];
    std::printf("\nexperiment %u (index %zu): %zu command%s\n", unsigned{e.experiment_id}, i,
                e.commands.size(), e.commands.size() == 1 ? "" : "s");
    if (const auto it = p.science.find(e.experiment_id); it != p.science.end())
      std::printf("  science: %s\n", it->second.summary.c_str());
    if (e.commands.empty()) continue;
    std::printf("  %-30s %14s %-10s %s\n", "time (UTC)", "after_start_s", "type", "fields");
    for (const auto& c : e.commands)
      std::printf("  %-30s %14.3f %-10s %s\n", utc(c.t_tai_ns).c_str(),
                  double(c.t_tai_ns - e.start_tai_ns) * 1e-9, c.name.c_str(),
                  c.fields_json.c_str());
  }
}

// What the catalogue recorded as TAI - UTC for a pass: its start time in both scales.
std::int64_t recorded_tai_minus_utc_s(const products::PassRecord& r) {
  try {
    const std::int64_t utc_as_tai0 = products::utc_iso_to_tai_ns(r.start_utc, 0);
    return (r.start_tai_ns - utc_as_tai0) / 1'000'000'000LL;  // exact: whole seconds (ICD 4)
  } catch (const std::invalid_argument&) {
    return r.tai_minus_utc_s;
  }
}

}  // namespace

int cmd_experiments(int argc, char** argv) {
  Args args(argc, argv);
  std::string path, pass;
  bool json = false;
  std::optional<std::int64_t> tai_minus_utc;
  while (args.more()) {
    const std::string a = args.next();
    if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      return kExitOk;
    } else if (a == "--json") {
      json = true;
    } else if (a == "--pass") {
      const auto v = args.value();
      if (!v || v->empty()) return usage_error(kCmd, "--pass needs a pass id");
      pass = *v;
    } else if (a == "--tai-minus-utc") {
      const auto v = args.value();
      tai_minus_utc = v ? parse_int(*v) : std::nullopt;
      if (!tai_minus_utc) return usage_error(kCmd, "--tai-minus-utc needs whole seconds");
    } else if (a.size() > 1 && a[0] == '-') {
      return usage_error(kCmd, "unknown option '" + a + "'");
    } else if (path.empty()) {
      path = a;
    } else {
      return usage_error(kCmd, "more than one input given ('" + path + "', '" + a + "')");
    }
  }
  if (path.empty()) return usage_error(kCmd, "no pass product or catalogue given");
  try {
    std::vector<PassExperiments> passes;
    std::string source;
    switch (products::archive_file_kind(path)) {
      case products::ArchiveFileKind::kMissing:
        return failure(kCmd, "cannot open '" + path + "': No such file or directory");
      case products::ArchiveFileKind::kUnknown:
        return failure(kCmd, "cannot read '" + path +
                                 "': neither a pass product (HDF5) nor a catalogue (SQLite)");
      case products::ArchiveFileKind::kPassProduct: {
        source = "product";
        auto s = products::read_summary(path);
        if (!pass.empty() && pass != s.pass_id)
          return failure(
              kCmd, "product '" + path + "' holds pass '" + s.pass_id + "', not '" + pass + "'");
        passes.push_back({s.pass_id,
                          s.path,
                          s.complete,
                          s.experiments_stored,
                          tai_minus_utc.value_or(s.tai_minus_utc_s),
                          std::move(s.experiments),
                          {}});
        if (s.complete)
          for (auto& x : products::read_experiment_science(path))
            passes.back().science[x.experiment_id] = std::move(x);
        break;
      }
      case products::ArchiveFileKind::kCatalogue: {
        source = "catalogue";
        const products::Catalogue cat(path, products::CatalogueAccess::kReadOnly);
        for (const auto& r : cat.passes()) {
          if (!pass.empty() && r.pass_id != pass) continue;
          passes.push_back({r.pass_id,
                            r.product_path,
                            r.status == "complete",
                            true,
                            tai_minus_utc.value_or(recorded_tai_minus_utc_s(r)),
                            cat.experiments(r.pass_id),
                            {}});
        }
        if (!pass.empty() && passes.empty())
          return failure(kCmd, "catalogue '" + path + "' has no pass '" + pass + "'");
        break;
      }
    }
    if (json) {
      nlohmann::json out = {{"source", source}, {"path", path}};
      out["passes"] = nlohmann::json::array();
      for (const auto& p : passes) out["passes"].push_back(to_json(p, path));
      std::cout << out.dump(2) << "\n";
    } else {
      if (passes.empty()) std::printf("catalogue %s records no passes\n", path.c_str());
      for (std::size_t i = 0; i < passes.size(); ++i) {
        if (i > 0) std::printf("\n");
        print_text(passes[i]);
      }
    }
    return kExitOk;
  } catch (const std::exception& e) {
    return failure(kCmd, e.what());
  }
}

}  // namespace aosat::cli
