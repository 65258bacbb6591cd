// DEM engine: set-up, time step, kick-drift-kick integration in the rotating frame, grain-grain
// forces, energies, serialisation (engine.hpp; physics in docs/twin_physics.md).
#include "aosat/twin/engine.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "aosat/twin/contact_kernels.hpp"
#include "contact_eval.hpp"
#include "engine_impl.hpp"
#include "rotating_frame.hpp"

namespace aosat::twin {
namespace {

double geometric(double a, double b) {
  return std::sqrt(a * b);
}

std::string num(double v) {
  std::ostringstream os;
  os.precision(6);
  os << v;
  return os.str();
}

}  // namespace

// ---------------------------------------------------------------- set-up

void Engine::Impl::build_pair_table() {
  n_materials = def.materials.size();
  pairs.assign(n_materials * n_materials, PairRuntime{});
  const auto& c = def.contact;
  auto damp = [](double e) {
    const double l = std::log(e);
    return -2.0 * l / std::sqrt(std::numbers::pi * std::numbers::pi + l * l);
  };
  for (std::size_t a = 0; a < n_materials; ++a) {
    for (std::size_t b = 0; b < n_materials; ++b) {
      const MaterialDef& A = def.materials[a];
      const MaterialDef& B = def.materials[b];
      PairParameters p;
      // Mixing (docs/twin_physics.md "Mixing"): geometric means, as LAMMPS granular mixes its
      // coefficients; series springs for the stiffness; Hertz effective modulus.
      p.e_n = geometric(A.e_n, B.e_n);
      p.e_t = geometric(A.e_t, B.e_t);
      p.mu_s = geometric(A.mu_s, B.mu_s);
      p.mu_r = geometric(A.mu_r, B.mu_r);
      p.mu_t = geometric(A.mu_t, B.mu_t);
      p.beta = geometric(A.beta, B.beta);
      p.surface_energy_j_m2 = geometric(A.surface_energy_j_m2, B.surface_energy_j_m2);
      const double ka = A.k_n_n_per_m > 0 ? A.k_n_n_per_m : c.k_n_n_per_m;
      const double kb = B.k_n_n_per_m > 0 ? B.k_n_n_per_m : c.k_n_n_per_m;
      p.k_n_n_per_m = 2.0 * ka * kb / (ka + kb);
      for (const auto& o : def.pair_overrides) {
        if (!((o.a == a && o.b == b) || (o.a == b && o.b == a))) continue;
        if (o.e_n) p.e_n = *o.e_n;
        if (o.e_t) p.e_t = *o.e_t;
        if (o.mu_s) p.mu_s = *o.mu_s;
        if (o.mu_r) p.mu_r = *o.mu_r;
        if (o.mu_t) p.mu_t = *o.mu_t;
        if (o.beta) p.beta = *o.beta;
        if (o.surface_energy_j_m2) p.surface_energy_j_m2 = *o.surface_energy_j_m2;
        if (o.k_n_n_per_m) p.k_n_n_per_m = *o.k_n_n_per_m;
      }
      p.k_n_n_per_m *= c.stiffness_scale;
      p.e_star_pa = c.stiffness_scale *
                    kernels::hertz_effective_modulus_pa(A.youngs_modulus_pa, A.poisson_ratio,
                                                        B.youngs_modulus_pa, B.poisson_ratio);
      PairRuntime pr;
      if (c.law == NormalLaw::hertz) {
        p.hertz_alpha = kernels::hertz_alpha_for_restitution(p.e_n);
      }
      pr.p = p;
      pr.damp_n = damp(p.e_n);
      pr.damp_t = damp(p.e_t);
      pr.k_t = c.k_t_over_k_n * p.k_n_n_per_m;
      pr.k_ref = p.k_n_n_per_m;
      pr.damp_ref = pr.damp_n;
      pr.cohesive = p.surface_energy_j_m2 > 0.0;
      pairs[a * n_materials + b] = pr;
    }
  }
}

double Engine::Impl::pair_contact_time(MaterialId a, double m_a, double r_a, MaterialId b,
                                       double m_b, double r_b, bool wall) const {
  const PairRuntime& pr = pair(a, b);
  const double m_red = wall ? m_a : m_a * m_b / (m_a + m_b);
  const double r_star = wall ? r_a : r_a * r_b / (r_a + r_b);
  // The undamped (elastic) contact time: damping lengthens a contact but does not make the
  // spring any stiffer, and sizing dt on the undamped time keeps strongly damped contacts
  // (e_n -> 0.05) as well resolved as elastic ones.
  double t;
  if (def.contact.law == NormalLaw::hertz) {
    const double k_h = kernels::hertz_stiffness(pr.p.e_star_pa, r_star);
    t = kernels::hertz_elastic_duration *
        kernels::hertz_time_scale_s(k_h, m_red, def.contact.hertz_reference_speed_m_s);
    // The linear rolling / twisting springs of the Hertz law oscillate too.
    t = std::min(t, std::numbers::pi * std::sqrt(m_red / pr.k_ref));
  } else {
    t = std::numbers::pi * std::sqrt(m_red / pr.p.k_n_n_per_m);
  }
  // A tangential spring stiffer than 2/7 k_n oscillates faster than the normal one (the
  // contact point of a sphere has effective mass 2/7 m).
  const double ratio = def.contact.k_t_over_k_n;
  if (def.contact.tangential && ratio > 2.0 / 7.0) t *= std::sqrt((2.0 / 7.0) / ratio);
  return t;
}

void Engine::Impl::fix_time_step() {
  if (dt_fixed) return;
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> lm = lightest_m, lr = lightest_r;
  for (const auto& [ts, g] : scheduled) {
    const double rho =
        g.density_kg_m3 > 0 ? g.density_kg_m3 : def.materials[g.material].density_kg_m3;
    const double m = rho * 4.0 / 3.0 * std::numbers::pi * g.radius_m * g.radius_m * g.radius_m;
    if (m < lm[g.material]) {
      lm[g.material] = m;
      lr[g.material] = g.radius_m;
    }
  }
  bool any = false;
  for (double m : lm) any = any || m < inf;
  if (!any) {
    if (def.min_radius_m > 0.0) {
      for (std::size_t a = 0; a < n_materials; ++a) {
        lr[a] = def.min_radius_m;
        lm[a] = def.materials[a].density_kg_m3 * 4.0 / 3.0 * std::numbers::pi *
                std::pow(def.min_radius_m, 3);
      }
    } else {
      throw DefError(
          "time step: no grains yet and min_radius_m = 0; add grains or set "
          "EngineDef::min_radius_m");
    }
  }
  double tc = inf;
  for (std::size_t a = 0; a < n_materials; ++a) {
    if (!(lm[a] < inf)) continue;
    for (std::size_t b = 0; b < n_materials; ++b) {
      if (lm[b] < inf)
        tc = std::min(
            tc, pair_contact_time(MaterialId(a), lm[a], lr[a], MaterialId(b), lm[b], lr[b], false));
    }
    for (const auto& w : def.planes)
      tc = std::min(tc, pair_contact_time(MaterialId(a), lm[a], lr[a], w.material, 0, 0, true));
    if (def.plate.enabled)
      tc = std::min(tc,
                    pair_contact_time(MaterialId(a), lm[a], lr[a], def.plate.material, 0, 0, true));
  }
  t_c = tc;
  const double limit = t_c / ContactModelDef::min_dt_factor;
  if (def.contact.dt_s > 0.0) {
    if (def.contact.dt_s > limit) {
      throw DefError("contact.dt_s = " + num(def.contact.dt_s) +
                     " s is above the stability limit " + num(limit) + " s (t_c / " +
                     num(ContactModelDef::min_dt_factor) + ", with contact time t_c = " + num(t_c) +
                     " s of the stiffest, lightest pair)");
    }
    dt = def.contact.dt_s;
  } else {
    dt = t_c / def.contact.dt_factor;
  }
  dt_fixed = true;
}

void Engine::Impl::check_grain_time_step(double m_g, double r_g, MaterialId mg) const {
  if (!dt_fixed) return;
  const double inf = std::numeric_limits<double>::infinity();
  double tc = inf;
  for (std::size_t b = 0; b < n_materials; ++b) {
    if (lightest_m[b] < inf)
      tc = std::min(
          tc, pair_contact_time(mg, m_g, r_g, MaterialId(b), lightest_m[b], lightest_r[b], false));
  }
  tc = std::min(tc, pair_contact_time(mg, m_g, r_g, mg, m_g, r_g, false));
  for (const auto& w : def.planes)
    tc = std::min(tc, pair_contact_time(mg, m_g, r_g, w.material, 0, 0, true));
  if (def.plate.enabled)
    tc = std::min(tc, pair_contact_time(mg, m_g, r_g, def.plate.material, 0, 0, true));
  const double limit = tc / ContactModelDef::min_dt_factor;
  if (dt > limit) {
    throw DefError("grain of radius_m = " + num(r_g) + " (material " + std::to_string(mg) +
                   ") needs a time step <= " + num(limit) + " s (contact time " + num(tc) +
                   " s / " + num(ContactModelDef::min_dt_factor) +
                   "), but the fixed time step is " + num(dt) + " s");
  }
}

GrainIndex Engine::Impl::push_grain(const GrainDef& g) {
  const std::string who = "grain " + std::to_string(x.size()) + ": ";
  if (!(g.radius_m > 0.0) || !std::isfinite(g.radius_m))
    throw DefError(who + "radius_m = " + num(g.radius_m) + " must be > 0");
  if (g.material >= n_materials) {
    throw DefError(who + "material = " + std::to_string(g.material) + " must be < " +
                   std::to_string(n_materials));
  }
  if (!g.position_B.allFinite() || !g.velocity_B.allFinite() || !g.omega_B.allFinite()) {
    throw DefError(who + "position_B, velocity_B and omega_B must be finite");
  }
  if (!(g.density_kg_m3 >= 0.0) || !std::isfinite(g.density_kg_m3)) {
    throw DefError(who + "density_kg_m3 = " + num(g.density_kg_m3) +
                   " must be >= 0 (0 = the material's)");
  }
  if (x.size() >= std::numeric_limits<std::uint32_t>::max() - 1) throw DefError("too many grains");
  const double rho =
      g.density_kg_m3 > 0 ? g.density_kg_m3 : def.materials[g.material].density_kg_m3;
  const double mass = rho * 4.0 / 3.0 * std::numbers::pi * g.radius_m * g.radius_m * g.radius_m;
  check_grain_time_step(mass, g.radius_m, g.material);
  x.push_back(g.position_B);
  v.push_back(g.velocity_B);
  w.push_back(g.omega_B);
  vp.push_back(g.velocity_B);
  wp.push_back(g.omega_B);
  f.push_back(Vec3::Zero());
  tau.push_back(Vec3::Zero());
  r.push_back(g.radius_m);
  m.push_back(mass);
  inv_m.push_back(1.0 / mass);
  inv_i.push_back(1.0 / (0.4 * mass * g.radius_m * g.radius_m));  // solid sphere
  mat.push_back(g.material);
  state.push_back(GrainState::active);
  x_ref.push_back(g.position_B);
  wall_slots.resize(wall_slots.size() + kWallSlots);
  if (mass < lightest_m[g.material]) {
    lightest_m[g.material] = mass;
    lightest_r[g.material] = g.radius_m;
  }
  list_valid = false;
  return GrainIndex(x.size() - 1);
}

void Engine::Impl::apply_active_region() {
  const auto& ar = def.active_region;
  if (!ar.enabled) return;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (state[i] != GrainState::active) continue;
    const bool inside =
        (x[i].array() >= ar.min_B.array()).all() && (x[i].array() <= ar.max_B.array()).all();
    if (inside) continue;
    if (ar.outside == OutsideRegion::frozen) {
      state[i] = GrainState::frozen;
      v[i].setZero();
      w[i].setZero();
      vp[i].setZero();
      wp[i].setZero();
    } else {
      state[i] = GrainState::removed;
    }
    for (int k = 0; k < kWallSlots; ++k) wall_slots[i * kWallSlots + k] = WallSlot{};
  }
}

// ---------------------------------------------------------------- forces

void Engine::Impl::pair_forces() {
  const std::size_t n = x.size();
  const detail::ContactFlags fl{def.contact.law == NormalLaw::hertz, def.contact.tangential,
                                def.contact.rolling, def.contact.twisting, def.contact.cohesion};
  const double h = dt;
  const std::int64_t nn = std::int64_t(n);
  std::size_t touching_total = 0;
  // The schedule changes only which thread computes a pair, never the result (each pair writes its
  // own slots; the gather below has a fixed order).
  omp_set_schedule(def.deterministic ? omp_sched_static : omp_sched_dynamic,
                   def.deterministic ? 0 : 256);
#pragma omp parallel for num_threads(threads) schedule(runtime) if (nn >= kParallelMin) reduction(+ : touching_total)
  for (std::int64_t ii = 0; ii < nn; ++ii) {
    const std::size_t i = std::size_t(ii);
    const std::uint32_t k0 = list.start[i], k1 = list.start[i + 1];
    if (k0 == k1) continue;
    const Vec3 xi = x[i], vi = vp[i], wi = wp[i];
    const double ri = r[i], mi = m[i];
    const bool frozen_i = state[i] == GrainState::frozen;
    const MaterialId mat_i = mat[i];
    for (std::uint32_t k = k0; k < k1; ++k) {
      const std::uint32_t j = list.j[k];
      const Vec3 d = x[j] - xi;
      const double rs = ri + r[j];
      const double dist2 = d.squaredNorm();
      bool near_only = false;
      if (dist2 >= rs * rs) {
        // Not overlapping: still in contact within the half step before or after? (dashpot
        // averaging, contact_eval.hpp)
        const double reach = rs + 0.5 * h * (vi - vp[j]).norm();
        if (dist2 >= reach * reach) {
          list.touching[k] = 0;
          continue;
        }
        const double dist = std::sqrt(dist2);
        const double closing = (vi - vp[j]).dot(d) / dist;
        if (rs - dist + 0.5 * h * std::abs(closing) <= 0.0) {
          list.touching[k] = 0;
          continue;
        }
        near_only = true;
      }
      if (near_only) {
        list.touching[k] = 2;  // dashpot share, no live history
        list.s[k].setZero();
        list.theta_r[k].setZero();
        list.theta_t[k] = 0.0;
      } else if (list.touching[k] != 1) {
        list.s[k].setZero();
        list.theta_r[k].setZero();
        list.theta_t[k] = 0.0;
        list.touching[k] = 1;
      }
      touching_total += near_only ? 0 : 1;
      const double dist = std::sqrt(dist2);
      detail::ContactInput in;
      in.n = d / dist;
      in.overlap = rs - dist;
      const double mj = m[j];
      in.m_red = frozen_i ? mj : (state[j] == GrainState::frozen ? mi : mi * mj / (mi + mj));
      in.r_star = ri * r[j] / rs;
      in.lever_i = ri - 0.5 * in.overlap;
      in.lever_j = r[j] - 0.5 * in.overlap;
      in.v_rel = vi - vp[j] + in.lever_i * wi.cross(in.n) + in.lever_j * wp[j].cross(in.n);
      in.w_rel = wi - wp[j];
      const detail::ContactOutput out = detail::evaluate_contact(
          pair(mat_i, mat[j]), fl, in, h, list.s[k], list.theta_r[k], list.theta_t[k]);
      pf[k] = out.force_i;
      pti[k] = out.torque_i;
      ptj[k] = out.torque_j;
    }
  }
  touching_count = touching_total;
  // Gather in a fixed order per grain: pairs (a, g) by increasing a, then (g, b) by increasing b.
#pragma omp parallel for num_threads(threads) schedule(static) if (nn >= kParallelMin)
  for (std::int64_t gg = 0; gg < nn; ++gg) {
    const std::size_t g = std::size_t(gg);
    Vec3 fg = Vec3::Zero(), tg = Vec3::Zero();
    for (std::uint32_t q = list.in_start[g]; q < list.in_start[g + 1]; ++q) {
      const std::uint32_t k = list.in_pair[q];
      if (!list.touching[k]) continue;
      fg -= pf[k];
      tg += ptj[k];
    }
    for (std::uint32_t k = list.start[g]; k < list.start[g + 1]; ++k) {
      if (!list.touching[k]) continue;
      fg += pf[k];
      tg += pti[k];
    }
    f[g] = fg;
    tau[g] = tg;
  }
}

void Engine::Impl::compute_forces() {
  pair_forces();
  wall_forces();
  gas_jet_forces();
  reduce_wall_outputs();
  forces_valid = true;
}

// ---------------------------------------------------------------- integration

// first = true: the opening half kick, fused with the drift over 2h = dt and the Verlet-skin
// check (one pass over the grains and one OpenMP region instead of three); returns whether a grain
// has moved more than half the skin since the last neighbour build.
bool Engine::Impl::kick(double h, bool first) {
  const SpinSample spin = def.spin.at(t);
  const Vec3 om = spin.omega_BN_B_rad_s, omd = spin.omega_dot_BN_B_rad_s2;
  const Eigen::Matrix3d rot_v =
      def.coriolis ? detail::frame_rotation(om, 2.0 * h) : Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d rot_w = detail::frame_rotation(om, h);
  const bool spinning = om.squaredNorm() > 0.0 || omd.squaredNorm() > 0.0;
  const std::int64_t nn = std::int64_t(x.size());
  const double hh = 0.5 * h;
  const double lim2 = 0.25 * skin_m * skin_m;
  int moved = 0;
#pragma omp parallel for num_threads(threads) schedule(static) if (nn >= kParallelMin) \
    reduction(|                                                                        \
              : moved)
  for (std::int64_t ii = 0; ii < nn; ++ii) {
    const std::size_t i = std::size_t(ii);
    if (state[i] != GrainState::active) continue;
    const Vec3 v0 = v[i], w0 = w[i];
    Vec3 a = f[i] * inv_m[i];
    Vec3 alpha = tau[i] * inv_i[i];
    if (spinning) {
      a += detail::frame_acceleration(om, omd, x[i]);
      alpha -= omd;
      // Strang split: half kick, exact rotation (Coriolis / frame spin), half kick.
      v[i] = rot_v * (v[i] + hh * a) + hh * a;
      w[i] = rot_w * (w[i] + hh * alpha) + hh * alpha;
    } else {
      v[i] += h * a;
      w[i] += h * alpha;
    }
    if (first) {
      vp[i] = 2.0 * v[i] - v0;
      wp[i] = 2.0 * w[i] - w0;
      x[i] += (2.0 * h) * v[i];
      if ((x[i] - x_ref[i]).squaredNorm() > lim2) moved = 1;
    }
  }
  return moved != 0;
}

// ---------------------------------------------------------------- public API

Engine::Engine(EngineDef def) : impl_(std::make_unique<Impl>()) {
  validate(def);
  impl_->def = std::move(def);
  Impl& s = *impl_;
  s.build_pair_table();
  s.threads = s.def.threads > 0 ? s.def.threads : omp_get_max_threads();
  s.lightest_m.assign(s.n_materials, std::numeric_limits<double>::infinity());
  s.lightest_r.assign(s.n_materials, 0.0);
  s.plane_force.assign(s.def.planes.size(), Vec3::Zero());
  s.taxel_force.assign(s.def.taxels.size(), TaxelForce{});
  s.taxels_of_plane.assign(s.def.planes.size(), {});
  s.vibrators_of_plane.assign(s.def.planes.size(), {});
  for (std::size_t k = 0; k < s.def.taxels.size(); ++k)
    s.taxels_of_plane[s.def.taxels[k].plane_wall].push_back(int(k));
  for (std::size_t k = 0; k < s.def.vibrators.size(); ++k)
    s.vibrators_of_plane[s.def.vibrators[k].plane_wall].push_back(int(k));
  s.list.start.assign(1, 0);
  s.list.in_start.assign(1, 0);
  if (s.def.min_radius_m > 0.0 && s.def.max_radius_m > 0.0) s.fix_time_step();
}

Engine::~Engine() = default;
Engine::Engine(Engine&&) noexcept = default;
Engine& Engine::operator=(Engine&&) noexcept = default;

GrainIndex Engine::add_grain(const GrainDef& grain) {
  const GrainIndex i = impl_->push_grain(grain);
  impl_->forces_valid = false;
  return i;
}

void Engine::add_grains(std::span<const GrainDef> grains) {
  for (const auto& g : grains) impl_->push_grain(g);
  impl_->forces_valid = false;
}

void Engine::schedule_grain(double t_s, const GrainDef& grain) {
  if (!std::isfinite(t_s)) throw DefError("schedule_grain: t_s must be finite");
  auto& sc = impl_->scheduled;
  auto it = std::upper_bound(sc.begin(), sc.end(), t_s,
                             [](double t, const auto& e) { return t < e.first; });
  sc.insert(it, {t_s, grain});
}

void Engine::step(std::uint64_t n) {
  Impl& s = *impl_;
  s.fix_time_step();
  for (std::uint64_t k = 0; k < n; ++k) {
    if (!s.forces_valid) {
      if (!s.list_valid || s.needs_rebuild()) {
        s.apply_active_region();
        s.build_neighbour_list(s.x, &s.list);
      }
      s.vp = s.v;
      s.wp = s.w;
      s.compute_forces();
    }
    const bool moved = s.kick(s.dt * 0.5, true);  // and drift
    s.t += s.dt;
    ++s.steps;
    while (!s.scheduled.empty() && s.scheduled.front().first <= s.t) {
      s.push_grain(s.scheduled.front().second);
      s.scheduled.erase(s.scheduled.begin());
    }
    if (!s.list_valid || moved) {
      s.apply_active_region();
      s.build_neighbour_list(s.x, &s.list);
    }
    s.compute_forces();
    s.kick(s.dt * 0.5, false);
  }
}

double Engine::time_s() const {
  return impl_->t;
}
double Engine::dt_s() const {
  impl_->fix_time_step();
  return impl_->dt;
}
double Engine::contact_time_s() const {
  impl_->fix_time_step();
  return impl_->t_c;
}
double Engine::max_stable_dt_s() const {
  return contact_time_s() / ContactModelDef::min_dt_factor;
}
std::uint64_t Engine::step_count() const {
  return impl_->steps;
}
std::size_t Engine::grain_count() const {
  return impl_->x.size();
}
SpinSample Engine::spin_at(double t_s) const {
  return impl_->def.spin.at(t_s);
}
const EngineDef& Engine::def() const {
  return impl_->def;
}
PairParameters Engine::pair_parameters(MaterialId a, MaterialId b) const {
  if (a >= impl_->n_materials || b >= impl_->n_materials)
    throw DefError("pair_parameters: material index out of range");
  return impl_->pair(a, b).p;
}
EngineStats Engine::stats() const {
  EngineStats st;
  st.neighbour_rebuilds = impl_->rebuilds;
  st.candidate_pairs = impl_->list.size();
  st.touching_pairs = impl_->touching_count;
  st.wall_contacts = impl_->wall_contacts;
  return st;
}

const std::vector<Eigen::Vector3d>& Engine::positions_B() const {
  return impl_->x;
}
const std::vector<Eigen::Vector3d>& Engine::velocities_B() const {
  return impl_->v;
}
const std::vector<Eigen::Vector3d>& Engine::angular_velocities_B() const {
  return impl_->w;
}
const std::vector<double>& Engine::radii_m() const {
  return impl_->r;
}
const std::vector<double>& Engine::masses_kg() const {
  return impl_->m;
}
const std::vector<MaterialId>& Engine::materials() const {
  return impl_->mat;
}
const std::vector<GrainState>& Engine::states() const {
  return impl_->state;
}
const std::vector<Eigen::Vector3d>& Engine::contact_forces_B() const {
  return impl_->f;
}
const std::vector<Eigen::Vector3d>& Engine::plane_forces_B() const {
  return impl_->plane_force;
}
Eigen::Vector3d Engine::plate_force_B() const {
  return impl_->plate_force;
}
double Engine::plate_resisting_force_n() const {
  return -impl_->plate_force.dot(impl_->def.plate.direction_B);
}
double Engine::plate_extension_m() const {
  return impl_->plate_extension(impl_->t);
}
const std::vector<TaxelForce>& Engine::taxel_forces() const {
  return impl_->taxel_force;
}

void Engine::set_threads(int threads) {
  if (threads < 0) throw DefError("threads = " + std::to_string(threads) + " must be >= 0");
  impl_->threads = threads > 0 ? threads : omp_get_max_threads();
}

EnergyTerms Engine::energy() const {
  const Impl& s = *impl_;
  EnergyTerms e;
  const Vec3 om = s.def.spin.at(s.t).omega_BN_B_rad_s;
  for (std::size_t i = 0; i < s.x.size(); ++i) {
    if (s.state[i] != GrainState::active) continue;
    e.kinetic_translational_j += 0.5 * s.m[i] * s.v[i].squaredNorm();
    e.kinetic_rotational_j += 0.5 / s.inv_i[i] * s.w[i].squaredNorm();
    e.centrifugal_potential_j += s.m[i] * detail::centrifugal_potential_per_kg(om, s.x[i]);
  }
  const bool hertz = s.def.contact.law == NormalLaw::hertz;
  auto springs = [&](const PairRuntime& pr, double overlap, double r_star, const Vec3& sp,
                     const Vec3& th_r, double th_t) {
    if (hertz) {
      e.spring_normal_j +=
          0.4 * kernels::hertz_stiffness(pr.p.e_star_pa, r_star) * std::pow(overlap, 2.5);
    } else {
      e.spring_normal_j += 0.5 * pr.p.k_n_n_per_m * overlap * overlap;
    }
    if (s.def.contact.cohesion && pr.cohesive) {
      e.spring_normal_j -= kernels::cohesion_force_n(pr.p.surface_energy_j_m2, r_star) * overlap;
    }
    const double a = pr.p.beta * r_star;
    e.spring_tangential_j += 0.5 * pr.k_t * sp.squaredNorm() +
                             0.5 * kernels::rolling_stiffness(pr.k_ref, a) * th_r.squaredNorm() +
                             0.5 * kernels::twisting_stiffness(pr.k_t, a) * th_t * th_t;
  };
  for (std::size_t i = 0; i + 1 < s.list.start.size(); ++i) {
    for (std::uint32_t k = s.list.start[i]; k < s.list.start[i + 1]; ++k) {
      if (s.list.touching[k] != 1) continue;
      const std::uint32_t j = s.list.j[k];
      const double rs = s.r[i] + s.r[j];
      const double overlap = rs - (s.x[j] - s.x[i]).norm();
      if (overlap <= 0.0) continue;
      springs(s.pair(s.mat[i], s.mat[j]), overlap, s.r[i] * s.r[j] / rs, s.list.s[k],
              s.list.theta_r[k], s.list.theta_t[k]);
    }
  }
  for (std::size_t i = 0; i < s.x.size(); ++i) {
    for (int q = 0; q < kWallSlots; ++q) {
      const WallSlot& sl = s.wall_slots[i * kWallSlots + q];
      if (sl.wall < 0 || sl.overlap_m <= 0.0) continue;
      const MaterialId wm = std::size_t(sl.wall) < s.def.planes.size()
                                ? s.def.planes[sl.wall].material
                                : s.def.plate.material;
      springs(s.pair(s.mat[i], wm), sl.overlap_m, s.r[i], sl.s, sl.theta_r, sl.theta_t);
    }
  }
  return e;
}

std::vector<std::pair<GrainIndex, GrainIndex>> Engine::touching_pairs() const {
  Impl& s = *impl_;
  if (!s.list_valid) s.build_neighbour_list(s.x, &s.list);
  std::vector<std::pair<GrainIndex, GrainIndex>> out;
  for (std::size_t i = 0; i + 1 < s.list.start.size(); ++i) {
    for (std::uint32_t k = s.list.start[i]; k < s.list.start[i + 1]; ++k) {
      const std::uint32_t j = s.list.j[k];
      const double rs = s.r[i] + s.r[j];
      if ((s.x[j] - s.x[i]).squaredNorm() < rs * rs) out.emplace_back(GrainIndex(i), j);
    }
  }
  return out;
}

std::uint64_t Engine::state_hash() const {
  const Impl& s = *impl_;
  std::uint64_t h = 1469598103934665603ull;
  auto mix = [&h](const void* p, std::size_t n) {
    const auto* b = static_cast<const unsigned char*>(p);
    for (std::size_t i = 0; i < n; ++i) {
      h ^= b[i];
      h *= 1099511628211ull;
    }
  };
  for (std::size_t i = 0; i < s.x.size(); ++i) {
    mix(s.x[i].data(), 3 * sizeof(double));
    mix(s.v[i].data(), 3 * sizeof(double));
    mix(s.w[i].data(), 3 * sizeof(double));
  }
  mix(&s.t, sizeof(double));
  return h;
}

}  // namespace aosat::twin
