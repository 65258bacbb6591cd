// Overlap and inertial-number limits of a scene (stability_limits.hpp).
#include "aosat/twin/stability_limits.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <set>

#include "aosat/twin/contact_kernels.hpp"

namespace aosat::twin {

std::string OverlapEstimate::message() const {
  char text[512];
  std::snprintf(text, sizeof text,
                "contact overlap %.3g %% of the radius of a %.4g mm %s grain (%s) is above the "
                "limit %.3g %%: raise the stiffness (k_n, Young's modulus or stiffness_scale)",
                100.0 * fraction, 1e3 * radius_m, material.c_str(), cause.c_str(), 100.0 * limit);
  return text;
}

OverlapEstimate estimate_largest_overlap(const Engine& engine, const ContactLoads& loads,
                                         double limit) {
  const EngineDef& def = engine.def();
  const std::size_t n_mat = def.materials.size();
  // The largest grain of each material (mass, radius).
  std::vector<double> r_big(n_mat, 0.0), m_big(n_mat, 0.0);
  for (std::size_t g = 0; g < engine.grain_count(); ++g) {
    if (engine.states()[g] == GrainState::removed) continue;
    const MaterialId a = engine.materials()[g];
    if (engine.radii_m()[g] > r_big[a]) {
      r_big[a] = engine.radii_m()[g];
      m_big[a] = engine.masses_kg()[g];
    }
  }
  for (const BeadShotDef& b : def.beads)
    if (b.radius_m > r_big[b.material]) {
      r_big[b.material] = b.radius_m;
      m_big[b.material] = b.density_kg_m3 * 4.0 / 3.0 * std::numbers::pi * std::pow(b.radius_m, 3);
    }
  std::set<MaterialId> surfaces;
  for (const PlaneWallDef& p : def.planes) surfaces.insert(p.material);
  if (def.plate.enabled) surfaces.insert(def.plate.material);
  const bool hertz = def.contact.law == NormalLaw::hertz;
  OverlapEstimate worst;
  worst.limit = limit;
  char cause[160];
  for (std::size_t a = 0; a < n_mat; ++a) {
    if (!(r_big[a] > 0.0)) continue;
    std::set<MaterialId> partners = surfaces;
    partners.insert(MaterialId(a));
    const double r = r_big[a], m = m_big[a];
    const double rho = m / (4.0 / 3.0 * std::numbers::pi * r * r * r);
    for (const MaterialId b : partners) {
      const PairParameters pp = engine.pair_parameters(MaterialId(a), b);
      const double k_h = kernels::hertz_stiffness(pp.e_star_pa, r);
      const auto consider = [&](double overlap, const char* what) {
        if (!(overlap / r > worst.fraction)) return;
        worst.fraction = overlap / r;
        worst.radius_m = r;
        worst.material = def.materials[a].name;
        worst.cause = what;
      };
      const double v = loads.impact_speed_m_s;
      if (v > 0.0) {
        const double d =
            hertz ? std::pow(1.25 * m * v * v / k_h, 0.4) : v * std::sqrt(m / pp.k_n_n_per_m);
        std::snprintf(cause, sizeof cause, "impact at %.3g m/s on %s", v,
                      def.materials[b].name.c_str());
        consider(d, cause);
      }
      const double load_n = rho * loads.field_m_s2 * loads.bed_height_m * std::numbers::pi * r * r;
      if (load_n > 0.0) {
        const double d = hertz ? std::pow(load_n / k_h, 2.0 / 3.0) : load_n / pp.k_n_n_per_m;
        std::snprintf(cause, sizeof cause, "lithostatic load of %.3g m of grains at %.3g m/s^2",
                      loads.bed_height_m, loads.field_m_s2);
        consider(d, cause);
      }
    }
  }
  return worst;
}

ContactLoads scene_contact_loads(const Engine& engine) {
  const EngineDef& def = engine.def();
  ContactLoads l;
  // The largest spin over the series (piecewise linear: its samples bound it).
  double omega2 = 0.0;
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
  for (const Eigen::Vector3d& w : def.spin.omega_BN_B_rad_s)
    if (w.squaredNorm() > omega2) {
      omega2 = w.squaredNorm();
      axis = w.normalized();
    }
  double r_axis = 0.0;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (std::size_t g = 0; g < engine.grain_count(); ++g) {
    if (engine.states()[g] == GrainState::removed) continue;
    const Eigen::Vector3d& x = engine.positions_B()[g];
    r_axis = std::max(r_axis, (x - x.dot(axis) * axis).norm());
    lo = lo.cwiseMin(x);
    hi = hi.cwiseMax(x);
  }
  const Eigen::Vector3d& g_uniform = def.uniform_acceleration_B_m_s2;
  l.field_m_s2 = omega2 * r_axis + g_uniform.norm();
  if (engine.grain_count() > 0) {
    // Extent along the field: the uniform field's direction, else the spin's radial one (the
    // chamber's floor is the far side from the axis; the extent across the axis bounds it).
    const Eigen::Vector3d ext = hi - lo;
    l.bed_height_m = g_uniform.squaredNorm() > 0.0 ? std::abs(ext.dot(g_uniform.normalized()))
                                                   : (ext - ext.dot(axis) * axis).norm();
  }
  l.impact_speed_m_s = std::sqrt(2.0 * l.field_m_s2 * l.bed_height_m);
  for (const BeadShotDef& b : def.beads)
    l.impact_speed_m_s = std::max(l.impact_speed_m_s, b.velocity_B.norm());
  if (def.plate.enabled)
    for (std::size_t k = 1; k < def.plate.t_s.size(); ++k)
      l.impact_speed_m_s = std::max(
          l.impact_speed_m_s, std::abs(def.plate.extension_m[k] - def.plate.extension_m[k - 1]) /
                                  (def.plate.t_s[k] - def.plate.t_s[k - 1]));
  return l;
}

void require_overlap_within(const Engine& engine, const ContactLoads& loads, double limit) {
  const OverlapEstimate e = estimate_largest_overlap(engine, loads, limit);
  if (e.exceeded()) throw DefError(e.message());
}

double inertial_number(double shear_rate_1_s, double diameter_m, double pressure_pa,
                       double density_kg_m3) {
  if (!(pressure_pa > 0.0) || !(density_kg_m3 > 0.0))
    return shear_rate_1_s > 0.0 ? std::numeric_limits<double>::infinity() : 0.0;
  return std::abs(shear_rate_1_s) * diameter_m / std::sqrt(pressure_pa / density_kg_m3);
}

}  // namespace aosat::twin
