// The experiments table in a pass product (/experiments, docs/products.md): reading its inputs
// from the event and HK streams, writing it, reading it back. Private to products/.
#pragma once

#include <hdf5.h>

#include <optional>
#include <vector>

#include "aosat/products/experiments.hpp"

namespace aosat::products::experiment_table {

// The EVENT_* groups under /events (by their `tag` attribute: 6 EXPERIMENT, any other a device
// command) and the HK group under /telemetry (attribute apid = 0x010), as rows in file order.
// Throws ProductError naming the group and dataset when one lacks a field the table needs.
ExperimentInputs read_inputs(hid_t file, std::int64_t pass_start_tai_ns,
                             std::int64_t pass_stop_tai_ns);

// Creates /experiments and /experiments/commands (the file must not have them yet).
void write(hid_t file, const std::vector<Experiment>& experiments);

// The stored table, or nullopt when the file has no /experiments (a product written before the
// table existed, or the staging layout of an unfinished pass).
std::optional<std::vector<Experiment>> read(hid_t file);

}  // namespace aosat::products::experiment_table
