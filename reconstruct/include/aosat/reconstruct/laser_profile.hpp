// Laser sheets on the regolith bed: subpixel line extraction in a laser-lit image, triangulation
// against the sheet's plane into a surface profile in chamber coordinates (B), and the bed
// measures derived from profiles: bed height, crater depth / diameter / rim height after a bead
// impact, and the surface change under the penetrometer.
//
// Line extraction scans image columns (the bed line runs across the image for every camera that
// sees a sheet face-on in the ICD geometry) and refines each column's peak with the three-point
// Gaussian estimator, exact for a Gaussian line profile (Fisher & Naidu 1996, "A comparison of
// algorithms for subpixel peak detection", in Image Technology, Springer, pp. 385-404).
// Crater measures follow the planetary convention (Melosh 1989, "Impact Cratering", ch. 1):
// diameter rim crest to rim crest, depth from the pre-impact surface and from the rim crest.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <optional>
#include <vector>

#include "aosat/geometry/geometry.hpp"

namespace aosat::reconstruct {

struct LaserLineDef {
  double threshold_sigma = 8.0;  // column peak must exceed background by this many noise sigmas
  int half_window = 3;           // rows around the peak used for the fallback centroid
};

struct LinePoint {
  double u_px = 0;  // column
  double v_px = 0;  // subpixel row of the line centre
  double peak = 0;  // above background, DN
};

std::vector<LinePoint> extract_laser_line(const cv::Mat& image_u8, const LaserLineDef& def = {});

// Along-sheet coordinate: s = u . r_B with u = unit(+Z x n), horizontal in the sheet (laser 1,
// n = +X: s = y; laser 2, n = +Y: s = -x).
Eigen::Vector3d sheet_axis_B(const geometry::LaserSheet& sheet);

struct SurfaceProfile {
  int camera = 0, laser = 0;
  std::vector<double> s_m;                // along-sheet coordinate, increasing
  std::vector<Eigen::Vector3d> points_B;  // surface points on the sheet, chamber coordinates
  std::size_t rejected = 0;               // line points whose rays missed the sheet or chamber
  double z_at(double s) const;            // linear interpolation (clamped at the ends)
  bool empty() const { return s_m.empty(); }
};

// Triangulates line points against the sheet; points outside the chamber box are rejected.
// Throws std::invalid_argument when the camera looks along the sheet (its centre lies within
// 5 mm of the plane): that pair cannot triangulate.
SurfaceProfile triangulate_profile(const std::vector<LinePoint>& line, const geometry::Camera& cam,
                                   const geometry::LaserSheet& sheet, const geometry::Box& chamber);

// Median surface height (z, m in B) over s in [s_lo, s_hi]; nullopt without points there.
std::optional<double> bed_height(const SurfaceProfile& p, double s_lo, double s_hi);

struct CraterDef {
  double max_radius_m = 0.03;      // rim search range from the crater's lowest point
  double smooth_window_m = 0.001;  // median filter over the profile before searching extrema
};

struct CraterMetrics {
  double centre_s_m = 0;         // along-sheet position of the lowest point
  double depth_m = 0;            // pre-impact surface (baseline) to the lowest point
  double depth_below_rim_m = 0;  // mean rim crest to the lowest point
  double diameter_m = 0;         // rim crest to rim crest
  double rim_height_m = 0;       // mean rim crest above the baseline
  double baseline_rms_m = 0;     // residual of the baseline outside the crater
};

// Crater on a profile. The pre-impact surface is the `before` profile when given, otherwise a
// robust straight-line fit to the profile (iteratively trimmed at 3 robust sigmas).
std::optional<CraterMetrics> measure_crater(const SurfaceProfile& after,
                                            const SurfaceProfile* before = nullptr,
                                            const CraterDef& def = {});

struct SurfaceChange {
  double mean_dz_m = 0, min_dz_m = 0, max_dz_m = 0;  // after - before, over the window
  std::size_t points = 0;
};
// Surface change between two profiles of the same sheet over s in [s_lo, s_hi] (for example
// around the penetrometer plate's position projected on the sheet).
std::optional<SurfaceChange> surface_change(const SurfaceProfile& before,
                                            const SurfaceProfile& after, double s_lo, double s_hi);

}  // namespace aosat::reconstruct
