#include "h5util.hpp"

#include <hdf5_hl.h>

#include <algorithm>
#include <cstring>

namespace aosat::products::h5 {

hid_t check(hid_t id, const std::string& what) {
  if (id < 0) throw ProductError(what);
  return id;
}

void check_status(herr_t status, const std::string& what) {
  if (status < 0) throw ProductError(what);
}

Handle file_handle(hid_t id, const std::string& what) {
  return {check(id, what), H5Fclose};
}
Handle group_handle(hid_t id, const std::string& what) {
  return {check(id, what), H5Gclose};
}
Handle dataset_handle(hid_t id, const std::string& what) {
  return {check(id, what), H5Dclose};
}
Handle space_handle(hid_t id, const std::string& what) {
  return {check(id, what), H5Sclose};
}
Handle type_handle(hid_t id, const std::string& what) {
  return {check(id, what), H5Tclose};
}
Handle plist_handle(hid_t id, const std::string& what) {
  return {check(id, what), H5Pclose};
}
Handle attr_handle(hid_t id, const std::string& what) {
  return {check(id, what), H5Aclose};
}

hid_t native_type(ingest::ScalarType type) {
  using ingest::ScalarType;
  switch (type) {
    case ScalarType::kU8:
      return H5T_NATIVE_UINT8;
    case ScalarType::kU16:
      return H5T_NATIVE_UINT16;
    case ScalarType::kU32:
      return H5T_NATIVE_UINT32;
    case ScalarType::kU64:
      return H5T_NATIVE_UINT64;
    case ScalarType::kI8:
      return H5T_NATIVE_INT8;
    case ScalarType::kI16:
      return H5T_NATIVE_INT16;
    case ScalarType::kI32:
      return H5T_NATIVE_INT32;
    case ScalarType::kI64:
      return H5T_NATIVE_INT64;
    case ScalarType::kF32:
      return H5T_NATIVE_FLOAT;
    case ScalarType::kF64:
      return H5T_NATIVE_DOUBLE;
  }
  return H5T_NATIVE_UINT8;
}

std::size_t scalar_bytes(ingest::ScalarType type) {
  return H5Tget_size(native_type(type));
}

Handle string_type(std::size_t size) {
  Handle t = type_handle(H5Tcopy(H5T_C_S1), "cannot create string type");
  check_status(H5Tset_size(t, std::max<std::size_t>(size, 1)), "cannot size string type");
  check_status(H5Tset_strpad(t, H5T_STR_NULLPAD), "cannot pad string type");
  return t;
}

namespace {
void write_attr(hid_t obj, const std::string& name, hid_t type, const void* value) {
  if (H5Aexists(obj, name.c_str()) > 0) H5Adelete(obj, name.c_str());
  Handle space = space_handle(H5Screate(H5S_SCALAR), "cannot create attribute space");
  Handle attr = attr_handle(H5Acreate2(obj, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT),
                            "cannot create attribute '" + name + "'");
  check_status(H5Awrite(attr, type, value), "cannot write attribute '" + name + "'");
}
}  // namespace

void write_attr_string(hid_t obj, const std::string& name, const std::string& value) {
  Handle t = string_type(value.size());
  // Fixed-length: h5py and netCDF readers both read it as a plain string.
  std::vector<char> buf(std::max<std::size_t>(value.size(), 1), '\0');
  std::memcpy(buf.data(), value.data(), value.size());
  write_attr(obj, name, t, buf.data());
}
void write_attr_i64(hid_t obj, const std::string& name, std::int64_t value) {
  write_attr(obj, name, H5T_NATIVE_INT64, &value);
}
void write_attr_u64(hid_t obj, const std::string& name, std::uint64_t value) {
  write_attr(obj, name, H5T_NATIVE_UINT64, &value);
}
void write_attr_f64(hid_t obj, const std::string& name, double value) {
  write_attr(obj, name, H5T_NATIVE_DOUBLE, &value);
}
void write_attr_u8(hid_t obj, const std::string& name, std::uint8_t value) {
  write_attr(obj, name, H5T_NATIVE_UINT8, &value);
}

bool has_attr(hid_t obj, const std::string& name) {
  return H5Aexists(obj, name.c_str()) > 0;
}

std::string read_attr_string(hid_t obj, const std::string& name) {
  Handle attr =
      attr_handle(H5Aopen(obj, name.c_str(), H5P_DEFAULT), "missing attribute '" + name + "'");
  Handle ftype = type_handle(H5Aget_type(attr), "cannot read attribute type '" + name + "'");
  if (H5Tget_class(ftype) != H5T_STRING)
    throw ProductError("attribute '" + name + "' is not a string");
  if (H5Tis_variable_str(ftype) > 0) {
    Handle mtype = type_handle(H5Tcopy(H5T_C_S1), "string type");
    H5Tset_size(mtype, H5T_VARIABLE);
    char* value = nullptr;
    check_status(H5Aread(attr, mtype, &value), "cannot read attribute '" + name + "'");
    std::string out = value != nullptr ? value : "";
    H5free_memory(value);
    return out;
  }
  const std::size_t size = H5Tget_size(ftype);
  std::vector<char> buf(size + 1, '\0');
  Handle mtype = string_type(size);
  check_status(H5Aread(attr, mtype, buf.data()), "cannot read attribute '" + name + "'");
  return std::string(buf.data(), strnlen(buf.data(), size));
}

std::int64_t read_attr_i64(hid_t obj, const std::string& name) {
  Handle attr =
      attr_handle(H5Aopen(obj, name.c_str(), H5P_DEFAULT), "missing attribute '" + name + "'");
  std::int64_t v = 0;
  check_status(H5Aread(attr, H5T_NATIVE_INT64, &v), "cannot read attribute '" + name + "'");
  return v;
}

double read_attr_f64(hid_t obj, const std::string& name) {
  Handle attr =
      attr_handle(H5Aopen(obj, name.c_str(), H5P_DEFAULT), "missing attribute '" + name + "'");
  double v = 0;
  check_status(H5Aread(attr, H5T_NATIVE_DOUBLE, &v), "cannot read attribute '" + name + "'");
  return v;
}

bool link_exists(hid_t loc, const std::string& path) {
  // H5Lexists needs every intermediate link to exist: walk the path one component at a time.
  std::string prefix;
  std::size_t start = path[0] == '/' ? 1 : 0;
  if (start == 1) prefix = "/";
  while (start < path.size()) {
    std::size_t end = path.find('/', start);
    if (end == std::string::npos) end = path.size();
    prefix += path.substr(start, end - start);
    if (H5Lexists(loc, prefix.c_str(), H5P_DEFAULT) <= 0) return false;
    prefix += "/";
    start = end + 1;
  }
  return true;
}

std::vector<std::string> child_names(hid_t group) {
  std::vector<std::string> names;
  H5Literate(
      group, H5_INDEX_NAME, H5_ITER_INC, nullptr,
      [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
        static_cast<std::vector<std::string>*>(data)->emplace_back(name);
        return 0;
      },
      &names);
  return names;
}

Handle create_extendible(hid_t loc, const std::string& name, hid_t type, hsize_t columns,
                         bool compress) {
  const int rank = columns == 0 ? 1 : 2;
  hsize_t dims[2] = {0, columns};
  hsize_t maxdims[2] = {H5S_UNLIMITED, columns};
  Handle space = space_handle(H5Screate_simple(rank, dims, maxdims),
                              "cannot create dataspace for '" + name + "'");
  // About 64 KiB per chunk: large enough for deflate to work, small enough for frequent flushes.
  const std::size_t row_bytes = H5Tget_size(type) * (columns == 0 ? 1 : columns);
  hsize_t chunk[2] = {std::clamp<hsize_t>(65536 / std::max<std::size_t>(row_bytes, 1), 16, 65536),
                      columns};
  Handle dcpl = plist_handle(H5Pcreate(H5P_DATASET_CREATE), "cannot create dcpl");
  check_status(H5Pset_chunk(dcpl, rank, chunk), "cannot set chunking for '" + name + "'");
  if (compress) {
    H5Pset_shuffle(dcpl);
    H5Pset_deflate(dcpl, 4);
  }
  return dataset_handle(H5Dcreate2(loc, name.c_str(), type, space, H5P_DEFAULT, dcpl, H5P_DEFAULT),
                        "cannot create dataset '" + name + "'");
}

hsize_t row_count(hid_t dataset) {
  Handle space = space_handle(H5Dget_space(dataset), "cannot read dataspace");
  hsize_t dims[H5S_MAX_RANK] = {0};
  const int rank = H5Sget_simple_extent_dims(space, dims, nullptr);
  if (rank <= 0) return rank == 0 ? 1 : 0;
  return dims[0];
}

hsize_t column_count(hid_t dataset) {
  Handle space = space_handle(H5Dget_space(dataset), "cannot read dataspace");
  hsize_t dims[H5S_MAX_RANK] = {0};
  const int rank = H5Sget_simple_extent_dims(space, dims, nullptr);
  hsize_t cols = 1;
  for (int i = 1; i < rank; ++i) cols *= dims[i];
  return cols;
}

void append_rows(hid_t dataset, hid_t mem_type, const void* data, hsize_t rows) {
  if (rows == 0) return;
  Handle fspace0 = space_handle(H5Dget_space(dataset), "cannot read dataspace");
  hsize_t dims[2] = {0, 0};
  const int rank = H5Sget_simple_extent_dims(fspace0, dims, nullptr);
  const hsize_t old_rows = dims[0];
  hsize_t new_dims[2] = {old_rows + rows, dims[1]};
  check_status(H5Dset_extent(dataset, new_dims), "cannot extend dataset");
  Handle fspace = space_handle(H5Dget_space(dataset), "cannot read dataspace");
  hsize_t start[2] = {old_rows, 0};
  hsize_t count[2] = {rows, dims[1]};
  check_status(H5Sselect_hyperslab(fspace, H5S_SELECT_SET, start, nullptr, count, nullptr),
               "cannot select rows");
  Handle mspace = space_handle(H5Screate_simple(rank, count, nullptr), "cannot create mspace");
  check_status(H5Dwrite(dataset, mem_type, mspace, fspace, H5P_DEFAULT, data), "cannot write rows");
}

std::vector<std::uint8_t> read_all(hid_t dataset, Handle& mem_type_out) {
  Handle ftype = type_handle(H5Dget_type(dataset), "cannot read dataset type");
  mem_type_out = type_handle(H5Tget_native_type(ftype, H5T_DIR_ASCEND), "no native type");
  const std::size_t n = row_count(dataset) * column_count(dataset);
  std::vector<std::uint8_t> out(n * H5Tget_size(mem_type_out));
  if (n > 0)
    check_status(H5Dread(dataset, mem_type_out, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()),
                 "cannot read dataset");
  return out;
}

std::vector<std::string> read_strings(hid_t dataset) {
  Handle ftype = type_handle(H5Dget_type(dataset), "cannot read string type");
  if (H5Tget_class(ftype) != H5T_STRING) throw ProductError("dataset is not a string dataset");
  const std::size_t width = H5Tget_size(ftype);
  const hsize_t n = row_count(dataset);
  std::vector<char> buf(n * width, '\0');
  Handle mtype = string_type(width);
  if (n > 0)
    check_status(H5Dread(dataset, mtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()),
                 "cannot read strings");
  std::vector<std::string> out;
  for (hsize_t i = 0; i < n; ++i) {
    const char* p = &buf[i * width];
    out.emplace_back(p, strnlen(p, width));
  }
  return out;
}

void write_fixed(hid_t loc, const std::string& name, hid_t type, const void* data, hsize_t rows,
                 hsize_t columns) {
  const int rank = columns == 0 ? 1 : 2;
  hsize_t dims[2] = {rows, columns};
  Handle space = space_handle(H5Screate_simple(rank, dims, nullptr),
                              "cannot create dataspace for '" + name + "'");
  Handle ds = dataset_handle(
      H5Dcreate2(loc, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
      "cannot create dataset '" + name + "'");
  if (rows > 0)
    check_status(H5Dwrite(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data),
                 "cannot write dataset '" + name + "'");
}

}  // namespace aosat::products::h5
