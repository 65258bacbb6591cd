// Tabulated experiment physics (pass_emulator.hpp ExperimentPhysics): lookups and checks.
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "aosat/emulator/pass_emulator.hpp"

namespace aosat::emulator {
namespace {

double lookup(const std::vector<double>& t, const std::vector<double>& y, double at) {
  if (at <= t.front()) return y.front();
  if (at >= t.back()) return y.back();
  const std::size_t k = std::size_t(std::upper_bound(t.begin(), t.end(), at) - t.begin());
  const double w = (at - t[k - 1]) / (t[k] - t[k - 1]);
  return y[k - 1] + w * (y[k] - y[k - 1]);
}

}  // namespace

double ExperimentPhysics::plate_force_at(double t) const {
  return lookup(t_s, plate_force_n, t);
}

double ExperimentPhysics::bed_height_at(double t) const {
  return lookup(t_s, bed_height_m, t);
}

void ExperimentPhysics::validate() const {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("PassConfig.experiment_physics." + what);
  };
  if (t_s.size() < 2) fail("t_s must hold at least two samples");
  if (plate_force_n.size() != t_s.size()) fail("plate_force_n must have one value per t_s");
  if (bed_height_m.size() != t_s.size()) fail("bed_height_m must have one value per t_s");
  for (std::size_t i = 0; i < t_s.size(); ++i) {
    if (!std::isfinite(t_s[i]) || (i > 0 && !(t_s[i] > t_s[i - 1])))
      fail("t_s must be finite and strictly ascending (sample " + std::to_string(i) + ")");
    if (!std::isfinite(plate_force_n[i]) || !std::isfinite(bed_height_m[i]))
      fail("plate_force_n and bed_height_m must be finite (sample " + std::to_string(i) + ")");
  }
}

}  // namespace aosat::emulator
