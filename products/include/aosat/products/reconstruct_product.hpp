// /reconstruct of a pass product (docs/reconstruct.md): the smoothed spin state, the grain tracks
// and the laser bed profiles of each camera, as plain tables. Whoever computed them (aosat
// reconstruct, aosat-reconstructd through the archiver) hands them here; products/ alone knows
// the HDF5 layout. The experiment science under /reconstruct/experiments is written after this
// by write_experiment_science (experiment_science.hpp).
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace aosat::products {

// /reconstruct/spin: one row per smoother step. Matrices are row-major (rows, 3) or (rows, 4).
struct SpinTable {
  std::vector<std::int64_t> time_tai_ns;
  std::vector<double> omega_BN_B, omega_BN_B_sigma;               // rad/s
  std::vector<double> omega_dot_BN_B, omega_dot_BN_B_sigma;       // rad/s^2
  std::vector<double> q_BN;                                       // x y z w, body to J2000
  std::vector<double> attitude_sigma;                             // rad, body axes
  std::array<std::vector<double>, 2> gyro_bias, gyro_bias_sigma;  // IMU_A, IMU_B: rad/s
  std::vector<double> floor_acceleration_B;                       // m/s^2 at (0, 0, -0.16) m
  std::vector<double> floor_acceleration_sigma;                   // m/s^2, one per row
  // imu_a_used, imu_b_used, imu_a_rejected, imu_b_rejected, adcs_used, adcs_rejected
  std::array<std::uint64_t, 6> sample_counts{};
  std::string model;  // the estimator and its sources
};

// One laser profile of one image: bed surface points on the sheet, chamber frame B, (n, 3).
struct ProfilePoints {
  std::uint32_t image_no = 0;
  int laser = 1;
  std::int64_t time_tai_ns = 0;
  std::vector<double> points_B_m;
};

// /reconstruct/cam<N>.
struct CameraTables {
  int camera = 0;
  // One row per track point.
  std::vector<std::int64_t> track_time_tai_ns;
  std::vector<double> track_id;
  std::vector<double> track_pixel;   // (n, 2) px
  std::vector<double> track_radius;  // px
  std::vector<double> track_r_B;     // (n, 3) m, NaN where not laser-lit
  // One row per laser profile.
  std::vector<std::int64_t> bed_time_tai_ns;
  std::vector<double> bed_height_z_B, bed_laser, bed_image_no;
  std::vector<ProfilePoints> profiles;
};

// /reconstruct/tracks3d: grains in 3D over time from a camera pair's simultaneous LED images
// (stereo matching, triangulation, linking: docs/reconstruct.md), chamber frame B.
struct Tracks3dTable {
  int camera_a = 0, camera_b = 2;  // attributes
  std::string method;              // attribute: models and sources
  // One row per track point.
  std::vector<std::int64_t> time_tai_ns;
  std::vector<double> track_id;
  std::vector<double> r_B;       // (n, 3) m
  std::vector<double> cov_B;     // (n, 9) m^2, the 3 x 3 covariance row-major
  std::vector<double> diameter;  // m, from the two views' sizes
  // One row per track (its constant-velocity fit; NaN for a one-point track).
  std::vector<double> velocity_track_id;
  std::vector<double> velocity_B;      // (m, 3) m/s
  std::vector<double> velocity_cov_B;  // (m, 9) m^2/s^2
};

struct ReconstructTables {
  std::string software;           // root attribute "software"
  std::string spin_state;         // root attribute "spin_state": what was done and why
  std::optional<SpinTable> spin;  // absent: an images-only pass
  std::vector<CameraTables> cameras;
  std::optional<Tracks3dTable> tracks3d;  // absent: no simultaneous camera pair in the pass
};

// Replaces /reconstruct of the finished pass product at pass_h5 with these tables. Throws
// ProductError naming the file and what failed (a product left flagged by a killed writer is
// refused: it needs h5clear -s first).
void write_reconstruct(const std::filesystem::path& pass_h5, const ReconstructTables& tables);

// The /reconstruct tables of the product at pass_h5 exactly as write_reconstruct stored them
// (cameras in camera order, profiles in time order), for the stages that republish a stored pass
// (`aosat replay`). Empty when the product was never reconstructed; ProductError naming file and
// dataset when a table is missing or of the wrong shape.
std::optional<ReconstructTables> read_reconstruct(const std::filesystem::path& pass_h5);

}  // namespace aosat::products
