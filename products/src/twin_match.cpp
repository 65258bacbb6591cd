// Matched telemetry/twin runs in the pass product: /twin/<experiment_id>/<run_name>/ (layout in
// docs/products.md, "Twin runs").
//
// Safety of the rest of the product: HDF5 1.10 has no journal, so a process killed while it
// rewrites the root group's metadata in place can leave the whole file unreadable. A twin run is
// therefore written into a copy of the product (PASS.h5.twin-<pid>.tmp next to it), fsync'd and
// renamed over the original, as PassProduct::finish() does: whatever happens, the path holds either
// the old product or the new one. The copy is made under an exclusive flock() on the original,
// the same lock HDF5 1.10 takes on a file it opens for writing (readers take it shared), so two
// writers of twin runs cannot lose each other's run and nobody writes while another process has
// the product open. Everything the caller handed in is checked before the product is touched.
#include "aosat/products/twin_match.hpp"

#include <fcntl.h>
#include <hdf5.h>
#include <hdf5_hl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <set>
#include <thread>

#include "aosat/products/pass_product.hpp"
#include "h5util.hpp"

namespace aosat::products {
namespace {

using h5::Handle;

constexpr const char* kTwinGroup = "/twin";
constexpr const char* kMaterialGroup = "material_parameters";
constexpr const char* kSceneDataset = "scene_toml";
constexpr const char* kTrajectoryLink = "trajectory";
constexpr const char* kTimeDataset = "time_tai_ns";
constexpr const char* kChannelDataset = "channel";
// How long write_twin_run waits for another process to close the product.
constexpr auto kLockWait = std::chrono::seconds(10);

const double kNaN = std::numeric_limits<double>::quiet_NaN();

// ---- Checks of what the caller hands in ---------------------------------------------------------

void check_link_name(const std::string& what, const std::string& name) {
  if (name.empty() || name == "." || name == ".." || name.find('/') != std::string::npos ||
      name.find('\0') != std::string::npos)
    throw ProductError(what + " '" + name +
                       "' cannot be an HDF5 group name (empty, '.', '..', or contains '/')");
}

void check_series(const MatchedSeries& s) {
  const std::string what = "series '" + s.name + "'";
  if (s.channels == 0) throw ProductError(what + ": channels is 0");
  if (!s.channel_names.empty() && s.channel_names.size() != s.channels)
    throw ProductError(what + ": " + std::to_string(s.channel_names.size()) +
                       " channel names for " + std::to_string(s.channels) + " channels");
  const std::size_t n = s.t_tai_ns.size() * s.channels;
  auto check_size = [&](const std::vector<double>& v, const char* field, bool may_be_empty) {
    if (v.size() == n || (may_be_empty && v.empty())) return;
    throw ProductError(what + ": " + field + " has " + std::to_string(v.size()) +
                       " values, expected " + std::to_string(s.t_tai_ns.size()) + " times x " +
                       std::to_string(s.channels) + " channels = " + std::to_string(n));
  };
  check_size(s.observed, "observed", false);
  check_size(s.observed_sigma, "observed_sigma", false);
  check_size(s.twin, "twin", false);
  check_size(s.twin_scatter, "twin_scatter", true);
  if (!std::is_sorted(s.t_tai_ns.begin(), s.t_tai_ns.end()))
    throw ProductError(what + ": t_tai_ns is not sorted");
  if (s.telemetry_gaps_tai_ns.size() % 2 != 0)
    throw ProductError(what + ": telemetry_gaps_tai_ns holds an odd count (start, stop pairs)");
}

void check_run(const TwinRun& run) {
  check_link_name("run name", run.run_name);
  std::set<std::string> names;
  for (const auto& s : run.series) {
    check_link_name("series name", s.name);
    if (s.name == kMaterialGroup || s.name == kSceneDataset || s.name == kTrajectoryLink)
      throw ProductError("series name '" + s.name + "' is reserved in a twin run group");
    if (!names.insert(s.name).second) throw ProductError("two series are named '" + s.name + "'");
    check_series(s);
  }
  for (const auto& [key, value] : run.material_parameters)
    if (key.empty()) throw ProductError("a material parameter has an empty name");
  if (run.imu_gaps_tai_ns.size() % 2 != 0)
    throw ProductError("imu_gaps_tai_ns holds an odd count (start, stop pairs)");
}

// ---- Residuals ----------------------------------------------------------------------------------

struct Residuals {
  std::vector<double> residual;    // observed - twin
  std::vector<double> normalised;  // residual / sqrt(sigma^2 + scatter^2)
  std::vector<std::uint8_t> gap;   // 1: no telemetry
};

// Combined 1-sigma of entry k; NaN when it is unknown or not positive (the normalised residual
// is then undefined rather than infinite).
double combined_sigma(const MatchedSeries& s, std::size_t k) {
  const double so = s.observed_sigma[k];
  const double st = s.twin_scatter.empty() ? 0.0 : s.twin_scatter[k];
  const double sigma = std::sqrt(so * so + st * st);
  return std::isfinite(sigma) && sigma > 0.0 ? sigma : kNaN;
}

Residuals residuals_of(const MatchedSeries& s) {
  Residuals r;
  const std::size_t n = s.observed.size();
  r.residual.resize(n);
  r.normalised.resize(n);
  r.gap.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    r.gap[k] = std::isnan(s.observed[k]) ? 1 : 0;
    r.residual[k] = s.observed[k] - s.twin[k];  // NaN where either is missing
    r.normalised[k] = r.residual[k] / combined_sigma(s, k);
  }
  return r;
}

// ---- HDF5 helpers local to this layout ----------------------------------------------------------

template <typename T>
void write_attr_number(hid_t obj, const std::string& name, hid_t type, T value) {
  if (H5Aexists(obj, name.c_str()) > 0) H5Adelete(obj, name.c_str());
  Handle space = h5::space_handle(H5Screate(H5S_SCALAR), "cannot create attribute space");
  Handle attr =
      h5::attr_handle(H5Acreate2(obj, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT),
                      "cannot create attribute '" + name + "'");
  h5::check_status(H5Awrite(attr, type, &value), "cannot write attribute '" + name + "'");
}

template <typename T>
T read_attr_number(hid_t obj, const std::string& name, hid_t type) {
  Handle attr =
      h5::attr_handle(H5Aopen(obj, name.c_str(), H5P_DEFAULT), "missing attribute '" + name + "'");
  T value{};
  h5::check_status(H5Aread(attr, type, &value), "cannot read attribute '" + name + "'");
  return value;
}

Handle open_group(hid_t loc, const std::string& path) {
  return h5::group_handle(H5Gopen2(loc, path.c_str(), H5P_DEFAULT),
                          "cannot open group '" + path + "'");
}

Handle open_dataset(hid_t loc, const std::string& path) {
  return h5::dataset_handle(H5Dopen2(loc, path.c_str(), H5P_DEFAULT),
                            "cannot open dataset '" + path + "'");
}

Handle ensure_group(hid_t loc, const std::string& path) {
  if (h5::link_exists(loc, path)) return open_group(loc, path);
  return h5::group_handle(H5Gcreate2(loc, path.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                          "cannot create group '" + path + "'");
}

// A group whose links are listed in creation order (series come back in the order written).
Handle create_ordered_group(hid_t loc, const std::string& name) {
  Handle gcpl = h5::plist_handle(H5Pcreate(H5P_GROUP_CREATE), "cannot create gcpl");
  h5::check_status(H5Pset_link_creation_order(gcpl, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED),
                   "cannot track creation order");
  return h5::group_handle(H5Gcreate2(loc, name.c_str(), H5P_DEFAULT, gcpl, H5P_DEFAULT),
                          "cannot create group '" + name + "'");
}

struct ChildLink {
  std::string name;
  H5L_type_t type;
};

// In creation order; by name for a group written without a creation-order index.
std::vector<ChildLink> children_in_creation_order(hid_t group) {
  std::vector<ChildLink> out;
  const auto collect = [](hid_t, const char* name, const H5L_info_t* info, void* data) -> herr_t {
    static_cast<std::vector<ChildLink>*>(data)->push_back({name, info->type});
    return 0;
  };
  if (H5Literate(group, H5_INDEX_CRT_ORDER, H5_ITER_INC, nullptr, collect, &out) < 0) {
    out.clear();
    h5::check_status(H5Literate(group, H5_INDEX_NAME, H5_ITER_INC, nullptr, collect, &out),
                     "cannot list the series of a run");
  }
  return out;
}

bool is_group(hid_t loc, const std::string& name) {
  H5O_info_t info;
  if (H5Oget_info_by_name(loc, name.c_str(), &info, H5P_DEFAULT) < 0) return false;
  return info.type == H5O_TYPE_GROUP;
}

// Fixed-length UTF-8 string type of `size` bytes (size 0 is stored as one NUL byte).
Handle utf8_string_type(std::size_t size) {
  Handle t = h5::string_type(size);
  h5::check_status(H5Tset_cset(t, H5T_CSET_UTF8), "cannot set string character set");
  return t;
}

void write_string_scalar(hid_t loc, const std::string& name, const std::string& value) {
  Handle t = utf8_string_type(value.size());
  std::vector<char> buf(std::max<std::size_t>(value.size(), 1), '\0');
  std::memcpy(buf.data(), value.data(), value.size());
  Handle space = h5::space_handle(H5Screate(H5S_SCALAR), "cannot create dataspace");
  Handle ds = h5::dataset_handle(
      H5Dcreate2(loc, name.c_str(), t, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
      "cannot create dataset '" + name + "'");
  h5::check_status(H5Dwrite(ds, t, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()),
                   "cannot write dataset '" + name + "'");
}

// Reads a fixed- or variable-length string dataset: one string (scalar) or a list (rank 1).
std::vector<std::string> read_strings(hid_t ds, const std::string& name) {
  Handle ftype = h5::type_handle(H5Dget_type(ds), "cannot read type of '" + name + "'");
  if (H5Tget_class(ftype) != H5T_STRING) throw ProductError("'" + name + "' is not a string");
  Handle space = h5::space_handle(H5Dget_space(ds), "cannot read dataspace of '" + name + "'");
  const hssize_t n = H5Sget_simple_extent_npoints(space);
  if (n < 0) throw ProductError("cannot size '" + name + "'");
  std::vector<std::string> out;
  if (n == 0) return out;
  if (H5Tis_variable_str(ftype) > 0) {
    Handle mtype = h5::type_handle(H5Tcopy(H5T_C_S1), "string type");
    H5Tset_size(mtype, H5T_VARIABLE);
    H5Tset_cset(mtype, H5Tget_cset(ftype));
    std::vector<char*> ptrs(static_cast<std::size_t>(n), nullptr);
    h5::check_status(H5Dread(ds, mtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, ptrs.data()),
                     "cannot read '" + name + "'");
    for (char* p : ptrs) out.emplace_back(p != nullptr ? p : "");
    H5Dvlen_reclaim(mtype, space, H5P_DEFAULT, ptrs.data());
    return out;
  }
  const std::size_t size = H5Tget_size(ftype);
  Handle mtype = h5::string_type(size);
  H5Tset_cset(mtype, H5Tget_cset(ftype));
  std::vector<char> buf(size * static_cast<std::size_t>(n), '\0');
  h5::check_status(H5Dread(ds, mtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()),
                   "cannot read '" + name + "'");
  for (hssize_t i = 0; i < n; ++i) {
    const char* p = buf.data() + static_cast<std::size_t>(i) * size;
    out.emplace_back(p, strnlen(p, size));
  }
  return out;
}

void describe(hid_t ds, const std::string& units, const std::string& description) {
  h5::write_attr_string(ds, "units", units);
  h5::write_attr_string(ds, "description", description);
}

// A [time] or [time][channel] dataset, chunked and compressed (142-taxel series are large), its
// dimension 0 on the time scale and dimension 1 on the channel scale when there is one.
template <typename T>
void write_series_dataset(hid_t group, const std::string& name, hid_t type,
                          const std::vector<T>& values, const MatchedSeries& s, hid_t time_ds,
                          hid_t channel_ds, const std::string& units,
                          const std::string& description) {
  const hsize_t columns = s.channels > 1 ? s.channels : 0;
  Handle ds = h5::create_extendible(group, name, type, columns);
  h5::append_rows(ds, type, values.data(), s.t_tai_ns.size());
  describe(ds, units, description);
  h5::check_status(H5DSattach_scale(ds, time_ds, 0), "cannot attach the time scale to " + name);
  if (channel_ds >= 0 && columns > 0)
    h5::check_status(H5DSattach_scale(ds, channel_ds, 1),
                     "cannot attach the channel scale to " + name);
}

void write_summary_attrs(hid_t group, const ResidualSummary& r) {
  h5::write_attr_u64(group, "points", r.points);
  h5::write_attr_u64(group, "gaps", r.gaps);
  h5::write_attr_f64(group, "rms_residual", r.rms_residual);
  h5::write_attr_f64(group, "chi2_per_dof", r.chi2_per_dof);
  h5::write_attr_f64(group, "max_abs_normalised", r.max_abs_normalised);
}

void write_series(hid_t run_group, const MatchedSeries& s) {
  Handle g =
      h5::group_handle(H5Gcreate2(run_group, s.name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                       "cannot create series group '" + s.name + "'");
  h5::write_attr_string(g, "units", s.unit);
  h5::write_attr_string(g, "description", s.description);
  h5::write_attr_string(g, "source", s.source);
  h5::write_attr_u64(g, "channels", s.channels);
  write_summary_attrs(g, summarise(s));

  const hsize_t rows = s.t_tai_ns.size();
  h5::write_fixed(g, kTimeDataset, H5T_NATIVE_INT64, s.t_tai_ns.data(), rows);
  Handle time_ds = open_dataset(g, kTimeDataset);
  describe(time_ds, "ns", std::string("telemetry sample time, TAI nanoseconds since ") + kTaiEpoch);
  h5::write_attr_string(time_ds, "epoch", kTaiEpoch);
  h5::check_status(H5DSset_scale(time_ds, kTimeDataset), "cannot make time_tai_ns a scale");

  Handle channel_ds;
  if (!s.channel_names.empty()) {
    std::size_t width = 1;
    for (const auto& c : s.channel_names) width = std::max(width, c.size());
    std::vector<char> buf(width * s.channel_names.size(), '\0');
    for (std::size_t i = 0; i < s.channel_names.size(); ++i)
      std::memcpy(buf.data() + i * width, s.channel_names[i].data(), s.channel_names[i].size());
    Handle st = utf8_string_type(width);
    h5::write_fixed(g, kChannelDataset, st, buf.data(), s.channel_names.size());
    channel_ds = open_dataset(g, kChannelDataset);
    describe(channel_ds, "1", "channel name (dimension 1 of the value datasets)");
    if (s.channels > 1)
      h5::check_status(H5DSset_scale(channel_ds, kChannelDataset), "cannot make channel a scale");
  }
  const hid_t ch = channel_ds.valid() ? channel_ds.get() : H5I_INVALID_HID;
  const Residuals r = residuals_of(s);
  const std::string& u = s.unit;
  write_series_dataset(g, "observed", H5T_NATIVE_DOUBLE, s.observed, s, time_ds, ch, u,
                       "telemetry (" + s.source + "): " + s.description + "; NaN: no telemetry");
  write_series_dataset(g, "observed_sigma", H5T_NATIVE_DOUBLE, s.observed_sigma, s, time_ds, ch, u,
                       "1-sigma uncertainty of observed (sensor noise)");
  write_series_dataset(g, "twin", H5T_NATIVE_DOUBLE, s.twin, s, time_ds, ch, u,
                       "the DEM twin at the telemetry times (ensemble mean); NaN: not simulated");
  if (!s.twin_scatter.empty())
    write_series_dataset(g, "twin_scatter", H5T_NATIVE_DOUBLE, s.twin_scatter, s, time_ds, ch, u,
                         "standard deviation of the twin over the ensemble");
  write_series_dataset(g, "residual", H5T_NATIVE_DOUBLE, r.residual, s, time_ds, ch, u,
                       "observed - twin");
  write_series_dataset(g, "normalised_residual", H5T_NATIVE_DOUBLE, r.normalised, s, time_ds, ch,
                       "1",
                       "(observed - twin) / sqrt(observed_sigma^2 + twin_scatter^2); NaN where "
                       "either value is missing or the combined sigma is not positive");
  write_series_dataset(g, "gap", H5T_NATIVE_UINT8, r.gap, s, time_ds, ch, "1",
                       "1 where there is no telemetry (observed is NaN)");
  h5::write_attr_u64(g, "telemetry_gap_spans", s.telemetry_gaps_tai_ns.size() / 2);
  if (!s.telemetry_gaps_tai_ns.empty()) {
    h5::write_fixed(g, "telemetry_gaps_tai_ns", H5T_NATIVE_INT64, s.telemetry_gaps_tai_ns.data(),
                    s.telemetry_gaps_tai_ns.size() / 2, 2);
    Handle gd = open_dataset(g, "telemetry_gaps_tai_ns");
    describe(gd, "ns",
             "spans (start, stop) with no telemetry sample although the stream ran (lost "
             "packets): nothing is stored for them; TAI nanoseconds since " +
                 std::string(kTaiEpoch));
  }
}

// The external link is stored relative to the product's directory (HDF5 looks for a relative
// target there, whatever the reader's working directory), so product and trajectory can move
// together; absolute when they sit on different roots.
std::string trajectory_link_target(const std::filesystem::path& pass_h5,
                                   const std::string& trajectory_file) {
  namespace fs = std::filesystem;
  // Lexical, like HDF5's own resolution (the directory of the product's name as opened).
  const fs::path traj = fs::absolute(trajectory_file).lexically_normal();
  const fs::path dir = fs::absolute(pass_h5).lexically_normal().parent_path();
  const fs::path rel = traj.lexically_relative(dir);
  return rel.empty() ? traj.string() : rel.string();
}

void write_run(hid_t file, const std::filesystem::path& pass_h5, const TwinRun& run) {
  Handle twin = ensure_group(file, kTwinGroup);
  h5::write_attr_string(twin, "description",
                        "replays of the pass's experiments in the DEM twin, matched to the "
                        "telemetry: /twin/<experiment_id>/<run_name> (docs/products.md)");
  const std::string exp_name = std::to_string(run.experiment_id);
  Handle exp = ensure_group(twin, exp_name);
  write_attr_number(exp, "experiment_id", H5T_NATIVE_UINT32, run.experiment_id);
  if (H5Lexists(exp, run.run_name.c_str(), H5P_DEFAULT) > 0)
    h5::check_status(H5Ldelete(exp, run.run_name.c_str(), H5P_DEFAULT),
                     "cannot remove the previous run '" + run.run_name + "'");
  Handle g = create_ordered_group(exp, run.run_name);

  write_attr_number(g, "experiment_id", H5T_NATIVE_UINT32, run.experiment_id);
  write_attr_number(g, "experiment_kind", H5T_NATIVE_INT, run.experiment_kind);
  h5::write_attr_string(g, "run_name", run.run_name);
  h5::write_attr_i64(g, "start_tai_ns", run.start_tai_ns);
  h5::write_attr_i64(g, "stop_tai_ns", run.stop_tai_ns);
  h5::write_attr_string(g, "tai_epoch", kTaiEpoch);
  h5::write_attr_string(g, "preset", run.preset);
  h5::write_attr_string(g, "preset_description", run.preset_description);
  h5::write_attr_string(g, "software_version", run.software_version);
  h5::write_attr_f64(g, "wall_time_s", run.wall_time_s);
  h5::write_attr_f64(g, "engine_wall_time_s", run.engine_wall_time_s);
  h5::write_attr_u64(g, "grains", run.grains);
  h5::write_attr_u64(g, "steps", run.steps);
  h5::write_attr_f64(g, "dt_s", run.dt_s);
  write_attr_number(g, "ensemble_size", H5T_NATIVE_INT, run.ensemble_size);
  h5::write_attr_string(g, "trajectory_file", run.trajectory_file);
  write_attr_number(g, "start_lost", H5T_NATIVE_UINT8, std::uint8_t(run.start_lost ? 1 : 0));
  write_attr_number(g, "stop_lost", H5T_NATIVE_UINT8, std::uint8_t(run.stop_lost ? 1 : 0));
  h5::write_attr_u64(g, "imu_gap_spans", run.imu_gaps_tai_ns.size() / 2);
  if (!run.imu_gaps_tai_ns.empty()) {
    h5::write_fixed(g, "imu_gaps_tai_ns", H5T_NATIVE_INT64, run.imu_gaps_tai_ns.data(),
                    run.imu_gaps_tai_ns.size() / 2, 2);
    Handle gd = open_dataset(g, "imu_gaps_tai_ns");
    describe(gd, "ns",
             "spans (start, stop) inside the run with no sample of either IMU (lost packets): "
             "the twin's spin there is the smoother's propagation; TAI nanoseconds since " +
                 std::string(kTaiEpoch));
  }

  Handle material =
      h5::group_handle(H5Gcreate2(g, kMaterialGroup, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                       "cannot create group 'material_parameters'");
  for (const auto& [key, value] : run.material_parameters) h5::write_attr_f64(material, key, value);

  write_string_scalar(g, kSceneDataset, run.scene_toml);
  if (!run.trajectory_file.empty()) {
    const std::string target = trajectory_link_target(pass_h5, run.trajectory_file);
    h5::check_status(
        H5Lcreate_external(target.c_str(), "/", g, kTrajectoryLink, H5P_DEFAULT, H5P_DEFAULT),
        "cannot create the external link 'trajectory' to '" + target + "'");
  }
  for (const auto& s : run.series) write_series(g, s);
}

// ---- The product on disk ------------------------------------------------------------------------

std::string errno_text() {
  return std::strerror(errno);
}

// Exclusive flock() on the product for the whole copy-write-rename; see the file comment.
class ProductLock {
 public:
  explicit ProductLock(const std::filesystem::path& path) {
    const auto deadline = std::chrono::steady_clock::now() + kLockWait;
    for (;;) {
      fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
      if (fd_ < 0) throw ProductError("cannot open it: " + errno_text());
      if (::flock(fd_, LOCK_EX | LOCK_NB) == 0) {
        // Still the file at `path`? (another writer may have renamed a new one over it)
        struct stat held {
        }, now{};
        if (::fstat(fd_, &held) == 0 && ::stat(path.c_str(), &now) == 0 &&
            held.st_ino == now.st_ino && held.st_dev == now.st_dev)
          return;
      } else if (errno == ENOLCK || errno == ENOSYS || errno == EOPNOTSUPP) {
        return;  // a file system without locks (as HDF5 does when locking is unsupported)
      } else if (errno != EWOULDBLOCK) {
        const std::string e = errno_text();
        ::close(fd_);
        throw ProductError("cannot lock it: " + e);
      }
      ::close(fd_);
      fd_ = -1;
      if (std::chrono::steady_clock::now() > deadline)
        throw ProductError(
            "another process has it open (HDF5 file lock held); close it and write again");
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  }
  ~ProductLock() {
    if (fd_ >= 0) ::close(fd_);  // releases the lock
  }
  ProductLock(const ProductLock&) = delete;
  ProductLock& operator=(const ProductLock&) = delete;

 private:
  int fd_ = -1;
};

void fsync_path(const std::filesystem::path& path, const std::string& what) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw ProductError("cannot open " + what + " to sync it: " + errno_text());
  const int rc = ::fsync(fd);
  const std::string e = rc != 0 ? errno_text() : "";
  ::close(fd);
  if (rc != 0) throw ProductError("cannot sync " + what + ": " + e);
}

Handle open_product(const std::filesystem::path& path, unsigned flags) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // our exceptions carry the message
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw ProductError("No such file or directory");
  if (H5Fis_hdf5(path.c_str()) <= 0) throw ProductError("not an HDF5 file");
  Handle f = h5::file_handle(H5Fopen(path.c_str(), flags, H5P_DEFAULT),
                             (flags & H5F_ACC_RDWR) != 0
                                 ? "HDF5 cannot open it for writing"
                                 : "HDF5 cannot open it (unfinished, or being written)");
  if (!h5::has_attr(f, "format")) throw ProductError("no 'format' attribute: not a pass product");
  return f;
}

ResidualSummary read_summary_attrs(hid_t group, const std::string& name) {
  ResidualSummary r;
  r.name = name;
  r.unit = h5::read_attr_string(group, "units");
  r.points = read_attr_number<std::uint64_t>(group, "points", H5T_NATIVE_UINT64);
  r.gaps = read_attr_number<std::uint64_t>(group, "gaps", H5T_NATIVE_UINT64);
  r.rms_residual = h5::read_attr_f64(group, "rms_residual");
  r.chi2_per_dof = h5::read_attr_f64(group, "chi2_per_dof");
  r.max_abs_normalised = h5::read_attr_f64(group, "max_abs_normalised");
  return r;
}

// Names of the series groups of a run group, in the order they were written.
std::vector<std::string> series_names(hid_t run_group) {
  std::vector<std::string> out;
  for (const auto& c : children_in_creation_order(run_group))
    if (c.type == H5L_TYPE_HARD && c.name != kMaterialGroup && is_group(run_group, c.name))
      out.push_back(c.name);
  return out;
}

std::vector<double> read_doubles(hid_t group, const std::string& name) {
  Handle ds = open_dataset(group, name);
  return h5::read_column<double>(ds, H5T_NATIVE_DOUBLE);
}

MatchedSeries read_series(hid_t run_group, const std::string& name) {
  Handle g = open_group(run_group, name);
  MatchedSeries s;
  s.name = name;
  s.unit = h5::read_attr_string(g, "units");
  s.description = h5::read_attr_string(g, "description");
  s.source = h5::read_attr_string(g, "source");
  s.channels = read_attr_number<std::uint64_t>(g, "channels", H5T_NATIVE_UINT64);
  {
    Handle t = open_dataset(g, kTimeDataset);
    s.t_tai_ns = h5::read_column<std::int64_t>(t, H5T_NATIVE_INT64);
  }
  if (H5Lexists(g, kChannelDataset, H5P_DEFAULT) > 0) {
    Handle c = open_dataset(g, kChannelDataset);
    s.channel_names = read_strings(c, kChannelDataset);
  }
  s.observed = read_doubles(g, "observed");
  s.observed_sigma = read_doubles(g, "observed_sigma");
  s.twin = read_doubles(g, "twin");
  if (H5Lexists(g, "twin_scatter", H5P_DEFAULT) > 0)
    s.twin_scatter = read_doubles(g, "twin_scatter");
  if (H5Lexists(g, "telemetry_gaps_tai_ns", H5P_DEFAULT) > 0) {
    Handle gd = open_dataset(g, "telemetry_gaps_tai_ns");
    s.telemetry_gaps_tai_ns = h5::read_column<std::int64_t>(gd, H5T_NATIVE_INT64);
  }
  return s;
}

std::string experiment_list(hid_t twin) {
  std::vector<std::uint32_t> ids;
  for (const auto& n : h5::child_names(twin))
    if (!n.empty() && n.find_first_not_of("0123456789") == std::string::npos && n.size() < 11)
      ids.push_back(static_cast<std::uint32_t>(std::stoul(n)));
  std::sort(ids.begin(), ids.end());
  std::string out;
  for (auto id : ids) out += (out.empty() ? "" : ", ") + std::to_string(id);
  return out.empty() ? "none" : out;
}

}  // namespace

ResidualSummary summarise(const MatchedSeries& s) {
  check_series(s);
  ResidualSummary out;
  out.name = s.name;
  out.unit = s.unit;
  double sum_r2 = 0.0, sum_z2 = 0.0, max_z = 0.0;
  std::uint64_t normalised_points = 0;
  for (std::size_t k = 0; k < s.observed.size(); ++k) {
    if (std::isnan(s.observed[k])) {
      ++out.gaps;
      continue;
    }
    if (std::isnan(s.twin[k])) continue;
    ++out.points;
    const double r = s.observed[k] - s.twin[k];
    sum_r2 += r * r;
    const double z = r / combined_sigma(s, k);
    if (std::isnan(z)) continue;
    sum_z2 += z * z;
    max_z = std::max(max_z, std::abs(z));
    ++normalised_points;
  }
  out.rms_residual = out.points > 0 ? std::sqrt(sum_r2 / double(out.points)) : kNaN;
  out.chi2_per_dof = normalised_points > 0 ? sum_z2 / double(normalised_points) : kNaN;
  out.max_abs_normalised = normalised_points > 0 ? max_z : kNaN;
  return out;
}

void write_twin_run(const std::filesystem::path& pass_h5, const TwinRun& run) {
  const std::string where = "cannot write twin run '" + run.run_name + "' of experiment " +
                            std::to_string(run.experiment_id) + " into '" + pass_h5.string() + "'";
  try {
    check_run(run);
  } catch (const ProductError& e) {
    throw ProductError(where + ": " + e.what());
  }
  std::error_code ec;
  // The file itself, when pass_h5 is a symbolic link: the new product replaces the file, and the
  // link stays a link.
  const std::filesystem::path product = std::filesystem::canonical(pass_h5, ec);
  if (ec || !std::filesystem::is_regular_file(product, ec))
    throw ProductError(where + ": No such file or directory");
  const std::filesystem::path tmp =
      product.string() + ".twin-" + std::to_string(::getpid()) + ".tmp";
  try {
    ProductLock lock(product);
    std::filesystem::copy_file(product, tmp, std::filesystem::copy_options::overwrite_existing);
    {
      Handle f = open_product(tmp, H5F_ACC_RDWR);
      if (!h5::has_attr(f, "complete") || h5::read_attr_i64(f, "complete") != 1)
        throw ProductError("not a finished pass product (attribute complete != 1)");
      write_run(f, pass_h5, run);
      h5::check_status(H5Fflush(f, H5F_SCOPE_GLOBAL), "cannot flush");
      // Every handle into the file closes here, before it is synced and renamed.
    }
    fsync_path(tmp, "the new product");
    std::filesystem::rename(tmp, product);
    fsync_path(product.parent_path(), "the product's directory");
  } catch (const std::exception& e) {
    std::filesystem::remove(tmp, ec);
    throw ProductError(where + ": " + e.what());
  }
}

std::vector<TwinRunSummary> list_twin_runs(const std::filesystem::path& pass_h5) {
  const std::string where = "cannot list twin runs of '" + pass_h5.string() + "'";
  try {
    Handle f = open_product(pass_h5, H5F_ACC_RDONLY);
    std::vector<TwinRunSummary> out;
    if (H5Lexists(f, kTwinGroup, H5P_DEFAULT) <= 0) return out;
    Handle twin = open_group(f, kTwinGroup);
    std::vector<std::pair<std::uint32_t, std::string>> experiments;
    for (const auto& n : h5::child_names(twin)) {
      Handle exp = open_group(twin, n);
      experiments.emplace_back(
          read_attr_number<std::uint32_t>(exp, "experiment_id", H5T_NATIVE_UINT32), n);
    }
    std::sort(experiments.begin(), experiments.end());
    for (const auto& [id, group_name] : experiments) {
      Handle exp = open_group(twin, group_name);
      for (const auto& run_name : h5::child_names(exp)) {  // by name
        Handle g = open_group(exp, run_name);
        TwinRunSummary r;
        r.experiment_id = id;
        r.run_name = run_name;
        r.preset = h5::read_attr_string(g, "preset");
        for (const auto& s : series_names(g)) {
          Handle sg = open_group(g, s);
          r.residuals.push_back(read_summary_attrs(sg, s));
        }
        out.push_back(std::move(r));
      }
    }
    return out;
  } catch (const std::exception& e) {
    throw ProductError(where + ": " + e.what());
  }
}

TwinRun read_twin_run(const std::filesystem::path& pass_h5, std::uint32_t experiment_id,
                      const std::string& run_name) {
  const std::string where = "cannot read twin run '" + run_name + "' of experiment " +
                            std::to_string(experiment_id) + " from '" + pass_h5.string() + "'";
  try {
    Handle f = open_product(pass_h5, H5F_ACC_RDONLY);
    if (H5Lexists(f, kTwinGroup, H5P_DEFAULT) <= 0)
      throw ProductError("the product has no twin runs (no /twin group)");
    Handle twin = open_group(f, kTwinGroup);
    const std::string exp_name = std::to_string(experiment_id);
    if (H5Lexists(twin, exp_name.c_str(), H5P_DEFAULT) <= 0)
      throw ProductError("no twin run of experiment " + exp_name +
                         " (experiments with runs: " + experiment_list(twin) + ")");
    Handle exp = open_group(twin, exp_name);
    if (run_name.empty() || run_name.find('/') != std::string::npos ||
        H5Lexists(exp, run_name.c_str(), H5P_DEFAULT) <= 0) {
      std::string runs;
      for (const auto& n : h5::child_names(exp)) runs += (runs.empty() ? "" : ", ") + n;
      throw ProductError("no run of that name (runs of experiment " + exp_name + ": " + runs + ")");
    }
    Handle g = open_group(exp, run_name);
    TwinRun run;
    run.experiment_id = read_attr_number<std::uint32_t>(g, "experiment_id", H5T_NATIVE_UINT32);
    run.experiment_kind = read_attr_number<int>(g, "experiment_kind", H5T_NATIVE_INT);
    run.run_name = h5::read_attr_string(g, "run_name");
    run.start_tai_ns = h5::read_attr_i64(g, "start_tai_ns");
    run.stop_tai_ns = h5::read_attr_i64(g, "stop_tai_ns");
    run.preset = h5::read_attr_string(g, "preset");
    run.preset_description = h5::read_attr_string(g, "preset_description");
    run.software_version = h5::read_attr_string(g, "software_version");
    run.wall_time_s = h5::read_attr_f64(g, "wall_time_s");
    run.engine_wall_time_s = h5::read_attr_f64(g, "engine_wall_time_s");
    run.grains = read_attr_number<std::uint64_t>(g, "grains", H5T_NATIVE_UINT64);
    run.steps = read_attr_number<std::uint64_t>(g, "steps", H5T_NATIVE_UINT64);
    run.dt_s = h5::read_attr_f64(g, "dt_s");
    run.ensemble_size = read_attr_number<int>(g, "ensemble_size", H5T_NATIVE_INT);
    run.trajectory_file = h5::read_attr_string(g, "trajectory_file");
    if (h5::has_attr(g, "start_lost"))
      run.start_lost = read_attr_number<std::uint8_t>(g, "start_lost", H5T_NATIVE_UINT8) != 0;
    if (h5::has_attr(g, "stop_lost"))
      run.stop_lost = read_attr_number<std::uint8_t>(g, "stop_lost", H5T_NATIVE_UINT8) != 0;
    if (H5Lexists(g, "imu_gaps_tai_ns", H5P_DEFAULT) > 0) {
      Handle gd = open_dataset(g, "imu_gaps_tai_ns");
      run.imu_gaps_tai_ns = h5::read_column<std::int64_t>(gd, H5T_NATIVE_INT64);
    }
    {
      Handle material = open_group(g, kMaterialGroup);
      std::vector<std::string> keys;
      H5Aiterate2(
          material, H5_INDEX_NAME, H5_ITER_INC, nullptr,
          [](hid_t, const char* name, const H5A_info_t*, void* data) -> herr_t {
            static_cast<std::vector<std::string>*>(data)->emplace_back(name);
            return 0;
          },
          &keys);
      for (const auto& k : keys) run.material_parameters[k] = h5::read_attr_f64(material, k);
    }
    {
      Handle scene = open_dataset(g, kSceneDataset);
      const auto text = read_strings(scene, kSceneDataset);
      run.scene_toml = text.empty() ? "" : text.front();
    }
    for (const auto& name : series_names(g)) run.series.push_back(read_series(g, name));
    return run;
  } catch (const std::exception& e) {
    throw ProductError(where + ": " + e.what());
  }
}

}  // namespace aosat::products
