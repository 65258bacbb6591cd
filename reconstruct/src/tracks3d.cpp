// 3D tracks from per-frame stereo grains (see tracks3d.hpp).
#include "aosat/reconstruct/tracks3d.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "sparse_lap.hpp"

namespace aosat::reconstruct {

void fit_track_velocity(Track3d& track) {
  track.has_velocity = false;
  const auto& p = track.points;
  double dsum = 0;
  for (const auto& q : p) dsum += q.diameter_m;
  track.diameter_m = p.empty() ? 0.0 : dsum / static_cast<double>(p.size());
  if (p.size() < 2 || !(p.back().t_s > p.front().t_s)) return;
  double tm = 0;
  for (const auto& q : p) tm += q.t_s;
  tm /= static_cast<double>(p.size());
  // Generalised least squares for x = (r0, v): normal matrix sum A_i^T W_i A_i, A_i = [I, dt I].
  Eigen::Matrix<double, 6, 6> n = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> b = Eigen::Matrix<double, 6, 1>::Zero();
  for (const auto& q : p) {
    const double dt = q.t_s - tm;
    Eigen::Matrix<double, 3, 6> a;
    a << Eigen::Matrix3d::Identity(), dt * Eigen::Matrix3d::Identity();
    const Eigen::Matrix3d w = q.cov_B_m2.inverse();
    n += a.transpose() * w * a;
    b += a.transpose() * w * q.r_B_m;
  }
  const Eigen::Matrix<double, 6, 6> cov = n.inverse();
  const Eigen::Matrix<double, 6, 1> x = cov * b;
  if (!x.allFinite()) return;
  track.v_B_m_s = x.tail<3>();
  track.v_cov_m2_s2 = cov.bottomRightCorner<3, 3>();
  track.has_velocity = true;
}

std::vector<Track3d> link_tracks_3d(const std::vector<StereoFrame>& frames, const Track3dDef& def) {
  for (std::size_t f = 1; f < frames.size(); ++f)
    if (!(frames[f].t_s > frames[f - 1].t_s))
      throw std::invalid_argument("link_tracks_3d: frame times must increase (frame " +
                                  std::to_string(f) + ")");
  struct Active {
    Track3d track;
    int last_frame = 0;
  };
  std::vector<Active> active;
  std::vector<Track3d> done;
  int next_id = 0;
  for (int f = 0; f < static_cast<int>(frames.size()); ++f) {
    const auto& fr = frames[f];
    std::vector<detail::LapEdge> edges;
    std::vector<double> no_match(active.size(), def.gate_chi2);
    for (int r = 0; r < static_cast<int>(active.size()); ++r) {
      const auto& pts = active[r].track.points;
      const auto& last = pts.back();
      const double dt = fr.t_s - last.t_s;
      Eigen::Vector3d pred = last.r_B_m;
      Eigen::Matrix3d s = last.cov_B_m2;
      if (pts.size() >= 2) {
        const auto& prev = pts[pts.size() - 2];
        const double dt0 = last.t_s - prev.t_s;
        const Eigen::Vector3d v = (last.r_B_m - prev.r_B_m) / dt0;
        pred += v * dt;
        const double k = dt / dt0;  // the velocity's own error, carried over dt
        s += k * k * (last.cov_B_m2 + prev.cov_B_m2);
        s += std::pow(def.accel_sigma_m_s * dt, 2) * Eigen::Matrix3d::Identity();
      } else {
        s += std::pow(def.speed_sigma_m_s * dt, 2) * Eigen::Matrix3d::Identity();
      }
      for (int c = 0; c < static_cast<int>(fr.grains.size()); ++c) {
        const auto& g = fr.grains[c];
        const double ratio = std::max(g.diameter_m, last.diameter_m) /
                             std::max(1e-12, std::min(g.diameter_m, last.diameter_m));
        if (!(ratio <= def.size_ratio_max)) continue;
        const Eigen::Matrix3d sc = s + g.cov_B_m2;
        const Eigen::Vector3d e = g.r_B_m - pred;
        const double chi2 = e.dot(sc.ldlt().solve(e));
        if (chi2 < def.gate_chi2) edges.push_back({r, c, chi2});
      }
    }
    const auto link = detail::solve_sparse_lap(static_cast<int>(active.size()),
                                               static_cast<int>(fr.grains.size()), edges, no_match);
    std::vector<bool> taken(fr.grains.size(), false);
    auto point = [&](int c) {
      const auto& g = fr.grains[c];
      return Track3dPoint{fr.t_s, g.r_B_m, g.cov_B_m2, g.diameter_m, f, c};
    };
    std::vector<Active> still;
    for (int r = 0; r < static_cast<int>(active.size()); ++r) {
      if (link[r] >= 0) {
        taken[link[r]] = true;
        active[r].track.points.push_back(point(link[r]));
        active[r].last_frame = f;
        still.push_back(std::move(active[r]));
      } else if (f - active[r].last_frame <= def.max_gap_frames) {
        still.push_back(std::move(active[r]));
      } else {
        done.push_back(std::move(active[r].track));
      }
    }
    for (int c = 0; c < static_cast<int>(fr.grains.size()); ++c) {
      if (taken[c]) continue;
      Active a;
      a.track.id = next_id++;
      a.track.points.push_back(point(c));
      a.last_frame = f;
      still.push_back(std::move(a));
    }
    active = std::move(still);
  }
  for (auto& a : active) done.push_back(std::move(a.track));
  for (auto& t : done) fit_track_velocity(t);
  std::sort(done.begin(), done.end(),
            [](const Track3d& a, const Track3d& b) { return a.id < b.id; });
  return done;
}

}  // namespace aosat::reconstruct
