// `aosat fit` end to end (docs/fit.md): refusals of bad input with nothing written; on a small
// twin-driven emulated pass (the emulator's PEN force and bed height come from the twin with a
// known mu_s), the fit of mu_s recovers the truth within 10 % and within its own 2-sigma
// interval, and a fit killed with SIGKILL resumes from its record without repeating finished
// evaluations; 1, 2 and 4 MPI ranks give the same fit bit for bit.
// The last two are hidden ([.fit_slow], run with `aosat_fit_tests "[fit_slow]"`): every
// evaluation settles and runs 6 beds (the bed key holds the materials), ~4 min per evaluation on
// the shared 2-core machine of session 11, far beyond the suite's budget (docs/fit.md
// "Measured"). The MPI mechanism itself is tested in tests/fit/ranks_test.cpp under mpirun.
#include <signal.h>
#include <sqlite3.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <regex>
#include <string>
#include <thread>

#include "aosat/products/experiments.hpp"
#include "aosat/products/fit_record.hpp"
#include "aosat/products/pass_product.hpp"
#include "aosat/products/twin_match.hpp"
#include "run_process.hpp"
#include "temp_dir.hpp"

using aosat::testing::run;
using namespace aosat;

namespace {

const std::string kAosat = AOSAT_EXE;

void write_materials(const std::filesystem::path& file, double mu_s) {
  std::ofstream f(file);
  f << "[[material]]\nname = \"regolith\"\ndensity_kg_m3 = 3000.0\ne_n = 0.5\ne_t = 0.8\n"
    << "mu_s = " << mu_s << "\nmu_r = 0.1\nmu_t = 0.1\n\n"
    << "[[material]]\nname = \"wall\"\ndensity_kg_m3 = 2700.0\ne_n = 0.5\nmu_s = 0.5\n";
}

// The scene of the recovery: see docs/fit.md "Measured" for why this one (mu_s matters, the
// column does not jam).
const char* kRegionHalfWidth = "0.012";
const char* kDuration = "20";
constexpr double kTruthMuS = 0.6;

// emulate (twin-driven with mu_s = truth unless plain), ingest, reconstruct; returns the pass
// and its penetrometer experiment id.
std::pair<std::string, std::string> make_pass(const testing::TempDir& d, const std::string& name,
                                              bool twin, const std::string& extra_config = "") {
  const auto p = [&](const std::string& f) { return (d.path() / f).string(); };
  write_materials(p("truth.toml"), kTruthMuS);
  {
    std::ofstream f(p(name + ".toml"));
    f << "[pass]\nspin_rpm = 3.0\nspin_cmd_rpm = 3.0\nimage_rate_hz = 2.0\n" << extra_config;
  }
  std::vector<std::string> args = {kAosat,       "emulate",         "--out",  p(name + ".cadu"),
                                   "--duration", kDuration,         "--seed", "5",
                                   "--config",   p(name + ".toml"), "--quiet"};
  if (twin)
    args.insert(args.end(),
                {"--twin-materials", p("truth.toml"), "--twin-region-half-width", kRegionHalfWidth,
                 "--twin-bed-library", p("beds"), "--twin-threads", "1"});
  auto r = run(args, d.path());
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  r = run({kAosat, "ingest", p(name + ".cadu"), "--out", p(name + ".h5")}, d.path());
  REQUIRE(r.exit_code == 0);
  REQUIRE(run({kAosat, "reconstruct", p(name + ".h5")}, d.path()).exit_code == 0);
  const auto ex = products::read_experiments(p(name + ".h5"));
  REQUIRE(ex.size() == 1);
  return {p(name + ".h5"), std::to_string(ex[0].experiment_id)};
}

std::vector<std::string> fit_args(const testing::TempDir& d, const std::string& pass,
                                  const std::string& id, const std::string& name,
                                  const std::string& max_evaluations) {
  const auto p = [&](const std::string& f) { return (d.path() / f).string(); };
  write_materials(p("base.toml"), 0.5);  // mu_s here is not used: it is fitted
  {
    std::ofstream f(p("bounds.toml"));
    f << "[mu_s]\nlower = 0.2\nupper = 1.2\n";
  }
  return {kAosat,
          "fit",
          pass,
          "--experiments",
          id,
          "--params",
          "mu_s",
          "--materials",
          p("base.toml"),
          "--bounds",
          p("bounds.toml"),
          "--name",
          name,
          "--ensemble",
          "6",
          "--region-half-width",
          kRegionHalfWidth,
          "--bed-library",
          p("beds"),
          "--max-evaluations",
          max_evaluations,
          "--xtol",
          "0.01",
          "--quiet"};
}

std::uint64_t record_rows(const std::string& file) {
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(file.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
    sqlite3_close(db);
    return 0;
  }
  sqlite3_busy_timeout(db, 2000);
  sqlite3_stmt* st = nullptr;
  std::uint64_t n = 0;
  if (sqlite3_prepare_v2(db, "SELECT COUNT(*) FROM evaluations", -1, &st, nullptr) == SQLITE_OK &&
      sqlite3_step(st) == SQLITE_ROW)
    n = std::uint64_t(sqlite3_column_int64(st, 0));
  sqlite3_finalize(st);
  sqlite3_close(db);
  return n;
}

// "N run, M from the record" of the fit's summary line
std::pair<int, int> run_and_served(const std::string& out) {
  std::smatch m;
  if (!std::regex_search(out, m, std::regex(R"(\((\d+) run, (\d+) from the record\))")))
    return {-1, -1};
  return {std::stoi(m[1]), std::stoi(m[2])};
}

}  // namespace

TEST_CASE("fit refuses bad input with a clear error and writes nothing", "[services][fit]") {
  testing::TempDir d("fit-bad-input");
  const auto p = [&](const std::string& f) { return (d.path() / f).string(); };
  const auto [pass, id] = make_pass(d, "plain", false);
  const auto [settle, settle_id] = make_pass(d, "settle", false, "experiment_kind = 1\n");
  auto base = fit_args(d, pass, id, "bad", "5");
  auto with = [&](std::vector<std::string> a, const std::vector<std::string>& more) {
    a.insert(a.end(), more.begin(), more.end());
    return a;
  };
  {
    std::ofstream f(p("e_n_bounds.toml"));
    f << "[e_n]\nlower = 0.2\nupper = 1.5\n";
  }
  auto r = run({kAosat, "fit", pass, "--experiments", id, "--params", "e_n", "--materials",
                p("base.toml"), "--bounds", p("e_n_bounds.toml")},
               d.path());
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.err, Catch::Contains("e_n") && Catch::Contains("upper bound 1.5") &&
                        Catch::Contains("(0, 1]"));
  r = run(with(base, {"--start", "mu_s=-0.1"}), d.path());
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.err, Catch::Contains("mu_s = -0.1") && Catch::Contains(">= 0"));
  r = run({kAosat, "fit", pass, "--experiments", id, "--params", "mu_s,youngs", "--materials",
           p("base.toml")},
          d.path());
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.err, Catch::Contains("unknown parameter 'youngs'"));
  // an experiment without observables (a settle experiment: nothing the twin replays)
  r = run({kAosat, "fit", settle, "--experiments", settle_id, "--params", "mu_s", "--materials",
           p("base.toml")},
          d.path());
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.err, Catch::Contains("settle") && Catch::Contains("no observable"));
  // an id in none of the passes
  r = run({kAosat, "fit", pass, "--experiments", "999", "--params", "mu_s", "--materials",
           p("base.toml")},
          d.path());
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.err, Catch::Contains("experiment 999 is in none of the passes"));
  // passes of two spacecraft configurations (decoded with different telemetry dictionaries)
  std::filesystem::copy_file(std::string(AOSAT_CONFIG_DIR) + "/telemetry_dictionary.toml",
                             p("flight_model_b.toml"));
  REQUIRE(run({kAosat, "ingest", p("plain.cadu"), "--out", p("other.h5"), "--dictionary",
               p("flight_model_b.toml")},
              d.path())
              .exit_code == 0);
  r = run({kAosat, "fit", pass, p("other.h5"), "--experiments", id, "--params", "mu_s",
           "--materials", p("base.toml")},
          d.path());
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.err, Catch::Contains("another spacecraft configuration") &&
                        Catch::Contains("flight_model_b.toml"));
  // nothing written by any of them
  CHECK(products::list_fits(pass).empty());
  CHECK(products::list_twin_runs(pass).empty());
  for (const auto& e : std::filesystem::directory_iterator(d.path()))
    CHECK(e.path().string().find(".fit-") == std::string::npos);
  // usage errors
  CHECK(run({kAosat, "fit", pass, "--params", "mu_s"}, d.path()).exit_code == 2);
  CHECK(run({kAosat, "fit", pass, "--experiments", id, "--params", "mu_s", "--ensemble", "1",
             "--materials", p("base.toml")},
            d.path())
            .exit_code == 2);
}

TEST_CASE("fit recovers mu_s of a twin-driven pass, and resumes after SIGKILL without repeats",
          "[.][fit_slow][services][fit][recovery][no_sanitizer]") {
  if (std::getenv("AOSAT_UNDER_SANITIZER")) {
    WARN("skipped under sanitizers: dozens of beds settled and run");
    return;
  }
  testing::TempDir d("fit-recovery");
  const auto [pass, id] = make_pass(d, "pass", true);
  const auto args = fit_args(d, pass, id, "mu", "12");
  const std::string record = pass + ".fit-mu.sqlite";
  // run it, kill it once two evaluations are recorded
  const pid_t pid = testing::spawn(args, d.path() / "killed.out", d.path() / "killed.err");
  const auto t0 = std::chrono::steady_clock::now();
  std::uint64_t at_kill = 0;
  while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(300)) {
    at_kill = record_rows(record);
    if (at_kill >= 2) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ::kill(pid, SIGKILL);
  CHECK(testing::wait_exit(pid) == -1);
  at_kill = record_rows(record);  // what it had committed when it died
  INFO(testing::slurp(d.path() / "killed.err"));
  REQUIRE(at_kill >= 2);
  CHECK(products::list_fits(pass).empty());  // a killed fit wrote no report

  const auto r = run(args, d.path());
  INFO(r.out << r.err);
  REQUIRE(r.exit_code == 0);
  const auto [ran, served] = run_and_served(r.out);
  CHECK(served == int(at_kill));  // every finished evaluation served from the record
  CHECK(std::uint64_t(ran + served) == record_rows(record));  // none repeated
  const auto rep = products::read_fit_report(pass, "mu");
  REQUIRE(rep.best.size() == 1);
  const double best = rep.best[0];
  WARN("mu_s fitted " << best << " (truth " << kTruthMuS << "), 1-sigma "
                      << (rep.upper_1sigma[0] - rep.lower_1sigma[0]) / 2 << ", 2-sigma ["
                      << rep.lower_2sigma[0] << ", " << rep.upper_2sigma[0] << "], chi2/dof "
                      << rep.chi2 / double(rep.points ? rep.points : 1) << " (expected "
                      << rep.expected_chi2_per_dof << "), " << rep.evaluation_chi2.size()
                      << " evaluations");
  CHECK(std::abs(best - kTruthMuS) <= 0.1 * kTruthMuS);
  REQUIRE(rep.constrained[0] == 1);
  CHECK(rep.lower_2sigma[0] <= kTruthMuS);
  CHECK(rep.upper_2sigma[0] >= kTruthMuS);
  CHECK(rep.residual_png.size() > 1000);
  CHECK(rep.residual_png[1] == 'P');
  // the fitted run is in /twin
  const auto run_b = products::read_twin_run(pass, std::uint32_t(std::stoul(id)), "fit-mu");
  CHECK(run_b.material_parameters.at("mu_s") == best);
  CHECK(run_b.ensemble_size == 6);
}

TEST_CASE("fit on 1, 2 and 4 MPI ranks gives the same result bit for bit",
          "[.][fit_slow][services][fit][mpi][no_sanitizer]") {
  if (std::getenv("AOSAT_UNDER_SANITIZER")) {
    WARN("skipped under sanitizers");
    return;
  }
  if (!std::filesystem::exists(MPIRUN_EXE) || std::string(MPIRUN_EXE).empty()) {
    WARN("no mpirun: built without MPI");
    return;
  }
  testing::TempDir d("fit-mpi");
  const auto [pass, id] = make_pass(d, "pass", true);
  std::vector<std::string> lines;
  std::vector<std::vector<double>> chi2s;
  for (const std::string k : {"1", "2", "4"}) {
    auto args = fit_args(d, pass, id, "mpi" + k, "3");
    args.insert(args.begin(), {MPIRUN_EXE, "--allow-run-as-root", "--oversubscribe", "-n", k});
    const auto r = run(args, d.path());
    INFO(r.out << r.err);
    REQUIRE(r.exit_code == 0);
    std::smatch m;
    REQUIRE(std::regex_search(r.out, m, std::regex(R"(\nmu_s +(\S+))")));
    lines.push_back(m[1]);
    chi2s.push_back(products::read_fit_report(pass, "mpi" + k).evaluation_chi2);
    CHECK(products::read_fit_report(pass, "mpi" + k).ranks == std::stoi(k));
  }
  CHECK(lines[0] == lines[1]);  // %.17g: the same double
  CHECK(lines[0] == lines[2]);
  REQUIRE(chi2s[0].size() == chi2s[1].size());
  REQUIRE(chi2s[0].size() == chi2s[2].size());
  for (std::size_t i = 0; i < chi2s[0].size(); ++i) {
    CHECK(chi2s[0][i] == chi2s[1][i]);
    CHECK(chi2s[0][i] == chi2s[2][i]);
  }
}
