// Grains in 3D from two cameras (ICD section 5: any pair that sees the same volume, e.g. cam 0
// and cam 2 at right angles): epipolar matching of one frame's detections, linear
// triangulation, covariance, and fusion with a laser sheet.
//
// Matching: both cameras' pixels are undistorted (cv::undistortPoints), the fundamental matrix
// F = K_b^-T [t]x R K_a^-1 follows from the calibrated poses (Hartley & Zisserman 2004, eq. 9.2);
// a pair is a candidate when its symmetric epipolar distance is within gate_sigma of the two
// centroid uncertainties, it lies in front of both cameras, and the grain sizes the two views
// imply (radius_px x depth / f) agree within size_ratio_max. One-to-one pairs by a global
// linear assignment on epipolar chi-square plus size mismatch (each view's detection may stay
// unmatched at the gate's cost). Triangulation: cv::triangulatePoints (DLT, H&Z sec. 12.2);
// covariance (J^T W J)^-1 of the two projections' Jacobian with the detections' sigma_px
// (first-order propagation, H&Z sec. 5.2).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "aosat/geometry/geometry.hpp"
#include "aosat/reconstruct/grains.hpp"

namespace aosat::reconstruct {

struct StereoDef {
  double gate_sigma = 4.0;       // epipolar gate, in combined centroid sigmas
  double size_ratio_max = 1.5;   // the grain radii of the two views may differ by this factor
  double sigma_floor_px = 0.05;  // added in quadrature to each detection's sigma_px
  double min_depth_m = 0.003;    // in front of both cameras by at least this
};

struct StereoGrain {
  int det_a = -1, det_b = -1;                       // indices into the two detection lists
  Eigen::Vector3d r_B_m = Eigen::Vector3d::Zero();  // grain centre, chamber frame
  Eigen::Matrix3d cov_B_m2 = Eigen::Matrix3d::Zero();
  double diameter_m = 0;     // mean of the two views' sizes
  double epipolar_chi2 = 0;  // squared epipolar distance in sigmas
};

std::vector<StereoGrain> match_stereo(const geometry::Camera& cam_a,
                                      const std::vector<Detection>& det_a,
                                      const geometry::Camera& cam_b,
                                      const std::vector<Detection>& det_b,
                                      const StereoDef& def = {});

// Fuses a grain with the laser sheet that lights it (the sheet is a measurement n . r = d of
// standard deviation sheet_sigma_m, its half-thickness): a Kalman update of position and
// covariance. Returns false (grain unchanged) when the grain is more than 4 sigma off the sheet.
bool fuse_with_sheet(StereoGrain& grain, const geometry::LaserSheet& sheet, double sheet_sigma_m);

}  // namespace aosat::reconstruct
