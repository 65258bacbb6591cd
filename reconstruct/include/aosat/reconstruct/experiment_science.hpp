// The science of each experiment (ICD 0x050 EXPERIMENT kinds) from reconstructed data, plain data
// in and out (cmd_reconstruct reads the product, products/ writes /reconstruct/experiments/<id>/;
// docs/reconstruct.md section 5 gives the models and their sources):
//  - penetration (kind 2): force against the plate's depth below the laser-measured surface, the
//    resistance gradient dF/dd with its uncertainty, and the depth-linear-plus-quadratic form
//    F = k x + c x^2 of Brzinski, Mayor & Durian (2013, PRL 111:168002; the quasi-static limit of
//    Katsuragi & Durian 2007, Nature Phys. 3:420, whose inertial drag m v^2 / d1 is negligible at
//    the rod's mm/s speeds);
//  - bead impact (kind 5): crater depth, diameter and rim height from the laser profiles before
//    and after the BEAD event (measure_crater, surface_change);
//  - settling (kind 1): the fraction of moving grains and their mean image speed against time from
//    the tracks, and the settling time (the fraction falls below a threshold) with its uncertainty;
//  - size segregation (kind 3, vibration): mean height by size class against time from grains
//    placed in 3D (two cameras, or a laser sheet), and the segregation trend.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "aosat/geometry/geometry.hpp"
#include "aosat/reconstruct/laser_profile.hpp"
#include "aosat/reconstruct/tracks3d.hpp"

namespace aosat::reconstruct {

// A laser profile with its image time (seconds, the caller's origin).
struct TimedProfile {
  double t_s = 0.0;
  SurfaceProfile profile;
};

// Bed surface height at (x, y) from the profiles of two non-parallel vertical sheets: with p1 the
// point of sheet 1 reached from (x, y) along sheet 2's axis, p2 likewise on sheet 2 and O where
// the two sheets' profile lines cross, z = z1(p1) + z2(p2) - (z1(O) + z2(O)) / 2 (exact for a
// surface that is a sum of functions along the two axes, e.g. a tilt plus undulations along them).
// With one sheet only: its height at the foot of the perpendicular from (x, y). The first profile
// of each laser in `profiles` is used. nullopt where no profile covers the points needed.
std::optional<double> surface_height_at(const std::vector<SurfaceProfile>& profiles,
                                        const geometry::Laboratory& lab, double x_m, double y_m);

// ---- Penetration ------------------------------------------------------------------------------
struct PenetrometerSamples {
  std::vector<double> t_s;          // increasing
  std::vector<double> extension_m;  // rod extension from home (ICD PEN position_mm / 1000)
  std::vector<double> force_n;      // resisting force, + = compression
  // Effective gravity magnitude at the plate at each sample (from the spin state), m/s^2. Empty:
  // no spin state, the fit then treats gravity as constant over the stroke.
  std::vector<double> g_eff_mps2;
};

struct PenetrationDef {
  std::size_t min_points = 20;      // samples below the contact needed for the fits
  double min_depth_span_m = 0.003;  // depth range they must cover
  double max_offset_m = 0.01;       // contact searched within this of the laser surface
  double offset_step_m = 1e-4;      // grid of the contact search before Gauss-Newton refinement
};

struct Penetration {
  double surface_z_m = 0.0;  // laser-measured surface at the plate axis (B frame)
  // Every sample: plate face depth below the laser surface (negative above it), force, and the
  // force of the fitted model (NaN without a fit).
  std::vector<double> t_s, plate_z_m, depth_m, force_n, model_force_n;
  std::size_t points_below_contact = 0;
  bool gravity_normalised = false;  // the fit divides out g_eff(t) / g_ref
  double g_ref_mps2 = 0.0;          // g_eff at the contact (NaN without spin state)
  // Brzinski / Katsuragi-Durian quasi-static form, x = depth - contact_offset below the contact:
  // F = (g_eff / g_ref) (k x + c x^2). k = dF/dd at the contact is the resistance gradient.
  bool fitted = false;
  double resistance_gradient_n_m = 0.0, resistance_gradient_sigma_n_m = 0.0;  // k
  double quadratic_n_m2 = 0.0, quadratic_sigma_n_m2 = 0.0;                    // c
  double contact_offset_m = 0.0, contact_offset_sigma_m = 0.0;  // contact below the laser surface
  double rms_residual_n = 0.0;
  // Straight line F = a + b d over the samples below the contact: the mean gradient b.
  double mean_gradient_n_m = 0.0, mean_gradient_sigma_n_m = 0.0;
  std::string note;  // why there is no fit, or what limits it
};

// Throws std::invalid_argument when the sample arrays differ in length.
Penetration analyse_penetration(const geometry::Penetrometer& pen, const PenetrometerSamples& s,
                                double surface_z_m, const PenetrationDef& def = {});

// ---- Bead impact ------------------------------------------------------------------------------
struct BeadImpactDef {
  double search_half_width_m = 0.045;  // of the profile window around the impact point's foot
  double min_depth_sigmas = 5.0;       // crater depth must exceed this many surface-noise rms
  double max_offset_fraction = 0.8;    // sheet farther than this x the crater radius: no measure
};

struct CraterOnSheet {
  int camera = 0, laser = 0;
  double t_before_s = 0.0, t_after_s = 0.0;
  double sheet_offset_m = 0.0;  // distance of the impact point from the sheet
  CraterMetrics chord;          // on the sheet (a chord of the crater when offset > 0)
  double noise_rms_m = 0.0;     // after - before outside the crater
  SurfaceChange change;         // after - before within the crater rim
  // The axisymmetric crater behind the chord (a paraboloid bowl: docs/reconstruct.md).
  double diameter_m = 0.0, depth_m = 0.0, rim_height_m = 0.0;
};

struct BeadImpact {
  std::vector<CraterOnSheet> sheets;  // every sheet with a crater measure
  bool found = false;                 // diameter, depth, rim: from the sheet nearest the impact
  double diameter_m = 0.0, depth_m = 0.0, rim_height_m = 0.0;
  std::string note;
};

// Crater of a bead that hit the bed at impact_xy_B (below the muzzle): for each laser, the last
// profile before the impact against the last one after it.
BeadImpact analyse_bead_impact(const std::vector<TimedProfile>& profiles, double impact_t_s,
                               const Eigen::Vector2d& impact_xy_B, const geometry::Laboratory& lab,
                               const BeadImpactDef& def = {});

// ---- Settling ---------------------------------------------------------------------------------
struct TimedTrackPoint {
  double t_s = 0.0, x_px = 0.0, y_px = 0.0;
};
using TimedTrack = std::vector<TimedTrackPoint>;  // increasing t_s

struct SettlingDef {
  // A grain moves when its image displacement between consecutive track points exceeds this
  // (3x the ~0.3 px centroid error of docs/reconstruct.md section 2), scaled to a speed by the
  // median interval between track points.
  double min_displacement_px = 1.0;
  double fraction_threshold = 0.1;  // settled once the moving fraction stays below this
  double bin_s = 0.0;               // time bins; 0: three median track-point intervals
  std::size_t min_segments_per_bin = 5;
};

struct Settling {
  double speed_threshold_px_s = 0.0;
  double bin_s = 0.0;
  std::vector<double> t_s;                              // bin centres
  std::vector<double> fraction_moving, fraction_sigma;  // binomial 1 sigma
  std::vector<double> mean_speed_px_s, mean_speed_sigma_px_s;
  std::vector<std::size_t> segments;  // track segments in each bin
  bool settled = false;
  double settling_time_s = 0.0, settling_time_sigma_s = 0.0;  // from the caller's origin
  std::string note;
};

Settling analyse_settling(const std::vector<TimedTrack>& tracks, double t_start_s, double t_stop_s,
                          const SettlingDef& def = {});

// ---- Size segregation --------------------------------------------------------------------
// One grain seen in 3D at one time: its height z_B (chamber frame, +Z up from the floor) and its
// diameter, both from the reconstruction (stereo.hpp StereoGrain, or a laser-lit track point).
struct SizedGrainPoint {
  double t_s = 0.0;
  double z_m = 0.0;
  double diameter_m = 0.0;
};

struct SegregationDef {
  // Size classes (ascending edges; grains outside go to the end classes): about 56 %, 29 % and
  // 15 % of the chamber's 1-10 mm d^-3 population, so the largest class still holds grains.
  std::vector<double> class_edges_m = {0.001, 0.0015, 0.0025, 0.010};
  double bin_s = 0.0;                // time bins; 0: the span / 8
  std::size_t min_per_cell = 3;      // grains a (bin, class) mean needs
  std::size_t min_bins_for_fit = 3;  // bins with both end classes for the trend
};

// Mean heights per (time bin, size class) with the standard error of each mean (the spread of
// the grains' heights over sqrt n); per class, the weighted least-squares rate of its mean height;
// the segregation trend: the rate of (mean height of the largest class - that of the smallest),
// > 0 when large grains rise relative to small ones (the Brazil-nut sign under vibration: Rosato
// et al. 1987, PRL 58:1038; Knight, Jaeger & Nagel 1993, PRL 70:3728). Its sigma is the fit's,
// scaled by sqrt(reduced chi^2) where that exceeds 1.
struct Segregation {
  std::vector<double> class_edges_m;
  double bin_s = 0.0;
  std::vector<double> t_s;  // bin centres
  std::size_t classes = 0;
  // (bins, classes) row-major; NaN where a cell has fewer than min_per_cell grains.
  std::vector<double> mean_height_m, mean_height_sigma_m;
  std::vector<std::size_t> count;
  std::vector<double> height_difference_m,
      height_difference_sigma_m;                             // largest - smallest, per bin
  std::vector<double> class_rate_m_s, class_rate_sigma_m_s;  // NaN without a fit
  bool fitted = false;
  double trend_m_s = 0.0, trend_sigma_m_s = 0.0;
  // From 3D tracks (add_track_rates): per class the mean vertical velocity of the tracks of at
  // least min_track_points points in the window (their constant-velocity fits), with its
  // standard error (the grains' own spread of velocities over sqrt n). Unlike the mean height in
  // a camera's limited view, it does not see grains leave the view as a change of height.
  std::vector<double> track_class_rate_m_s, track_class_rate_sigma_m_s;
  std::vector<std::size_t> track_class_tracks;
  bool track_fitted = false;
  double track_trend_m_s = 0.0, track_trend_sigma_m_s = 0.0;  // largest - smallest class
  std::string note;
};

// Throws std::invalid_argument for fewer than two class edges or edges not ascending.
Segregation analyse_segregation(const std::vector<SizedGrainPoint>& points, double t_start_s,
                                double t_stop_s, const SegregationDef& def = {});

// Adds the track-based class rates and trend to `s` (its class edges and window [t_start_s,
// t_stop_s]): each track's points in the window refitted (fit_track_velocity), tracks of fewer
// than min_track_points points or spanning less than min_span_s left out.
void add_track_rates(Segregation& s, const std::vector<Track3d>& tracks, double t_start_s,
                     double t_stop_s, std::size_t min_track_points = 3, double min_span_s = 0.0);

}  // namespace aosat::reconstruct
