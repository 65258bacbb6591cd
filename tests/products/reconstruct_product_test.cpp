// products::read_reconstruct: /reconstruct read back exactly as write_reconstruct stored it
// (spin table, every camera's tracks, bed rows and profiles, attributes), nothing for a product
// never reconstructed, and a table of the wrong shape refused naming file and dataset.
#include <hdf5.h>

#include <catch2/catch.hpp>
#include <cmath>

#include "aosat/products/pass_product.hpp"
#include "aosat/products/reconstruct_product.hpp"
#include "temp_dir.hpp"

using namespace aosat::products;

namespace {

std::string empty_h5(const aosat::testing::TempDir& d) {
  const std::string p = (d / "pass.h5").string();
  const hid_t f = H5Fcreate(p.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  REQUIRE(f >= 0);
  H5Fclose(f);
  return p;
}

ReconstructTables tables() {
  ReconstructTables t;
  t.software = "aosat test";
  t.spin_state = "smoothed (RTS)";
  SpinTable s;
  for (int i = 0; i < 4; ++i) {
    s.time_tai_ns.push_back(1000 + 250 * i);
    for (int k = 0; k < 3; ++k) {
      s.omega_BN_B.push_back(0.1 * i + k);
      s.omega_BN_B_sigma.push_back(1e-4 * (k + 1));
      s.omega_dot_BN_B.push_back(-0.01 * k);
      s.omega_dot_BN_B_sigma.push_back(1e-5);
      s.attitude_sigma.push_back(1e-3);
      s.floor_acceleration_B.push_back(k == 2 ? -0.016 : 0.0);
      s.gyro_bias[0].push_back(1e-6 * i);
      s.gyro_bias_sigma[0].push_back(1e-7);
      s.gyro_bias[1].push_back(-1e-6 * i);
      s.gyro_bias_sigma[1].push_back(2e-7);
    }
    for (double q : {0.0, 0.0, std::sin(0.1 * i), std::cos(0.1 * i)}) s.q_BN.push_back(q);
    s.floor_acceleration_sigma.push_back(1e-4);
  }
  s.sample_counts = {400, 399, 0, 1, 40, 2};
  s.model = "constant-rate RTS";
  t.spin = s;
  for (int cam : {3, 1}) {
    CameraTables c;
    c.camera = cam;
    c.track_time_tai_ns = {1000, 1250, 1000};
    c.track_id = {1, 1, 2};
    c.track_pixel = {10.5, 20.25, 11.5, 21.0, 300.0, 40.0};
    c.track_radius = {2.0, 2.5, 3.0};
    c.track_r_B = {NAN, NAN, NAN, 0.01, 0.02, -0.1, NAN, NAN, NAN};
    c.bed_time_tai_ns = {1500};
    c.bed_height_z_B = {-0.12};
    c.bed_laser = {1};
    c.bed_image_no = {12};
    c.profiles = {{12, 1, 1500, {0.0, -0.01, -0.12, 0.0, 0.01, -0.121}},
                  {9, 2, 1100, {-0.02, 0.0, -0.119}}};
    t.cameras.push_back(c);
  }
  Tracks3dTable k;
  k.camera_a = 0;
  k.camera_b = 2;
  k.method = "stereo + LAP";
  k.time_tai_ns = {1000, 4000, 1000};
  k.track_id = {0, 0, 1};
  k.r_B = {0.01, 0.02, -0.05, 0.011, 0.021, -0.049, -0.03, 0.0, -0.1};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 9; ++j) k.cov_B.push_back(j % 4 == 0 ? 1e-8 * (i + 1) : 1e-10);
  k.diameter = {0.002, 0.0021, 0.006};
  k.velocity_track_id = {0, 1};
  k.velocity_B = {3.3e-4, 3.3e-4, 3.3e-4, NAN, NAN, NAN};
  for (int j = 0; j < 9; ++j) k.velocity_cov_B.push_back(j % 4 == 0 ? 2e-9 : 0.0);
  for (int j = 0; j < 9; ++j) k.velocity_cov_B.push_back(NAN);
  t.tracks3d = k;
  return t;
}

bool same_nan(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (!(a[i] == b[i] || (std::isnan(a[i]) && std::isnan(b[i])))) return false;
  return true;
}

}  // namespace

TEST_CASE("read_reconstruct gives back what write_reconstruct stored", "[products][reconstruct]") {
  aosat::testing::TempDir d("reconstruct-product");
  const std::string p = empty_h5(d);
  REQUIRE_FALSE(read_reconstruct(p));  // never reconstructed
  const ReconstructTables w = tables();
  write_reconstruct(p, w);
  const auto r = read_reconstruct(p);
  REQUIRE(r);
  CHECK(r->software == w.software);
  CHECK(r->spin_state == w.spin_state);
  REQUIRE(r->spin);
  const SpinTable &a = *r->spin, &b = *w.spin;
  CHECK(a.time_tai_ns == b.time_tai_ns);
  CHECK(a.omega_BN_B == b.omega_BN_B);
  CHECK(a.omega_BN_B_sigma == b.omega_BN_B_sigma);
  CHECK(a.omega_dot_BN_B == b.omega_dot_BN_B);
  CHECK(a.omega_dot_BN_B_sigma == b.omega_dot_BN_B_sigma);
  CHECK(a.q_BN == b.q_BN);
  CHECK(a.attitude_sigma == b.attitude_sigma);
  CHECK(a.gyro_bias == b.gyro_bias);
  CHECK(a.gyro_bias_sigma == b.gyro_bias_sigma);
  CHECK(a.floor_acceleration_B == b.floor_acceleration_B);
  CHECK(a.floor_acceleration_sigma == b.floor_acceleration_sigma);
  CHECK(a.sample_counts == b.sample_counts);
  CHECK(a.model == b.model);
  // Cameras in camera order, profiles in time order.
  REQUIRE(r->cameras.size() == 2);
  CHECK(r->cameras[0].camera == 1);
  CHECK(r->cameras[1].camera == 3);
  for (const auto& c : r->cameras) {
    const CameraTables& x = w.cameras[0];
    CHECK(c.track_time_tai_ns == x.track_time_tai_ns);
    CHECK(c.track_id == x.track_id);
    CHECK(c.track_pixel == x.track_pixel);
    CHECK(c.track_radius == x.track_radius);
    CHECK(same_nan(c.track_r_B, x.track_r_B));
    CHECK(c.bed_time_tai_ns == x.bed_time_tai_ns);
    CHECK(c.bed_height_z_B == x.bed_height_z_B);
    CHECK(c.bed_laser == x.bed_laser);
    CHECK(c.bed_image_no == x.bed_image_no);
    REQUIRE(c.profiles.size() == 2);
    CHECK(c.profiles[0].image_no == 9);
    CHECK(c.profiles[0].laser == 2);
    CHECK(c.profiles[0].time_tai_ns == 1100);
    CHECK(c.profiles[0].points_B_m == x.profiles[1].points_B_m);
    CHECK(c.profiles[1].points_B_m == x.profiles[0].points_B_m);
  }

  REQUIRE(r->tracks3d);
  const Tracks3dTable &ka = *r->tracks3d, &kb = *w.tracks3d;
  CHECK(ka.camera_a == 0);
  CHECK(ka.camera_b == 2);
  CHECK(ka.method == kb.method);
  CHECK(ka.time_tai_ns == kb.time_tai_ns);
  CHECK(ka.track_id == kb.track_id);
  CHECK(ka.r_B == kb.r_B);
  CHECK(ka.cov_B == kb.cov_B);
  CHECK(ka.diameter == kb.diameter);
  CHECK(ka.velocity_track_id == kb.velocity_track_id);
  CHECK(same_nan(ka.velocity_B, kb.velocity_B));
  CHECK(same_nan(ka.velocity_cov_B, kb.velocity_cov_B));

  // An images-only pass: no spin table.
  ReconstructTables images_only = w;
  images_only.spin.reset();
  write_reconstruct(p, images_only);
  const auto r2 = read_reconstruct(p);
  REQUIRE(r2);
  CHECK_FALSE(r2->spin);
  CHECK(r2->tracks3d);
  CHECK(r2->cameras.size() == 2);
}

TEST_CASE("read_reconstruct refuses a table of the wrong shape, naming file and dataset",
          "[products][reconstruct]") {
  aosat::testing::TempDir d("reconstruct-product");
  const std::string p = empty_h5(d);
  write_reconstruct(p, tables());
  // Replace the (rows, 4) attitude by a (rows, 3) one, as a damaged or foreign file might hold.
  {
    const hid_t f = H5Fopen(p.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    REQUIRE(f >= 0);
    REQUIRE(H5Ldelete(f, "/reconstruct/spin/q_BN", H5P_DEFAULT) >= 0);
    const hsize_t dims[2] = {4, 3};
    const hid_t space = H5Screate_simple(2, dims, nullptr);
    const hid_t ds = H5Dcreate2(f, "/reconstruct/spin/q_BN", H5T_NATIVE_DOUBLE, space, H5P_DEFAULT,
                                H5P_DEFAULT, H5P_DEFAULT);
    REQUIRE(ds >= 0);
    H5Dclose(ds);
    H5Sclose(space);
    H5Fclose(f);
  }
  try {
    read_reconstruct(p);
    FAIL("a (4, 3) q_BN was read");
  } catch (const ProductError& e) {
    const std::string m = e.what();
    CHECK(m.find(p) != std::string::npos);
    CHECK(m.find("/reconstruct/spin/q_BN") != std::string::npos);
    CHECK(m.find("3 columns, expected 4") != std::string::npos);
  }
}
