// The sparse shortest-augmenting-path assignment (reconstruct/src/sparse_lap.cpp) against the
// dense Kuhn-Munkres solver on random gated problems: the same optimal total cost.
#include "sparse_lap.hpp"

#include <catch2/catch.hpp>
#include <random>

#include "aosat/reconstruct/track_metrics.hpp"

using namespace aosat::reconstruct;

TEST_CASE("sparse LAP with no-match costs reaches the dense optimum", "[lap]") {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 3.0);
  std::bernoulli_distribution keep(0.25);
  for (int rep = 0; rep < 200; ++rep) {
    const int rows = 1 + rep % 13, cols = 1 + (rep * 7) % 11;
    std::vector<detail::LapEdge> edges;
    std::vector<double> no_match(rows);
    const double big = 1e6;
    // Dense twin: cols real columns then one dummy per row.
    std::vector<std::vector<double>> dense(rows, std::vector<double>(cols + rows, big));
    for (int r = 0; r < rows; ++r) {
      no_match[r] = 1.0 + u(rng);
      dense[r][cols + r] = no_match[r];
      for (int c = 0; c < cols; ++c)
        if (keep(rng)) {
          const double w = u(rng);
          edges.push_back({r, c, w});
          dense[r][c] = w;
        }
    }
    const auto sparse = detail::solve_sparse_lap(rows, cols, edges, no_match);
    const auto ref = assign_min_cost(dense);
    double cs = 0, cd = 0;
    std::vector<int> used(cols, 0);
    for (int r = 0; r < rows; ++r) {
      if (sparse[r] < 0) {
        cs += no_match[r];
      } else {
        REQUIRE(dense[r][sparse[r]] < big);  // only candidate edges
        REQUIRE(++used[sparse[r]] == 1);     // one-to-one
        cs += dense[r][sparse[r]];
      }
      cd += dense[r][ref[r]];
    }
    INFO("rep " << rep << " rows " << rows << " cols " << cols);
    CHECK(cs == Approx(cd).margin(1e-9));
  }
}

TEST_CASE("sparse LAP rejects malformed input", "[lap]") {
  CHECK(detail::solve_sparse_lap(0, 3, {}, {}).empty());
  CHECK_THROWS(detail::solve_sparse_lap(2, 3, {}, {1.0}));
  CHECK_THROWS(detail::solve_sparse_lap(1, 3, {{0, 3, 1.0}}, {1.0}));
}
