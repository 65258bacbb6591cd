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
  // The old list is moved aside so its history can be merged into the new one.
  PairList old;
  if (old_in == &list) {
    old = std::move(list);
    old_in = &old;
  }
  list = PairList{};
  list.start.assign(n + 1, 0);
  x_ref = pos;
  list_valid = true;
  ++rebuilds;

  double r_min = std::numeric_limits<double>::infinity(), r_sum = 0.0;
  std::size_t count = 0;
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity());
  Vec3 hi = -lo;
  for (std::size_t i = 0; i < n; ++i) {
    if (state[i] == GrainState::removed) continue;
    r_min = std::min(r_min, r[i]);
    r_sum += r[i];
    ++count;
  }
  if (count == 0) {
    skin_m = 0.0;
    build_wall_candidates(pos);
    return;
  }
  skin_m = def.skin_over_min_radius * r_min;
  const double half = 0.5 * skin_m;
  for (std::size_t i = 0; i < n; ++i) {
    if (state[i] == GrainState::removed) continue;
    lo = lo.cwiseMin(pos[i] - Vec3::Constant(r[i] + half));
    hi = hi.cwiseMax(pos[i] + Vec3::Constant(r[i] + half));
  }
  // Two mean diameters plus the skin: smaller cells (one diameter) made every grain visit
  // twice as many cells (and a big grain hundreds) for the same candidates; measured 40 % less
  // build time on the peer's bed20k and dense100k scenes, 5 or more diameters no better.
  double cell = 4.0 * (r_sum / double(count)) + skin_m;
  Eigen::Array3i dims;
  const double max_cells = 4.0 * double(count) + 64.0;
  for (;;) {
    for (int a = 0; a < 3; ++a) dims[a] = std::max(1, int(std::ceil((hi[a] - lo[a]) / cell)));
    if (double(dims[0]) * dims[1] * dims[2] <= max_cells) break;
    cell *= 1.26;  // a grain far away (escaped) must not blow up the grid
  }
  const double inv_cell = 1.0 / cell;
  auto cell_of = [&](double c, int a) {
    return std::clamp(int(std::floor((c - lo[a]) * inv_cell)), 0, dims[a] - 1);
  };
  // Each grain's cell range, computed once per build (the candidate loop needs its partner's
  // range for the first-shared-cell test).
  cell_range.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (state[i] == GrainState::removed) continue;
    for (int a = 0; a < 3; ++a) {
      cell_range[i][a] = cell_of(pos[i][a] - r[i] - half, a);
      cell_range[i][3 + a] = cell_of(pos[i][a] + r[i] + half, a);
    }
  }
  auto range = [&](std::size_t i, Eigen::Array3i& c0, Eigen::Array3i& c1) {
    const auto& cr = cell_range[i];
    c0 = Eigen::Array3i(cr[0], cr[1], cr[2]);
    c1 = Eigen::Array3i(cr[3], cr[4], cr[5]);
  };
  const std::size_t n_cells = std::size_t(dims[0]) * dims[1] * dims[2];
  auto cell_index = [&](int cx, int cy, int cz) {
    return (std::size_t(cz) * dims[1] + cy) * dims[0] + cx;
  };

  // Counting sort of (cell, grain); grains enter each cell in increasing index.
  cell_start.assign(n_cells + 1, 0);
  for (std::size_t i = 0; i < n; ++i) {
    if (state[i] == GrainState::removed) continue;
    Eigen::Array3i c0, c1;
    range(i, c0, c1);
    for (int cz = c0[2]; cz <= c1[2]; ++cz)
      for (int cy = c0[1]; cy <= c1[1]; ++cy)
        for (int cx = c0[0]; cx <= c1[0]; ++cx) ++cell_start[cell_index(cx, cy, cz) + 1];
  }
  for (std::size_t c = 0; c < n_cells; ++c) cell_start[c + 1] += cell_start[c];
  cell_grains.resize(cell_start[n_cells]);
  {
    std::vector<std::uint32_t> fill(cell_start.begin(), cell_start.end() - 1);
    for (std::size_t i = 0; i < n; ++i) {
      if (state[i] == GrainState::removed) continue;
      Eigen::Array3i c0, c1;
      range(i, c0, c1);
      for (int cz = c0[2]; cz <= c1[2]; ++cz)
        for (int cy = c0[1]; cy <= c1[1]; ++cy)
          for (int cx = c0[0]; cx <= c1[0]; ++cx)
            cell_grains[fill[cell_index(cx, cy, cz)]++] = std::uint32_t(i);
    }
  }

  // Candidate pairs per grain, each thread on a contiguous block of i (so concatenating the
  // thread buffers in thread order gives the list sorted by i whatever the thread count).
  const int n_threads = std::max(1, threads);
  thread_pairs.resize(std::size_t(n_threads));
  for (auto& b : thread_pairs) b.clear();
  std::vector<std::uint32_t>& counts = list.start;  // counts[i + 1], prefix-summed below
#pragma omp parallel num_threads(n_threads) if (n >= std::size_t(kParallelMin))
  {
    const int tid = omp_get_thread_num();
    const int nt = omp_get_num_threads();
    const std::size_t b0 = n * std::size_t(tid) / std::size_t(nt);
    const std::size_t b1 = n * std::size_t(tid + 1) / std::size_t(nt);
    std::vector<std::uint32_t>& buf = thread_pairs[std::size_t(tid)];
    std::size_t used = 0;  // buf[0, used) holds this thread's candidates; the rest is room
    for (std::size_t i = b0; i < b1; ++i) {
      if (state[i] == GrainState::removed) continue;
      const bool frozen_i = state[i] == GrainState::frozen;
      Eigen::Array3i c0, c1;
      range(i, c0, c1);
      const Vec3 pi = pos[i];
      const double cut_i = r[i] + skin_m;
      const std::size_t first = used;
      for (int cz = c0[2]; cz <= c1[2]; ++cz)
        for (int cy = c0[1]; cy <= c1[1]; ++cy)
          for (int cx = c0[0]; cx <= c1[0]; ++cx) {
            const std::size_t c = cell_index(cx, cy, cz);
            const std::uint32_t* const cell_end = cell_grains.data() + cell_start[c + 1];
            // Grains enter a cell in increasing index: those after i start here.
            const std::uint32_t* q = std::upper_bound(
                static_cast<const std::uint32_t*>(cell_grains.data()) + cell_start[c], cell_end,
                std::uint32_t(i));
            if (buf.size() < used + std::size_t(cell_end - q))
              buf.resize(std::max(2 * buf.size(), used + std::size_t(cell_end - q)));
            std::uint32_t* const out = buf.data();
            // Branch-free: every test is evaluated and the candidate kept or overwritten (the
            // tests' outcomes are close to random, so branches would mispredict).
            for (; q < cell_end; ++q) {
              const std::uint32_t j = *q;
              const auto& dj = cell_range[j];
              const double dx = pos[j].x() - pi.x(), dy = pos[j].y() - pi.y(),
                           dz = pos[j].z() - pi.z();
              const double cut = cut_i + r[j];
              // Only in the first cell both boxes share (no duplicates); two frozen grains
              // never interact.
              const bool keep = (dx * dx + dy * dy + dz * dz < cut * cut) &
                                (std::max(c0[0], dj[0]) == cx) & (std::max(c0[1], dj[1]) == cy) &
                                (std::max(c0[2], dj[2]) == cz) &
                                !(frozen_i & (state[j] == GrainState::frozen));
              out[used] = j;
              used += keep ? 1 : 0;
            }
          }
      std::sort(buf.begin() + std::ptrdiff_t(first), buf.begin() + std::ptrdiff_t(used));
      counts[i + 1] = std::uint32_t(used - first);
    }
    buf.resize(used);
  }
  for (std::size_t i = 0; i < n; ++i) list.start[i + 1] += list.start[i];
  const std::size_t m_pairs = list.start[n];
  list.resize_pairs(m_pairs);
  {
    std::size_t at = 0;
    for (int t = 0; t < n_threads; ++t) {
      std::copy(thread_pairs[std::size_t(t)].begin(), thread_pairs[std::size_t(t)].end(),
                list.j.begin() + std::ptrdiff_t(at));
      at += thread_pairs[std::size_t(t)].size();
    }
    for (std::size_t i = 0; i < n; ++i)
      std::fill(list.i.begin() + list.start[i], list.i.begin() + list.start[i + 1],
                std::uint32_t(i));
  }
  // Carry the history of pairs that were in the old list (both sorted by j within i).
  if (old_in && old_in->size() > 0) {
    const PairList& o = *old_in;
    const std::size_t n_old = o.start.size() - 1;
    const std::int64_t nn = std::int64_t(std::min(n, n_old));
#pragma omp parallel for num_threads(n_threads) schedule(static) if (nn >= kParallelMin)
    for (std::int64_t ii = 0; ii < nn; ++ii) {
      const std::size_t i = std::size_t(ii);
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
  build_wall_candidates(pos);
}

}  // namespace aosat::twin
