// The bed library (private to the replay): a settled bed per key, made by the twin on first use
// and kept as a checkpoint in the library folder, catalogued in its beds.sqlite
// (products/bed_catalogue.hpp).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <iosfwd>
#include <string>

#include "aosat/replay/replay.hpp"
#include "aosat/twin/engine.hpp"

namespace aosat::replay {

struct BedRequest {
  std::filesystem::path library;
  Preset preset;
  std::string common_scene;  // [[material]], [contact], [walls], [fidelity] tables
  Eigen::Vector3d box_lo = Eigen::Vector3d::Zero(), box_hi = Eigen::Vector3d::Zero();
  double bed_top_z_m = 0.0;  // the measured (laser) bed height to trim to
  double spin_rpm = 0.0;     // spin to settle at
  std::uint64_t seed = 1;
  int threads = 0;
  double surface_cell_m = 0.005;  // cells of the surface estimate (bed_surface_z)
};

struct BedResult {
  std::filesystem::path checkpoint;
  std::string key;
  bool made = false;
  std::uint64_t grains = 0;
  double engine_s = 0.0;  // wall time inside the engine's steps (settling, relaxing)
};

// The twin's bed surface: in cells of `cell_m` across the box, the top of the highest grain, the
// median over the cells that hold grains (robust to a lone lofted grain). What a replay compares
// with the laser bed height, and what a library bed is trimmed to match.
double bed_surface_z(const twin::Engine& e, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                     double cell_m);

// The key of a request: spin rate to 0.01 rpm, bed height to 1 mm, region, preset, the scene's
// materials and contact tables (hashed), seed.
std::string bed_library_key(const BedRequest& request);

// Finds the bed for the request, or makes it: grains poured as a loose gas over the region,
// settled at the spin for preset.settle_s, trimmed to the measured bed height, relaxed, saved.
// ReplayError naming the library entry when a catalogued checkpoint is missing or unreadable.
BedResult bed_for(const BedRequest& request, std::ostream* progress);

}  // namespace aosat::replay
