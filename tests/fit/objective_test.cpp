// The objective (fit.hpp residuals, ensemble_stats): normalisation by the combined sigma, the
// sigma floor, the summarised form a recorded evaluation uses, and refusals.
#include <catch2/catch.hpp>
#include <cmath>
#include <limits>

#include "aosat/fit/fit.hpp"

using namespace aosat;

namespace {
const double kNaN = std::numeric_limits<double>::quiet_NaN();
}

TEST_CASE("ensemble statistics: mean and sample scatter per sample, NaN members left out",
          "[fit][objective]") {
  const auto st = fit::ensemble_stats({{1.0, 2.0, kNaN}, {3.0, 2.0, 5.0}, {5.0, 2.0, kNaN}});
  REQUIRE(st.mean.size() == 3);
  CHECK(st.mean[0] == 3.0);
  CHECK(st.scatter[0] == 2.0);  // sqrt(((1-3)^2 + 0 + (5-3)^2) / 2)
  CHECK(st.mean[1] == 2.0);
  CHECK(st.scatter[1] == 0.0);
  CHECK(st.mean[2] == 5.0);
  CHECK(std::isnan(st.scatter[2]));  // one value: no scatter
}

TEST_CASE("residuals: observed sigma, (1 + 1/N) x scatter^2 and the floor combine in quadrature",
          "[fit][objective]") {
  fit::SeriesEnsemble s;
  s.experiment = "p:1";
  s.name = "pen_force";
  s.observed = {10.0, 0.0, kNaN};
  s.observed_sigma = {3.0, 3.0, 3.0};
  // members: mean (6, 0, 0), scatter (2, 0, 0) with N = 2 -> (1 + 1/2) 4 = 6
  s.members = {{4.0, 0.0, 0.0}, {8.0, 0.0, 0.0}};
  fit::ObjectiveOptions none;
  none.floor_fraction_of_peak.clear();
  auto r = fit::residuals({s}, none);
  REQUIRE(r.points == 2);  // the NaN observation is no point
  const double sd2 = 8.0;  // scatter^2: ((4-6)^2 + (8-6)^2) / 1
  CHECK(r.series[0].normalised[0] == Approx(4.0 / std::sqrt(9.0 + 1.5 * sd2)));
  CHECK(r.series[0].normalised[1] == 0.0);
  CHECK(r.chi2 == Approx(16.0 / (9.0 + 1.5 * sd2)));
  CHECK(r.ensemble == 2);
  // the floor: 2 % of the largest |observed| (10) -> 0.2
  fit::ObjectiveOptions floor;
  r = fit::residuals({s}, floor);
  CHECK(r.series[0].sigma_floor == Approx(0.2));
  CHECK(r.chi2 == Approx(16.0 / (9.0 + 1.5 * sd2 + 0.04)));
  // the same from the recorded mean and scatter
  fit::SeriesEnsemble rec = s;
  rec.members.clear();
  rec.mean = {6.0, 0.0, 0.0};
  rec.scatter = {std::sqrt(sd2), 0.0, kNaN};
  rec.ensemble = 2;
  CHECK(fit::residuals({rec}, floor).chi2 == Approx(r.chi2));
}

TEST_CASE("residuals: refused without an ensemble, or without any point", "[fit][objective]") {
  fit::SeriesEnsemble s;
  s.experiment = "p:1";
  s.name = "bed_height";
  s.observed = {0.05};
  s.observed_sigma = {1e-3};
  s.members = {{0.05}};
  CHECK_THROWS_WITH(fit::residuals({s}, {}), Catch::Contains("no bed-to-bed scatter"));
  s.members = {{kNaN}, {kNaN}};
  CHECK_THROWS_WITH(fit::residuals({s}, {}), Catch::Contains("nothing to fit"));
}

TEST_CASE("expected chi2/dof of a correct model with N beds is (N - 1)/(N - 3)",
          "[fit][objective]") {
  CHECK(fit::expected_chi2_per_dof(6) == Approx(5.0 / 3.0));
  CHECK(fit::expected_chi2_per_dof(4) == Approx(3.0));
  CHECK(std::isinf(fit::expected_chi2_per_dof(3)));
}

TEST_CASE("physical ranges: a bound or value outside names the parameter and its range",
          "[fit][parameters]") {
  CHECK_NOTHROW(fit::check_physical({"e_n", 0.1, 1.0}));
  CHECK_THROWS_WITH(fit::check_physical({"e_n", 0.0, 0.9}),
                    Catch::Contains("e_n") && Catch::Contains("(0, 1]"));
  CHECK_THROWS_WITH(fit::check_physical({"e_n", 0.2, 1.2}), Catch::Contains("upper bound 1.2"));
  CHECK_THROWS_WITH(fit::check_physical({"mu_s", -0.1, 1.0}),
                    Catch::Contains("mu_s") && Catch::Contains(">= 0"));
  CHECK_THROWS_WITH(fit::check_physical({"mu_r", 0.4, 0.2}), Catch::Contains("not below"));
  CHECK_THROWS_WITH(fit::default_bounds("youngs"), Catch::Contains("unknown parameter 'youngs'"));
  CHECK_THROWS_WITH(fit::check_physical_value("mu_t", -1.0), Catch::Contains("mu_t = -1"));
  const auto b = fit::default_bounds("mu_s");
  CHECK(b.lower < b.upper);
}
