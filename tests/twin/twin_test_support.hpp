// Small helpers shared by the twin core tests: two-grain collisions measured with interpolated
// contact start / end times.
#pragma once

#include <cmath>

#include "aosat/twin/engine.hpp"

namespace aosat::twin::test {

struct CollisionResult {
  double restitution = 0;  // separation speed / approach speed (normal)
  double duration_s = 0;   // overlap > 0, start and end interpolated linearly between steps
  double max_overlap_m = 0;
};

// Grains 0 and 1 approach along x; runs until they separate (or max_steps).
inline CollisionResult measure_head_on(Engine& e, double approach_speed, int max_steps = 1000000) {
  CollisionResult out;
  auto overlap = [&] {
    const auto& x = e.positions_B();
    return e.radii_m()[0] + e.radii_m()[1] - (x[1] - x[0]).norm();
  };
  double prev = overlap();
  double t_prev = e.time_s();
  double t_start = -1, t_end = -1;
  for (int k = 0; k < max_steps; ++k) {
    e.step();
    const double now = overlap();
    const double t = e.time_s();
    out.max_overlap_m = std::max(out.max_overlap_m, now);
    if (prev <= 0 && now > 0 && t_start < 0)
      t_start = t_prev + (t - t_prev) * (-prev) / (now - prev);
    if (prev > 0 && now <= 0 && t_start >= 0) {
      t_end = t_prev + (t - t_prev) * prev / (prev - now);
      break;
    }
    prev = now;
    t_prev = t;
  }
  const auto& v = e.velocities_B();
  const Eigen::Vector3d n = (e.positions_B()[1] - e.positions_B()[0]).normalized();
  out.restitution = (v[1] - v[0]).dot(n) / approach_speed;
  out.duration_s = t_end - t_start;
  return out;
}

}  // namespace aosat::twin::test
