// GrainSample::sort_spatially: a permutation (every grain keeps its own id, size, state), in
// slabs of cells across the longest extent, Z-order within a slab (so grains in one cell are
// contiguous, neighbours are near in memory, and any split of the order into contiguous blocks
// meets on one slab), and a bad cell size is refused naming it.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <map>
#include <random>
#include <vector>

#include "aosat/twin/grain_sample.hpp"

using namespace aosat::twin;

namespace {
GrainSample random_sample(std::size_t n, std::uint32_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 0.1);
  GrainSample g;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d x(u(rng), u(rng), 2.0 * u(rng));
    g.push(std::int64_t(i) + 1, int(i % 3), 0.0005 + 0.01 * u(rng), 3000.0 + double(i), x,
           Eigen::Vector3d(u(rng), 0, 0), Eigen::Vector3d(0, u(rng), 0));
  }
  return g;
}
}  // namespace

TEST_CASE("sort_spatially permutes whole grains", "[twin][grain_sample]") {
  GrainSample g = random_sample(5000, 3);
  const GrainSample before = g;
  g.sort_spatially(0.004);
  REQUIRE(g.size() == before.size());
  std::map<std::int64_t, std::size_t> where;
  for (std::size_t i = 0; i < before.size(); ++i) where[before.id[i]] = i;
  REQUIRE(where.size() == before.size());
  std::size_t moved = 0;
  for (std::size_t k = 0; k < g.size(); ++k) {
    const std::size_t i = where.at(g.id[k]);
    moved += i != k;
    CHECK(g.material[k] == before.material[i]);
    CHECK(g.radius_m[k] == before.radius_m[i]);
    CHECK(g.density_kg_m3[k] == before.density_kg_m3[i]);
    CHECK(g.position_B_m[k] == before.position_B_m[i]);
    CHECK(g.velocity_B_m_s[k] == before.velocity_B_m_s[i]);
    CHECK(g.omega_B_rad_s[k] == before.omega_B_rad_s[i]);
  }
  CHECK(moved > g.size() / 2);
}

TEST_CASE("sort_spatially keeps each cell's grains together and neighbours near in memory",
          "[twin][grain_sample]") {
  GrainSample g = random_sample(20000, 5);
  const double cell = 0.005;
  const auto mean_gap = [&](const GrainSample& s) {
    double sum = 0;
    for (std::size_t k = 1; k < s.size(); ++k)
      sum += (s.position_B_m[k] - s.position_B_m[k - 1]).norm();
    return sum / double(s.size() - 1);
  };
  const double gap_before = mean_gap(g);
  g.sort_spatially(cell);
  // Grains sharing a cell are contiguous: each cell appears as one run.
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9);
  for (const auto& x : g.position_B_m) lo = lo.cwiseMin(x);
  std::map<std::array<long, 3>, int> runs;
  std::array<long, 3> prev{-1, -1, -1};
  for (const auto& x : g.position_B_m) {
    const std::array<long, 3> c{long(std::floor((x.x() - lo.x()) / cell)),
                                long(std::floor((x.y() - lo.y()) / cell)),
                                long(std::floor((x.z() - lo.z()) / cell))};
    if (c != prev) ++runs[c];
    prev = c;
  }
  for (const auto& [c, n] : runs) CHECK(n == 1);
  // Memory neighbours are space neighbours: the mean distance between consecutive grains
  // drops from about a third of the box to a few cells.
  const double gap_after = mean_gap(g);
  INFO("mean gap " << gap_before << " m -> " << gap_after << " m");
  CHECK(gap_after < 0.1 * gap_before);
  CHECK(gap_after < 3.0 * cell);
}

TEST_CASE("sort_spatially orders slabs across the longest extent, so blocks meet on a plane",
          "[twin][grain_sample]") {
  // random_sample's box is 0.1 x 0.1 x 0.2 m: the slabs are across z.
  GrainSample g = random_sample(20000, 7);
  const double cell = 0.004;
  g.sort_spatially(cell);
  double z_lo = 1e9;
  for (const auto& x : g.position_B_m) z_lo = std::min(z_lo, x.z());
  std::vector<long> slab(g.size());
  for (std::size_t k = 0; k < g.size(); ++k)
    slab[k] = long(std::floor((g.position_B_m[k].z() - z_lo) / cell));
  CHECK(std::is_sorted(slab.begin(), slab.end()));
  CHECK(slab.back() == 49);  // 0.2 m in 4 mm slabs
  // Any cut of the order into two blocks (the engine's threads' blocks) shares at most one slab:
  // the blocks lie on either side of a plane, give or take that slab.
  for (const std::size_t cut : {std::size_t(5000), std::size_t(10000), std::size_t(12345)}) {
    const long last_of_first = *std::max_element(slab.begin(), slab.begin() + long(cut));
    const long first_of_second = *std::min_element(slab.begin() + long(cut), slab.end());
    CHECK(last_of_first <= first_of_second);
    CHECK(first_of_second - last_of_first <= 1);
  }
}

TEST_CASE("sort_spatially refuses a cell that is not positive", "[twin][grain_sample]") {
  GrainSample g = random_sample(10, 1);
  CHECK_THROWS_WITH(g.sort_spatially(0.0), Catch::Contains("cell_m"));
  CHECK_THROWS_WITH(g.sort_spatially(-1.0), Catch::Contains("cell_m"));
  CHECK_THROWS_WITH(g.sort_spatially(std::nan("")), Catch::Contains("cell_m"));
}
