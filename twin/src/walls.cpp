// Walls: chamber planes with vibrating patches (and a door that opens), the penetrometer plate (a
// moving disc), taxel sensing, and the gas-jet forcing (engine_impl.hpp; docs/twin_physics.md
// "Walls").
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "engine_impl.hpp"

namespace aosat::twin {
namespace {

// Is the in-plane offset d (normal component removed) inside a square of side size centred on
// the patch? Chamber walls are axis-aligned, so the square's sides are along B axes.
bool in_square(const Vec3& d, const Vec3& n, double size) {
  const Vec3 in_plane = d - d.dot(n) * n;
  return in_plane.cwiseAbs().maxCoeff() <= 0.5 * size;
}

}  // namespace

double Engine::Impl::plate_extension(double time) const {
  const auto& p = def.plate;
  if (p.t_s.empty()) return 0.0;
  if (time <= p.t_s.front()) return p.extension_m.front();
  if (time >= p.t_s.back()) return p.extension_m.back();
  const auto it = std::upper_bound(p.t_s.begin(), p.t_s.end(), time);
  const std::size_t k = std::size_t(it - p.t_s.begin()) - 1;
  const double u = (time - p.t_s[k]) / (p.t_s[k + 1] - p.t_s[k]);
  return (1.0 - u) * p.extension_m[k] + u * p.extension_m[k + 1];
}

Vec3 Engine::Impl::plate_centre(double time) const {
  return def.plate.home_centre_B + def.plate.direction_B * plate_extension(time);
}

Vec3 Engine::Impl::plate_velocity(double time) const {
  const auto& p = def.plate;
  if (p.t_s.size() < 2 || time < p.t_s.front() || time >= p.t_s.back()) return Vec3::Zero();
  const auto it = std::upper_bound(p.t_s.begin(), p.t_s.end(), time);
  const std::size_t k = std::size_t(it - p.t_s.begin()) - 1;
  return p.direction_B * ((p.extension_m[k + 1] - p.extension_m[k]) / (p.t_s[k + 1] - p.t_s[k]));
}

void Engine::Impl::vibrator_state(const VibratorDef& vib, double time, double& u,
                                  double& u_dot) const {
  u = 0.0;
  u_dot = 0.0;
  const VibratorCommand* last = nullptr;
  for (const auto& c : vib.commands) {
    if (c.t_s > time) break;
    last = &c;
  }
  if (!last || !last->on) return;
  const double om = 2.0 * std::numbers::pi * last->freq_hz;
  const double ph = om * (time - last->t_s);
  u = last->amplitude_m * std::sin(ph);
  u_dot = last->amplitude_m * om * std::cos(ph);
}

void Engine::Impl::build_wall_candidates(const std::vector<Vec3>& pos) {
  const std::size_t n = pos.size();
  double max_amplitude = 0.0;
  for (const VibratorDef& vb : def.vibrators)
    for (const VibratorCommand& c : vb.commands)
      max_amplitude = std::max(max_amplitude, c.amplitude_m);
  const double margin = skin_m + max_amplitude;
  const std::size_t n_planes = def.planes.size();
  // The previous slots stay in wall_slots_old (both buffers keep their capacity: no allocation
  // per rebuild once the near set has stopped growing).
  wall_slots_old.swap(wall_slots);
  // One parallel region, each thread on a contiguous block of grains: flags, then its share of
  // wall_near (the blocks' counts prefix-summed, so wall_near stays in increasing grain order),
  // slots and wall_block. The serial compaction and slot fill had been as slow as the flag pass
  // at 2 threads.
  const int nt_want = std::int64_t(n) >= kParallelMin ? std::max(1, threads) : 1;
  std::vector<std::size_t> near_count(std::size_t(nt_want) + 1, 0);
  wall_near_flag.resize(n);
  std::vector<std::int32_t>& block = wall_block;  // read as the old blocks, then overwritten
  block.resize(n, -1);
#pragma omp parallel num_threads(nt_want)
  {
    const int tid = omp_get_thread_num();
    const int nt = omp_get_num_threads();
    // The blocks of the wall pass when they fit (each thread's slots start out on its core).
    const auto [b0, b1] = thread_block(split_grains, n, tid, nt);
    std::size_t mine = 0;
    for (std::size_t i = b0; i < b1; ++i) {
      const WallSlot* old =
          block[i] < 0 ? nullptr : &wall_slots_old[std::size_t(block[i]) * kWallSlots];
      bool is_near = false;  // never drop a history
      if (old)
        for (int q = 0; q < kWallSlots; ++q) is_near = is_near || old[q].wall >= 0;
      is_near = is_near || (def.plate.enabled && dynamic_state(state[i]));
      // Bit 0: near; bit 1 + p: plane p within reach (the planes wall_range tests).
      std::uint8_t flag = 0;
      if (dynamic_state(state[i])) {
        for (std::size_t p = 0; p < n_planes; ++p) {
          const PlaneWallDef& pw = def.planes[p];
          if (t >= pw.open_at_s) continue;  // an open door
          if (pw.normal_B.dot(pos[i] - pw.point_B) < r[i] + margin)
            flag |= std::uint8_t(p < kMaskedPlanes ? 1u << (p + 1) : kAllPlanes);
        }
      }
      is_near = is_near || flag != 0;
      wall_near_flag[i] = std::uint8_t(flag | (is_near ? 1 : 0));
      mine += is_near ? 1 : 0;
    }
    near_count[std::size_t(tid) + 1] = mine;
#pragma omp barrier
#pragma omp single
    {
      for (int t = 0; t < nt; ++t) near_count[std::size_t(t) + 1] += near_count[std::size_t(t)];
      resize_with_headroom(wall_near, near_count[std::size_t(nt)]);
      resize_with_headroom(wall_planes, wall_near.size());
      resize_with_headroom(wall_used, wall_near.size());
      // Only growth is initialised here; every slot is written below.
      resize_with_headroom(wall_slots, wall_near.size() * kWallSlots);
    }  // implicit barrier
    std::size_t kk = near_count[std::size_t(tid)];
    for (std::size_t i = b0; i < b1; ++i) {
      const std::int32_t old_kk = block[i];
      if (!wall_near_flag[i]) {
        block[i] = -1;
        continue;
      }
      wall_near[kk] = std::uint32_t(i);
      wall_planes[kk] = std::uint8_t(wall_near_flag[i] >> 1);
      WallSlot* const slots = &wall_slots[kk * kWallSlots];
      std::uint8_t held = 0;
      if (old_kk >= 0) {
        std::copy_n(&wall_slots_old[std::size_t(old_kk) * kWallSlots], kWallSlots, slots);
        for (int q = 0; q < kWallSlots; ++q)
          if (slots[q].wall >= 0) held |= std::uint8_t(1u << q);
      } else {
        std::fill_n(slots, kWallSlots, WallSlot{});
      }
      wall_used[kk] = held;
      block[i] = std::int32_t(kk);
      ++kk;
    }
  }
}

WallStep Engine::Impl::wall_step_begin() {
  WallStep ws;
  // Vibrator displacements now, and the largest one, for a cheap reject of far grains.
  vib_u.resize(def.vibrators.size());
  vib_ud.resize(def.vibrators.size());
  for (std::size_t k = 0; k < def.vibrators.size(); ++k) {
    vibrator_state(def.vibrators[k], t, vib_u[k], vib_ud[k]);
    ws.max_u = std::max(ws.max_u, std::abs(vib_u[k]));
    ws.max_wall_speed = std::max(ws.max_wall_speed, std::abs(vib_ud[k]));
  }
  ws.plate_on = def.plate.enabled;
  ws.plate_centre = ws.plate_on ? plate_centre(t) : Vec3::Zero();
  ws.plate_velocity = ws.plate_on ? plate_velocity(t) : Vec3::Zero();
  ws.max_wall_speed = std::max(ws.max_wall_speed, ws.plate_velocity.norm());
  return ws;
}

std::size_t Engine::Impl::wall_near_begin(std::size_t grain) const {
  return std::size_t(std::lower_bound(wall_near.begin(), wall_near.end(), std::uint32_t(grain)) -
                     wall_near.begin());
}

// The wall contacts of wall_near entries [kk0, kk1): each entry is one grain, whose slots only
// this call touches. The forces and torques stay in the slots (wall_add sums them into the
// grain's, after its pairs: compute_forces may run this before or after the pair pass). Returns
// the number of contacts; appends the entries in contact to hits (in increasing kk).
std::size_t Engine::Impl::wall_range(const WallStep& ws, std::size_t kk0, std::size_t kk1,
                                     std::vector<std::uint32_t>& hits, WallBatch& batch) {
  const std::size_t n_planes = def.planes.size();
  const bool cohesion = def.contact.cohesion;
  detail::PairBatch& b = batch.b;
  const double max_u = ws.max_u, max_wall_speed = ws.max_wall_speed;
  const bool plate_on = ws.plate_on;
  const Vec3 pc = ws.plate_centre, pv = ws.plate_velocity;
  const double h = dt;
  std::size_t contacts = 0;
  const bool sleep_checks = sleep_on();
  for (std::size_t kk = kk0; kk < kk1; ++kk) {
    const std::size_t i = wall_near[kk];
    WallSlot* slots = &wall_slots[kk * kWallSlots];
    // Which slots hold a wall (bit q: slots[q].wall >= 0), so that only those are read: the four
    // slots of a grain span nine cache lines, and reading every slot's wall for every contact
    // had been a quarter of this pass on the jammed bed (a grain on the floor uses one slot).
    const unsigned held = wall_used[kk];
    wall_used[kk] = 0;
    // A sleeping grain keeps its wall contacts (a wall may move, and the taxels read them).
    if (!dynamic_state(state[i])) {
      for (int q = 0; q < kWallSlots; ++q)
        if (held >> q & 1u) slots[q].wall = -1;
      continue;
    }
    bool used[kWallSlots] = {false, false, false, false};
    // A sleeping grain's contacts with static planes are dormant: it is at rest in B and the
    // plane does not move, so the contact's force is the one set at rest when it fell asleep
    // (rest_wall_slots) and no new contact with such a plane can begin. Those slots are held,
    // not evaluated; the plate and moving or opening planes are tested as for any grain.
    const bool asleep = state[i] == GrainState::sleeping;
    if (asleep)
      for (int q = 0; q < kWallSlots; ++q)
        if ((held >> q & 1u) && wall_slot_dormant(slots[q])) {
          used[q] = true;
          ++contacts;
        }
    const Vec3 xi = x[i];
    const double ri = r[i];
    // Contacts within half a step of their start or end still count (dashpot averaging).
    const double slack = 0.5 * h * (vp_speed[i] + max_wall_speed);
    auto within = [&](double overlap, const Vec3& n_gw, const Vec3& v_wall) {
      if (overlap > 0.0) return true;
      const double closing = (vp[i] - v_wall).dot(n_gw);
      return overlap + 0.5 * h * std::abs(closing) > 0.0;
    };
    auto contact = [&](int wall_id, MaterialId wall_mat, const Vec3& n_gw, double overlap,
                       const Vec3& point, const Vec3& v_wall) {
      int q = -1;
      for (int s = 0; s < kWallSlots; ++s)
        if ((held >> s & 1u) && slots[s].wall == wall_id) {
          q = s;  // a wall holds at most one slot
          break;
        }
      if (q < 0) {
        for (int s = 0; s < kWallSlots; ++s)
          if (!used[s] && !(held >> s & 1u)) {
            q = s;
            break;
          }
        if (q < 0) return;  // more than kWallSlots walls at once: cannot happen in a box
        slots[q] = WallSlot{};
        slots[q].wall = wall_id;
      }
      used[q] = true;
      WallSlot& sl = slots[q];
      if (overlap <= 0.0) {  // dashpot share only (contact_eval.hpp): no live history
        sl.s.setZero();
        sl.theta_r.setZero();
        sl.theta_t = 0.0;
      }
      // Into the batch (evaluated by wall_flush, which writes force, torque and history back).
      const int c = batch.n;
      b.dx[c] = n_gw.x();
      b.dy[c] = n_gw.y();
      b.dz[c] = n_gw.z();
      b.wall_overlap_m[c] = overlap;
      b.r_i[c] = ri;
      b.wall_m_red_kg[c] = m[i];
      const Vec3 dv = vp[i] - v_wall;
      b.dvx[c] = dv.x();
      b.dvy[c] = dv.y();
      b.dvz[c] = dv.z();
      const Vec3& wi = wp[i];
      b.wix[c] = wi.x();
      b.wiy[c] = wi.y();
      b.wiz[c] = wi.z();
      const std::int64_t pair_index = std::int64_t(mat[i]) * n_materials + wall_mat;
      if (batch.pair_index[c] != pair_index) {
        detail::set_pair_lane(b, c, pairs[std::size_t(pair_index)], cohesion);
        batch.pair_index[c] = pair_index;
      }
      b.sx[c] = sl.s.x();
      b.sy[c] = sl.s.y();
      b.sz[c] = sl.s.z();
      b.rx[c] = sl.theta_r.x();
      b.ry[c] = sl.theta_r.y();
      b.rz[c] = sl.theta_r.z();
      b.tt[c] = sl.theta_t;
      batch.slot[c] = &sl;
      if (++batch.n == detail::kPairBatch) wall_flush(batch);
      sl.point_B = point;
      sl.overlap_m = overlap;
      ++contacts;
    };
    // Only the planes within reach at the rebuild (wall_planes; all of them past kMaskedPlanes
    // planes): the others cannot be reached before the next one (the skin argument). Testing
    // every plane for every near grain had been most of the wall pass on the jammed bed.
    const std::uint32_t reach =
        n_planes > kMaskedPlanes ? (1u << kMaskedPlanes) - 1 : wall_planes[kk];
    for (std::size_t p = 0; p < n_planes; ++p) {
      if (p < kMaskedPlanes && !(reach >> p & 1u)) continue;
      if (asleep && plane_static(std::int32_t(p))) continue;  // dormant or out of reach
      const PlaneWallDef& pw = def.planes[p];
      // An open door touches nothing: its slots are freed below, ending their histories.
      if (t >= pw.open_at_s) continue;
      const double dist = pw.normal_B.dot(xi - pw.point_B);
      if (dist >= ri + max_u + slack) continue;
      const Vec3 foot = xi - dist * pw.normal_B;
      double u = 0.0, ud = 0.0;
      for (int k : vibrators_of_plane[p]) {
        const VibratorDef& vb = def.vibrators[std::size_t(k)];
        if (in_square(foot - vb.centre_B, pw.normal_B, vb.size_m)) {
          u = vib_u[std::size_t(k)];
          ud = vib_ud[std::size_t(k)];
          break;
        }
      }
      const double gap = dist - u;
      const double overlap = ri - gap;
      if (!within(overlap, -pw.normal_B, ud * pw.normal_B)) continue;
      contact(int(p), pw.material, -pw.normal_B, overlap, xi - gap * pw.normal_B, ud * pw.normal_B);
    }
    if (plate_on) {
      const Vec3& a = def.plate.direction_B;
      const Vec3 d = xi - pc;
      const double along = d.dot(a);
      if (std::abs(along) < ri + slack) {
        Vec3 radial = d - along * a;
        const double rl = radial.norm();
        if (rl > def.plate.radius_m) radial *= def.plate.radius_m / rl;
        const Vec3 q = pc + radial;
        const Vec3 dd = xi - q;
        const double dist = dd.norm();
        const double overlap = ri - dist;
        if (overlap > 0.0 && dist > 0.0)
          contact(int(n_planes), def.plate.material, -dd / dist, overlap, q, pv);
      }
    }
    std::uint8_t mask = 0;
    for (int q = 0; q < kWallSlots; ++q) {
      if (!used[q] && (held >> q & 1u)) slots[q].wall = -1;
      if (used[q]) mask |= std::uint8_t(1u << q);
    }
    // A sleeping grain wakes when a wall contact begins or ends (the plate reaching it).
    if (sleep_checks && mask != held) request_wake(std::uint32_t(i), std::uint32_t(i));
    wall_used[kk] = mask;  // the slots in contact are now the slots held
    if (mask) hits.push_back(std::uint32_t(kk));
  }
  if (batch.n > 0) wall_flush(batch);
  return contacts;
}

// The contact law over the batch's wall contacts (pair_batch.cpp, wall geometry); results back
// into their slots.
void Engine::Impl::wall_flush(WallBatch& batch) {
  detail::PairBatch& b = batch.b;
  const int n = batch.n;
  detail::evaluate_pair_batch(b, n, dt, batch_flags(/*wall=*/true));
  for (int c = 0; c < n; ++c) {
    WallSlot& sl = *batch.slot[c];
    sl.force_B = Vec3(b.fx[c], b.fy[c], b.fz[c]);
    sl.torque_B = Vec3(b.tix[c], b.tiy[c], b.tiz[c]);
    sl.s = Vec3(b.sx[c], b.sy[c], b.sz[c]);
    sl.theta_r = Vec3(b.rx[c], b.ry[c], b.rz[c]);
    sl.theta_t = b.tt[c];
  }
  batch.n = 0;
}

// Adds the wall forces and torques of the entries in hits (wall_range's) to their grains, slot by
// slot: a fixed order per grain, whatever the thread. Appends each contact's share of the wall
// outputs to out, its taxel found here (in parallel) rather than in the serial reduction.
void Engine::Impl::wall_add(const std::vector<std::uint32_t>& hits,
                            std::vector<WallContactOut>& out) {
  const std::size_t n_planes = def.planes.size();
  const bool any_taxels = !def.taxels.empty();
  out.clear();
  for (const std::uint32_t kk : hits) {
    const std::size_t i = wall_near[kk];
    const WallSlot* const slots = &wall_slots[std::size_t(kk) * kWallSlots];
    for (int q = 0; q < kWallSlots; ++q) {
      if (!(wall_used[kk] & (1u << q))) continue;
      const WallSlot& sl = slots[q];
      f[i] += sl.force_B;
      tau[i] += sl.torque_B;
      int taxel = -1;
      if (any_taxels && std::size_t(sl.wall) < n_planes)
        for (int k : taxels_of_plane[std::size_t(sl.wall)]) {
          const TaxelDef& tx = def.taxels[std::size_t(k)];
          if (in_square(sl.point_B - tx.centre_B, tx.normal_B, tx.size_m)) {
            taxel = k;
            break;
          }
        }
      out.push_back({sl.wall, taxel, -sl.force_B});
    }
  }
}

// Gas-jet forcing of grains [i0, i1) (docs/twin_physics.md, "Gas jet").
void Engine::Impl::jet_range(std::size_t i0, std::size_t i1) {
  for (const GasJetPulseDef& g : def.gas_jets) {
    if (t < g.t_open_s || t >= g.t_open_s + g.open_s) continue;
    const double p_t = g.pressure_pa * std::exp(-(t - g.t_open_s) / g.decay_time_s);
    const double cos_half = std::cos(g.half_angle_rad);
    for (std::size_t i = i0; i < i1; ++i) {
      if (!dynamic_state(state[i])) continue;  // a sleeping grain feels it (and wakes)
      const Vec3 d = x[i] - g.nozzle_B;
      const double dist = d.norm();
      if (dist <= 0.0 || d.dot(g.direction_B) < cos_half * dist) continue;
      const double q = dist / g.length_scale_m;
      const double p = p_t / (1.0 + q * q);
      f[i] += (p * std::numbers::pi * r[i] * r[i] / dist) * d;
    }
  }
}

// Adds one thread's wall contacts to the wall outputs; thread 0 clears them first. Called by each
// thread of the force pass in thread order (compute_forces chains them by flags), so the sums are
// taken in grain order, as in one serial pass (wall_near is sorted, and the threads' lists cover
// increasing ranges of it): bit-identical for any thread count. The lists are compact (one entry
// per contact, written by wall_add): reading the slots themselves here had cost a cache miss per
// contact on another core's grains (3 % of a 2-thread step on the jammed bed, 3,700 contacts).
void Engine::Impl::reduce_wall_outputs(int tid) {
  if (tid == 0) {
    std::fill(plane_force.begin(), plane_force.end(), Vec3::Zero());
    std::fill(taxel_force.begin(), taxel_force.end(), TaxelForce{});
    plate_force.setZero();
  }
  const std::size_t n_planes = def.planes.size();
  for (const WallContactOut& c : wall_out[std::size_t(tid)]) {
    if (std::size_t(c.wall) == n_planes) {
      plate_force += c.on_wall_B;
      continue;
    }
    plane_force[std::size_t(c.wall)] += c.on_wall_B;
    if (c.taxel < 0) continue;
    const TaxelDef& tx = def.taxels[std::size_t(c.taxel)];
    TaxelForce& tf = taxel_force[std::size_t(c.taxel)];
    tf.fn_n += -c.on_wall_B.dot(tx.normal_B);  // compression: the wall is pushed outwards
    tf.fs1_n += c.on_wall_B.dot(tx.shear1_B);
    tf.fs2_n += c.on_wall_B.dot(tx.shear2_B);
  }
}

}  // namespace aosat::twin
