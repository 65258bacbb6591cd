#include "image_stats.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>

namespace aosat::reconstruct::detail {

void background_noise(const cv::Mat& img, double& bg, double& sigma) {
  std::array<double, 256> h{};
  for (int y = 0; y < img.rows; ++y) {
    const std::uint8_t* p = img.ptr<std::uint8_t>(y);
    for (int x = 0; x < img.cols; ++x) ++h[p[x]];
  }
  const double half = 0.5 * static_cast<double>(img.total());
  double acc = 0;
  int med = 0;
  for (; med < 255; ++med)
    if ((acc += h[med]) > half) break;
  std::array<double, 256> d{};
  for (int v = 0; v < 256; ++v) d[std::abs(v - med)] += h[v];
  acc = 0;
  int mad = 0;
  for (; mad < 255; ++mad)
    if ((acc += d[mad]) > half) break;
  bg = med;
  double s = std::max(1.4826 * mad, 0.5);
  for (int it = 0; it < 3; ++it) {
    double n = 0, sum = 0, sq = 0;
    const int lo = std::max(0, static_cast<int>(std::floor(med - 3 * s)));
    const int hi = std::min(255, static_cast<int>(std::ceil(med + 3 * s)));
    for (int v = lo; v <= hi; ++v) n += h[v], sum += h[v] * v, sq += h[v] * v * v;
    if (n < 2) break;
    const double mean = sum / n;
    const double var = std::max(sq / n - mean * mean, 0.0) / 0.9733;
    s = std::max(std::sqrt(var), 0.3);
  }
  sigma = s;
}

}  // namespace aosat::reconstruct::detail
