// The synchronised twin's clock and its missing data (issue 15, docs/twin_replay.md "One clock"),
// end to end through the `aosat` executable:
// - the plate touching the bed happens at the same TAI in the telemetry, in the twin that made
//   the telemetry (the emulator's rehearsal, truth.json) and in the replay of the downlinked
//   experiment on that same bed, within one PEN sample (10 ms), with an SCLK jump between the
//   plate's command and its contact, and the experiment's science played back out of time order
//   (VC 2, out of order across APIDs: pass_emulator.hpp);
// - an experiment whose stop event was lost, with IMU and PEN packets lost, still replays: the
//   run is flagged, the IMU and PEN gaps are marked as spans, nothing is stored inside them, and
//   the twin runs no further than the plate's own record.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "aosat/products/experiments.hpp"
#include "aosat/products/pass_product.hpp"
#include "aosat/products/pass_tables.hpp"
#include "aosat/products/twin_match.hpp"
#include "run_process.hpp"
#include "temp_dir.hpp"

using aosat::testing::run;
using namespace aosat;

namespace {

const std::string kAosat = AOSAT_EXE;
constexpr std::int64_t kPenPeriodNs = 10'000'000;  // PEN at 100 Hz (ICD 4)

const products::MatchedSeries& series(const products::TwinRun& r, const std::string& name) {
  for (const auto& s : r.series)
    if (s.name == name) return s;
  FAIL("no series " << name << " in run " << r.run_name);
  return r.series.front();
}

// The first time at which the force exceeds `threshold_n` and stays above it for the next four
// samples (the threshold is 50 sensor sigmas: noise alone never crosses it); -1 if never.
std::int64_t contact_onset(const std::vector<std::int64_t>& t, const std::vector<double>& f,
                           double threshold_n) {
  for (std::size_t i = 0; i + 4 < f.size(); ++i) {
    bool above = true;
    for (std::size_t k = i; k <= i + 4; ++k)
      above = above && std::isfinite(f[k]) && f[k] > threshold_n;
    if (above) return t[i];
  }
  return -1;
}

void write_file(const std::filesystem::path& p, const std::string& text) {
  std::ofstream f(p);
  f << text;
}

}  // namespace

TEST_CASE("twin sync: the plate touches the bed at the same TAI in telemetry, truth and replay",
          "[services][twin_replay][sync]") {
  if (std::getenv("AOSAT_UNDER_SANITIZER")) {
    WARN("skipped under sanitizers: a bed settled and run twice (the normal build runs it)");
    return;
  }
  testing::TempDir d("twin-sync");
  const auto p = [&](const std::string& f) { return (d.path() / f).string(); };
  // A 30 s pass at 3 RPM recorded 120 s before the pass and played back in it; the SCLK jumps
  // by 0.5 s at recording time -117.3 s (the experiment starts at -118.5 s): after the PEN_CMD
  // (-117.6 s), before the plate reaches the bed.
  write_file(p("emulator.toml"),
             "[pass]\nspin_rpm = 3.0\nspin_cmd_rpm = 3.0\nimage_rate_hz = 2.0\n"
             "clock_jump = true\nclock_jump_at_s = -117.3\n");
  // the default regolith (configs/replay.toml), named so both sides run it
  write_file(p("materials.toml"),
             "[[material]]\nname = \"regolith\"\ndensity_kg_m3 = 3000.0\ne_n = 0.5\ne_t = 0.8\n"
             "mu_s = 0.6\nmu_r = 0.1\nmu_t = 0.1\n\n[[material]]\nname = \"wall\"\n"
             "density_kg_m3 = 2700.0\ne_n = 0.5\nmu_s = 0.5\n");
  const auto r = run({kAosat,
                      "emulate",
                      "--out",
                      p("pass.cadu"),
                      "--duration",
                      "30",
                      "--seed",
                      "5",
                      "--config",
                      p("emulator.toml"),
                      "--truth",
                      p("truth.json"),
                      "--twin-materials",
                      p("materials.toml"),
                      "--twin-region-half-width",
                      "0.015",
                      "--twin-bed-library",
                      p("beds"),
                      "--twin-threads",
                      "1",
                      "--quiet"},
                     d.path());
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto truth = nlohmann::json::parse(testing::slurp(p("truth.json")));
  REQUIRE(truth["twin"].is_object());
  const auto& obs = truth["twin"]["observables"];
  const auto truth_t = obs["t_tai_ns"].get<std::vector<std::int64_t>>();
  const auto truth_f = obs["pen_force_n"].get<std::vector<double>>();
  // the premise: the experiment's events came by playback (VC 2)
  bool played_back = false;
  for (const auto& ev : truth["events"])
    if (ev["stream"] == "EVENT_EXPERIMENT" && ev["vc"] == 2) played_back = true;
  CHECK(played_back);

  REQUIRE(run({kAosat, "ingest", p("pass.cadu"), "--out", p("pass.h5")}, d.path()).exit_code == 0);
  REQUIRE(run({kAosat, "reconstruct", p("pass.h5")}, d.path()).exit_code == 0);
  const auto ex = products::read_experiments(p("pass.h5"));
  REQUIRE(ex.size() == 1);
  const std::string id = std::to_string(ex[0].experiment_id);
  const auto bed = truth["twin"]["bed_checkpoint"].get<std::string>();
  const auto rr = run({kAosat, "twin", "--pass", p("pass.h5"), "--experiment", id, "--materials",
                       p("materials.toml"), "--bed", bed, "--ensemble", "1", "--region-half-width",
                       "0.015", "--threads", "1", "--quiet"},
                      d.path());
  INFO(rr.out << rr.err);
  REQUIRE(rr.exit_code == 0);
  const products::TwinRun tr = products::read_twin_run(p("pass.h5"), ex[0].experiment_id);
  const products::MatchedSeries& force = series(tr, "pen_force");

  const double threshold = 50.0 * force.observed_sigma.at(0);
  const std::int64_t t_truth = contact_onset(truth_t, truth_f, threshold);
  const std::int64_t t_tel = contact_onset(force.t_tai_ns, force.observed, threshold);
  const std::int64_t t_twin = contact_onset(force.t_tai_ns, force.twin, threshold);
  INFO("contact onset (TAI ns): truth " << t_truth << ", telemetry " << t_tel << ", replay "
                                        << t_twin << "; telemetry - truth "
                                        << double(t_tel - t_truth) * 1e-6 << " ms, replay - "
                                        << "telemetry " << double(t_twin - t_tel) * 1e-6 << " ms");
  REQUIRE(t_truth > 0);
  REQUIRE(t_tel > 0);
  REQUIRE(t_twin > 0);
  CHECK(t_truth > ex[0].start_tai_ns + 1'300'000'000);  // after the jump (start + 1.2 s)
  WARN("contact onset: telemetry - truth " << double(t_tel - t_truth) * 1e-6
                                           << " ms, replay - telemetry "
                                           << double(t_twin - t_tel) * 1e-6 << " ms");
  CHECK(std::llabs(t_tel - t_truth) <= kPenPeriodNs);
  CHECK(std::llabs(t_twin - t_tel) <= kPenPeriodNs);

  // A given bed that is not there, or given for an ensemble: refused, naming it; nothing written.
  const auto runs_before = products::list_twin_runs(p("pass.h5")).size();
  const auto missing = run({kAosat, "twin", "--pass", p("pass.h5"), "--experiment", id, "--bed",
                            p("no_such.ckpt"), "--run", "bad", "--quiet"},
                           d.path());
  CHECK(missing.exit_code == 1);
  CHECK(missing.err.find(p("no_such.ckpt") + ": no such bed checkpoint") != std::string::npos);
  const auto two = run({kAosat, "twin", "--pass", p("pass.h5"), "--experiment", id, "--bed", bed,
                        "--ensemble", "2", "--run", "bad", "--quiet"},
                       d.path());
  CHECK(two.exit_code == 1);
  CHECK(two.err.find("the ensemble must be 1, not 2") != std::string::npos);
  CHECK(products::list_twin_runs(p("pass.h5")).size() == runs_before);
}

TEST_CASE(
    "twin sync: a lost stop event, lost IMU and PEN packets: replayed, gaps marked, none filled",
    "[services][twin_replay][missing_data]") {
  if (std::getenv("AOSAT_UNDER_SANITIZER")) {
    WARN("skipped under sanitizers: a bed settled and run (the normal build runs it)");
    return;
  }
  testing::TempDir d("twin-missing");
  const auto p = [&](const std::string& f) { return (d.path() / f).string(); };
  // Pass 2 re-dumps the first 30 % of pass 1's store queues (emulator redump_fraction): the
  // EXPERIMENT start and the first commands, not the stop. A 0.3 s fade 0.6 s into the pass
  // (emulator [anomalies] drop_burst) takes IMU_A, IMU_B and PEN packets of the re-dump.
  write_file(p("emulator.toml"),
             "[pass]\nspin_rpm = 3.0\nspin_cmd_rpm = 3.0\nimage_rate_hz = 2.0\n"
             "[anomalies]\ndrop_burst_from_s = 5400.6\ndrop_burst_s = 0.3\n");
  REQUIRE(run({kAosat, "emulate", "--out", p("pass.cadu"), "--duration", "30", "--seed", "5",
               "--second-pass", "--config", p("emulator.toml"), "--quiet"},
              d.path())
              .exit_code == 0);
  REQUIRE(run({kAosat, "ingest", p("pass.cadu"), "--out", p("pass.h5")}, d.path()).exit_code == 0);
  REQUIRE(run({kAosat, "reconstruct", p("pass.h5")}, d.path()).exit_code == 0);
  const auto ex = products::read_experiments(p("pass.h5"));
  REQUIRE(ex.size() == 1);
  REQUIRE(ex[0].stop_lost);  // the premise
  const std::string id = std::to_string(ex[0].experiment_id);
  const auto rr = run({kAosat, "twin", "--pass", p("pass.h5"), "--experiment", id, "--bed-library",
                       p("beds"), "--region-half-width", "0.015", "--threads", "1", "--quiet"},
                      d.path());
  INFO(rr.out << rr.err);
  REQUIRE(rr.exit_code == 0);
  const products::TwinRun tr = products::read_twin_run(p("pass.h5"), ex[0].experiment_id);
  CHECK(tr.stop_lost);
  CHECK_FALSE(tr.start_lost);

  // The twin ran as far as the plate's record: to the last PEN row after the start, not to the
  // pass's end that bounds the experiment in the table.
  const auto pen = products::read_table(p("pass.h5"), "/telemetry/PEN", {"position_mm"});
  std::vector<std::int64_t> rows;
  for (auto t : pen.t_tai_ns)
    if (t >= ex[0].start_tai_ns && t <= ex[0].stop_tai_ns) rows.push_back(t);
  REQUIRE(rows.size() > 100);
  CHECK(tr.stop_tai_ns == rows.back());
  CHECK(tr.stop_tai_ns < ex[0].stop_tai_ns);
  const products::MatchedSeries& force = series(tr, "pen_force");
  CHECK(force.t_tai_ns == rows);

  // IMU gaps: spans with no sample of either IMU, inside the run, and none of them filled.
  std::vector<std::int64_t> imu;
  for (const char* g : {"/telemetry/IMU_A", "/telemetry/IMU_B"})
    for (auto t : products::read_table(p("pass.h5"), g, {"temp_c"}).t_tai_ns) imu.push_back(t);
  REQUIRE(tr.imu_gaps_tai_ns.size() >= 2);
  CHECK(tr.imu_gaps_tai_ns.size() % 2 == 0);
  for (std::size_t g = 0; g + 1 < tr.imu_gaps_tai_ns.size(); g += 2) {
    const std::int64_t a = tr.imu_gaps_tai_ns[g], b = tr.imu_gaps_tai_ns[g + 1];
    CHECK(a >= tr.start_tai_ns);
    CHECK(b <= tr.stop_tai_ns);
    CHECK(b - a > 15'000'000);  // more than 1.5 IMU periods
    for (auto t : imu) CHECK_FALSE((t > a && t < b));
  }
  // PEN gaps marked, nothing stored in them
  REQUIRE(force.telemetry_gaps_tai_ns.size() >= 2);
  for (std::size_t g = 0; g + 1 < force.telemetry_gaps_tai_ns.size(); g += 2)
    for (auto t : force.t_tai_ns)
      CHECK_FALSE((t > force.telemetry_gaps_tai_ns[g] && t < force.telemetry_gaps_tai_ns[g + 1]));
  for (double v : force.observed) CHECK(std::isfinite(v));
}
