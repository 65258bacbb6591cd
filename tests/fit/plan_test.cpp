// The identifiability plan (fit.hpp plan): the Fisher information of a linear model is exact,
// so the expected sigma is known; a parameter the observables ignore is reported unconstrained.
#include <catch2/catch.hpp>
#include <cmath>

#include "aosat/fit/fit.hpp"

using namespace aosat;

TEST_CASE("plan: Fisher information of a linear model gives its exact covariance", "[fit][plan]") {
  const std::vector<fit::Parameter> ps = {
      {"mu_s", 0.2, 1.2}, {"mu_r", 0.0, 0.5}, {"e_n", 0.1, 1.0}};
  // model_i = 3 mu_s t_i + mu_r, sigma 0.1, for t = 0..9; e_n enters nowhere
  const fit::Predictor predict = [](const std::vector<double>& x) {
    fit::Prediction p;
    for (int i = 0; i < 10; ++i) {
      p.model.push_back(3.0 * x[0] * i + x[1]);
      p.sigma.push_back(0.1);
    }
    return p;
  };
  const auto pl = fit::plan(ps, {0.6, 0.1, 0.5}, predict);
  CHECK(pl.evaluations == 7);
  // F = J^T J / sigma^2 with J = [3 t_i, 1]: sum t^2 = 285, sum t = 45, n = 10
  const double s2 = 0.01;
  const double f00 = 9 * 285 / s2, f01 = 3 * 45 / s2, f11 = 10 / s2;
  CHECK(pl.fisher[0][0] == Approx(f00));
  CHECK(pl.fisher[0][1] == Approx(f01));
  CHECK(pl.fisher[1][1] == Approx(f11));
  const double det = f00 * f11 - f01 * f01;
  REQUIRE(pl.constrained[0]);
  REQUIRE(pl.constrained[1]);
  CHECK(pl.sigma[0] == Approx(std::sqrt(f11 / det)));
  CHECK(pl.sigma[1] == Approx(std::sqrt(f00 / det)));
  CHECK(pl.correlation[0][1] == Approx(-f01 / std::sqrt(f00 * f11)));
  CHECK_FALSE(pl.constrained[2]);
  CHECK_THAT(pl.notes[2], Catch::Contains("e_n: not constrained"));
}

TEST_CASE("plan: refuses a point outside the physical range", "[fit][plan]") {
  const fit::Predictor predict = [](const std::vector<double>&) { return fit::Prediction{}; };
  CHECK_THROWS_WITH(fit::plan({{"mu_s", 0.0, 1.0}}, {-0.5}, predict),
                    Catch::Contains("mu_s = -0.5"));
}
