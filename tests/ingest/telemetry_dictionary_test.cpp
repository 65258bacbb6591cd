// The telemetry dictionary (configs/telemetry_dictionary.toml): the shipped one parses into the
// streams of ICD section 4, and bad dictionaries are rejected with file:line:key.
#include <catch2/catch.hpp>

#include "aosat/common/toml_config.hpp"
#include "aosat/ingest/telemetry_decoder.hpp"

using namespace aosat::ingest;
using aosat::config::ConfigError;

namespace {
const std::string kTime = "[time]\ntai_minus_utc_s = 37\n";
std::string error_of(const std::string& text) {
  try {
    TelemetryDictionary::parse(text, "bad.toml");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST_CASE("the shipped dictionary declares every APID of ICD section 4", "[dictionary]") {
  const auto d = TelemetryDictionary::embedded_default();
  for (std::uint16_t apid : {0x010, 0x020, 0x021, 0x022, 0x030, 0x040, 0x050, 0x060, 0x070})
    CHECK(d.knows_apid(apid));
  CHECK_FALSE(d.knows_apid(0x011));
  CHECK(d.time_settings().tai_minus_utc_ns == 37'000'000'000);

  const StreamDef* hk = d.find_stream("HK");
  REQUIRE(hk);
  CHECK(hk->apid == 0x010);
  CHECK(hk->value_count() == 1 + 1 + 1 + 1 + 6 + 1 + 1 + 1 + 1);
  CHECK(hk->fields[4].name == "temp_c");
  CHECK(hk->fields[4].count == 6);

  const StreamDef* imu = d.find_stream("IMU_B");
  REQUIRE(imu);
  CHECK(imu->value_count() == 7);
  CHECK(imu->fields[2].name == "temp_c");
  CHECK(imu->fields[2].type == ScalarType::kI16);
  CHECK(imu->fields[2].scale == Approx(0.01));
  CHECK(imu->fields[2].unit == "degC");

  const StreamDef* skin = d.find_stream("SKIN");
  REQUIRE(skin);
  CHECK(skin->value_count() == 1 + 1 + 3 * 142);
  CHECK(skin->fields[2].name == "fn");
  CHECK(skin->fields[2].count == 142);

  // Tagged: one stream per EVENT type.
  const StreamDef* vib = d.find_stream(0x050, 1);
  REQUIRE(vib);
  CHECK(vib->name == "EVENT_VIBRATOR");
  CHECK(vib->fields.size() == 4);
  CHECK(vib->fields[0].max == Approx(11));
  for (const char* n : {"EVENT_GASJET", "EVENT_BEAD", "EVENT_PEN_CMD", "EVENT_DOOR",
                        "EVENT_EXPERIMENT", "EVENT_SPIN_CMD", "EVENT_LIGHT"})
    CHECK(d.find_stream(n));

  REQUIRE(d.image_header());
  CHECK(d.image_header()->fields.size() == 8);
  CHECK(d.image_header()->fields.back().name == "total_bytes");
  CHECK_FALSE(d.find_stream("IMAGE"));  // images come through on_image, not as samples
  CHECK(d.find_stream("TIMECORR"));
}

TEST_CASE("a dictionary with an unknown key names file, line and key", "[dictionary]") {
  const std::string e = error_of(kTime + R"(
[[packet]]
apid = 0x010
name = "HK"
kind = "record"
colour = "red"
fields = [ { name = "mode", type = "u8" } ]
)");
  CHECK_THAT(e, Catch::Contains("bad.toml:8"));
  CHECK_THAT(e, Catch::Contains("colour"));
  CHECK_THAT(e, Catch::Contains("unknown key"));
}

TEST_CASE("bad field declarations are rejected with their line", "[dictionary]") {
  SECTION("unknown type") {
    const std::string e = error_of(kTime +
                                   "[[packet]]\napid = 1\nname = \"X\"\nkind = \"record\"\n"
                                   "fields = [ { name = \"a\", type = \"u24\" } ]\n");
    CHECK_THAT(e, Catch::Contains("bad.toml:7"));
    CHECK_THAT(e, Catch::Contains("type"));
    CHECK_THAT(e, Catch::Contains("u24"));
  }
  SECTION("unknown key inside a field") {
    const std::string e = error_of(kTime +
                                   "[[packet]]\napid = 1\nname = \"X\"\nkind = \"record\"\n"
                                   "fields = [ { name = \"a\", type = \"u8\", sclae = 2 } ]\n");
    CHECK_THAT(e, Catch::Contains("bad.toml:7"));
    CHECK_THAT(e, Catch::Contains("sclae"));
  }
  SECTION("min above max") {
    const std::string e =
        error_of(kTime +
                 "[[packet]]\napid = 1\nname = \"X\"\nkind = \"record\"\n"
                 "fields = [ { name = \"a\", type = \"u8\", min = 5, max = 1 } ]\n");
    CHECK_THAT(e, Catch::Contains("max"));
  }
}

TEST_CASE("structural errors in a dictionary are rejected", "[dictionary]") {
  const std::string rec =
      "[[packet]]\napid = 0x10\nname = \"A\"\nkind = \"record\"\n"
      "fields = [ { name = \"a\", type = \"u8\" } ]\n";
  CHECK_THAT(error_of(rec), Catch::Contains("time"));  // [time] missing
  CHECK_THAT(error_of(kTime + rec +
                      "[[packet]]\napid = 0x10\nname = \"B\"\nkind = \"record\"\n"
                      "fields = [ { name = \"a\", type = \"u8\" } ]\n"),
             Catch::Contains("APID declared twice"));
  CHECK_THAT(error_of(kTime + "[[packet]]\napid = 0x7FF\nname = \"I\"\nkind = \"record\"\n"
                              "fields = [ { name = \"a\", type = \"u8\" } ]\n"),
             Catch::Contains("apid"));
  CHECK_THAT(error_of(kTime + "[[packet]]\napid = 1\nname = \"X\"\nkind = \"blob\"\n"),
             Catch::Contains("unknown kind 'blob'"));
  CHECK_THAT(error_of(kTime + "[[packet]]\napid = 1\nname = \"S\"\nkind = \"sampled\"\n"
                              "count = { name = \"n\", type = \"u8\" }\n"
                              "period = { name = \"p\", type = \"u16\" }\n"
                              "fields = [ { name = \"a\", type = \"u8\" } ]\n"),
             Catch::Contains("needs max"));
  CHECK_THAT(error_of(kTime + "[[packet]]\napid = 0x60\nname = \"IMAGE\"\nkind = \"image\"\n"
                              "fields = [ { name = \"camera\", type = \"u8\" } ]\n"),
             Catch::Contains("needs a field named 'image_no'"));
  CHECK_THAT(error_of(kTime + "[[packet]]\napid = 0x50\nname = \"EVENT\"\nkind = \"tagged\"\n"
                              "tag = { name = \"type\", type = \"u8\" }\n"),
             Catch::Contains("[[packet.case]]"));
}

TEST_CASE("a missing dictionary file is a clear error", "[dictionary]") {
  CHECK_THROWS_WITH(TelemetryDictionary::load("/nonexistent/dict.toml"),
                    Catch::Contains("/nonexistent/dict.toml") && Catch::Contains("cannot open"));
}

TEST_CASE("the dictionary file in configs/ is the embedded one", "[dictionary]") {
  const auto d =
      TelemetryDictionary::load(std::string(AOSAT_CONFIG_DIR) + "/telemetry_dictionary.toml");
  CHECK(d.streams().size() == TelemetryDictionary::embedded_default().streams().size());
}
