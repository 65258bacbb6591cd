#include "aosat/twin/grain_sample.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <numeric>
#include <stdexcept>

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

namespace {
// Spreads the low 21 bits of v so that two zero bits follow each (for a 3-D Morton key).
std::uint64_t spread_bits(std::uint64_t v) {
  v &= 0x1FFFFF;
  v = (v | v << 32) & 0x1F00000000FFFFull;
  v = (v | v << 16) & 0x1F0000FF0000FFull;
  v = (v | v << 8) & 0x100F00F00F00F00Full;
  v = (v | v << 4) & 0x10C30C30C30C30C3ull;
  v = (v | v << 2) & 0x1249249249249249ull;
  return v;
}

template <class T>
void permute(std::vector<T>& a, const std::vector<std::size_t>& order) {
  std::vector<T> out;
  out.reserve(a.size());
  for (std::size_t k : order) out.push_back(a[k]);
  a = std::move(out);
}
}  // namespace

void GrainSample::sort_spatially(double cell_m) {
  if (!(cell_m > 0.0) || !std::isfinite(cell_m))
    throw std::invalid_argument("sort_spatially: cell_m = " + std::to_string(cell_m) +
                                " must be positive");
  const std::size_t n = size();
  if (n < 2) return;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  for (const auto& r : position_B_m) lo = lo.cwiseMin(r);
  std::vector<std::uint64_t> key(n);
  for (std::size_t i = 0; i < n; ++i) {
    std::uint64_t k = 0;
    for (int a = 0; a < 3; ++a) {
      const double c = std::floor((position_B_m[i][a] - lo[a]) / cell_m);
      const auto ci = std::uint64_t(std::clamp(c, 0.0, double(0x1FFFFF)));
      k |= spread_bits(ci) << a;
    }
    key[i] = k;
  }
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return key[a] < key[b]; });
  permute(id, order);
  permute(material, order);
  permute(radius_m, order);
  permute(density_kg_m3, order);
  permute(position_B_m, order);
  permute(velocity_B_m_s, order);
  permute(omega_B_rad_s, order);
}

}  // namespace aosat::twin
