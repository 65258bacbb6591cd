// Hertz damping calibration: the dimensionless damped Hertz collision and its inversion for the
// damping factor that gives a requested restitution (contact_kernels.hpp, docs/twin_physics.md).
// Written here because no installed library offers it; it is a 1-D ODE solved once per pair.
#include <cmath>
#include <map>
#include <mutex>
#include <stdexcept>

#include "aosat/twin/contact_kernels.hpp"

namespace aosat::twin::kernels {
namespace {

// y'' = -y^1.5 - alpha y^0.25 y'
inline double accel(double y, double v, double alpha) {
  if (y <= 0.0) return 0.0;
  const double s = std::sqrt(y);
  return -y * s - alpha * std::sqrt(s) * v;
}

}  // namespace

HertzCollision hertz_dimensionless_collision(double alpha) {
  // RK4 with a fixed step; the collision lasts ~3.2 (elastic) to ~10 (strongly damped) units.
  const double h = 2.0e-4;
  double y = 0.0, v = 1.0, t = 0.0;
  for (int i = 0; i < 1000000; ++i) {
    const double k1y = v, k1v = accel(y, v, alpha);
    const double k2y = v + 0.5 * h * k1v, k2v = accel(y + 0.5 * h * k1y, v + 0.5 * h * k1v, alpha);
    const double k3y = v + 0.5 * h * k2v, k3v = accel(y + 0.5 * h * k2y, v + 0.5 * h * k2v, alpha);
    const double k4y = v + h * k3v, k4v = accel(y + h * k3y, v + h * k3v, alpha);
    const double yn = y + h / 6.0 * (k1y + 2 * k2y + 2 * k3y + k4y);
    const double vn = v + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v);
    if (i > 0 && yn <= 0.0) {
      const double f = y / (y - yn);  // linear interpolation of the zero crossing
      return HertzCollision{-(v + f * (vn - v)), t + f * h};
    }
    if (vn <= 0.0 && yn <= 1e-300) {
      return HertzCollision{0.0, t + h};  // overdamped: never comes back out
    }
    y = yn;
    v = vn;
    t += h;
  }
  return HertzCollision{0.0, t};
}

double hertz_alpha_for_restitution(double e) {
  if (!(e > 0.0 && e <= 1.0))
    throw std::invalid_argument("hertz_alpha_for_restitution: e must be in (0, 1]");
  if (e == 1.0) return 0.0;
  static std::mutex mutex;
  static std::map<double, double> cache;
  {
    std::lock_guard lock(mutex);
    if (auto it = cache.find(e); it != cache.end()) return it->second;
  }
  double lo = 0.0, hi = 1.0;
  while (hertz_dimensionless_collision(hi).restitution > e && hi < 1e3) hi *= 2.0;
  for (int it = 0; it < 48; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (hertz_dimensionless_collision(mid).restitution > e)
      lo = mid;
    else
      hi = mid;
  }
  const double alpha = 0.5 * (lo + hi);
  std::lock_guard lock(mutex);
  cache[e] = alpha;
  return alpha;
}

}  // namespace aosat::twin::kernels
