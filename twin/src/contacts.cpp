// Engine::contacts (engine.hpp): the contacts of the last force pass, gathered after the step from
// what the pass keeps for its own sums: the j sides of the touching pairs (pair_forces.cpp, with
// each pair's i in their padding) and the wall slots (walls.cpp). Nothing here runs inside a step.
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <tuple>

#include "engine_impl.hpp"

namespace aosat::twin {
namespace {

// The force on i split along the unit normal n and across it. The tangential force of the law is
// built in the plane normal to n (pair_batch.cpp, plane_spring), so the split recovers the two
// parts of the law to round-off.
void split_force(const Vec3& force_i, const Vec3& n, ContactRecord& c) {
  c.normal_B = n;
  c.force_normal_B_n = force_i.dot(n) * n;
  c.force_tangential_B_n = force_i - c.force_normal_B_n;
}

}  // namespace

template <class Visit>
void Engine::Impl::visit_contacts(Visit&& visit) const {
  if (!(forces_valid && contact_threads > 0))
    throw std::logic_error(
        "Engine::contacts: no force pass since the engine was made, restored or given a grain; "
        "run a step first");
  // Grain-grain: every touching pair of the pass is in exactly one list, own or later.
  for (int t = 0; t < contact_threads; ++t) {
    for (const auto* lists : {&pair_side_j, &pair_cross_j}) {
      for (const PairSideJ& e : (*lists)[std::size_t(t)]) {
        // The same arithmetic as pair_phase1 / pair_flush: d = x_j - x_i, overlap iff
        // |d|^2 < (r_i + r_j)^2; the rest shared only the dashpot of a neighbouring half step.
        const std::uint32_t i = e.i, j = e.j;
        const double dx = x[j].x() - x[i].x(), dy = x[j].y() - x[i].y(), dz = x[j].z() - x[i].z();
        const double dist2 = dx * dx + dy * dy + dz * dz;
        const double rs = r[i] + r[j];
        if (dist2 >= rs * rs) continue;
        const double dist = std::sqrt(dist2);
        visit(i, j, -1, rs - dist, Vec3(dx, dy, dz) / dist, -e.force);
      }
    }
  }
  // Dormant pairs (EngineDef::sleep: both grains at rest, not evaluated by the pass): their
  // force at rest, which is what the pass would have found.
  if (def.sleep.enabled) {
    for (std::size_t k = 0; k < list.size(); ++k) {
      const std::uint32_t i = list.i[k], j = list.j[k];
      if (state[i] == GrainState::active || state[j] == GrainState::active) continue;
      Vec3 f_i, t_i, t_j;
      if (!resting_pair_force(k, f_i, t_i, t_j)) continue;
      const Vec3 d = x[j] - x[i];
      const double dist = d.norm();
      visit(i, j, -1, r[i] + r[j] - dist, Vec3(d / dist), f_i);
    }
  }
  // Grain-wall: the slots in contact at the pass (wall_used), overlapping.
  const std::size_t n_planes = def.planes.size();
  for (std::size_t kk = 0; kk < wall_near.size(); ++kk) {
    const std::uint32_t i = wall_near[kk];
    const WallSlot* slots = &wall_slots[kk * kWallSlots];
    for (int q = 0; q < kWallSlots; ++q) {
      const WallSlot& sl = slots[q];
      if (!(wall_used[kk] >> q & 1u) || sl.wall < 0 || !(sl.overlap_m > 0.0)) continue;
      // Towards the wall: a plane's inward normal reversed; the plate's closest point.
      const Vec3 n = std::size_t(sl.wall) < n_planes
                         ? Vec3(-def.planes[std::size_t(sl.wall)].normal_B)
                         : Vec3((sl.point_B - x[i]).normalized());
      visit(i, 0u, sl.wall, sl.overlap_m, n, sl.force_B);
    }
  }
}

bool Engine::has_contacts() const {
  return impl_->forces_valid && impl_->contact_threads > 0;
}

std::vector<ContactRecord> Engine::contacts() const {
  std::vector<ContactRecord> out;
  impl_->visit_contacts([&](std::uint32_t i, std::uint32_t j, std::int32_t wall, double overlap,
                            const Vec3& n, const Vec3& force_i) {
    ContactRecord& c = out.emplace_back();
    c.i = i;
    c.j = j;
    c.wall = wall;
    c.overlap_m = overlap;
    split_force(force_i, n, c);
  });
  std::sort(out.begin(), out.end(), [](const ContactRecord& a, const ContactRecord& b) {
    const auto key = [](const ContactRecord& c) {
      return std::tuple(c.i, c.wall >= 0, c.wall >= 0 ? std::uint32_t(c.wall) : c.j);
    };
    return key(a) < key(b);
  });
  return out;
}

ContactCounts Engine::contact_counts() const {
  ContactCounts counts;
  impl_->visit_contacts(
      [&](std::uint32_t, std::uint32_t, std::int32_t wall, double, const Vec3&, const Vec3&) {
        ++(wall < 0 ? counts.grain_grain : counts.grain_wall);
      });
  return counts;
}

}  // namespace aosat::twin
