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
      p.g_star_pa = c.stiffness_scale *
                    kernels::mindlin_effective_shear_modulus_pa(
                        A.youngs_modulus_pa, A.poisson_ratio, B.youngs_modulus_pa, B.poisson_ratio);
      PairRuntime pr;
      if (c.law == NormalLaw::hertz) {
        p.hertz_alpha = kernels::hertz_alpha_for_restitution(p.e_n);
      }
      pr.mindlin_alpha_t = c.hertz_tangential_damping_ratio * p.hertz_alpha;
      pr.p = p;
      pr.damp_n = damp(p.e_n);
      pr.damp_t = damp(p.e_t);
      pr.k_t = c.k_t_over_k_n * p.k_n_n_per_m;
      pr.k_ref = p.k_n_n_per_m;
      pr.damp_ref = pr.damp_n;
      pr.c_n_per_sqrt_m = pr.damp_n * std::sqrt(p.k_n_n_per_m);
      pr.c_t_per_sqrt_m = pr.damp_t * std::sqrt(pr.k_t);
      pr.c_ref_per_sqrt_m = pr.damp_ref * std::sqrt(pr.k_ref);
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
    // The linear rolling / twisting springs of the Hertz law oscillate too (when they are on).
    if (def.contact.rolling || def.contact.twisting)
      t = std::min(t, std::numbers::pi * std::sqrt(m_red / pr.k_ref));
  } else {
    t = std::numbers::pi * std::sqrt(m_red / pr.p.k_n_n_per_m);
  }
  // A tangential spring stiffer than 2/7 of the normal one oscillates faster than the normal one
  // (the contact point of a sphere has effective mass 2/7 m). Mindlin's k_t = 8 G* a against the
  // Hertz tangent stiffness dF_n/d(overlap) = 2 E* a: the ratio 4 G* / E* holds at every
  // overlap, so the stiffest contact met (at the reference speed) sets both periods.
  double ratio = def.contact.k_t_over_k_n;
  if (def.contact.law == NormalLaw::hertz &&
      def.contact.hertz_tangential == HertzTangential::mindlin)
    ratio = 4.0 * pr.p.g_star_pa / pr.p.e_star_pa;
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
  fix_sleep_thresholds();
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
  vp_speed.push_back(g.velocity_B.norm());
  wp.push_back(g.omega_B);
  f.push_back(Vec3::Zero());
  tau.push_back(Vec3::Zero());
  r.push_back(g.radius_m);
  m.push_back(mass);
  inv_m.push_back(1.0 / mass);
  inv_i.push_back(1.0 / (0.4 * mass * g.radius_m * g.radius_m));  // solid sphere
  mat.push_back(g.material);
  state.push_back(GrainState::active);
  ++active_count;
  if (sleep_on()) {
    still_f.push_back(Vec3::Zero());
    still_tau.push_back(Vec3::Zero());
    sleep_field.push_back(Vec3::Zero());
    wake_request.push_back(0);
    sleep_timer.push_back(0);
  }
  x_ref.push_back(g.position_B);
  wall_block.push_back(-1);  // gets slots at the next neighbour build if near a wall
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
    vp_speed[i] = 0.0;
    if (WallSlot* sl = slots_of(i))
      for (int k = 0; k < kWallSlots; ++k) sl[k] = WallSlot{};
  }
  count_active();
}

// ---------------------------------------------------------------- forces

std::size_t Engine::Impl::block_begin(int t, int nt) const {
  const std::size_t n = x.size();
  if (t <= 0) return 0;
  if (t >= nt) return n;
  if (list.start.size() != n + 1) return n * std::size_t(t) / std::size_t(nt);
  // Cost of grains [0, i): kBlockGrainWeight per grain plus one per candidate pair.
  const auto cost = [&](std::size_t i) {
    return std::uint64_t(list.start[i]) + kBlockGrainWeight * i;
  };
  const std::uint64_t target = cost(n) * std::uint64_t(t) / std::uint64_t(nt);
  std::size_t lo = 0, hi = n;
  while (lo < hi) {
    const std::size_t mid = lo + (hi - lo) / 2;
    if (cost(mid) < target)
      lo = mid + 1;
    else
      hi = mid;
  }
  return lo;
}

void Engine::Impl::update_vp_speed() {
  vp_speed.resize(vp.size());
  for (std::size_t i = 0; i < vp.size(); ++i)
    vp_speed[i] = state[i] == GrainState::active ? vp[i].norm() : 0.0;
}

// ---------------------------------------------------------------- integration

// The half kicks around a force evaluation: close = the closing half kick of the step whose
// forces were just computed, open = the opening half kick of the next step fused with its drift
// over 2h = dt and the Verlet-skin check. Both together (the usual case inside step(n)) do
// exactly the arithmetic of two separate passes, in registers, in one read of the grain arrays.
KickStep Engine::Impl::kick_step(double h, bool close, bool open) const {
  KickStep k;
  const SpinSample spin = def.spin.at(t);
  const Vec3 om = spin.omega_BN_B_rad_s, omd = spin.omega_dot_BN_B_rad_s2;
  const Vec3 g = def.uniform_acceleration_B_m_s2;
  const Eigen::Matrix3d rot_v =
      def.coriolis ? detail::frame_rotation(om, 2.0 * h) : Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d rot_w = detail::frame_rotation(om, h);
  for (int q = 0; q < 3; ++q) {
    k.om[q] = om[q];
    k.omd[q] = omd[q];
    k.g[q] = g[q];
    for (int col = 0; col < 3; ++col) {  // row-major
      k.rot_v[3 * q + col] = rot_v(q, col);
      k.rot_w[3 * q + col] = rot_w(q, col);
    }
  }
  k.spinning = om.squaredNorm() > 0.0 || omd.squaredNorm() > 0.0;
  k.uniform = g.squaredNorm() > 0.0;
  k.h = h;
  k.lim2 = 0.25 * skin_m * skin_m;
  k.close = close;
  k.open = open;
  return k;
}

// Kicks grains [i0, i1); moved |= a grain left half the skin. The arithmetic is kick.cpp's
// (vectorised across grains).
void Engine::Impl::kick_range(const KickStep& k, std::size_t i0, std::size_t i1, int& moved) {
  static_assert(sizeof(Vec3) == 3 * sizeof(double) && sizeof(GrainState) == 1);
  if (i0 >= i1) return;
  const detail::KickArrays arrays{
      x.data()->data(),  v.data()->data(),   w.data()->data(),
      vp.data()->data(), wp.data()->data(),  vp_speed.data(),
      f.data()->data(),  tau.data()->data(), x_ref.data()->data(),
      inv_m.data(),      inv_i.data(),       reinterpret_cast<const std::uint8_t*>(state.data())};
  moved |= detail::kick_grains(arrays, k, i0, i1);
}

bool Engine::Impl::kick(double h, bool close, bool open) {
  const PhaseTimer timer(phase_s[0]);
  const KickStep k = kick_step(h, close, open);
  const std::size_t n = x.size();
  int moved = 0;
#pragma omp parallel num_threads(threads) if (std::int64_t(work_grains) >= kParallelMin) \
    reduction(| : moved)
  {
    const int nt = omp_get_num_threads(), tid = omp_get_thread_num();
    const auto [g0, g1] = thread_block(split_grains, n, tid, nt);  // the force pass's blocks
    kick_range(k, g0, g1, moved);
  }
  return moved != 0;
}

// Forces at the current positions and, if kick is given, the half kicks that follow them, in one
// parallel region with no barrier: each thread zeroes, sums and kicks its own block of grains
// while they are still in its cache. The only data a thread needs from another are the j sides
// of the pairs (i, j) whose i lies in an earlier block: it adds them after waiting for the
// earlier threads' pair passes (pair_forces.cpp: the summation order). The first thread runs its
// pair pass first and its wall contacts after it, the others the other way round, so that what
// they wait for is ready early; wall forces are summed into the grains only after the pairs
// (wall_add), which keeps the order of every sum the same for any thread count.
bool Engine::Impl::compute_forces(const KickStep* kick_after) {
  const std::size_t n = x.size();
  const WallStep ws = wall_step_begin();
  const bool jets = !def.gas_jets.empty();
  // With sleeping grains on, the work is that of the awake grains: a settled bed of a few
  // thousand grains, mostly asleep, ran 7x slower on two threads than on one on a loaded 2-core
  // machine (the threads wait for each other at every step for microseconds of work).
  work_grains = sleep_on() ? std::size_t(std::count(state.begin(), state.end(), GrainState::active))
                           : n;
  const int want = std::int64_t(work_grains) >= kParallelMin ? std::max(1, threads) : 1;
  if (int(pair_side_j.size()) < want) pair_side_j.resize(std::size_t(want));
  if (int(pair_cross_j.size()) < want) pair_cross_j.resize(std::size_t(want));
  if (int(wall_hits.size()) < want) wall_hits.resize(std::size_t(want));
  if (int(wall_out.size()) < want) wall_out.resize(std::size_t(want));
  if (int(wall_batch.size()) < want) wall_batch.resize(std::size_t(want));
  if (int(pairs_done.size()) < want) pairs_done = std::vector<ThreadFlag>(std::size_t(want));
  if (int(walls_summed.size()) < want) walls_summed = std::vector<ThreadFlag>(std::size_t(want));
  const bool sleeping = sleep_on();
  SleepStep sleep_consts;
  if (sleeping) {
    sleep_consts = sleep_step();
    if (int(sleep_changed.size()) < want) sleep_changed.resize(std::size_t(want));
  }
  prepare_pair_batches(std::size_t(want));
  prepare_splits(want);
  const std::uint64_t epoch = ++force_epoch;
  std::size_t touching_total = 0, contacts = 0;
  int moved = 0;
  int granted = want;  // threads the runtime gave the region (fewer inside a parallel region)
  double t_pairs = 0.0, t_walls = 0.0, t_kick = 0.0;  // the master thread's, for EngineStats
#pragma omp parallel num_threads(want) reduction(+ : touching_total, contacts) reduction(| : moved)
  {
    using Clock = std::chrono::steady_clock;
    const auto t0 = Clock::now();
    const int nt = omp_get_num_threads(), tid = omp_get_thread_num();
    // The split was made for `want` threads; with fewer, thread_block splits evenly, so every
    // grain still has a thread (the j-side lists and wall hits are those of the nt threads).
    const auto [g0, g1] = thread_block(split_grains, n, tid, nt);
    if (tid == 0) granted = nt;
    for (std::size_t i = g0; i < g1; ++i) {
      f[i].setZero();
      tau[i].setZero();
    }
    // A local while filled (the threads' vector headers share a cache line).
    std::vector<std::uint32_t> hits = std::move(wall_hits[std::size_t(tid)]);
    hits.clear();
    double walls_s = 0.0;
    const auto walls = [&] {
      const auto w0 = Clock::now();
      contacts += wall_range(ws, wall_near_begin(g0), wall_near_begin(g1), hits,
                             wall_batch[std::size_t(tid)]);
      walls_s = std::chrono::duration<double>(Clock::now() - w0).count();
    };
    if (tid > 0) walls();
    touching_total += pair_phase1(tid, g0, g1);
    pairs_done[std::size_t(tid)].epoch.store(epoch, std::memory_order_release);
    pair_add_own(tid);
    if (tid == 0) walls();
    const auto t_arrive = Clock::now();
    for (int t2 = 0; t2 < tid; ++t2) wait_for(pairs_done[std::size_t(t2)], epoch);
    const auto t_leave = Clock::now();
    pair_add_earlier(tid, g0, g1);
    {
      std::vector<WallContactOut> out = std::move(wall_out[std::size_t(tid)]);
      wall_add(hits, out);
      wall_out[std::size_t(tid)] = std::move(out);
    }
    wall_hits[std::size_t(tid)] = std::move(hits);
    if (jets) jet_range(g0, g1);
    // Forces of the block complete: fall asleep or wake before the kick.
    if (sleeping) sleep_range(sleep_consts, g0, g1, sleep_changed[std::size_t(tid)]);
    const auto t2 = Clock::now();
    if (kick_after) kick_range(*kick_after, g0, g1, moved);
    const auto t3 = Clock::now();
    thread_busy_s[std::size_t(tid)] =
        std::chrono::duration<double>((t3 - t0) - (t_leave - t_arrive)).count();
    // The wall outputs, thread after thread (so in grain order): all but the last thread's
    // share overlap the others' work (this sum had been serial after the region: 1.4 % of a
    // 2-thread step on the jammed bed).
    if (tid > 0) wait_for(walls_summed[std::size_t(tid) - 1], epoch);
    reduce_wall_outputs(tid);
    walls_summed[std::size_t(tid)].epoch.store(epoch, std::memory_order_release);
    if (tid == 0) {
      t_walls = walls_s + std::chrono::duration<double>(Clock::now() - t3).count();
      t_pairs = std::chrono::duration<double>(t2 - t0).count() - walls_s;
      t_kick = std::chrono::duration<double>(t3 - t2).count();
    }
  }
  if (want > 1 && granted == want) rebalance_split(split_grains, thread_busy_s);
  if (sleeping) update_dormant(granted);
  touching_count = touching_total;
  wall_contacts = contacts;
  contact_threads = granted;
  phase_s[0] += t_kick;
  phase_s[1] += t_pairs;
  phase_s[2] += t_walls;
  forces_valid = true;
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
  // The deployer's beads are scheduled grains from the start (so that the time step is sized
  // for them too, fix_time_step).
  for (const BeadShotDef& b : s.def.beads) {
    GrainDef g;
    g.position_B = b.muzzle_B;
    g.velocity_B = b.velocity_B;
    g.radius_m = b.radius_m;
    g.material = b.material;
    g.density_kg_m3 = b.density_kg_m3;
    schedule_grain(b.t_s, g);
  }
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
  // A grain given for an earlier time would have to fly freely over whole steps it missed.
  if (t_s < impl_->t)
    throw DefError("schedule_grain: t_s = " + num(t_s) + " s is before the engine's time " +
                   num(impl_->t) + " s");
  auto& sc = impl_->scheduled;
  auto it = std::upper_bound(sc.begin(), sc.end(), t_s,
                             [](double t, const auto& e) { return t < e.first; });
  sc.insert(it, {t_s, grain});
}

void Engine::step(std::uint64_t n) {
  Impl& s = *impl_;
  s.fix_time_step();
  // The opening half kick and drift of step k+1 run with the forces of step k (compute_forces
  // with a kick); only the first step of a call kicks on its own, and the last closes alone.
  bool kicked = false, moved = false;
  for (std::uint64_t k = 0; k < n; ++k) {
    if (!s.forces_valid) {
      if (!s.list_valid || s.needs_rebuild()) {
        s.apply_active_region();
        s.build_neighbour_list(s.x, &s.list);
      }
      s.vp = s.v;
      s.wp = s.w;
      s.update_vp_speed();
      s.compute_forces(nullptr);
    }
    if (!kicked) moved = s.kick(s.dt * 0.5, false, true);  // and drift
    s.t += s.dt;
    ++s.steps;
    s.integrated += s.active_count;
    while (!s.scheduled.empty() && s.scheduled.front().first <= s.t) {
      // Where the grain is now: it was given at its time t_s, and flies freely (straight, no
      // force) over the part of this step since then, so that its arrival does not depend on
      // where t_s falls between steps (the field's share, a dt^2 term, is left out).
      GrainDef g = s.scheduled.front().second;
      g.position_B += g.velocity_B * (s.t - s.scheduled.front().first);
      s.push_grain(g);
      s.scheduled.erase(s.scheduled.begin());
    }
    if (!s.list_valid || moved) {
      s.apply_active_region();
      s.build_neighbour_list(s.x, &s.list);
    }
    const bool last = k + 1 == n;
    const KickStep kick = s.kick_step(s.dt * 0.5, true, !last);
    moved = s.compute_forces(&kick);
    kicked = !last;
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
  st.kick_drift_s = impl_->phase_s[0];
  st.pair_s = impl_->phase_s[1];
  st.wall_s = impl_->phase_s[2];
  st.neighbour_s = impl_->phase_s[3];
  st.integrated_grain_steps = impl_->integrated;
  st.sleeping_grains =
      std::size_t(std::count(impl_->state.begin(), impl_->state.end(), GrainState::sleeping));
  st.sleep_events = impl_->sleep_events;
  st.wake_events = impl_->wake_events;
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
    if (!dynamic_state(s.state[i])) continue;  // a sleeping grain: potential only (at rest)
    e.kinetic_translational_j += 0.5 * s.m[i] * s.v[i].squaredNorm();
    e.kinetic_rotational_j += 0.5 / s.inv_i[i] * s.w[i].squaredNorm();
    e.centrifugal_potential_j += s.m[i] * detail::centrifugal_potential_per_kg(om, s.x[i]);
    e.uniform_potential_j -= s.m[i] * s.def.uniform_acceleration_B_m_s2.dot(s.x[i]);
  }
  const bool hertz = s.def.contact.law == NormalLaw::hertz;
  const bool mindlin = hertz && s.def.contact.hertz_tangential == HertzTangential::mindlin;
  auto springs = [&](const PairRuntime& pr, double overlap, double r_star, const Vec3& f_s,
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
    // the tangential history is the spring's force f_s: energy f_s^2 / 2 k_t
    const double k_t =
        mindlin ? kernels::mindlin_stiffness_n_per_m(pr.p.g_star_pa, r_star, overlap) : pr.k_t;
    e.spring_tangential_j += (k_t > 0.0 ? 0.5 * f_s.squaredNorm() / k_t : 0.0) +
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
  for (const std::uint32_t i : s.wall_near) {
    const WallSlot* slots = s.slots_of(i);
    for (int q = 0; q < kWallSlots; ++q) {
      const WallSlot& sl = slots[q];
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
