// The product opens with /usr/bin/python3 + h5py (what a scientist uses), as documented in
// docs/products.md. Skips with a message when h5py is not installed.
#include <catch2/catch.hpp>
#include <cstdlib>
#include <fstream>

#include "aosat/products/pass_product.hpp"
#include "product_fixtures.hpp"

using namespace aosat;
using namespace aosat::products;
using namespace aosat::products::testing;

TEST_CASE("h5py reads streams, units and dimension scales of a product", "[pass_product][h5py]") {
  if (std::system("/usr/bin/python3 -c 'import h5py' > /dev/null 2>&1") != 0) {
    WARN("skipped: /usr/bin/python3 has no h5py (apt-get install python3-h5py)");
    return;
  }
  const auto streams = test_streams();
  const auto path = temp_path("h5py.h5");
  {
    PassProduct product(path, {"PY-1", "st", "v", "d", 37}, streams);
    for (int i : {5, 3, 9, 0, 1, 2, 4, 6, 8, 7}) product.add_sample(streams[0], imu_sample(i));
    product.finish();
  }
  const auto script = temp_path("check.py");
  std::ofstream(script) << R"py(
import sys, h5py, numpy as np
with h5py.File(sys.argv[1], "r") as f:
    g = f["telemetry/IMU_A"]
    t = g["time_tai_ns"][...]
    assert t.dtype == np.int64 and list(np.diff(t) > 0) == [True] * 9, t
    assert g["temp_c"].dtype == np.int16
    assert g["gyro"].shape == (10, 3)
    assert g["temp_c"].attrs["units"] in (b"degC", "degC")
    phys = g["temp_c"][...] * g["temp_c"].attrs["scale_factor"]
    assert abs(phys[1] - (-1000 + 7) * 0.01) < 1e-12, phys
    assert g["gyro"].dims[0][0].name.endswith("time_tai_ns")
    assert f.attrs["complete"] == 1
print("ok")
)py";
  const std::string cmd = "/usr/bin/python3 " + script.string() + " " + path.string();
  CHECK(std::system(cmd.c_str()) == 0);
}
