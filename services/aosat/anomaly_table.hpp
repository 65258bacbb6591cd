// Printing anomalies for `aosat check` and `aosat anomalies`: one short table for an operator,
// one JSON object per anomaly for scripts.
#pragma once

#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "aosat/products/anomalies.hpp"
#include "aosat/products/time_format.hpp"

namespace aosat::cli {

struct AnomalyRow {
  products::Anomaly anomaly;
  bool acknowledged = false;
  std::string acknowledged_by;
};

inline nlohmann::json anomaly_json(const products::Anomaly& a, std::int64_t tai_minus_utc_s) {
  return {{"id", a.id},
          {"rule", a.rule},
          {"kind", a.kind},
          {"severity", a.severity},
          {"stream", a.stream},
          {"field", a.field},
          {"start_tai_ns", a.start_tai_ns},
          {"stop_tai_ns", a.stop_tai_ns},
          {"start_utc", products::tai_ns_to_utc_iso(a.start_tai_ns, tai_minus_utc_s)},
          {"stop_utc", products::tai_ns_to_utc_iso(a.stop_tai_ns, tai_minus_utc_s)},
          {"samples", a.samples},
          {"value", a.value},
          {"limit", a.limit},
          {"unit", a.unit},
          {"message", a.message}};
}

inline void print_anomaly_table(const std::vector<AnomalyRow>& rows, std::int64_t tai_minus_utc_s,
                                bool with_ack = false) {
  if (rows.empty()) return;
  std::printf("  %-28s %-8s %-18s %-22s %-24s %9s %12s %12s%s\n", "id", "severity", "rule",
              "stream/field", "start (UTC)", "length_s", "value", "limit",
              with_ack ? "  acknowledged" : "");
  for (const auto& r : rows) {
    const auto& a = r.anomaly;
    const std::string where = a.stream.empty() ? a.field : a.stream + " " + a.field;
    std::string utc = products::tai_ns_to_utc_iso(a.start_tai_ns, tai_minus_utc_s);
    if (utc.size() > 24) utc = utc.substr(0, 23) + "Z";  // to the millisecond in the table
    std::printf("  %-28s %-8s %-18s %-22s %-24s %9.3f %12.6g %12.6g%s\n", a.id.c_str(),
                a.severity.c_str(), a.rule.c_str(), where.c_str(), utc.c_str(),
                (a.stop_tai_ns - a.start_tai_ns) * 1e-9, a.value, a.limit,
                with_ack ? (r.acknowledged ? ("  by " + r.acknowledged_by).c_str() : "  no") : "");
  }
}

}  // namespace aosat::cli
