// The reconstruction of one pass (docs/reconstruct.md): the spin-state smoother (MEKF + RTS over
// both IMUs, ADCS and SPIN_CMD), grain detection and tracking per camera, laser bed profiles and
// the science of each experiment, computed from a pass's decoded samples and images (plain
// ingest types) by the reconstruct library. The same code serves `aosat reconstruct` (a stored
// product read through products::PassReader) and aosat-reconstructd (the samples it received),
// so both give the same /reconstruct. What it returns goes to the product through products/
// (write_reconstruct, write_experiment_science): nothing here knows HDF5 or DDS.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "aosat/geometry/geometry.hpp"
#include "aosat/ingest/telemetry.hpp"
#include "aosat/products/experiment_science.hpp"
#include "aosat/products/experiments.hpp"
#include "aosat/products/reconstruct_product.hpp"

namespace aosat::reconstruction {

// What a pass's reconstruction is computed from.
struct PassData {
  std::vector<ingest::StreamDef> streams;
  std::vector<std::vector<ingest::Sample>> samples;  // per stream, in generation (TAI) order
  std::vector<ingest::DecodedImage> images;          // camera by camera, each camera in TAI order
  std::vector<products::Experiment> experiments;
  const std::vector<ingest::Sample>* find(const std::string& stream,
                                          const ingest::StreamDef** def = nullptr) const;
};

// A finished pass product through products::PassReader (every dictionary stream it holds, its
// images and its /experiments). Throws products::ProductError naming the file.
PassData read_pass(const std::filesystem::path& product);

// Sorts each stream by TAI and the images camera by camera, then by TAI (ties keep arrival
// order), as a finished product stores them: what a daemon received, put in the product's order.
void sort_like_product(PassData& data);

struct Counts {
  std::size_t spin_states = 0, imu_samples[2] = {0, 0}, adcs_samples = 0, spin_commands = 0;
  std::size_t tracks = 0, profiles = 0, images_skipped = 0;
  std::size_t tracks3d = 0;  // /reconstruct/tracks3d (the stereo pair of cameras 0 and 2)
};

struct Reconstruction {
  bool spin_smoothed = false;  // false: no IMU or ADCS samples (an images-only pass)
  products::ReconstructTables tables;
  std::vector<products::ExperimentScience> science;
  Counts counts;
  std::vector<std::string> warnings;  // images that could not be decoded, by camera and number
  std::string summary_line() const;   // "spin states=N (...), grain tracks=N, ..."
};

// Runs the whole reconstruction. `software` names the caller in /reconstruct@software.
Reconstruction reconstruct_pass(const PassData& data, const geometry::Laboratory& lab,
                                const std::string& software);

// Writes tables and science into the finished product (replacing an earlier /reconstruct).
void write_reconstruction(const std::filesystem::path& product, const Reconstruction& r);

}  // namespace aosat::reconstruction
