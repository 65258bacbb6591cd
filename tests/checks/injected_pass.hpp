// Shared by the injection tests of tests/checks/: one short emulated pass with anomalies
// injected through the emulator's [anomalies] options (emulator/README.md), run through the built
// `aosat emulate`, `ingest` and `check --json` (the default rules, configs/checks.toml).
#pragma once

#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "run_process.hpp"
#include "temp_dir.hpp"

namespace aosat::testing::injected {

using nlohmann::json;

// PassConfig's default pass_start_tai_ns: emulator pass time t is TAI kStart + t s.
constexpr std::int64_t kStart = 850435200'000'000'000;
inline std::int64_t tai(double t_s) {
  return kStart + static_cast<std::int64_t>(std::llround(t_s * 1e9));
}
constexpr std::int64_t kMs = 1'000'000;
// One 100 Hz sample period, plus 1 ms for the emulated SCLK drift (20 ppm).
constexpr std::int64_t kSamplePeriod = 11 * kMs;

// 60 s pass; science recorded over [-70, -10] s with a SPIN_CMD 0.25 -> 0.3 RPM at -60 s, as in
// emulated_pass_test.cpp. The penetrometer rod leaves home at -65.2 s (plan_experiment: 8 % of
// the recording).
inline const char* kBase = R"([pass]
seed = 4
duration_s = 60.0
recorded_s = 60.0
playback_age_s = 70.0
spin_cmd_at_s = -60.0
spin_cmd_rpm = 0.3
image_rate_hz = 0.1
)";

struct Pass {
  std::filesystem::path dir, h5;
  json check;  // aosat check --json
  json truth;  // aosat emulate --truth
};

inline Pass check_pass(const TempDir& dir, const std::string& name,
                       const std::string& anomalies_toml) {
  const std::string exe = AOSAT_EXE;
  const auto d = dir.path() / name;
  std::filesystem::create_directories(d);
  const auto cfg = d / "emulator.toml";
  std::ofstream(cfg) << kBase << "\n[anomalies]\n" << anomalies_toml;
  Pass p{d, d / "pass.h5", {}, {}};
  const std::string cadu = (d / "pass.cadu").string(), truth = (d / "truth.json").string();
  auto r = run(
      {exe, "emulate", "--out", cadu, "--config", cfg.string(), "--truth", truth, "--quiet"}, d);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  r = run({exe, "ingest", cadu, "--out", p.h5.string(), "--quiet"}, d);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  r = run({exe, "check", p.h5.string(), "--json"}, d);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  p.check = json::parse(r.out);
  p.truth = json::parse(std::ifstream(truth));
  return p;
}

inline std::vector<json> by_rule(const json& check, const std::string& rule) {
  std::vector<json> out;
  for (const auto& a : check.at("anomalies"))
    if (a.at("rule") == rule) out.push_back(a);
  return out;
}

inline std::map<std::string, int> rule_counts(const json& check) {
  std::map<std::string, int> n;
  for (const auto& a : check.at("anomalies")) ++n[a.at("rule").get<std::string>()];
  return n;
}

inline std::int64_t start_of(const json& a) {
  return a.at("start_tai_ns").get<std::int64_t>();
}
inline std::int64_t stop_of(const json& a) {
  return a.at("stop_tai_ns").get<std::int64_t>();
}

}  // namespace aosat::testing::injected
