// Sparse shortest-augmenting-path assignment (see sparse_lap.hpp).
#include "sparse_lap.hpp"

#include <algorithm>
#include <limits>
#include <queue>
#include <stdexcept>

namespace aosat::reconstruct::detail {

std::vector<int> solve_sparse_lap(int rows, int cols, const std::vector<LapEdge>& edges,
                                  const std::vector<double>& no_match_cost) {
  if (rows <= 0) return {};
  if (static_cast<int>(no_match_cost.size()) != rows)
    throw std::invalid_argument("solve_sparse_lap: one no-match cost per row");
  // Columns 0..cols-1 are real, cols + r is row r's private dummy.
  const int ncol = cols + rows;
  std::vector<int> start(rows + 1, 0);
  for (const auto& e : edges) {
    if (e.row < 0 || e.row >= rows || e.col < 0 || e.col >= cols)
      throw std::invalid_argument("solve_sparse_lap: edge out of range");
    ++start[e.row + 1];
  }
  for (int r = 0; r < rows; ++r) start[r + 1] += start[r] + 1;  // +1: the dummy
  std::vector<int> adj_col(start[rows]);
  std::vector<double> adj_cost(start[rows]);
  std::vector<int> fill(start.begin(), start.end() - 1);
  for (int r = 0; r < rows; ++r) {
    adj_col[fill[r]] = cols + r;
    adj_cost[fill[r]++] = no_match_cost[r];
  }
  for (const auto& e : edges) {
    adj_col[fill[e.row]] = e.col;
    adj_cost[fill[e.row]++] = e.cost;
  }

  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> v(ncol, 0.0), dist(ncol, inf);
  std::vector<int> col_row(ncol, -1), row_col(rows, -1), pred(ncol, -1);
  std::vector<char> done(ncol, 0);
  std::vector<int> touched, finished;
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> pq;
  auto row_potential = [&](int r) {
    const int c = row_col[r];
    for (int k = start[r]; k < start[r + 1]; ++k)
      if (adj_col[k] == c) return adj_cost[k] - v[c];
    return 0.0;
  };
  for (int s = 0; s < rows; ++s) {
    touched.clear();
    finished.clear();
    while (!pq.empty()) pq.pop();
    // Reduced costs from the free row s (its potential is the minimum, so they are >= 0).
    double us = inf;
    for (int k = start[s]; k < start[s + 1]; ++k) us = std::min(us, adj_cost[k] - v[adj_col[k]]);
    for (int k = start[s]; k < start[s + 1]; ++k) {
      const int c = adj_col[k];
      const double d = adj_cost[k] - v[c] - us;
      if (d < dist[c]) {
        if (dist[c] == inf) touched.push_back(c);
        dist[c] = d;
        pred[c] = s;
        pq.push({d, c});
      }
    }
    int sink = -1;
    double dsink = 0;
    while (!pq.empty()) {
      const auto [d, c] = pq.top();
      pq.pop();
      if (done[c] || d > dist[c]) continue;
      done[c] = 1;
      finished.push_back(c);
      const int r = col_row[c];
      if (r < 0) {
        sink = c;
        dsink = d;
        break;
      }
      const double ur = row_potential(r);
      for (int k = start[r]; k < start[r + 1]; ++k) {
        const int c2 = adj_col[k];
        if (done[c2]) continue;
        const double nd = d + adj_cost[k] - ur - v[c2];
        if (nd < dist[c2]) {
          if (dist[c2] == inf) touched.push_back(c2);
          dist[c2] = nd;
          pred[c2] = r;
          pq.push({nd, c2});
        }
      }
    }
    // The private dummy is always reachable, so a sink exists.
    for (int c : finished) v[c] += dist[c] - dsink;
    for (int c = sink;;) {
      const int r = pred[c];
      const int prev = row_col[r];
      row_col[r] = c;
      col_row[c] = r;
      if (r == s) break;
      c = prev;
    }
    for (int c : touched) dist[c] = inf, done[c] = 0, pred[c] = -1;
  }
  for (int r = 0; r < rows; ++r)
    if (row_col[r] >= cols) row_col[r] = -1;
  return row_col;
}

}  // namespace aosat::reconstruct::detail
