// Charts (plots/chart.hpp): nice ticks and labels, and pixels where the data says they must be:
// a known line drawn at computed positions, gaps left undrawn, bands shaded, heat cells coloured,
// the PNG on disk equal to the rendered image.
#include "aosat/plots/chart.hpp"

#include <unistd.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include "temp_dir.hpp"

using namespace aosat::plots;

namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

// A folder of its own under the temp dir (per process and name), removed at the end.
struct ScratchDir {
  std::filesystem::path path;
  explicit ScratchDir(const std::string& name)
      : path(aosat::testing::process_temp_root() /
             ("aosat-plots-test-" + std::to_string(::getpid()) + "-" + name)) {
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
  }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
};

bool close_to(const cv::Vec3b& px, Color c, int tolerance) {
  return std::abs(px[0] - c.b) <= tolerance && std::abs(px[1] - c.g) <= tolerance &&
         std::abs(px[2] - c.r) <= tolerance;
}

// Whether colour c appears within `radius` pixels of p (anti-aliasing spreads a 2 px line
// over about 3 px; the centre pixels keep the colour).
bool colour_near(const cv::Mat& img, cv::Point2d p, Color c, int radius = 1, int tolerance = 30) {
  const int cx = static_cast<int>(std::lround(p.x)), cy = static_cast<int>(std::lround(p.y));
  for (int dy = -radius; dy <= radius; ++dy)
    for (int dx = -radius; dx <= radius; ++dx) {
      const int x = cx + dx, y = cy + dy;
      if (x < 0 || y < 0 || x >= img.cols || y >= img.rows) continue;
      if (close_to(img.at<cv::Vec3b>(y, x), c, tolerance)) return true;
    }
  return false;
}

Figure one_panel(std::vector<double> x, std::vector<double> y, Color colour) {
  Figure f;
  f.width_px = 600;
  f.x_range = {{0.0, 10.0}};
  Panel p;
  p.y_range = {{0.0, 10.0}};
  p.height_px = 200;
  p.legend = false;
  p.series.push_back(Series{"", std::move(x), std::move(y), colour});
  f.panels.push_back(std::move(p));
  return f;
}

}  // namespace

TEST_CASE("nice ticks are 1, 2 or 5 times a power of ten and fall inside the range", "[chart]") {
  auto t = nice_ticks(0.0, 10.0, 6);
  CHECK(t.step == 2.0);
  CHECK(t.values == std::vector<double>{0, 2, 4, 6, 8, 10});
  t = nice_ticks(0.13, 0.97, 5);
  CHECK(t.step == Approx(0.2));
  REQUIRE(t.values.size() == 4);
  CHECK(t.values[0] == Approx(0.2));
  CHECK(t.values[3] == Approx(0.8));
  t = nice_ticks(-3.7, 12.2, 5);
  CHECK(t.step == 5.0);
  CHECK(t.values == std::vector<double>{0, 5, 10});
  CHECK_FALSE(std::signbit(t.values[0]));  // no "-0"
  t = nice_ticks(1.2e6, 4.9e6, 5);
  CHECK(t.step == 1e6);
  CHECK(t.values == std::vector<double>{2e6, 3e6, 4e6});
  t = nice_ticks(-2.5e-5, 2.5e-5, 6);
  CHECK(t.step == Approx(1e-5));
  CHECK(t.values.size() == 5);
  CHECK(nice_ticks(1.0, 1.0).values.empty());
  CHECK(nice_ticks(0.0, kNaN).values.empty());
}

TEST_CASE("tick labels carry the digits the step needs", "[chart]") {
  CHECK(tick_label(0.25, 0.05) == "0.25");
  CHECK(tick_label(0.6000000000000001, 0.2) == "0.6");
  CHECK(tick_label(-3.0, 1.0) == "-3");
  CHECK(tick_label(1.0e-17, 0.1) == "0");
  CHECK(tick_label(1.5e6, 5e5) == "1.5e+06");
  CHECK(tick_label(-2.5, 0.5) == "-2.5");
  CHECK(tick_label(3.0, 0.5) == "3.0");
  CHECK(tick_label(20.0, 10.0) == "20");
  CHECK(tick_label(0.00015, 5e-5) == "0.00015");
  CHECK(tick_label(1000003.0, 1.0) == "1.000003e+06");
  CHECK(tick_label(2e6, 5e5) == "2.0e+06");
  CHECK(tick_label(2e-5, 1e-5) == "2e-05");
}

TEST_CASE("a line y = x is drawn through the pixels its values map to", "[chart]") {
  std::vector<double> x, y;
  for (int i = 0; i <= 100; ++i) {
    x.push_back(0.1 * i);
    y.push_back(0.1 * i);
  }
  const auto r = render(one_panel(x, y, palette::kRed));
  REQUIRE(r.panels.size() == 1);
  const auto& g = r.panels[0];
  CHECK(g.area.height == 200);
  CHECK(g.x_min == 0.0);
  CHECK(g.x_max == 10.0);
  // The geometry maps the corners of the range onto the corners of the plot area.
  CHECK(g.to_pixel(0.0, 0.0).x == g.area.x);
  CHECK(g.to_pixel(0.0, 0.0).y == g.area.y + g.area.height - 1);
  CHECK(g.to_pixel(10.0, 10.0).x == g.area.x + g.area.width - 1);
  CHECK(g.to_pixel(10.0, 10.0).y == g.area.y);
  for (double v = 0.5; v < 9.6; v += 0.5) {
    INFO("x = y = " << v);
    CHECK(colour_near(r.bgr, g.to_pixel(v, v), palette::kRed));
    // 3 units above the line there is no red.
    if (v < 6.5) CHECK_FALSE(colour_near(r.bgr, g.to_pixel(v, v + 3.0), palette::kRed, 2, 60));
  }
  // Nothing red outside the plot area (the line is clipped to the axes).
  int red_outside = 0;
  for (int row = 0; row < r.bgr.rows; ++row)
    for (int col = 0; col < r.bgr.cols; ++col)
      if (!g.area.contains({col, row}) &&
          close_to(r.bgr.at<cv::Vec3b>(row, col), palette::kRed, 60))
        ++red_outside;
  CHECK(red_outside == 0);
}

TEST_CASE("NaN breaks a line: the gap is not drawn", "[chart]") {
  std::vector<double> x, y;
  for (int i = 0; i <= 100; ++i) {
    x.push_back(0.1 * i);
    y.push_back(i > 40 && i < 60 ? kNaN : 5.0);  // no data for 4 < x < 6
  }
  const auto r = render(one_panel(x, y, palette::kBlue));
  const auto& g = r.panels[0];
  for (double v : {0.5, 2.0, 3.9, 6.1, 8.0, 9.5}) {
    INFO("x = " << v);
    CHECK(colour_near(r.bgr, g.to_pixel(v, 5.0), palette::kBlue));
  }
  for (double v : {4.3, 5.0, 5.7}) {
    INFO("x = " << v << " (in the gap)");
    CHECK_FALSE(colour_near(r.bgr, g.to_pixel(v, 5.0), palette::kBlue, 2, 80));
  }
}

TEST_CASE("an isolated sample between gaps is still drawn, as a dot", "[chart]") {
  const auto r = render(one_panel({1.0, 2.0, 3.0}, {kNaN, 7.0, kNaN}, palette::kGreen));
  CHECK(colour_near(r.bgr, r.panels[0].to_pixel(2.0, 7.0), palette::kGreen));
}

TEST_CASE("a band is shaded between its bounds and broken by NaN", "[chart]") {
  Figure f = one_panel({}, {}, palette::kBlue);
  f.panels[0].series.clear();
  Band b;
  b.color = palette::kOrange;
  b.opacity = 0.5;
  for (int i = 0; i <= 100; ++i) {
    b.x.push_back(0.1 * i);
    const bool gap = i > 40 && i < 60;
    b.lower.push_back(gap ? kNaN : 2.0);
    b.upper.push_back(gap ? kNaN : 8.0);
  }
  f.panels[0].bands.push_back(b);
  const auto r = render(f);
  const auto& g = r.panels[0];
  const Color half{255, 191, 134};  // orange at 50 % over white
  // (Points off the grid lines, which sit under the band at the ticks.)
  CHECK(colour_near(r.bgr, g.to_pixel(2.5, 3.5), half, 0, 6));
  CHECK(colour_near(r.bgr, g.to_pixel(7.5, 6.5), half, 0, 6));
  CHECK_FALSE(colour_near(r.bgr, g.to_pixel(5.0, 3.5), half, 1, 20));  // the gap
  CHECK_FALSE(colour_near(r.bgr, g.to_pixel(2.5, 9.0), half, 1, 20));  // above the band
}

TEST_CASE("stacked panels share the x axis", "[chart]") {
  Figure f;
  f.width_px = 800;
  Panel data, residual;
  data.series.push_back(Series{"data", {0.0, 4.0}, {1.0, 2.0}, palette::kBlue});
  residual.series.push_back(Series{"residual", {1.0, 3.0}, {-1.0, 1.0}, palette::kPurple});
  residual.height_px = 100;
  f.panels = {data, residual};
  const auto r = render(f);
  REQUIRE(r.panels.size() == 2);
  CHECK(r.panels[0].area.x == r.panels[1].area.x);
  CHECK(r.panels[0].area.width == r.panels[1].area.width);
  CHECK(r.panels[0].x_min == 0.0);  // the extent of all panels' data
  CHECK(r.panels[0].x_max == 4.0);
  CHECK(r.panels[1].x_min == 0.0);
  CHECK(r.panels[1].x_max == 4.0);
  CHECK(r.panels[1].area.y > r.panels[0].area.y + r.panels[0].area.height);
  CHECK(r.panels[1].area.height == 100);
  // Auto y ranges cover the data, padded.
  CHECK(r.panels[0].y_min < 1.0);
  CHECK(r.panels[0].y_max > 2.0);
  CHECK(r.panels[1].y_min < -1.0);
  CHECK(r.bgr.cols == 800);
}

TEST_CASE("labelled y ticks replace the numbers and widen the margin to fit", "[chart]") {
  Figure f;
  f.width_px = 800;
  Panel p;
  p.series.push_back(Series{"", {0.0, 10.0}, {0.0, 1.0}, palette::kBlue});
  p.y_range = {-0.5, 1.5};
  f.panels = {p};
  const auto plain = render(f);
  f.panels[0].y_labels = {{0.0, "A"}, {1.0, "a much longer row label"}, {7.0, "outside"}};
  const auto labelled = render(f);
  // The margin grows with the longest label (the one outside the range counts too: cheap).
  CHECK(labelled.panels[0].area.x > plain.panels[0].area.x + 60);
  const auto& g = labelled.panels[0];
  // A tick mark left of the plot area at each labelled value, dark text further left.
  for (double v : {0.0, 1.0}) {
    const int py = int(std::lround(g.to_pixel(g.x_min, v).y));
    CHECK(close_to(labelled.bgr.at<cv::Vec3b>(py, g.area.x - 3), palette::kBlack, 60));
    int dark = 0;
    for (int x = 0; x < g.area.x - 8; ++x)
      for (int y = py - 6; y <= py + 6; ++y)
        if (labelled.bgr.at<cv::Vec3b>(y, x)[0] < 100) ++dark;
    CHECK(dark > 5);
  }
  // No numeric tick at 0.5 (it would be there without labels: step 0.5 over -0.5..1.5).
  const int mid = int(std::lround(g.to_pixel(g.x_min, 0.5).y));
  CHECK_FALSE(close_to(labelled.bgr.at<cv::Vec3b>(mid, g.area.x - 3), palette::kBlack, 60));
}

TEST_CASE("a heat strip colours each channel's cell, NaN in grey", "[chart]") {
  Figure f;
  f.width_px = 800;
  Panel p;
  p.height_px = 30;
  p.heat = HeatStrip{{0.0, 2.0, kNaN, 1.0}, "RMS [N]", "channel"};
  f.panels.push_back(p);
  const auto r = render(f);
  const auto& g = r.panels[0];
  CHECK(g.x_min == -0.5);
  CHECK(g.x_max == 3.5);
  const auto cell = [&](int i) { return g.to_pixel(double(i), 0.5); };
  // Viridis: dark purple at the minimum, yellow at the maximum, teal half way.
  CHECK(colour_near(r.bgr, cell(0), Color{68, 1, 84}, 0, 12));
  CHECK(colour_near(r.bgr, cell(1), Color{253, 231, 37}, 0, 12));
  CHECK(colour_near(r.bgr, cell(2), palette::kLightGrey, 0, 2));
  CHECK(colour_near(r.bgr, cell(3), Color{33, 145, 140}, 0, 15));
}

TEST_CASE("write_png writes the rendered image; failures name the file", "[chart]") {
  const ScratchDir dir("png");
  std::vector<double> x, y;
  for (int i = 0; i < 50; ++i) {
    x.push_back(i);
    y.push_back(std::sin(0.2 * i));
  }
  Figure f = one_panel(x, y, palette::kRed);
  f.title = "a title";
  f.x_title = "time [s]";
  f.panels[0].y_title = "force [N]";
  f.panels[0].y_range.reset();
  f.x_range.reset();
  const auto png = dir.path / "fig.png";
  write_png(f, png);
  const cv::Mat back = cv::imread(png.string(), cv::IMREAD_COLOR);
  const auto r = render(f);
  REQUIRE(back.rows == r.bgr.rows);
  REQUIRE(back.cols == 600);
  CHECK(cv::norm(back, r.bgr, cv::NORM_INF) == 0.0);  // PNG is lossless

  // A name not ending in .png still gets a PNG.
  const auto odd = dir.path / "fig.jpg";
  write_png(f, odd);
  const cv::Mat odd_back = cv::imread(odd.string(), cv::IMREAD_COLOR);
  REQUIRE(!odd_back.empty());
  CHECK(cv::norm(odd_back, r.bgr, cv::NORM_INF) == 0.0);

  CHECK_THROWS_WITH(write_png(f, "/nonexistent-dir/fig.png"),
                    Catch::Contains("cannot write '/nonexistent-dir/fig.png'"));
}

TEST_CASE("an inconsistent figure is an error naming the panel and the series", "[chart]") {
  Figure f = one_panel({1.0, 2.0}, {1.0}, palette::kRed);
  f.panels[0].title = "pen_force";
  f.panels[0].series[0].label = "telemetry";
  CHECK_THROWS_WITH(render(f), Catch::Contains("panel 'pen_force'") &&
                                   Catch::Contains("series 'telemetry' has 2 x and 1 y"));
  CHECK_THROWS_WITH(render(Figure{}), Catch::Contains("no panels"));
  Figure bad_range = one_panel({}, {}, palette::kRed);
  bad_range.x_range = {{3.0, 3.0}};
  CHECK_THROWS_AS(render(bad_range), PlotError);
}
