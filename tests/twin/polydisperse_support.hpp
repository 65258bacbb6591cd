// Random polydisperse grain sets for the core tests: radii with dN/dr ~ r^-3 between r_min and
// 10 r_min (the regolith law of ICD section 5), uniformly placed in a box (overlaps allowed).
#pragma once

#include <random>
#include <vector>

#include "aosat/twin/engine.hpp"

namespace aosat::twin::test {

inline std::vector<GrainDef> polydisperse(std::size_t n, double r_min, const Eigen::Vector3d& lo,
                                          const Eigen::Vector3d& hi, unsigned seed,
                                          double speed = 0.0) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> g(0.0, 1.0);
  const double r_max = 10.0 * r_min;
  std::vector<GrainDef> out;
  out.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    // Inverse CDF of p(r) ~ r^-3 on [r_min, r_max].
    const double a = 1.0 / (r_min * r_min), b = 1.0 / (r_max * r_max);
    const double r = 1.0 / std::sqrt(a - u(rng) * (a - b));
    GrainDef d;
    d.radius_m = r;
    for (int k = 0; k < 3; ++k) d.position_B[k] = lo[k] + r + u(rng) * (hi[k] - lo[k] - 2 * r);
    d.velocity_B = speed * Eigen::Vector3d(g(rng), g(rng), g(rng));
    out.push_back(d);
  }
  return out;
}

}  // namespace aosat::twin::test
