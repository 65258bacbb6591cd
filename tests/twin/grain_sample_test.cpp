// GrainSample::sort_spatially: a permutation (every grain keeps its own id, size, state), in
// Z-order of its cells (so grains in one cell are contiguous and neighbours are near in memory),
// and a bad cell size is refused naming it.
#include <catch2/catch.hpp>
#include <cmath>
#include <map>
#include <random>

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

TEST_CASE("sort_spatially puts grains in Z-order of their cells", "[twin][grain_sample]") {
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

TEST_CASE("sort_spatially refuses a cell that is not positive", "[twin][grain_sample]") {
  GrainSample g = random_sample(10, 1);
  CHECK_THROWS_WITH(g.sort_spatially(0.0), Catch::Contains("cell_m"));
  CHECK_THROWS_WITH(g.sort_spatially(-1.0), Catch::Contains("cell_m"));
  CHECK_THROWS_WITH(g.sort_spatially(std::nan("")), Catch::Contains("cell_m"));
}
