// Grain-grain forces of one step (engine_impl.hpp: pair_phase1, pair_add_own, pair_add_earlier),
// the hot path of the engine. The contact law itself is pair_batch.cpp; this file filters the
// Verlet candidates, keeps the contact history and sums the forces in a fixed order.
#include <cmath>
#include <numbers>
#include <thread>

#include "engine_impl.hpp"
#include "pair_batch.hpp"

namespace aosat::twin {

void detail::set_pair_lane(detail::PairBatch& b, int lane, const PairRuntime& pr, bool cohesion) {
  b.k_n[lane] = pr.p.k_n_n_per_m;
  b.c_n_per_sqrt_m[lane] = pr.c_n_per_sqrt_m;
  b.k_t[lane] = pr.k_t;
  b.g_star[lane] = pr.p.g_star_pa;
  b.mindlin_alpha_t[lane] = pr.mindlin_alpha_t;
  b.c_t_per_sqrt_m[lane] = pr.c_t_per_sqrt_m;
  b.mu_s[lane] = pr.p.mu_s;
  b.e_star[lane] = pr.p.e_star_pa;
  b.hertz_alpha[lane] = pr.p.hertz_alpha;
  b.k_ref[lane] = pr.k_ref;
  b.c_ref_per_sqrt_m[lane] = pr.c_ref_per_sqrt_m;
  b.beta[lane] = pr.p.beta;
  b.mu_r[lane] = pr.p.mu_r;
  b.mu_t[lane] = pr.p.mu_t;
  // kernels::cohesion_force_n = 4 pi gamma r_star
  b.cohesion_per_r_star[lane] =
      cohesion && pr.cohesive ? 4.0 * std::numbers::pi * pr.p.surface_energy_j_m2 : 0.0;
}

detail::PairBatchFlags Engine::Impl::batch_flags(bool wall) const {
  const bool hertz = def.contact.law == NormalLaw::hertz;
  return {hertz,
          def.contact.tangential,
          def.contact.rolling,
          def.contact.twisting,
          wall,
          def.contact.cohesion,
          hertz && def.contact.hertz_tangential == HertzTangential::mindlin};
}

void Engine::Impl::prepare_pair_batches(std::size_t count) {
  if (pair_batch.size() >= count) return;
  pair_batch.resize(count);
  // One material: every contact has the same constants, set once here instead of per contact.
  const bool uniform = n_materials == 1;
  for (detail::PairBatch& b : pair_batch) {
    b.uniform_pairs = uniform;
    if (uniform)
      for (int lane = 0; lane < detail::kPairBatch; ++lane)
        detail::set_pair_lane(b, lane, pairs[0], def.contact.cohesion);
  }
}

// Pair forces with a fixed summation order that does not depend on the thread count or on how
// the grains are split between threads (so 1 and N threads give bit-identical results). Thread t
// owns a contiguous block of grains [g0, g1) (split_grains, balanced on measured times by
// rebalance_split) for everything: walls, pairs and kick. Per grain the order is: the i sides of
// its pairs (i, j > i) in increasing j, then the j sides of its pairs (i < j, i) in decreasing i,
// then its wall slots' forces and the jets (compute_forces). Each thread
//  1. pair_phase1: evaluates the pairs (i, j > i) of its block in list order, adds the i side to
//     f[i] in increasing j and appends the j side of every touching pair to one of two lists:
//     j in its own block, or in a later one (j > i, so never an earlier one); each list in
//     increasing pair index;
//  2. pair_add_own: adds its own list backwards (decreasing i within each grain);
//  3. once the earlier threads are past step 1 (compute_forces waits on their flags),
//     pair_add_earlier: adds the later-block lists of threads tid-1 down to 0, each backwards:
//     their i are all smaller than those of step 2, and decrease from list to list.
// The order is that of one thread's list read backwards, whatever the split. Only touching pairs
// reach the lists (a dilute scene has a few per cent of its candidates touching), and no
// per-candidate force arrays are kept.
//
// Phase 1 runs in batches of detail::kPairBatch (pair_batch.hpp): a branch-free distance filter
// over the candidates, then (pair_flush) the rare near-miss test, the history bookkeeping and the
// gather of the touching pairs' data, the vectorised contact law, and the scatter of forces and
// history in list order.
std::size_t Engine::Impl::pair_phase1(int tid, std::size_t g0, std::size_t g1) {
  return sleep_on() ? pair_phase1_impl<true>(tid, g0, g1) : pair_phase1_impl<false>(tid, g0, g1);
}

template <bool kSleep>
std::size_t Engine::Impl::pair_phase1_impl(int tid, std::size_t g0, std::size_t g1) {
  const Vec3* const xs = x.data();
  const double* const rs_ = r.data();
  const double* const sps = vp_speed.data();
  const std::uint32_t* const starts = list.start.data();
  const std::uint32_t* const js = list.j.data();
  std::uint8_t* const touching = list.touching.data();
  // Half-step reach of a grain's surface, 0.5 dt |vp|; the tiny relative margin keeps the bound
  // conservative against the rounding of the exact test in pair_flush.
  const double half_dt = 0.5 * dt * (1.0 + 1e-12);
  detail::PairBatch& b = pair_batch[std::size_t(tid)];
  // Filled as a local and moved back at the end: the threads' vector headers sit side by side in
  // pair_side_j, and a push_back through them would bounce that cache line between the cores on
  // every touching pair (measured on the jammed bed: 2 threads no faster than 1).
  std::vector<PairSideJ> side = std::move(pair_side_j[std::size_t(tid)]);
  std::vector<PairSideJ> cross = std::move(pair_cross_j[std::size_t(tid)]);
  side.clear();
  cross.clear();
  SideLists sides{side, cross, g1};
  std::size_t touching_total = 0;
  int nc = 0;
  // One flat loop over the block's pairs (list.i gives each pair's first grain): a loop per grain
  // would run ~3 times and mispredict its exit every time.
  const std::uint32_t* const is = list.i.data();
  for (std::uint32_t k = starts[g0], k_end = starts[g1]; k < k_end; ++k) {
    const std::uint32_t i = is[k], j = js[k];
    const double dx = xs[j].x() - xs[i].x(), dy = xs[j].y() - xs[i].y(), dz = xs[j].z() - xs[i].z();
    const double dist2 = dx * dx + dy * dy + dz * dz;
    // Beyond r_i + r_j + 0.5 dt (|vp_i| + |vp_j|) no pair can touch within the half step.
    const double reach_max = (rs_[i] + half_dt * sps[i]) + (rs_[j] + half_dt * sps[j]);
    // 0 or 1, used as a number (a bool here let the compiler turn the two updates below back
    // into a branch, mispredicted about one candidate in three on the jammed bed)
    std::uint32_t in = __builtin_expect_with_probability(dist2 < reach_max * reach_max, 1, 0.5);
    if constexpr (kSleep) {
      // Dormant (both at rest): not evaluated, its history kept as it is (frozen).
      const std::uint8_t* const st = reinterpret_cast<const std::uint8_t*>(state.data());
      const std::uint32_t rest_i = st[i] != 0, rest_j = st[j] != 0;
      const std::uint32_t dormant = rest_i & rest_j;
      const std::uint8_t was = touching[k];
      touching[k] = std::uint8_t(was * (in | dormant));
      // A contact of a resting grain ended by going out of reach: it wakes (sleep_range).
      if ((rest_i | rest_j) && was == 1 && touching[k] != 1) request_wake(i, j);
      in &= dormant ^ 1u;
    }
    // Written unconditionally, kept only if `in` (no branch to mispredict).
    b.cand_k[nc] = k;
    b.cand_i[nc] = i;
    b.cand_dx[nc] = dx;
    b.cand_dy[nc] = dy;
    b.cand_dz[nc] = dz;
    b.cand_dist2[nc] = dist2;
    nc += int(in);
    // History ends for a pair out of reach.
    if constexpr (!kSleep) touching[k] = std::uint8_t(touching[k] * in);
    if (nc == detail::kPairBatch) {
      touching_total += pair_flush<kSleep>(b, nc, sides);
      nc = 0;
    }
  }
  if (nc > 0) touching_total += pair_flush<kSleep>(b, nc, sides);
  pair_side_j[std::size_t(tid)] = std::move(side);
  pair_cross_j[std::size_t(tid)] = std::move(cross);
  return touching_total;
}

// The candidates in b.cand_*: near-miss test, history state, gather, contact law, scatter.
// Returns the number of overlapping pairs.
// Not inlined into pair_phase1: its filter loop then keeps its variables in registers.
// The j sides go to sides.own (j in the thread's block) or sides.later (j >= g1, a later block).
// kSleep: a contact of a sleeping grain that begins or ends asks it to wake (request_wake).
template <bool kSleep>
__attribute__((noinline)) std::size_t Engine::Impl::pair_flush(detail::PairBatch& b, int nc,
                                                               SideLists& sides) {
  const double h = dt;
  const Vec3* const vps = vp.data();
  const Vec3* const wps = wp.data();
  const double* const rs_ = r.data();
  const double* const inv_ms = inv_m.data();
  const MaterialId* const mats = mat.data();
  const GrainState* const states = state.data();
  const std::uint32_t* const js = list.j.data();
  std::uint8_t* const touching = list.touching.data();
  Vec3* const hist_s = list.s.data();
  Vec3* const hist_r = list.theta_r.data();
  double* const hist_t = list.theta_t.data();
  const bool cohesion = def.contact.cohesion;
  // History arrays a disabled law never reads or writes stay as they are (zero).
  const bool tangential = def.contact.tangential;
  const bool spin_resistance = def.contact.rolling || def.contact.twisting;
  std::size_t overlapping = 0;
  int n = 0;
  for (int c = 0; c < nc; ++c) {
    const std::uint32_t k = b.cand_k[c], i = b.cand_i[c], j = js[k];
    const double ri = rs_[i], rj = rs_[j];
    const double rs = ri + rj;
    const double dist2 = b.cand_dist2[c];
    bool near_only = false;
    if (dist2 >= rs * rs) {
      // Not overlapping: still in contact within the half step before or after? (dashpot
      // averaging, contact_eval.hpp)
      const Vec3 dv = vps[i] - vps[j];
      const double reach = rs + 0.5 * h * dv.norm();
      if (dist2 >= reach * reach) {
        if constexpr (kSleep)
          if (touching[k] == 1) request_wake(i, j);
        touching[k] = 0;
        continue;
      }
      const double dist = std::sqrt(dist2);
      const double closing =
          (dv.x() * b.cand_dx[c] + dv.y() * b.cand_dy[c] + dv.z() * b.cand_dz[c]) / dist;
      if (rs - dist + 0.5 * h * std::abs(closing) <= 0.0) {
        if constexpr (kSleep)
          if (touching[k] == 1) request_wake(i, j);
        touching[k] = 0;
        continue;
      }
      near_only = true;
    }
    // History: live while the pair overlaps (state 1); a dashpot-only share (2) or a new contact
    // starts from zero.
    const bool fresh = near_only || touching[k] != 1;
    if constexpr (kSleep)
      if ((touching[k] == 1) == near_only) request_wake(i, j);  // overlap began or ended
    touching[k] = near_only ? 2 : 1;
    overlapping += near_only ? 0 : 1;
    b.k[n] = k;
    b.i[n] = i;
    b.j[n] = j;
    b.dx[n] = b.cand_dx[c];
    b.dy[n] = b.cand_dy[c];
    b.dz[n] = b.cand_dz[c];
    b.dist2[n] = dist2;
    b.r_i[n] = ri;
    b.r_j[n] = rj;
    // A frozen grain is infinitely heavy: m_red = the other's mass (both frozen: m_j).
    const bool frozen_i = states[i] == GrainState::frozen;
    const bool frozen_j = !frozen_i && states[j] == GrainState::frozen;
    b.inv_m_sum[n] = (frozen_i ? 0.0 : inv_ms[i]) + (frozen_j ? 0.0 : inv_ms[j]);
    const Vec3 dv = vps[i] - vps[j];
    b.dvx[n] = dv.x();
    b.dvy[n] = dv.y();
    b.dvz[n] = dv.z();
    const Vec3& wi = wps[i];
    const Vec3& wj = wps[j];
    b.wix[n] = wi.x();
    b.wiy[n] = wi.y();
    b.wiz[n] = wi.z();
    b.wjx[n] = wj.x();
    b.wjy[n] = wj.y();
    b.wjz[n] = wj.z();
    if (!b.uniform_pairs) detail::set_pair_lane(b, n, pair(mats[i], mats[j]), cohesion);
    if (tangential) {
      const Vec3 s0 = fresh ? Vec3::Zero() : hist_s[k];
      b.sx[n] = s0.x();
      b.sy[n] = s0.y();
      b.sz[n] = s0.z();
    }
    if (spin_resistance) {
      const Vec3 r0 = fresh ? Vec3::Zero() : hist_r[k];
      b.rx[n] = r0.x();
      b.ry[n] = r0.y();
      b.rz[n] = r0.z();
      b.tt[n] = fresh ? 0.0 : hist_t[k];
    }
    ++n;
  }
  detail::evaluate_pair_batch(b, n, h, batch_flags(/*wall=*/false));
  Vec3* const fs = f.data();
  Vec3* const taus = tau.data();
  std::vector<PairSideJ>& own = sides.own;
  const std::size_t own0 = own.size();
  own.resize(own0 + std::size_t(n));
  PairSideJ* const sj = own.data() + own0;
  std::size_t n_own = 0;
  for (int c = 0; c < n; ++c) {
    const std::uint32_t k = b.k[c], i = b.i[c], j = b.j[c];
    const double fx = b.fx[c], fy = b.fy[c], fz = b.fz[c];
    fs[i] += Vec3(fx, fy, fz);
    taus[i] += Vec3(b.tix[c], b.tiy[c], b.tiz[c]);
    // Written field by field into its place: a PairSideJ built first and then copied went
    // through the stack, and the copy's 16-byte loads straddled the two stores that built it, a
    // failed store-to-load forwarding per pair (a quarter of this function on the jammed bed).
    PairSideJ& side_j = j < sides.g1 ? sj[n_own++] : sides.later.emplace_back();
    side_j.j = j;
    side_j.i = i;
    side_j.force = Vec3(-fx, -fy, -fz);
    side_j.torque = Vec3(b.tjx[c], b.tjy[c], b.tjz[c]);
    if (tangential) hist_s[k] = Vec3(b.sx[c], b.sy[c], b.sz[c]);
    if (spin_resistance) {
      hist_r[k] = Vec3(b.rx[c], b.ry[c], b.rz[c]);
      hist_t[k] = b.tt[c];
    }
  }
  own.resize(own0 + n_own);
  return overlapping;
}

// Step 2: the thread's own j sides, backwards (decreasing i for each grain j).
void Engine::Impl::pair_add_own(int tid) {
  Vec3* const fs = f.data();
  Vec3* const taus = tau.data();
  const std::vector<PairSideJ>& own = pair_side_j[std::size_t(tid)];
  for (std::size_t e = own.size(); e-- > 0;) {
    const PairSideJ& c = own[e];
    fs[c.j] += c.force;
    taus[c.j] += c.torque;
  }
}

// Step 3: the j sides that earlier threads sent to grains [g0, g1), thread tid - 1's list first,
// each backwards (decreasing i). Only after those threads' pair passes (compute_forces).
void Engine::Impl::pair_add_earlier(int tid, std::size_t g0, std::size_t g1) {
  Vec3* const fs = f.data();
  Vec3* const taus = tau.data();
  for (int t2 = tid - 1; t2 >= 0; --t2) {
    const std::vector<PairSideJ>& from = pair_cross_j[std::size_t(t2)];
    for (std::size_t e = from.size(); e-- > 0;) {
      const PairSideJ& c = from[e];
      if (c.j < g0 || c.j >= g1) continue;
      fs[c.j] += c.force;
      taus[c.j] += c.torque;
    }
  }
}

// Spins (with a pause, then yielding the core) until thread flag reaches epoch. A barrier would
// hold every thread; this holds only the threads that need the flagged one's j sides.
void Engine::Impl::wait_for(const ThreadFlag& flag, std::uint64_t epoch) {
  int spins = 0;
  while (flag.epoch.load(std::memory_order_acquire) < epoch) {
    if (spins < 20000) {
      ++spins;
#if defined(__x86_64__) || defined(__i386__)
      __builtin_ia32_pause();
#endif
    } else {
      std::this_thread::yield();  // oversubscribed (more threads than cores): let it run
    }
  }
}

void Engine::Impl::prepare_splits(int nt) {
  const std::size_t n = x.size();
  if (split_grains.size() == std::size_t(nt) + 1 && split_grains.back() == n) return;
  split_grains.resize(std::size_t(nt) + 1);
  for (int t = 0; t <= nt; ++t) split_grains[std::size_t(t)] = block_begin(t, nt);
  thread_busy_s.assign(std::size_t(nt), 0.0);
}

// Moves the boundaries towards equal predicted time: each block's cost taken uniform over its
// grains at the rate just measured, each boundary moved a third of the way to where the
// predicted cost splits evenly (damped: one step's timings are noisy on a shared machine).
void Engine::Impl::rebalance_split(std::vector<std::size_t>& split,
                                   const std::vector<double>& t_s) {
  const std::size_t nt = t_s.size();
  double total = 0.0;
  for (double t : t_s) total += t;
  if (nt < 2 || !(total > 0.0)) return;
  std::vector<std::size_t> next(split);
  std::size_t b = 0;
  double before = 0.0;  // predicted cost of blocks [0, b)
  for (std::size_t k = 1; k < nt; ++k) {
    const double target = total * double(k) / double(nt);
    while (b + 1 < nt && before + t_s[b] < target) before += t_s[b++];
    const std::size_t len = split[b + 1] - split[b];
    const double frac = t_s[b] > 0.0 ? std::clamp((target - before) / t_s[b], 0.0, 1.0) : 0.5;
    const double ideal = double(split[b]) + frac * double(len);
    const double moved = double(split[k]) + (ideal - double(split[k])) / 3.0;
    next[k] = std::clamp(std::size_t(std::llround(moved)), next[k - 1], split.back());
  }
  split = next;
}

}  // namespace aosat::twin
