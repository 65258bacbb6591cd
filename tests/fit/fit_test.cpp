// The fit (fit.hpp fit, fit_uncertainty) on analytic chi2 surfaces whose minimum and covariance
// are known exactly: a Gaussian likelihood chi2 = (x - m)^T C^-1 (x - m) has covariance C.
#include <catch2/catch.hpp>
#include <cmath>
#include <map>

#include "aosat/fit/fit.hpp"

using namespace aosat;

namespace {

// chi2 of a correlated Gaussian in (mu_s, mu_r): sigma 0.02 and 0.01, correlation rho
fit::Objective gaussian(double rho, int* calls = nullptr) {
  return [rho, calls](const std::vector<double>& x, const std::string&) {
    if (calls) ++*calls;
    const double a = (x[0] - 0.6) / 0.02, b = (x[1] - 0.12) / 0.01;
    fit::Evaluation e;
    e.chi2 = (a * a - 2 * rho * a * b + b * b) / (1 - rho * rho) + 100.0;
    e.points = 100;
    return e;
  };
}

}  // namespace

TEST_CASE("fit: BOBYQA finds the minimum, the quadratic gives sigma and correlation",
          "[fit][optimise]") {
  const std::vector<fit::Parameter> ps = {{"mu_s", 0.2, 1.2}, {"mu_r", 0.0, 0.5}};
  fit::FitOptions o;
  o.max_evaluations = 80;
  o.xtol = 1e-5;
  const auto r = fit::fit(ps, gaussian(0.5), o);
  CHECK(r.best[0] == Approx(0.6).margin(1e-3));
  CHECK(r.best[1] == Approx(0.12).margin(1e-3));
  REQUIRE(r.uncertainty.constrained[0]);
  REQUIRE(r.uncertainty.constrained[1]);
  // exact for a quadratic surface
  CHECK(r.uncertainty.sigma[0] == Approx(0.02).epsilon(1e-3));
  CHECK(r.uncertainty.sigma[1] == Approx(0.01).epsilon(1e-3));
  CHECK(r.uncertainty.correlation[0][1] == Approx(0.5).epsilon(1e-3));
  CHECK(r.uncertainty.lower2[0] == Approx(r.best[0] - 0.04).epsilon(1e-3));
  CHECK(r.uncertainty.notes[0].empty());
  // the design points are marked
  int hessian = 0;
  for (const auto& e : r.evaluations) hessian += e.stage == "hessian";
  CHECK(hessian == 5);  // 2 per axis + 1 corner
}

TEST_CASE("fit: a parameter the data cannot constrain gets its bounds and a note",
          "[fit][degeneracy]") {
  const std::vector<fit::Parameter> ps = {{"mu_s", 0.2, 1.2}, {"e_n", 0.1, 1.0}};
  // chi2 depends on mu_s only
  const fit::Objective f = [](const std::vector<double>& x, const std::string&) {
    const double a = (x[0] - 0.7) / 0.05;
    return fit::Evaluation{{}, a * a + 50.0, 60, ""};
  };
  fit::FitOptions o;
  o.max_evaluations = 40;
  const auto r = fit::fit(ps, f, o);
  CHECK(r.best[0] == Approx(0.7).margin(2e-3));
  CHECK(r.uncertainty.constrained[0]);
  CHECK(r.uncertainty.sigma[0] == Approx(0.05).epsilon(1e-3));
  CHECK_FALSE(r.uncertainty.constrained[1]);
  CHECK(std::isnan(r.uncertainty.sigma[1]));
  CHECK(r.uncertainty.lower2[1] == 0.1);
  CHECK(r.uncertainty.upper2[1] == 1.0);
  CHECK(r.uncertainty.lower1[1] == 0.1);
  CHECK_THAT(r.uncertainty.notes[1], Catch::Contains("e_n: not constrained"));
  // and a curvature so weak that 2 sigma spans the bounds: also unconstrained
  const fit::Objective weak = [](const std::vector<double>& x, const std::string&) {
    const double a = (x[0] - 0.7) / 0.05, b = (x[1] - 0.5) / 0.4;
    return fit::Evaluation{{}, a * a + b * b, 60, ""};
  };
  const auto w = fit::fit(ps, weak, o);
  CHECK(w.uncertainty.constrained[0]);
  CHECK_FALSE(w.uncertainty.constrained[1]);
  CHECK_THAT(w.uncertainty.notes[1], Catch::Contains("as wide as its bounds"));
}

TEST_CASE("fit: deterministic, so answers served from a record retrace the same steps",
          "[fit][resume]") {
  const std::vector<fit::Parameter> ps = {{"mu_s", 0.2, 1.2}, {"mu_r", 0.0, 0.5}};
  fit::FitOptions o;
  o.max_evaluations = 30;
  int first_calls = 0;
  const auto a = fit::fit(ps, gaussian(-0.3, &first_calls), o);
  // a record of the first run's answers, keyed by the exact x
  std::map<std::vector<double>, double> record;
  for (const auto& e : a.evaluations) record[e.x] = e.chi2;
  int fresh = 0;
  const fit::Objective served = [&](const std::vector<double>& x, const std::string&) {
    const auto it = record.find(x);
    if (it == record.end()) ++fresh;
    return fit::Evaluation{
        {}, it != record.end() ? it->second : gaussian(-0.3)(x, "").chi2, 100, ""};
  };
  const auto b = fit::fit(ps, served, o);
  CHECK(fresh == 0);
  REQUIRE(a.evaluations.size() == b.evaluations.size());
  for (std::size_t i = 0; i < a.evaluations.size(); ++i)
    CHECK(a.evaluations[i].x == b.evaluations[i].x);
  CHECK(a.best == b.best);
}

TEST_CASE("fit: one parameter, a minimum at a bound, and an objective that throws",
          "[fit][optimise]") {
  const std::vector<fit::Parameter> ps = {{"e_n", 0.1, 1.0}};
  const fit::Objective f = [](const std::vector<double>& x, const std::string&) {
    const double a = (x[0] - 1.2) / 0.1;  // the minimum lies beyond the upper bound
    return fit::Evaluation{{}, a * a, 10, ""};
  };
  const auto r = fit::fit(ps, f, {});
  CHECK(r.best[0] == Approx(1.0).margin(1e-3));
  CHECK(r.best[0] <= 1.0);
  const fit::Objective bad = [](const std::vector<double>&, const std::string&) -> fit::Evaluation {
    throw fit::FitError("replay failed: no bed");
  };
  CHECK_THROWS_WITH(fit::fit(ps, bad, {}), Catch::Contains("replay failed: no bed"));
}
