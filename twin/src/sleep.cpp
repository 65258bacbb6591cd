// Sleeping grains (EngineDef::sleep, docs/twin_physics.md "Sleeping grains"): the sleep test of
// each force pass, the dormant pairs' share of the resting grains' forces, and waking.
//
// A grain at rest in the chamber (body frame B) feels the centrifugal and Euler terms of the
// rotating frame (and any uniform field) balanced by its contacts; the Coriolis term vanishes with
// its velocity. Asleep, its state is held fixed in B (x, v = w = 0, its histories) and it is not
// integrated. The test it must pass to stay asleep is the one it passed to fall asleep, on the
// same quantity: its net acceleration with every contact counted (live ones from the pass, dormant
// ones from still_f) plus the field at its position at the pass's time. A spin change moves the
// field term, a moving wall or an awake neighbour the contact terms; either wakes it once the
// imbalance exceeds SleepDef::wake_acceleration_m_s2. On waking it is kicked from the frozen state
// with the complete force of the pass (still_f added), exactly as a grain at rest at x would be:
// no energy is injected, and its dormant pairs become live again with the histories they had.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <numbers>

#include "contact_eval.hpp"
#include "engine_impl.hpp"

namespace aosat::twin {

void Engine::Impl::fix_sleep_thresholds() {
  sleep_steps = std::uint32_t(std::clamp(std::ceil(def.sleep.after_s / dt), 1.0, 4.0e9));
  sleep_speed = def.sleep.speed_m_s > 0.0 ? def.sleep.speed_m_s
                                          : def.sleep.acceleration_m_s2 * t_c / std::numbers::pi;
}

SleepStep Engine::Impl::sleep_step() const {
  SleepStep ss;
  const SpinSample spin = def.spin.at(t);
  ss.om = spin.omega_BN_B_rad_s;
  ss.omd = spin.omega_dot_BN_B_rad_s2;
  ss.g = def.uniform_acceleration_B_m_s2;
  const SleepDef& sd = def.sleep;
  ss.v2 = sleep_speed * sleep_speed;
  ss.a2 = sd.acceleration_m_s2 * sd.acceleration_m_s2;
  ss.wake_a2 = sd.wake_acceleration_m_s2 * sd.wake_acceleration_m_s2;
  ss.field2 = sd.field_change_m_s2 * sd.field_change_m_s2;
  ss.steps = sleep_steps;
  return ss;
}

void Engine::Impl::sleep_range(const SleepStep& ss, std::size_t i0, std::size_t i1,
                               std::vector<std::uint32_t>& changed) {
  changed.clear();
  for (std::size_t i = i0; i < i1; ++i) {
    const GrainState st = state[i];
    if (st != GrainState::active && st != GrainState::sleeping) continue;
    const bool asleep = st == GrainState::sleeping;
    // The field at rest: -omega x (omega x r) - omega_dot x r + g (rotating_frame.hpp); the spin's
    // own term -omega_dot in the angular acceleration.
    const Vec3 field = -ss.om.cross(ss.om.cross(x[i])) - ss.omd.cross(x[i]) + ss.g;
    const Vec3 force = asleep ? Vec3(f[i] + still_f[i]) : f[i];
    const Vec3 torque = asleep ? Vec3(tau[i] + still_tau[i]) : tau[i];
    const double a2 = (force * inv_m[i] + field).squaredNorm();
    const double alpha_r2 = (torque * inv_i[i] - ss.omd).squaredNorm() * r[i] * r[i];
    if (asleep) {
      std::atomic_ref<std::uint8_t> request(wake_request[i]);
      const bool touched = request.load(std::memory_order_relaxed) != 0;
      if (touched) request.store(0, std::memory_order_relaxed);
      if (touched || a2 > ss.wake_a2 || alpha_r2 > ss.wake_a2 ||
          (field - sleep_field[i]).squaredNorm() > ss.field2) {
        state[i] = GrainState::active;
        f[i] = force;  // the complete force of this pass, for the kick that follows
        tau[i] = torque;
        sleep_timer[i] = 0;
        changed.push_back(std::uint32_t(i));
      }
      continue;
    }
    const bool quiet = v[i].squaredNorm() < ss.v2 && w[i].squaredNorm() * r[i] * r[i] < ss.v2 &&
                       a2 < ss.a2 && alpha_r2 < ss.a2;
    sleep_timer[i] = quiet ? sleep_timer[i] + 1 : 0;
    if (sleep_timer[i] < ss.steps) continue;
    // At rest in B from now on: its last half-step velocity (below speed_m_s) is dropped, the
    // only energy sleeping ever changes (a loss, never a gain).
    state[i] = GrainState::sleeping;
    v[i].setZero();
    w[i].setZero();
    vp[i].setZero();
    wp[i].setZero();
    vp_speed[i] = 0.0;
    still_f[i].setZero();
    still_tau[i].setZero();
    sleep_field[i] = field;
    changed.push_back(std::uint32_t(i));
  }
}

void Engine::Impl::request_wake(std::uint32_t i, std::uint32_t j) {
  for (const std::uint32_t g : {i, j})
    if (state[g] == GrainState::sleeping)
      std::atomic_ref<std::uint8_t>(wake_request[g]).store(1, std::memory_order_relaxed);
}

bool Engine::Impl::resting_pair_force(std::size_t k, Vec3& f_i, Vec3& tau_i, Vec3& tau_j) const {
  const std::uint32_t i = list.i[k], j = list.j[k];
  const Vec3 d = x[j] - x[i];
  const double rs = r[i] + r[j];
  const double dist2 = d.squaredNorm();
  if (list.touching[k] != 1 || !(dist2 < rs * rs)) return false;
  const double dist = std::sqrt(dist2);
  detail::ContactInput in;
  in.n = d / dist;
  in.overlap = rs - dist;
  in.v_rel.setZero();
  in.w_rel.setZero();
  in.m_red = m[i] * m[j] / (m[i] + m[j]);  // no dashpot at rest: only a scale
  in.r_star = r[i] * r[j] / rs;
  in.lever_i = r[i] - 0.5 * in.overlap;
  in.lever_j = r[j] - 0.5 * in.overlap;
  const auto& c = def.contact;
  const detail::ContactFlags fl{
      c.law == NormalLaw::hertz,
      c.tangential,
      c.rolling,
      c.twisting,
      c.cohesion,
      c.law == NormalLaw::hertz && c.hertz_tangential == HertzTangential::mindlin};
  // On copies: a dormant pair's history stays exactly as it was.
  Vec3 s = c.tangential ? list.s[k] : Vec3::Zero();
  Vec3 th_r = (c.rolling || c.twisting) ? list.theta_r[k] : Vec3::Zero();
  double th_t = (c.rolling || c.twisting) ? list.theta_t[k] : 0.0;
  const detail::ContactOutput out =
      detail::evaluate_contact(pair(mat[i], mat[j]), fl, in, dt, s, th_r, th_t);
  f_i = out.force_i;
  tau_i = out.torque_i;
  tau_j = out.torque_j;
  return true;
}

void Engine::Impl::rest_wall_slots(std::uint32_t g) {
  WallSlot* slots = slots_of(g);
  if (!slots || state[g] != GrainState::sleeping) return;
  const auto& c = def.contact;
  const detail::ContactFlags fl{
      c.law == NormalLaw::hertz,
      c.tangential,
      c.rolling,
      c.twisting,
      c.cohesion,
      c.law == NormalLaw::hertz && c.hertz_tangential == HertzTangential::mindlin};
  for (int q = 0; q < kWallSlots; ++q) {
    WallSlot& sl = slots[q];  // a slot holds a wall (wall >= 0) exactly when it is in use
    if (!wall_slot_dormant(sl)) continue;
    const PlaneWallDef& pw = def.planes[std::size_t(sl.wall)];
    // The wall geometry of the batched law (pair_batch.cpp): the plane as an infinitely heavy
    // body, the contact point on its surface.
    detail::ContactInput in;
    in.n = -pw.normal_B;
    in.overlap = sl.overlap_m;
    in.v_rel.setZero();
    in.w_rel.setZero();
    in.m_red = m[g];
    in.r_star = r[g];
    in.lever_i = r[g] - sl.overlap_m;
    in.lever_j = 0.0;
    Vec3 s = c.tangential ? sl.s : Vec3::Zero();
    Vec3 th_r = (c.rolling || c.twisting) ? sl.theta_r : Vec3::Zero();
    double th_t = (c.rolling || c.twisting) ? sl.theta_t : 0.0;
    const detail::ContactOutput out =
        detail::evaluate_contact(pair(mat[g], pw.material), fl, in, dt, s, th_r, th_t);
    sl.force_B = out.force_i;
    sl.torque_B = out.torque_i;
  }
}

void Engine::Impl::build_reverse_pairs() {
  const std::size_t n = x.size();
  rev_start.assign(n + 1, 0);
  for (std::size_t k = 0; k < list.size(); ++k) ++rev_start[list.j[k] + 1];
  for (std::size_t g = 0; g < n; ++g) rev_start[g + 1] += rev_start[g];
  rev_k.resize(list.size());
  std::vector<std::uint32_t> fill(rev_start.begin(), rev_start.end() - 1);
  for (std::size_t k = 0; k < list.size(); ++k) rev_k[fill[list.j[k]]++] = std::uint32_t(k);
}

void Engine::Impl::update_dormant(int threads_used) {
  // The grains that changed, in grain order (the threads' blocks are increasing ranges).
  bool any = false;
  for (int t = 0; t < threads_used; ++t) any = any || !sleep_changed[std::size_t(t)].empty();
  if (!any) return;
  changed_flag.resize(x.size(), 0);
  for (int t = 0; t < threads_used; ++t)
    for (std::uint32_t g : sleep_changed[std::size_t(t)]) changed_flag[g] = 1;
  const auto still_now = [&](std::uint32_t g) { return state[g] != GrainState::active; };
  // Before this pass's changes: a grain that changed was in the other of active / sleeping.
  const auto still_before = [&](std::uint32_t g) {
    return changed_flag[g] ? state[g] == GrainState::active : state[g] != GrainState::active;
  };
  const auto visit = [&](std::uint32_t k, std::uint32_t other, std::uint32_t g) {
    // A pair of two changed grains is handled once, from its first grain.
    if (changed_flag[other] && other < g) return;
    const std::uint32_t i = list.i[k], j = list.j[k];
    const bool before = still_before(i) && still_before(j);
    const bool now = still_now(i) && still_now(j);
    if (before == now) return;
    Vec3 f_i, t_i, t_j;
    if (!resting_pair_force(k, f_i, t_i, t_j)) return;
    // Becoming dormant: its force is now the resting share; becoming live: the pass evaluates it.
    const double sign = now ? 1.0 : -1.0;
    still_f[i] += sign * f_i;
    still_tau[i] += sign * t_i;
    still_f[j] -= sign * f_i;
    still_tau[j] += sign * t_j;
  };
  for (int t = 0; t < threads_used; ++t) {
    for (const std::uint32_t g : sleep_changed[std::size_t(t)]) {
      if (state[g] == GrainState::active) {
        ++wake_events;
        ++active_count;
      } else {
        ++sleep_events;
        --active_count;
        rest_wall_slots(g);
      }
      for (std::uint32_t k = list.start[g]; k < list.start[g + 1]; ++k) visit(k, list.j[k], g);
      for (std::uint32_t q = rev_start[g]; q < rev_start[g + 1]; ++q)
        visit(rev_k[q], list.i[rev_k[q]], g);
    }
  }
  for (int t = 0; t < threads_used; ++t)
    for (std::uint32_t g : sleep_changed[std::size_t(t)]) changed_flag[g] = 0;
}

void Engine::Impl::count_active() {
  active_count = 0;
  for (const GrainState st : state) active_count += st == GrainState::active ? 1 : 0;
}

void Engine::wake_all() {
  Impl& s = *impl_;
  for (std::size_t i = 0; i < s.x.size(); ++i) {
    if (s.state[i] != GrainState::sleeping) continue;
    s.state[i] = GrainState::active;
    // The last pass's force on it, completed by its dormant pairs (for the next opening kick).
    s.f[i] += s.still_f[i];
    s.tau[i] += s.still_tau[i];
    s.sleep_timer[i] = 0;
    ++s.wake_events;
    ++s.active_count;
  }
  // Every sleeping grain is awake: no dormant pair is left but those of frozen grains with each
  // other, which the list never holds.
  std::fill(s.still_f.begin(), s.still_f.end(), Vec3::Zero());
  std::fill(s.still_tau.begin(), s.still_tau.end(), Vec3::Zero());
}

}  // namespace aosat::twin
