// Laser line extraction, triangulation and bed measures (see laser_profile.hpp for sources).
#include "aosat/reconstruct/laser_profile.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

#include "aosat/reconstruct/grains.hpp"

#include "image_stats.hpp"

namespace aosat::reconstruct {

namespace {

double median_of(std::vector<double> v) {
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}
}  // namespace

std::vector<LinePoint> extract_laser_line(const cv::Mat& img, const LaserLineDef& def) {
  std::vector<LinePoint> out;
  if (img.empty() || img.type() != CV_8UC1 || img.rows < 3) return out;
  double bg = 0, noise = 1;
  detail::background_noise(img, bg, noise);
  const double thr = def.threshold_sigma * noise;
  for (int u = 0; u < img.cols; ++u) {
    int best = -1;
    double vmax = -1;
    for (int v = 1; v < img.rows - 1; ++v) {
      const double x = img.at<std::uint8_t>(v, u);
      if (x > vmax) vmax = x, best = v;
    }
    if (best < 1 || vmax - bg < thr) continue;
    // Centre of a saturated plateau, then the three-point Gaussian fit around it.
    int top = best;
    while (top + 1 < img.rows - 1 && img.at<std::uint8_t>(top + 1, u) == vmax) ++top;
    const int c = (best + top) / 2;
    const double a = img.at<std::uint8_t>(c - 1, u) - bg, b = img.at<std::uint8_t>(c, u) - bg,
                 d = img.at<std::uint8_t>(c + 1, u) - bg;
    double off = 0;
    if (a > 0 && b > 0 && d > 0 && top == best) {
      const double la = std::log(a), lb = std::log(b), ld = std::log(d);
      const double den = la - 2 * lb + ld;
      if (den < 0) off = 0.5 * (la - ld) / den;
    } else {  // saturated or truncated profile: centroid of the window
      double s = 0, sv = 0;
      for (int k = -def.half_window; k <= def.half_window; ++k) {
        const int v = c + k;
        if (v < 0 || v >= img.rows) continue;
        const double x = std::max(0.0, img.at<std::uint8_t>(v, u) - bg);
        s += x;
        sv += x * k;
      }
      if (s > 0) off = sv / s;
    }
    if (std::abs(off) > 1.5) continue;  // not a line profile (noise, edge of a grain)
    out.push_back({static_cast<double>(u), c + off, vmax - bg});
  }
  return out;
}

Eigen::Vector3d sheet_axis_B(const geometry::LaserSheet& sheet) {
  Eigen::Vector3d u = Eigen::Vector3d::UnitZ().cross(sheet.normal_B.normalized());
  if (u.norm() < 1e-9) throw std::invalid_argument("laser sheet is horizontal: no bed profile");
  return u.normalized();
}

double SurfaceProfile::z_at(double s) const {
  if (s_m.empty()) return NAN;
  if (s <= s_m.front()) return points_B.front().z();
  if (s >= s_m.back()) return points_B.back().z();
  const auto it = std::upper_bound(s_m.begin(), s_m.end(), s);
  const std::size_t j = static_cast<std::size_t>(it - s_m.begin());
  const double f = (s - s_m[j - 1]) / (s_m[j] - s_m[j - 1]);
  return (1 - f) * points_B[j - 1].z() + f * points_B[j].z();
}

SurfaceProfile triangulate_profile(const std::vector<LinePoint>& line, const geometry::Camera& cam,
                                   const geometry::LaserSheet& sheet,
                                   const geometry::Box& chamber) {
  const Eigen::Vector3d n = sheet.normal_B.normalized();
  const double dist = n.dot(cam.position_B) - sheet.offset_m / sheet.normal_B.norm();
  if (std::abs(dist) < 0.005)
    throw std::invalid_argument("camera " + std::to_string(cam.id) +
                                " lies in the plane of laser " + std::to_string(sheet.id) +
                                ": no triangulation");
  const Eigen::Vector3d u = sheet_axis_B(sheet);
  SurfaceProfile p;
  p.camera = cam.id;
  p.laser = sheet.id;
  std::vector<std::pair<double, Eigen::Vector3d>> pts;
  // A little slack: the floor and walls are on the box faces.
  geometry::Box box = chamber;
  box.min_B.array() -= 1e-3;
  box.max_B.array() += 1e-3;
  for (const auto& lp : line) {
    const auto r = pixel_on_sheet(cam, sheet, {lp.u_px, lp.v_px});
    if (!r || !box.contains(*r)) {
      ++p.rejected;
      continue;
    }
    pts.emplace_back(u.dot(*r), *r);
  }
  std::sort(pts.begin(), pts.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  for (const auto& [s, r] : pts) {
    if (!p.s_m.empty() && s <= p.s_m.back()) continue;  // keep s strictly increasing
    p.s_m.push_back(s);
    p.points_B.push_back(r);
  }
  return p;
}

std::optional<double> bed_height(const SurfaceProfile& p, double s_lo, double s_hi) {
  std::vector<double> z;
  for (std::size_t i = 0; i < p.s_m.size(); ++i)
    if (p.s_m[i] >= s_lo && p.s_m[i] <= s_hi) z.push_back(p.points_B[i].z());
  if (z.empty()) return std::nullopt;
  return median_of(z);
}

std::optional<CraterMetrics> measure_crater(const SurfaceProfile& after,
                                            const SurfaceProfile* before, const CraterDef& def) {
  const std::size_t n = after.s_m.size();
  if (n < 10) return std::nullopt;
  // Median-smoothed heights (window in points from the mean spacing).
  const double spacing = (after.s_m.back() - after.s_m.front()) / static_cast<double>(n - 1);
  const int hw = std::max(0, static_cast<int>(std::lround(0.5 * def.smooth_window_m / spacing)));
  std::vector<double> z(n);
  for (std::size_t i = 0; i < n; ++i) {
    std::vector<double> w;
    for (int k = -hw; k <= hw; ++k) {
      const auto j = static_cast<std::ptrdiff_t>(i) + k;
      if (j >= 0 && j < static_cast<std::ptrdiff_t>(n)) w.push_back(after.points_B[j].z());
    }
    z[i] = median_of(w);
  }
  // Baseline: pre-impact profile, or a trimmed line fit.
  std::vector<double> base(n);
  CraterMetrics m;
  if (before && !before->empty()) {
    for (std::size_t i = 0; i < n; ++i) base[i] = before->z_at(after.s_m[i]);
  } else {
    std::vector<char> use(n, 1);
    double a = 0, b = 0;
    for (int it = 0; it < 8; ++it) {
      double sw = 0, ss = 0, sz = 0, sss = 0, ssz = 0;
      for (std::size_t i = 0; i < n; ++i) {
        if (!use[i]) continue;
        const double s = after.s_m[i];
        sw += 1, ss += s, sz += z[i], sss += s * s, ssz += s * z[i];
      }
      const double det = sw * sss - ss * ss;
      if (sw < 3 || std::abs(det) < 1e-30) return std::nullopt;
      b = (sw * ssz - ss * sz) / det;
      a = (sz - b * ss) / sw;
      std::vector<double> res;
      for (std::size_t i = 0; i < n; ++i)
        if (use[i]) res.push_back(std::abs(z[i] - (a + b * after.s_m[i])));
      const double sig = std::max(1.4826 * median_of(res), 1e-5);
      for (std::size_t i = 0; i < n; ++i)
        use[i] = std::abs(z[i] - (a + b * after.s_m[i])) < 3 * sig;
    }
    for (std::size_t i = 0; i < n; ++i) base[i] = a + b * after.s_m[i];
  }
  std::vector<double> res(n);
  for (std::size_t i = 0; i < n; ++i) res[i] = z[i] - base[i];
  const std::size_t imin =
      static_cast<std::size_t>(std::min_element(res.begin(), res.end()) - res.begin());
  m.centre_s_m = after.s_m[imin];
  m.depth_m = -res[imin];
  // Rim crests: highest residual on each side within the search range.
  std::ptrdiff_t il = -1, ir = -1;
  for (std::size_t i = 0; i < n; ++i) {
    const double ds = after.s_m[i] - m.centre_s_m;
    if (ds < 0 && ds >= -def.max_radius_m && (il < 0 || res[i] > res[il]))
      il = static_cast<std::ptrdiff_t>(i);
    if (ds > 0 && ds <= def.max_radius_m && (ir < 0 || res[i] > res[ir]))
      ir = static_cast<std::ptrdiff_t>(i);
  }
  if (il < 0 || ir < 0) return std::nullopt;  // crater at the end of the profile
  m.diameter_m = after.s_m[ir] - after.s_m[il];
  m.rim_height_m = 0.5 * (res[il] + res[ir]);
  m.depth_below_rim_m = m.rim_height_m + m.depth_m;
  double sq = 0;
  std::size_t k = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (after.s_m[i] < after.s_m[il] - 0.005 || after.s_m[i] > after.s_m[ir] + 0.005)
      sq += res[i] * res[i], ++k;
  m.baseline_rms_m = k ? std::sqrt(sq / static_cast<double>(k)) : 0.0;
  return m;
}

std::optional<SurfaceChange> surface_change(const SurfaceProfile& before,
                                            const SurfaceProfile& after, double s_lo, double s_hi) {
  if (before.empty() || after.empty()) return std::nullopt;
  SurfaceChange c;
  double sum = 0;
  c.min_dz_m = INFINITY;
  c.max_dz_m = -INFINITY;
  for (std::size_t i = 0; i < after.s_m.size(); ++i) {
    const double s = after.s_m[i];
    if (s < s_lo || s > s_hi || s < before.s_m.front() || s > before.s_m.back()) continue;
    const double dz = after.points_B[i].z() - before.z_at(s);
    sum += dz;
    c.min_dz_m = std::min(c.min_dz_m, dz);
    c.max_dz_m = std::max(c.max_dz_m, dz);
    ++c.points;
  }
  if (c.points == 0) return std::nullopt;
  c.mean_dz_m = sum / static_cast<double>(c.points);
  return c;
}

}  // namespace aosat::reconstruct
