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
// Spreads the low 21 bits of v so that one zero bit follows each (for a 2-D Morton key).
std::uint64_t spread_bits_2d(std::uint64_t v) {
  v &= 0x1FFFFF;
  v = (v | v << 16) & 0x0000FFFF0000FFFFull;
  v = (v | v << 8) & 0x00FF00FF00FF00FFull;
  v = (v | v << 4) & 0x0F0F0F0F0F0F0F0Full;
  v = (v | v << 2) & 0x3333333333333333ull;
  v = (v | v << 1) & 0x5555555555555555ull;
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
  Eigen::Vector3d hi = -lo;
  for (const auto& r : position_B_m) {
    lo = lo.cwiseMin(r);
    hi = hi.cwiseMax(r);
  }
  // Slabs one cell thick across the longest extent, in order; within a slab, Z-order of the
  // other two cell coordinates. The engine's threads take contiguous blocks of grains, so their
  // blocks meet on a slab face (a plane across the narrowest section) instead of a 3-D Z-order
  // curve's staircase: on the bed20k bench scene a quarter to two fifths fewer pairs cross
  // between two threads' blocks and a third to a half fewer grains sit on the boundary
  // (docs/twin_physics.md, "Neighbour search and parallelism"); 1-thread speed is unchanged (a
  // grain's neighbours are in its slab or the next, a few hundred grains away in memory).
  int slab_axis = 0;
  for (int a = 1; a < 3; ++a)
    if (hi[a] - lo[a] > hi[slab_axis] - lo[slab_axis]) slab_axis = a;
  const int u = slab_axis == 0 ? 1 : 0, w = slab_axis == 2 ? 1 : 2;
  const auto cell_of = [&](const Eigen::Vector3d& p, int a) {
    const double c = std::floor((p[a] - lo[a]) / cell_m);
    return std::uint64_t(std::clamp(c, 0.0, double(0x1FFFFF)));
  };
  std::vector<std::uint64_t> key(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d& p = position_B_m[i];
    key[i] = cell_of(p, slab_axis) << 42 | spread_bits_2d(cell_of(p, u)) |
             spread_bits_2d(cell_of(p, w)) << 1;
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
