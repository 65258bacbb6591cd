// `aosat plot`: a PNG of a twin run written into a real finished product by the test, with the
// telemetry and twin drawn in it; bad input exits 1 (2 for bad usage) with a message naming what
// is missing.
#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "aosat/plots/chart.hpp"
#include "aosat/products/pass_product.hpp"
#include "aosat/products/twin_match.hpp"
#include "run_process.hpp"

using aosat::testing::run;
using aosat::testing::scratch_dir;
using namespace aosat;

namespace {

const std::string kAosat = AOSAT_EXE;
const double kNaN = std::numeric_limits<double>::quiet_NaN();

// scratch_dir (run_process.hpp), removed at the end of the test case.
struct Scratch {
  std::filesystem::path path;
  explicit Scratch(const std::string& name) : path(scratch_dir(name)) {}
  ~Scratch() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  std::string operator/(const std::string& f) const { return (path / f).string(); }
};

// A finished product with one PEN-like stream (not the flight dictionary).
void make_product(const std::string& path) {
  ingest::StreamDef pen{
      "PEN",
      0x040,
      std::nullopt,
      {ingest::FieldDef{"force_n", ingest::ScalarType::kF32, 1, "N", 1.0, {}, {}, "force"}}};
  products::PassProduct p(path, {"PLOT-1", "st", "v", "d", 37}, {pen});
  for (int i = 0; i < 20; ++i) {
    ingest::Sample s;
    s.sclk_ticks = 65536ull * (1000 + i);
    s.t_tai_ns = 1'000'000'000'000LL + i * 100'000'000LL;
    s.values = {double(i)};
    p.add_sample(pen, s);
  }
  p.finish();
}

constexpr std::int64_t kStart = 1'000'000'000'000LL;

products::TwinRun make_run(bool with_taxels) {
  products::TwinRun r;
  r.experiment_id = 7;
  r.experiment_kind = 2;
  r.preset = "quick";
  r.start_tai_ns = kStart;
  r.stop_tai_ns = kStart + 10'000'000'000LL;
  r.grains = 2000;
  r.ensemble_size = 4;
  products::MatchedSeries pen;
  pen.name = "pen_force";
  pen.unit = "N";
  pen.description = "penetrometer resisting force";
  pen.source = "/telemetry/PEN field force_n";
  for (int i = 0; i < 200; ++i) {
    const double t = 0.05 * i;
    pen.t_tai_ns.push_back(kStart + std::int64_t(i) * 50'000'000LL);
    pen.observed.push_back(i >= 80 && i < 100 ? kNaN : 2.0 * t + 0.3 * std::sin(3.0 * t));
    pen.observed_sigma.push_back(0.2);
    pen.twin.push_back(2.0 * t);
    pen.twin_scatter.push_back(0.1 + 0.02 * t);
  }
  r.series.push_back(pen);
  if (with_taxels) {
    products::MatchedSeries tax;
    tax.name = "taxel_normal_force";
    tax.unit = "N";
    tax.description = "normal force per taxel";
    tax.source = "/telemetry/SKIN field normal_n";
    tax.channels = 142;
    for (int c = 0; c < 142; ++c) tax.channel_names.push_back("t" + std::to_string(c));
    for (int i = 0; i < 50; ++i) {
      tax.t_tai_ns.push_back(kStart + std::int64_t(i) * 200'000'000LL);
      for (int c = 0; c < 142; ++c) {
        tax.observed.push_back(0.01 * c + 0.001 * i);
        tax.observed_sigma.push_back(0.005);
        tax.twin.push_back(0.01 * c);
      }
    }
    r.series.push_back(tax);
  }
  return r;
}

// Width and height from the PNG's IHDR chunk (bytes 16..23, big-endian).
std::pair<std::uint32_t, std::uint32_t> png_size(const std::string& path) {
  const std::string b = aosat::testing::slurp(path);
  REQUIRE(b.size() > 24);
  REQUIRE(b.compare(1, 3, "PNG") == 0);
  auto be32 = [&](std::size_t at) {
    return (std::uint32_t(std::uint8_t(b[at])) << 24) |
           (std::uint32_t(std::uint8_t(b[at + 1])) << 16) |
           (std::uint32_t(std::uint8_t(b[at + 2])) << 8) | std::uint32_t(std::uint8_t(b[at + 3]));
  };
  return {be32(16), be32(20)};
}

int pixels_of(const cv::Mat& img, plots::Color c, int tolerance) {
  int n = 0;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const auto& p = img.at<cv::Vec3b>(y, x);
      if (std::abs(p[0] - c.b) <= tolerance && std::abs(p[1] - c.g) <= tolerance &&
          std::abs(p[2] - c.r) <= tolerance)
        ++n;
    }
  return n;
}

}  // namespace

TEST_CASE("aosat plot draws the telemetry and the twin of a run into a PNG", "[cli][plot]") {
  const Scratch dir("plot");
  const auto product = dir / "pass.h5";
  make_product(product);
  products::write_twin_run(product, make_run(true));
  const auto png = dir / "fig.png";
  auto r = run({kAosat, "plot", product, "--experiment", "7", "--out", png, "--width", "1000"},
               dir.path);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.find("wrote " + png) != std::string::npos);
  const auto [w, h] = png_size(png);
  CHECK(w == 1000);
  // Two observables: data (240 px) + residual (130 px) each, plus the taxels' heat strip (28 px),
  // each with its title row, tick row and gap (54 px), the figure title and the x axis title.
  const std::uint32_t panels = 240 + 130 + 240 + 130 + 28 + 5 * 54;
  CHECK(h > panels + 28);
  CHECK(h < panels + 28 + 60);
  const cv::Mat img = cv::imread(png, cv::IMREAD_COLOR);
  REQUIRE(img.cols == 1000);
  CHECK(pixels_of(img, plots::palette::kBlue, 20) > 500);    // telemetry lines
  CHECK(pixels_of(img, plots::palette::kOrange, 20) > 500);  // twin lines
  CHECK(pixels_of(img, plots::palette::kPurple, 20) > 200);  // normalised residuals

  // One observable only: a shorter figure; --run names the run.
  auto one = make_run(false);
  one.run_name = "pen-only";
  products::write_twin_run(product, one);
  const auto png2 = dir / "pen.png";
  r = run({kAosat, "plot", product, "--experiment", "7", "--run", "pen-only", "--out", png2,
           "--width", "1000"},
          dir.path);
  REQUIRE(r.exit_code == 0);
  CHECK(png_size(png2).second < h - 300);
}

TEST_CASE("aosat plot: bad input exits 1 naming what is missing", "[cli][plot]") {
  const Scratch dir("plot-bad");
  const auto product = dir / "pass.h5";
  make_product(product);
  const auto png = dir / "fig.png";
  // A product without /twin.
  auto r = run({kAosat, "plot", product, "--experiment", "7", "--out", png}, dir.path);
  CHECK(r.exit_code == 1);
  CHECK(r.err.rfind("aosat plot: ", 0) == 0);
  CHECK(r.err.find(product) != std::string::npos);
  CHECK(r.err.find("no /twin") != std::string::npos);
  // A missing file.
  const auto missing = dir / "nope.h5";
  r = run({kAosat, "plot", missing, "--experiment", "7", "--out", png}, dir.path);
  CHECK(r.exit_code == 1);
  CHECK(r.err.find(missing) != std::string::npos);
  CHECK(r.err.find("No such file") != std::string::npos);
  // An unknown experiment, an unknown run.
  products::write_twin_run(product, make_run(false));
  r = run({kAosat, "plot", product, "--experiment", "99", "--out", png}, dir.path);
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("experiment 99") != std::string::npos);
  CHECK(r.err.find("experiments with runs: 7") != std::string::npos);
  r = run({kAosat, "plot", product, "--experiment", "7", "--run", "fast", "--out", png}, dir.path);
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("'fast'") != std::string::npos);
  CHECK(r.err.find("runs of experiment 7: default") != std::string::npos);
  // An output that cannot be written.
  r = run({kAosat, "plot", product, "--experiment", "7", "--out", "/nonexistent-dir/f.png"},
          dir.path);
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("/nonexistent-dir/f.png") != std::string::npos);
  CHECK_FALSE(std::filesystem::exists(png));
}

TEST_CASE("aosat plot: bad usage exits 2, --help exits 0", "[cli][plot]") {
  const Scratch dir("plot-usage");
  auto r = run({kAosat, "plot", "--help"}, dir.path);
  CHECK(r.exit_code == 0);
  CHECK(r.out.rfind("usage: aosat plot", 0) == 0);
  r = run({kAosat, "plot", "x.h5", "--out", "f.png"}, dir.path);
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("--experiment") != std::string::npos);
  r = run({kAosat, "plot", "x.h5", "--experiment", "7"}, dir.path);
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("--out") != std::string::npos);
  r = run({kAosat, "plot", "x.h5", "--experiment", "seven", "--out", "f.png"}, dir.path);
  CHECK(r.exit_code == 2);
  r = run({kAosat, "plot", "x.h5", "--experiment", "7", "--out", "f.png", "--channels", "max"},
          dir.path);
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("--channels") != std::string::npos);
  r = run({kAosat, "plot"}, dir.path);
  CHECK(r.exit_code == 2);
}
