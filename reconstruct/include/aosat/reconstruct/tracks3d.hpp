// Grains in 3D over time: the per-frame stereo grains (stereo.hpp, chamber frame B) linked into
// tracks, each point with its triangulation covariance, each track with a constant-velocity fit.
//
// Linking is frame to frame by a global assignment (the LAP of Jaqaman et al. 2008, Nat. Methods
// 5:695, with a no-match alternative per track; sparse_lap.hpp) on the Mahalanobis distance of a
// grain from its track's prediction: constant velocity from the track's last two points (a track
// of one point predicts no motion), the innovation covariance the sum of the two points'
// triangulation covariances and a process noise of the unmodelled motion, speed_sigma x dt per
// axis for a one-point track and accel_sigma x dt for one with a velocity (the discrete
// white-noise model of Bar-Shalom, Li & Kirubarajan 2001, sec. 6.3, reduced to the position).
// The grain sizes of the two must agree within size_ratio_max. A track unmatched for more than
// max_gap_frames frames ends.
// Velocity: weighted least squares r(t) = r0 + v (t - t_mean) over the track's points with their
// covariances (generalised least squares), giving v and its covariance.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "aosat/reconstruct/stereo.hpp"

namespace aosat::reconstruct {

struct StereoFrame {
  double t_s = 0.0;  // the pair's image time, the caller's origin
  std::vector<StereoGrain> grains;
};

struct Track3dDef {
  double speed_sigma_m_s = 3e-3;  // unknown velocity of a one-point track, per axis
  double accel_sigma_m_s = 5e-4;  // change of velocity between frames, per axis, per second
  double gate_chi2 = 21.1;        // 3-dof chi-square at 1 - 1e-4
  double size_ratio_max = 1.5;    // diameters of the two points may differ by this factor
  int max_gap_frames = 1;         // frames a track may miss before it ends
};

struct Track3dPoint {
  double t_s = 0.0;
  Eigen::Vector3d r_B_m = Eigen::Vector3d::Zero();
  Eigen::Matrix3d cov_B_m2 = Eigen::Matrix3d::Zero();
  double diameter_m = 0.0;
  int frame = 0;  // index into the frames given
  int grain = 0;  // index into that frame's grains
};

struct Track3d {
  int id = 0;
  std::vector<Track3dPoint> points;  // increasing t_s
  double diameter_m = 0.0;           // mean of the points' diameters
  bool has_velocity = false;         // two points or more
  Eigen::Vector3d v_B_m_s = Eigen::Vector3d::Zero();
  Eigen::Matrix3d v_cov_m2_s2 = Eigen::Matrix3d::Zero();
};

// frames in increasing t_s. Every stereo grain ends in exactly one track.
std::vector<Track3d> link_tracks_3d(const std::vector<StereoFrame>& frames,
                                    const Track3dDef& def = {});

// The constant-velocity fit of a track's points (has_velocity false with fewer than two).
void fit_track_velocity(Track3d& track);

}  // namespace aosat::reconstruct
