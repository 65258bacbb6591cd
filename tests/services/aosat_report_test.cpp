// `aosat report` end to end through the executable, on a short emulated, ingested and
// reconstructed pass with a twin run written into it: the page names every stream with the
// product's own sample count, every image it links exists and decodes as a PNG of the size the
// page states, a product without /reconstruct gets its "not reconstructed" notes, and bad input
// (missing file, not a product, truncated product, an existing folder that is no report) exits 1
// naming the file and writes nothing.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <regex>
#include <set>
#include <string>

#include "aosat/products/pass_product.hpp"
#include "aosat/products/twin_match.hpp"
#include "run_process.hpp"
#include "temp_dir.hpp"

using aosat::testing::run;
using aosat::testing::slurp;
using aosat::testing::TempDir;
namespace fs = std::filesystem;
using namespace aosat;

namespace {

const std::string kAosat = AOSAT_EXE;

// A 30 s emulated pass (its penetrometer experiment included), ingested; reconstructed if asked.
std::string make_pass(const TempDir& d, bool reconstruct) {
  const std::string cadu = (d / "pass.cadu").string(), h5 = (d / "pass.h5").string();
  auto r = run({kAosat, "emulate", "--out", cadu, "--duration", "30", "--seed", "3"}, d);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  r = run({kAosat, "ingest", cadu, "--out", h5}, d);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  if (reconstruct) {
    r = run({kAosat, "reconstruct", h5}, d);
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
  }
  return h5;
}

// A twin run of the pass's first experiment matched to a made-up curve: the report draws it like
// `aosat plot` does (the run's values are the test's, the figure is the report's).
void add_twin_run(const std::string& h5) {
  const auto ex = products::read_experiments(h5);
  REQUIRE_FALSE(ex.empty());
  products::TwinRun r;
  r.experiment_id = ex[0].experiment_id;
  r.experiment_kind = ex[0].kind;
  r.preset = "test";
  r.start_tai_ns = ex[0].start_tai_ns;
  r.stop_tai_ns = ex[0].stop_tai_ns;
  r.grains = 100;
  products::MatchedSeries s;
  s.name = "pen_force";
  s.unit = "N";
  s.description = "penetrometer resisting force";
  s.source = "/telemetry/PEN field force_n";
  for (int i = 0; i < 50; ++i) {
    s.t_tai_ns.push_back(r.start_tai_ns + std::int64_t(i) * 100'000'000LL);
    s.observed.push_back(0.1 * i);
    s.observed_sigma.push_back(0.05);
    s.twin.push_back(0.1 * i + 0.02);
  }
  r.series.push_back(s);
  products::write_twin_run(h5, r);
}

struct Img {
  std::string src;
  int width, height;
};

std::vector<Img> images_of(const std::string& html) {
  std::vector<Img> out;
  static const std::regex kImg(R"re(<img src="([^"]+)" width="([0-9]+)" height="([0-9]+)")re");
  for (auto it = std::sregex_iterator(html.begin(), html.end(), kImg); it != std::sregex_iterator();
       ++it)
    out.push_back({(*it)[1].str(), std::stoi((*it)[2].str()), std::stoi((*it)[3].str())});
  return out;
}

// Every entry of `dir` (so a test sees a temporary folder left behind).
std::set<std::string> entries(const fs::path& dir) {
  std::set<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) out.insert(e.path().filename().string());
  return out;
}

}  // namespace

TEST_CASE("aosat report: every stream with its sample count, every figure a PNG of its size",
          "[cli][report]") {
  const TempDir d("report");
  const std::string h5 = make_pass(d, true);
  add_twin_run(h5);
  const fs::path out = d / "report";
  const auto r = run({kAosat, "report", h5, "--out", out.string(), "--max-images", "2"}, d);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.find((out / "index.html").string()) != std::string::npos);
  const std::string html = slurp(out / "index.html");
  REQUIRE(html.rfind("<!DOCTYPE html>", 0) == 0);
  CHECK(html.find("<script") == std::string::npos);
  CHECK(html.find("http://") == std::string::npos);
  CHECK(html.find("https://") == std::string::npos);

  const products::ProductSummary s = products::read_summary(h5);
  REQUIRE(s.streams.size() >= 7);  // HK, IMU_A, IMU_B, ADCS, PEN, SKIN, TIMECORR and events
  for (const auto& st : s.streams) {
    INFO("stream " << st.name);
    const std::string row = "<tr class=\"stream\"><td class=\"name\">" + st.name + "</td>";
    const auto at = html.find(row);
    REQUIRE(at != std::string::npos);
    const auto end = html.find("</tr>", at);
    const std::string cells = html.substr(at, end - at);
    CHECK(cells.find("<td class=\"samples\">" + std::to_string(st.samples) + "</td>") !=
          std::string::npos);
  }
  for (const auto& [cam, n] : s.images_by_camera)
    CHECK(html.find("<td class=\"name\">cam" + std::to_string(cam) + "</td><td>/images/cam" +
                    std::to_string(cam) + "</td><td class=\"count\">" + std::to_string(n) +
                    "</td>") != std::string::npos);

  const auto imgs = images_of(html);
  std::set<std::string> srcs;
  for (const auto& im : imgs) {
    INFO("img " << im.src);
    srcs.insert(im.src);
    CHECK(im.src.find('/') == std::string::npos);  // relative, inside the folder
    const std::string bytes = slurp(out / im.src);
    REQUIRE(bytes.size() > 8);
    CHECK(bytes.compare(0, 8, "\x89PNG\r\n\x1a\n") == 0);
    const cv::Mat m = cv::imread((out / im.src).string(), cv::IMREAD_UNCHANGED);
    REQUIRE_FALSE(m.empty());
    CHECK(m.cols == im.width);
    CHECK(m.rows == im.height);
  }
  // The folder holds the page and exactly the figures it links.
  auto files = entries(out);
  files.erase("index.html");
  CHECK(files == srcs);
  // The sections a reconstructed pass with a twin run has.
  for (const char* f : {"timeline.png", "telemetry_IMU_A.png", "telemetry_SKIN.png", "spin.png"})
    CHECK(srcs.count(f) == 1);
  CHECK(std::any_of(srcs.begin(), srcs.end(),
                    [](const std::string& x) { return x.rfind("twin_", 0) == 0; }));
  // Two frames per camera with images (first and last).
  for (const auto& [cam, n] : s.images_by_camera) {
    const std::string prefix = "cam" + std::to_string(cam) + "_image_";
    CHECK(std::count_if(srcs.begin(), srcs.end(), [&](const std::string& x) {
            return x.rfind(prefix, 0) == 0;
          }) == std::min<std::uint64_t>(n, 2));
  }
  CHECK(html.find("not reconstructed") == std::string::npos);
  CHECK(html.find("No twin runs") == std::string::npos);
  // No anomalies group yet: said so, not failed.
  CHECK(html.find("No /anomalies group") != std::string::npos);

  // Run again: the earlier report is replaced, no temporary folder is left beside it.
  const auto again = run({kAosat, "report", h5, "--out", out.string(), "--max-images", "1"}, d);
  REQUIRE(again.exit_code == 0);
  CHECK(entries(d).count("report") == 1);
  for (const auto& e : entries(d)) CHECK(e.find(".tmp") == std::string::npos);
  for (const auto& e : entries(d)) CHECK(e.find(".old-") == std::string::npos);
}

TEST_CASE("aosat report: a product without /reconstruct says so and still reports",
          "[cli][report]") {
  const TempDir d("report-norecon");
  const std::string h5 = make_pass(d, false);
  const fs::path out = d / "r";
  const auto r = run({kAosat, "report", h5, "--out", out.string()}, d);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const std::string html = slurp(out / "index.html");
  CHECK(html.find("not reconstructed (no /reconstruct/spin)") != std::string::npos);
  CHECK(html.find("Grain tracks: the product is not reconstructed") != std::string::npos);
  CHECK(html.find("Bed profiles: the product is not reconstructed") != std::string::npos);
  CHECK(html.find("No twin runs in this product") != std::string::npos);
  CHECK(r.out.find("note: Spin state: the product is not reconstructed") != std::string::npos);
  CHECK_FALSE(fs::exists(out / "spin.png"));
  CHECK(fs::exists(out / "timeline.png"));
  CHECK(fs::exists(out / "telemetry_PEN.png"));
}

TEST_CASE("aosat report: bad input exits 1 naming the file and writes nothing", "[cli][report]") {
  const TempDir d("report-bad");
  const fs::path out = d / "out";
  // Nothing: neither the folder nor the temporary one the report is made in.
  auto nothing_written = [&] {
    CHECK_FALSE(fs::exists(out));
    for (const auto& e : entries(d)) CHECK(e.find(".report-") == std::string::npos);
  };
  // Missing file.
  const std::string missing = (d / "nope.h5").string();
  auto r = run({kAosat, "report", missing, "--out", out.string()}, d);
  CHECK(r.exit_code == 1);
  CHECK(r.err.rfind("aosat report: ", 0) == 0);
  CHECK(r.err.find(missing) != std::string::npos);
  nothing_written();
  // Not HDF5 at all.
  const std::string junk = (d / "junk.h5").string();
  std::ofstream(junk) << "this is not a pass product\n";
  r = run({kAosat, "report", junk, "--out", out.string()}, d);
  CHECK(r.exit_code == 1);
  CHECK(r.err.find(junk) != std::string::npos);
  CHECK(r.err.find("not an HDF5 file") != std::string::npos);
  nothing_written();
  // A real product cut in half (a copy interrupted mid-way).
  {
    const TempDir p("report-bad-src");
    const std::string h5 = make_pass(p, false);
    const std::string bytes = slurp(h5);
    const std::string cut = (d / "cut.h5").string();
    std::ofstream(cut, std::ios::binary).write(bytes.data(), std::streamsize(bytes.size() / 2));
    r = run({kAosat, "report", cut, "--out", out.string()}, d);
    INFO(r.err);
    CHECK(r.exit_code == 1);
    CHECK(r.err.find(cut) != std::string::npos);
    nothing_written();
    // An existing folder that is not a report is left alone.
    fs::create_directory(out);
    std::ofstream(out / "precious.txt") << "keep me\n";
    r = run({kAosat, "report", h5, "--out", out.string()}, d);
    CHECK(r.exit_code == 1);
    CHECK(r.err.find("not an earlier aosat report") != std::string::npos);
    CHECK(slurp(out / "precious.txt") == "keep me\n");
    CHECK_FALSE(fs::exists(out / "index.html"));
    // An unwritable place.
    r = run({kAosat, "report", h5, "--out", "/nonexistent-dir/report"}, d);
    CHECK(r.exit_code == 1);
    CHECK(r.err.find("/nonexistent-dir/report") != std::string::npos);
  }
  // Bad usage.
  r = run({kAosat, "report", missing}, d);
  CHECK(r.exit_code == 2);
  r = run({kAosat, "report", "--help"}, d);
  CHECK(r.exit_code == 0);
  CHECK(r.out.find("usage: aosat report") != std::string::npos);
}
