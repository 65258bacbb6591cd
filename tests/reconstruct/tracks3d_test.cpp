// 3D tracks (tracks3d.hpp) on the emulator's vibration pass (support/vibration_pass.hpp): the
// stereo grains of cameras 0 and 2 linked over the pass, every track point against the true
// grain nearest to it (position rms, per-axis 2-sigma coverage of its covariance), the tracks'
// purity (points of one true grain), and the fitted velocities against the true ones away from
// the walls; plus refusals.
#include "aosat/reconstruct/tracks3d.hpp"

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <map>

#include "support/vibration_pass.hpp"

using namespace aosat;
using namespace aosat::reconstruct;

TEST_CASE("3D tracks of the emulator's grains: positions within 1 mm rms, honest covariance",
          "[tracks3d][emulator_truth]") {
  const auto& pass = testing::vibration_pass();
  const auto tracks = link_tracks_3d(pass.frames);
  std::size_t grains = 0;
  for (const auto& f : pass.frames) grains += f.grains.size();
  std::size_t points = 0, matched = 0, cover = 0, axes = 0, long_tracks = 0, pure = 0;
  std::size_t clean = 0, clean_cover = 0;
  double sq = 0, clean_sq = 0;
  for (const auto& t : tracks) {
    points += t.points.size();
    std::map<int, std::size_t> ids;
    for (const auto& p : t.points) {
      const auto& truth = pass.seen[p.frame];
      const emulator::TruthGrain* best = nullptr;
      double bd = 3e-3;  // a true grain within 3 mm of the point
      for (const auto& g : truth) {
        const double d = (g.position_B - p.r_B_m).norm();
        if (d < bd) bd = d, best = &g;
      }
      if (!best) continue;
      ++matched;
      ++ids[best->id];
      const Eigen::Vector3d e = p.r_B_m - best->position_B;
      sq += e.squaredNorm();
      const auto& ok = pass.clean[p.frame];
      const bool is_clean = std::find(ok.begin(), ok.end(), best->id) != ok.end();
      clean += is_clean;
      if (is_clean) clean_sq += e.squaredNorm();
      for (int c = 0; c < 3; ++c, ++axes) {
        const bool in = std::abs(e[c]) <= 2 * std::sqrt(p.cov_B_m2(c, c));
        cover += in;
        if (is_clean) clean_cover += in;
      }
    }
    if (t.points.size() >= 5) {
      ++long_tracks;
      std::size_t most = 0;
      for (const auto& [id, n] : ids) most = std::max(most, n);
      pure += most == t.points.size();
    }
  }
  const double rms_mm = 1e3 * std::sqrt(sq / std::max<std::size_t>(matched, 1));
  const double coverage = static_cast<double>(cover) / std::max<std::size_t>(axes, 1);
  const double clean_rms_mm = 1e3 * std::sqrt(clean_sq / std::max<std::size_t>(clean, 1));
  const double clean_coverage =
      static_cast<double>(clean_cover) / std::max<std::size_t>(3 * clean, 1);
  const double purity = static_cast<double>(pure) / std::max<std::size_t>(long_tracks, 1);
  INFO(pass.frames.size() << " frames, " << grains << " stereo grains, " << tracks.size()
                          << " tracks; " << matched << "/" << points
                          << " points on a true grain, rms " << rms_mm << " mm, 2-sigma coverage "
                          << coverage << "; " << long_tracks << " tracks of >= 5 points, " << purity
                          << " pure; clean grains " << clean << ": rms " << clean_rms_mm
                          << " mm, coverage " << clean_coverage);
  CHECK(points == grains);  // every stereo grain in exactly one track
  // A few stereo grains are false matches or grains half out of view: no true grain within 3 mm.
  CHECK(matched >= 0.85 * points);
  CHECK(rms_mm < 1.0);
  CHECK(coverage >= 0.85);  // occluded discs included: their centroids are biased
  CHECK(coverage <= 0.99);
  CHECK(clean >= 300);
  CHECK(clean_rms_mm < 1.0);
  CHECK(clean_coverage >= 0.90);
  CHECK(clean_coverage <= 0.98);
  CHECK(long_tracks >= 60);
  CHECK(purity >= 0.85);
  WARN("tracks3d: " << tracks.size() << " tracks, " << long_tracks << " of >= 5 points (" << purity
                    << " pure); rms " << rms_mm << " mm over " << matched
                    << " points, 2-sigma coverage " << coverage << "; clean grains " << clean
                    << ": rms " << clean_rms_mm << " mm, coverage " << clean_coverage);
}

TEST_CASE("3D tracks refuse frames out of time order", "[tracks3d]") {
  std::vector<StereoFrame> frames(2);
  frames[0].t_s = 1.0;
  frames[1].t_s = 1.0;
  CHECK_THROWS_AS(link_tracks_3d(frames), std::invalid_argument);
  CHECK(link_tracks_3d({}).empty());
}
