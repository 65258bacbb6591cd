// The fit's evaluation record (SQLite) and /fits/<name> (fit_record.hpp): exact round trips,
// lookup by the exact parameter bits, a record of another fit refused, a report replaced.
#include "aosat/products/fit_record.hpp"

#include <catch2/catch.hpp>
#include <cmath>

#include "aosat/products/pass_product.hpp"
#include "product_fixtures.hpp"
#include "temp_dir.hpp"

using namespace aosat::products;

TEST_CASE("fit record: evaluations round-trip, found by their exact x, kept across reopening",
          "[products][fit]") {
  aosat::testing::TempDir d("fit-record");
  const auto db = d.path() / "pass.h5.fit-a.sqlite";
  {
    FitRecord r(db, "a", "passes=p.h5 params=mu_s[0.2,1.2]");
    CHECK(r.count() == 0);
    RecordedEvaluation e;
    e.index = 0;
    e.x = {0.69999999999999996, 0.1};
    e.chi2 = 6019.38381056215;
    e.points = 3607;
    e.stage = "optimise";
    e.wall_time_s = 263.3;
    e.payload = {1.5, -2.25, std::nan("")};
    r.add(e);
    e.index = 1;
    e.x = {0.9, 0.1};
    e.payload.clear();
    r.add(e);
  }
  FitRecord r(db, "a", "passes=p.h5 params=mu_s[0.2,1.2]");
  CHECK(r.count() == 2);
  const auto hit = r.find({0.69999999999999996, 0.1});
  REQUIRE(hit);
  CHECK(hit->index == 0);
  CHECK(hit->chi2 == 6019.38381056215);
  CHECK(hit->points == 3607);
  CHECK(hit->stage == "optimise");
  REQUIRE(hit->payload.size() == 3);
  CHECK(hit->payload[1] == -2.25);
  CHECK(std::isnan(hit->payload[2]));
  CHECK(r.find({0.9, 0.1})->payload.empty());
  CHECK_FALSE(r.find({0.7000000000000001, 0.1}));  // one ulp away: another point
  CHECK(r.all().size() == 2);
  CHECK(r.all()[1].x == std::vector<double>{0.9, 0.1});
  // another fit under the same record and name
  CHECK_THROWS_WITH(FitRecord(db, "a", "passes=q.h5"),
                    Catch::Contains("is of another fit") && Catch::Contains("passes=q.h5"));
  r.add_summary({"a", "p.h5", "p.h5:6", "mu_s", "preview", "2026-12-22T08:00:00Z", 5593.1, 3607, 6,
                 6, "mu_s = 0.9 +- 0.1"});
  REQUIRE(r.summaries().size() == 1);
  CHECK(r.summaries()[0].result_text == "mu_s = 0.9 +- 0.1");
}

TEST_CASE("fit report: /fits/<name> round-trips and a second write replaces it",
          "[products][fit]") {
  aosat::testing::TempDir d("fit-report");
  const auto h5 = d.path() / "pass.h5";
  {
    PassInfo info;
    info.pass_id = "P1";
    PassProduct p(h5, info, testing::test_streams());
    p.add_sample(testing::test_streams()[0], testing::imu_sample(0));
    p.finish();
  }
  CHECK(list_fits(h5).empty());
  FitReport rep;
  rep.name = "mu";
  rep.parameter_names = {"mu_s", "e_n"};
  rep.lower_bound = {0.2, 0.05};
  rep.upper_bound = {1.2, 1.0};
  rep.best = {0.61, 0.5};
  rep.sigma = {0.03, std::nan("")};
  rep.lower_1sigma = {0.58, 0.05};
  rep.upper_1sigma = {0.64, 1.0};
  rep.lower_2sigma = {0.55, 0.05};
  rep.upper_2sigma = {0.67, 1.0};
  rep.constrained = {1, 0};
  rep.notes = {"", "e_n: not constrained by these experiments"};
  rep.covariance = {9e-4, std::nan(""), std::nan(""), std::nan("")};
  rep.correlation = {1.0, std::nan(""), std::nan(""), std::nan("")};
  rep.chi2 = 1234.5;
  rep.points = 1000;
  rep.expected_chi2_per_dof = 5.0 / 3.0;
  rep.ensemble = 6;
  rep.bed_seeds = {1, 2, 3, 4, 5, 6};
  rep.ranks = 2;
  rep.evaluation_x = {0.7, 0.5, 0.61, 0.5};
  rep.evaluation_chi2 = {1500.0, 1234.5};
  rep.evaluation_stage = {"optimise", "hessian"};
  rep.series_names = {"p:6 pen_force"};
  rep.series_chi2 = {1000.0};
  rep.series_points = {900};
  rep.residual_png = {0x89, 'P', 'N', 'G'};
  write_fit_report(h5, rep);
  CHECK(list_fits(h5) == std::vector<std::string>{"mu"});
  const auto back = read_fit_report(h5, "mu");
  CHECK(back.parameter_names == rep.parameter_names);
  CHECK(back.best == rep.best);
  CHECK(back.sigma[0] == 0.03);
  CHECK(std::isnan(back.sigma[1]));
  CHECK(back.constrained == rep.constrained);
  CHECK(back.notes == rep.notes);
  CHECK(back.evaluation_chi2 == rep.evaluation_chi2);
  CHECK(back.evaluation_x == rep.evaluation_x);
  CHECK(back.correlation[0] == 1.0);
  CHECK(back.ranks == 2);
  CHECK(back.residual_png == rep.residual_png);
  rep.best = {0.62, 0.5};
  rep.residual_png.clear();
  write_fit_report(h5, rep);
  CHECK(read_fit_report(h5, "mu").best[0] == 0.62);
  CHECK(read_fit_report(h5, "mu").residual_png.empty());
  CHECK_THROWS_WITH(read_fit_report(h5, "other"), Catch::Contains("no /fits/other"));
  rep.name = "a/b";
  CHECK_THROWS_WITH(write_fit_report(h5, rep), Catch::Contains("has a '/'"));
}
