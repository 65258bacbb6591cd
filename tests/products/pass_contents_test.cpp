// products/pass_contents.hpp on a product written by PassProduct: the fields of a group with
// units and widths, one stored image's bytes back exactly (raw and PNG), the rejection log, and
// any group's one-dimensional columns as text (scale_factor applied, int64 exact, a 2-D column
// and one of another length skipped); missing groups read as empty, missing images as an error
// naming file and dataset.
#include "aosat/products/pass_contents.hpp"

#include <algorithm>
#include <catch2/catch.hpp>
#include <filesystem>
#include <map>

#include "aosat/products/pass_product.hpp"
#include "aosat/products/pass_tables.hpp"
#include "product_fixtures.hpp"
#include "temp_dir.hpp"

using namespace aosat;
using namespace aosat::products;
using aosat::testing::TempDir;
namespace fixtures = aosat::products::testing;

namespace {

ingest::DecodedImage image(std::uint32_t no, std::uint8_t encoding, std::vector<std::uint8_t> b) {
  ingest::DecodedImage im;
  im.camera = 2;
  im.image_no = no;
  im.encoding = encoding;
  im.width = 4;
  im.height = 3;
  im.illumination = 5;
  im.bytes = std::move(b);
  im.sclk_ticks = 65536ull * (1000 + no);
  im.t_tai_ns = 1'000'000'000LL + std::int64_t(no) * 1'000'000LL;
  return im;
}

std::filesystem::path make(const TempDir& d) {
  const auto path = d / "pass.h5";
  const auto streams = fixtures::test_streams();
  PassProduct p(path, {"PC-1", "st", "v", "d", 37}, streams);
  for (int i = 0; i < 5; ++i) {
    p.add_sample(streams[0], fixtures::imu_sample(i));
    p.add_sample(streams[1], fixtures::timecorr_sample(i));
  }
  std::vector<std::uint8_t> raw(12);
  for (std::size_t i = 0; i < raw.size(); ++i) raw[i] = std::uint8_t(10 * i);
  p.add_image(image(7, 0, raw));
  p.add_image(image(8, 1, {0x89, 'P', 'N', 'G', 1, 2, 3}));  // bytes kept as they came
  p.add_rejection(ingest::RejectCause::kCrc, "frame 12 VC 0: CRC <bad>", 5'000);
  p.add_rejection(ingest::RejectCause::kDuplicate, "APID 0x050 seq 3", 6'000);
  p.finish();
  return path;
}

}  // namespace

TEST_CASE("list_fields and list_groups: names, units, widths; absent groups empty", "[products]") {
  const TempDir d("pass-contents");
  const auto path = make(d);
  const auto fields = list_fields(path, "/telemetry/" + fixtures::test_streams()[0].name);
  std::map<std::string, FieldInfo> by;
  for (const auto& f : fields) by[f.name] = f;
  REQUIRE(by.count("gyro") == 1);
  CHECK(by["gyro"].units == "rad/s");
  CHECK(by["gyro"].width == 3);
  CHECK(by["gyro"].rows == 5);
  CHECK(by["gyro"].long_name == "angular rate, body");
  CHECK(by["temp_c"].width == 1);
  CHECK(by["temp_c"].numeric);
  CHECK(by.count("time_tai_ns") == 1);
  CHECK(list_fields(path, "/no/such/group").empty());
  const auto groups = list_groups(path, "/images");
  CHECK(groups == std::vector<std::string>{"cam0", "cam1", "cam2", "cam3"});
  CHECK(list_groups(path, "/reconstruct").empty());
  CHECK_THROWS_WITH(list_fields(d / "none.h5", "/"), Catch::Contains("none.h5"));
}

TEST_CASE("read_image gives the stored bytes back exactly", "[products]") {
  const TempDir d("pass-contents-img");
  const auto path = make(d);
  const StoredImage raw = read_image(path, 2, 7);
  CHECK(raw.encoding == 0);
  CHECK(raw.width == 4);
  CHECK(raw.height == 3);
  CHECK(raw.illumination == 5);
  CHECK(raw.t_tai_ns == 1'007'000'000LL);
  REQUIRE(raw.bytes.size() == 12);
  for (std::size_t i = 0; i < 12; ++i) CHECK(raw.bytes[i] == 10 * i);
  const StoredImage png = read_image(path, 2, 8);
  CHECK(png.encoding == 1);
  CHECK(png.bytes == std::vector<std::uint8_t>{0x89, 'P', 'N', 'G', 1, 2, 3});
  CHECK_THROWS_WITH(read_image(path, 2, 9),
                    Catch::Contains(path.string()) && Catch::Contains("image_000009"));
  CHECK(read_laser_profiles(path, 2).empty());  // not reconstructed
}

TEST_CASE("read_rejections and read_text_table", "[products]") {
  const TempDir d("pass-contents-text");
  const auto path = make(d);
  const auto rej = read_rejections(path);
  REQUIRE(rej.size() == 2);
  CHECK(rej[0].cause == "crc");
  CHECK(rej[0].context == "frame 12 VC 0: CRC <bad>");
  CHECK(rej[0].t_ert_ns == 5'000);
  CHECK(rej[1].cause == "duplicate");

  // The IMU-like stream: gyro (N, 3) is skipped, temp_c has scale_factor 0.01 applied.
  const std::string g = "/telemetry/" + fixtures::test_streams()[0].name;
  const TextTable t = read_text_table(path, g, 3);
  CHECK(t.total_rows == 5);
  CHECK(t.rows.size() == 3);
  CHECK(std::find(t.skipped.begin(), t.skipped.end(), "gyro") != t.skipped.end());
  const auto col = [&](const std::string& name) {
    const auto it = std::find(t.columns.begin(), t.columns.end(), name);
    REQUIRE(it != t.columns.end());
    return std::size_t(it - t.columns.begin());
  };
  const Table times = read_table(path, g, {});
  for (int i = 0; i < 3; ++i) {
    CHECK(t.rows[i][col("time_tai_ns")] == std::to_string(times.t_tai_ns[i]));
    // imu_sample: temp_c raw -1000 + 7 i, scale 0.01 degC.
    CHECK(std::stod(t.rows[i][col("temp_c")]) == Approx((-1000 + 7 * i) * 0.01));
  }
  // Strings: the losses' causes.
  const TextTable losses = read_text_table(path, "/losses", 100);
  const auto c = std::find(losses.columns.begin(), losses.columns.end(), "cause");
  REQUIRE(c != losses.columns.end());
  CHECK(losses.rows.at(2)[std::size_t(c - losses.columns.begin())] == "crc");
  CHECK(read_text_table(path, "/anomalies", 10).columns.empty());
}
