#include "aosat/twin/h5md_writer.hpp"

#include <hdf5.h>

#include <numeric>
#include <type_traits>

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

// A scalar number attribute: file type IEEE F64LE or STD I64LE, so the value keeps every bit.
void attr_number(hid_t obj, const std::string& name, hid_t file_type, hid_t mem_type,
                 const void* value) {
  if (H5Aexists(obj, name.c_str()) > 0) H5Adelete(obj, name.c_str());
  Id space(H5Screate(H5S_SCALAR), H5Sclose);
  Id a(check(H5Acreate2(obj, name.c_str(), file_type, space, H5P_DEFAULT, H5P_DEFAULT),
             "creating attribute " + name),
       H5Aclose);
  check(H5Awrite(a, mem_type, value), "writing attribute " + name, 0);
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

  void append(const void* data) { append_rows(data, 1); }

  // Appends n rows (none: nothing is written).
  void append_rows(const void* data, hsize_t n) {
    if (n == 0) return;
    std::vector<hsize_t> dims{rows + n}, start{rows}, count{n};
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
    rows += n;
  }
};

// An H5MD time-dependent element: a group with step, time and value.
struct Element {
  Id grp;
  Series step, time, value;
  bool integer = false;  // value is int64 (a count), else double
  void create(hid_t parent, const std::string& name, std::vector<hsize_t> inner, int deflate,
              const std::string& unit, bool integer_values = false) {
    integer = integer_values;
    grp = group(parent, name);
    step.create(grp, "step", H5T_STD_I64LE, H5T_NATIVE_INT64, {}, deflate, "");
    time.create(grp, "time", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {}, deflate, "s");
    if (integer)
      value.create(grp, "value", H5T_STD_I64LE, H5T_NATIVE_INT64, std::move(inner), deflate, unit);
    else
      value.create(grp, "value", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, std::move(inner), deflate,
                   unit);
  }
  void append(std::int64_t s, double t, const void* v) {
    step.append(&s);
    time.append(&t);
    value.append(v);
  }
};

// /contact_network: the frames' times and where each frame's rows are, then the rows of every
// frame one after the other.
struct ContactNetwork {
  Id grp;
  Series step, time, offset, count;
  Series i, j, wall, overlap, force_normal, force_tangential;
  std::int64_t rows = 0;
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
  std::unique_ptr<ContactNetwork> contacts;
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

int H5mdWriter::add_count_observable(const std::string& name, const std::vector<std::size_t>& shape,
                                     const std::string& description) {
  auto& m = *impl_;
  std::vector<hsize_t> inner(shape.begin(), shape.end());
  m.observables.emplace_back();
  m.observables.back().create(m.observables_group, name, inner, m.options.deflate_level, "1",
                              /*integer_values=*/true);
  if (!description.empty()) attr_string(m.observables.back().grp, "description", description);
  return static_cast<int>(m.observables.size() - 1);
}

namespace {
template <class T>
void append_to(std::vector<Element>& observables, int handle, std::int64_t step, double time_s,
               const T* values) {
  constexpr bool integer = std::is_same_v<T, std::int64_t>;
  if (handle < 0 || handle >= static_cast<int>(observables.size()))
    throw H5mdError("append_observable: unknown handle " + std::to_string(handle));
  Element& e = observables[std::size_t(handle)];
  if (e.integer != integer)
    throw H5mdError("append_observable: handle " + std::to_string(handle) + " holds " +
                    (e.integer ? "int64 counts" : "doubles") + ", given " +
                    (integer ? "int64" : "doubles"));
  e.append(step, time_s, values);
}
}  // namespace

void H5mdWriter::append_observable(int handle, std::int64_t step, double time_s,
                                   const double* values) {
  append_to(impl_->observables, handle, step, time_s, values);
}

void H5mdWriter::append_observable(int handle, std::int64_t step, double time_s,
                                   const std::int64_t* values) {
  append_to(impl_->observables, handle, step, time_s, values);
}

void H5mdWriter::set_parameter(const std::string& name, const std::string& text) {
  attr_string(impl_->parameters_group, name, text);
}

void H5mdWriter::set_number_parameter(const std::string& name, double value) {
  attr_number(impl_->parameters_group, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &value);
}

void H5mdWriter::set_integer_parameter(const std::string& name, std::int64_t value) {
  attr_number(impl_->parameters_group, name, H5T_STD_I64LE, H5T_NATIVE_INT64, &value);
}

void H5mdWriter::enable_contact_network(const std::vector<std::string>& wall_names) {
  auto& m = *impl_;
  if (m.contacts) throw H5mdError("enable_contact_network: already enabled");
  m.contacts = std::make_unique<ContactNetwork>();
  ContactNetwork& c = *m.contacts;
  const int z = m.options.deflate_level;
  c.grp = group(m.file, "contact_network");
  attr_string(c.grp, "description",
              "contacts per frame (overlap > 0), flat: frame k's rows are offset[k] to "
              "offset[k] + count[k] - 1 of i, j, wall, overlap, force_normal, force_tangential");
  attr_string(c.grp, "particles_group", "/particles/" + m.options.group);
  attr_string(c.grp, "index",
              "i, j: rows of the particles group's datasets (its id gives the grain's id)");
  attr_strings(c.grp, "wall_names", wall_names.empty() ? std::vector<std::string>{""} : wall_names);
  attr_string(c.grp, "frame", "B (body frame = chamber coordinates)");
  c.step.create(c.grp, "step", H5T_STD_I64LE, H5T_NATIVE_INT64, {}, z, "");
  c.time.create(c.grp, "time", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {}, z, "s");
  c.offset.create(c.grp, "offset", H5T_STD_I64LE, H5T_NATIVE_INT64, {}, z, "");
  c.count.create(c.grp, "count", H5T_STD_I64LE, H5T_NATIVE_INT64, {}, z, "");
  c.i.create(c.grp, "i", H5T_STD_I64LE, H5T_NATIVE_INT64, {}, z, "");
  c.j.create(c.grp, "j", H5T_STD_I64LE, H5T_NATIVE_INT64, {}, z, "");
  c.wall.create(c.grp, "wall", H5T_STD_I32LE, H5T_NATIVE_INT32, {}, z, "");
  c.overlap.create(c.grp, "overlap", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {}, z, "m");
  c.force_normal.create(c.grp, "force_normal", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {3}, z, "N");
  c.force_tangential.create(c.grp, "force_tangential", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {3}, z,
                            "N");
}

void H5mdWriter::append_contacts(std::int64_t step, double time_s, const ContactFrame& f) {
  auto& m = *impl_;
  if (!m.contacts) throw H5mdError("append_contacts: call enable_contact_network first");
  const std::size_t n = f.size();
  if (f.j.size() != n || f.wall.size() != n || f.overlap_m.size() != n ||
      f.force_normal_B_n.size() != n || f.force_tangential_B_n.size() != n)
    throw H5mdError("append_contacts: the frame's arrays differ in length");
  for (std::size_t k = 0; k < n; ++k)
    if (f.i[k] < 0 || std::size_t(f.i[k]) >= m.n || f.j[k] < -1 ||
        (f.j[k] >= 0 && std::size_t(f.j[k]) >= m.n) || ((f.j[k] < 0) != (f.wall[k] >= 0)))
      throw H5mdError("append_contacts: contact " + std::to_string(k) + " (i " +
                      std::to_string(f.i[k]) + ", j " + std::to_string(f.j[k]) + ", wall " +
                      std::to_string(f.wall[k]) + ") is not a grain pair or a grain-wall contact");
  ContactNetwork& c = *m.contacts;
  const std::int64_t count = static_cast<std::int64_t>(n);
  c.step.append(&step);
  c.time.append(&time_s);
  c.offset.append(&c.rows);
  c.count.append(&count);
  c.i.append_rows(f.i.data(), n);
  c.j.append_rows(f.j.data(), n);
  c.wall.append_rows(f.wall.data(), n);
  c.overlap.append_rows(f.overlap_m.data(), n);
  c.force_normal.append_rows(f.force_normal_B_n.data(), n);
  c.force_tangential.append_rows(f.force_tangential_B_n.data(), n);
  c.rows += count;
}

void H5mdWriter::flush() {
  H5Fflush(impl_->file, H5F_SCOPE_GLOBAL);
}

}  // namespace aosat::twin
