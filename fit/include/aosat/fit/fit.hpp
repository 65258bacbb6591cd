// Material-parameter fit of the twin to the telemetry (docs/fit.md): the objective (normalised
// residuals of every matched observable, the observed sigma combined with the twin's bed-to-bed
// scatter from an ensemble), a derivative-free optimiser (NLopt BOBYQA), the uncertainty from a
// local quadratic fitted to the evaluations near the optimum, and the identifiability plan
// (Fisher information from finite differences). Plain data in and out: the fit knows nothing of
// DDS, files or the twin; whoever evaluates (aosat fit) hands it numbers.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace aosat::fit {

class FitError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// ---- parameters -----------------------------------------------------------------------------

// One fitted material parameter of the regolith and its search bounds.
struct Parameter {
  std::string name;  // e_n, e_t, mu_s, mu_r, mu_t, surface_energy_j_m2, ...
  double lower = 0.0, upper = 0.0;
};

// The parameters the fit knows with their physical ranges (e_n in (0, 1], mu_s >= 0, ...; the
// twin's own validation, twin/src/defs.cpp) and default search bounds.
std::vector<std::string> known_parameters();
Parameter default_bounds(const std::string& name);  // FitError naming an unknown parameter
// FitError naming the parameter and its physical range when lower/upper leave it, or when
// lower >= upper.
void check_physical(const Parameter& p);
// FitError naming the parameter when value is outside its physical range.
void check_physical_value(const std::string& name, double value);

// ---- objective ------------------------------------------------------------------------------

// One observable of one experiment as the ensemble saw it: the telemetry values and their
// sensor sigma, and one twin value per ensemble member (bed) at the same times. NaN: no value.
struct SeriesEnsemble {
  std::string experiment;  // e.g. "pass.h5:3"
  std::string name;        // pen_force, pen_extension, bed_height, ...
  std::vector<double> observed, observed_sigma;
  std::vector<std::vector<double>> members;  // [member][sample]
  // Instead of members (a recorded evaluation): their mean and scatter, and how many they were.
  std::vector<double> mean, scatter;
  int ensemble = 0;
};

// The sigma floor of a series (the contact onset: where every replay still reads 0 N but the
// flown bed already touches the plate, scatter 0 and a 2e-8 N sensor sigma would weigh one
// onset sample as millions of sigma): floor = fraction x the largest |observed| of the series.
struct ObjectiveOptions {
  std::map<std::string, double> floor_fraction_of_peak = {{"pen_force", 0.02}};
};

struct EnsembleStats {
  std::vector<double> mean, scatter;  // sample standard deviation (N - 1); NaN where < 2 values
};
// Mean and scatter over the members, summed in member order (the same bits on any rank count).
EnsembleStats ensemble_stats(const std::vector<std::vector<double>>& members);

struct SeriesResidual {
  std::string experiment, name;
  std::uint64_t points = 0;
  double chi2 = 0.0;
  double sigma_floor = 0.0;
  std::vector<double> normalised;  // r per sample (NaN where no value)
};
struct Residuals {
  double chi2 = 0.0;
  std::uint64_t points = 0;
  int ensemble = 0;
  std::vector<SeriesResidual> series;
};
// r = (observed - mean) / sqrt(observed_sigma^2 + (1 + 1/N) scatter^2 + floor^2): the variance
// of the difference between one flown bed and the mean of N others (docs/fit.md "Objective").
// For a correct model and Gaussian beds, E[r^2] = (N - 1)/(N - 3) (Student's t with N - 1
// degrees of freedom): 1.67 for N = 6. FitError when no series has a point, or N < 2.
Residuals residuals(const std::vector<SeriesEnsemble>& series, const ObjectiveOptions& options);
// The chi2/dof a correct model is expected to score with an ensemble of n beds.
double expected_chi2_per_dof(int n);

// ---- the fit --------------------------------------------------------------------------------

struct Evaluation {
  std::vector<double> x;  // parameter values, in the order of the parameters
  double chi2 = 0.0;
  std::uint64_t points = 0;
  std::string stage;  // "optimise" or "hessian"
};
// Evaluates chi2 at x. It may serve a recorded answer (a resumed fit): NLopt is deterministic
// given the same answers, so a restarted fit retraces its steps without re-running them.
using Objective = std::function<Evaluation(const std::vector<double>& x, const std::string& stage)>;

struct FitOptions {
  std::vector<double> start;   // empty: the middle of the bounds
  double initial_step = 0.2;   // BOBYQA's initial trust radius, as a fraction of each range
  double xtol = 1e-3;          // stop: a step smaller than this fraction of each range
  int max_evaluations = 40;    // stop: this many optimiser evaluations
  double hessian_step = 0.05;  // design step around the optimum, fraction of each range
};

struct Uncertainty {
  std::vector<double> sigma;  // 1-sigma, physical units (NaN: unconstrained)
  std::vector<std::vector<double>> covariance, correlation;  // of the constrained parameters
  std::vector<double> lower1, upper1, lower2, upper2;        // 1- and 2-sigma intervals
  std::vector<bool> constrained;
  std::vector<std::string> notes;  // one per parameter ("" when constrained)
  std::uint64_t points_used = 0;   // evaluations the quadratic was fitted to
};

struct FitResult {
  std::vector<Parameter> parameters;
  std::vector<double> best;
  double chi2 = 0.0;
  std::uint64_t points = 0;
  std::vector<Evaluation> evaluations;  // every one, in order
  std::string stop_reason;
  Uncertainty uncertainty;
};

// BOBYQA (Powell 2009, NLopt LN_BOBYQA) on the parameters scaled to [0, 1], then the design
// points of fit_uncertainty around the best, then the uncertainty.
FitResult fit(const std::vector<Parameter>& parameters, const Objective& objective,
              const FitOptions& options);

// A full quadratic in the scaled parameters fitted by least squares to the evaluations within
// 2.5 design steps of the best; covariance = 2 H^-1 (chi2 = -2 ln L + const). A parameter whose
// curvature is not significantly positive, or whose 2-sigma interval would be as wide as its
// bounds, is unconstrained: its interval is the bounds and a note says why.
Uncertainty fit_uncertainty(const std::vector<Parameter>& parameters,
                            const std::vector<double>& best,
                            const std::vector<Evaluation>& evaluations, double step);

// ---- identifiability plan -------------------------------------------------------------------

// What the twin predicts at x: the flattened observables and the sigma of each.
struct Prediction {
  std::vector<double> model, sigma;
};
using Predictor = std::function<Prediction(const std::vector<double>& x)>;

struct Plan {
  std::vector<Parameter> parameters;
  std::vector<double> at;
  std::vector<std::vector<double>> fisher, covariance, correlation;
  std::vector<double> sigma;  // expected 1-sigma (NaN: not constrained)
  std::vector<bool> constrained;
  std::vector<std::string> notes;
  int evaluations = 0;
};
// F = J^T J with J_ij = d(model_i / sigma_i) / d x_j by central differences of step
// `step` x each range (Fisher information of Gaussian residuals); expected covariance F^-1.
Plan plan(const std::vector<Parameter>& parameters, const std::vector<double>& at,
          const Predictor& predict, double step = 0.05);

}  // namespace aosat::fit
