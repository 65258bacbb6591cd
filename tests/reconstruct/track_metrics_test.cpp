// Particle Tracking Challenge metrics (Chenouard et al. 2014) on hand-built track sets whose
// alpha, beta and Jaccard values follow from the definitions by hand.
#include "aosat/reconstruct/track_metrics.hpp"

#include <catch2/catch.hpp>

using namespace aosat::reconstruct;

namespace {
Track line(int id, int f0, int f1, double x0, double y0, double dx = 1.0) {
  Track t;
  t.id = id;
  for (int f = f0; f <= f1; ++f) t.points.push_back({f, x0 + dx * (f - f0), y0, 0, 0, {}});
  return t;
}
}  // namespace

TEST_CASE("identical track sets score 1 everywhere", "[track_metrics]") {
  const std::vector<Track> x{line(0, 0, 9, 10, 10), line(1, 0, 9, 50, 50)};
  const auto m = track_metrics(x, x, 5.0);
  CHECK(m.alpha == Approx(1.0));
  CHECK(m.beta == Approx(1.0));
  CHECK(m.jaccard_points == Approx(1.0));
  CHECK(m.jaccard_tracks == Approx(1.0));
  CHECK(m.rmse_px == Approx(0.0));
}

TEST_CASE("a constant offset, a missing track and a spurious track give the textbook values",
          "[track_metrics]") {
  // Truth: two 10-point tracks. Estimate: the first shifted by 1 px, the second missing, and a
  // spurious 4-point track far away.
  const std::vector<Track> x{line(0, 0, 9, 10, 10), line(1, 0, 9, 100, 100)};
  std::vector<Track> y{line(0, 0, 9, 11, 10), line(1, 0, 3, 300, 300)};
  const auto m = track_metrics(x, y, 5.0);
  // d(X, dummy) = 2 * 10 * 5 = 100; d(X, Y) = 10 * 1 + 50 = 60; d(Ybar, dummy) = 4 * 5 = 20.
  CHECK(m.alpha == Approx(1.0 - 60.0 / 100.0));
  CHECK(m.beta == Approx((100.0 - 60.0) / (100.0 + 20.0)));
  // Points: TP 10, FN 10, FP 4. Tracks: TP 1, FN 1, FP 1.
  CHECK(m.jaccard_points == Approx(10.0 / 24.0));
  CHECK(m.jaccard_tracks == Approx(1.0 / 3.0));
  CHECK(m.rmse_px == Approx(1.0));
}

TEST_CASE("a broken track pairs its longer piece; the optimal pairing beats greedy",
          "[track_metrics]") {
  const std::vector<Track> x{line(0, 0, 9, 10, 10)};
  const std::vector<Track> y{line(0, 0, 2, 10, 10), line(1, 3, 9, 13, 10)};
  const auto m = track_metrics(x, y, 5.0);
  // Paired with the 7-point piece: d = 3 * 5 (frames 0-2 missing) = 15 of 50.
  CHECK(m.alpha == Approx(1.0 - 15.0 / 50.0));
  CHECK(m.paired_tracks == 1);
  CHECK(m.jaccard_tracks == Approx(0.5));
  // Assignment solver: the greedy choice (row 0 -> col 0) is not optimal here.
  const std::vector<std::vector<double>> c{{1, 2}, {1, 10}};
  const auto a = assign_min_cost(c);
  CHECK(a[0] == 1);
  CHECK(a[1] == 0);
}
