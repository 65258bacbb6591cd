// Incremental evaluation of the per-field rules (limits, rate of change, stuck values, cadence;
// checks.hpp FieldRule): fed one sample at a time, in TAI order per stream, it returns each
// anomaly once it is over. The same code evaluates a finished product (run_checks feeds it every
// row of the product's table) and a live pass (aosat-checkd feeds it decoded samples as they
// arrive), so both raise the same anomalies from the same samples. Knows nothing of DDS.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "aosat/checks/checks.hpp"
#include "aosat/ingest/telemetry.hpp"
#include "aosat/products/anomalies.hpp"

namespace aosat::checks {

// One FieldRule on one field of `width` values (an array field: width > 1) in `unit`.
// An anomaly is reported once the run of violating samples ends (the next sample is within the
// limits, a stuck value changes, a gap is closed by the sample after it) or at finish(). Ids are
// left empty: they are given over the whole pass (run_checks).
class FieldMonitor {
 public:
  // Throws CheckError (naming rule.where) for an element beyond width.
  FieldMonitor(const FieldRule& rule, std::size_t width, std::string unit);
  ~FieldMonitor();
  FieldMonitor(FieldMonitor&&) noexcept;
  FieldMonitor& operator=(FieldMonitor&&) noexcept;

  // values: `width` values in the field's physical unit.
  void add(std::int64_t t_tai_ns, const double* values);
  // Closes the runs still open (the pass is over).
  void finish();
  // The anomalies over since the last take(), in the order they ended.
  std::vector<products::Anomaly> take();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Every FieldRule of a config on decoded samples (ingest::Sample of the dictionary's streams):
// the live form of run_checks' per-field rules. Samples of a stream must come in TAI order; one
// older than the stream's last (a re-dump), or one without TAI yet (decoded before the first
// TIMECORR point), is counted and not evaluated: the final check of the product sees it.
class LiveFieldChecks {
 public:
  // Throws CheckError (rule.where) for a rule naming a stream or field the dictionary lacks.
  LiveFieldChecks(const CheckConfig& config, const std::vector<ingest::StreamDef>& streams);
  ~LiveFieldChecks();

  void add(const ingest::StreamDef& stream, const ingest::Sample& sample);
  void finish();
  std::vector<products::Anomaly> take();
  std::uint64_t samples_checked() const;
  std::uint64_t samples_out_of_order() const;  // older than their stream's last: not evaluated
  std::uint64_t samples_untimed() const;       // t_tai_ns 0 (before any TIMECORR): not evaluated

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace aosat::checks
