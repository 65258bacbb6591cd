// The figure of one twin run stored in a pass product (products/twin_match.hpp), shared by
// `aosat plot` and the static report: for each observable, the telemetry with its sigma band
// against the twin (with its ensemble scatter band), and under it the normalised residual with
// chi2/dof in its title; multi-channel observables (the 142 skin taxels) as the sum (or mean)
// over channels plus a heat strip of the per-channel residual RMS.
#pragma once

#include <string>

#include "aosat/plots/chart.hpp"
#include "aosat/products/twin_match.hpp"

namespace aosat::report {

// ICD section 4, APID 0x050 EVENT type 6 EXPERIMENT: kind (1 settle ... 6 coupon).
std::string experiment_kind_name(int kind);

// Time runs from the run's start_tai_ns. mean: multi-channel series as the mean over channels
// (else the sum).
plots::Figure twin_run_figure(const products::TwinRun& run, bool mean, int width_px);

}  // namespace aosat::report
