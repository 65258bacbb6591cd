// Synthetic laser-sheet images: a bed surface z(s) along a sheet (flat, tilted, cratered),
// projected through a camera and drawn as a Gaussian line across rows per column, blurred and
// noised like a real frame. The true surface is known analytically.
#pragma once

#include <cmath>
#include <functional>
#include <opencv2/imgproc.hpp>
#include <random>

#include "aosat/geometry/geometry.hpp"
#include "aosat/reconstruct/laser_profile.hpp"

namespace aosat::reconstruct::testing {

// Bowl of depth D and rim-crest radius R with a rim of height h outside (crest exactly at R):
// r <= R: z = -D + (D + h)(r/R)^2;  r > R: z = h exp(-((r - R)/w)^2). Relative to the surface.
struct Crater {
  double centre_s = 0.0, depth = 0.004, radius = 0.01, rim = 0.001, rim_width = 0.004;
  double dz(double s) const {
    const double r = std::abs(s - centre_s);
    if (r <= radius) return -depth + (depth + rim) * (r / radius) * (r / radius);
    return rim * std::exp(-std::pow((r - radius) / rim_width, 2));
  }
};

inline cv::Mat render_laser(const geometry::Camera& cam, const geometry::LaserSheet& sheet,
                            const std::function<double(double)>& z_of_s, double noise,
                            unsigned seed, double peak = 200, double line_sigma = 1.0) {
  cv::Mat img(cam.height_px, cam.width_px, CV_32F, cv::Scalar(12.0));
  const Eigen::Vector3d n = sheet.normal_B.normalized(), u = sheet_axis_B(sheet);
  std::vector<Eigen::Vector2d> px;
  for (int i = 0; i <= 4000; ++i) {
    const double s = -0.1 + 0.2 * i / 4000.0;
    Eigen::Vector3d p = n * sheet.offset_m + u * s;
    p.z() = z_of_s(s);
    Eigen::Vector2d q;
    if (cam.project(p, q)) px.push_back(q);
  }
  for (std::size_t i = 0; i + 1 < px.size(); ++i) {
    const Eigen::Vector2d a = px[i], b = px[i + 1];
    const double lo = std::min(a.x(), b.x()), hi = std::max(a.x(), b.x());
    for (int col = static_cast<int>(std::ceil(lo)); col <= static_cast<int>(std::floor(hi));
         ++col) {
      if (col < 0 || col >= cam.width_px) continue;
      const double f = hi > lo ? (col - a.x()) / (b.x() - a.x()) : 0.0;
      const double v = a.y() + f * (b.y() - a.y());
      for (int row = std::max(0, int(v) - 6); row <= std::min(cam.height_px - 1, int(v) + 6);
           ++row) {
        const double d = (row - v) / line_sigma;
        float& p = img.at<float>(row, col);
        p = std::max(p, static_cast<float>(12.0 + peak * std::exp(-0.5 * d * d)));
      }
    }
  }
  cv::GaussianBlur(img, img, cv::Size(0, 0), 0.8);
  cv::Mat nz(img.size(), CV_32F);
  cv::RNG rng(seed);
  rng.fill(nz, cv::RNG::NORMAL, 0.0, noise);
  img += nz;
  cv::Mat out;
  img.convertTo(out, CV_8U);
  return out;
}

}  // namespace aosat::reconstruct::testing
