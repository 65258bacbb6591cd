// Where a material-parameter fit (fit/, `aosat fit`, docs/fit.md) is kept: the record of every
// evaluation in SQLite (so a fit killed mid-way resumes without re-running what it finished),
// and the fit's report in the pass product under /fits/<name>. products/ alone knows both
// layouts; the fit hands plain data.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

struct sqlite3;

namespace aosat::products {

// One evaluation: the parameter values, chi2 and what it was fitted over, and a payload the
// fitter may use to rebuild the run (aosat fit stores the ensemble mean and scatter of every
// series, so the best run is written without replaying it again).
struct RecordedEvaluation {
  std::int64_t index = 0;  // order of evaluation, 0..
  std::vector<double> x;
  double chi2 = 0.0;
  std::uint64_t points = 0;
  std::string stage;  // "optimise", "hessian"
  double wall_time_s = 0.0;
  std::vector<double> payload;
};

// One line per finished fit (the `fits` table of the record: the fit's catalogue).
struct FitSummaryRow {
  std::string name, passes, experiments, parameters, preset, created_utc;
  double chi2 = 0.0;
  std::uint64_t points = 0, evaluations = 0;
  int ensemble = 0;
  std::string result_text;  // "mu_s = 0.61 +- 0.03; ..."
};

// The record of one fit (a SQLite file, e.g. PASS.fit-NAME.sqlite). The fingerprint (passes,
// experiments, parameters, bounds, preset, seeds, ensemble) is stored once: opening a record
// with another fingerprint throws ProductError naming both, so a resumed fit is the same fit.
class FitRecord {
 public:
  FitRecord(const std::filesystem::path& file, const std::string& fit_name,
            const std::string& fingerprint);
  ~FitRecord();
  FitRecord(const FitRecord&) = delete;
  FitRecord& operator=(const FitRecord&) = delete;

  // The recorded evaluation at exactly x (bit for bit), if any.
  std::optional<RecordedEvaluation> find(const std::vector<double>& x) const;
  // Stores e (committed before it returns: a SIGKILL afterwards keeps it).
  void add(const RecordedEvaluation& e);
  std::vector<RecordedEvaluation> all() const;
  std::uint64_t count() const;
  void add_summary(const FitSummaryRow& row);
  std::vector<FitSummaryRow> summaries() const;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  sqlite3* db_ = nullptr;
};

// The report of a fit, as written into /fits/<name> (docs/fit.md "Product layout").
struct FitReport {
  std::string name;
  std::vector<std::string> parameter_names;
  std::vector<double> lower_bound, upper_bound, best, sigma;  // sigma NaN: unconstrained
  std::vector<double> lower_1sigma, upper_1sigma, lower_2sigma, upper_2sigma;
  std::vector<std::uint8_t> constrained;
  std::vector<std::string> notes;
  std::vector<double> covariance, correlation;  // p x p, row-major (NaN: unconstrained)
  double chi2 = 0.0;
  std::uint64_t points = 0;
  double expected_chi2_per_dof = 0.0;
  int ensemble = 0;
  std::vector<std::uint64_t> bed_seeds;
  std::string preset, passes, experiments, stop_reason, method, record_file, software_version;
  std::string fitted_run;  // /twin/<experiment>/<run> the best run was written to
  double wall_time_s = 0.0;
  int ranks = 1;
  // every evaluation: x (n x p), chi2, stage
  std::vector<double> evaluation_x, evaluation_chi2;
  std::vector<std::string> evaluation_stage;
  // per series of the best run: name, chi2, points
  std::vector<std::string> series_names;
  std::vector<double> series_chi2;
  std::vector<std::uint64_t> series_points;
  std::vector<std::uint8_t> residual_png;  // the residual figure, PNG bytes
};
// Replaces /fits/<report.name> of the finished product. ProductError naming the file.
void write_fit_report(const std::filesystem::path& pass_h5, const FitReport& report);
// The names under /fits (empty when none).
std::vector<std::string> list_fits(const std::filesystem::path& pass_h5);
// Reads back best, sigma, bounds, intervals, constrained, notes, chi2 and the scalars.
FitReport read_fit_report(const std::filesystem::path& pass_h5, const std::string& name);

}  // namespace aosat::products
