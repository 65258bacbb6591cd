// Reader and writer for LAMMPS data files of `atom_style sphere` (LAMMPS manual, read_data:
// "Atoms" lines `id type diameter density x y z [ix iy iz]`, "Velocities" lines
// `id vx vy vz wx wy wz`), the format of the peer-benchmark initial states
// (../shared/bench/lammps/data). Only what sphere files use is accepted; anything else is an error
// naming file and line, never a crash. LAMMPS atom types 1..T map to material ids 0..T-1.
// Written by hand because LAMMPS ships no library for its data format.
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <stdexcept>
#include <string>

#include "aosat/twin/grain_sample.hpp"

namespace aosat::twin {

class LammpsDataError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct LammpsData {
  GrainSample grains;  // sorted by atom id; positions in the file's box coordinates
  int atom_types = 1;
  Eigen::Vector3d box_lo_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d box_hi_m = Eigen::Vector3d::Zero();
  bool has_velocities = false;
};

LammpsData read_lammps_data(const std::filesystem::path& file);
// Parses text; source_name is used in error messages ("file:line: ...").
LammpsData parse_lammps_data(const std::string& text, const std::string& source_name);
// Writes grains (with velocities) so that LAMMPS read_data and read_lammps_data accept them.
void write_lammps_data(const std::filesystem::path& file, const GrainSample& grains,
                       const Eigen::Vector3d& box_lo_m, const Eigen::Vector3d& box_hi_m,
                       int atom_types = 1);

}  // namespace aosat::twin
