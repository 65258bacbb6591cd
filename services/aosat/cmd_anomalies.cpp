// `aosat anomalies PASS.h5|CATALOGUE.sqlite [--json] [--pass ID] [--ack ID --by NAME]`: lists the
// anomalies `aosat check` raised (the product's /anomalies, or the catalogue's anomalies table
// with acknowledgements), or acknowledges one in the catalogue. Wiring only: products/ reads and
// writes both.
#include <chrono>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>

#include "anomaly_table.hpp"
#include "aosat/products/anomalies.hpp"
#include "aosat/products/catalogue.hpp"
#include "aosat/products/file_kind.hpp"
#include "aosat/products/pass_product.hpp"
#include "aosat/products/time_format.hpp"
#include "cli_util.hpp"
#include "commands.hpp"

namespace aosat::cli {
namespace {

constexpr const char* kCmd = "anomalies";

const char* kUsage = R"(usage: aosat anomalies PASS.h5|CATALOGUE.sqlite [--json] [--pass ID]
       aosat anomalies CATALOGUE.sqlite --ack ID --by NAME
       aosat anomalies PASS.h5 --catalogue CATALOGUE.sqlite --ack ID --by NAME

Lists the anomalies `aosat check` raised: from a pass product's /anomalies (docs/products.md)
or from a catalogue's anomalies table, every pass or the one named by --pass, with who
acknowledged each (docs/catalogue.md). --ack marks one acknowledged in the catalogue (the
product is not changed: acknowledgements live in the catalogue).

options:
  --json             machine-readable output (one JSON object on stdout)
  --pass ID          only the pass ID (a catalogue)
  --catalogue FILE   with a product: the catalogue to read acknowledgements from / write to
  --ack ID --by NAME acknowledge anomaly ID (e.g. AOSAT-20261213T120000-3) as NAME
  -h, --help         this text

exit status: 0 ok, 1 missing or unreadable input, unknown anomaly id, 2 bad usage
)";

// The current UTC as ISO text (time_format's converter, whose epoch is 2000-01-01T12:00:00,
// with TAI - UTC = 0 so the Unix clock's UTC passes through unchanged).
std::string utc_now() {
  const auto now = std::chrono::system_clock::now().time_since_epoch();
  const std::int64_t unix_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(now).count();
  constexpr std::int64_t kJ2000FromUnixNs = (10957LL * 86400 + 43200) * 1'000'000'000LL;
  return products::tai_ns_to_utc_iso(unix_ns - kJ2000FromUnixNs, 0);
}

}  // namespace

int cmd_anomalies(int argc, char** argv) {
  Args args(argc, argv);
  std::string input, pass_id, catalogue, ack, by;
  bool json = false;
  while (args.more()) {
    const std::string a = args.next();
    if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      return kExitOk;
    } else if (a == "--pass" || a == "--catalogue" || a == "--ack" || a == "--by") {
      const auto v = args.value();
      if (!v || v->empty()) return usage_error(kCmd, a + " needs a value");
      (a == "--pass" ? pass_id : a == "--catalogue" ? catalogue : a == "--ack" ? ack : by) = *v;
    } else if (a == "--json") {
      json = true;
    } else if (!a.empty() && a[0] == '-') {
      return usage_error(kCmd, "unknown option '" + a + "'");
    } else if (input.empty()) {
      input = a;
    } else {
      return usage_error(kCmd, "one input at a time ('" + a + "' is extra)");
    }
  }
  if (input.empty()) return usage_error(kCmd, "no pass product or catalogue given");
  if (!ack.empty() && by.empty()) return usage_error(kCmd, "--ack needs --by NAME");
  if (ack.empty() && !by.empty()) return usage_error(kCmd, "--by goes with --ack ID");
  try {
    const auto kind = products::archive_file_kind(input);
    if (kind == products::ArchiveFileKind::kMissing) return failure(kCmd, input + ": no such file");
    if (kind == products::ArchiveFileKind::kUnknown)
      return failure(kCmd, input + ": neither a pass product (HDF5) nor a catalogue (SQLite)");
    const bool is_product = kind == products::ArchiveFileKind::kPassProduct;
    if (is_product && !pass_id.empty())
      return usage_error(kCmd, "--pass selects a pass of a catalogue; a product holds one");
    const std::string cat_path = is_product ? catalogue : input;
    if (!ack.empty()) {
      if (cat_path.empty())
        return usage_error(kCmd,
                           "--ack on a product needs --catalogue FILE (acknowledgements live in "
                           "the catalogue)");
      products::Catalogue cat(cat_path);
      if (!cat.acknowledge_anomaly(ack, by, utc_now()))
        return failure(kCmd, cat_path + ": no anomaly '" + ack + "'");
      std::printf("anomaly %s acknowledged by %s\n", ack.c_str(), by.c_str());
      return kExitOk;
    }
    std::vector<AnomalyRow> rows;
    std::int64_t tai_minus_utc_s = 37;
    std::string what;
    if (is_product) {
      const auto summary = products::read_summary(input);
      tai_minus_utc_s = summary.tai_minus_utc_s;
      for (auto& a : products::read_anomalies(input)) rows.push_back({a, false, ""});
      if (!cat_path.empty()) {
        products::Catalogue cat(cat_path, products::CatalogueAccess::kReadOnly);
        for (const auto& r : cat.anomalies(summary.pass_id))
          for (auto& row : rows)
            if (row.anomaly.id == r.anomaly.id) {
              row.acknowledged = r.acknowledged;
              row.acknowledged_by = r.acknowledged_by;
            }
      }
      what = "pass " + summary.pass_id;
    } else {
      products::Catalogue cat(input, products::CatalogueAccess::kReadOnly);
      for (const auto& r : cat.anomalies(pass_id))
        rows.push_back({r.anomaly, r.acknowledged, r.acknowledged_by});
      what = pass_id.empty() ? "catalogue " + input : "pass " + pass_id;
    }
    if (json) {
      nlohmann::json out = {{"input", input}, {"anomalies", nlohmann::json::array()}};
      for (const auto& r : rows) {
        auto j = anomaly_json(r.anomaly, tai_minus_utc_s);
        j["acknowledged"] = r.acknowledged;
        j["acknowledged_by"] = r.acknowledged_by;
        out["anomalies"].push_back(j);
      }
      std::cout << out.dump(2) << "\n";
      return kExitOk;
    }
    std::printf("%s: %zu anomal%s\n", what.c_str(), rows.size(), rows.size() == 1 ? "y" : "ies");
    print_anomaly_table(rows, tai_minus_utc_s, !cat_path.empty());
    return kExitOk;
  } catch (const std::exception& e) {
    return failure(kCmd, e.what());
  }
}

}  // namespace aosat::cli
