// `aosat emulate --twin-materials FILE` (emulator/README.md "Twin-driven mode"): a materials file
// that cannot be used is refused with exit 1 naming it, nothing written; the --twin-* knobs
// without it are bad usage; a twin-driven pass's truth file records the material parameters as
// the twin ran them and the twin's own observables, and the PEN force on the link is the twin's.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "run_process.hpp"
#include "temp_dir.hpp"

using aosat::testing::run;
using namespace aosat;

namespace {
const std::string kAosat = AOSAT_EXE;
}

TEST_CASE("aosat emulate --twin-materials: unusable materials refused, naming the file",
          "[services][emulate][twin]") {
  testing::TempDir d("emulate-twin-refused");
  const auto p = [&](const std::string& f) { return (d.path() / f).string(); };
  // missing file
  auto r = run({kAosat, "emulate", "--out", p("a.cadu"), "--duration", "20", "--twin-materials",
                p("none.toml"), "--twin-bed-library", p("beds"), "--quiet"},
               d.path());
  CHECK(r.exit_code == 1);
  CHECK(r.err.find(p("none.toml")) != std::string::npos);
  CHECK_FALSE(std::filesystem::exists(p("a.cadu")));
  // no "wall" material
  {
    std::ofstream f(p("nowall.toml"));
    f << "[[material]]\nname = \"regolith\"\ndensity_kg_m3 = 3000.0\nmu_s = 0.6\n";
  }
  r = run({kAosat, "emulate", "--out", p("b.cadu"), "--duration", "20", "--twin-materials",
           p("nowall.toml"), "--twin-bed-library", p("beds"), "--quiet"},
          d.path());
  CHECK(r.exit_code == 1);
  CHECK(r.err.find(p("nowall.toml")) != std::string::npos);
  CHECK(r.err.find("wall") != std::string::npos);
  CHECK_FALSE(std::filesystem::exists(p("b.cadu")));
  // a material key the twin does not know: the scene parser names it (and the file's key)
  {
    std::ofstream f(p("typo.toml"));
    f << "[[material]]\nname = \"regolith\"\ndensity_kg_m3 = 3000.0\nmu_ss = 0.6\n\n"
      << "[[material]]\nname = \"wall\"\ndensity_kg_m3 = 2700.0\n";
  }
  r = run({kAosat, "emulate", "--out", p("c.cadu"), "--duration", "20", "--twin-materials",
           p("typo.toml"), "--twin-bed-library", p("beds"), "--quiet"},
          d.path());
  INFO(r.err);
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("mu_ss") != std::string::npos);
  CHECK_FALSE(std::filesystem::exists(p("c.cadu")));
  // the twin's knobs alone are bad usage
  r = run({kAosat, "emulate", "--out", p("d.cadu"), "--twin-seed", "3"}, d.path());
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("--twin-materials") != std::string::npos);
}

TEST_CASE("aosat emulate --twin-materials: truth records the materials and the twin's observables",
          "[services][emulate][twin]") {
  if (std::getenv("AOSAT_UNDER_SANITIZER")) {
    WARN(
        "skipped under sanitizers: settles a bed (deploy/run_tests.sh runs it in the normal "
        "build)");
    return;
  }
  testing::TempDir d("emulate-twin");
  const auto p = [&](const std::string& f) { return (d.path() / f).string(); };
  {
    std::ofstream f(p("m.toml"));
    f << "[[material]]\nname = \"regolith\"\ndensity_kg_m3 = 3000.0\ne_n = 0.4\nmu_s = 0.7\n"
      << "mu_r = 0.05\n\n[[material]]\nname = \"wall\"\ndensity_kg_m3 = 2700.0\n";
  }
  {
    std::ofstream f(p("emulator.toml"));
    f << "[pass]\nspin_rpm = 3.0\nspin_cmd_rpm = 3.0\n";
  }
  const auto r = run({kAosat,
                      "emulate",
                      "--out",
                      p("pass.cadu"),
                      "--duration",
                      "20",
                      "--seed",
                      "2",
                      "--config",
                      p("emulator.toml"),
                      "--truth",
                      p("truth.json"),
                      "--twin-materials",
                      p("m.toml"),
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
  const auto& twin = truth.at("twin");
  CHECK(twin.at("materials_file") == p("m.toml"));
  CHECK(twin.at("material_parameters").at("mu_s").get<double>() == 0.7);
  CHECK(twin.at("material_parameters").at("e_n").get<double>() == 0.4);
  CHECK(twin.at("material_parameters").at("mu_r").get<double>() == 0.05);
  CHECK(twin.at("bed_seed").get<int>() == 1002);  // 1000 + --seed
  // the scene the twin ran holds the file's materials
  const std::string scene = twin.at("scene_toml").get<std::string>();
  CHECK(scene.find("[[material]]") != std::string::npos);
  CHECK(scene.find("mu_s") != std::string::npos);
  CHECK(scene.find("[penetrometer]") != std::string::npos);
  // the observables on the 10 ms grid of the experiment (18 s of the 20 s recording)
  const auto& obs = twin.at("observables");
  const auto t = obs.at("t_tai_ns").get<std::vector<std::int64_t>>();
  const auto f = obs.at("pen_force_n").get<std::vector<double>>();
  const auto h = obs.at("bed_height_z_B_m").get<std::vector<double>>();
  REQUIRE(t.size() == 1801);
  CHECK(f.size() == t.size());
  CHECK(h.size() == t.size());
  CHECK(t[1] - t[0] == 10'000'000);
  CHECK(f.front() == 0.0);  // plate clear of the bed at the start
  double f_max = 0;
  for (double v : f) f_max = std::max(f_max, v);
  CHECK(f_max > 1e-5);  // in the bed at the end: a force far above the 2e-8 N sensor noise
  // the bed the twin settled lies near the plan's -0.09 m
  CHECK(std::abs(h.front() + 0.09) < 0.01);
}
