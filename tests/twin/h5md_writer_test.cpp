// H5MD writer (twin/src/h5md_writer.cpp): the file structure of H5MD 1.1 read back with the HDF5
// C API, exact values, and the same file opened with h5py (skipped with a message if absent).
#include <hdf5.h>
#include <catch2/catch.hpp>

#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "aosat/twin/h5md_writer.hpp"
#include "temp_dir.hpp"

using namespace aosat::twin;

namespace {

std::string read_string_attr(hid_t obj, const char* name) {
  hid_t a = H5Aopen(obj, name, H5P_DEFAULT);
  REQUIRE(a >= 0);
  hid_t t = H5Aget_type(a);
  std::string s(H5Tget_size(t), '\0');
  H5Aread(a, t, s.data());
  H5Tclose(t);
  H5Aclose(a);
  while (!s.empty() && s.back() == '\0') s.pop_back();
  return s;
}

std::vector<int> read_int_attr(hid_t obj, const char* name) {
  hid_t a = H5Aopen(obj, name, H5P_DEFAULT);
  REQUIRE(a >= 0);
  hid_t sp = H5Aget_space(a);
  const auto n = H5Sget_simple_extent_npoints(sp);
  std::vector<int> v(static_cast<std::size_t>(n));
  H5Aread(a, H5T_NATIVE_INT, v.data());
  H5Sclose(sp);
  H5Aclose(a);
  return v;
}

std::vector<hsize_t> dims_of(hid_t file, const char* path) {
  hid_t d = H5Dopen2(file, path, H5P_DEFAULT);
  REQUIRE(d >= 0);
  hid_t sp = H5Dget_space(d);
  std::vector<hsize_t> dims(static_cast<std::size_t>(H5Sget_simple_extent_ndims(sp)));
  H5Sget_simple_extent_dims(sp, dims.data(), nullptr);
  H5Sclose(sp);
  H5Dclose(d);
  return dims;
}

template <class T>
std::vector<T> read_all(hid_t file, const char* path, hid_t mem_type) {
  hid_t d = H5Dopen2(file, path, H5P_DEFAULT);
  REQUIRE(d >= 0);
  hid_t sp = H5Dget_space(d);
  std::vector<T> v(static_cast<std::size_t>(H5Sget_simple_extent_npoints(sp)));
  H5Dread(d, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  H5Sclose(sp);
  H5Dclose(d);
  return v;
}

std::string unit_of(hid_t file, const char* path) {
  hid_t d = H5Dopen2(file, path, H5P_DEFAULT);
  REQUIRE(d >= 0);
  auto u = read_string_attr(d, "unit");
  H5Dclose(d);
  return u;
}

GrainSample small_sample() {
  GrainSample g;
  for (int i = 0; i < 10; ++i)
    g.push(100 + i, i % 2, 0.001 + 0.0001 * i, 3000,
           Eigen::Vector3d(0.01 * i, -0.01 * i, 0.001 * i), Eigen::Vector3d(1e-3 * i, 0, -1e-3));
  return g;
}

std::filesystem::path write_small(const char* name) {
  auto path = aosat::testing::process_temp_root() / name;
  auto g = small_sample();
  H5mdOptions opt;
  opt.write_omega = true;
  H5mdWriter w(path, g, Eigen::Vector3d(-0.1, -0.1, -0.16), Eigen::Vector3d(0.1, 0.1, 0.04), opt);
  int plate =
      w.add_observable("penetrometer_force", {3}, "N", "force of grains on the plate, B frame");
  int taxels = w.add_observable("taxel_force", {142, 3}, "N", "force on each taxel, B frame");
  int ke = w.add_observable("kinetic_energy", {}, "J", "translational kinetic energy");
  std::vector<Eigen::Vector3d> w_B(10, Eigen::Vector3d(0, 0, 0.5));
  for (int f = 0; f < 3; ++f) {
    for (auto& r : g.position_B_m) r.z() += 0.001;
    w.write_frame(1000 * f, 0.02 * f, g.position_B_m.data(), g.velocity_B_m_s.data(), w_B.data());
    double fp[3] = {0, 0, -1e-3 * f};
    w.append_observable(plate, 1000 * f, 0.02 * f, fp);
    std::vector<double> ft(142 * 3, 0.0);
    ft[3 * 7 + 2] = 2e-4 * f;
    w.append_observable(taxels, 1000 * f, 0.02 * f, ft.data());
    double e = 1e-6 * f;
    w.append_observable(ke, 1000 * f, 0.02 * f, &e);
  }
  w.set_parameter("scene_toml", "[scene]\nname = \"test\"\n");
  return path;
}

}  // namespace

TEST_CASE("h5md: file has the H5MD 1.1 structure, read back with the HDF5 C API") {
  auto path = write_small("aosat_h5md_structure.h5");
  hid_t f = H5Fopen(path.string().c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  REQUIRE(f >= 0);
  hid_t h5md = H5Gopen2(f, "h5md", H5P_DEFAULT);
  REQUIRE(h5md >= 0);
  CHECK(read_int_attr(h5md, "version") == std::vector<int>{1, 1});
  hid_t author = H5Gopen2(h5md, "author", H5P_DEFAULT);
  CHECK(read_string_attr(author, "name") == "AOSAT+ ground segment");
  hid_t creator = H5Gopen2(h5md, "creator", H5P_DEFAULT);
  CHECK(read_string_attr(creator, "name") == "aosat twin");
  CHECK_FALSE(read_string_attr(creator, "version").empty());
  H5Gclose(author);
  H5Gclose(creator);
  H5Gclose(h5md);

  hid_t box = H5Gopen2(f, "particles/grains/box", H5P_DEFAULT);
  REQUIRE(box >= 0);
  CHECK(read_int_attr(box, "dimension") == std::vector<int>{3});
  {
    hid_t a = H5Aopen(box, "boundary", H5P_DEFAULT);
    hid_t t = H5Aget_type(a);
    const auto len = H5Tget_size(t);
    std::string buf(len * 3, '\0');
    H5Aread(a, t, buf.data());
    for (int i = 0; i < 3; ++i) CHECK(std::string(buf.data() + i * len, 4) == "none");
    H5Tclose(t);
    H5Aclose(a);
  }
  H5Gclose(box);
  auto edges = read_all<double>(f, "particles/grains/box/edges", H5T_NATIVE_DOUBLE);
  CHECK(edges == std::vector<double>{0.2, 0.2, 0.2});
  CHECK(unit_of(f, "particles/grains/box/edges") == "m");

  CHECK(dims_of(f, "particles/grains/position/value") == std::vector<hsize_t>{3, 10, 3});
  CHECK(dims_of(f, "particles/grains/position/step") == std::vector<hsize_t>{3});
  CHECK(dims_of(f, "particles/grains/velocity/value") == std::vector<hsize_t>{3, 10, 3});
  CHECK(dims_of(f, "particles/grains/omega/value") == std::vector<hsize_t>{3, 10, 3});
  CHECK(unit_of(f, "particles/grains/position/value") == "m");
  CHECK(unit_of(f, "particles/grains/position/time") == "s");
  CHECK(unit_of(f, "particles/grains/velocity/value") == "m s-1");
  CHECK(unit_of(f, "particles/grains/radius") == "m");
  auto steps = read_all<std::int64_t>(f, "particles/grains/position/step", H5T_NATIVE_INT64);
  CHECK(steps == std::vector<std::int64_t>{0, 1000, 2000});
  auto times = read_all<double>(f, "particles/grains/position/time", H5T_NATIVE_DOUBLE);
  CHECK(times == std::vector<double>{0.0, 0.02, 0.04});
  auto pos = read_all<double>(f, "particles/grains/position/value", H5T_NATIVE_DOUBLE);
  // frame 2, grain 4: (0.04, -0.04, 0.004 + 3 * 0.001)
  CHECK(pos[(2 * 10 + 4) * 3 + 0] == 0.01 * 4);
  CHECK(pos[(2 * 10 + 4) * 3 + 1] == -0.01 * 4);
  CHECK(pos[(2 * 10 + 4) * 3 + 2] == 0.001 * 4 + 0.001 + 0.001 + 0.001);
  auto species = read_all<int>(f, "particles/grains/species", H5T_NATIVE_INT);
  CHECK(species == std::vector<int>{0, 1, 0, 1, 0, 1, 0, 1, 0, 1});
  auto radius = read_all<double>(f, "particles/grains/radius", H5T_NATIVE_DOUBLE);
  CHECK(radius[3] == 0.001 + 0.0001 * 3);
  auto ids = read_all<std::int64_t>(f, "particles/grains/id", H5T_NATIVE_INT64);
  CHECK(ids.front() == 100);

  CHECK(dims_of(f, "observables/penetrometer_force/value") == std::vector<hsize_t>{3, 3});
  CHECK(dims_of(f, "observables/taxel_force/value") == std::vector<hsize_t>{3, 142, 3});
  CHECK(dims_of(f, "observables/kinetic_energy/value") == std::vector<hsize_t>{3});
  CHECK(unit_of(f, "observables/taxel_force/value") == "N");
  CHECK(unit_of(f, "observables/kinetic_energy/value") == "J");
  auto taxel = read_all<double>(f, "observables/taxel_force/value", H5T_NATIVE_DOUBLE);
  CHECK(taxel[(2 * 142 + 7) * 3 + 2] == 4e-4);
  hid_t params = H5Gopen2(f, "parameters", H5P_DEFAULT);
  CHECK(read_string_attr(params, "scene_toml") == "[scene]\nname = \"test\"\n");
  H5Gclose(params);
  H5Fclose(f);
  std::filesystem::remove(path);
}

TEST_CASE("h5md: h5py opens the file and sees the same values") {
  const char* py = "/usr/bin/python3";
  if (!std::filesystem::exists(py) ||
      std::system("/usr/bin/python3 -c 'import h5py' > /dev/null 2>&1") != 0) {
    WARN("skipped: /usr/bin/python3 with h5py is not available");
    return;
  }
  auto path = write_small("aosat_h5md_h5py.h5");
  const auto script = aosat::testing::process_temp_root() / "aosat_h5md_check.py";
  {
    std::ofstream s(script);
    s << "import sys, h5py, numpy as np\n"
         "f = h5py.File(sys.argv[1], 'r')\n"
         "assert list(f['h5md'].attrs['version']) == [1, 1]\n"
         "p = f['particles/grains']\n"
         "assert p['box'].attrs['dimension'] == 3\n"
         "assert [b.decode() if isinstance(b, bytes) else b for b in p['box'].attrs['boundary']] "
         "== ['none'] * 3\n"
         "x = p['position/value'][:]\n"
         "assert x.shape == (3, 10, 3), x.shape\n"
         "assert x[2, 4, 0] == 0.04 and x[2, 4, 1] == -0.04\n"
         "assert p['position/value'].attrs['unit'] in (b'm', 'm')\n"
         "assert list(p['position/step'][:]) == [0, 1000, 2000]\n"
         "assert np.all(p['species'][:] == np.arange(10) % 2)\n"
         "o = f['observables/taxel_force/value'][:]\n"
         "assert o.shape == (3, 142, 3) and o[2, 7, 2] == 4e-4\n"
         "print('h5py ok')\n";
  }
  const std::string cmd = std::string(py) + " " + script.string() + " " + path.string();
  CHECK(std::system(cmd.c_str()) == 0);
  std::filesystem::remove(path);
  std::filesystem::remove(script);
}

TEST_CASE("h5md: an unwritable path is a clear error, not a crash") {
  GrainSample g = small_sample();
  CHECK_THROWS_WITH(
      H5mdWriter("/nonexistent_dir/x.h5", g, Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()),
      Catch::Contains("/nonexistent_dir/x.h5") && Catch::Contains("cannot create"));
}

namespace {

// A scalar attribute read back as stored: its HDF5 class and size, and the value's bytes.
template <class T>
T read_scalar_attr(hid_t obj, const char* name, H5T_class_t want_class, hid_t mem_type) {
  hid_t a = H5Aopen(obj, name, H5P_DEFAULT);
  REQUIRE(a >= 0);
  hid_t t = H5Aget_type(a);
  CHECK(H5Tget_class(t) == want_class);
  CHECK(H5Tget_size(t) == sizeof(T));
  hid_t sp = H5Aget_space(a);
  CHECK(H5Sget_simple_extent_type(sp) == H5S_SCALAR);
  T v{};
  H5Aread(a, mem_type, &v);
  H5Sclose(sp);
  H5Tclose(t);
  H5Aclose(a);
  return v;
}

ContactFrame contact_frame(int n, int frame) {
  ContactFrame c;
  for (int k = 0; k < n; ++k) {
    const bool wall = k % 2 == 1;
    c.i.push_back(k);
    c.j.push_back(wall ? -1 : k + 1 + frame);
    c.wall.push_back(wall ? 1 : -1);
    c.overlap_m.push_back(1e-6 * (k + 1) + 1e-9 * frame);
    c.force_normal_B_n.emplace_back(0, 0, 1e-3 * (k + 1) / 3.0);
    c.force_tangential_B_n.emplace_back(1e-4 / 7.0 * k, -2e-5 * frame, 0);
  }
  return c;
}

}  // namespace

TEST_CASE("h5md: number parameters are HDF5 numbers, bit for bit") {
  const auto path = aosat::testing::process_temp_root() /
                    ("aosat_h5md_numbers_" + std::to_string(::getpid()) + ".h5");
  const double dt = 3.53e-6, tc = 1.0 / 3.0 * 1e-4;
  {
    H5mdWriter w(path, small_sample(), Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones());
    w.set_number_parameter("dt_s", dt);
    w.set_number_parameter("contact_time_s", tc);
    w.set_number_parameter("contact_time_s", tc * 2.0);  // set again: replaced
    w.set_integer_parameter("steps", 9007199254740993);  // 2^53 + 1: not a double
  }
  hid_t f = H5Fopen(path.string().c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  REQUIRE(f >= 0);
  hid_t p = H5Gopen2(f, "parameters", H5P_DEFAULT);
  const double dt_back = read_scalar_attr<double>(p, "dt_s", H5T_FLOAT, H5T_NATIVE_DOUBLE);
  CHECK(std::memcmp(&dt_back, &dt, sizeof dt) == 0);
  const double tc_back =
      read_scalar_attr<double>(p, "contact_time_s", H5T_FLOAT, H5T_NATIVE_DOUBLE);
  CHECK(tc_back == tc * 2.0);
  CHECK(read_scalar_attr<std::int64_t>(p, "steps", H5T_INTEGER, H5T_NATIVE_INT64) ==
        9007199254740993);
  H5Gclose(p);
  H5Fclose(f);
  std::filesystem::remove(path);
}

TEST_CASE("h5md: a count observable is int64 with unit 1 and its own step and time") {
  const auto path = aosat::testing::process_temp_root() /
                    ("aosat_h5md_counts_" + std::to_string(::getpid()) + ".h5");
  {
    H5mdWriter w(path, small_sample(), Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones());
    const int h = w.add_count_observable("contact_count", {2}, "grain-grain, grain-wall");
    const int x = w.add_observable("x", {}, "m", "");
    for (std::int64_t k = 0; k < 3; ++k) {
      const std::int64_t v[2] = {10 * k, (std::int64_t(1) << 40) + k};
      w.append_observable(h, 100 * (k + 1), 0.5 * double(k + 1), v);
    }
    const double d = 1.0;
    CHECK_THROWS_WITH(w.append_observable(h, 0, 0.0, &d), Catch::Contains("int64"));
    const std::int64_t i = 1;
    CHECK_THROWS_WITH(w.append_observable(x, 0, 0.0, &i), Catch::Contains("doubles"));
  }
  hid_t f = H5Fopen(path.string().c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  REQUIRE(f >= 0);
  CHECK(dims_of(f, "observables/contact_count/value") == std::vector<hsize_t>{3, 2});
  CHECK(unit_of(f, "observables/contact_count/value") == "1");
  CHECK(unit_of(f, "observables/contact_count/time") == "s");
  hid_t d = H5Dopen2(f, "observables/contact_count/value", H5P_DEFAULT);
  hid_t t = H5Dget_type(d);
  CHECK(H5Tget_class(t) == H5T_INTEGER);
  CHECK(H5Tget_size(t) == 8);
  H5Tclose(t);
  H5Dclose(d);
  CHECK(read_all<std::int64_t>(f, "observables/contact_count/value", H5T_NATIVE_INT64) ==
        std::vector<std::int64_t>{0, 1ll << 40, 10, (1ll << 40) + 1, 20, (1ll << 40) + 2});
  CHECK(read_all<std::int64_t>(f, "observables/contact_count/step", H5T_NATIVE_INT64) ==
        std::vector<std::int64_t>{100, 200, 300});
  CHECK(read_all<double>(f, "observables/contact_count/time", H5T_NATIVE_DOUBLE) ==
        std::vector<double>{0.5, 1.0, 1.5});
  H5Fclose(f);
  std::filesystem::remove(path);
}

TEST_CASE("h5md: the contact network, flat with per-frame offsets, read back exactly") {
  const auto path = aosat::testing::process_temp_root() /
                    ("aosat_h5md_network_" + std::to_string(::getpid()) + ".h5");
  const std::vector<int> sizes{2, 0, 3};
  {
    H5mdWriter w(path, small_sample(), Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones());
    CHECK_THROWS_WITH(w.append_contacts(0, 0.0, contact_frame(1, 0)),
                      Catch::Contains("enable_contact_network"));
    w.enable_contact_network({"floor", "ceiling"});
    for (std::size_t k = 0; k < sizes.size(); ++k)
      w.append_contacts(std::int64_t(50 * k), 1e-3 * double(k), contact_frame(sizes[k], int(k)));
    ContactFrame bad = contact_frame(1, 0);
    bad.i[0] = 10;  // the sample has 10 grains
    CHECK_THROWS_WITH(w.append_contacts(200, 0.2, bad), Catch::Contains("contact 0"));
    bad = contact_frame(2, 0);
    bad.wall[1] = -1;  // j = -1 but no wall
    CHECK_THROWS_WITH(w.append_contacts(200, 0.2, bad), Catch::Contains("contact 1"));
    bad = contact_frame(2, 0);
    bad.overlap_m.pop_back();
    CHECK_THROWS_WITH(w.append_contacts(200, 0.2, bad), Catch::Contains("length"));
  }
  hid_t f = H5Fopen(path.string().c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  REQUIRE(f >= 0);
  CHECK(read_all<std::int64_t>(f, "contact_network/step", H5T_NATIVE_INT64) ==
        std::vector<std::int64_t>{0, 50, 100});
  CHECK(read_all<double>(f, "contact_network/time", H5T_NATIVE_DOUBLE) ==
        std::vector<double>{0.0, 1e-3, 2e-3});
  CHECK(unit_of(f, "contact_network/time") == "s");
  CHECK(read_all<std::int64_t>(f, "contact_network/offset", H5T_NATIVE_INT64) ==
        std::vector<std::int64_t>{0, 2, 2});
  CHECK(read_all<std::int64_t>(f, "contact_network/count", H5T_NATIVE_INT64) ==
        std::vector<std::int64_t>{2, 0, 3});
  CHECK(dims_of(f, "contact_network/force_normal") == std::vector<hsize_t>{5, 3});
  CHECK(unit_of(f, "contact_network/force_normal") == "N");
  CHECK(unit_of(f, "contact_network/force_tangential") == "N");
  CHECK(unit_of(f, "contact_network/overlap") == "m");
  const auto i = read_all<std::int64_t>(f, "contact_network/i", H5T_NATIVE_INT64);
  const auto j = read_all<std::int64_t>(f, "contact_network/j", H5T_NATIVE_INT64);
  const auto wall = read_all<std::int32_t>(f, "contact_network/wall", H5T_NATIVE_INT32);
  const auto ov = read_all<double>(f, "contact_network/overlap", H5T_NATIVE_DOUBLE);
  const auto fn = read_all<double>(f, "contact_network/force_normal", H5T_NATIVE_DOUBLE);
  const auto ft = read_all<double>(f, "contact_network/force_tangential", H5T_NATIVE_DOUBLE);
  std::size_t row = 0;
  for (std::size_t k = 0; k < sizes.size(); ++k) {
    const ContactFrame c = contact_frame(sizes[k], int(k));
    for (std::size_t q = 0; q < c.size(); ++q, ++row) {
      CHECK(i[row] == c.i[q]);
      CHECK(j[row] == c.j[q]);
      CHECK(wall[row] == c.wall[q]);
      CHECK(ov[row] == c.overlap_m[q]);
      for (int a = 0; a < 3; ++a) {
        CHECK(fn[3 * row + a] == c.force_normal_B_n[q][a]);
        CHECK(ft[3 * row + a] == c.force_tangential_B_n[q][a]);
      }
    }
  }
  CHECK(row == i.size());
  hid_t g = H5Gopen2(f, "contact_network", H5P_DEFAULT);
  CHECK(read_string_attr(g, "particles_group") == "/particles/grains");
  H5Gclose(g);
  H5Fclose(f);

  // The same with h5py, as docs/twin_products.md reads it.
  if (std::system("/usr/bin/python3 -c 'import h5py' > /dev/null 2>&1") == 0) {
    const auto script = aosat::testing::process_temp_root() /
                        ("aosat_h5md_network_" + std::to_string(::getpid()) + ".py");
    {
      std::ofstream s(script);
      s << "import sys, h5py, numpy as np\n"
           "f = h5py.File(sys.argv[1], 'r')\n"
           "c = f['contact_network']\n"
           "names = [w.decode() if isinstance(w, bytes) else w for w in c.attrs['wall_names']]\n"
           "assert names == ['floor', 'ceiling'], names\n"
           "k = 2\n"
           "rows = slice(c['offset'][k], c['offset'][k] + c['count'][k])\n"
           "assert list(c['i'][rows]) == [0, 1, 2] and list(c['j'][rows]) == [3, -1, 5]\n"
           "assert names[c['wall'][rows][1]] == 'ceiling'\n"
           "assert c['force_normal'][rows].shape == (3, 3)\n"
           "assert c['force_normal'][rows][2, 2] == 1e-3 * 3 / 3.0\n"
           "print('h5py contact network ok')\n";
    }
    const std::string cmd = "/usr/bin/python3 " + script.string() + " " + path.string();
    CHECK(std::system(cmd.c_str()) == 0);
    std::filesystem::remove(script);
  } else {
    WARN("h5py part skipped: /usr/bin/python3 with h5py is not available");
  }
  std::filesystem::remove(path);
}
