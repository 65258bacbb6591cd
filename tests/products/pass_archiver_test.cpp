// products/src/pass_archiver.cpp: the archive path both `aosat ingest` and aosat-archiverd use.
// A sample or image archived twice (same identity) is kept once and counted; the holes in each
// (APID, VC)'s sequence counts (unwrapped across 16383 -> 0) and in the image numbers are
// returned exactly, logged as rejections after the receive chain's own, and written as the
// missing report; the catalogue row goes from "incomplete" to "complete" at finish.
#include <catch2/catch.hpp>

#include <fstream>
#include <nlohmann/json.hpp>

#include "aosat/products/catalogue.hpp"
#include "aosat/products/pass_archiver.hpp"
#include "product_fixtures.hpp"
#include "temp_dir.hpp"

using namespace aosat;
using products::testing::imu_sample;
using products::testing::test_streams;

namespace {

ingest::Sample with_seq(int i, std::uint16_t seq) {
  ingest::Sample s = imu_sample(i);
  s.from.sequence_count = seq;
  return s;
}

ingest::DecodedImage image(std::uint32_t image_no) {
  ingest::DecodedImage im;
  im.camera = 1;
  im.image_no = image_no;
  im.width = 4;
  im.height = 2;
  im.bytes.assign(8, static_cast<std::uint8_t>(image_no));
  im.sclk_ticks = 65536ull * (2000 + image_no);
  im.t_tai_ns = 2'000'000'000LL + image_no * 1'000'000LL;
  im.from = {6'000'000'000LL, 1, true, static_cast<std::uint16_t>(image_no)};
  return im;
}

}  // namespace

TEST_CASE("PassArchiver keeps each identity once and names exactly what never arrived",
          "[pass_archiver]") {
  aosat::testing::TempDir dir("pass_archiver");
  const auto streams = test_streams();
  const ingest::StreamDef& imu = streams[0];
  products::ArchiveTarget target;
  target.product = dir.path() / "out/pass.h5";
  target.create_parent_dirs = true;  // as aosat-archiverd does
  target.catalogue = dir.path() / "cat.sqlite";
  target.info = {"ARCH-TEST", "lab", "test", products::dictionary_label(""), 37};
  target.start_tai_ns = 1'000'000'000LL;
  products::PassArchiver archive(target, streams);
  {
    const products::Catalogue cat(target.catalogue, products::CatalogueAccess::kReadOnly);
    REQUIRE(cat.find_pass("ARCH-TEST"));
    CHECK(cat.find_pass("ARCH-TEST")->status == "incomplete");
  }

  // Sequence counts 16380, 16381, 16383, 0, 1, 4: holes 16382 and 2..3 (across the wrap).
  int i = 0;
  for (std::uint16_t seq : {16380, 16381, 16383, 0, 1, 4})
    CHECK(archive.add_sample(imu, with_seq(i++, seq)));
  CHECK_FALSE(archive.add_sample(imu, with_seq(1, 16381)));  // the same sample again
  for (std::uint32_t n : {1u, 2u, 5u}) CHECK(archive.add_image(image(n)));
  CHECK_FALSE(archive.add_image(image(2)));
  CHECK(archive.duplicates() == 2);
  archive.sink().on_reject(ingest::RejectCause::kCrc, "from the receive chain", 123);

  const products::ArchiveResult r = archive.finish(true);
  CHECK(r.samples == 6);
  CHECK(r.images == 3);
  CHECK(r.duplicates == 2);
  REQUIRE(r.missing_packets.size() == 2);
  CHECK(r.missing_packets[0].first_seq == 16382);
  CHECK(r.missing_packets[0].last_seq == 16382);
  CHECK(r.missing_packets[0].count == 1);
  CHECK(r.missing_packets[1].first_seq == 2);
  CHECK(r.missing_packets[1].last_seq == 3);
  CHECK(r.missing_packets[1].count == 2);
  CHECK(r.missing_packets[1].apid == 0x020);
  CHECK(r.missing_packets[1].vc == 2);
  CHECK(r.missing_packet_count == 3);
  REQUIRE(r.missing_images.size() == 1);
  CHECK(r.missing_images[0].first_image_no == 3);
  CHECK(r.missing_images[0].last_image_no == 4);
  CHECK(r.missing_image_count == 2);
  CHECK_FALSE(r.complete());  // data is missing
  CHECK(r.summary.complete);  // the product itself is finished
  CHECK(r.summary.rejections_logged == 1 + 2 + 1);
  CHECK(r.summary.dictionary == "configs/telemetry_dictionary.toml (embedded)");
  CHECK(r.summary.images == 3);

  const products::Catalogue cat(target.catalogue, products::CatalogueAccess::kReadOnly);
  CHECK(cat.find_pass("ARCH-TEST")->status == "complete");

  const auto report_path = dir.path() / "missing.json";
  products::write_missing_report(report_path, "ARCH-TEST", r, 1);
  std::ifstream in(report_path);
  const auto j = nlohmann::json::parse(in);
  CHECK(j["missing_packet_count"] == 3);
  CHECK(j["missing_image_count"] == 2);
  CHECK(j["duplicates_dropped"] == 2);
  CHECK(j["ingest_restarts"] == 1);
  CHECK(j["complete"] == false);
  CHECK(j["missing_packets"][0]["first_seq"] == 16382);
}

TEST_CASE("dictionary_label names a configured file by its absolute path", "[pass_archiver]") {
  CHECK(products::dictionary_label("") == "configs/telemetry_dictionary.toml (embedded)");
  const std::string abs = products::dictionary_label("/etc/aosat/./dict.toml");
  CHECK(abs == "/etc/aosat/dict.toml");
  CHECK(std::filesystem::path(products::dictionary_label("d.toml")).is_absolute());
}
