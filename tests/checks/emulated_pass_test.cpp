// The anomaly checks end to end through the built `aosat`: a short emulated pass with one
// anomaly injected by the emulator's [anomalies] options (emulator/README.md) is ingested and
// checked with the default rules (configs/checks.toml); each injection raises its rule once,
// over the TAI range the emulator injected it (within one sample period), and a clean pass
// raises nothing. Then `aosat check --catalogue` and `aosat anomalies` (list, --ack).
#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "aosat/products/anomalies.hpp"
#include "run_process.hpp"
#include "temp_dir.hpp"

using aosat::testing::run;
using nlohmann::json;

namespace {

const std::string kAosat = AOSAT_EXE;
// PassConfig's default pass_start_tai_ns: emulator pass time t is TAI kStart + t s.
constexpr std::int64_t kStart = 850435200'000'000'000;
std::int64_t tai(double t_s) {
  return kStart + static_cast<std::int64_t>(std::llround(t_s * 1e9));
}

// 60 s pass; science recorded over [-70, -10] s with a SPIN_CMD 0.25 -> 0.3 RPM at -60 s (a 10 s
// ramp) so the spin rule is evaluated on every pass.
const char* kBase = R"([pass]
seed = 4
duration_s = 60.0
recorded_s = 60.0
playback_age_s = 70.0
spin_cmd_at_s = -60.0
spin_cmd_rpm = 0.3
image_rate_hz = 0.1
)";

struct Pass {
  std::filesystem::path h5, cat;
  json check;  // aosat check --json
};

Pass check_pass(const aosat::testing::TempDir& dir, const std::string& name,
                const std::string& anomalies_toml, bool catalogue = false) {
  const auto d = dir.path() / name;
  std::filesystem::create_directories(d);
  const auto cfg = d / "emulator.toml";
  std::ofstream(cfg) << kBase << (anomalies_toml.empty() ? "" : "\n[anomalies]\n" + anomalies_toml);
  Pass p{d / "pass.h5", d / "cat.sqlite", {}};
  const std::string cadu = (d / "pass.cadu").string();
  auto r = run({kAosat, "emulate", "--out", cadu, "--config", cfg.string(), "--quiet"}, d);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  std::vector<std::string> ingest = {kAosat, "ingest", cadu, "--out", p.h5.string(), "--quiet"};
  if (catalogue) ingest.insert(ingest.end(), {"--catalogue", p.cat.string()});
  r = run(ingest, d);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  std::vector<std::string> check = {kAosat, "check", p.h5.string(), "--json"};
  if (catalogue) check.insert(check.end(), {"--catalogue", p.cat.string()});
  r = run(check, d);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  p.check = json::parse(r.out);
  return p;
}

std::vector<json> by_rule(const json& check, const std::string& rule) {
  std::vector<json> out;
  for (const auto& a : check.at("anomalies"))
    if (a.at("rule") == rule) out.push_back(a);
  return out;
}

std::map<std::string, int> rule_counts(const json& check) {
  std::map<std::string, int> n;
  for (const auto& a : check.at("anomalies")) ++n[a.at("rule").get<std::string>()];
  return n;
}

std::int64_t start_of(const json& a) {
  return a.at("start_tai_ns").get<std::int64_t>();
}
std::int64_t stop_of(const json& a) {
  return a.at("stop_tai_ns").get<std::int64_t>();
}

constexpr std::int64_t kMs = 1'000'000;
// One 100 Hz sample period, plus 1 ms for the emulated SCLK drift (20 ppm) and the TAI the
// time correlation gives to recorded samples.
constexpr std::int64_t kSamplePeriod = 11 * kMs;

}  // namespace

TEST_CASE("a clean emulated pass raises no anomaly, every rule evaluated", "[checks][emulated]") {
  aosat::testing::TempDir dir("checks-clean");
  const auto p = check_pass(dir, "clean", "");
  INFO(p.check.dump(1));
  CHECK(p.check.at("anomalies").empty());
  const auto& evaluated = p.check.at("evaluated");
  for (const char* rule :
       {"hk_temp_avionics", "imu_a_gyro", "frame_loss", "rs_corrected", "time_residual",
        "clock_jump", "spin_command", "pen_force_stroke", "imu_a_vs_b", "dictionary_range"})
    CHECK(std::find(evaluated.begin(), evaluated.end(), rule) != evaluated.end());
  // No /twin in a pass that was never replayed: said, not silently passed.
  CHECK(p.check.at("skipped").dump().find("twin_residual: no /twin") != std::string::npos);
  // /anomalies exists (empty) in the product.
  CHECK(aosat::products::has_anomalies(p.h5));
  CHECK(aosat::products::read_anomalies(p.h5).empty());
}

TEST_CASE("each injected anomaly raises its rule once over the injected TAI range",
          "[checks][emulated]") {
  aosat::testing::TempDir dir("checks-injected");
  SECTION("a temperature beyond its limit: HK avionics +40 degC over [20, 35) s") {
    const auto p = check_pass(dir, "temp",
                              "hk_temp_channel = 4\nhk_temp_offset_c = 40.0\n"
                              "hk_temp_from_s = 20.0\nhk_temp_to_s = 35.0\n");
    INFO(p.check.dump(1));
    CHECK(rule_counts(p.check) == std::map<std::string, int>{{"hk_temp_avionics", 1}});
    const auto a = by_rule(p.check, "hk_temp_avionics").at(0);
    CHECK(a.at("severity") == "critical");  // 24 + 40 degC > 60
    CHECK(a.at("field") == "temp_c[4]");
    CHECK(a.at("samples") == 15);  // HK at 1 Hz on whole pass seconds 20 .. 34
    CHECK(std::llabs(start_of(a) - tai(20)) < kMs);
    CHECK(std::llabs(stop_of(a) - tai(34)) < kMs);
    CHECK(a.at("limit") == 60.0);
    CHECK(a.at("value").get<double>() > 63.5);
  }
  SECTION("a stuck IMU axis: IMU_A gyro y from -40 s to -30 s") {
    const auto p = check_pass(dir, "stuck",
                              "imu_stuck = 0\nimu_stuck_axis = 1\nimu_stuck_from_s = -40.0\n"
                              "imu_stuck_to_s = -30.0\n");
    INFO(p.check.dump(1));
    CHECK(rule_counts(p.check) == std::map<std::string, int>{{"imu_a_gyro", 1}});
    const auto a = by_rule(p.check, "imu_a_gyro").at(0);
    CHECK(a.at("kind") == "stuck");
    CHECK(a.at("field") == "gyro[1]");
    // 100 Hz: within one sample period (10 ms) of the injected window's ends.
    CHECK(std::llabs(start_of(a) - tai(-40)) <= kSamplePeriod);
    CHECK(std::llabs(stop_of(a) - tai(-30)) <= kSamplePeriod);
    CHECK(a.at("samples").get<int>() >= 999);
    CHECK(a.at("samples").get<int>() <= 1001);
  }
  SECTION("a spin rate that does not follow its command (SPIN_CMD 0.3 RPM at -60 s ignored)") {
    const auto p = check_pass(dir, "spin", "spin_cmd_ignored = true\n");
    INFO(p.check.dump(1));
    CHECK(rule_counts(p.check) == std::map<std::string, int>{{"spin_command", 1}});
    const auto a = by_rule(p.check, "spin_command").at(0);
    // Allowed: |0.3 - 0.25| RPM at the slowest ramp (0.002 RPM/s) + 10 s settling = 35 s. The
    // rate at the command is measured (IMU_A, bias 5e-5 rad/s per axis): each 5e-5 rad/s moves
    // the start by 0.24 s, so the start is checked to 1 s; the end is the IMU_A recording's
    // last sample (-10 s), to one 10 ms sample.
    CHECK(std::llabs(start_of(a) - tai(-60 + 35)) <= 1000 * kMs);
    CHECK(std::llabs(stop_of(a) - tai(-10)) <= kSamplePeriod);
    CHECK(a.at("value").get<double>() == Approx(0.25 * 2 * M_PI / 60).epsilon(0.01));
    CHECK(a.at("limit").get<double>() == Approx(0.95 * 0.3 * 2 * M_PI / 60).epsilon(1e-6));
  }
  SECTION("a burst of frame loss: every CADU sent over [30, 35) s lost") {
    const auto p = check_pass(dir, "burst", "drop_burst_from_s = 30.0\ndrop_burst_s = 5.0\n");
    INFO(p.check.dump(1));
    const auto loss = by_rule(p.check, "frame_loss");
    REQUIRE(loss.size() == 1);
    // Dated by the real-time HK stream's sequence-count hole: the last HK packet before the
    // burst (29 s) and the first after (35 s), one 1 Hz sample period around it.
    CHECK(std::llabs(start_of(loss[0]) - tai(29)) < kMs);
    CHECK(std::llabs(stop_of(loss[0]) - tai(35)) < kMs);
    CHECK(loss[0].at("value").get<double>() > 1e-3);
    // The science lost with those frames leaves cadence gaps in the played-back streams: only
    // cadence rules besides frame_loss.
    for (const auto& [rule, n] : rule_counts(p.check)) {
      INFO(rule);
      CHECK((rule == "frame_loss" || rule.find("cadence") != std::string::npos));
    }
  }
}

TEST_CASE("a clock jump raises clock_jump once between the TIMECORR points around it",
          "[checks][emulated]") {
  aosat::testing::TempDir dir("checks-jump");
  // The jump is a [pass] option (PassConfig::clock_jump), appended after the base keys.
  const auto d = dir.path() / "jump";
  std::filesystem::create_directories(d);
  const auto cfg = d / "emulator.toml";
  std::ofstream(cfg) << kBase << "clock_jump = true\nclock_jump_at_s = 35.0\nclock_jump_s = 0.5\n";
  const std::string cadu = (d / "pass.cadu").string(), h5 = (d / "pass.h5").string();
  REQUIRE(
      run({kAosat, "emulate", "--out", cadu, "--config", cfg.string(), "--quiet"}, d).exit_code ==
      0);
  REQUIRE(run({kAosat, "ingest", cadu, "--out", h5, "--quiet"}, d).exit_code == 0);
  const auto r = run({kAosat, "check", h5, "--json"}, d);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto check = json::parse(r.out);
  INFO(check.dump(1));
  CHECK(rule_counts(check) == std::map<std::string, int>{{"clock_jump", 1}});
  const auto a = by_rule(check, "clock_jump").at(0);
  // TIMECORR every 10 s on whole seconds: the last point before (30 s) and the first after (40 s).
  CHECK(std::llabs(start_of(a) - tai(30)) < kMs);
  CHECK(std::llabs(stop_of(a) - tai(40)) < kMs);
  CHECK(a.at("value").get<double>() == Approx(0.5).margin(1e-3));
}

TEST_CASE("aosat check writes the catalogue; aosat anomalies lists and acknowledges",
          "[checks][cli]") {
  aosat::testing::TempDir dir("checks-cli");
  const auto p = check_pass(dir, "cli",
                            "hk_temp_channel = 5\nhk_temp_offset_c = 21.0\n"
                            "hk_temp_from_s = 10.0\nhk_temp_to_s = 12.0\n",
                            true);
  REQUIRE(p.check.at("anomalies").size() == 1);
  const std::string id = p.check.at("anomalies").at(0).at("id");
  const auto d = dir.path() / "cli";
  CHECK(id == p.check.at("pass_id").get<std::string>() + "-1");
  // Battery 21 + 21 = 42 degC: above the warning (40), below the critical (45) limit.
  CHECK(p.check.at("anomalies").at(0).at("severity") == "warning");

  // Listed from the product and from the catalogue, not yet acknowledged.
  auto r = run({kAosat, "anomalies", p.cat.string(), "--json"}, d);
  REQUIRE(r.exit_code == 0);
  auto listed = json::parse(r.out).at("anomalies");
  REQUIRE(listed.size() == 1);
  CHECK(listed[0].at("id") == id);
  CHECK(listed[0].at("acknowledged") == false);
  r = run({kAosat, "anomalies", p.h5.string()}, d);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.find(id) != std::string::npos);
  CHECK(r.out.find("hk_temp_battery") != std::string::npos);

  // An unknown id fails; the known one is acknowledged and stays so.
  r = run({kAosat, "anomalies", p.cat.string(), "--ack", id + "0", "--by", "ops"}, d);
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("no anomaly '" + id + "0'") != std::string::npos);
  r = run({kAosat, "anomalies", p.cat.string(), "--ack", id}, d);
  CHECK(r.exit_code == 2);  // --ack needs --by
  r = run({kAosat, "anomalies", p.h5.string(), "--ack", id, "--by", "ops"}, d);
  CHECK(r.exit_code == 2);  // a product alone holds no acknowledgements
  r = run({kAosat, "anomalies", p.cat.string(), "--ack", id, "--by", "Jane Ops"}, d);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);

  // A second check replaces /anomalies and the pass's rows, keeping the acknowledgement.
  r = run({kAosat, "check", p.h5.string(), "--catalogue", p.cat.string(), "--quiet"}, d);
  REQUIRE(r.exit_code == 0);
  CHECK(aosat::products::read_anomalies(p.h5).size() == 1);
  r = run({kAosat, "anomalies", p.cat.string(), "--json"}, d);
  REQUIRE(r.exit_code == 0);
  listed = json::parse(r.out).at("anomalies");
  REQUIRE(listed.size() == 1);
  CHECK(listed[0].at("acknowledged") == true);
  CHECK(listed[0].at("acknowledged_by") == "Jane Ops");

  // Bad inputs: a missing product, a config error naming file:line:key.
  r = run({kAosat, "check", (d / "none.h5").string()}, d);
  CHECK(r.exit_code == 1);
  const auto bad = d / "bad.toml";
  std::ofstream(bad) << "[spin]\nenabled = true\nsettle = 3\n";
  r = run({kAosat, "check", p.h5.string(), "--config", bad.string()}, d);
  CHECK(r.exit_code == 1);
  CHECK(r.err.find(bad.string() + ":") != std::string::npos);
  CHECK(r.err.find("settle") != std::string::npos);
}
