// Ground truth of an emulated pass: every value the emulator put on the link (exactly, for
// round-trip tests) and the physical state behind it (spin, grains, bed), for the accuracy tests
// of reconstruct. Plain data; nothing here depends on ingest (the two cross-check each other).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <map>
#include <string>
#include <variant>
#include <vector>

namespace aosat::emulator {

// A raw field value as written into the packet: integers exact, f32 held as double (exact).
using TruthValue = std::variant<std::int64_t, std::uint64_t, double>;

// One sample as downlinked: the values in ICD field order, arrays expanded in order. For SKIN the
// taxel triplets are de-interleaved: n_taxels, scale_un, fn[142], fs1[142], fs2[142].
// For EVENT the type byte is not a value (it names the stream, "EVENT_VIBRATOR").
struct TruthSample {
  std::uint16_t apid = 0;
  std::string stream;            // "HK", "IMU_A", "EVENT_SPIN_CMD", "TIMECORR", ...
  std::uint64_t sclk_ticks = 0;  // 2^-16 s; group sample i: packet + round(i*period_us*65536/1e6)
  std::int64_t t_tai_ns = 0;     // true TAI of the sample (emulator clock model)
  std::uint8_t vc = 0;
  bool redump = false;             // sent again in a later pass (duplicate of an earlier pass)
  std::uint64_t packet_index = 0;  // index into PassTruth::packets of the packet carrying it
  std::vector<TruthValue> values;
};

struct TruthGrain {
  int id = 0;
  double diameter_m = 0.0;
  Eigen::Vector3d position_B = Eigen::Vector3d::Zero();  // centre, body frame, at image time
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();       // projected centre (undistorted)
  double radius_px = 0.0;                                // drawn disc radius
  bool in_view = false;                                  // centre projects inside the image
};

struct TruthLaserPoint {
  Eigen::Vector3d position_B = Eigen::Vector3d::Zero();  // on the bed surface and the laser plane
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
};

struct TruthImage {
  std::uint8_t camera = 0;
  std::uint32_t image_no = 0;
  std::uint32_t exposure_us = 0;
  std::uint8_t illumination = 0;  // bit0 LED, bit1 laser 1, bit2 laser 2
  std::uint8_t encoding = 0;      // 0 raw mono8, 1 PNG, 2 JPEG
  std::uint16_t width = 0;
  std::uint16_t height = 0;
  std::vector<std::uint8_t> bytes;  // exactly as downlinked
  std::uint64_t sclk_ticks = 0;
  std::int64_t t_tai_ns = 0;
  std::uint8_t vc = 1;
  bool redump = false;
  std::uint32_t segments = 0;
  std::vector<TruthGrain> grains;           // LED images
  std::vector<TruthLaserPoint> laser_line;  // laser images: the true intersection curve
};

// Spin about body +X (ICD 5): omega(t) piecewise constant / linear ramp after each SPIN_CMD.
struct SpinSegment {
  double t0_s = 0.0;          // seconds from the emulator's time origin (pass start)
  double omega0_rad_s = 0.0;  // rate at t0
  double target_rad_s = 0.0;  // commanded rate
  double ramp_rad_s2 = 0.0;   // |d omega / dt| while ramping
};

struct SpinProfile {
  std::vector<SpinSegment> segments;  // sorted by t0_s, first one covers all earlier times
  Eigen::Quaterniond q_BN0 = Eigen::Quaterniond::Identity();  // body to J2000 at t = 0
  Eigen::Vector3d axis_B = Eigen::Vector3d::UnitX();

  double omega_rad_s(double t_s) const;
  double omega_dot_rad_s2(double t_s) const;
  double angle_rad(double t_s) const;  // integral of omega from 0 to t (negative before 0)
  Eigen::Vector3d omega_BN_B(double t_s) const { return axis_B * omega_rad_s(t_s); }
  Eigen::Vector3d omega_dot_BN_B(double t_s) const { return axis_B * omega_dot_rad_s2(t_s); }
  // Attitude: body to J2000 (rotates body vectors into N).
  Eigen::Quaterniond q_BN(double t_s) const;
};

struct SpinState {
  std::int64_t t_tai_ns = 0;
  std::uint64_t sclk_ticks = 0;
  Eigen::Vector3d omega_BN_B = Eigen::Vector3d::Zero();
  Eigen::Vector3d omega_dot_BN_B = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q_BN = Eigen::Quaterniond::Identity();
};

// Bed surface height z = h(x, y) in B: mean plus a few seeded cosine modes.
struct BedMode {
  double kx_rad_m = 0.0, ky_rad_m = 0.0, amplitude_m = 0.0, phase_rad = 0.0;
};
// A crater left by a bead impact (BEAD event): a paraboloid bowl with a raised rim and an ejecta
// blanket, sized by the gravity-regime scaling of Holsapple (1993, Annu. Rev. Earth Planet. Sci.
// 21:333) for dry sand, pi_V = rho V / m = 0.132 pi_2^-0.51 with pi_2 = g a / U^2, and the rim
// radius R = 1.33 V^(1/3) of his scaling notes. Profile, with r the distance from the centre and
// z0 the pre-impact surface: z = z0 + H - (h + H)(1 - r^2/R^2) inside the rim (h below z0 at the
// centre, H above it at the crest r = R), an ejecta blanket H (R/r)^3 for R < r < 2R (the r^-3
// thickness decay of McGetchin, Settle & Head 1973, EPSL 20:226), nothing beyond. Excavated and
// deposited volumes balance (compaction neglected), which makes H = h / 3; h follows from V =
// pi R^2 h / 2 (the paraboloid). The crater appears whole at the impact (formation, about
// sqrt(R / g) in this gravity, is not modelled).
struct BedCrater {
  double t_s = 0.0;               // impact time, seconds from the emulator's origin
  double x_m = 0.0, y_m = 0.0;    // centre in B (under the bead muzzle)
  double radius_m = 0.0;          // rim crest radius: diameter = 2 radius
  double depth_m = 0.0;           // pre-impact surface to the lowest point
  double rim_height_m = 0.0;      // rim crest above the pre-impact surface
  double impact_speed_m_s = 0.0;  // the scaling's inputs: U, g, bead mass and radius
  double g_eff_m_s2 = 0.0;
  double bead_mass_kg = 0.0, bead_radius_m = 0.0;
  double volume_m3 = 0.0;  // V of the scaling
  // Height change at horizontal distance r from the centre (0 outside 2 R).
  double dz_m(double r_m) const;
};

struct BedProfile {
  double mean_height_m = -0.09;
  std::vector<BedMode> modes;
  std::vector<BedCrater> craters;  // sorted by t_s
  // The surface before any crater.
  double height_m(double x_m, double y_m) const;
  // The surface at time t_s: with the craters made by then.
  double height_m(double x_m, double y_m, double t_s) const;
};

// SCLK model: sclk_s(t) = sclk_at_start_s + t * (1 + drift) (+ jump_s once t >= jump_at_s).
struct ClockModel {
  std::int64_t pass_start_tai_ns = 0;  // t = 0
  double sclk_at_start_s = 0.0;
  double drift_ppm = 0.0;
  bool has_jump = false;
  double jump_at_s = 0.0;
  double jump_s = 0.0;
  double sclk_s(double t_s) const;
  // SCLK as downlinked: truncated to the 2^-16 s tick (CUC 4+2).
  std::uint64_t sclk_ticks(double t_s) const;
  std::int64_t tai_ns(double t_s) const;
};

// A packet as queued on the link (primary header included), for link-level checks.
struct TruthPacket {
  std::uint16_t apid = 0;
  std::uint8_t vc = 0;
  std::uint16_t sequence_count = 0;
  std::uint64_t sclk_ticks = 0;
  bool redump = false;
  std::size_t bytes = 0;
};

// The penetrometer's resistance model (emulator/README.md): F = A rho g_eff (k1 d + k2 d^2 / D)
// for a plate d below the surface, g_eff = omega^2 r at the plate.
struct PenetrationTruth {
  double k1 = 0.0, k2 = 0.0;  // dimensionless
  double bulk_density_kg_m3 = 0.0;
  double plate_area_m2 = 0.0, plate_diameter_m = 0.0;
  double surface_z_m = 0.0;  // the bed surface at the plate axis (before any crater)
};

// Size segregation of the vibrated bed (a pass whose experiment is of kind 3, vibration, ICD
// 0x050): while the experiment runs, each grain gains a vertical drift u(d) = rate ln(d / d_ref)
// on top of its slow random drift (walls still reflect it), so grains larger than d_ref rise and
// smaller ones sink: the sign of the Brazil-nut effect under vibration (Rosato, Strandburg, Prinz
// & Swendsen 1987, PRL 58:1038; Knight, Jaeger & Nagel 1993, PRL 70:3728, where large grains rise
// with the convection and fines sink). The logarithmic size dependence and the rate are the
// emulator's choice (a smooth monotonic law over the 1-10 mm range), not a result of those papers.
// The truth: mean height z_B of every grain of each size class (class_edges_m; grains outside
// them go to the end classes) against time, and the segregation trend.
struct SegregationTruth {
  bool active = false;    // kind-3 pass: the drift applies and the tables below are filled
  double t_on_s = 0.0;    // EXPERIMENT start, s from the emulator's origin
  double t_off_s = 0.0;   // EXPERIMENT stop
  double rate_m_s = 0.0;  // u(d) = rate ln(d / d_ref)
  double d_ref_m = 0.0;   // neither rises nor sinks
  std::vector<double> class_edges_m;  // ascending, classes = edges - 1
  std::vector<double> t_s;            // sample times (emulator time)
  std::vector<std::int64_t> t_tai_ns;
  std::vector<double> mean_height_m;        // (t_s, classes) row-major: mean z_B of all grains
  std::vector<std::uint32_t> class_grains;  // grains per class
  // Least-squares slope of (mean height of the largest class - that of the smallest) against
  // time over the samples: > 0 for the Brazil-nut sign.
  double trend_m_s = 0.0;
  // Per class, the mean vertical drift of its grains (u(d) plus their random drift): their rise
  // rate before the walls reflect any; and the largest class's minus the smallest's.
  std::vector<double> class_rate_m_s;
  double drift_trend_m_s = 0.0;
  // Vertical displacement the segregation gave a grain of diameter d by time t.
  double displacement_m(double diameter_m, double t_s) const;
  // The class of a diameter (0 .. classes - 1).
  std::size_t size_class(double diameter_m) const;
};

struct PassTruth {
  int pass_number = 1;
  ClockModel clock;
  SpinProfile spin;
  BedProfile bed;
  PenetrationTruth penetration;
  SegregationTruth segregation;
  std::vector<TruthSample>
      samples;  // every decoded-stream sample in the order its packet was queued
  std::vector<TruthImage> images;
  std::vector<TruthPacket> packets;    // every packet queued (image segments each)
  std::vector<SpinState> spin_states;  // at every IMU_A sample time of the recording
  std::map<std::uint16_t, std::uint64_t> packets_per_apid;  // queued, redumps included
  std::uint64_t packets_redumped = 0;  // packets that are re-dumps of an earlier pass
  std::uint64_t images_redumped = 0;
  std::uint64_t packets_left_in_store = 0;  // recorded packets the pass had no time to dump
  std::uint64_t cadus = 0;
  std::uint64_t idle_cadus = 0;
  std::uint64_t rs_damaged_cadus = 0;  // [anomalies] rs_errors_*: CADUs sent with symbol errors
};

}  // namespace aosat::emulator
