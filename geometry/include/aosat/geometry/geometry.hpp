// Geometry of the AOSAT+ laboratory (ICD section 5), as plain data.
// Frame convention: every position and direction here is in the spacecraft body frame B
// (origin at the centre of mass, +Z along the long axis toward the avionics, spin about +X).
// The chamber is fixed in B, so "chamber coordinates" are body-frame coordinates: r_P_B.
// Loaded from configs/geometry.toml; shared by the emulator, reconstruct and the twin as input.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <filesystem>
#include <string>
#include <vector>

namespace aosat::geometry {

struct Box {
  Eigen::Vector3d min_B{-0.10, -0.10, -0.16};
  Eigen::Vector3d max_B{0.10, 0.10, 0.04};
  bool contains(const Eigen::Vector3d& r_B) const {
    return (r_B.array() >= min_B.array()).all() && (r_B.array() <= max_B.array()).all();
  }
};

// Pinhole camera with Brown-Conrady distortion (OpenCV's k1,k2,p1,p2,k3 convention).
// Camera frame C: x right, y down (image rows), z forward (optical axis).
struct Camera {
  int id = 0;
  int width_px = 640;
  int height_px = 480;
  double fx_px = 600.0, fy_px = 600.0, cx_px = 319.5, cy_px = 239.5;
  std::array<double, 5> distortion{0, 0, 0, 0, 0};  // k1 k2 p1 p2 k3
  Eigen::Vector3d position_B = Eigen::Vector3d::Zero();
  Eigen::Matrix3d R_C_from_B = Eigen::Matrix3d::Identity();  // rotates body vectors into C

  Eigen::Vector3d to_camera(const Eigen::Vector3d& r_B) const { return R_C_from_B * (r_B - position_B); }
  // Ideal (undistorted) projection; false when behind the camera.
  bool project(const Eigen::Vector3d& r_B, Eigen::Vector2d& pixel) const;
  // Viewing ray through an undistorted pixel, unit direction in B.
  Eigen::Vector3d ray_B(const Eigen::Vector2d& pixel_undistorted) const;
  Eigen::Matrix3d intrinsic_matrix() const;
};

// A laser sheet: the plane n_B . r_B = offset_m.
struct LaserSheet {
  int id = 1;  // 1 or 2, matching illumination bits 1 and 2
  Eigen::Vector3d normal_B = Eigen::Vector3d::UnitX();
  double offset_m = 0.0;
};

struct Imu {
  std::string name;  // "IMU_A", "IMU_B"
  Eigen::Vector3d position_B = Eigen::Vector3d::Zero();
  Eigen::Matrix3d R_sensor_from_B = Eigen::Matrix3d::Identity();
};

struct Penetrometer {
  Eigen::Vector2d axis_xy_B{0.05, 0.05};
  Eigen::Vector3d direction_B{0, 0, -1};   // extension direction
  double plate_diameter_m = 0.020;
  double tip_home_z_m = 0.03;              // plate face z at position 0
  double stroke_m = 0.180;
  // Plate face centre for a rod extension.
  Eigen::Vector3d plate_centre_B(double extension_m) const {
    return Eigen::Vector3d(axis_xy_B.x(), axis_xy_B.y(), tip_home_z_m) + direction_B * extension_m;
  }
};

struct Taxel {
  int index = 0;
  Eigen::Vector3d centre_B = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal_B = Eigen::Vector3d::UnitZ();  // into the chamber
  Eigen::Vector3d shear1_B = Eigen::Vector3d::UnitX();  // fs1 direction
  Eigen::Vector3d shear2_B = Eigen::Vector3d::UnitY();  // fs2 direction
  double size_m = 0.01;                                 // square side
};

struct Vibrator {
  int id = 0;
  Eigen::Vector3d position_B = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal_B = Eigen::Vector3d::UnitX();  // wall normal, into the chamber
  double patch_size_m = 0.02;
};

struct Nozzle {
  Eigen::Vector3d position_B = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction_B{0, 0, -1};
};

struct Laboratory {
  Box chamber;
  std::vector<Camera> cameras;
  std::vector<LaserSheet> lasers;
  std::vector<Imu> imus;
  Penetrometer penetrometer;
  std::vector<Taxel> taxels;        // 142, in ICD order
  std::vector<Vibrator> vibrators;  // 12
  Nozzle bead_muzzle;
  double bead_diameter_m = 0.0025;
  double bead_density_kg_m3 = 2700.0;
  Nozzle gas_jet;
  double gas_tank_volume_m3 = 17e-6;
  double gas_tank_start_pa = 600.0;
  Eigen::Vector3d spin_axis_B = Eigen::Vector3d::UnitX();  // nominal spin axis (through the CoM)
  double grain_density_kg_m3 = 3000.0;
  double grain_diameter_min_m = 0.001;
  double grain_diameter_max_m = 0.010;
  double size_distribution_exponent = -3.0;  // dN/dd ~ d^-3

  const Camera& camera(int id) const;
  const LaserSheet& laser(int id) const;
};

// Throws std::runtime_error naming file, line and key on bad input (unknown keys rejected).
Laboratory load_laboratory(const std::filesystem::path& toml_file);
Laboratory parse_laboratory(const std::string& toml_text, const std::string& source_name);
// The nominal laboratory of ICD section 5 (configs/geometry.toml, compiled in).
Laboratory nominal_laboratory();

}  // namespace aosat::geometry
