// Private: minimum-cost assignment on a sparse cost matrix, each row with its own "no match"
// alternative (the birth/death blocks of Jaqaman et al. 2008, Nat. Methods 5:695, which make the
// linking LAP square). Shortest augmenting paths with column potentials: the augmentation phase
// of Jonker & Volgenant 1987 (Computing 38:325), Dijkstra over the candidate edges only.
// Written here because the Debian assignment solvers do not fit: dlib's max_cost_assignment is
// dense O(n^3) on integer costs (1,000 grains a frame is 1e9 steps), OpenCV has none, and
// assign_min_cost (track_metrics.hpp) is dense too. A frame of 1,000 gated tracks with ~4
// candidates each augments in ~0.1 ms because each Dijkstra stays in its neighbourhood.
#pragma once

#include <vector>

namespace aosat::reconstruct::detail {

struct LapEdge {
  int row, col;
  double cost;
};

// rows x cols candidate edges (any order, no duplicates); no_match_cost[r] is row r's cost of
// staying unmatched. Returns the matched column of each row, -1 for unmatched. Minimises the
// sum of the chosen edge costs plus the no-match costs of unmatched rows.
std::vector<int> solve_sparse_lap(int rows, int cols, const std::vector<LapEdge>& edges,
                                  const std::vector<double>& no_match_cost);

}  // namespace aosat::reconstruct::detail
