#include "image_renderer.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <stdexcept>

namespace aosat::emulator {

namespace {
constexpr double kBackground = 12.0;   // dark chamber, DN
constexpr double kReadNoise = 2.0;     // DN, 1 sigma
constexpr double kBlurSigmaPx = 0.8;   // optics + motion blur
constexpr double kLaserPeak = 220.0;   // DN
constexpr double kLaserSigmaPx = 1.0;  // line half-width

// Reflects x into [lo, hi] (elastic bounces off two walls).
double fold(double x, double lo, double hi) {
  const double span = hi - lo;
  if (span <= 0) return lo;
  double u = std::fmod(x - lo, 2.0 * span);
  if (u < 0) u += 2.0 * span;
  return lo + (u <= span ? u : 2.0 * span - u);
}
}  // namespace

ImageRenderer::ImageRenderer(const geometry::Laboratory& lab, const BedProfile& bed,
                             std::uint64_t seed, std::uint32_t grains, double t0_s,
                             const SegregationTruth* segregation)
    : lab_(lab), bed_(bed), t0_s_(t0_s), segregation_(segregation) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const double dmin = lab.grain_diameter_min_m, dmax = lab.grain_diameter_max_m;
  for (std::uint32_t i = 0; i < grains; ++i) {
    GrainTrack g;
    g.id = static_cast<int>(i);
    // Inverse CDF of dN/dd ~ d^-3 on [dmin, dmax]: d = (dmin^-2 - u (dmin^-2 - dmax^-2))^(-1/2).
    const double u = uni(rng);
    g.diameter_m =
        1.0 / std::sqrt(1.0 / (dmin * dmin) - u * (1.0 / (dmin * dmin) - 1.0 / (dmax * dmax)));
    const double r = 0.5 * g.diameter_m;
    const auto& box = lab.chamber;
    const double x = box.min_B.x() + r + uni(rng) * (box.max_B.x() - box.min_B.x() - 2 * r);
    const double y = box.min_B.y() + r + uni(rng) * (box.max_B.y() - box.min_B.y() - 2 * r);
    const double zlo = std::min(bed.height_m(x, y) + r, box.max_B.z() - r);
    const double z = zlo + uni(rng) * (box.max_B.z() - r - zlo);
    g.p0_B = {x, y, z};
    g.v_B = Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)) * 5e-4;  // lofted, ~0.5 mm/s
    grains_.push_back(g);
  }
}

Eigen::Vector3d ImageRenderer::grain_position_B(const GrainTrack& g, double t_s) const {
  Eigen::Vector3d p = g.p0_B + g.v_B * (t_s - t0_s_);
  if (segregation_) p.z() += segregation_->displacement_m(g.diameter_m, t_s);
  const double r = 0.5 * g.diameter_m;
  const auto& b = lab_.chamber;
  return {fold(p.x(), b.min_B.x() + r, b.max_B.x() - r),
          fold(p.y(), b.min_B.y() + r, b.max_B.y() - r),
          fold(p.z(), b.min_B.z() + r, b.max_B.z() - r)};
}

namespace {
cv::Mat finish_image(cv::Mat img, std::uint64_t noise_seed) {
  cv::GaussianBlur(img, img, cv::Size(0, 0), kBlurSigmaPx);
  cv::Mat noise(img.size(), CV_32F);
  cv::RNG rng(noise_seed);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, kReadNoise);
  img += noise;
  cv::Mat out;
  img.convertTo(out, CV_8U);  // saturating
  return out;
}
}  // namespace

cv::Mat ImageRenderer::render_led(const geometry::Camera& cam, double t_s, std::uint64_t noise_seed,
                                  std::vector<TruthGrain>& truth) const {
  cv::Mat img(cam.height_px, cam.width_px, CV_32F, cv::Scalar(kBackground));
  struct Drawn {
    double depth;
    TruthGrain g;
  };
  std::vector<Drawn> drawn;
  for (const auto& g : grains_) {
    TruthGrain t;
    t.id = g.id;
    t.diameter_m = g.diameter_m;
    t.position_B = grain_position_B(g, t_s);
    const Eigen::Vector3d r_C = cam.to_camera(t.position_B);
    if (r_C.z() < 0.005 || !cam.project(t.position_B, t.pixel)) continue;
    t.radius_px = cam.fx_px * 0.5 * g.diameter_m / r_C.z();
    t.in_view = t.pixel.x() >= 0 && t.pixel.y() >= 0 && t.pixel.x() < cam.width_px &&
                t.pixel.y() < cam.height_px;
    drawn.push_back({r_C.z(), t});
  }
  // Far grains first so near ones occlude them.
  std::sort(drawn.begin(), drawn.end(),
            [](const Drawn& a, const Drawn& b) { return a.depth > b.depth; });
  constexpr int kShift = 4;  // sub-pixel centres (1/16 px)
  for (const auto& d : drawn) {
    // LED falloff with distance (inverse square, normalised at 5 cm), capped.
    const double brightness = std::min(240.0, 160.0 * std::pow(0.05 / d.depth, 2.0) + 60.0);
    const cv::Point c(static_cast<int>(std::lround(d.g.pixel.x() * (1 << kShift))),
                      static_cast<int>(std::lround(d.g.pixel.y() * (1 << kShift))));
    const int radius = std::max(1, static_cast<int>(std::lround(d.g.radius_px * (1 << kShift))));
    if (std::abs(d.g.pixel.x()) < 1e5 && std::abs(d.g.pixel.y()) < 1e5)
      cv::circle(img, c, radius, cv::Scalar(brightness), cv::FILLED, cv::LINE_AA, kShift);
    truth.push_back(d.g);
  }
  return finish_image(img, noise_seed);
}

cv::Mat ImageRenderer::render_laser(const geometry::Camera& cam, const geometry::LaserSheet& laser,
                                    double t_s, std::uint64_t noise_seed,
                                    std::vector<TruthLaserPoint>& truth,
                                    const BedProfile* bed) const {
  const BedProfile& surface = bed ? *bed : bed_;
  cv::Mat img(cam.height_px, cam.width_px, CV_32F, cv::Scalar(kBackground));
  // Horizontal direction within the sheet; points p(s) = offset n + s u, lifted to the surface.
  const Eigen::Vector3d n = laser.normal_B.normalized();
  Eigen::Vector3d u = Eigen::Vector3d::UnitZ().cross(n);
  if (u.norm() < 1e-9) throw std::invalid_argument("laser sheet is horizontal: no bed line");
  u.normalize();
  const auto& box = lab_.chamber;
  std::vector<Eigen::Vector2d> px;
  const int steps = 2000;
  for (int i = 0; i <= steps; ++i) {
    const double s = -0.1 + 0.2 * i / steps;
    Eigen::Vector3d p = n * laser.offset_m + u * s;
    if (p.x() < box.min_B.x() || p.x() > box.max_B.x() || p.y() < box.min_B.y() ||
        p.y() > box.max_B.y())
      continue;
    p.z() = surface.height_m(p.x(), p.y(), t_s);
    Eigen::Vector2d pix;
    if (!cam.project(p, pix)) continue;
    px.push_back(pix);
    if (i % 10 == 0) truth.push_back({p, pix});
  }
  // For each image column crossed by a curve segment, a Gaussian profile across rows.
  for (std::size_t i = 0; i + 1 < px.size(); ++i) {
    const Eigen::Vector2d a = px[i], b = px[i + 1];
    const double lo = std::min(a.x(), b.x()), hi = std::max(a.x(), b.x());
    for (int col = static_cast<int>(std::ceil(lo)); col <= static_cast<int>(std::floor(hi));
         ++col) {
      if (col < 0 || col >= cam.width_px) continue;
      const double f = hi > lo ? (col - a.x()) / (b.x() - a.x()) : 0.0;
      const double v = a.y() + f * (b.y() - a.y());
      const int r0 = std::max(0, static_cast<int>(std::floor(v - 5 * kLaserSigmaPx)));
      const int r1 =
          std::min(cam.height_px - 1, static_cast<int>(std::ceil(v + 5 * kLaserSigmaPx)));
      for (int row = r0; row <= r1; ++row) {
        const double dv = (row - v) / kLaserSigmaPx;
        float& pix = img.at<float>(row, col);
        pix =
            std::max(pix, static_cast<float>(kBackground + kLaserPeak * std::exp(-0.5 * dv * dv)));
      }
    }
  }
  return finish_image(img, noise_seed);
}

std::vector<std::uint8_t> ImageRenderer::encode(const cv::Mat& mono8, std::uint8_t encoding) {
  std::vector<std::uint8_t> out;
  if (encoding == 0) {
    cv::Mat c = mono8.isContinuous() ? mono8 : mono8.clone();
    out.assign(c.data, c.data + c.total());
  } else if (encoding == 1) {
    cv::imencode(".png", mono8, out);
  } else if (encoding == 2) {
    cv::imencode(".jpg", mono8, out, {cv::IMWRITE_JPEG_QUALITY, 90});
  } else {
    throw std::invalid_argument("image encoding " + std::to_string(encoding) + " is not 0, 1 or 2");
  }
  return out;
}

}  // namespace aosat::emulator
