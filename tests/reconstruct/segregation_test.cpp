// Size segregation (experiment_science.hpp analyse_segregation): on synthetic heights with an
// analytic trend, and end to end on a vibration pass of the emulator (its grains segregate by
// size, truth.hpp SegregationTruth): camera 0 and camera 2's simultaneous LED images detected,
// matched and triangulated (stereo.hpp), heights binned by the measured grain size, and the trend
// (rate of the largest class's mean height minus the smallest's) against the emulator's truth.
#include <catch2/catch.hpp>
#include <cmath>
#include <random>

#include "aosat/reconstruct/experiment_science.hpp"
#include "support/vibration_pass.hpp"

using namespace aosat;
using namespace aosat::reconstruct;

TEST_CASE("segregation trend and class rates of linearly separating classes", "[segregation]") {
  // Class c (edges 1, 1.5, 2.5, 10 mm) at mean height h_c + r_c t, heights spread +-30 mm.
  const double rates[] = {-0.8e-3, 0.1e-3, 1.2e-3}, base[] = {-0.06, -0.05, -0.04};
  const double diam[] = {0.0012, 0.002, 0.005};
  std::mt19937_64 rng(11);
  std::normal_distribution<double> spread(0.0, 0.03);
  std::vector<SizedGrainPoint> pts;
  for (int k = 0; k <= 60; ++k)
    for (int c = 0; c < 3; ++c)
      for (int g = 0; g < 40; ++g)
        pts.push_back({0.5 * k, base[c] + rates[c] * 0.5 * k + spread(rng), diam[c]});
  const auto r = analyse_segregation(pts, 0.0, 30.0);
  INFO("trend " << r.trend_m_s << " +- " << r.trend_sigma_m_s << "; " << r.note);
  REQUIRE(r.fitted);
  REQUIRE(r.classes == 3);
  CHECK(r.t_s.size() == 8);
  for (int c = 0; c < 3; ++c) {
    CHECK(std::abs(r.class_rate_m_s[c] - rates[c]) < 4 * r.class_rate_sigma_m_s[c]);
    CHECK(r.class_rate_sigma_m_s[c] < 0.2e-3);
  }
  const double truth = rates[2] - rates[0];
  CHECK(std::abs(r.trend_m_s - truth) < 4 * r.trend_sigma_m_s);
  CHECK(std::abs(r.trend_m_s - truth) < 0.15 * truth);
  CHECK(r.mean_height_m[0] == Approx(base[0] + rates[0] * 0.5 * 30.0 / 8).margin(0.01));
  SECTION("no large grains: no trend, and why") {
    std::vector<SizedGrainPoint> small;
    for (const auto& p : pts)
      if (p.diameter_m < 0.0025) small.push_back(p);
    const auto q = analyse_segregation(small, 0.0, 30.0);
    CHECK_FALSE(q.fitted);
    CHECK(q.note.find("both the smallest and the largest") != std::string::npos);
  }
  SECTION("bad class edges are refused") {
    SegregationDef bad;
    bad.class_edges_m = {0.002, 0.001};
    CHECK_THROWS_AS(analyse_segregation(pts, 0.0, 30.0, bad), std::invalid_argument);
  }
}

TEST_CASE("segregation of the emulator's vibrated bed from two-camera grains matches its truth",
          "[segregation][emulator_truth]") {
  const auto& pass = testing::vibration_pass();
  const auto& seg = pass.truth.segregation;
  REQUIRE(seg.active);
  std::vector<SizedGrainPoint> pts, seen;
  for (std::size_t f = 0; f < pass.frames.size(); ++f) {
    const double t = pass.frames[f].t_s;
    for (const auto& g : pass.frames[f].grains) pts.push_back({t, g.r_B_m.z(), g.diameter_m});
    for (const auto& g : pass.seen[f]) seen.push_back({t, g.position_B.z(), g.diameter_m});
  }
  SegregationDef def;
  def.class_edges_m = seg.class_edges_m;
  auto r = analyse_segregation(pts, seg.t_on_s, seg.t_off_s, def);
  add_track_rates(r, link_tracks_3d(pass.frames), seg.t_on_s, seg.t_off_s);
  // The truth of the volume both cameras see: the same analysis of the true grains in view.
  const auto in_view = analyse_segregation(seen, seg.t_on_s, seg.t_off_s, def);
  INFO(pass.frames.size() << " stereo pairs, " << pts.size() << " grains in 3D; track trend "
                          << r.track_trend_m_s * 1e3 << " +- " << r.track_trend_sigma_m_s * 1e3
                          << " mm/s against the truth's drift " << seg.drift_trend_m_s * 1e3
                          << " mm/s (mean-height trend of all grains " << seg.trend_m_s * 1e3
                          << "); in-view mean-height trend " << r.trend_m_s * 1e3 << " +- "
                          << r.trend_sigma_m_s * 1e3 << " mm/s, true in view "
                          << in_view.trend_m_s * 1e3 << " mm/s; " << r.note);
  REQUIRE(pass.frames.size() >= 18);
  REQUIRE(r.fitted);
  REQUIRE(r.track_fitted);
  // Brazil-nut sign: the truth's, the tracks', and the heights in view.
  CHECK(seg.trend_m_s > 0);
  CHECK(seg.drift_trend_m_s > 0);
  CHECK(r.track_trend_m_s > 3 * r.track_trend_sigma_m_s);
  CHECK(r.trend_m_s > 0);
  // Magnitude: the tracks' rise rates against the grains' true drift, per class and the trend.
  CHECK(std::abs(r.track_trend_m_s - seg.drift_trend_m_s) < 0.15 * seg.drift_trend_m_s);
  CHECK(std::abs(r.track_trend_m_s - seg.drift_trend_m_s) < 3 * r.track_trend_sigma_m_s);
  for (std::size_t c = 0; c < r.classes; ++c) {
    WARN("class " << c << ": track rise rate " << r.track_class_rate_m_s[c] * 1e3 << " +- "
                  << r.track_class_rate_sigma_m_s[c] * 1e3 << " mm/s (" << r.track_class_tracks[c]
                  << " tracks), true drift " << seg.class_rate_m_s[c] * 1e3 << " mm/s");
    CHECK(std::abs(r.track_class_rate_m_s[c] - seg.class_rate_m_s[c]) <
          3 * r.track_class_rate_sigma_m_s[c] + 0.1e-3);
  }
  // The mean heights of the grains in view against the true ones in view: trend and cells.
  CHECK(std::abs(r.trend_m_s - in_view.trend_m_s) <
        3 * std::hypot(r.trend_sigma_m_s, in_view.trend_sigma_m_s));
  std::size_t cells = 0, within = 0;
  for (std::size_t k = 0; k < r.mean_height_m.size(); ++k) {
    if (!std::isfinite(r.mean_height_m[k]) || !std::isfinite(in_view.mean_height_m[k])) continue;
    ++cells;
    within += std::abs(r.mean_height_m[k] - in_view.mean_height_m[k]) <
              3 * std::hypot(r.mean_height_sigma_m[k], in_view.mean_height_sigma_m[k]);
  }
  CHECK(cells >= 20);
  CHECK(within >= 0.9 * cells);
  WARN("segregation: track trend "
       << r.track_trend_m_s * 1e3 << " +- " << r.track_trend_sigma_m_s * 1e3
       << " mm/s, truth drift " << seg.drift_trend_m_s * 1e3 << " mm/s; in-view height trend "
       << r.trend_m_s * 1e3 << " +- " << r.trend_sigma_m_s * 1e3 << ", true in view "
       << in_view.trend_m_s * 1e3 << " mm/s; cells within 3 sigma " << within << "/" << cells);
}
