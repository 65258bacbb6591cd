// Neighbour search: a uniform cell grid sized for the typical (small) grain, every grain inserted
// in all cells its skin-expanded box overlaps, so a 10:1 size ratio costs a few hundred cells per
// big grain instead of a grid sized for the big ones; a pair is tested only in the first cell
// both boxes share (no duplicates). The result is a half Verlet list (i < j, sorted) with skin,
// rebuilt when a grain has moved more than half the skin (Allen & Tildesley, ch. 5.3).
// Contact history is carried across rebuilds by merging the sorted lists.
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "engine_impl.hpp"

namespace aosat::twin {

bool Engine::Impl::needs_rebuild() const {
  const double lim2 = 0.25 * skin_m * skin_m;
  const std::int64_t nn = std::int64_t(x.size());
  int rebuild = 0;
#pragma omp parallel for num_threads(threads) schedule(static) if (nn >= kParallelMin) \
    reduction(|                                                                        \
              : rebuild)
  for (std::int64_t ii = 0; ii < nn; ++ii) {
    const std::size_t i = std::size_t(ii);
    if (state[i] == GrainState::active && (x[i] - x_ref[i]).squaredNorm() > lim2) rebuild = 1;
  }
  return rebuild != 0;
}

void Engine::Impl::build_neighbour_list(const std::vector<Vec3>& pos, const PairList* old_in) {
  const PhaseTimer timer(phase_s[3]);
  const std::size_t n = pos.size();
  // The current list becomes the history source; the new one is written into the buffers of the
  // list before it (list_spare), which keep their capacity: no allocation and no serial zeroing
  // of fresh pages per rebuild once the list has stopped growing.
  if (old_in == &list) {
    std::swap(list, list_spare);
    old_in = &list_spare;
  }
  list.start.resize(n + 1);
  list.start[0] = 0;
  x_ref.resize(n);
  list_valid = true;
  ++rebuilds;

  // Every pass below runs in one parallel region, each thread on the same contiguous block of
  // grains, so the build scales with the threads instead of leaving its serial parts (extent,
  // counting sort, prefix sums, list copy) to one core: they had been a third of the build time
  // at 2 threads on the peer's bed20k scene. The list itself does not depend on the thread
  // count: it holds every pair within r_i + r_j + skin, sorted by (i, j); only the cell size
  // (from a sum of radii whose rounding follows the thread count) may differ, and no pair depends
  // on the grid.
  const int nt_want = std::int64_t(n) >= kParallelMin ? std::max(1, threads) : 1;
  thread_pairs.resize(std::size_t(nt_want));
  thread_cell_count.resize(std::size_t(nt_want));
  struct Extent {
    double r_min = std::numeric_limits<double>::infinity(), r_sum = 0.0;
    std::size_t count = 0, pairs = 0, cell_entries = 0, grain_entries = 0;
    Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity());
    Vec3 hi = -Vec3::Constant(std::numeric_limits<double>::infinity());
  };
  std::vector<Extent> part(static_cast<std::size_t>(nt_want));
  // Shared results of the passes, written by one thread between barriers.
  double cell = 0.0, inv_cell = 0.0;
  Eigen::Array3i dims(1, 1, 1);
  Vec3 lo = Vec3::Zero();
  std::size_t n_cells = 0;
  bool empty = false;
#pragma omp parallel num_threads(nt_want)
  {
    const int tid = omp_get_thread_num();
    const int nt = omp_get_num_threads();
    // The blocks of the force pass when they fit, so a thread builds the part of the list it
    // will read every step and the list's cache lines start out on its core.
    const auto [b0, b1] = thread_block(split_grains, n, tid, nt);
    Extent& mine = part[std::size_t(tid)];
    {
      // Summed in a local: the threads' entries of `part` share cache lines.
      Extent e;
      for (std::size_t i = b0; i < b1; ++i) {
        x_ref[i] = pos[i];
        if (state[i] == GrainState::removed) continue;
        e.r_min = std::min(e.r_min, r[i]);
        e.r_sum += r[i];
        ++e.count;
        // r[i] only here; the skin's half is added below, once the smallest radius is known.
        e.lo = e.lo.cwiseMin(pos[i] - Vec3::Constant(r[i]));
        e.hi = e.hi.cwiseMax(pos[i] + Vec3::Constant(r[i]));
      }
      mine = e;
    }
#pragma omp barrier
#pragma omp single
    {
      Extent all;
      for (const Extent& e : part) {  // in thread order
        all.r_min = std::min(all.r_min, e.r_min);
        all.r_sum += e.r_sum;
        all.count += e.count;
        all.lo = all.lo.cwiseMin(e.lo);
        all.hi = all.hi.cwiseMax(e.hi);
      }
      const std::size_t count = all.count;
      empty = count == 0;
      skin_m = empty ? 0.0 : def.skin_over_min_radius * all.r_min;
      if (!empty) {
        const double half = 0.5 * skin_m;
        lo = all.lo - Vec3::Constant(half);
        const Vec3 hi = all.hi + Vec3::Constant(half);
        // Two mean diameters plus the skin: smaller cells (one diameter) made every grain
        // visit twice as many cells (and a big grain hundreds) for the same candidates;
        // measured 40 % less build time on the peer's bed20k and dense100k scenes, 5 or more
        // diameters no better.
        cell = 4.0 * (all.r_sum / double(count)) + skin_m;
        const double max_cells = 4.0 * double(count) + 64.0;
        for (;;) {
          for (int a = 0; a < 3; ++a) dims[a] = std::max(1, int(std::ceil((hi[a] - lo[a]) / cell)));
          if (double(dims[0]) * dims[1] * dims[2] <= max_cells) break;
          cell *= 1.26;  // a grain far away (escaped) must not blow up the grid
        }
        inv_cell = 1.0 / cell;
        n_cells = std::size_t(dims[0]) * dims[1] * dims[2];
        cell_range.resize(n);
        cell_start.resize(n_cells + 1);
        grain_slot_start.resize(n);
      }
    }  // implicit barrier
    if (!empty) {
      const double half = 0.5 * skin_m;
      auto cell_of = [&](double c, int a) {
        return std::clamp(int(std::floor((c - lo[a]) * inv_cell)), 0, dims[a] - 1);
      };
      auto cell_index = [&](int cx, int cy, int cz) {
        return (std::size_t(cz) * dims[1] + cy) * dims[0] + cx;
      };
      // Each grain's cell range, computed once per build (the candidate loop needs its
      // partner's range for the first-shared-cell test), and the thread's count per cell.
      std::vector<std::uint32_t>& cnt = thread_cell_count[std::size_t(tid)];
      cnt.assign(n_cells, 0);
      std::uint32_t block_entries = 0;  // the block's (grain, cell) entries so far
      for (std::size_t i = b0; i < b1; ++i) {
        grain_slot_start[i] = block_entries;
        if (state[i] == GrainState::removed) continue;
        auto& cr = cell_range[i];
        for (int a = 0; a < 3; ++a) {
          cr[a] = cell_of(pos[i][a] - r[i] - half, a);
          cr[3 + a] = cell_of(pos[i][a] + r[i] + half, a);
        }
        for (int cz = cr[2]; cz <= cr[5]; ++cz)
          for (int cy = cr[1]; cy <= cr[4]; ++cy)
            for (int cx = cr[0]; cx <= cr[3]; ++cx) ++cnt[cell_index(cx, cy, cz)];
        block_entries += std::uint32_t(cr[3] - cr[0] + 1) * std::uint32_t(cr[4] - cr[1] + 1) *
                         std::uint32_t(cr[5] - cr[2] + 1);
      }
      mine.grain_entries = block_entries;
#pragma omp barrier
      // Counting sort of (cell, grain), the prefix over cells split between the threads: within
      // a cell, thread t's entries follow those of the threads before it, so grains enter each
      // cell in increasing index. cnt[c] becomes the thread's next slot in cell c.
      const std::size_t c0 = n_cells * std::size_t(tid) / std::size_t(nt);
      const std::size_t c1 = n_cells * std::size_t(tid + 1) / std::size_t(nt);
      std::size_t in_range = 0;
      for (std::size_t c = c0; c < c1; ++c)
        for (int t = 0; t < nt; ++t) in_range += thread_cell_count[std::size_t(t)][c];
      mine.cell_entries = in_range;
#pragma omp barrier
      std::size_t at = 0;
      for (int t = 0; t < tid; ++t) at += part[std::size_t(t)].cell_entries;
      for (std::size_t c = c0; c < c1; ++c) {
        cell_start[c] = std::uint32_t(at);
        for (int t = 0; t < nt; ++t) {
          std::uint32_t& k = thread_cell_count[std::size_t(t)][c];
          const std::uint32_t here = k;
          k = std::uint32_t(at);
          at += here;
        }
      }
      if (tid == nt - 1) cell_start[n_cells] = std::uint32_t(at);
#pragma omp barrier
#pragma omp single
      {
        cell_grains.resize(cell_start[n_cells]);
        grain_slots.resize(cell_start[n_cells]);
      }
      std::size_t slot_offset = 0;  // the blocks before this one's entries in grain_slots
      for (int t = 0; t < tid; ++t) slot_offset += part[std::size_t(t)].grain_entries;
      std::uint32_t* const slots_of_block = grain_slots.data() + slot_offset;
      for (std::size_t i = b0; i < b1; ++i) {
        if (state[i] == GrainState::removed) continue;
        const auto& cr = cell_range[i];
        std::uint32_t* out = slots_of_block + grain_slot_start[i];
        for (int cz = cr[2]; cz <= cr[5]; ++cz)
          for (int cy = cr[1]; cy <= cr[4]; ++cy)
            for (int cx = cr[0]; cx <= cr[3]; ++cx) {
              const std::uint32_t at = cnt[cell_index(cx, cy, cz)]++;
              cell_grains[at] = std::uint32_t(i);
              *out++ = at;
            }
      }
#pragma omp barrier

      // Candidate pairs per grain of the block, into the thread's buffer (so concatenating the
      // buffers in thread order gives the list sorted by i whatever the thread count).
      std::vector<std::uint32_t>& buf = thread_pairs[std::size_t(tid)];
      std::uint32_t* const counts = list.start.data();  // counts[i + 1], prefix-summed below
      std::size_t used = 0;  // buf[0, used) holds this thread's candidates; the rest is room
      for (std::size_t i = b0; i < b1; ++i) {
        counts[i + 1] = 0;
        if (state[i] == GrainState::removed) continue;
        const bool frozen_i = state[i] == GrainState::frozen;
        const auto& cr = cell_range[i];
        const Vec3 pi = pos[i];
        const double cut_i = r[i] + skin_m;
        const std::size_t first = used;
        const std::uint32_t* my_slot = slots_of_block + grain_slot_start[i];
        for (int cz = cr[2]; cz <= cr[5]; ++cz)
          for (int cy = cr[1]; cy <= cr[4]; ++cy)
            for (int cx = cr[0]; cx <= cr[3]; ++cx) {
              const std::size_t c = cell_index(cx, cy, cz);
              const std::uint32_t* const cell_end = cell_grains.data() + cell_start[c + 1];
              // Grains enter a cell in increasing index: those after i follow i's own entry
              // (where the fill put it; a binary search here had been a sixth of the build).
              const std::uint32_t* q = cell_grains.data() + *my_slot++ + 1;
              if (buf.size() < used + std::size_t(cell_end - q))
                buf.resize(std::max(2 * buf.size(), used + std::size_t(cell_end - q)));
              std::uint32_t* const out = buf.data();
              // Branch-free: every test is evaluated and the candidate kept or overwritten
              // (the tests' outcomes are close to random, so branches would mispredict).
              for (; q < cell_end; ++q) {
                const std::uint32_t j = *q;
                const auto& dj = cell_range[j];
                const double dx = pos[j].x() - pi.x(), dy = pos[j].y() - pi.y(),
                             dz = pos[j].z() - pi.z();
                const double cut = cut_i + r[j];
                // Only in the first cell both boxes share (no duplicates); two frozen grains
                // never interact.
                const bool keep = (dx * dx + dy * dy + dz * dz < cut * cut) &
                                  (std::max(cr[0], dj[0]) == cx) & (std::max(cr[1], dj[1]) == cy) &
                                  (std::max(cr[2], dj[2]) == cz) &
                                  !(frozen_i & (state[j] == GrainState::frozen));
                out[used] = j;
                used += keep ? 1 : 0;
              }
            }
        std::sort(buf.begin() + std::ptrdiff_t(first), buf.begin() + std::ptrdiff_t(used));
        counts[i + 1] = std::uint32_t(used - first);
      }
      mine.pairs = used;
      // The block's prefix sum, offset by the pairs of the blocks before it.
#pragma omp barrier
      std::size_t offset = 0;
      for (int t = 0; t < tid; ++t) offset += part[std::size_t(t)].pairs;
      {
        std::uint32_t run = std::uint32_t(offset);
        for (std::size_t i = b0; i < b1; ++i) {
          run += counts[i + 1];
          counts[i + 1] = run;
        }
      }
#pragma omp single
      {
        std::size_t m_pairs = 0;
        for (const Extent& e : part) m_pairs += e.pairs;
        list.resize_for_overwrite(m_pairs);
      }  // implicit barrier (and list.start complete)
      const std::size_t k0 = offset, k1 = offset + used;
      std::copy(buf.begin(), buf.begin() + std::ptrdiff_t(used),
                list.j.begin() + std::ptrdiff_t(k0));
      std::fill(list.s.begin() + std::ptrdiff_t(k0), list.s.begin() + std::ptrdiff_t(k1),
                Vec3::Zero());
      std::fill(list.theta_r.begin() + std::ptrdiff_t(k0),
                list.theta_r.begin() + std::ptrdiff_t(k1), Vec3::Zero());
      std::fill(list.theta_t.begin() + std::ptrdiff_t(k0),
                list.theta_t.begin() + std::ptrdiff_t(k1), 0.0);
      std::fill(list.touching.begin() + std::ptrdiff_t(k0),
                list.touching.begin() + std::ptrdiff_t(k1), std::uint8_t(0));
      for (std::size_t i = b0; i < b1; ++i)
        std::fill(list.i.begin() + list.start[i], list.i.begin() + list.start[i + 1],
                  std::uint32_t(i));
      // Carry the history of the block's pairs that were in the old list (both sorted by j
      // within i).
      if (old_in && old_in->size() > 0) {
        const PairList& o = *old_in;
        const std::size_t n_old = o.start.size() - 1;
        for (std::size_t i = b0; i < std::min(b1, n_old); ++i) {
          std::uint32_t a = o.start[i];
          const std::uint32_t a1 = o.start[i + 1];
          for (std::uint32_t k = list.start[i]; k < list.start[i + 1] && a < a1; ++k) {
            while (a < a1 && o.j[a] < list.j[k]) ++a;
            if (a < a1 && o.j[a] == list.j[k]) {
              list.s[k] = o.s[a];
              list.theta_r[k] = o.theta_r[a];
              list.theta_t[k] = o.theta_t[a];
              list.touching[k] = o.touching[a];
            }
          }
        }
      }
    }
  }
  if (empty) {
    std::fill(list.start.begin(), list.start.end(), 0u);
    list.resize_for_overwrite(0);
  }
  build_wall_candidates(pos);
  if (sleep_on()) build_reverse_pairs();
}

}  // namespace aosat::twin
