// Charts drawn with OpenCV (why OpenCV: chart.hpp). Every drawing call that puts data on the
// canvas draws into the plot area's ROI, so OpenCV clips whatever falls outside the axes.
#include "aosat/plots/chart.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace aosat::plots {
namespace {

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr double kTickScale = 0.42;
constexpr double kLabelScale = 0.5;
constexpr double kTitleScale = 0.5;
constexpr double kFigureTitleScale = 0.62;
constexpr int kTickLength = 5;
constexpr int kPad = 8;
constexpr int kRightMargin = 24;
constexpr int kTickRow = 20;    // x tick labels under a panel
constexpr int kTitleRow = 24;   // a panel's title over it
constexpr int kPanelGap = 10;   // between one panel's tick labels and the next panel's title
constexpr int kXTitleRow = 28;  // the shared x axis title, under the last panel on that axis
// Sub-pixel precision of lines and polygons (OpenCV's `shift`: 4 fractional bits).
constexpr int kShift = 4;
constexpr double kSubpixel = 1 << kShift;
// Far-off points are clamped to this many pixels from the plot area before fixed-point conversion
// (OpenCV clips the rest); it keeps int coordinates from overflowing.
constexpr double kClampPx = 1.0e5;

cv::Scalar bgr(Color c) {
  return {double(c.b), double(c.g), double(c.r)};
}

// Colour c blended with white: the legend swatch of a band of that opacity.
Color on_white(Color c, double opacity) {
  auto mix = [&](std::uint8_t v) {
    return static_cast<std::uint8_t>(std::lround(opacity * v + (1.0 - opacity) * 255.0));
  };
  return {mix(c.r), mix(c.g), mix(c.b)};
}

cv::Size text_size(const std::string& text, double scale, int thickness = 1) {
  int baseline = 0;
  return cv::getTextSize(text, kFont, scale, thickness, &baseline);
}

// Text with its baseline-left corner at org.
void put_text(cv::Mat& img, const std::string& text, cv::Point org, double scale, Color color,
              int thickness = 1) {
  cv::putText(img, text, org, kFont, scale, bgr(color), thickness, cv::LINE_AA);
}

// Text turned 90 degrees counter-clockwise (a y axis title), centred on `centre`.
void put_vertical_text(cv::Mat& img, const std::string& text, cv::Point centre, double scale) {
  if (text.empty()) return;
  int baseline = 0;
  const cv::Size s = cv::getTextSize(text, kFont, scale, 1, &baseline);
  cv::Mat block(s.height + baseline + 4, s.width + 4, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::putText(block, text, {2, s.height + 2}, kFont, scale, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  cv::Mat turned;
  cv::rotate(block, turned, cv::ROTATE_90_COUNTERCLOCKWISE);
  cv::Rect dst(centre.x - turned.cols / 2, centre.y - turned.rows / 2, turned.cols, turned.rows);
  const cv::Rect canvas(0, 0, img.cols, img.rows);
  const cv::Rect clipped = dst & canvas;
  if (clipped.empty()) return;
  turned(cv::Rect(clipped.x - dst.x, clipped.y - dst.y, clipped.width, clipped.height))
      .copyTo(img(clipped));
}

bool finite(double v) {
  return std::isfinite(v);
}

// The font scale, at most `scale`, at which text fits in width_px (down to 60 % of it; longer
// text is clipped by the image edge).
double fitting_scale(const std::string& text, double scale, int width_px) {
  const int w = text_size(text, scale).width;
  if (w <= width_px || w == 0) return scale;
  return std::max(scale * 0.6, scale * double(width_px) / double(w));
}

struct Range {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  void add(double v) {
    if (!finite(v)) return;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  bool empty() const { return !(lo <= hi); }
};

// A usable axis range: [0, 1] without data, widened when all values are equal.
std::pair<double, double> usable(Range r, double pad_fraction) {
  if (r.empty()) return {0.0, 1.0};
  if (r.hi == r.lo) {
    const double half = r.lo == 0.0 ? 1.0 : std::abs(r.lo) * 0.1;
    return {r.lo - half, r.hi + half};
  }
  const double pad = (r.hi - r.lo) * pad_fraction;
  return {r.lo - pad, r.hi + pad};
}

void check_figure(const Figure& f) {
  if (f.panels.empty()) throw PlotError("the figure has no panels");
  if (f.width_px < 200 || f.width_px > 20000)
    throw PlotError("figure width " + std::to_string(f.width_px) + " px is outside 200..20000");
  if (f.x_range && !(f.x_range->first < f.x_range->second)) throw PlotError("the x range is empty");
  for (const auto& p : f.panels) {
    const std::string where = "panel '" + p.title + "': ";
    if (p.height_px < 8 || p.height_px > 20000)
      throw PlotError(where + "height " + std::to_string(p.height_px) + " px is outside 8..20000");
    if (p.y_range && !(p.y_range->first < p.y_range->second))
      throw PlotError(where + "the y range is empty");
    for (const auto& s : p.series)
      if (s.x.size() != s.y.size())
        throw PlotError(where + "series '" + s.label + "' has " + std::to_string(s.x.size()) +
                        " x and " + std::to_string(s.y.size()) + " y values");
    for (const auto& b : p.bands)
      if (b.x.size() != b.lower.size() || b.x.size() != b.upper.size())
        throw PlotError(where + "band '" + b.label + "' has x, lower, upper of sizes " +
                        std::to_string(b.x.size()) + ", " + std::to_string(b.lower.size()) + ", " +
                        std::to_string(b.upper.size()));
  }
}

std::pair<double, double> x_range_of(const Figure& f) {
  if (f.x_range) return *f.x_range;
  Range r;
  for (const auto& p : f.panels) {
    if (p.heat) continue;
    for (const auto& s : p.series)
      for (double x : s.x) r.add(x);
    for (const auto& b : p.bands)
      for (double x : b.x) r.add(x);
  }
  return usable(r, 0.0);
}

std::pair<double, double> y_range_of(const Panel& p) {
  if (p.y_range) return *p.y_range;
  Range r;
  for (const auto& s : p.series)
    for (std::size_t i = 0; i < s.y.size(); ++i)
      if (finite(s.x[i])) r.add(s.y[i]);
  for (const auto& b : p.bands)
    for (std::size_t i = 0; i < b.x.size(); ++i)
      if (finite(b.x[i]) && finite(b.lower[i]) && finite(b.upper[i])) {
        r.add(b.lower[i]);
        r.add(b.upper[i]);
      }
  for (double y : p.horizontal_lines) r.add(y);
  return usable(r, 0.05);
}

// Fixed-point pixel (OpenCV shift) of (x, y) relative to the plot area's top-left corner.
cv::Point fixed_point(const PanelGeometry& g, double x, double y) {
  const cv::Point2d p = g.to_pixel(x, y) - cv::Point2d(g.area.x, g.area.y);
  const double px = std::clamp(p.x, -kClampPx, kClampPx);
  const double py = std::clamp(p.y, -kClampPx, kClampPx);
  return {static_cast<int>(std::lround(px * kSubpixel)),
          static_cast<int>(std::lround(py * kSubpixel))};
}

// Index ranges [first, last] of consecutive entries for which ok(i) holds.
template <typename Ok>
std::vector<std::pair<std::size_t, std::size_t>> runs(std::size_t n, Ok ok) {
  std::vector<std::pair<std::size_t, std::size_t>> out;
  std::size_t i = 0;
  while (i < n) {
    while (i < n && !ok(i)) ++i;
    if (i >= n) break;
    std::size_t j = i;
    while (j + 1 < n && ok(j + 1)) ++j;
    out.emplace_back(i, j);
    i = j + 1;
  }
  return out;
}

void draw_band(cv::Mat& roi, const PanelGeometry& g, const Band& b) {
  cv::Mat overlay = roi.clone();
  const auto ok = [&](std::size_t i) {
    return finite(b.x[i]) && finite(b.lower[i]) && finite(b.upper[i]);
  };
  for (const auto& [a, z] : runs(b.x.size(), ok)) {
    if (a == z) {  // a single sample between gaps: a vertical stroke
      cv::line(overlay, fixed_point(g, b.x[a], b.lower[a]), fixed_point(g, b.x[a], b.upper[a]),
               bgr(b.color), 2, cv::LINE_AA, kShift);
      continue;
    }
    std::vector<cv::Point> poly;
    for (std::size_t i = a; i <= z; ++i) poly.push_back(fixed_point(g, b.x[i], b.upper[i]));
    for (std::size_t i = z + 1; i-- > a;) poly.push_back(fixed_point(g, b.x[i], b.lower[i]));
    const std::vector<std::vector<cv::Point>> polys{poly};
    cv::fillPoly(overlay, polys, bgr(b.color), cv::LINE_AA, kShift);
  }
  const double a = std::clamp(b.opacity, 0.0, 1.0);
  cv::addWeighted(overlay, a, roi, 1.0 - a, 0.0, roi);
}

void draw_series(cv::Mat& roi, const PanelGeometry& g, const Series& s) {
  const auto ok = [&](std::size_t i) { return finite(s.x[i]) && finite(s.y[i]); };
  const int width = std::max(1, s.line_width_px);
  if (s.style != Style::kScatter) {
    for (const auto& [a, z] : runs(s.x.size(), ok)) {
      if (a == z) {  // isolated sample: a dot as wide as the line, so it is not lost
        cv::circle(roi, fixed_point(g, s.x[a], s.y[a]), std::max(1, width / 2) << kShift,
                   bgr(s.color), cv::FILLED, cv::LINE_AA, kShift);
        continue;
      }
      std::vector<cv::Point> line;
      for (std::size_t i = a; i <= z; ++i) line.push_back(fixed_point(g, s.x[i], s.y[i]));
      const std::vector<std::vector<cv::Point>> lines{line};
      cv::polylines(roi, lines, false, bgr(s.color), width, cv::LINE_AA, kShift);
    }
  }
  if (s.style != Style::kLine) {
    for (std::size_t i = 0; i < s.x.size(); ++i)
      if (ok(i))
        cv::circle(roi, fixed_point(g, s.x[i], s.y[i]), std::max(1, s.marker_radius_px) << kShift,
                   bgr(s.color), cv::FILLED, cv::LINE_AA, kShift);
  }
}

// A dashed horizontal line across the plot area.
void draw_reference_line(cv::Mat& roi, const PanelGeometry& g, double y) {
  if (!finite(y) || y < g.y_min || y > g.y_max) return;
  const int py = static_cast<int>(std::lround(g.to_pixel(g.x_min, y).y)) - g.area.y;
  for (int x = 0; x < roi.cols; x += 10)
    cv::line(roi, {x, py}, {std::min(x + 5, roi.cols - 1), py}, bgr(palette::kGrey), 1, cv::LINE_8);
}

// How many of the panel's data points fall inside `box` (plot-area pixels).
int points_inside(const PanelGeometry& g, const Panel& p, const cv::Rect& box) {
  int n = 0;
  auto count = [&](double x, double y) {
    if (!finite(x) || !finite(y)) return;
    const cv::Point2d q = g.to_pixel(x, y) - cv::Point2d(g.area.x, g.area.y);
    if (q.x >= box.x && q.x < box.x + box.width && q.y >= box.y && q.y < box.y + box.height) ++n;
  };
  for (const auto& s : p.series)
    for (std::size_t i = 0; i < s.x.size(); ++i) count(s.x[i], s.y[i]);
  for (const auto& b : p.bands)
    for (std::size_t i = 0; i < b.x.size(); ++i) {
      count(b.x[i], b.lower[i]);
      count(b.x[i], b.upper[i]);
    }
  return n;
}

// The legend goes in the corner of the plot area that hides the fewest data points (top right
// when they tie).
void draw_legend(cv::Mat& roi, const PanelGeometry& g, const Panel& p) {
  struct Entry {
    std::string label;
    Color color;
    bool band;
    Style style;
    int width;
  };
  std::vector<Entry> entries;
  for (const auto& b : p.bands)
    if (!b.label.empty()) entries.push_back({b.label, on_white(b.color, b.opacity), true, {}, 0});
  for (const auto& s : p.series)
    if (!s.label.empty())
      entries.push_back({s.label, s.color, false, s.style, std::max(1, s.line_width_px)});
  if (entries.empty()) return;
  constexpr int kRow = 18, kSwatch = 26;
  int label_w = 0;
  for (const auto& e : entries) label_w = std::max(label_w, text_size(e.label, kTickScale).width);
  const int box_w = label_w + kSwatch + 3 * 6, box_h = int(entries.size()) * kRow + 8;
  const int right = roi.cols - box_w - 6, bottom = roi.rows - box_h - 6;
  cv::Rect box(right, 6, box_w, box_h);
  int hidden = points_inside(g, p, box);
  for (const cv::Point corner : {cv::Point(6, 6), cv::Point(right, bottom), cv::Point(6, bottom)}) {
    const cv::Rect candidate(corner.x, corner.y, box_w, box_h);
    const int n = points_inside(g, p, candidate);
    if (n < hidden) {
      hidden = n;
      box = candidate;
    }
  }
  cv::rectangle(roi, box, cv::Scalar(255, 255, 255), cv::FILLED);
  cv::rectangle(roi, box, bgr(palette::kLightGrey), 1);
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const auto& e = entries[i];
    const int cy = box.y + 4 + int(i) * kRow + kRow / 2;
    const int x0 = box.x + 6, x1 = x0 + kSwatch;
    if (e.band) {
      cv::rectangle(roi, cv::Rect(x0, cy - 5, kSwatch, 10), bgr(e.color), cv::FILLED);
    } else {
      if (e.style != Style::kScatter)
        cv::line(roi, {x0, cy}, {x1, cy}, bgr(e.color), e.width, cv::LINE_AA);
      if (e.style != Style::kLine)
        cv::circle(roi, {(x0 + x1) / 2, cy}, 3, bgr(e.color), cv::FILLED);
    }
    put_text(roi, e.label, {x1 + 6, cy + 5}, kTickScale, palette::kBlack);
  }
}

// Ticks and tick labels under a plot area (x) or left of it (y), and light grid lines.
void draw_x_ticks(cv::Mat& img, const PanelGeometry& g, const Ticks& t, bool integers_only) {
  for (double v : t.values) {
    const int px = static_cast<int>(std::lround(g.to_pixel(v, g.y_min).x));
    const int bottom = g.area.y + g.area.height - 1;
    cv::line(img, {px, bottom}, {px, bottom + kTickLength}, bgr(palette::kBlack), 1);
    const std::string label =
        integers_only ? std::to_string(std::llround(v)) : tick_label(v, t.step);
    const cv::Size s = text_size(label, kTickScale);
    put_text(img, label, {px - s.width / 2, bottom + kTickLength + 3 + s.height}, kTickScale,
             palette::kBlack);
  }
}

void draw_grid_x(cv::Mat& img, const PanelGeometry& g, const Ticks& t) {
  for (double v : t.values) {
    const int px = static_cast<int>(std::lround(g.to_pixel(v, g.y_min).x));
    cv::line(img, {px, g.area.y}, {px, g.area.y + g.area.height - 1}, bgr({235, 235, 235}), 1);
  }
}

void draw_y_axis(cv::Mat& img, const PanelGeometry& g, const Ticks& t) {
  for (double v : t.values) {
    const int py = static_cast<int>(std::lround(g.to_pixel(g.x_min, v).y));
    cv::line(img, {g.area.x, py}, {g.area.x + g.area.width - 1, py}, bgr({235, 235, 235}), 1);
    cv::line(img, {g.area.x - kTickLength, py}, {g.area.x, py}, bgr(palette::kBlack), 1);
    const std::string label = tick_label(v, t.step);
    const cv::Size s = text_size(label, kTickScale);
    put_text(img, label, {g.area.x - kTickLength - 4 - s.width, py + s.height / 2}, kTickScale,
             palette::kBlack);
  }
}

void draw_y_labels(cv::Mat& img, const PanelGeometry& g,
                   const std::vector<std::pair<double, std::string>>& labels) {
  for (const auto& [v, label] : labels) {
    if (!(v >= g.y_min && v <= g.y_max)) continue;
    const int py = static_cast<int>(std::lround(g.to_pixel(g.x_min, v).y));
    cv::line(img, {g.area.x, py}, {g.area.x + g.area.width - 1, py}, bgr({235, 235, 235}), 1);
    cv::line(img, {g.area.x - kTickLength, py}, {g.area.x, py}, bgr(palette::kBlack), 1);
    const cv::Size s = text_size(label, kTickScale);
    put_text(img, label, {g.area.x - kTickLength - 4 - s.width, py + s.height / 2}, kTickScale,
             palette::kBlack);
  }
}

void draw_heat(cv::Mat& img, const PanelGeometry& g, const HeatStrip& h, int title_baseline_y) {
  const std::size_t n = h.values.size();
  Range r;
  for (double v : h.values) r.add(v);
  // Values equal to rounding (a spread below 1e-9 of their size) are one value: spreading
  // round-off over the whole colour map would show structure that is not there.
  const bool constant =
      !r.empty() && r.hi - r.lo <= 1e-9 * std::max(std::abs(r.hi), std::abs(r.lo));
  cv::Mat levels(1, std::max<int>(1, int(n)), CV_8UC1, cv::Scalar(0));
  for (std::size_t i = 0; i < n; ++i) {
    const double v = h.values[i];
    const double u = !finite(v) || r.empty() ? 0.0 : constant ? 0.5 : (v - r.lo) / (r.hi - r.lo);
    levels.at<std::uint8_t>(0, int(i)) = static_cast<std::uint8_t>(std::lround(u * 255.0));
  }
  cv::Mat colours;
  cv::applyColorMap(levels, colours, cv::COLORMAP_VIRIDIS);
  for (std::size_t i = 0; i < n; ++i) {
    const int x0 = static_cast<int>(std::lround(g.to_pixel(double(i) - 0.5, 0).x));
    const int x1 = static_cast<int>(std::lround(g.to_pixel(double(i) + 0.5, 0).x));
    const cv::Vec3b c = colours.at<cv::Vec3b>(0, int(i));
    const cv::Scalar fill =
        finite(h.values[i]) ? cv::Scalar(c[0], c[1], c[2]) : bgr(palette::kLightGrey);
    cv::rectangle(img, cv::Rect(x0, g.area.y, std::max(1, x1 - x0), g.area.height), fill,
                  cv::FILLED);
  }
  // Colour bar at the right of the title row: "<value_title>  lo [gradient] hi".
  if (r.empty()) return;
  auto label = [](double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3g", v);
    return std::string(buf);
  };
  const std::string lo = label(r.lo), hi = constant ? "(all equal)" : label(r.hi);
  constexpr int kBarW = 160, kBarH = 10;
  const int right = g.area.x + g.area.width;
  const cv::Size hs = text_size(hi, kTickScale), ls = text_size(lo, kTickScale);
  const int bar_x = right - hs.width - 6 - kBarW;
  const int bar_y = title_baseline_y - kBarH + 1;
  for (int i = 0; i < kBarW; ++i) {
    cv::Mat one(1, 1, CV_8UC1, cv::Scalar(std::lround(255.0 * i / (kBarW - 1))));
    cv::Mat c;
    cv::applyColorMap(one, c, cv::COLORMAP_VIRIDIS);
    const cv::Vec3b v = c.at<cv::Vec3b>(0, 0);
    cv::line(img, {bar_x + i, bar_y}, {bar_x + i, bar_y + kBarH - 1}, cv::Scalar(v[0], v[1], v[2]));
  }
  put_text(img, hi, {right - hs.width, title_baseline_y}, kTickScale, palette::kBlack);
  put_text(img, lo, {bar_x - 6 - ls.width, title_baseline_y}, kTickScale, palette::kBlack);
  const cv::Size ts = text_size(h.value_title, kTickScale);
  put_text(img, h.value_title, {bar_x - 6 - ls.width - 10 - ts.width, title_baseline_y}, kTickScale,
           palette::kBlack);
}

}  // namespace

cv::Point2d PanelGeometry::to_pixel(double x, double y) const {
  const double fx = (x - x_min) / (x_max - x_min);
  const double fy = (y_max - y) / (y_max - y_min);
  return {area.x + fx * (area.width - 1), area.y + fy * (area.height - 1)};
}

Ticks nice_ticks(double lo, double hi, int target) {
  Ticks t;
  if (!finite(lo) || !finite(hi) || !(hi > lo)) return t;
  target = std::max(target, 2);
  // Heckbert's nice number: 1, 2, 5 or 10 times a power of ten, rounded or at least x.
  const auto nice = [](double x, bool round) {
    const double e = std::floor(std::log10(x));
    const double f = x / std::pow(10.0, e);
    double nf;
    if (round)
      nf = f < 1.5 ? 1 : f < 3 ? 2 : f < 7 ? 5 : 10;
    else
      nf = f <= 1 ? 1 : f <= 2 ? 2 : f <= 5 ? 5 : 10;
    return nf * std::pow(10.0, e);
  };
  t.step = nice(nice(hi - lo, false) / (target - 1), true);
  const double eps = 1e-9;
  const double k0 = std::ceil(lo / t.step - eps), k1 = std::floor(hi / t.step + eps);
  for (double k = k0; k <= k1; k += 1.0) {
    double v = k * t.step;  // k * step, not a running sum: no accumulated rounding
    if (std::abs(v) < t.step * 1e-9) v = 0.0;
    t.values.push_back(v);
  }
  return t;
}

std::string tick_label(double value, double step) {
  if (!finite(value)) return "nan";
  if (!(step > 0) || !finite(step)) step = std::abs(value) > 0 ? std::abs(value) : 1.0;
  if (std::abs(value) < step * 1e-9) return "0";
  char buf[64];
  const double magnitude = std::abs(value);
  if (magnitude >= 1e-4 && magnitude < 1e6) {
    // Fixed point with the decimals the step has (0.25 -> 2, 0.2 -> 1, 5 -> 0).
    int decimals = 0;
    while (decimals < 12) {
      const double scaled = step * std::pow(10.0, decimals);
      if (std::abs(scaled - std::round(scaled)) < 1e-6 * scaled) break;
      ++decimals;
    }
    std::snprintf(buf, sizeof buf, "%.*f", decimals, value);
    return buf;
  }
  // Scientific, with significant digits down to the step's first digit.
  const int digits =
      int(std::floor(std::log10(magnitude))) - int(std::floor(std::log10(step) + 1e-9)) + 1;
  std::snprintf(buf, sizeof buf, "%.*e", std::clamp(digits, 1, 15) - 1, value);
  return buf;
}

Rendered render(const Figure& f) {
  check_figure(f);
  const auto [x_lo, x_hi] = x_range_of(f);
  const Ticks x_ticks = nice_ticks(x_lo, x_hi, std::max(3, f.width_px / 120));

  // Left margin: the widest y tick label, the tick, the rotated y title.
  std::vector<std::pair<double, double>> y_ranges;
  std::vector<Ticks> y_ticks;
  int label_w = 0, title_h = 0;
  for (const auto& p : f.panels) {
    const auto yr = p.heat ? std::pair<double, double>{0.0, 1.0} : y_range_of(p);
    Ticks ticks;
    // At least three labelled ticks, however short the panel.
    for (int target = std::max(3, p.height_px / 40); !p.heat && target <= 12; ++target) {
      ticks = nice_ticks(yr.first, yr.second, target);
      if (ticks.values.size() >= 3) break;
    }
    y_ranges.push_back(yr);
    y_ticks.push_back(ticks);
    if (p.y_labels.empty()) {
      for (double v : y_ticks.back().values)
        label_w =
            std::max(label_w, text_size(tick_label(v, y_ticks.back().step), kTickScale).width);
    } else {
      for (const auto& l : p.y_labels)
        label_w = std::max(label_w, text_size(l.second, kTickScale).width);
    }
    if (!p.y_title.empty()) title_h = std::max(title_h, text_size(p.y_title, kLabelScale).height);
  }
  const int left = kPad + (title_h > 0 ? title_h + 8 + kPad : 0) + label_w + kTickLength + 6;
  const int plot_w = f.width_px - left - kRightMargin;
  if (plot_w < 40) throw PlotError("the figure is too narrow for its tick labels");

  const int figure_title_h =
      f.title.empty() ? kPad : text_size(f.title, kFigureTitleScale).height + 22;
  // The x title goes under the last panel of each run of panels on the shared axis (a heat
  // strip has its own channel axis).
  const auto x_title_under = [&](std::size_t i) {
    return !f.x_title.empty() && !f.panels[i].heat &&
           (i + 1 == f.panels.size() || f.panels[i + 1].heat);
  };
  int height = figure_title_h;
  for (std::size_t i = 0; i < f.panels.size(); ++i)
    height += kTitleRow + f.panels[i].height_px + kTickRow + kPanelGap +
              (x_title_under(i) ? kXTitleRow : 0);

  Rendered out;
  out.bgr = cv::Mat(height, f.width_px, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::Mat& img = out.bgr;
  if (!f.title.empty())
    put_text(img, f.title, {left, figure_title_h - 12},
             fitting_scale(f.title, kFigureTitleScale, f.width_px - left - kRightMargin),
             palette::kBlack);

  int y = figure_title_h;
  for (std::size_t pi = 0; pi < f.panels.size(); ++pi) {
    const Panel& p = f.panels[pi];
    const int title_baseline = y + kTitleRow - 7;
    if (!p.title.empty())
      put_text(img, p.title, {left, title_baseline}, fitting_scale(p.title, kTitleScale, plot_w),
               palette::kBlack);
    y += kTitleRow;
    PanelGeometry g;
    g.area = cv::Rect(left, y, plot_w, p.height_px);
    if (p.heat) {
      const double n = double(std::max<std::size_t>(1, p.heat->values.size()));
      g.x_min = -0.5;
      g.x_max = n - 0.5;
      g.y_min = 0.0;
      g.y_max = 1.0;
      draw_heat(img, g, *p.heat, title_baseline);
      Ticks ct = nice_ticks(0.0, n - 1.0, std::max(3, plot_w / 60));
      if (ct.step < 1.0) ct = Ticks{{0.0}, 1.0};
      draw_x_ticks(img, g, ct, true);
      if (!p.heat->channel_title.empty()) {
        const cv::Size s = text_size(p.heat->channel_title, kTickScale);
        put_text(img, p.heat->channel_title,
                 {left - kTickLength - 4 - s.width, y + p.height_px + kTickRow - 4}, kTickScale,
                 palette::kBlack);
      }
    } else {
      g.x_min = x_lo;
      g.x_max = x_hi;
      g.y_min = y_ranges[pi].first;
      g.y_max = y_ranges[pi].second;
      draw_grid_x(img, g, x_ticks);
      if (p.y_labels.empty())
        draw_y_axis(img, g, y_ticks[pi]);
      else
        draw_y_labels(img, g, p.y_labels);
      cv::Mat roi = img(g.area);
      for (double h : p.horizontal_lines) draw_reference_line(roi, g, h);
      for (const auto& b : p.bands) draw_band(roi, g, b);
      for (const auto& s : p.series) draw_series(roi, g, s);
      if (p.legend) draw_legend(roi, g, p);
      draw_x_ticks(img, g, x_ticks, false);
      if (!p.y_title.empty())
        put_vertical_text(img, p.y_title, {kPad + title_h / 2 + 4, y + p.height_px / 2},
                          kLabelScale);
    }
    cv::rectangle(img, g.area, bgr(palette::kBlack), 1);
    out.panels.push_back(g);
    y += p.height_px + kTickRow;
    if (x_title_under(pi)) {
      const cv::Size s = text_size(f.x_title, kLabelScale);
      put_text(img, f.x_title, {left + plot_w / 2 - s.width / 2, y + s.height + 6}, kLabelScale,
               palette::kBlack);
      y += kXTitleRow;
    }
    y += kPanelGap;
  }
  return out;
}

void write_png(const Figure& figure, const std::filesystem::path& path) {
  const Rendered r = render(figure);
  // Encoded here, not by cv::imwrite, so the file is a PNG whatever its name ends with and a
  // failed write says why.
  std::vector<std::uint8_t> png;
  if (!cv::imencode(".png", r.bgr, png, {cv::IMWRITE_PNG_COMPRESSION, 6}))
    throw PlotError("cannot encode the PNG for '" + path.string() + "'");
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw PlotError("cannot write '" + path.string() + "': " + std::strerror(errno));
  out.write(reinterpret_cast<const char*>(png.data()), std::streamsize(png.size()));
  out.close();
  if (!out) throw PlotError("cannot write '" + path.string() + "': " + std::strerror(errno));
}

}  // namespace aosat::plots
