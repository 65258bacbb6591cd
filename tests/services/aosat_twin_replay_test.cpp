// `aosat twin --pass`: the synchronised twin end to end on an emulated, ingested and reconstructed
// pass (docs/twin_replay.md): the matched product on the telemetry's own clock, the plate where
// the telemetry says it was at the same TAI, the bed library made once and reused, and bad input
// (no /reconstruct, unknown experiment, a library entry that does not fit) refused with exit 1,
// nothing written.
#include <hdf5.h>
#include <sqlite3.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <string>

#include "aosat/products/experiments.hpp"
#include "aosat/products/pass_product.hpp"
#include "aosat/products/pass_tables.hpp"
#include "aosat/products/twin_match.hpp"
#include "run_process.hpp"

using aosat::testing::run;
using aosat::testing::scratch_dir;
using namespace aosat;

namespace {

const std::string kAosat = AOSAT_EXE;

struct Scratch {
  std::filesystem::path path;
  explicit Scratch(const std::string& name) : path(scratch_dir(name)) {}
  ~Scratch() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  std::string operator/(const std::string& f) const { return (path / f).string(); }
};

// A 60 s pass with its penetrometer experiment: emulated, ingested; reconstructed if asked.
std::uint16_t make_pass(const Scratch& d, bool reconstruct,
                        const std::vector<std::string>& emulate_extra = {}) {
  std::vector<std::string> em = {kAosat,       "emulate", "--out",  d / "pass.cadu",
                                 "--duration", "60",      "--seed", "5"};
  em.insert(em.end(), emulate_extra.begin(), emulate_extra.end());
  REQUIRE(run(em, d.path).exit_code == 0);
  REQUIRE(run({kAosat, "ingest", d / "pass.cadu", "--out", d / "pass.h5"}, d.path).exit_code == 0);
  if (reconstruct) REQUIRE(run({kAosat, "reconstruct", d / "pass.h5"}, d.path).exit_code == 0);
  const auto ex = products::read_experiments(d / "pass.h5");
  REQUIRE(ex.size() == 1);
  REQUIRE(ex[0].kind == 2);
  return ex[0].experiment_id;
}

std::vector<std::string> replay_args(const Scratch& d, const std::string& id) {
  // a 40 mm region keeps the bed at a few hundred grains: seconds, not minutes
  return {kAosat,          "twin",         "--pass",
          d / "pass.h5",   "--experiment", id,
          "--bed-library", d / "beds",     "--region-half-width",
          "0.02",          "--threads",    "1"};
}

// The twin's plate against the telemetry's, sample by sample (see the comment inside).
// Samples within one drive knot (0.1 s) after a telemetry gap are left out of the worst case:
// there the telemetry's own x(t) may jump (a clock jump the time correlation places between two
// TIMECORR points shows as a 0.5 s gap across which the plate "stood still"), which knots every
// 0.1 s cannot follow; the mean lag still covers them.
void check_plate_in_step(const products::MatchedSeries& ext, std::size_t rows) {
  auto just_after_gap = [&](std::int64_t t) {
    for (std::size_t g = 0; g + 1 < ext.telemetry_gaps_tai_ns.size(); g += 2)
      if (t >= ext.telemetry_gaps_tai_ns[g + 1] &&
          t < ext.telemetry_gaps_tai_ns[g + 1] + 100'000'000)
        return true;
    return false;
  };
  // The twin's plate is where the telemetry says it is at the same TAI. During the steady part of
  // the stroke the mean lag between the two, (observed - twin) / speed, is a clock error: within
  // one PEN sample (10 ms). At every sample the difference stays within that lag, the knots'
  // rounding of the stroke's start and stop (speed x 0.1 s / 8, configs/replay.toml) and the
  // position noise (4.5 sigma over ~5,000 samples).
  double x_min = 1e9, x_max = -1e9;
  for (double x : ext.observed) {
    x_min = std::min(x_min, x);
    x_max = std::max(x_max, x);
  }
  double speed = 0;
  for (std::size_t i = 100; i < ext.observed.size(); i += 100)
    speed = std::max(speed, std::abs(ext.observed[i] - ext.observed[i - 100]) /
                                (double(ext.t_tai_ns[i] - ext.t_tai_ns[i - 100]) * 1e-9));
  REQUIRE(speed > 0);
  double lag_sum = 0, worst = 0;
  std::size_t steady = 0, compared = 0;
  for (std::size_t i = 0; i < ext.observed.size(); ++i) {
    if (!std::isfinite(ext.twin[i])) continue;
    const double diff = ext.observed[i] - ext.twin[i];
    if (!just_after_gap(ext.t_tai_ns[i])) worst = std::max(worst, std::abs(diff));
    ++compared;
    const double x = ext.observed[i];
    if (x > x_min + 0.1 * (x_max - x_min) && x < x_max - 0.1 * (x_max - x_min)) {
      lag_sum += diff / speed;
      ++steady;
    }
  }
  REQUIRE(steady > 100);
  const double lag_s = lag_sum / double(steady);
  const double allowed = speed * 0.010 + speed * 0.1 / 8 + 4.5 * ext.observed_sigma[0];
  INFO("plate speed " << speed << " m/s; mean lag " << lag_s * 1e3 << " ms over " << steady
                      << " steady samples; worst |twin - telemetry| " << worst << " m of "
                      << allowed << " allowed, over " << compared << " samples");
  CHECK(std::abs(lag_s) <= 0.010);
  CHECK(compared > rows * 9 / 10);
  CHECK(worst <= allowed);
}

// The frame count (first dimension) of a dataset of an H5MD trajectory, 0 when it is not there.
hsize_t frames_of(hid_t file, const char* dataset) {
  if (H5Lexists(file, dataset, H5P_DEFAULT) <= 0) return 0;
  const hid_t ds = H5Dopen2(file, dataset, H5P_DEFAULT);
  const hid_t sp = H5Dget_space(ds);
  hsize_t dims[3] = {0, 0, 0};
  H5Sget_simple_extent_dims(sp, dims, nullptr);
  H5Sclose(sp);
  H5Dclose(ds);
  return dims[0];
}

template <typename T>
T parameter(hid_t file, const char* name, hid_t mem_type) {
  T v{};
  const hid_t a = H5Aopen_by_name(file, "/parameters", name, H5P_DEFAULT, H5P_DEFAULT);
  REQUIRE(a >= 0);
  REQUIRE(H5Aread(a, mem_type, &v) >= 0);
  H5Aclose(a);
  return v;
}

}  // namespace

TEST_CASE("twin replay: refused without /reconstruct or with an unknown experiment",
          "[services][twin_replay]") {
  Scratch d("twin-replay-refused");
  const std::uint16_t id = make_pass(d, false);
  const auto r = run(replay_args(d, std::to_string(id)), d.path);
  INFO(r.err);
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("/reconstruct/spin") != std::string::npos);
  CHECK(r.err.find("aosat reconstruct") != std::string::npos);
  CHECK_FALSE(products::has_group(d / "pass.h5", "/twin"));
  REQUIRE(run({kAosat, "reconstruct", d / "pass.h5"}, d.path).exit_code == 0);
  const auto u = run(replay_args(d, "65000"), d.path);
  INFO(u.err);
  CHECK(u.exit_code == 1);
  CHECK(u.err.find("no experiment 65000") != std::string::npos);
  CHECK(u.err.find("it has " + std::to_string(id)) != std::string::npos);
  CHECK_FALSE(products::has_group(d / "pass.h5", "/twin"));
  CHECK(run({kAosat, "twin", "--pass", d / "pass.h5"}, d.path).exit_code == 2);  // no --experiment
}

TEST_CASE("twin replay: matched product on the PEN clock, plate in step with the telemetry",
          "[services][twin_replay]") {
  if (std::getenv("AOSAT_UNDER_SANITIZER")) {
    // ~10 s in the normal build, minutes under ASan + UBSan (settling a bed): the normal build's
    // run of this case is the one that counts; the refusals above run under both.
    WARN("skipped under sanitizers (deploy/run_tests.sh runs it in the normal build)");
    return;
  }
  Scratch d("twin-replay");
  const std::uint16_t id = make_pass(d, true);
  const auto r = run(replay_args(d, std::to_string(id)), d.path);
  INFO(r.out << r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.err.find("bed: making") != std::string::npos);
  CHECK(r.out.find("pen_force") != std::string::npos);

  const auto ex = products::read_experiments(d / "pass.h5").at(0);
  const products::TwinRun run1 = products::read_twin_run(d / "pass.h5", id);
  CHECK(run1.experiment_id == id);
  CHECK(run1.experiment_kind == 2);
  CHECK(run1.preset == "preview");
  CHECK(run1.start_tai_ns == ex.start_tai_ns);
  CHECK(run1.stop_tai_ns == ex.stop_tai_ns);
  CHECK(run1.scene_toml.find("[penetrometer]") != std::string::npos);
  // the whole reconstructed omega_BN_B goes to the twin, not just the rate about +X
  CHECK(run1.scene_toml.find("omega_y_rad_s = [") != std::string::npos);
  CHECK(run1.material_parameters.at("mu_s") == 0.6);
  REQUIRE(run1.series.size() >= 2);
  const products::MatchedSeries& force = run1.series[0];
  const products::MatchedSeries& ext = run1.series[1];
  CHECK(force.name == "pen_force");
  CHECK(ext.name == "pen_extension");

  // One clock: the series' times are exactly the PEN rows of the experiment.
  const auto pen = products::read_table(d / "pass.h5", "/telemetry/PEN", {"position_mm"});
  std::vector<std::int64_t> rows;
  for (auto t : pen.t_tai_ns)
    if (t >= ex.start_tai_ns && t <= ex.stop_tai_ns) rows.push_back(t);
  CHECK(force.t_tai_ns == rows);
  CHECK(ext.t_tai_ns == rows);

  check_plate_in_step(ext, rows.size());

  // The plate force: exactly 0 while the plate is clear of the bed, compression once in it.
  CHECK(force.twin.front() == 0.0);
  double last = 0;
  for (double f : force.twin)
    if (std::isfinite(f)) last = f;
  CHECK(last > 0.0);

  // The bed library: the second replay reuses the bed and gives the same run, bit for bit.
  const auto r2 = run(replay_args(d, std::to_string(id)), d.path);
  INFO(r2.err);
  REQUIRE(r2.exit_code == 0);
  CHECK(r2.err.find("from the library") != std::string::npos);
  const products::TwinRun run2 = products::read_twin_run(d / "pass.h5", id);
  CHECK(run2.series[0].twin == force.twin);

  // A run of another name sits beside the first.
  auto args = replay_args(d, std::to_string(id));
  args.insert(args.end(), {"--run", "second"});
  REQUIRE(run(args, d.path).exit_code == 0);
  const auto runs = products::list_twin_runs(d / "pass.h5");
  CHECK(runs.size() == 2);

  // With --trajectory the first replay's H5MD trajectory is written from twin t = 0 and linked
  // from the run; its /parameters put twin t = 0 on the pass's TAI clock. The replay itself is
  // unchanged by it.
  {
    auto targs = replay_args(d, std::to_string(id));
    targs.insert(targs.end(), {"--run", "traj", "--trajectory", d / "traj.h5"});
    const auto rt = run(targs, d.path);
    INFO(rt.out << rt.err);
    REQUIRE(rt.exit_code == 0);
    REQUIRE(std::filesystem::exists(d / "traj.h5"));
    const products::TwinRun trun = products::read_twin_run(d / "pass.h5", id, "traj");
    CHECK(trun.trajectory_file == d / "traj.h5");
    CHECK(trun.series[0].twin == force.twin);

    const hid_t traj = H5Fopen((d / "traj.h5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    REQUIRE(traj >= 0);
    // a frame every llround(1 s / dt) steps from step 0, and the last step
    const auto every = parameter<std::int64_t>(traj, "frame_every_steps", H5T_NATIVE_INT64);
    CHECK(every == std::max<std::int64_t>(1, std::llround(1.0 / trun.dt_s)));
    const auto steps = std::int64_t(trun.steps);
    const auto frames = hsize_t(1 + steps / every + (steps % every ? 1 : 0));
    CHECK(frames >= 2);
    CHECK(frames_of(traj, "/particles/grains/position/value") == frames);
    CHECK(frames_of(traj, "/observables/penetrometer_extension/value") == frames);
    CHECK(parameter<std::int64_t>(traj, "experiment_id", H5T_NATIVE_INT64) == id);
    // Twin t = 0 is the TAI of the scene's description; the last frame, n_steps dt of twin time
    // on, is the experiment's stop to within one step (of flight time, time_scale dt).
    const auto t0_tai_ns = parameter<std::int64_t>(traj, "twin_t0_tai_ns", H5T_NATIVE_INT64);
    const double scale = parameter<double>(traj, "time_scale", H5T_NATIVE_DOUBLE);
    CHECK(trun.scene_toml.find("twin t = 0 at TAI " + std::to_string(t0_tai_ns) + " ns") !=
          std::string::npos);
    CHECK(t0_tai_ns >= trun.start_tai_ns);
    CHECK(t0_tai_ns < trun.stop_tai_ns);
    REQUIRE(scale >= 1.0);
    const double last_tai_ns = double(t0_tai_ns) + scale * double(steps) * trun.dt_s * 1e9;
    CHECK(last_tai_ns >= double(trun.stop_tai_ns) - 1.0);
    CHECK(last_tai_ns <= double(trun.stop_tai_ns) + scale * trun.dt_s * 1e9 + 1.0);
    H5Fclose(traj);

    const hid_t pass = H5Fopen((d / "pass.h5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    REQUIRE(pass >= 0);
    const std::string linked =
        "/twin/" + std::to_string(id) + "/traj/trajectory/particles/grains/position/value";
    CHECK(H5Oexists_by_name(pass, linked.c_str(), H5P_DEFAULT) > 0);
    H5Fclose(pass);
  }

  // A catalogued bed that does not fit the scene (here: made for another region) is refused,
  // naming the entry; the product's runs are unchanged.
  {
    sqlite3* db = nullptr;
    REQUIRE(sqlite3_open((d / "beds/beds.sqlite").c_str(), &db) == SQLITE_OK);
    REQUIRE(sqlite3_exec(db, "UPDATE beds SET region = '0 0 0 1 1 1'", nullptr, nullptr, nullptr) ==
            SQLITE_OK);
    sqlite3_close(db);
  }
  const auto bad = run(replay_args(d, std::to_string(id)), d.path);
  INFO(bad.err);
  CHECK(bad.exit_code == 1);
  CHECK(bad.err.find("was made for the region") != std::string::npos);
  CHECK(products::list_twin_runs(d / "pass.h5").size() == 3);
  CHECK(products::read_twin_run(d / "pass.h5", id).series[0].twin == force.twin);
}

TEST_CASE("twin replay across a clock jump and lost packets: gaps marked, none filled, in step",
          "[services][twin_replay]") {
  if (std::getenv("AOSAT_UNDER_SANITIZER")) {
    WARN("skipped under sanitizers (deploy/run_tests.sh runs it in the normal build)");
    return;
  }
  Scratch d("twin-replay-gaps");
  // The SCLK jumps by 0.5 s while the plate is in the bed (recording time -80 s of the pass), and
  // one CADU in 40 is lost on the link: PEN packets go missing, played-back data arrive out of
  // order as always.
  {
    std::ofstream cfg(d / "emulator.toml");
    cfg << "[pass]\nclock_jump = true\nclock_jump_at_s = -80.0\n";
  }
  const std::uint16_t id = make_pass(d, true, {"--config", d / "emulator.toml", "--drop", "0.025"});
  const auto r = run(replay_args(d, std::to_string(id)), d.path);
  INFO(r.out << r.err);
  REQUIRE(r.exit_code == 0);
  const products::TwinRun tr = products::read_twin_run(d / "pass.h5", id);
  const products::MatchedSeries& force = tr.series.at(0);
  const products::MatchedSeries& ext = tr.series.at(1);
  // the lost packets are marked as spans, and nothing is stored inside them
  REQUIRE(force.telemetry_gaps_tai_ns.size() >= 2);
  CHECK(force.telemetry_gaps_tai_ns.size() % 2 == 0);
  CHECK(ext.telemetry_gaps_tai_ns == force.telemetry_gaps_tai_ns);
  for (std::size_t g = 0; g + 1 < force.telemetry_gaps_tai_ns.size(); g += 2) {
    const std::int64_t a = force.telemetry_gaps_tai_ns[g], b = force.telemetry_gaps_tai_ns[g + 1];
    CHECK(b - a > 15'000'000);  // longer than 1.5 PEN periods
    for (auto t : force.t_tai_ns) CHECK_FALSE((t > a && t < b));
  }
  // the series hold exactly the PEN rows that arrived
  const auto ex = products::read_experiments(d / "pass.h5").at(0);
  const auto pen = products::read_table(d / "pass.h5", "/telemetry/PEN", {"position_mm"});
  std::vector<std::int64_t> rows;
  for (auto t : pen.t_tai_ns)
    if (t >= ex.start_tai_ns && t <= ex.stop_tai_ns) rows.push_back(t);
  CHECK(force.t_tai_ns == rows);
  check_plate_in_step(ext, rows.size());
}
