// The twin-residual rule (run_checks.cpp check_twin) and its merge of violations within merge_s
// (10 s). The emulator's load cell reads 1 uN high over [-50, -20) s ([anomalies] pen_force_*,
// 50 x the PEN noise of 2e-8 N) while the rod is out; the twin runs stored in /twin stand for a
// model of the uninjected instrument (telemetry minus the injected offset), except over stretches
// where the test makes them agree with the telemetry (the residual dips below n sigma there).
// A dip shorter than merge_s leaves one anomaly; a longer one splits it in two.
#include "aosat/products/pass_tables.hpp"
#include "aosat/products/twin_match.hpp"
#include "injected_pass.hpp"

using namespace aosat::testing::injected;

namespace {

constexpr double kOffsetN = 1e-6, kNoiseN = 2e-8;
constexpr double kFromS = -50.0, kToS = -20.0;

aosat::products::TwinRun twin_run(const aosat::products::Table& pen, const std::string& name,
                                  double agree_from_s, double agree_to_s) {
  aosat::products::TwinRun run;
  run.experiment_id = 5;
  run.experiment_kind = 2;
  run.run_name = name;
  run.start_tai_ns = pen.t_tai_ns.front();
  run.stop_tai_ns = pen.t_tai_ns.back();
  run.preset = "test";
  aosat::products::MatchedSeries s;
  s.name = "pen_force";
  s.unit = "N";
  s.source = "/telemetry/PEN field force_n";
  const auto& f = pen.column("force_n").values;
  for (std::size_t i = 0; i < pen.rows(); ++i) {
    const std::int64_t t = pen.t_tai_ns[i];
    const bool injected = t >= tai(kFromS) && t < tai(kToS);
    const bool agree = t >= tai(agree_from_s) && t < tai(agree_to_s);
    s.t_tai_ns.push_back(t);
    s.observed.push_back(f[i]);
    s.observed_sigma.push_back(kNoiseN);
    s.twin.push_back(injected && !agree ? f[i] - kOffsetN : f[i]);
  }
  run.series.push_back(std::move(s));
  return run;
}

}  // namespace

TEST_CASE("twin residuals beyond 5 sigma: one anomaly per excursion, dips under 10 s merged",
          "[checks][twin]") {
  aosat::testing::TempDir dir("checks-twin");
  auto p = check_pass(dir, "twin",
                      "pen_force_offset_n = 1e-6\npen_force_from_s = -50.0\n"
                      "pen_force_to_s = -20.0\n");
  INFO(p.check.dump(1));
  REQUIRE(p.check.at("anomalies").empty());  // the rod is out: the pen rule cannot see it
  const auto pen = aosat::products::read_table(p.h5, "/telemetry/PEN", {"force_n"});
  REQUIRE(pen.rows() > 5000);
  aosat::products::write_twin_run(p.h5, twin_run(pen, "whole", 0, 0));
  aosat::products::write_twin_run(p.h5, twin_run(pen, "dip3s", -40.0, -37.0));
  aosat::products::write_twin_run(p.h5, twin_run(pen, "dip14s", -44.0, -30.0));
  const auto r = aosat::testing::run({AOSAT_EXE, "check", p.h5.string(), "--json"}, p.dir);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto check = json::parse(r.out);
  INFO(check.dump(1));
  std::map<std::string, std::vector<json>> by_run;
  for (const auto& a : by_rule(check, "twin_residual")) by_run[a.at("stream")].push_back(a);
  CHECK(rule_counts(check) == std::map<std::string, int>{{"twin_residual", 4}});
  const auto near = [](std::int64_t t, double s) {
    return std::llabs(t - tai(s)) <= kSamplePeriod;
  };
  for (const char* run : {"twin/5/whole", "twin/5/dip3s"}) {
    INFO(run);
    REQUIRE(by_run[run].size() == 1);
    const auto& a = by_run[run][0];
    CHECK(near(start_of(a), kFromS));
    CHECK(near(stop_of(a), kToS));
    CHECK(a.at("value").get<double>() == Approx(kOffsetN / kNoiseN).epsilon(1e-6));
    CHECK(a.at("limit").get<double>() == 5.0);
    CHECK(a.at("field") == "pen_force");
  }
  // The 3 s dip merged: 300 samples fewer than the whole run's.
  CHECK(by_run["twin/5/whole"][0].at("samples").get<int>() -
            by_run["twin/5/dip3s"][0].at("samples").get<int>() ==
        300);
  const auto& split = by_run["twin/5/dip14s"];
  REQUIRE(split.size() == 2);
  CHECK(near(start_of(split[0]), kFromS));
  CHECK(near(stop_of(split[0]), -44.0));
  CHECK(near(start_of(split[1]), -30.0));
  CHECK(near(stop_of(split[1]), kToS));
}
