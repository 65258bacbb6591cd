// Tracking accuracy by the Particle Tracking Challenge metrics: Chenouard et al. 2014,
// "Objective comparison of particle tracking methods", Nature Methods 11:281, Online Methods.
//
// Ground-truth tracks X and estimated tracks Y are paired one-to-one (a track may pair with a
// dummy) so that the total gated distance is minimal; the distance between two tracks is
// sum over frames of min(||theta(t) - omega(t)||_2, eps), a point missing in either counting eps.
//   alpha = 1 - d(X, Y) / d(X, dummy)                       (0 worst, 1 perfect)
//   beta  = (d(X, dummy) - d(X, Y)) / (d(X, dummy) + d(Ybar, dummy))   (Ybar: spurious tracks)
//   JSC   = TP / (TP + FN + FP) over points (paired points within eps)
//   JSC_theta = TP / (TP + FN + FP) over tracks (paired with a non-dummy track)
#pragma once

#include <vector>

#include "aosat/reconstruct/grains.hpp"

namespace aosat::reconstruct {

struct TrackMetrics {
  double alpha = 0, beta = 0, jaccard_points = 0, jaccard_tracks = 0;
  double rmse_px = 0;  // over paired points within eps
  std::size_t truth_tracks = 0, estimated_tracks = 0, paired_tracks = 0;
};

TrackMetrics track_metrics(const std::vector<Track>& truth, const std::vector<Track>& estimated,
                           double eps_px = 5.0);

// Minimum-cost assignment of rows to columns for a dense cost matrix (rows <= cols), Kuhn-
// Munkres with potentials (O(rows^2 cols)); returns the column of each row. Written here because
// OpenCV has no public assignment solver and the metric needs the optimal pairing.
std::vector<int> assign_min_cost(const std::vector<std::vector<double>>& cost);

}  // namespace aosat::reconstruct
