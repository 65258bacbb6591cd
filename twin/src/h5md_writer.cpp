#include "aosat/twin/h5md_writer.hpp"

#include <hdf5.h>

#include <numeric>

namespace aosat::twin {
namespace {

// Owns one HDF5 identifier and closes it with the matching H5*close.
class Id {
 public:
  Id() = default;
  Id(hid_t id, herr_t (*close)(hid_t)) : id_(id), close_(close) {}
  Id(Id&& o) noexcept : id_(o.id_), close_(o.close_) { o.id_ = -1; }
  Id& operator=(Id&& o) noexcept {
    reset();
    id_ = o.id_;
    close_ = o.close_;
    o.id_ = -1;
    return *this;
  }
  ~Id() { reset(); }
  void reset() {
    if (id_ >= 0 && close_) close_(id_);
    id_ = -1;
  }
  hid_t get() const { return id_; }
  operator hid_t() const { return id_; }

 private:
  hid_t id_ = -1;
  herr_t (*close_)(hid_t) = nullptr;
};

hid_t check(hid_t id, const std::string& what) {
  if (id < 0) throw H5mdError("HDF5: " + what + " failed");
  return id;
}
void check(herr_t status, const std::string& what, int) {
  if (status < 0) throw H5mdError("HDF5: " + what + " failed");
}

Id group(hid_t parent, const std::string& name) {
  return Id(check(H5Gcreate2(parent, name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                  "creating group " + name),
            H5Gclose);
}

void attr_string(hid_t obj, const std::string& name, const std::string& value) {
  Id type(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(type, value.empty() ? 1 : value.size());
  H5Tset_strpad(type, H5T_STR_NULLPAD);
  H5Tset_cset(type, H5T_CSET_UTF8);
  Id space(H5Screate(H5S_SCALAR), H5Sclose);
  Id a(check(H5Acreate2(obj, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT),
             "creating attribute " + name),
       H5Aclose);
  const char empty = 0;
  check(H5Awrite(a, type, value.empty() ? &empty : value.data()), "writing attribute " + name, 0);
}

void attr_strings(hid_t obj, const std::string& name, const std::vector<std::string>& values) {
  std::size_t len = 1;
  for (const auto& v : values) len = std::max(len, v.size());
  std::string buf(len * values.size(), '\0');
  for (std::size_t i = 0; i < values.size(); ++i) buf.replace(i * len, values[i].size(), values[i]);
  Id type(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(type, len);
  H5Tset_strpad(type, H5T_STR_NULLPAD);
  hsize_t n = values.size();
  Id space(H5Screate_simple(1, &n, nullptr), H5Sclose);
  Id a(check(H5Acreate2(obj, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT),
             "creating attribute " + name),
       H5Aclose);
  check(H5Awrite(a, type, buf.data()), "writing attribute " + name, 0);
}

void attr_ints(hid_t obj, const std::string& name, const std::vector<int>& values, bool scalar) {
  hsize_t n = values.size();
  Id space(scalar ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr), H5Sclose);
  Id a(check(H5Acreate2(obj, name.c_str(), H5T_STD_I32LE, space, H5P_DEFAULT, H5P_DEFAULT),
             "creating attribute " + name),
       H5Aclose);
  check(H5Awrite(a, H5T_NATIVE_INT, values.data()), "writing attribute " + name, 0);
}

// Fixed-size dataset [dims] written in one go.
void fixed_dataset(hid_t parent, const std::string& name, hid_t file_type, hid_t mem_type,
                   const std::vector<hsize_t>& dims, const void* data, const std::string& unit) {
  Id space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose);
  Id d(check(H5Dcreate2(parent, name.c_str(), file_type, space, H5P_DEFAULT, H5P_DEFAULT,
                        H5P_DEFAULT),
             "creating dataset " + name),
       H5Dclose);
  check(H5Dwrite(d, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), "writing dataset " + name, 0);
  if (!unit.empty()) attr_string(d, "unit", unit);
}

// An extendible dataset [n][inner...], appended one row at a time.
struct Series {
  Id dataset;
  std::vector<hsize_t> inner;
  hsize_t rows = 0;
  hid_t mem_type = H5T_NATIVE_DOUBLE;

  void create(hid_t parent, const std::string& name, hid_t file_type, hid_t mem,
              std::vector<hsize_t> inner_dims, int deflate, const std::string& unit) {
    inner = std::move(inner_dims);
    mem_type = mem;
    std::vector<hsize_t> dims{0}, maxdims{H5S_UNLIMITED}, chunk{1};
    hsize_t row = 1;
    for (auto d : inner) {
      dims.push_back(d);
      maxdims.push_back(d);
      chunk.push_back(std::max<hsize_t>(d, 1));
      row *= std::max<hsize_t>(d, 1);
    }
    // Small rows (steps, times, scalars) get long chunks so a series is not one chunk a sample.
    if (row < 4096) chunk[0] = std::max<hsize_t>(1, 4096 / row);
    Id space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), maxdims.data()),
             H5Sclose);
    Id plist(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
    H5Pset_chunk(plist, static_cast<int>(chunk.size()), chunk.data());
    if (deflate > 0) {
      H5Pset_shuffle(plist);
      H5Pset_deflate(plist, static_cast<unsigned>(deflate));
    }
    dataset = Id(
        check(H5Dcreate2(parent, name.c_str(), file_type, space, H5P_DEFAULT, plist, H5P_DEFAULT),
              "creating dataset " + name),
        H5Dclose);
    if (!unit.empty()) attr_string(dataset, "unit", unit);
  }

  void append(const void* data) {
    std::vector<hsize_t> dims{rows + 1}, start{rows}, count{1};
    for (auto d : inner) {
      dims.push_back(d);
      start.push_back(0);
      count.push_back(d);
    }
    check(H5Dset_extent(dataset, dims.data()), "extending dataset", 0);
    Id fspace(H5Dget_space(dataset), H5Sclose);
    H5Sselect_hyperslab(fspace, H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr);
    Id mspace(H5Screate_simple(static_cast<int>(count.size()), count.data(), nullptr), H5Sclose);
    check(H5Dwrite(dataset, mem_type, mspace, fspace, H5P_DEFAULT, data), "appending a row", 0);
    ++rows;
  }
};

// An H5MD time-dependent element: a group with step, time and value.
struct Element {
  Id grp;
  Series step, time, value;
  void create(hid_t parent, const std::string& name, std::vector<hsize_t> inner, int deflate,
              const std::string& unit) {
    grp = group(parent, name);
    step.create(grp, "step", H5T_STD_I64LE, H5T_NATIVE_INT64, {}, deflate, "");
    time.create(grp, "time", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {}, deflate, "s");
    value.create(grp, "value", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, std::move(inner), deflate, unit);
  }
  void append(std::int64_t s, double t, const double* v) {
    step.append(&s);
    time.append(&t);
    value.append(v);
  }
};

}  // namespace

struct H5mdWriter::Impl {
  H5mdOptions options;
  std::size_t n = 0;
  Id file;
  Id particles_group;
  Id observables_group;
  Id parameters_group;
  Element position, velocity, omega;
  std::vector<Element> observables;
};

H5mdWriter::H5mdWriter(const std::filesystem::path& path, const GrainSample& grains,
                       const Eigen::Vector3d& box_lo, const Eigen::Vector3d& box_hi,
                       const H5mdOptions& options)
    : impl_(std::make_unique<Impl>()) {
  auto& m = *impl_;
  m.options = options;
  m.n = grains.size();
  if (m.n == 0) throw H5mdError(path.string() + ": no grains to write");
  // HDF5 prints its own error stack on failure; we report our own message instead.
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  // File format version 2 or later (H5MD recommends it: it tracks creation times).
  Id fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  H5Pset_libver_bounds(fapl, H5F_LIBVER_V18, H5F_LIBVER_LATEST);
  hid_t f = H5Fcreate(path.string().c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl);
  if (f < 0) throw H5mdError(path.string() + ": cannot create HDF5 file");
  m.file = Id(f, H5Fclose);

  {
    Id h5md = group(m.file, "h5md");
    attr_ints(h5md, "version", {1, 1}, false);
    Id author = group(h5md, "author");
    attr_string(author, "name", options.author);
    Id creator = group(h5md, "creator");
    attr_string(creator, "name", options.creator);
    attr_string(creator, "version", options.creator_version);
    Id modules = group(h5md, "modules");
    Id units = group(modules, "units");
    attr_ints(units, "version", {1, 0}, false);
    attr_string(units, "system", "SI");
  }

  Id particles = group(m.file, "particles");
  m.particles_group = group(particles, options.group);
  const hid_t pg = m.particles_group;
  {
    Id box = group(pg, "box");
    attr_ints(box, "dimension", {3}, true);
    attr_strings(box, "boundary", {"none", "none", "none"});
    const Eigen::Vector3d edges = box_hi - box_lo;
    fixed_dataset(box, "edges", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {3}, edges.data(), "m");
    fixed_dataset(box, "offset", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {3}, box_lo.data(), "m");
  }
  const hsize_t n = m.n;
  std::vector<double> mass(m.n);
  for (std::size_t i = 0; i < m.n; ++i) mass[i] = grains.mass_kg(i);
  // Empty samples still get well-formed (zero-length) datasets; HDF5 needs a non-null buffer.
  static const double zero = 0;
  auto ptr = [&](const auto& v) -> const void* {
    return v.empty() ? static_cast<const void*>(&zero) : v.data();
  };
  fixed_dataset(pg, "species", H5T_STD_I32LE, H5T_NATIVE_INT, {n}, ptr(grains.material), "");
  fixed_dataset(pg, "radius", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {n}, ptr(grains.radius_m), "m");
  fixed_dataset(pg, "mass", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {n}, ptr(mass), "kg");
  fixed_dataset(pg, "id", H5T_STD_I64LE, H5T_NATIVE_INT64, {n}, ptr(grains.id), "");

  const int z = options.deflate_level;
  m.position.create(pg, "position", {n, 3}, z, "m");
  if (options.write_velocity) m.velocity.create(pg, "velocity", {n, 3}, z, "m s-1");
  if (options.write_omega) m.omega.create(pg, "omega", {n, 3}, z, "rad s-1");
  m.observables_group = group(m.file, "observables");
  m.parameters_group = group(m.file, "parameters");
  attr_string(m.parameters_group, "frame", "B (body frame = chamber coordinates)");
}

H5mdWriter::~H5mdWriter() = default;

std::size_t H5mdWriter::grain_count() const {
  return impl_->n;
}

void H5mdWriter::write_frame(std::int64_t step, double time_s, const Eigen::Vector3d* r,
                             const Eigen::Vector3d* v, const Eigen::Vector3d* w) {
  auto& m = *impl_;
  static_assert(sizeof(Eigen::Vector3d) == 3 * sizeof(double), "Vector3d must be 3 packed doubles");
  static const double zero[3] = {0, 0, 0};
  auto data = [&](const Eigen::Vector3d* p) { return m.n == 0 ? zero : (p ? p->data() : nullptr); };
  if (!data(r)) throw H5mdError("write_frame: positions missing");
  m.position.append(step, time_s, data(r));
  if (m.options.write_velocity) {
    if (!data(v)) throw H5mdError("write_frame: velocities missing (write_velocity is on)");
    m.velocity.append(step, time_s, data(v));
  }
  if (m.options.write_omega) {
    if (!data(w)) throw H5mdError("write_frame: angular velocities missing (write_omega is on)");
    m.omega.append(step, time_s, data(w));
  }
}

int H5mdWriter::add_observable(const std::string& name, const std::vector<std::size_t>& shape,
                               const std::string& unit, const std::string& description) {
  auto& m = *impl_;
  std::vector<hsize_t> inner(shape.begin(), shape.end());
  m.observables.emplace_back();
  m.observables.back().create(m.observables_group, name, inner, m.options.deflate_level, unit);
  if (!description.empty()) attr_string(m.observables.back().grp, "description", description);
  return static_cast<int>(m.observables.size() - 1);
}

void H5mdWriter::append_observable(int handle, std::int64_t step, double time_s,
                                   const double* values) {
  auto& m = *impl_;
  if (handle < 0 || handle >= static_cast<int>(m.observables.size()))
    throw H5mdError("append_observable: unknown handle " + std::to_string(handle));
  m.observables[handle].append(step, time_s, values);
}

void H5mdWriter::set_parameter(const std::string& name, const std::string& text) {
  attr_string(impl_->parameters_group, name, text);
}

void H5mdWriter::flush() {
  H5Fflush(impl_->file, H5F_SCOPE_GLOBAL);
}

}  // namespace aosat::twin
