// The science products of a pass's experiments, stored under /reconstruct/experiments/<id>/ of
// the pass product (docs/reconstruct.md section 5): whoever computed them (aosat reconstruct, from
// the reconstruct library's results) hands plain data here; products/ alone knows the HDF5
// layout. One group per experiment: scalar results as float64 attributes (units in their names),
// series as datasets on a time_tai_ns dimension scale (or on their own index), a one-line summary.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace aosat::products {

struct ScienceSeries {
  std::string name;         // e.g. "force_n"
  std::string units;        // SI, "1" for dimensionless
  std::string description;  // one line
  std::vector<double> values;
  std::size_t columns = 1;    // row-major (rows, columns) when > 1
  bool on_time_scale = true;  // rows are the group's time_tai_ns (else its own length)
};

struct ScienceScalar {
  std::string name;  // float64 attribute of the group, units in the name (depth_m, ...)
  double value = 0.0;
};

struct ExperimentScience {
  std::uint32_t experiment_id = 0;
  int kind = 0;           // ICD 0x050 EXPERIMENT kind
  std::string kind_name;  // "penetrometer", ...
  std::int64_t start_tai_ns = 0, stop_tai_ns = 0;
  std::string analysis;                   // "penetration", "bead_impact", "settling"
  std::string status;                     // "ok", or "skipped: why", or "partial: what is missing"
  std::string summary;                    // one line for listings (aosat experiments)
  std::string method;                     // the model and its sources
  std::vector<std::int64_t> time_tai_ns;  // the group's time scale (may be empty)
  std::vector<ScienceScalar> scalars;
  std::vector<ScienceSeries> series;
};

// Replaces /reconstruct/experiments of the finished pass product at pass_h5 with these (an empty
// list leaves an empty group). Throws ProductError naming the file and what failed.
void write_experiment_science(const std::filesystem::path& pass_h5,
                              const std::vector<ExperimentScience>& science);

struct ExperimentScienceSummary {
  std::uint32_t experiment_id = 0;
  std::string analysis, status, summary;
};
// What /reconstruct/experiments holds (empty when the group is absent), in experiment id order.
std::vector<ExperimentScienceSummary> read_experiment_science(const std::filesystem::path& pass_h5);

}  // namespace aosat::products
