// Private: synthetic camera images (ICD 4-5). LED images: grains of the 1-10 mm d^-3 distribution
// at known 3D positions, projected with the geometry's pinhole model, drawn as blurred discs
// with sensor noise. Laser images: the laser sheet's intersection with the bed surface, drawn as
// a thin Gaussian line. Encodings raw mono8, PNG and JPEG (OpenCV imencode).
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "aosat/emulator/truth.hpp"
#include "aosat/geometry/geometry.hpp"

namespace aosat::emulator {

struct GrainTrack {
  int id = 0;
  double diameter_m = 0.0;
  Eigen::Vector3d p0_B = Eigen::Vector3d::Zero();  // at t = t0
  Eigen::Vector3d v_B = Eigen::Vector3d::Zero();   // slow drift of lofted grains, m/s
};

class ImageRenderer {
 public:
  // segregation: the vertical size-segregation drift of a vibration pass (truth.hpp), or null.
  ImageRenderer(const geometry::Laboratory& lab, const BedProfile& bed, std::uint64_t seed,
                std::uint32_t grains, double t0_s, const SegregationTruth* segregation = nullptr);

  // Grain centre at t: constant drift plus the segregation drift, reflected at the chamber walls
  // (elastic), in B.
  Eigen::Vector3d grain_position_B(const GrainTrack& g, double t_s) const;
  const std::vector<GrainTrack>& grains() const { return grains_; }

  cv::Mat render_led(const geometry::Camera& cam, double t_s, std::uint64_t noise_seed,
                     std::vector<TruthGrain>& truth) const;
  // The bed as it is at t_s (craters made by then included), or `bed` instead where given (a
  // twin-driven pass: the twin's surface).
  cv::Mat render_laser(const geometry::Camera& cam, const geometry::LaserSheet& laser, double t_s,
                       std::uint64_t noise_seed, std::vector<TruthLaserPoint>& truth,
                       const BedProfile* bed = nullptr) const;
  // 0 raw mono8 row-major, 1 PNG, 2 JPEG (quality 90).
  static std::vector<std::uint8_t> encode(const cv::Mat& mono8, std::uint8_t encoding);

 private:
  const geometry::Laboratory& lab_;
  const BedProfile& bed_;
  std::vector<GrainTrack> grains_;
  double t0_s_;
  const SegregationTruth* segregation_;
};

}  // namespace aosat::emulator
