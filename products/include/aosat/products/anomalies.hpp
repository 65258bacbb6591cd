// Anomalies raised by the automated checks (checks/, `aosat check`), as plain data, and where
// they are stored: /anomalies in the pass product (docs/products.md "Anomalies") and the
// anomalies table of the SQLite catalogue (catalogue.hpp, docs/catalogue.md) with its
// acknowledgement columns. products/ alone knows both layouts.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace aosat::products {

// One anomaly: a rule violated over a TAI range. Consecutive violating samples are one anomaly.
struct Anomaly {
  std::string id;        // "<pass_id>-<n>", n = 1.. in TAI order: unique across passes
  std::string rule;      // the rule's name in the check config, e.g. "hk_temp_limits"
  std::string kind;      // limit, rate, stuck, cadence, dictionary_range, frame_loss, ...
  std::string severity;  // "warning" or "critical"
  std::string stream;    // e.g. "HK", "EVENT_SPIN_CMD"; "" for link-level rules
  std::string field;     // e.g. "temp_c[4]"; "" when the rule is not about one field
  std::int64_t start_tai_ns = 0;
  std::int64_t stop_tai_ns = 0;
  std::uint64_t samples = 0;  // violating samples merged into it (1 for a pass-level rule)
  double value = 0.0;         // the worst value, in the field's physical unit
  double limit = 0.0;         // the limit that value broke
  std::string unit;
  std::string message;  // one line for an operator
};

// What one run of the checks was: written as attributes of /anomalies.
struct AnomalyRunInfo {
  std::string config;                // the check config used ("embedded" or its path)
  std::string software_version;      // of the checker
  std::vector<std::string> skipped;  // rules not evaluated, each with why ("spin_command: ...")
};

// Replaces /anomalies of the finished product at pass_h5 (a second run leaves only its own).
// Throws ProductError naming the file.
void write_anomalies(const std::filesystem::path& pass_h5, const std::vector<Anomaly>& anomalies,
                     const AnomalyRunInfo& info);
// The anomalies of a product in stored order; has_anomalies() false: never checked (the read
// then throws ProductError).
bool has_anomalies(const std::filesystem::path& pass_h5);
std::vector<Anomaly> read_anomalies(const std::filesystem::path& pass_h5,
                                    AnomalyRunInfo* info = nullptr);

}  // namespace aosat::products
