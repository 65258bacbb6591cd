// Restitution error of the engine's time step, measured by simulating head-on collisions with
// the engine itself (time_step_check.hpp).
#include "aosat/twin/time_step_check.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <set>

namespace aosat::twin {
namespace {

struct Lightest {
  double mass_kg = std::numeric_limits<double>::infinity();
  double radius_m = 0.0;
  bool present() const { return mass_kg < std::numeric_limits<double>::infinity(); }
  double density_kg_m3() const {
    return mass_kg / (4.0 / 3.0 * std::numbers::pi * radius_m * radius_m * radius_m);
  }
};

// The lightest grain of each material, as the engine sizes its time step (engine.cpp
// fix_time_step: the grains present, or min_radius_m when there are none).
std::vector<Lightest> lightest_grains(const Engine& e) {
  const EngineDef& def = e.def();
  std::vector<Lightest> out(def.materials.size());
  for (std::size_t g = 0; g < e.grain_count(); ++g) {
    if (e.states()[g] == GrainState::removed) continue;
    Lightest& l = out[e.materials()[g]];
    if (e.masses_kg()[g] < l.mass_kg) l = {e.masses_kg()[g], e.radii_m()[g]};
  }
  const bool any =
      std::any_of(out.begin(), out.end(), [](const Lightest& l) { return l.present(); });
  if (!any) {
    if (!(def.min_radius_m > 0.0))
      throw DefError("time-step check: no grains and EngineDef::min_radius_m = 0");
    for (std::size_t a = 0; a < out.size(); ++a) {
      const double r = def.min_radius_m;
      out[a] = {def.materials[a].density_kg_m3 * 4.0 / 3.0 * std::numbers::pi * r * r * r, r};
    }
  }
  return out;
}

// The engine's contact model without what a head-on normal impact does not see, at a fixed dt.
EngineDef probe_def(const EngineDef& def, double dt_s) {
  EngineDef p;
  p.materials = def.materials;
  p.pair_overrides = def.pair_overrides;
  p.contact = def.contact;
  p.contact.dt_s = dt_s;
  p.contact.cohesion = false;  // e_n is the restitution of the law without adhesion
  p.threads = 1;
  return p;
}

// Head-on impact of grain 0 on grain 1 (or on the plane z = 0 when wall), approach speed v0
// along the line of centres; runs the engine until the contact has ended and no force acts.
struct Impact {
  double restitution = 0, duration_s = 0;
  std::uint64_t steps = 0;
};
Impact simulate(Engine& e, double v0, bool wall, double dt) {
  const auto gap = [&] {
    const auto& x = e.positions_B();
    const auto& r = e.radii_m();
    return wall ? x[0].z() - r[0] : (x[1] - x[0]).norm() - r[0] - r[1];
  };
  const auto closing_speed = [&] {
    const auto& v = e.velocities_B();
    return wall ? -v[0].z() : (v[0] - v[1]).x();
  };
  // Long enough for any allowed law: a contact lasts some t_c and the probe starts 2 dt away.
  const std::uint64_t max_steps = std::uint64_t(std::ceil(200.0 * e.contact_time_s() / dt)) + 1000;
  Impact out;
  double prev = gap(), t_prev = e.time_s(), t_start = -1.0, t_end = -1.0;
  int quiet = 0;
  while (out.steps < max_steps) {
    e.step();
    ++out.steps;
    const double now = gap(), t = e.time_s();
    if (prev > 0.0 && now <= 0.0 && t_start < 0.0)
      t_start = t_prev + (t - t_prev) * prev / (prev - now);
    if (prev < 0.0 && now >= 0.0 && t_start >= 0.0 && t_end < 0.0)
      t_end = t_prev + (t - t_prev) * (-prev) / (now - prev);
    prev = now;
    t_prev = t;
    // Done once apart and force-free for two steps (the dashpot share of a contact reaches half
    // a step past its end).
    quiet = (t_end >= 0.0 && e.contact_forces_B()[0].squaredNorm() == 0.0) ? quiet + 1 : 0;
    if (quiet >= 2) break;
  }
  out.restitution = -closing_speed() / v0;
  out.duration_s = (t_start >= 0.0 && t_end >= 0.0) ? t_end - t_start : 0.0;
  return out;
}

RestitutionCheck probe(const Engine& parent, MaterialId a, const Lightest& la, MaterialId b,
                       const Lightest* lb, bool wall) {
  const EngineDef& def = parent.def();
  const double dt = parent.dt_s();
  EngineDef pd = probe_def(def, dt);
  if (wall) pd.planes.push_back(PlaneWallDef{"probe wall", {0, 0, 0}, {0, 0, 1}, b});
  Engine e(pd);
  // Impact speed: the Hertz law's contact time is that at hertz_reference_speed_m_s (the speed
  // the time step was sized for); the linear law's restitution does not depend on the speed, so
  // it is set for a peak overlap of 1e-3 of the smaller radius.
  const double r_min = wall ? la.radius_m : std::min(la.radius_m, lb->radius_m);
  double v0 = def.contact.hertz_reference_speed_m_s;
  if (def.contact.law == NormalLaw::linear) {
    const double m_red = wall ? la.mass_kg : la.mass_kg * lb->mass_kg / (la.mass_kg + lb->mass_kg);
    const double k = parent.pair_parameters(a, b).k_n_n_per_m;
    v0 = 1e-3 * r_min * std::sqrt(k / m_red);  // peak overlap v0 sqrt(m_red / k)
  }
  const double approach = 2.0 * v0 * dt;  // contact within the third step
  if (wall) {
    e.add_grain({{0, 0, la.radius_m + approach},
                 {0, 0, -v0},
                 {0, 0, 0},
                 la.radius_m,
                 a,
                 la.density_kg_m3()});
  } else {
    // Zero total momentum: the pair's centre of mass stays put.
    const double share_a = lb->mass_kg / (la.mass_kg + lb->mass_kg);
    e.add_grain({{-la.radius_m - 0.5 * approach, 0, 0},
                 {v0 * share_a, 0, 0},
                 {0, 0, 0},
                 la.radius_m,
                 a,
                 la.density_kg_m3()});
    e.add_grain({{lb->radius_m + 0.5 * approach, 0, 0},
                 {-v0 * (1.0 - share_a), 0, 0},
                 {0, 0, 0},
                 lb->radius_m,
                 b,
                 lb->density_kg_m3()});
  }
  const Impact imp = simulate(e, v0, wall, dt);
  RestitutionCheck c;
  c.a = a;
  c.b = b;
  c.wall = wall;
  c.name = def.materials[a].name + "-" +
           (wall ? "wall(" + def.materials[b].name + ")" : def.materials[b].name);
  c.target_e_n = parent.pair_parameters(a, b).e_n;
  c.measured_e_n = imp.restitution;
  c.relative_error = (imp.restitution - c.target_e_n) / c.target_e_n;
  c.impact_speed_m_s = v0;
  c.contact_duration_s = imp.duration_s;
  c.steps_per_contact = imp.duration_s / dt;
  c.steps = imp.steps;
  return c;
}

}  // namespace

bool TimeStepReport::warn() const {
  return !pairs.empty() && std::abs(worst_pair().relative_error) > kRestitutionWarnRelative;
}

std::string TimeStepReport::summary() const {
  std::string s;
  char line[512];
  std::snprintf(line, sizeof line,
                "time step %.6g s = t_c / %.4g (t_c %.6g s); head-on restitution at this step:\n",
                dt_s, dt_factor, contact_time_s);
  s += line;
  for (const RestitutionCheck& c : pairs) {
    std::snprintf(line, sizeof line,
                  "  %-32s e_n %.4f, simulated %.4f (%+.2f %%), %.1f steps per contact\n",
                  c.name.c_str(), c.target_e_n, c.measured_e_n, 100.0 * c.relative_error,
                  c.steps_per_contact);
    s += line;
  }
  if (warn()) {
    const RestitutionCheck& w = worst_pair();
    std::snprintf(line, sizeof line,
                  "warning: the time step misses the restitution of %s by %+.2f %% (above "
                  "%.0f %%): raise [contact] dt_factor (now %.4g) or lower dt_s\n",
                  w.name.c_str(), 100.0 * w.relative_error, 100.0 * kRestitutionWarnRelative,
                  dt_factor);
    s += line;
  }
  return s;
}

TimeStepReport check_time_step_restitution(const Engine& engine) {
  TimeStepReport rep;
  rep.dt_s = engine.dt_s();
  rep.contact_time_s = engine.contact_time_s();
  rep.dt_factor = rep.contact_time_s / rep.dt_s;
  const std::vector<Lightest> light = lightest_grains(engine);
  const EngineDef& def = engine.def();
  std::set<MaterialId> wall_materials;
  for (const PlaneWallDef& p : def.planes) wall_materials.insert(p.material);
  if (def.plate.enabled) wall_materials.insert(def.plate.material);
  for (std::size_t a = 0; a < light.size(); ++a) {
    if (!light[a].present()) continue;
    for (std::size_t b = a; b < light.size(); ++b)
      if (light[b].present())
        rep.pairs.push_back(
            probe(engine, MaterialId(a), light[a], MaterialId(b), &light[b], /*wall=*/false));
    for (MaterialId w : wall_materials)
      rep.pairs.push_back(probe(engine, MaterialId(a), light[a], w, nullptr, /*wall=*/true));
  }
  for (std::size_t k = 1; k < rep.pairs.size(); ++k)
    if (std::abs(rep.pairs[k].relative_error) > std::abs(rep.pairs[rep.worst].relative_error))
      rep.worst = k;
  return rep;
}

}  // namespace aosat::twin
