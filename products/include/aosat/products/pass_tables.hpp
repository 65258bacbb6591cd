// Typed reads of a finished pass product's tables (docs/products.md, docs/reconstruct.md), for the
// stages that work from a product (the synchronised twin, later the services): a group's rows as
// plain data, with the CF scale_factor applied, so no caller reads HDF5 by path strings itself.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace aosat::products {

// One table: the rows of a group on its time axis. Each requested field as doubles in physical
// units (raw * scale_factor), row-major with `width` values per row (1 for a scalar field, 3 for
// a vector, ...).
struct TableColumn {
  std::size_t width = 1;
  std::string units;
  std::vector<double> values;  // rows * width
  // The telemetry dictionary's valid range of the field, in the same physical unit (raw bound
  // x scale_factor), when the product records one (attributes dictionary_min / dictionary_max).
  std::optional<double> dictionary_min, dictionary_max;
};
struct Table {
  std::string group;                   // e.g. "/telemetry/PEN"
  std::vector<std::int64_t> t_tai_ns;  // time_tai_ns (or `time_field`) of every row
  std::map<std::string, TableColumn> columns;
  std::size_t rows() const { return t_tai_ns.size(); }
  const TableColumn& column(const std::string& name) const;  // throws ProductError if absent
};

// True if the product at path has the group (e.g. "/reconstruct/spin").
bool has_group(const std::filesystem::path& path, const std::string& group);

// Names of the datasets directly in `group` (e.g. a stream's columns), sorted; empty when the
// group does not exist.
std::vector<std::string> dataset_names(const std::filesystem::path& path, const std::string& group);

// Whether a dataset of a stream or event group is one of the columns every stream carries beside
// its dictionary fields (time, clock, provenance, flags: docs/products.md), not a measurement.
bool is_provenance_column(const std::string& name);

// Reads `fields` of `group` (every one must exist, else ProductError naming file, group and
// field). time_field: the int64 TAI column of that group ("time_tai_ns", or e.g.
// "bed_time_tai_ns" in /reconstruct/cam<N>). A group that does not exist: ProductError, unless
// missing_ok, then an empty table.
Table read_table(const std::filesystem::path& path, const std::string& group,
                 const std::vector<std::string>& fields,
                 const std::string& time_field = "time_tai_ns", bool missing_ok = false);

}  // namespace aosat::products
