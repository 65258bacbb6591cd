// Twin runs in a pass product (twin_match.hpp): exact round trips on a real finished product,
// replacement and coexistence of runs, residual statistics against hand-computed values, the HDF5
// layout as a reader without our code sees it (dimension scales, units, the external link), and
// bad input that must leave the product untouched.
#include "aosat/products/twin_match.hpp"

#include <hdf5.h>
#include <hdf5_hl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

#include "aosat/products/pass_product.hpp"
#include "product_fixtures.hpp"

using namespace aosat;
using namespace aosat::products;
using namespace aosat::products::testing;

namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

// A directory of the suite's temp area (temp_path: unique per process and call), removed at the
// end of the test case.
struct ScratchDir {
  std::filesystem::path path;
  explicit ScratchDir(const std::string& name) : path(temp_path(name)) {
    std::filesystem::create_directories(path);
  }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
    std::filesystem::remove(path.parent_path(), ec);  // the per-process folder, once empty
  }
  std::filesystem::path operator/(const std::string& f) const { return path / f; }
};

// A real finished product: the fixture streams with IMU, TIMECORR and DOOR samples.
std::filesystem::path make_product(const std::filesystem::path& path) {
  const auto streams = test_streams();
  PassProduct product(path, {"TWIN-PASS-1", "test-station", "0.1.0-test", "test_dictionary", 37},
                      streams);
  for (int i = 0; i < 50; ++i) product.add_sample(streams[0], imu_sample(i));
  for (int i = 0; i < 3; ++i) product.add_sample(streams[1], timecorr_sample(i));
  for (int i = 0; i < 2; ++i) product.add_sample(streams[2], door_sample(i));
  product.finish();
  return path;
}

std::string file_bytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// Bit-exact equality (NaN payloads included).
bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0);
}
bool same_bits(double a, double b) {
  return std::memcmp(&a, &b, sizeof a) == 0;
}

MatchedSeries pen_force_series() {
  MatchedSeries s;
  s.name = "pen_force";
  s.unit = "N";
  s.description = "penetrometer resisting force along -direction (compression > 0)";
  s.source = "/telemetry/PEN field force_n";
  s.t_tai_ns = {(1LL << 62) + 1, (1LL << 62) + 10'000'001, (1LL << 62) + 20'000'001,
                (1LL << 62) + 30'000'001, (1LL << 62) + 40'000'001};
  s.observed = {0.1 + 0.2, 1.0 / 3.0, kNaN, 4.0e-300, 6.0};
  s.observed_sigma = {0.05, 0.05, 0.05, 0.05, 0.05};
  s.twin = {0.3, 0.33, 0.2, kNaN, 5.5};
  s.twin_scatter = {0.01, 0.02, 0.03, 0.04, 0.05};
  return s;
}

MatchedSeries taxel_series() {
  MatchedSeries s;
  s.name = "taxel_normal_force";
  s.unit = "N";
  s.description = "normal force on each skin taxel (compression > 0), ICD order";
  s.source = "/telemetry/SKIN field normal_n";
  s.channels = 3;
  s.channel_names = {"taxel_000", "taxel_001", "taxel_141_long_name"};
  s.t_tai_ns = {1'000'000'000, 1'100'000'000};
  s.observed = {1.0, 2.0, 3.0, kNaN, kNaN, kNaN};
  s.observed_sigma = {0.1, 0.1, 0.1, 0.1, 0.1, 0.1};
  s.twin = {1.1, 1.9, 3.5, 0.5, 0.6, 0.7};
  return s;  // no ensemble: twin_scatter empty
}

TwinRun full_run() {
  TwinRun run;
  run.experiment_id = 4'000'000'000u;  // beyond int32: must stay a uint32
  run.experiment_kind = 2;
  run.run_name = "default";
  run.start_tai_ns = (1LL << 62) + 1;  // not representable as a double
  run.stop_tai_ns = (1LL << 62) + 60'000'000'001LL;
  run.material_parameters = {{"e_n", 0.83}, {"mu_s", 0.1 + 0.2}, {"mu_r", 1e-300}, {"mu_t", -0.0}};
  run.preset = "quick";
  run.preset_description = "one bed, 2,000 grains, Hooke contacts, dt = t_c / 50";
  run.scene_toml = "[scene]\nname = \"pen\" # 5 \xc2\xb5m grains\n\n[[material]]\nname = \"a\"\n";
  run.software_version = "0.1.0-test";
  run.wall_time_s = 123.456789;
  run.engine_wall_time_s = 100.0 / 3.0;
  run.grains = (1ULL << 40) + 3;
  run.steps = (1ULL << 53) + 1;  // not representable as a double
  run.dt_s = 1e-6 / 3.0;
  run.ensemble_size = 8;
  run.stop_lost = true;  // the data's range, flagged
  run.imu_gaps_tai_ns = {run.start_tai_ns + 1'000'000'000, run.start_tai_ns + 1'300'000'001};
  run.series = {pen_force_series(), taxel_series()};
  MatchedSeries empty;  // an observable with no telemetry times at all
  empty.name = "bed_height";
  empty.unit = "m";
  empty.description = "bed height from the laser images";
  empty.source = "/images/cam2 laser profile";
  run.series.push_back(empty);
  return run;
}

void check_same(const MatchedSeries& a, const MatchedSeries& b) {
  CHECK(a.name == b.name);
  CHECK(a.unit == b.unit);
  CHECK(a.description == b.description);
  CHECK(a.source == b.source);
  CHECK(a.channels == b.channels);
  CHECK(a.channel_names == b.channel_names);
  CHECK(a.t_tai_ns == b.t_tai_ns);
  CHECK(same_bits(a.observed, b.observed));
  CHECK(same_bits(a.observed_sigma, b.observed_sigma));
  CHECK(same_bits(a.twin, b.twin));
  CHECK(same_bits(a.twin_scatter, b.twin_scatter));
}

void check_same(const TwinRun& a, const TwinRun& b) {
  CHECK(a.experiment_id == b.experiment_id);
  CHECK(a.experiment_kind == b.experiment_kind);
  CHECK(a.run_name == b.run_name);
  CHECK(a.start_tai_ns == b.start_tai_ns);
  CHECK(a.stop_tai_ns == b.stop_tai_ns);
  REQUIRE(a.material_parameters.size() == b.material_parameters.size());
  for (const auto& [k, v] : a.material_parameters) {
    REQUIRE(b.material_parameters.count(k) == 1);
    CHECK(same_bits(v, b.material_parameters.at(k)));
  }
  CHECK(a.preset == b.preset);
  CHECK(a.preset_description == b.preset_description);
  CHECK(a.scene_toml == b.scene_toml);
  CHECK(a.software_version == b.software_version);
  CHECK(same_bits(a.wall_time_s, b.wall_time_s));
  CHECK(same_bits(a.engine_wall_time_s, b.engine_wall_time_s));
  CHECK(a.grains == b.grains);
  CHECK(a.steps == b.steps);
  CHECK(same_bits(a.dt_s, b.dt_s));
  CHECK(a.ensemble_size == b.ensemble_size);
  CHECK(a.trajectory_file == b.trajectory_file);
  CHECK(a.start_lost == b.start_lost);
  CHECK(a.stop_lost == b.stop_lost);
  CHECK(a.imu_gaps_tai_ns == b.imu_gaps_tai_ns);
  REQUIRE(a.series.size() == b.series.size());
  for (std::size_t i = 0; i < a.series.size(); ++i) check_same(a.series[i], b.series[i]);
}

template <typename T>
std::vector<T> read_ds(hid_t file, const std::string& path, hid_t type) {
  const hid_t ds = H5Dopen2(file, path.c_str(), H5P_DEFAULT);
  REQUIRE(ds >= 0);
  const hid_t sp = H5Dget_space(ds);
  std::vector<T> out(static_cast<std::size_t>(H5Sget_simple_extent_npoints(sp)));
  if (!out.empty()) REQUIRE(H5Dread(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) >= 0);
  H5Sclose(sp);
  H5Dclose(ds);
  return out;
}

std::string attr_string(hid_t file, const std::string& obj, const std::string& name) {
  char buf[512] = {0};
  REQUIRE(H5LTget_attribute_string(file, obj.c_str(), name.c_str(), buf) >= 0);
  return buf;
}

double attr_double(hid_t file, const std::string& obj, const std::string& name) {
  double v = 0;
  REQUIRE(H5LTget_attribute_double(file, obj.c_str(), name.c_str(), &v) >= 0);
  return v;
}

std::uint64_t attr_u64(hid_t file, const std::string& obj, const std::string& name) {
  const hid_t a = H5Aopen_by_name(file, obj.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
  REQUIRE(a >= 0);
  std::uint64_t v = 0;
  CHECK(H5Aread(a, H5T_NATIVE_UINT64, &v) >= 0);
  H5Aclose(a);
  return v;
}

H5T_class_t attr_class(hid_t file, const std::string& obj, const std::string& name,
                       std::size_t& size) {
  const hid_t a = H5Aopen_by_name(file, obj.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
  REQUIRE(a >= 0);
  const hid_t t = H5Aget_type(a);
  const H5T_class_t c = H5Tget_class(t);
  size = H5Tget_size(t);
  H5Tclose(t);
  H5Aclose(a);
  return c;
}

}  // namespace

TEST_CASE("a twin run read back from a finished product equals, bit for bit, the run written",
          "[twin_match]") {
  const ScratchDir dir("twin-roundtrip");
  const auto product = make_product(dir / "pass.h5");
  const auto before = read_summary(product);
  auto run = full_run();
  run.trajectory_file = (dir / "traj.h5").string();
  write_twin_run(product, run);
  check_same(run, read_twin_run(product, run.experiment_id, "default"));
  // The default run name is "default".
  check_same(run, read_twin_run(product, run.experiment_id));

  // The rest of the product is as it was: same streams, counts, coverage, still complete.
  const auto after = read_summary(product);
  CHECK(after.complete);
  CHECK(after.pass_id == before.pass_id);
  CHECK(after.samples_total() == before.samples_total());
  REQUIRE(after.streams.size() == before.streams.size());
  for (std::size_t i = 0; i < after.streams.size(); ++i) {
    CHECK(after.streams[i].name == before.streams[i].name);
    CHECK(after.streams[i].samples == before.streams[i].samples);
    CHECK(after.streams[i].first_tai_ns == before.streams[i].first_tai_ns);
  }
  // No temporary copy is left beside it.
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path)) {
    ++files;
    CHECK(e.path().filename() == "pass.h5");
  }
  CHECK(files == 1);
}

TEST_CASE("numbers are stored as numbers of their own type and strings as strings",
          "[twin_match]") {
  const ScratchDir dir("twin-types");
  const auto product = make_product(dir / "pass.h5");
  write_twin_run(product, full_run());
  const hid_t f = H5Fopen(product.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  REQUIRE(f >= 0);
  const std::string g = "/twin/4000000000/default";
  std::size_t size = 0;
  CHECK(attr_class(f, g, "experiment_id", size) == H5T_INTEGER);
  CHECK(size == 4);
  std::uint32_t id = 0;
  REQUIRE(H5LTget_attribute_uint(f, g.c_str(), "experiment_id", &id) >= 0);
  CHECK(id == 4'000'000'000u);
  CHECK(attr_class(f, g, "steps", size) == H5T_INTEGER);
  CHECK(size == 8);
  CHECK(attr_u64(f, g, "steps") == (1ULL << 53) + 1);
  long long start = 0;
  REQUIRE(H5LTget_attribute_long_long(f, g.c_str(), "start_tai_ns", &start) >= 0);
  CHECK(start == (1LL << 62) + 1);
  CHECK(attr_class(f, g, "wall_time_s", size) == H5T_FLOAT);
  CHECK(attr_double(f, g, "dt_s") == 1e-6 / 3.0);
  CHECK(attr_class(f, g, "preset", size) == H5T_STRING);
  CHECK(attr_string(f, g, "preset") == "quick");
  CHECK(attr_double(f, g + "/material_parameters", "mu_s") == 0.1 + 0.2);
  CHECK(attr_class(f, g + "/material_parameters", "e_n", size) == H5T_FLOAT);
  CHECK(attr_string(f, g + "/pen_force", "source") == "/telemetry/PEN field force_n");
  H5Fclose(f);
}

TEST_CASE("a second run of the same name replaces it, runs of other names sit beside it",
          "[twin_match]") {
  const ScratchDir dir("twin-replace");
  const auto product = make_product(dir / "pass.h5");
  TwinRun first = full_run();
  first.experiment_id = 7;
  first.preset = "quick";
  TwinRun other = full_run();
  other.experiment_id = 7;
  other.run_name = "fine-mu_s-0.4";
  other.preset = "fine";
  other.material_parameters["mu_s"] = 0.4;
  other.series.resize(1);
  TwinRun elsewhere = full_run();
  elsewhere.experiment_id = 12;
  write_twin_run(product, first);
  write_twin_run(product, other);
  write_twin_run(product, elsewhere);

  TwinRun second = full_run();
  second.experiment_id = 7;
  second.preset = "quick-again";
  second.series.erase(second.series.begin());  // fewer series than the run it replaces
  second.series[0].observed[0] = 42.0;
  write_twin_run(product, second);

  check_same(second, read_twin_run(product, 7, "default"));
  check_same(other, read_twin_run(product, 7, "fine-mu_s-0.4"));
  check_same(elsewhere, read_twin_run(product, 12, "default"));

  const auto runs = list_twin_runs(product);
  REQUIRE(runs.size() == 3);
  CHECK(runs[0].experiment_id == 7);
  CHECK(runs[0].run_name == "default");
  CHECK(runs[0].preset == "quick-again");
  REQUIRE(runs[0].residuals.size() == 2);  // the replaced run's pen_force is gone
  CHECK(runs[0].residuals[0].name == "taxel_normal_force");
  CHECK(runs[1].experiment_id == 7);
  CHECK(runs[1].run_name == "fine-mu_s-0.4");
  CHECK(runs[1].preset == "fine");
  REQUIRE(runs[1].residuals.size() == 1);
  const auto expect = summarise(other.series[0]);
  CHECK(runs[1].residuals[0].name == "pen_force");
  CHECK(runs[1].residuals[0].unit == "N");
  CHECK(runs[1].residuals[0].points == expect.points);
  CHECK(runs[1].residuals[0].gaps == expect.gaps);
  CHECK(same_bits(runs[1].residuals[0].chi2_per_dof, expect.chi2_per_dof));
  CHECK(runs[2].experiment_id == 12);  // numeric order of experiment ids
}

TEST_CASE("summarise: points, gaps, RMS, chi2/dof and max |r| as computed by hand",
          "[twin_match]") {
  MatchedSeries s;
  s.name = "pen_force";
  s.unit = "N";
  s.t_tai_ns = {0, 1, 2, 3, 4, 5};
  s.observed = {1.0, 2.0, kNaN, 4.0, 6.0, 7.0};
  s.observed_sigma = {0.5, 0.5, 0.5, 0.5, 0.3, 0.0};
  s.twin = {1.5, 2.0, 3.0, kNaN, 5.0, 6.0};
  s.twin_scatter = {0.0, 0.0, 0.0, 0.0, 0.4, 0.0};
  // Points: 0 (r = -0.5), 1 (r = 0), 4 (r = 1), 5 (r = 1, but sigma 0: no normalised residual).
  // Gap: 2 (no telemetry). Entry 3 has telemetry but no twin: neither.
  // Normalised: -0.5 / 0.5 = -1, 0, 1 / sqrt(0.3^2 + 0.4^2) = 2.
  const auto r = summarise(s);
  CHECK(r.name == "pen_force");
  CHECK(r.unit == "N");
  CHECK(r.points == 4);
  CHECK(r.gaps == 1);
  CHECK(r.rms_residual == Approx(std::sqrt((0.25 + 0.0 + 1.0 + 1.0) / 4.0)).epsilon(1e-14));
  CHECK(r.chi2_per_dof == Approx((1.0 + 0.0 + 4.0) / 3.0).epsilon(1e-14));
  CHECK(r.max_abs_normalised == Approx(2.0).epsilon(1e-14));

  // Without an ensemble the scatter is zero: 1 / 0.3 for entry 4.
  s.twin_scatter.clear();
  const auto one = summarise(s);
  CHECK(one.chi2_per_dof == Approx((1.0 + 0.0 + 1.0 / 0.09) / 3.0).epsilon(1e-14));
  CHECK(one.max_abs_normalised == Approx(1.0 / 0.3).epsilon(1e-14));

  // Channels count entry by entry: [2 times][2 channels], one channel missing at t1.
  MatchedSeries m;
  m.name = "taxels";
  m.channels = 2;
  m.t_tai_ns = {0, 1};
  m.observed = {1.0, 2.0, kNaN, 4.0};
  m.observed_sigma = {1.0, 1.0, 1.0, 2.0};
  m.twin = {0.0, 2.0, 9.0, 0.0};
  const auto mr = summarise(m);
  CHECK(mr.points == 3);
  CHECK(mr.gaps == 1);
  CHECK(mr.rms_residual == Approx(std::sqrt((1.0 + 0.0 + 16.0) / 3.0)).epsilon(1e-14));
  CHECK(mr.chi2_per_dof == Approx((1.0 + 0.0 + 4.0) / 3.0).epsilon(1e-14));
  CHECK(mr.max_abs_normalised == Approx(2.0).epsilon(1e-14));

  // No points at all: the statistics are undefined (NaN), the counts zero.
  MatchedSeries none;
  none.name = "nothing";
  none.t_tai_ns = {0, 1};
  none.observed = {kNaN, kNaN};
  none.observed_sigma = {1.0, 1.0};
  none.twin = {1.0, 1.0};
  const auto nr = summarise(none);
  CHECK(nr.points == 0);
  CHECK(nr.gaps == 2);
  CHECK(std::isnan(nr.rms_residual));
  CHECK(std::isnan(nr.chi2_per_dof));

  // Inconsistent sizes are an error naming the series and the field.
  m.twin.pop_back();
  CHECK_THROWS_WITH(summarise(m), Catch::Contains("series 'taxels'") && Catch::Contains("twin"));
}

TEST_CASE("residual, normalised residual, gap and the summary attributes as stored",
          "[twin_match]") {
  const ScratchDir dir("twin-residuals");
  const auto product = make_product(dir / "pass.h5");
  TwinRun run = full_run();
  write_twin_run(product, run);
  const hid_t f = H5Fopen(product.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  REQUIRE(f >= 0);
  const std::string g = "/twin/4000000000/default/pen_force";
  const auto& s = run.series[0];
  const auto res = read_ds<double>(f, g + "/residual", H5T_NATIVE_DOUBLE);
  const auto norm = read_ds<double>(f, g + "/normalised_residual", H5T_NATIVE_DOUBLE);
  const auto gap = read_ds<std::uint8_t>(f, g + "/gap", H5T_NATIVE_UINT8);
  REQUIRE(res.size() == 5);
  REQUIRE(norm.size() == 5);
  CHECK(gap == std::vector<std::uint8_t>{0, 0, 1, 0, 0});
  for (std::size_t k = 0; k < 5; ++k) {
    const double r = s.observed[k] - s.twin[k];
    if (std::isnan(r)) {
      CHECK(std::isnan(res[k]));
      CHECK(std::isnan(norm[k]));
      continue;
    }
    CHECK(res[k] == r);
    CHECK(norm[k] == Approx(r / std::hypot(s.observed_sigma[k], s.twin_scatter[k])));
  }
  // Hand values: entries 0, 1, 4 are points; 2 a gap; 3 has no twin value.
  CHECK(attr_u64(f, g, "points") == 3);
  CHECK(attr_u64(f, g, "gaps") == 1);
  const double r0 = (0.1 + 0.2) - 0.3, r1 = 1.0 / 3.0 - 0.33, r4 = 0.5;
  CHECK(attr_double(f, g, "rms_residual") ==
        Approx(std::sqrt((r0 * r0 + r1 * r1 + r4 * r4) / 3.0)).epsilon(1e-14));
  const double z0 = r0 / std::hypot(0.05, 0.01), z1 = r1 / std::hypot(0.05, 0.02),
               z4 = r4 / std::hypot(0.05, 0.05);
  CHECK(attr_double(f, g, "chi2_per_dof") ==
        Approx((z0 * z0 + z1 * z1 + z4 * z4) / 3.0).epsilon(1e-14));
  CHECK(attr_double(f, g, "max_abs_normalised") == Approx(std::abs(z4)).epsilon(1e-14));
  // The taxel series: [2][3], the second time all gaps.
  const std::string tg = "/twin/4000000000/default/taxel_normal_force";
  CHECK(read_ds<std::uint8_t>(f, tg + "/gap", H5T_NATIVE_UINT8) ==
        std::vector<std::uint8_t>{0, 0, 0, 1, 1, 1});
  H5Fclose(f);
}

TEST_CASE("every series dataset sits on the time dimension scale and carries units",
          "[twin_match]") {
  const ScratchDir dir("twin-scales");
  const auto product = make_product(dir / "pass.h5");
  write_twin_run(product, full_run());
  const hid_t f = H5Fopen(product.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  REQUIRE(f >= 0);
  struct Expect {
    std::string series;
    int rank;
    bool scatter;
    std::string unit;
  };
  for (const auto& e :
       {Expect{"pen_force", 1, true, "N"}, Expect{"taxel_normal_force", 2, false, "N"},
        Expect{"bed_height", 1, false, "m"}}) {
    INFO(e.series);
    const std::string g = "/twin/4000000000/default/" + e.series;
    const hid_t time = H5Dopen2(f, (g + "/time_tai_ns").c_str(), H5P_DEFAULT);
    REQUIRE(time >= 0);
    CHECK(H5DSis_scale(time) > 0);
    CHECK(attr_string(f, g + "/time_tai_ns", "units") == "ns");
    CHECK(attr_string(f, g + "/time_tai_ns", "epoch") == kTaiEpoch);
    hid_t channel = H5I_INVALID_HID;
    if (e.rank == 2) {
      channel = H5Dopen2(f, (g + "/channel").c_str(), H5P_DEFAULT);
      REQUIRE(channel >= 0);
      CHECK(H5DSis_scale(channel) > 0);
    }
    std::vector<std::string> names = {"observed", "observed_sigma",      "twin",
                                      "residual", "normalised_residual", "gap"};
    if (e.scatter) names.push_back("twin_scatter");
    CHECK((H5Lexists(f, (g + "/twin_scatter").c_str(), H5P_DEFAULT) > 0) == e.scatter);
    for (const auto& n : names) {
      INFO(n);
      const hid_t ds = H5Dopen2(f, (g + "/" + n).c_str(), H5P_DEFAULT);
      REQUIRE(ds >= 0);
      const hid_t sp = H5Dget_space(ds);
      CHECK(H5Sget_simple_extent_ndims(sp) == e.rank);
      H5Sclose(sp);
      CHECK(H5DSis_attached(ds, time, 0) > 0);
      if (e.rank == 2) CHECK(H5DSis_attached(ds, channel, 1) > 0);
      const std::string unit = attr_string(f, g + "/" + n, "units");
      CHECK(unit == (n == "normalised_residual" || n == "gap" ? "1" : e.unit));
      CHECK_FALSE(attr_string(f, g + "/" + n, "description").empty());
      H5Dclose(ds);
    }
    if (channel >= 0) H5Dclose(channel);
    H5Dclose(time);
  }
  // The channel names, as a reader without our code sees them.
  const hid_t ch = H5Dopen2(f, "/twin/4000000000/default/taxel_normal_force/channel", H5P_DEFAULT);
  const hid_t t = H5Dget_type(ch);
  CHECK(H5Tget_class(t) == H5T_STRING);
  const std::size_t width = H5Tget_size(t);
  CHECK(width == std::string("taxel_141_long_name").size());
  std::vector<char> buf(3 * width);
  REQUIRE(H5Dread(ch, t, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()) >= 0);
  CHECK(std::string(buf.data(), strnlen(buf.data(), width)) == "taxel_000");
  H5Tclose(t);
  H5Dclose(ch);
  // Summary attributes of the empty series: no points.
  CHECK(std::isnan(attr_double(f, "/twin/4000000000/default/bed_height", "chi2_per_dof")));
  H5Fclose(f);
}

TEST_CASE("the trajectory is an external link that resolves from any working directory",
          "[twin_match]") {
  const ScratchDir dir("twin-link");
  const auto product = make_product(dir / "pass.h5");
  const auto traj = dir / "runs" / "traj.h5";
  std::filesystem::create_directories(traj.parent_path());
  {
    const hid_t tf = H5Fcreate(traj.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    REQUIRE(tf >= 0);
    const hid_t g = H5Gcreate2(tf, "/particles", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    REQUIRE(g >= 0);
    H5Gclose(g);
    H5Fclose(tf);
  }
  TwinRun run = full_run();
  run.experiment_id = 3;
  run.trajectory_file = traj.string();
  write_twin_run(product, run);
  CHECK(read_twin_run(product, 3).trajectory_file == traj.string());

  const auto cwd = std::filesystem::current_path();
  std::filesystem::current_path("/");
  const hid_t f = H5Fopen(product.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  REQUIRE(f >= 0);
  H5L_info_t info;
  REQUIRE(H5Lget_info(f, "/twin/3/default/trajectory", &info, H5P_DEFAULT) >= 0);
  CHECK(info.type == H5L_TYPE_EXTERNAL);
  std::vector<char> val(info.u.val_size);
  REQUIRE(H5Lget_val(f, "/twin/3/default/trajectory", val.data(), val.size(), H5P_DEFAULT) >= 0);
  const char* target_file = nullptr;
  const char* target_obj = nullptr;
  REQUIRE(H5Lunpack_elink_val(val.data(), val.size(), nullptr, &target_file, &target_obj) >= 0);
  CHECK(std::string(target_file) == "runs/traj.h5");  // relative to the product's directory
  CHECK(std::string(target_obj) == "/");
  const hid_t particles = H5Oopen(f, "/twin/3/default/trajectory/particles", H5P_DEFAULT);
  CHECK(particles >= 0);
  if (particles >= 0) H5Oclose(particles);
  H5Fclose(f);
  std::filesystem::current_path(cwd);

  // Without a trajectory there is no link.
  run.trajectory_file.clear();
  write_twin_run(product, run);
  const hid_t f2 = H5Fopen(product.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  CHECK(H5Lexists(f2, "/twin/3/default/trajectory", H5P_DEFAULT) == 0);
  H5Fclose(f2);
}

TEST_CASE("a product reached through a symbolic link is rewritten where the link points",
          "[twin_match]") {
  const ScratchDir dir("twin-symlink");
  const auto product = make_product(dir / "pass.h5");
  const auto link = dir / "latest.h5";
  std::filesystem::create_symlink("pass.h5", link);
  write_twin_run(link, full_run());
  CHECK(std::filesystem::is_symlink(link));
  CHECK(std::filesystem::read_symlink(link) == "pass.h5");
  check_same(full_run(), read_twin_run(product, 4'000'000'000u));
  check_same(full_run(), read_twin_run(link, 4'000'000'000u));
}

TEST_CASE("writers in parallel processes lose no run, and wait for a reader to close the file",
          "[twin_match]") {
  const ScratchDir dir("twin-parallel");
  const auto product = make_product(dir / "pass.h5");
  constexpr int kWriters = 4, kWrites = 3;
  std::vector<pid_t> children;
  for (int w = 0; w < kWriters; ++w) {
    const pid_t pid = ::fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {
      int rc = 0;
      try {
        TwinRun run = full_run();
        run.experiment_id = 5;
        run.run_name = "writer-" + std::to_string(w);
        for (int k = 0; k < kWrites; ++k) {
          run.wall_time_s = k;
          write_twin_run(product, run);
        }
      } catch (...) {
        rc = 1;
      }
      ::_exit(rc);
    }
    children.push_back(pid);
  }
  for (pid_t pid : children) {
    int status = 0;
    REQUIRE(::waitpid(pid, &status, 0) == pid);
    CHECK(WIFEXITED(status));
    CHECK(WEXITSTATUS(status) == 0);
  }
  const auto runs = list_twin_runs(product);
  REQUIRE(runs.size() == kWriters);
  for (int w = 0; w < kWriters; ++w) {
    CHECK(runs[w].run_name == "writer-" + std::to_string(w));
    CHECK(read_twin_run(product, 5, runs[w].run_name).wall_time_s == kWrites - 1);
  }

  // A reader (HDF5's shared lock) holds the product open for 0.5 s: the writer waits for it.
  int ready[2];
  REQUIRE(::pipe(ready) == 0);
  const pid_t reader = ::fork();
  REQUIRE(reader >= 0);
  if (reader == 0) {
    const hid_t f = H5Fopen(product.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    const char c = f >= 0 ? 'y' : 'n';
    (void)!::write(ready[1], &c, 1);
    ::usleep(500'000);
    if (f >= 0) H5Fclose(f);
    ::_exit(0);
  }
  char c = 0;
  REQUIRE(::read(ready[0], &c, 1) == 1);
  REQUIRE(c == 'y');
  const auto t0 = std::chrono::steady_clock::now();
  write_twin_run(product, full_run());
  const double waited_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  CHECK(waited_s > 0.3);
  int status = 0;
  REQUIRE(::waitpid(reader, &status, 0) == reader);
  ::close(ready[0]);
  ::close(ready[1]);
  CHECK(list_twin_runs(product).size() == kWriters + 1);
}

TEST_CASE("bad input is an error naming the file and the step, and the product is untouched",
          "[twin_match]") {
  const ScratchDir dir("twin-bad");
  const auto product = make_product(dir / "pass.h5");
  write_twin_run(product, full_run());
  const std::string original = file_bytes(product);

  auto expect_rejected = [&](const TwinRun& run, const std::string& what) {
    INFO(what);
    CHECK_THROWS_WITH(write_twin_run(product, run),
                      Catch::Contains(product.string()) && Catch::Contains(what));
    CHECK(file_bytes(product) == original);
  };
  TwinRun run = full_run();
  run.series[0].twin.pop_back();
  expect_rejected(run, "series 'pen_force': twin has 4 values, expected 5");
  run = full_run();
  run.series[1].channel_names.pop_back();
  expect_rejected(run, "2 channel names for 3 channels");
  run = full_run();
  run.series[0].t_tai_ns[1] = 0;
  expect_rejected(run, "not sorted");
  run = full_run();
  run.run_name = "a/b";
  expect_rejected(run, "run name 'a/b'");
  run = full_run();
  run.series[1].name = "pen_force";
  expect_rejected(run, "two series are named 'pen_force'");
  run = full_run();
  run.series[0].name = "material_parameters";
  expect_rejected(run, "reserved");
  // Nothing is left beside the product.
  int files = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir.path)) ++files;
  CHECK(files == 1);

  // Not a product, or not a finished one.
  CHECK_THROWS_WITH(write_twin_run(dir / "missing.h5", full_run()),
                    Catch::Contains("missing.h5") && Catch::Contains("No such file"));
  const auto junk = dir / "junk.h5";
  std::ofstream(junk) << "not hdf5";
  CHECK_THROWS_WITH(write_twin_run(junk, full_run()),
                    Catch::Contains("junk.h5") && Catch::Contains("not an HDF5 file"));
  CHECK(file_bytes(junk) == "not hdf5");
  const auto unfinished = dir / "unfinished.h5";
  {
    const auto streams = test_streams();
    PassProduct p(unfinished, {"U", "s", "v", "d", 37}, streams);
    p.add_sample(streams[0], imu_sample(0));
  }  // no finish(): complete = 0
  const std::string unfinished_bytes = file_bytes(unfinished);
  CHECK_THROWS_WITH(write_twin_run(unfinished, full_run()),
                    Catch::Contains("unfinished.h5") && Catch::Contains("not a finished"));
  CHECK(file_bytes(unfinished) == unfinished_bytes);

  // Reading what is not there names what is missing.
  const auto bare = make_product(dir / "bare.h5");
  CHECK(list_twin_runs(bare).empty());
  CHECK_THROWS_WITH(read_twin_run(bare, 1),
                    Catch::Contains("bare.h5") && Catch::Contains("no /twin"));
  CHECK_THROWS_WITH(read_twin_run(product, 99),
                    Catch::Contains("no twin run of experiment 99") &&
                        Catch::Contains("experiments with runs: 4000000000"));
  CHECK_THROWS_WITH(
      read_twin_run(product, 4'000'000'000u, "fast"),
      Catch::Contains("'fast'") && Catch::Contains("runs of experiment 4000000000: default"));
}

TEST_CASE("the h5py example of docs/products.md reads a run and plots it", "[twin_match][h5py]") {
  if (std::system("/usr/bin/python3 -c 'import h5py, matplotlib' > /dev/null 2>&1") != 0) {
    WARN("skipped: /usr/bin/python3 lacks h5py or matplotlib (python3-h5py, python3-matplotlib)");
    return;
  }
  const ScratchDir dir("twin-h5py");
  const auto product = make_product(dir / "pass.h5");
  TwinRun run = full_run();
  run.experiment_id = 7;
  write_twin_run(product, run);

  // The example is taken from the documentation itself, so the two cannot drift apart.
  std::ifstream doc(std::string(AOSAT_SOURCE_DIR) + "/docs/products.md");
  std::stringstream text;
  text << doc.rdbuf();
  const std::string md = text.str();
  const auto section = md.find("## Twin runs");
  REQUIRE(section != std::string::npos);
  const auto begin = md.find("```python\n", section);
  REQUIRE(begin != std::string::npos);
  const auto end = md.find("```", begin + 10);
  std::string code = md.substr(begin + 10, end - begin - 10);
  auto replace = [&](const std::string& from, const std::string& to) {
    const auto at = code.find(from);
    REQUIRE(at != std::string::npos);
    code.replace(at, from.size(), to);
  };
  const auto png = dir / "pen_force.png";
  replace("\"out/pass.h5\"", "\"" + product.string() + "\"");
  replace("\"pen_force.png\"", "\"" + png.string() + "\"");
  const auto script = dir / "example.py";
  std::ofstream(script) << code;
  const std::string cmd = "cd " + dir.path.string() + " && /usr/bin/python3 " + script.string() +
                          " > " + (dir / "out.txt").string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  INFO(file_bytes(dir / "out.txt"));
  CHECK(rc == 0);
  CHECK(std::filesystem::file_size(png) > 1000);
  CHECK(file_bytes(dir / "out.txt").find("quick") != std::string::npos);  // the preset printed
}
