// Two-camera grains in 3D: grains of the 1-10 mm d^-3 distribution spread over the chamber
// volume, drawn into cameras 0 and 2 of ICD section 5 (at right angles) as blurred discs with
// read noise, detected, matched on the epipolar geometry and triangulated; positions against
// truth (rms and per-axis 2-sigma coverage), one-to-one matches, and laser-sheet fusion.
#include "aosat/reconstruct/stereo.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>

using namespace aosat;
using namespace aosat::reconstruct;

namespace {

struct Grain {
  Eigen::Vector3d r_B;
  double diameter_m;
};

// Discs at the projected centres, nearer grains drawn last (occlusion), Gaussian blur 1.2 px,
// read noise 3 DN on a background of 20 DN.
cv::Mat render(const geometry::Camera& cam, const std::vector<Grain>& grains, std::mt19937& rng) {
  cv::Mat img(cam.height_px, cam.width_px, CV_32F, cv::Scalar(20));
  std::vector<std::pair<double, int>> order;
  for (int k = 0; k < static_cast<int>(grains.size()); ++k)
    order.push_back({cam.to_camera(grains[k].r_B).z(), k});
  std::sort(order.rbegin(), order.rend());
  for (const auto& [z, k] : order) {
    Eigen::Vector2d px;
    if (z < 0.005 || !cam.project(grains[k].r_B, px)) continue;
    const double r = cam.fx_px * 0.5 * grains[k].diameter_m / z;
    cv::circle(img,
               cv::Point(static_cast<int>(std::lround(px.x() * 16)),
                         static_cast<int>(std::lround(px.y() * 16))),
               static_cast<int>(std::lround(r * 16)), cv::Scalar(140), cv::FILLED, cv::LINE_AA, 4);
  }
  cv::GaussianBlur(img, img, cv::Size(0, 0), 1.2);
  cv::Mat noise(img.size(), CV_32F);
  cv::RNG(rng()).fill(noise, cv::RNG::NORMAL, 0.0, 3.0);
  img += noise;
  cv::Mat out;
  img.convertTo(out, CV_8U);
  return out;
}

// A grain counts when its disc lies inside both images and no nearer grain's disc covers any
// of it in either view (a partly hidden disc's centroid is biased, by construction).
bool clean_in(const geometry::Camera& cam, const std::vector<Grain>& g, int k) {
  Eigen::Vector2d p;
  const double z = cam.to_camera(g[k].r_B).z();
  if (z < 0.01 || !cam.project(g[k].r_B, p)) return false;
  const double r = cam.fx_px * 0.5 * g[k].diameter_m / z;
  if (p.x() < r + 3 || p.y() < r + 3 || p.x() > cam.width_px - r - 4 ||
      p.y() > cam.height_px - r - 4)
    return false;
  for (int j = 0; j < static_cast<int>(g.size()); ++j) {
    if (j == k) continue;
    Eigen::Vector2d q;
    const double zj = cam.to_camera(g[j].r_B).z();
    if (zj < 0.005 || !cam.project(g[j].r_B, q)) continue;
    const double rj = cam.fx_px * 0.5 * g[j].diameter_m / zj;
    if ((p - q).norm() < r + rj + 3) return false;  // touching blurs too
  }
  return true;
}

int nearest_det(const std::vector<Detection>& d, const Eigen::Vector2d& p, double max_px) {
  int best = -1;
  double bd = max_px;
  for (int i = 0; i < static_cast<int>(d.size()); ++i) {
    const double r = std::hypot(d[i].x_px - p.x(), d[i].y_px - p.y());
    if (r < bd) bd = r, best = i;
  }
  return best;
}

}  // namespace

TEST_CASE("grains seen by two cameras are within 1 mm rms of truth with honest covariance",
          "[stereo]") {
  const auto lab = geometry::nominal_laboratory();
  const auto& ca = lab.camera(0);
  const auto& cb = lab.camera(2);
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> u01(0, 1);
  int clean = 0, matched = 0, wrong = 0, cover = 0, axes = 0;
  double sq = 0;
  for (int scene = 0; scene < 16; ++scene) {
    std::vector<Grain> g;
    for (int k = 0; k < 40; ++k) {
      const double dmin = 0.001, dmax = 0.01, u = u01(rng);  // inverse CDF of d^-3
      const double d =
          1.0 / std::sqrt(1 / (dmin * dmin) - u * (1 / (dmin * dmin) - 1 / (dmax * dmax)));
      g.push_back({{-0.09 + 0.18 * u01(rng), -0.09 + 0.18 * u01(rng), -0.15 + 0.18 * u01(rng)}, d});
    }
    const cv::Mat ia = render(ca, g, rng), ib = render(cb, g, rng);
    const auto da = detect_grains(ia), db = detect_grains(ib);
    const auto st = match_stereo(ca, da, cb, db);
    for (int k = 0; k < static_cast<int>(g.size()); ++k) {
      if (!clean_in(ca, g, k) || !clean_in(cb, g, k)) continue;
      ++clean;
      Eigen::Vector2d pa, pb;
      ca.project(g[k].r_B, pa);
      cb.project(g[k].r_B, pb);
      const int ka = nearest_det(da, pa, 2.0), kb = nearest_det(db, pb, 2.0);
      if (ka < 0 || kb < 0) continue;
      for (const auto& s : st) {
        if (s.det_a != ka && s.det_b != kb) continue;
        if (s.det_a != ka || s.det_b != kb) {
          ++wrong;
          break;
        }
        ++matched;
        const Eigen::Vector3d e = s.r_B_m - g[k].r_B;
        sq += e.squaredNorm();
        for (int c = 0; c < 3; ++c, ++axes)
          cover += std::abs(e[c]) <= 2 * std::sqrt(s.cov_B_m2(c, c));
        break;
      }
    }
  }
  const double rms_mm = 1e3 * std::sqrt(sq / std::max(matched, 1));
  const double coverage = static_cast<double>(cover) / std::max(axes, 1);
  INFO("clean grains " << clean << ", matched " << matched << ", wrong " << wrong << ", rms "
                       << rms_mm << " mm, 2-sigma coverage " << coverage);
  CHECK(clean > 60);
  CHECK(matched >= 0.9 * clean);
  CHECK(wrong <= 0.03 * clean);
  CHECK(rms_mm < 1.0);
  CHECK(coverage >= 0.90);
  CHECK(coverage <= 0.98);
  WARN("stereo: " << matched << "/" << clean << " matched, rms " << rms_mm << " mm, coverage "
                  << coverage);
}

TEST_CASE("a laser sheet pulls a grain onto its plane and shrinks the covariance", "[stereo]") {
  StereoGrain g;
  g.r_B_m = {0.0004, 0.02, -0.1};
  g.cov_B_m2 = Eigen::Vector3d(1e-7, 4e-8, 4e-8).asDiagonal();
  geometry::LaserSheet sheet;  // x = 0
  REQUIRE(fuse_with_sheet(g, sheet, 1e-4));
  // Kalman update: x = 0.0004 - 0.0004 * 1e-7 / (1e-7 + 1e-8).
  CHECK(g.r_B_m.x() == Approx(0.0004 * 1e-8 / 1.1e-7).margin(1e-12));
  CHECK(g.cov_B_m2(0, 0) == Approx(1e-7 * 1e-8 / 1.1e-7).epsilon(1e-9));
  CHECK(g.r_B_m.y() == 0.02);
  StereoGrain far = g;
  far.r_B_m.x() = 0.01;
  CHECK_FALSE(fuse_with_sheet(far, sheet, 1e-4));
}
