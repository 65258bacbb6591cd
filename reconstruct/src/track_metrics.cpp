// Particle Tracking Challenge metrics (Chenouard et al. 2014), see track_metrics.hpp.
#include "aosat/reconstruct/track_metrics.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <stdexcept>

namespace aosat::reconstruct {

std::vector<int> assign_min_cost(const std::vector<std::vector<double>>& a) {
  const int n = static_cast<int>(a.size());
  if (n == 0) return {};
  const int m = static_cast<int>(a[0].size());
  if (m < n) throw std::invalid_argument("assign_min_cost: more rows than columns");
  const double inf = std::numeric_limits<double>::infinity();
  // 1-based potentials formulation (rows u, columns v, p[j] = row matched to column j).
  std::vector<double> u(n + 1, 0), v(m + 1, 0);
  std::vector<int> p(m + 1, 0), way(m + 1, 0);
  for (int i = 1; i <= n; ++i) {
    p[0] = i;
    int j0 = 0;
    std::vector<double> minv(m + 1, inf);
    std::vector<char> used(m + 1, 0);
    do {
      used[j0] = 1;
      const int i0 = p[j0];
      double delta = inf;
      int j1 = 0;
      for (int j = 1; j <= m; ++j) {
        if (used[j]) continue;
        const double cur = a[i0 - 1][j - 1] - u[i0] - v[j];
        if (cur < minv[j]) {
          minv[j] = cur;
          way[j] = j0;
        }
        if (minv[j] < delta) {
          delta = minv[j];
          j1 = j;
        }
      }
      for (int j = 0; j <= m; ++j) {
        if (used[j]) {
          u[p[j]] += delta;
          v[j] -= delta;
        } else {
          minv[j] -= delta;
        }
      }
      j0 = j1;
    } while (p[j0] != 0);
    do {
      const int j1 = way[j0];
      p[j0] = p[j1];
      j0 = j1;
    } while (j0);
  }
  std::vector<int> row_col(n, -1);
  for (int j = 1; j <= m; ++j)
    if (p[j] > 0) row_col[p[j] - 1] = j - 1;
  return row_col;
}

namespace {

using FrameMap = std::map<int, std::pair<double, double>>;

FrameMap frames_of(const Track& t) {
  FrameMap m;
  for (const auto& p : t.points) m[p.frame] = {p.x_px, p.y_px};
  return m;
}

// Gated distance between two tracks, plus the count of points paired within eps.
double track_distance(const FrameMap& a, const FrameMap& b, double eps, std::size_t* matched,
                      double* sq_sum) {
  double d = 0;
  std::size_t n = 0;
  auto ia = a.begin();
  auto ib = b.begin();
  while (ia != a.end() || ib != b.end()) {
    if (ib == b.end() || (ia != a.end() && ia->first < ib->first)) {
      d += eps;
      ++ia;
    } else if (ia == a.end() || ib->first < ia->first) {
      d += eps;
      ++ib;
    } else {
      const double e =
          std::hypot(ia->second.first - ib->second.first, ia->second.second - ib->second.second);
      if (e < eps) {
        ++n;
        if (sq_sum) *sq_sum += e * e;
      }
      d += std::min(e, eps);
      ++ia;
      ++ib;
    }
  }
  if (matched) *matched = n;
  return d;
}

}  // namespace

TrackMetrics track_metrics(const std::vector<Track>& truth, const std::vector<Track>& est,
                           double eps) {
  TrackMetrics m;
  m.truth_tracks = truth.size();
  m.estimated_tracks = est.size();
  std::vector<FrameMap> X, Y;
  for (const auto& t : truth) X.push_back(frames_of(t));
  for (const auto& t : est) Y.push_back(frames_of(t));
  std::size_t truth_points = 0, est_points = 0;
  for (const auto& x : X) truth_points += x.size();
  for (const auto& y : Y) est_points += y.size();

  // Candidate pairs: tracks sharing a frame with points within eps (others can only cost more
  // than the dummy). Index estimated points by frame for the search.
  std::map<int, std::vector<std::pair<int, std::pair<double, double>>>> by_frame;
  for (int j = 0; j < static_cast<int>(Y.size()); ++j)
    for (const auto& [f, xy] : Y[j]) by_frame[f].push_back({j, xy});
  std::vector<std::vector<int>> cand(X.size());
  for (int i = 0; i < static_cast<int>(X.size()); ++i) {
    for (const auto& [f, xy] : X[i]) {
      const auto it = by_frame.find(f);
      if (it == by_frame.end()) continue;
      for (const auto& [j, p] : it->second)
        if (std::hypot(p.first - xy.first, p.second - xy.second) < eps) cand[i].push_back(j);
    }
    std::sort(cand[i].begin(), cand[i].end());
    cand[i].erase(std::unique(cand[i].begin(), cand[i].end()), cand[i].end());
  }
  // Gain of pairing i with j instead of with dummies: d(x_i, dummy) + d(y_j, dummy) - d(x_i, y_j)
  // would favour long estimates; the paper's objective only counts d(X, Y) over truth tracks, so
  // the gain is d(x_i, dummy) - d(x_i, y_j), kept when positive.
  // Connected components of the candidate graph are solved independently (sparse in practice).
  std::vector<int> comp_x(X.size(), -1), comp_y(Y.size(), -1);
  std::vector<std::vector<int>> y_to_x(Y.size());
  for (int i = 0; i < static_cast<int>(X.size()); ++i)
    for (int j : cand[i]) y_to_x[j].push_back(i);
  std::vector<int> pair_of_x(X.size(), -1);
  int ncomp = 0;
  for (int s = 0; s < static_cast<int>(X.size()); ++s) {
    if (comp_x[s] >= 0 || cand[s].empty()) continue;
    std::vector<int> xs, ys, stack{s};
    comp_x[s] = ncomp;
    while (!stack.empty()) {
      const int i = stack.back();
      stack.pop_back();
      xs.push_back(i);
      for (int j : cand[i]) {
        if (comp_y[j] >= 0) continue;
        comp_y[j] = ncomp;
        ys.push_back(j);
        for (int i2 : y_to_x[j])
          if (comp_x[i2] < 0) {
            comp_x[i2] = ncomp;
            stack.push_back(i2);
          }
      }
    }
    ++ncomp;
    // Rows: truth tracks of the component; columns: its estimates, then one dummy per row.
    const std::size_t nr = xs.size(), nc = ys.size() + xs.size();
    std::vector<std::vector<double>> cost(nr, std::vector<double>(nc, 0.0));
    for (std::size_t r = 0; r < nr; ++r) {
      const double dummy = eps * static_cast<double>(X[xs[r]].size());
      for (std::size_t c = 0; c < ys.size(); ++c)
        cost[r][c] = track_distance(X[xs[r]], Y[ys[c]], eps, nullptr, nullptr) - dummy;
    }
    const auto a = assign_min_cost(cost);
    for (std::size_t r = 0; r < nr; ++r)
      if (a[r] >= 0 && a[r] < static_cast<int>(ys.size()) && cost[r][a[r]] < 0)
        pair_of_x[xs[r]] = ys[a[r]];
  }

  double d_xy = 0, d_x0 = 0, d_ybar0 = 0, sq = 0;
  std::size_t tp_points = 0;
  std::vector<char> y_paired(Y.size(), 0);
  for (std::size_t i = 0; i < X.size(); ++i) {
    d_x0 += eps * static_cast<double>(X[i].size());
    if (pair_of_x[i] < 0) {
      d_xy += eps * static_cast<double>(X[i].size());
      continue;
    }
    std::size_t n = 0;
    d_xy += track_distance(X[i], Y[pair_of_x[i]], eps, &n, &sq);
    tp_points += n;
    y_paired[pair_of_x[i]] = 1;
    ++m.paired_tracks;
  }
  for (std::size_t j = 0; j < Y.size(); ++j)
    if (!y_paired[j]) d_ybar0 += eps * static_cast<double>(Y[j].size());
  m.alpha = d_x0 > 0 ? 1.0 - d_xy / d_x0 : 0.0;
  m.beta = d_x0 + d_ybar0 > 0 ? (d_x0 - d_xy) / (d_x0 + d_ybar0) : 0.0;
  const double fn_points = static_cast<double>(truth_points - tp_points);
  const double fp_points = static_cast<double>(est_points - tp_points);
  m.jaccard_points = tp_points ? tp_points / (tp_points + fn_points + fp_points) : 0.0;
  const double tp_t = static_cast<double>(m.paired_tracks);
  const double fn_t = static_cast<double>(X.size()) - tp_t;
  const double fp_t = static_cast<double>(Y.size()) - tp_t;
  m.jaccard_tracks = tp_t > 0 ? tp_t / (tp_t + fn_t + fp_t) : 0.0;
  m.rmse_px = tp_points ? std::sqrt(sq / static_cast<double>(tp_points)) : 0.0;
  return m;
}

}  // namespace aosat::reconstruct
