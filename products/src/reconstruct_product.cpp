#include "aosat/products/reconstruct_product.hpp"

#include <algorithm>
#include <regex>
#include <tuple>

#include "aosat/products/pass_product.hpp"
#include "h5util.hpp"

namespace aosat::products {

namespace {

constexpr const char* kGroup = "/reconstruct";

struct Writer {
  std::string file;

  void f64(hid_t g, const std::string& where, const char* name, const std::vector<double>& v,
           std::size_t cols, const char* units, const char* long_name) const {
    if (v.size() % cols != 0)
      throw ProductError(file + ": " + where + "/" + name + ": " + std::to_string(v.size()) +
                         " values do not fill rows of " + std::to_string(cols));
    h5::write_fixed(g, name, H5T_NATIVE_DOUBLE, v.data(), v.size() / cols, cols > 1 ? cols : 0);
    h5::Handle d =
        h5::dataset_handle(H5Dopen2(g, name, H5P_DEFAULT), file + ": " + where + "/" + name);
    h5::write_attr_string(d, "units", units);
    h5::write_attr_string(d, "long_name", long_name);
  }
  void i64(hid_t g, const char* name, const std::vector<std::int64_t>& v,
           const char* long_name) const {
    h5::write_fixed(g, name, H5T_NATIVE_INT64, v.data(), v.size());
    h5::Handle d = h5::dataset_handle(H5Dopen2(g, name, H5P_DEFAULT), file + ": " + name);
    h5::write_attr_string(d, "long_name", long_name);
  }
  h5::Handle group(hid_t loc, const std::string& name) const {
    return h5::group_handle(H5Gcreate2(loc, name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                            file + ": cannot create group " + name);
  }
};

void write_spin(const Writer& w, hid_t root, const SpinTable& s) {
  h5::Handle g = w.group(root, "spin");
  const std::string at = "/reconstruct/spin";
  w.i64(g, "time_tai_ns", s.time_tai_ns,
        "smoother step time, TAI ns since 2000-01-01T12:00:00 TAI");
  w.f64(g, at, "omega_BN_B", s.omega_BN_B, 3, "rad/s",
        "spin rate of B relative to N, body components");
  w.f64(g, at, "omega_BN_B_sigma", s.omega_BN_B_sigma, 3, "rad/s", "1-sigma of omega_BN_B");
  w.f64(g, at, "omega_dot_BN_B", s.omega_dot_BN_B, 3, "rad/s^2", "time derivative of omega_BN_B");
  w.f64(g, at, "omega_dot_BN_B_sigma", s.omega_dot_BN_B_sigma, 3, "rad/s^2",
        "1-sigma of omega_dot_BN_B");
  w.f64(g, at, "q_BN", s.q_BN, 4, "1", "attitude, body to J2000, x y z w");
  w.f64(g, at, "attitude_sigma", s.attitude_sigma, 3, "rad", "1-sigma attitude error, body axes");
  w.f64(g, at, "gyro_bias_IMU_A", s.gyro_bias[0], 3, "rad/s", "IMU_A gyro bias, sensor axes");
  w.f64(g, at, "gyro_bias_IMU_A_sigma", s.gyro_bias_sigma[0], 3, "rad/s", "1-sigma");
  w.f64(g, at, "gyro_bias_IMU_B", s.gyro_bias[1], 3, "rad/s", "IMU_B gyro bias, sensor axes");
  w.f64(g, at, "gyro_bias_IMU_B_sigma", s.gyro_bias_sigma[1], 3, "rad/s", "1-sigma");
  w.f64(g, at, "floor_acceleration_B", s.floor_acceleration_B, 3, "m/s^2",
        "apparent acceleration at (0, 0, -0.16) m");
  w.f64(g, at, "floor_acceleration_sigma", s.floor_acceleration_sigma, 1, "m/s^2",
        "1-sigma of its magnitude");
  h5::write_attr_string(g, "model", s.model);
  const hsize_t n = s.sample_counts.size();
  h5::Handle space =
      h5::space_handle(H5Screate_simple(1, &n, nullptr), w.file + ": spin counts dataspace");
  h5::Handle a = h5::attr_handle(
      H5Acreate2(g, "imu_a_used_imu_b_used_imu_a_rejected_imu_b_rejected_adcs_used_adcs_rejected",
                 H5T_STD_U64LE, space, H5P_DEFAULT, H5P_DEFAULT),
      w.file + ": cannot write the spin sample counts");
  h5::check_status(H5Awrite(a, H5T_NATIVE_UINT64, s.sample_counts.data()),
                   w.file + ": cannot write the spin sample counts");
}

void write_camera(const Writer& w, hid_t root, const CameraTables& c) {
  const std::string name = "cam" + std::to_string(c.camera);
  const std::string at = std::string(kGroup) + "/" + name;
  h5::Handle g = w.group(root, name);
  for (const ProfilePoints& p : c.profiles) {
    const std::string pn =
        "profile_" + std::to_string(p.image_no) + "_laser" + std::to_string(p.laser);
    w.f64(g, at, pn.c_str(), p.points_B_m, 3, "m",
          "bed surface points on the laser sheet, chamber frame B");
    h5::Handle d = h5::dataset_handle(H5Dopen2(g, pn.c_str(), H5P_DEFAULT), w.file + ": " + pn);
    h5::write_attr_i64(d, "time_tai_ns", p.time_tai_ns);
  }
  w.i64(g, "track_time_tai_ns", c.track_time_tai_ns, "image time of each track point");
  w.f64(g, at, "track_id", c.track_id, 1, "1", "track of each point");
  w.f64(g, at, "track_pixel", c.track_pixel, 2, "px",
        "subpixel centroid (x right, y down; pixel centres at integers)");
  w.f64(g, at, "track_radius", c.track_radius, 1, "px",
        "equivalent radius of the half-maximum region");
  w.f64(g, at, "track_r_B", c.track_r_B, 3, "m",
        "chamber coordinates for laser-lit points, NaN otherwise");
  w.i64(g, "bed_time_tai_ns", c.bed_time_tai_ns, "laser image time");
  w.f64(g, at, "bed_height_z_B", c.bed_height_z_B, 1, "m", "median bed surface z along the sheet");
  w.f64(g, at, "bed_laser", c.bed_laser, 1, "1", "laser sheet id");
  w.f64(g, at, "bed_image_no", c.bed_image_no, 1, "1", "image number");
}

void write_tracks3d(const Writer& w, hid_t root, const Tracks3dTable& t) {
  const std::string at = std::string(kGroup) + "/tracks3d";
  h5::Handle g = w.group(root, "tracks3d");
  h5::write_attr_i64(g, "camera_a", t.camera_a);
  h5::write_attr_i64(g, "camera_b", t.camera_b);
  h5::write_attr_string(g, "method", t.method);
  w.i64(g, "time_tai_ns", t.time_tai_ns, "image time of each track point (the pair's)");
  w.f64(g, at, "track_id", t.track_id, 1, "1", "track of each point");
  w.f64(g, at, "r_B", t.r_B, 3, "m", "grain centre, chamber frame B");
  w.f64(g, at, "cov_B", t.cov_B, 9, "m^2", "covariance of r_B, 3 x 3 row-major");
  w.f64(g, at, "diameter", t.diameter, 1, "m", "grain diameter from the two views");
  w.f64(g, at, "velocity_track_id", t.velocity_track_id, 1, "1", "track of each velocity row");
  w.f64(g, at, "velocity_B", t.velocity_B, 3, "m/s",
        "constant-velocity fit of the track, chamber frame B (NaN: one point)");
  w.f64(g, at, "velocity_cov_B", t.velocity_cov_B, 9, "m^2/s^2",
        "covariance of velocity_B, 3 x 3 row-major");
}

// Reads what Writer wrote: a dataset of `cols` values a row (rank 1 when cols is 1).
struct Reader {
  std::string file;

  h5::Handle dataset(hid_t g, const std::string& where, const char* name, std::size_t cols) const {
    const std::string at = file + ": " + where + "/" + name;
    if (!h5::link_exists(g, name)) throw ProductError(at + ": missing");
    h5::Handle d = h5::dataset_handle(H5Dopen2(g, name, H5P_DEFAULT), at);
    if (h5::column_count(d) != cols)
      throw ProductError(at + ": " + std::to_string(h5::column_count(d)) + " columns, expected " +
                         std::to_string(cols));
    return d;
  }
  std::vector<double> f64(hid_t g, const std::string& where, const char* name,
                          std::size_t cols) const {
    return h5::read_column<double>(dataset(g, where, name, cols), H5T_NATIVE_DOUBLE);
  }
  std::vector<std::int64_t> i64(hid_t g, const std::string& where, const char* name) const {
    return h5::read_column<std::int64_t>(dataset(g, where, name, 1), H5T_NATIVE_INT64);
  }
};

SpinTable read_spin(const Reader& r, hid_t root) {
  const std::string at = "/reconstruct/spin";
  h5::Handle g = h5::group_handle(H5Gopen2(root, "spin", H5P_DEFAULT), r.file + ": " + at);
  SpinTable s;
  s.time_tai_ns = r.i64(g, at, "time_tai_ns");
  s.omega_BN_B = r.f64(g, at, "omega_BN_B", 3);
  s.omega_BN_B_sigma = r.f64(g, at, "omega_BN_B_sigma", 3);
  s.omega_dot_BN_B = r.f64(g, at, "omega_dot_BN_B", 3);
  s.omega_dot_BN_B_sigma = r.f64(g, at, "omega_dot_BN_B_sigma", 3);
  s.q_BN = r.f64(g, at, "q_BN", 4);
  s.attitude_sigma = r.f64(g, at, "attitude_sigma", 3);
  s.gyro_bias[0] = r.f64(g, at, "gyro_bias_IMU_A", 3);
  s.gyro_bias_sigma[0] = r.f64(g, at, "gyro_bias_IMU_A_sigma", 3);
  s.gyro_bias[1] = r.f64(g, at, "gyro_bias_IMU_B", 3);
  s.gyro_bias_sigma[1] = r.f64(g, at, "gyro_bias_IMU_B_sigma", 3);
  s.floor_acceleration_B = r.f64(g, at, "floor_acceleration_B", 3);
  s.floor_acceleration_sigma = r.f64(g, at, "floor_acceleration_sigma", 1);
  s.model = h5::read_attr_string(g, "model");
  const char* counts =
      "imu_a_used_imu_b_used_imu_a_rejected_imu_b_rejected_adcs_used_adcs_rejected";
  h5::Handle a = h5::attr_handle(H5Aopen(g, counts, H5P_DEFAULT),
                                 r.file + ": " + at + ": no sample counts attribute");
  h5::Handle space = h5::space_handle(H5Aget_space(a), r.file + ": spin counts dataspace");
  if (H5Sget_simple_extent_npoints(space) != static_cast<hssize_t>(s.sample_counts.size()))
    throw ProductError(r.file + ": " + at + ": sample counts attribute is not 6 values");
  h5::check_status(H5Aread(a, H5T_NATIVE_UINT64, s.sample_counts.data()),
                   r.file + ": cannot read the spin sample counts");
  const std::size_t n = s.time_tai_ns.size();
  for (const auto* v : {&s.omega_BN_B, &s.omega_BN_B_sigma, &s.omega_dot_BN_B,
                        &s.omega_dot_BN_B_sigma, &s.floor_acceleration_B})
    if (v->size() != 3 * n) throw ProductError(r.file + ": " + at + ": tables of unequal rows");
  if (s.q_BN.size() != 4 * n)
    throw ProductError(r.file + ": " + at + ": q_BN rows differ from time_tai_ns");
  return s;
}

CameraTables read_camera(const Reader& r, hid_t root, const std::string& name, int camera) {
  const std::string at = std::string(kGroup) + "/" + name;
  h5::Handle g = h5::group_handle(H5Gopen2(root, name.c_str(), H5P_DEFAULT), r.file + ": " + at);
  CameraTables c;
  c.camera = camera;
  c.track_time_tai_ns = r.i64(g, at, "track_time_tai_ns");
  c.track_id = r.f64(g, at, "track_id", 1);
  c.track_pixel = r.f64(g, at, "track_pixel", 2);
  c.track_radius = r.f64(g, at, "track_radius", 1);
  c.track_r_B = r.f64(g, at, "track_r_B", 3);
  const std::size_t n = c.track_time_tai_ns.size();
  if (c.track_id.size() != n || c.track_pixel.size() != 2 * n || c.track_radius.size() != n ||
      c.track_r_B.size() != 3 * n)
    throw ProductError(r.file + ": " + at + ": track tables of unequal rows");
  c.bed_time_tai_ns = r.i64(g, at, "bed_time_tai_ns");
  c.bed_height_z_B = r.f64(g, at, "bed_height_z_B", 1);
  c.bed_laser = r.f64(g, at, "bed_laser", 1);
  c.bed_image_no = r.f64(g, at, "bed_image_no", 1);
  static const std::regex kProfile(R"(profile_([0-9]+)_laser([0-9]+))");
  for (const auto& child : h5::child_names(g)) {
    std::smatch m;
    if (!std::regex_match(child, m, kProfile)) continue;
    ProfilePoints p;
    p.image_no = static_cast<std::uint32_t>(std::stoul(m[1].str()));
    p.laser = std::stoi(m[2].str());
    h5::Handle d = r.dataset(g, at, child.c_str(), 3);
    p.time_tai_ns = h5::read_attr_i64(d, "time_tai_ns");
    p.points_B_m = h5::read_column<double>(d, H5T_NATIVE_DOUBLE);
    c.profiles.push_back(std::move(p));
  }
  std::sort(c.profiles.begin(), c.profiles.end(), [](const auto& a, const auto& b) {
    return std::tie(a.time_tai_ns, a.laser, a.image_no) <
           std::tie(b.time_tai_ns, b.laser, b.image_no);
  });
  return c;
}

Tracks3dTable read_tracks3d(const Reader& r, hid_t root) {
  const std::string at = std::string(kGroup) + "/tracks3d";
  h5::Handle g = h5::group_handle(H5Gopen2(root, "tracks3d", H5P_DEFAULT), r.file + ": " + at);
  Tracks3dTable t;
  t.camera_a = static_cast<int>(h5::read_attr_i64(g, "camera_a"));
  t.camera_b = static_cast<int>(h5::read_attr_i64(g, "camera_b"));
  t.method = h5::read_attr_string(g, "method");
  t.time_tai_ns = r.i64(g, at, "time_tai_ns");
  t.track_id = r.f64(g, at, "track_id", 1);
  t.r_B = r.f64(g, at, "r_B", 3);
  t.cov_B = r.f64(g, at, "cov_B", 9);
  t.diameter = r.f64(g, at, "diameter", 1);
  t.velocity_track_id = r.f64(g, at, "velocity_track_id", 1);
  t.velocity_B = r.f64(g, at, "velocity_B", 3);
  t.velocity_cov_B = r.f64(g, at, "velocity_cov_B", 9);
  const std::size_t n = t.time_tai_ns.size(), m = t.velocity_track_id.size();
  if (t.track_id.size() != n || t.r_B.size() != 3 * n || t.cov_B.size() != 9 * n ||
      t.diameter.size() != n || t.velocity_B.size() != 3 * m || t.velocity_cov_B.size() != 9 * m)
    throw ProductError(r.file + ": " + at + ": tables of unequal rows");
  return t;
}

}  // namespace

std::optional<ReconstructTables> read_reconstruct(const std::filesystem::path& pass_h5) {
  const Reader r{pass_h5.string()};
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  h5::Handle f = h5::file_handle(H5Fopen(r.file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT),
                                 "cannot open product '" + r.file + "'");
  if (!h5::link_exists(f, kGroup)) return std::nullopt;
  h5::Handle root = h5::group_handle(H5Gopen2(f, kGroup, H5P_DEFAULT), r.file + ": " + kGroup);
  ReconstructTables t;
  t.software = h5::read_attr_string(root, "software");
  t.spin_state = h5::read_attr_string(root, "spin_state");
  static const std::regex kCamera(R"(cam([0-9]+))");
  for (const auto& name : h5::child_names(root)) {
    std::smatch m;
    if (name == "spin") {
      t.spin = read_spin(r, root);
    } else if (name == "tracks3d") {
      t.tracks3d = read_tracks3d(r, root);
    } else if (std::regex_match(name, m, kCamera)) {
      t.cameras.push_back(read_camera(r, root, name, std::stoi(m[1].str())));
    }
  }
  std::sort(t.cameras.begin(), t.cameras.end(),
            [](const auto& a, const auto& b) { return a.camera < b.camera; });
  return t;
}

void write_reconstruct(const std::filesystem::path& pass_h5, const ReconstructTables& t) {
  const Writer w{pass_h5.string()};
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  h5::Handle f = h5::file_handle(H5Fopen(w.file.c_str(), H5F_ACC_RDWR, H5P_DEFAULT),
                                 "cannot open '" + w.file +
                                     "' for writing (missing, not HDF5, or left flagged by a "
                                     "killed ingest: h5clear -s)");
  if (h5::link_exists(f, kGroup))
    h5::check_status(H5Ldelete(f, kGroup, H5P_DEFAULT), w.file + ": cannot replace " + kGroup);
  h5::Handle root = w.group(f, kGroup);
  h5::write_attr_string(root, "software", t.software);
  h5::write_attr_string(root, "spin_state", t.spin_state);
  if (t.spin) write_spin(w, root, *t.spin);
  for (const CameraTables& c : t.cameras) write_camera(w, root, c);
  if (t.tracks3d) write_tracks3d(w, root, *t.tracks3d);
  h5::check_status(H5Fflush(f, H5F_SCOPE_GLOBAL), w.file + ": cannot flush");
}

}  // namespace aosat::products
