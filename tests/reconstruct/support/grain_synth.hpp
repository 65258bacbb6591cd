// Synthetic grain images for reconstruct tests and benches: pixel-integrated Gaussian spots
// (the blurred image of an unresolved grain) on a background with Gaussian read noise, 8-bit
// quantised; moving grains with known tracks; and the Cramer-Rao bound on the position of one
// spot for that blur and noise (numerical Fisher information of the same image model).
#pragma once

#include <cmath>
#include <opencv2/core.hpp>
#include <random>
#include <vector>

#include "aosat/reconstruct/grains.hpp"

namespace aosat::reconstruct::testing {

struct Spot {
  double x, y, amplitude, sigma;
};

// Fraction of a unit Gaussian (centre c, sigma s) falling in pixel i (edges i +- 0.5).
inline double pixel_fraction(int i, double c, double s) {
  const double k = 1.0 / (std::sqrt(2.0) * s);
  return 0.5 * (std::erf((i + 0.5 - c) * k) - std::erf((i - 0.5 - c) * k));
}

// amplitude is the peak of the continuous Gaussian (the volume is amplitude 2 pi s^2), so a
// spot centred on a pixel reads about amplitude above the background.
inline cv::Mat render(int w, int h, const std::vector<Spot>& spots, double background,
                      double noise_sigma, std::mt19937& rng) {
  cv::Mat f(h, w, CV_64F, cv::Scalar(background));
  for (const Spot& s : spots) {
    const int r = static_cast<int>(std::ceil(5 * s.sigma));
    const int x0 = static_cast<int>(std::lround(s.x)), y0 = static_cast<int>(std::lround(s.y));
    const double norm = s.amplitude * 2.0 * M_PI * s.sigma * s.sigma;
    std::vector<double> ex(2 * r + 1), ey(2 * r + 1);
    for (int k = -r; k <= r; ++k) {
      ex[k + r] = pixel_fraction(x0 + k, s.x, s.sigma);
      ey[k + r] = pixel_fraction(y0 + k, s.y, s.sigma);
    }
    for (int j = -r; j <= r; ++j) {
      const int y = y0 + j;
      if (y < 0 || y >= h) continue;
      double* row = f.ptr<double>(y);
      for (int i = -r; i <= r; ++i) {
        const int x = x0 + i;
        if (x < 0 || x >= w) continue;
        row[x] += norm * ex[i + r] * ey[j + r];
      }
    }
  }
  std::normal_distribution<double> n(0.0, noise_sigma);
  cv::Mat out(h, w, CV_8UC1);
  for (int y = 0; y < h; ++y) {
    const double* src = f.ptr<double>(y);
    std::uint8_t* dst = out.ptr<std::uint8_t>(y);
    for (int x = 0; x < w; ++x) dst[x] = cv::saturate_cast<std::uint8_t>(src[x] + n(rng));
  }
  return out;
}

// Cramer-Rao bound (1 sigma, px) on x for a spot with unknown x, y, amplitude and known
// background, white Gaussian noise of variance noise^2 + 1/12 (8-bit quantisation), averaged
// over subpixel positions.
inline double crb_x(double amplitude, double sigma, double noise) {
  const double var = noise * noise + 1.0 / 12.0;
  double sum = 0;
  int n = 0;
  for (double ox = -0.5; ox < 0.5; ox += 0.125)
    for (double oy = -0.5; oy < 0.5; oy += 0.125) {
      double fim[3][3] = {};
      const int r = static_cast<int>(std::ceil(6 * sigma));
      const double norm = 2.0 * M_PI * sigma * sigma;
      const double h = 1e-5;
      for (int j = -r; j <= r; ++j)
        for (int i = -r; i <= r; ++i) {
          auto mu = [&](double x, double y, double a) {
            return a * norm * pixel_fraction(i, x, sigma) * pixel_fraction(j, y, sigma);
          };
          const double g[3] = {(mu(ox + h, oy, amplitude) - mu(ox - h, oy, amplitude)) / (2 * h),
                               (mu(ox, oy + h, amplitude) - mu(ox, oy - h, amplitude)) / (2 * h),
                               mu(ox, oy, 1.0)};
          for (int a = 0; a < 3; ++a)
            for (int b = 0; b < 3; ++b) fim[a][b] += g[a] * g[b] / var;
        }
      // Inverse's (0,0) element via cofactors.
      const double det = fim[0][0] * (fim[1][1] * fim[2][2] - fim[1][2] * fim[2][1]) -
                         fim[0][1] * (fim[1][0] * fim[2][2] - fim[1][2] * fim[2][0]) +
                         fim[0][2] * (fim[1][0] * fim[2][1] - fim[1][1] * fim[2][0]);
      sum += (fim[1][1] * fim[2][2] - fim[1][2] * fim[2][1]) / det;
      ++n;
    }
  return std::sqrt(sum / n);
}

// Grains moving with a persistent velocity plus a random walk, reflected at the image borders.
struct MovieDef {
  int width = 640, height = 480, grains = 100, frames = 20;
  double amplitude = 120, sigma_psf = 1.2, background = 20, noise = 4;
  double speed_px = 1.5;       // rms velocity per frame
  double diffusion_px = 0.3;   // random-walk step per frame
  double miss_fraction = 0.0;  // detections hidden by blanking the spot in a frame
  unsigned seed = 7;
};

struct Movie {
  std::vector<cv::Mat> frames;
  std::vector<Track> truth;
};

inline Movie make_movie(const MovieDef& d) {
  std::mt19937 rng(d.seed);
  std::uniform_real_distribution<double> ux(8, d.width - 8), uy(8, d.height - 8), u01(0, 1);
  std::normal_distribution<double> n01(0, 1);
  Movie m;
  std::vector<double> x(d.grains), y(d.grains), vx(d.grains), vy(d.grains);
  m.truth.resize(d.grains);
  for (int g = 0; g < d.grains; ++g) {
    x[g] = ux(rng);
    y[g] = uy(rng);
    vx[g] = d.speed_px * n01(rng) / std::sqrt(2.0);
    vy[g] = d.speed_px * n01(rng) / std::sqrt(2.0);
    m.truth[g].id = g;
  }
  for (int f = 0; f < d.frames; ++f) {
    std::vector<Spot> spots;
    for (int g = 0; g < d.grains; ++g) {
      m.truth[g].points.push_back({f, x[g], y[g], 0, 0, {}});
      if (d.miss_fraction > 0 && u01(rng) < d.miss_fraction) continue;
      spots.push_back({x[g], y[g], d.amplitude, d.sigma_psf});
    }
    m.frames.push_back(render(d.width, d.height, spots, d.background, d.noise, rng));
    for (int g = 0; g < d.grains; ++g) {
      x[g] += vx[g] + d.diffusion_px * n01(rng);
      y[g] += vy[g] + d.diffusion_px * n01(rng);
      if (x[g] < 4 || x[g] > d.width - 5)
        vx[g] = -vx[g], x[g] = std::clamp(x[g], 4.0, d.width - 5.0);
      if (y[g] < 4 || y[g] > d.height - 5)
        vy[g] = -vy[g], y[g] = std::clamp(y[g], 4.0, d.height - 5.0);
    }
  }
  return m;
}

}  // namespace aosat::reconstruct::testing
