// Line and scatter charts drawn into PNG files: panels stacked vertically (a data panel over its
// residual panel) sharing one x axis, with nice ticks, tick labels, axis titles with units, shaded
// bands (sigma, ensemble scatter), a legend per panel, and heat strips (one cell per channel).
//
// Why OpenCV: Debian 12 packages no C++ plotting library that writes PNG without a GUI toolkit or
// a Python interpreter (matplotlib would put Python on the ground segment's run-time path, and
// gnuplot would be a second process to feed), while OpenCV, already a dependency for the image
// reconstruction, has anti-aliased lines, filled polygons, Hershey vector fonts and PNG output.
// The Hershey fonts are ASCII only: write "chi2/dof", not Greek letters.
//
// NaN in any value breaks a line or band: a gap in the data is drawn as a gap, never bridged.
#pragma once

#include <cstdint>
#include <filesystem>
#include <opencv2/core.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace aosat::plots {

class PlotError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Color {
  std::uint8_t r = 0, g = 0, b = 0;
  bool operator==(const Color&) const = default;
};

// The ten colours of the Tableau 10 palette (matplotlib's default cycle), then greys.
namespace palette {
inline constexpr Color kBlue{31, 119, 180};
inline constexpr Color kOrange{255, 127, 14};
inline constexpr Color kGreen{44, 160, 44};
inline constexpr Color kRed{214, 39, 40};
inline constexpr Color kPurple{148, 103, 189};
inline constexpr Color kBrown{140, 86, 75};
inline constexpr Color kPink{227, 119, 194};
inline constexpr Color kGrey{127, 127, 127};
inline constexpr Color kOlive{188, 189, 34};
inline constexpr Color kCyan{23, 190, 207};
inline constexpr Color kBlack{0, 0, 0};
inline constexpr Color kLightGrey{210, 210, 210};
inline constexpr Color kWhite{255, 255, 255};
}  // namespace palette

enum class Style { kLine, kScatter, kLineAndMarkers };

// One curve: y against x. A NaN in x or y ends the current line; the next finite point starts a
// new one. Markers are not drawn for NaN points.
struct Series {
  std::string label;  // legend entry; empty: not listed
  std::vector<double> x, y;
  Color color = palette::kBlue;
  Style style = Style::kLine;
  int line_width_px = 2;
  int marker_radius_px = 3;
};

// A shaded region between lower(x) and upper(x) (e.g. observed +- sigma, twin +- scatter),
// broken where any of x, lower, upper is NaN.
struct Band {
  std::string label;
  std::vector<double> x, lower, upper;
  Color color = palette::kBlue;
  double opacity = 0.25;  // 0 transparent .. 1 opaque
};

// A row of coloured cells, one per channel (e.g. per-taxel residual RMS), with a colour bar
// labelled from the smallest to the largest finite value. NaN cells are drawn light grey.
struct HeatStrip {
  std::vector<double> values;
  std::string value_title;    // what the colour means, with units, e.g. "residual RMS [N]"
  std::string channel_title;  // the strip's own x axis, e.g. "taxel"
};

struct Panel {
  std::string title;
  std::string y_title;  // with units, e.g. "force [N]"
  std::vector<Band> bands;
  std::vector<Series> series;
  std::vector<double> horizontal_lines;              // thin grey reference lines, e.g. 0
  std::optional<std::pair<double, double>> y_range;  // else from the data, padded 5 %
  int height_px = 220;                               // of the plot area
  bool legend = true;
  std::optional<HeatStrip> heat;  // set: the panel is a heat strip (bands, series ignored)
  // Not empty: these labelled ticks replace the numeric y ticks (a category axis, e.g. one row
  // per stream of a timeline; give y_range so every row is inside).
  std::vector<std::pair<double, std::string>> y_labels;
};

struct Figure {
  std::string title;
  std::string x_title;        // of the shared x axis, with units, e.g. "time since start [s]"
  std::vector<Panel> panels;  // top to bottom
  std::optional<std::pair<double, double>> x_range;  // else the extent of the data
  int width_px = 1200;
};

// Where a panel's plot area lies in the image and which values its edges stand for.
struct PanelGeometry {
  cv::Rect area;  // the plot area, in image pixels
  double x_min = 0, x_max = 1, y_min = 0, y_max = 1;
  // Pixel centre of the point (x, y): x_min maps to area.x, x_max to area.x + width - 1.
  cv::Point2d to_pixel(double x, double y) const;
};

struct Rendered {
  cv::Mat bgr;                        // CV_8UC3, OpenCV's blue-green-red order
  std::vector<PanelGeometry> panels;  // one per Figure::panels entry
};

// Throws PlotError on an inconsistent figure (sizes of x and y differ, no panels, ...).
Rendered render(const Figure& figure);
// Renders and writes a PNG; throws PlotError naming the file when it cannot be written.
void write_png(const Figure& figure, const std::filesystem::path& path);

// Tick positions for an axis from lo to hi: multiples of a "nice" step (1, 2 or 5 times a power
// of ten) chosen so that about `target` ticks fall inside [lo, hi] (Heckbert, "Nice numbers for
// graph labels", Graphics Gems, 1990). Returns the ticks inside [lo, hi] and the step.
struct Ticks {
  std::vector<double> values;
  double step = 0;
};
Ticks nice_ticks(double lo, double hi, int target = 6);
// A tick label with as many decimals as the step needs ("0.25", "-3", "1.5e+06").
std::string tick_label(double value, double step);

}  // namespace aosat::plots
