#include "aosat/twin/grain_sample.hpp"

#include <limits>
#include <numbers>

namespace aosat::twin {

void GrainSample::reserve(std::size_t n) {
  id.reserve(n);
  material.reserve(n);
  radius_m.reserve(n);
  density_kg_m3.reserve(n);
  position_B_m.reserve(n);
  velocity_B_m_s.reserve(n);
  omega_B_rad_s.reserve(n);
}

void GrainSample::push(std::int64_t grain_id, int material_id, double radius, double density,
                       const Eigen::Vector3d& r_B, const Eigen::Vector3d& v_B,
                       const Eigen::Vector3d& w_B) {
  id.push_back(grain_id);
  material.push_back(material_id);
  radius_m.push_back(radius);
  density_kg_m3.push_back(density);
  position_B_m.push_back(r_B);
  velocity_B_m_s.push_back(v_B);
  omega_B_rad_s.push_back(w_B);
}

double GrainSample::mass_kg(std::size_t i) const {
  const double r = radius_m[i];
  return density_kg_m3[i] * 4.0 / 3.0 * std::numbers::pi * r * r * r;
}

double GrainSample::total_mass_kg() const {
  double m = 0;
  for (std::size_t i = 0; i < size(); ++i) m += mass_kg(i);
  return m;
}

double GrainSample::solid_volume_m3() const {
  double v = 0;
  for (double r : radius_m) v += 4.0 / 3.0 * std::numbers::pi * r * r * r;
  return v;
}

Eigen::Vector3d GrainSample::lower_B_m() const {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  for (std::size_t i = 0; i < size(); ++i)
    lo = lo.cwiseMin(position_B_m[i] - Eigen::Vector3d::Constant(radius_m[i]));
  return lo;
}

Eigen::Vector3d GrainSample::upper_B_m() const {
  Eigen::Vector3d hi = Eigen::Vector3d::Constant(-std::numeric_limits<double>::infinity());
  for (std::size_t i = 0; i < size(); ++i)
    hi = hi.cwiseMax(position_B_m[i] + Eigen::Vector3d::Constant(radius_m[i]));
  return hi;
}

void GrainSample::translate(const Eigen::Vector3d& offset_B_m) {
  for (auto& r : position_B_m) r += offset_B_m;
}

}  // namespace aosat::twin
