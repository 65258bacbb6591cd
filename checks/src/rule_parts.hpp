// Private to checks/: the building blocks shared by the rules of a finished product
// (run_checks.cpp) and the incremental per-field rules (field_monitor.cpp), so a rule evaluated
// live and on the product merges and reports its violations the same way.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "aosat/checks/checks.hpp"
#include "aosat/products/anomalies.hpp"

namespace aosat::checks::detail {

using products::Anomaly;

inline std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

// Merges consecutive violating rows of one (rule, kind, stream, field) into anomalies.
class Merger {
 public:
  // merge_gap_ns > 0: violations apart by at most this much are one anomaly even with rows
  // within the limit between them (a residual that dips below its limit now and then).
  Merger(std::vector<Anomaly>& out, Anomaly proto, std::string what, std::int64_t merge_gap_ns = 0)
      : out_(out), proto_(std::move(proto)), what_(std::move(what)), merge_gap_ns_(merge_gap_ns) {}
  ~Merger() { close(); }
  Merger(const Merger&) = delete;
  Merger& operator=(const Merger&) = delete;

  // excess: how far beyond the limit (>= 0), to pick the worst sample of the run.
  void add(std::size_t row, std::int64_t t, double value, double limit, double excess,
           Severity sev) {
    if (open_ && row != last_row_ + 1 &&
        !(merge_gap_ns_ > 0 && t - cur_.stop_tai_ns <= merge_gap_ns_))
      close();
    if (!open_) {
      cur_ = proto_;
      cur_.start_tai_ns = t;
      cur_.samples = 0;
      worst_ = -1.0;
      worst_rank_ = -1;
      open_ = true;
    }
    cur_.stop_tai_ns = t;
    ++cur_.samples;
    // The worst sample: the most severe, then the farthest beyond its limit.
    const int rank = sev == Severity::kCritical ? 1 : 0;
    if (rank > worst_rank_ || (rank == worst_rank_ && excess > worst_)) {
      worst_rank_ = rank;
      worst_ = excess;
      cur_.value = value;
      cur_.limit = limit;
      cur_.severity = severity_name(sev);
    }
    last_row_ = row;
  }
  void close() {
    if (!open_) return;
    open_ = false;
    cur_.message = what_ + ": worst " + num(cur_.value) + " " + cur_.unit + " against " +
                   num(cur_.limit) + " " + cur_.unit + ", " + std::to_string(cur_.samples) +
                   " sample" + (cur_.samples == 1 ? "" : "s") + " over " +
                   num((cur_.stop_tai_ns - cur_.start_tai_ns) * 1e-9) + " s";
    out_.push_back(cur_);
  }

 private:
  std::vector<Anomaly>& out_;
  Anomaly proto_;
  std::string what_;
  std::int64_t merge_gap_ns_ = 0;
  bool open_ = false;
  std::size_t last_row_ = 0;
  Anomaly cur_;
  double worst_ = -1.0;
  int worst_rank_ = -1;
};

inline Anomaly proto(const std::string& rule, const std::string& kind, const std::string& stream,
                     const std::string& field, const std::string& unit) {
  Anomaly a;
  a.rule = rule;
  a.kind = kind;
  a.stream = stream;
  a.field = field;
  a.unit = unit;
  return a;
}

}  // namespace aosat::checks::detail
