// Trajectory output in HDF5 following H5MD 1.1 (de Buyl, Colberg, Hoefling 2014, Comput. Phys.
// Commun. 185, 1546; h5md.nongnu.org), written on plain arrays so it needs nothing of the engine.
//
//   /h5md                      version = [1, 1]; author (name), creator (name, version)
//        /modules/units        version = [1, 0], system = "SI"  (H5MD units module)
//   /particles/<group>/box     dimension = 3, boundary = ["none"]*3; edges [3], offset [3] (m)
//                     /position, /velocity, (/omega)   step [n], time [n] (s), value [n][N][3]
//                     /species (material id), /radius, /mass, /id   time-independent, [N]
//   /observables/<name>        step [n], time [n], value [n][shape...], value has a "unit"
//                              attribute (double, or int64 for counts: unit "1")
//   /parameters                scene TOML and run notes as string attributes, numbers as
//                              scalar double / int64 attributes (non-H5MD group, allowed)
//   /contact_network           (optional) per-frame contact lists, flat with per-frame offsets
//                              (non-H5MD group: an H5MD element needs one shape for every frame)
// Every value dataset carries a "unit" attribute (H5MD units module). Frame: body frame B.
// Layout and reading with h5py: docs/twin_products.md.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "aosat/twin/grain_sample.hpp"

namespace aosat::twin {

class H5mdError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct H5mdOptions {
  std::string group = "grains";  // /particles/<group>
  std::string author = "AOSAT+ ground segment";
  std::string creator = "aosat twin";
  std::string creator_version = "0.1.0";
  bool write_velocity = true;
  bool write_omega = false;
  int deflate_level = 4;  // 0 = no compression; shuffle + deflate otherwise
};

// The contacts of one frame (a DEM contact network), as plain arrays of equal length.
struct ContactFrame {
  std::vector<std::int64_t> i;     // grain row (index into /particles/<group> datasets)
  std::vector<std::int64_t> j;     // the other grain's row, -1 for a wall contact
  std::vector<std::int32_t> wall;  // -1 for grain-grain, else an index into the wall names
  std::vector<double> overlap_m;
  std::vector<Eigen::Vector3d> force_normal_B_n;      // on grain i
  std::vector<Eigen::Vector3d> force_tangential_B_n;  // on grain i
  std::size_t size() const { return i.size(); }
};

class H5mdWriter {
 public:
  // Creates (truncates) the file and writes the time-independent data of the grains: species
  // (material id), radius, mass, id, and the box [box_lo, box_hi] (body frame, m).
  H5mdWriter(const std::filesystem::path& file, const GrainSample& grains,
             const Eigen::Vector3d& box_lo_B_m, const Eigen::Vector3d& box_hi_B_m,
             const H5mdOptions& options = {});
  ~H5mdWriter();
  H5mdWriter(const H5mdWriter&) = delete;
  H5mdWriter& operator=(const H5mdWriter&) = delete;

  std::size_t grain_count() const;

  // Appends one frame; arrays hold N grains (x y z contiguous per grain). omega may be null when
  // write_omega is off, velocity when write_velocity is off.
  void write_frame(std::int64_t step, double time_s, const Eigen::Vector3d* position_B_m,
                   const Eigen::Vector3d* velocity_B_m_s, const Eigen::Vector3d* omega_B_rad_s);

  // Declares a time series /observables/<name> whose values have the given shape ({} = scalar).
  int add_observable(const std::string& name, const std::vector<std::size_t>& shape,
                     const std::string& unit, const std::string& description);
  // The same with int64 values and unit "1" (H5MD unit grammar: a lone numeric factor, i.e.
  // dimensionless): counts.
  int add_count_observable(const std::string& name, const std::vector<std::size_t>& shape,
                           const std::string& description);
  // Appends one sample of prod(shape) values (doubles, or int64 for a count observable).
  void append_observable(int handle, std::int64_t step, double time_s, const double* values);
  void append_observable(int handle, std::int64_t step, double time_s, const std::int64_t* values);

  // Stores a string attribute under /parameters (the scene TOML, the command line).
  void set_parameter(const std::string& name, const std::string& text);
  // Stores a number under /parameters as a scalar attribute of HDF5 type IEEE F64LE (every bit
  // of the double kept), or STD I64LE.
  void set_number_parameter(const std::string& name, double value);
  void set_integer_parameter(const std::string& name, std::int64_t value);

  // Creates /contact_network (docs/twin_products.md); wall_names name the wall indices of
  // ContactFrame::wall. Then append_contacts adds one frame (any number of contacts, 0 too).
  void enable_contact_network(const std::vector<std::string>& wall_names);
  void append_contacts(std::int64_t step, double time_s, const ContactFrame& contacts);

  void flush();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace aosat::twin
