// products::write_experiment_science / read_experiment_science: /reconstruct/experiments/<id>/
// round trip (attributes, series on the time scale, per-item series), replacement on a second
// write, and the refusals (an id twice, rows that do not match the time scale, a missing file).
#include <hdf5.h>
#include <hdf5_hl.h>

#include <catch2/catch.hpp>
#include <cmath>

#include "aosat/products/experiment_science.hpp"
#include "aosat/products/pass_product.hpp"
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

ExperimentScience penetration() {
  ExperimentScience e;
  e.experiment_id = 7;
  e.kind = 2;
  e.kind_name = "penetrometer";
  e.start_tai_ns = 1000;
  e.stop_tai_ns = 5000;
  e.analysis = "penetration";
  e.status = "ok";
  e.summary = "penetration: dF/dd = 1 N/m";
  e.method = "test";
  e.time_tai_ns = {1000, 2000, 3000};
  e.scalars = {{"resistance_gradient_n_m", 4.25e-4}, {"contact_offset_m", -0.0015}};
  e.series = {{"force_n", "N", "force", {0.0, 1e-6, 2e-6}},
              {"point_B", "m", "a (3, 2) block", {1, 2, 3, 4, 5, 6}, 2, false}};
  return e;
}

}  // namespace

TEST_CASE("experiment science round trip through the product", "[experiment_science]") {
  aosat::testing::TempDir d("experiment-science");
  const auto path = empty_h5(d);
  ExperimentScience other;
  other.experiment_id = 3;
  other.kind = 4;
  other.kind_name = "gas_jet";
  other.analysis = "none";
  other.status = "skipped: no science product for gas_jet experiments yet";
  other.summary = other.status;
  write_experiment_science(path, {penetration(), other});
  const auto s = read_experiment_science(path);
  REQUIRE(s.size() == 2);
  CHECK(s[0].experiment_id == 3);  // id order
  CHECK(s[0].status == other.status);
  CHECK(s[1].experiment_id == 7);
  CHECK(s[1].analysis == "penetration");
  CHECK(s[1].summary == "penetration: dF/dd = 1 N/m");

  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  REQUIRE(f >= 0);
  double k = 0;
  REQUIRE(H5LTget_attribute_double(f, "/reconstruct/experiments/7", "resistance_gradient_n_m",
                                   &k) >= 0);
  CHECK(k == 4.25e-4);
  double force[3] = {};
  REQUIRE(H5LTread_dataset_double(f, "/reconstruct/experiments/7/force_n", force) >= 0);
  CHECK(force[2] == 2e-6);
  const hid_t ds = H5Dopen2(f, "/reconstruct/experiments/7/force_n", H5P_DEFAULT);
  const hid_t ts = H5Dopen2(f, "/reconstruct/experiments/7/time_tai_ns", H5P_DEFAULT);
  CHECK(H5DSis_attached(ds, ts, 0) > 0);
  hsize_t dims[2] = {};
  REQUIRE(H5LTget_dataset_info(f, "/reconstruct/experiments/7/point_B", dims, nullptr, nullptr) >=
          0);
  CHECK(dims[0] == 3);
  CHECK(dims[1] == 2);
  char units[8] = {};
  REQUIRE(H5LTget_attribute_string(f, "/reconstruct/experiments/7/force_n", "units", units) >= 0);
  CHECK(std::string(units) == "N");
  H5Dclose(ds);
  H5Dclose(ts);
  H5Fclose(f);

  // A second write replaces the whole group.
  write_experiment_science(path, {other});
  REQUIRE(read_experiment_science(path).size() == 1);
}

TEST_CASE("experiment science refusals name what is wrong", "[experiment_science]") {
  aosat::testing::TempDir d("experiment-science-bad");
  const auto path = empty_h5(d);
  CHECK(read_experiment_science(path).empty());  // no group: nothing, no error
  CHECK_THROWS_WITH(write_experiment_science(path, {penetration(), penetration()}),
                    Catch::Contains("experiment given twice"));
  auto bad = penetration();
  bad.series[0].values.pop_back();
  CHECK_THROWS_WITH(write_experiment_science(path, {bad}), Catch::Contains("2 rows for 3 times"));
  CHECK_THROWS_AS(write_experiment_science(d / "missing.h5", {}), ProductError);
}
