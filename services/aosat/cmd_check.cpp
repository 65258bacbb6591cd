// `aosat check PASS.h5 [--config FILE] [--catalogue CAT.sqlite]`: runs the anomaly checks
// (checks/, configs/checks.toml) on a finished pass product, writes /anomalies into it and, with
// --catalogue, the pass's rows of the anomalies table. Wiring only: the rules live in checks/,
// the storage in products/.
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>

#include "anomaly_table.hpp"
#include "aosat/checks/checks.hpp"
#include "aosat/common/toml_config.hpp"
#include "aosat/products/anomalies.hpp"
#include "aosat/products/catalogue.hpp"
#include "aosat/products/pass_product.hpp"
#include "cli_util.hpp"
#include "commands.hpp"

namespace aosat::cli {
namespace {

constexpr const char* kCmd = "check";

const char* kUsage = R"(usage: aosat check PASS.h5 [--config FILE] [--catalogue CAT.sqlite] [--json]

Runs the automated anomaly checks on a finished pass product (docs/checks.md): per-field limits
with severities, rate of change, stuck values and cadence gaps; frame loss and RS corrections;
the time-correlation residual and clock jumps; the spin rate against the last SPIN_CMD; the
penetrometer force against its stroke; IMU A against IMU B; twin residuals; values the telemetry
dictionary flags out of range. Writes /anomalies into the product (a second run replaces it,
docs/products.md) and prints the anomalies raised.

options:
  --config FILE      check rules (default: the embedded configs/checks.toml)
  --catalogue FILE   SQLite catalogue holding the pass: its anomalies table gets the rows, with
                     acknowledgements kept for anomalies raised again (docs/catalogue.md)
  --json             print the anomalies as JSON on stdout
  --quiet            print nothing but errors
  -h, --help         this text

exit status: 0 ok (also when anomalies were raised), 1 unreadable product or config, a rule
naming what the product lacks, or an I/O error, 2 bad usage
)";

}  // namespace

int cmd_check(int argc, char** argv, const char* version) {
  Args args(argc, argv);
  std::string pass, config_path, catalogue;
  bool json = false, quiet = false;
  while (args.more()) {
    const std::string a = args.next();
    if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      return kExitOk;
    } else if (a == "--config" || a == "--catalogue") {
      const auto v = args.value();
      if (!v || v->empty()) return usage_error(kCmd, a + " needs a file");
      (a == "--config" ? config_path : catalogue) = *v;
    } else if (a == "--json") {
      json = true;
    } else if (a == "--quiet") {
      quiet = true;
    } else if (!a.empty() && a[0] == '-') {
      return usage_error(kCmd, "unknown option '" + a + "'");
    } else if (pass.empty()) {
      pass = a;
    } else {
      return usage_error(kCmd, "one product at a time ('" + a + "' is extra)");
    }
  }
  if (pass.empty()) return usage_error(kCmd, "no pass product given");
  try {
    const checks::CheckConfig config = config_path.empty() ? checks::default_check_config()
                                                           : checks::load_check_config(config_path);
    const checks::CheckReport report = checks::run_checks(pass, config);
    products::AnomalyRunInfo info;
    info.config = config.source;
    info.software_version = version;
    info.skipped = report.skipped;
    products::write_anomalies(pass, report.anomalies, info);
    const auto summary = products::read_summary(pass);
    if (!catalogue.empty()) {
      products::Catalogue cat(catalogue);
      cat.record_anomalies(summary.pass_id, report.anomalies, summary.tai_minus_utc_s);
    }
    if (json) {
      nlohmann::json out = {{"pass_id", summary.pass_id}, {"product_path", pass},
                            {"config", config.source},    {"evaluated", report.evaluated},
                            {"skipped", report.skipped},  {"anomalies", nlohmann::json::array()}};
      for (const auto& a : report.anomalies)
        out["anomalies"].push_back(anomaly_json(a, summary.tai_minus_utc_s));
      std::cout << out.dump(2) << "\n";
    } else if (!quiet) {
      std::printf("pass %s: %zu rules evaluated, %zu anomal%s (%s)\n", summary.pass_id.c_str(),
                  report.evaluated.size(), report.anomalies.size(),
                  report.anomalies.size() == 1 ? "y" : "ies", config.source.c_str());
      std::vector<AnomalyRow> rows;
      for (const auto& a : report.anomalies) rows.push_back({a, false, ""});
      print_anomaly_table(rows, summary.tai_minus_utc_s);
      for (const auto& s : report.skipped) std::printf("  skipped %s\n", s.c_str());
    }
    return kExitOk;
  } catch (const std::exception& e) {
    return failure(kCmd, e.what());
  }
}

}  // namespace aosat::cli
