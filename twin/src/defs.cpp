// Validation of the engine definition structs: each failure names the parameter, its value and
// the bound it broke (defs.hpp).
#include <cmath>
#include <sstream>
#include <string>

#include "aosat/twin/defs.hpp"

namespace aosat::twin {
namespace {

[[noreturn]] void fail(const std::string& name, double value, const std::string& bound) {
  std::ostringstream os;
  os.precision(10);
  os << name << " = " << value << " is out of bounds: must be " << bound;
  throw DefError(os.str());
}

void in_open_closed(const std::string& name, double v, double lo, double hi) {
  if (!(v > lo && v <= hi)) {
    std::ostringstream b;
    b << "in (" << lo << ", " << hi << "]";
    fail(name, v, b.str());
  }
}
void positive(const std::string& name, double v) {
  if (!(v > 0.0) || !std::isfinite(v)) fail(name, v, "> 0 and finite");
}
void non_negative(const std::string& name, double v) {
  if (!(v >= 0.0) || !std::isfinite(v)) fail(name, v, ">= 0 and finite");
}
void unit(const std::string& name, const Eigen::Vector3d& v) {
  if (!v.allFinite() || std::abs(v.norm() - 1.0) > 1e-9)
    fail(name + " norm", v.norm(), "1 (a unit vector)");
}

void validate_material(const MaterialDef& m, const std::string& p, bool hertz) {
  positive(p + "density_kg_m3", m.density_kg_m3);
  in_open_closed(p + "e_n", m.e_n, 0.0, 1.0);
  in_open_closed(p + "e_t", m.e_t, 0.0, 1.0);
  non_negative(p + "mu_s", m.mu_s);
  non_negative(p + "mu_r", m.mu_r);
  non_negative(p + "mu_t", m.mu_t);
  in_open_closed(p + "beta", m.beta, 0.0, 1.0);
  non_negative(p + "surface_energy_j_m2", m.surface_energy_j_m2);
  non_negative(p + "k_n_n_per_m", m.k_n_n_per_m);
  if (hertz) {
    positive(p + "youngs_modulus_pa", m.youngs_modulus_pa);
    if (!(m.poisson_ratio > -1.0 && m.poisson_ratio < 0.5))
      fail(p + "poisson_ratio", m.poisson_ratio, "in (-1, 0.5)");
  }
}

}  // namespace

void validate(const EngineDef& def) {
  if (def.materials.empty()) throw DefError("materials: at least one material is needed");
  if (def.materials.size() > 65535)
    fail("materials.size()", double(def.materials.size()), "<= 65535");
  const bool hertz = def.contact.law == NormalLaw::hertz;
  for (std::size_t i = 0; i < def.materials.size(); ++i) {
    validate_material(def.materials[i],
                      "materials[" + std::to_string(i) + "] (" + def.materials[i].name + ").",
                      hertz);
  }
  for (std::size_t i = 0; i < def.pair_overrides.size(); ++i) {
    const auto& o = def.pair_overrides[i];
    const std::string p = "pair_overrides[" + std::to_string(i) + "].";
    if (o.a >= def.materials.size())
      fail(p + "a", o.a, "< materials.size() = " + std::to_string(def.materials.size()));
    if (o.b >= def.materials.size())
      fail(p + "b", o.b, "< materials.size() = " + std::to_string(def.materials.size()));
    if (o.e_n) in_open_closed(p + "e_n", *o.e_n, 0.0, 1.0);
    if (o.e_t) in_open_closed(p + "e_t", *o.e_t, 0.0, 1.0);
    if (o.mu_s) non_negative(p + "mu_s", *o.mu_s);
    if (o.mu_r) non_negative(p + "mu_r", *o.mu_r);
    if (o.mu_t) non_negative(p + "mu_t", *o.mu_t);
    if (o.beta) in_open_closed(p + "beta", *o.beta, 0.0, 1.0);
    if (o.surface_energy_j_m2) non_negative(p + "surface_energy_j_m2", *o.surface_energy_j_m2);
    if (o.k_n_n_per_m) positive(p + "k_n_n_per_m", *o.k_n_n_per_m);
  }
  const auto& c = def.contact;
  positive("contact.k_n_n_per_m", c.k_n_n_per_m);
  non_negative("contact.k_t_over_k_n", c.k_t_over_k_n);
  non_negative("contact.hertz_tangential_damping_ratio", c.hertz_tangential_damping_ratio);
  positive("contact.stiffness_scale", c.stiffness_scale);
  if (!(c.dt_factor >= ContactModelDef::min_dt_factor) || !std::isfinite(c.dt_factor)) {
    fail("contact.dt_factor", c.dt_factor,
         ">= " + std::to_string(ContactModelDef::min_dt_factor) + " (steps per contact time)");
  }
  non_negative("contact.dt_s", c.dt_s);
  positive("contact.hertz_reference_speed_m_s", c.hertz_reference_speed_m_s);
  def.spin.validate();
  if (!def.uniform_acceleration_B_m_s2.allFinite())
    throw DefError("uniform_acceleration_B_m_s2 must be finite");
  for (std::size_t i = 0; i < def.planes.size(); ++i) {
    const auto& w = def.planes[i];
    const std::string p = "planes[" + std::to_string(i) + "] (" + w.name + ").";
    unit(p + "normal_B", w.normal_B);
    if (!w.point_B.allFinite()) throw DefError(p + "point_B is not finite");
    if (w.material >= def.materials.size()) fail(p + "material", w.material, "< materials.size()");
    if (!(w.open_at_s >= 0.0)) fail(p + "open_at_s", w.open_at_s, ">= 0 (infinity: never opens)");
  }
  if (def.plate.enabled) {
    const auto& pl = def.plate;
    unit("plate.direction_B", pl.direction_B);
    positive("plate.radius_m", pl.radius_m);
    if (pl.material >= def.materials.size())
      fail("plate.material", pl.material, "< materials.size()");
    if (pl.t_s.empty() || pl.t_s.size() != pl.extension_m.size()) {
      throw DefError("plate: t_s and extension_m must be non-empty and of equal length (" +
                     std::to_string(pl.t_s.size()) + " vs " +
                     std::to_string(pl.extension_m.size()) + ")");
    }
    for (std::size_t k = 1; k < pl.t_s.size(); ++k) {
      if (!(pl.t_s[k] > pl.t_s[k - 1]))
        fail("plate.t_s[" + std::to_string(k) + "]", pl.t_s[k],
             "> plate.t_s[" + std::to_string(k - 1) + "]");
    }
  }
  for (std::size_t i = 0; i < def.vibrators.size(); ++i) {
    const auto& v = def.vibrators[i];
    const std::string p = "vibrators[" + std::to_string(i) + "].";
    if (v.plane_wall < 0 || std::size_t(v.plane_wall) >= def.planes.size())
      fail(p + "plane_wall", v.plane_wall, "a valid index into planes");
    positive(p + "size_m", v.size_m);
    for (std::size_t k = 0; k < v.commands.size(); ++k) {
      const auto& cmd = v.commands[k];
      const std::string q = p + "commands[" + std::to_string(k) + "].";
      if (k > 0 && cmd.t_s < v.commands[k - 1].t_s)
        fail(q + "t_s", cmd.t_s, ">= the previous command's t_s");
      non_negative(q + "freq_hz", cmd.freq_hz);
      non_negative(q + "amplitude_m", cmd.amplitude_m);
    }
  }
  for (std::size_t i = 0; i < def.taxels.size(); ++i) {
    const auto& t = def.taxels[i];
    const std::string p = "taxels[" + std::to_string(i) + "].";
    if (t.plane_wall < 0 || std::size_t(t.plane_wall) >= def.planes.size())
      fail(p + "plane_wall", t.plane_wall, "a valid index into planes");
    positive(p + "size_m", t.size_m);
    unit(p + "normal_B", t.normal_B);
  }
  for (std::size_t i = 0; i < def.gas_jets.size(); ++i) {
    const auto& g = def.gas_jets[i];
    const std::string p = "gas_jets[" + std::to_string(i) + "].";
    non_negative(p + "open_s", g.open_s);
    unit(p + "direction_B", g.direction_B);
    if (!(g.half_angle_rad > 0.0 && g.half_angle_rad < 1.5707963267948966))
      fail(p + "half_angle_rad", g.half_angle_rad, "in (0, pi/2)");
    non_negative(p + "pressure_pa", g.pressure_pa);
    positive(p + "decay_time_s", g.decay_time_s);
    positive(p + "length_scale_m", g.length_scale_m);
  }
  for (std::size_t i = 0; i < def.beads.size(); ++i) {
    const auto& b = def.beads[i];
    const std::string p = "beads[" + std::to_string(i) + "].";
    non_negative(p + "t_s", b.t_s);
    if (!b.muzzle_B.allFinite()) throw DefError(p + "muzzle_B is not finite");
    if (!b.velocity_B.allFinite()) throw DefError(p + "velocity_B is not finite");
    positive(p + "radius_m", b.radius_m);
    positive(p + "density_kg_m3", b.density_kg_m3);
    if (b.material >= def.materials.size()) fail(p + "material", b.material, "< materials.size()");
  }
  if (def.active_region.enabled &&
      !(def.active_region.max_B.array() > def.active_region.min_B.array()).all()) {
    throw DefError("active_region: max_B must exceed min_B on every axis");
  }
  positive("skin_over_min_radius", def.skin_over_min_radius);
  if (def.sleep.enabled) {
    const SleepDef& sl = def.sleep;
    non_negative("sleep.speed_m_s", sl.speed_m_s);
    positive("sleep.acceleration_m_s2", sl.acceleration_m_s2);
    positive("sleep.wake_acceleration_m_s2", sl.wake_acceleration_m_s2);
    // Hysteresis: a grain that has just fallen asleep must not wake on the same forces.
    if (!(sl.wake_acceleration_m_s2 > sl.acceleration_m_s2))
      fail("sleep.wake_acceleration_m_s2", sl.wake_acceleration_m_s2,
           "> sleep.acceleration_m_s2 = " + std::to_string(sl.acceleration_m_s2));
    non_negative("sleep.after_s", sl.after_s);
    positive("sleep.field_change_m_s2", sl.field_change_m_s2);
  }
  if (def.threads < 0) fail("threads", def.threads, ">= 0 (0 = OpenMP default)");
  non_negative("min_radius_m", def.min_radius_m);
  non_negative("max_radius_m", def.max_radius_m);
  if (def.min_radius_m > 0.0 && def.max_radius_m < def.min_radius_m)
    fail("max_radius_m", def.max_radius_m, ">= min_radius_m");
}

}  // namespace aosat::twin
