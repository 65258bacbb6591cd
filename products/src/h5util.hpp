// Small RAII and helper layer over the HDF5 C API, private to products/. We use the C API (not
// the C++ wrapper) because SWMR, dimension scales (H5DS) and the image spec (H5IM) are C/HL APIs.
#pragma once

#include <hdf5.h>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "aosat/ingest/telemetry.hpp"
#include "aosat/products/pass_product.hpp"

namespace aosat::products::h5 {

// Owns one hid_t and closes it with the matching H5*close.
class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle() = default;
  Handle(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  ~Handle() { reset(); }
  Handle(Handle&& o) noexcept : id_(std::exchange(o.id_, H5I_INVALID_HID)), closer_(o.closer_) {}
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) {
      reset();
      id_ = std::exchange(o.id_, H5I_INVALID_HID);
      closer_ = o.closer_;
    }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  void reset() {
    if (id_ >= 0 && closer_ != nullptr) closer_(id_);
    id_ = H5I_INVALID_HID;
  }
  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  operator hid_t() const { return id_; }  // NOLINT: handles read like the C API they wrap

 private:
  hid_t id_ = H5I_INVALID_HID;
  Closer closer_ = nullptr;
};

// Throws ProductError("<what>: <path>") when an HDF5 call returned a negative status.
hid_t check(hid_t id, const std::string& what);
void check_status(herr_t status, const std::string& what);

Handle file_handle(hid_t id, const std::string& what);
Handle group_handle(hid_t id, const std::string& what);
Handle dataset_handle(hid_t id, const std::string& what);
Handle space_handle(hid_t id, const std::string& what);
Handle type_handle(hid_t id, const std::string& what);
Handle plist_handle(hid_t id, const std::string& what);
Handle attr_handle(hid_t id, const std::string& what);

// Native HDF5 type of a dictionary scalar type (not to be closed: predefined).
hid_t native_type(ingest::ScalarType type);
std::size_t scalar_bytes(ingest::ScalarType type);

// Fixed-length, null-padded C string type of `size` bytes (caller owns the handle).
Handle string_type(std::size_t size);

// Attributes on any object.
void write_attr_string(hid_t obj, const std::string& name, const std::string& value);
void write_attr_i64(hid_t obj, const std::string& name, std::int64_t value);
void write_attr_u64(hid_t obj, const std::string& name, std::uint64_t value);
void write_attr_f64(hid_t obj, const std::string& name, double value);
void write_attr_u8(hid_t obj, const std::string& name, std::uint8_t value);
bool has_attr(hid_t obj, const std::string& name);
std::string read_attr_string(hid_t obj, const std::string& name);
std::int64_t read_attr_i64(hid_t obj, const std::string& name);
double read_attr_f64(hid_t obj, const std::string& name);

// Group existence and child listing.
bool link_exists(hid_t loc, const std::string& path);
std::vector<std::string> child_names(hid_t group);

// Creates an extendible chunked dataset of rank 1 ((0)) or 2 ((0, columns)) with shuffle +
// deflate, chunked by rows.
Handle create_extendible(hid_t loc, const std::string& name, hid_t type, hsize_t columns,
                         bool compress = true);
// Appends rows (row-major, `rows * columns * H5Tget_size(mem_type)` bytes) at the end.
void append_rows(hid_t dataset, hid_t mem_type, const void* data, hsize_t rows);
// Number of rows (extent of dimension 0).
hsize_t row_count(hid_t dataset);
// Columns (1 for rank 1).
hsize_t column_count(hid_t dataset);
// Reads all of a dataset into bytes of its native memory type (type returned).
std::vector<std::uint8_t> read_all(hid_t dataset, Handle& mem_type_out);
template <typename T>
std::vector<T> read_column(hid_t dataset, hid_t mem_type) {
  std::vector<T> out(row_count(dataset) * column_count(dataset));
  if (!out.empty())
    check_status(H5Dread(dataset, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()),
                 "cannot read dataset");
  return out;
}

// Every row of a fixed-length string dataset, without the padding.
std::vector<std::string> read_strings(hid_t dataset);

// A fixed-size dataset written in full (no chunking).
void write_fixed(hid_t loc, const std::string& name, hid_t type, const void* data, hsize_t rows,
                 hsize_t columns = 0);

}  // namespace aosat::products::h5
