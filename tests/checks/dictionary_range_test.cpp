// A value outside the telemetry dictionary's min/max is kept by ingest; the product flags its
// row (out_of_range, with the range as dictionary_min/max) and the checks report each run of
// flagged rows as one dictionary_range anomaly naming the field, the worst value and the bound.
#include <catch2/catch.hpp>

#include "aosat/checks/checks.hpp"
#include "aosat/products/pass_product.hpp"
#include "aosat/products/pass_tables.hpp"
#include "temp_dir.hpp"

using namespace aosat;

namespace {

std::vector<ingest::StreamDef> streams() {
  ingest::StreamDef hk{"HK", 0x010, std::nullopt, {}};
  hk.fields.push_back({"mode", ingest::ScalarType::kU8, 1, "1", 1.0, 0.0, 3.0, ""});
  hk.fields.push_back({"battery_soc", ingest::ScalarType::kF32, 1, "1", 1.0, 0.0, 1.0, ""});
  hk.fields.push_back({"experiment_id", ingest::ScalarType::kU16, 1, "1", 1.0, {}, {}, ""});
  ingest::StreamDef vib{"EVENT_VIBRATOR", 0x050, std::uint8_t{1}, {}};
  vib.fields.push_back({"id", ingest::ScalarType::kU8, 1, "1", 1.0, 0.0, 11.0, ""});
  return {hk, vib};
}

constexpr std::int64_t kT0 = 850435200'000'000'000;
std::int64_t t_of(int i) {
  return kT0 + i * 1'000'000'000LL;
}

}  // namespace

TEST_CASE("rows outside the dictionary's range are kept, flagged and raised once per run",
          "[checks][dictionary_range]") {
  aosat::testing::TempDir dir("dictionary_range");
  const auto h5 = dir.path() / "pass.h5";
  const auto defs = streams();
  {
    products::PassInfo info;
    info.pass_id = "TEST-1";
    products::PassProduct p(h5, info, defs);
    for (int i = 0; i < 10; ++i) {
      ingest::Sample s;
      s.sclk_ticks = static_cast<std::uint64_t>(i) << 16;
      s.t_tai_ns = t_of(i);
      const double soc = (i >= 3 && i <= 5) ? 1.0 + 0.1 * i : 0.8;  // 1.3, 1.4, 1.5
      s.values = {std::uint64_t{i == 7 ? 9u : 2u}, soc, std::uint64_t{0}};
      p.add_sample(defs[0], s);
    }
    ingest::Sample e;
    e.sclk_ticks = 4ull << 16;
    e.t_tai_ns = t_of(4);
    e.values = {std::uint64_t{12}};
    p.add_sample(defs[1], e);
    p.finish();
  }
  // The product: every row there, the flagged ones marked, the range recorded.
  const auto t = products::read_table(h5, "/telemetry/HK", {"battery_soc", "out_of_range"});
  REQUIRE(t.rows() == 10);
  const std::vector<double> flags = {0, 0, 0, 1, 1, 1, 0, 1, 0, 0};
  CHECK(t.column("out_of_range").values == flags);
  CHECK(*t.column("battery_soc").dictionary_max == 1.0);
  CHECK(static_cast<float>(t.column("battery_soc").values[5]) == 1.5f);

  checks::CheckConfig config;  // no field rules: only the pass-level ones
  const auto report = checks::run_checks(h5, config);
  std::vector<products::Anomaly> range;
  for (const auto& a : report.anomalies)
    if (a.rule == "dictionary_range") range.push_back(a);
  REQUIRE(range.size() == 3);
  // By start time: soc rows 3..5 (one anomaly), the vibrator id at row 4's time, mode at 7.
  CHECK(range[0].field == "battery_soc");
  CHECK(range[0].stream == "HK");
  CHECK(range[0].start_tai_ns == t_of(3));
  CHECK(range[0].stop_tai_ns == t_of(5));
  CHECK(range[0].samples == 3);
  CHECK(static_cast<float>(range[0].value) == 1.5f);
  CHECK(range[0].limit == 1.0);
  CHECK(range[0].severity == "critical");
  CHECK(range[1].stream == "EVENT_VIBRATOR");
  CHECK(range[1].field == "id");
  CHECK(range[1].value == 12.0);
  CHECK(range[1].limit == 11.0);
  CHECK(range[2].field == "mode");
  CHECK(range[2].start_tai_ns == t_of(7));
  CHECK(range[2].stop_tai_ns == t_of(7));
  CHECK(range[2].value == 9.0);
  CHECK(range[2].limit == 3.0);
  CHECK(range[0].id == "TEST-1-1");
}

TEST_CASE("images with a header field outside its range are kept, flagged and raised once per run",
          "[checks][dictionary_range]") {
  aosat::testing::TempDir dir("dictionary_range_images");
  const auto h5 = dir.path() / "pass.h5";
  const auto defs = streams();
  {
    products::PassInfo info;
    info.pass_id = "TEST-2";
    // As the dictionary's image header declares them (configs/telemetry_dictionary.toml).
    const std::vector<ingest::FieldDef> header = {
        {"camera", ingest::ScalarType::kU8, 1, "1", 1.0, 0.0, 3.0, ""},
        {"illumination", ingest::ScalarType::kU8, 1, "1", 1.0, 0.0, 7.0, ""},
        {"width", ingest::ScalarType::kU16, 1, "px", 1.0, 1.0, 4096.0, ""}};
    products::PassProduct p(h5, info, defs, header);
    for (int i = 0; i < 8; ++i) {
      ingest::DecodedImage im;
      im.camera = 1;
      im.image_no = static_cast<std::uint32_t>(i);
      im.exposure_us = 1000;
      im.illumination = (i == 2 || i == 3) ? 9 : 1;  // two consecutive images lit by "bit 3"
      im.out_of_range = im.illumination > 7;
      im.encoding = 0;
      im.width = 4;
      im.height = 4;
      im.bytes.assign(16, 100);
      im.sclk_ticks = static_cast<std::uint64_t>(i) << 16;
      im.t_tai_ns = t_of(i);
      p.add_image(im);
    }
    p.finish();
  }
  // Every image kept, the two flagged, the range on the column.
  const auto t = products::read_table(h5, "/images/cam1", {"illumination", "out_of_range"});
  REQUIRE(t.rows() == 8);
  CHECK(t.column("out_of_range").values == std::vector<double>{0, 0, 1, 1, 0, 0, 0, 0});
  REQUIRE(t.column("illumination").dictionary_max);
  CHECK(*t.column("illumination").dictionary_max == 7.0);

  const auto report = checks::run_checks(h5, checks::CheckConfig{});
  std::vector<products::Anomaly> range;
  for (const auto& a : report.anomalies)
    if (a.rule == "dictionary_range") range.push_back(a);
  REQUIRE(range.size() == 1);
  CHECK(range[0].stream == "cam1");
  CHECK(range[0].field == "illumination");
  CHECK(range[0].start_tai_ns == t_of(2));
  CHECK(range[0].stop_tai_ns == t_of(3));
  CHECK(range[0].samples == 2);
  CHECK(range[0].value == 9.0);
  CHECK(range[0].limit == 7.0);
}
