// A set of spherical grains as plain arrays (structure of arrays), the exchange format between the
// grain sources (generator, LAMMPS data files, checkpoints) and the engine. SI units; positions,
// velocities and angular velocities in the body frame B (chamber coordinates).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace aosat::twin {

struct GrainSample {
  std::vector<std::int64_t> id;  // stable grain id (LAMMPS atom id or generator index)
  std::vector<int> material;     // index into the scene's material list
  std::vector<double> radius_m;
  std::vector<double> density_kg_m3;
  std::vector<Eigen::Vector3d> position_B_m;
  std::vector<Eigen::Vector3d> velocity_B_m_s;
  std::vector<Eigen::Vector3d> omega_B_rad_s;

  std::size_t size() const { return radius_m.size(); }
  void reserve(std::size_t n);
  void push(std::int64_t grain_id, int material_id, double radius, double density,
            const Eigen::Vector3d& r_B, const Eigen::Vector3d& v_B,
            const Eigen::Vector3d& w_B = Eigen::Vector3d::Zero());
  double mass_kg(std::size_t i) const;
  double total_mass_kg() const;
  double solid_volume_m3() const;
  // Axis-aligned bounds of the grain surfaces (position +- radius).
  Eigen::Vector3d lower_B_m() const;
  Eigen::Vector3d upper_B_m() const;
  void translate(const Eigen::Vector3d& offset_B_m);
  // Reorders the grains (every array, ids included) by cells of size cell_m: slabs one cell
  // thick across the longest extent, in order, and a Z-order (Morton) curve of the other two cell
  // coordinates within each slab, so grains near in space are near in memory. The engine keeps
  // the order it is given; in this order neighbours share cache lines and each thread's block of
  // grains is a compact region that meets the next one on a plane (the same purpose as LAMMPS's
  // atom_modify sort). Throws std::invalid_argument if cell_m is not positive.
  void sort_spatially(double cell_m);
};

}  // namespace aosat::twin
