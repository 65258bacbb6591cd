// PassReader: a product written by PassProduct reads back as exactly what was written (every
// raw value, provenance field, image byte, segment and counter), finished or not; a product
// written again from what was read is h5diff-equal to the first.
#include "aosat/products/pass_reader.hpp"

#include <algorithm>
#include <catch2/catch.hpp>
#include <cstdlib>
#include <map>
#include <numeric>
#include <random>
#include <set>

#include "aosat/products/pass_product.hpp"
#include "product_fixtures.hpp"
#include "temp_dir.hpp"

using namespace aosat;
using namespace aosat::products;
using namespace aosat::products::testing;

namespace {

PassInfo test_info() {
  return {"TEST-READER-1", "test-station", "0.1.0-test", "test_dictionary", 37};
}

struct Written {
  std::vector<std::vector<ingest::Sample>> samples;  // per test_streams() stream, arrival order
  std::vector<ingest::DecodedImage> images;          // arrival order
  ingest::DecodeStats stats;
  ingest::TimeCorrelation fit;
};

ingest::DecodedImage image(std::uint8_t camera, std::uint32_t no, bool raw) {
  ingest::DecodedImage img;
  img.camera = camera;
  img.image_no = no;
  img.exposure_us = 1000 + no;
  img.illumination = static_cast<std::uint8_t>(no % 8);
  img.encoding = raw ? 0 : 1;
  img.width = 16;
  img.height = 12;
  const std::size_t n = raw ? 16u * 12u : 50u + no;  // PNG-like: encoded bytes, any length
  for (std::size_t i = 0; i < n; ++i)
    img.bytes.push_back(static_cast<std::uint8_t>((i * 7 + no * 13 + camera) & 0xFF));
  img.sclk_ticks = 65536ull * (1000 + no);
  img.t_tai_ns = 1'500'000'000LL + static_cast<std::int64_t>(no) * 250'000'000LL;
  img.from = {7'000'000'000LL + no * 1000, 1, true, static_cast<std::uint16_t>(no)};
  return img;
}

// Samples in a shuffled arrival order (real time and playback interleave), images out of order.
Written write_product(const std::filesystem::path& path, bool finish, bool with_fit) {
  const auto streams = test_streams();
  Written w;
  w.samples.resize(streams.size());
  std::vector<int> order(60);
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), std::mt19937(7));
  for (int i : order) w.samples[0].push_back(imu_sample(i));
  for (int i : {3, 0, 2, 1}) w.samples[1].push_back(timecorr_sample(i));
  for (int i : {1, 0, 2}) w.samples[2].push_back(door_sample(i));
  for (auto [cam, no, raw] : {std::tuple{1, 4u, true}, std::tuple{1, 2u, true},
                              std::tuple{2, 3u, false}, std::tuple{0, 1u, false}})
    w.images.push_back(image(static_cast<std::uint8_t>(cam), no, raw));
  w.stats.bytes_in = 123456;
  w.stats.frames_ok = 99;
  w.stats.frames_per_vc = {50, 30, 19, 0, 0, 0, 0, 7};
  w.stats.packets_ok = 77;
  w.stats.samples_out = 67;
  w.stats.images_out = 4;
  w.stats.rs_symbols_corrected = 5;
  w.stats.rejects(ingest::RejectCause::kCrc) = 3;
  w.stats.rejects(ingest::RejectCause::kDuplicate) = 11;
  w.fit.tai_minus_utc_ns = 37'000'000'000LL;
  if (with_fit) {
    w.fit.segments.push_back(
        {65536ull * 1000, 1'000'000'000LL, 1.0 + 2e-5, 65536ull * 1000, 65536ull * 1030, 4, 12.5});
  }
  PassProduct p(path, test_info(), streams);
  for (std::size_t s = 0; s < streams.size(); ++s)
    for (const auto& x : w.samples[s]) p.add_sample(streams[s], x);
  for (const auto& img : w.images) p.add_image(img);
  p.set_stats(w.stats);
  p.set_time_correlation(w.fit);
  p.flush();
  if (finish) p.finish();
  return w;
}

void require_equal(const ingest::Sample& a, const ingest::Sample& b) {
  REQUIRE(a.sclk_ticks == b.sclk_ticks);
  REQUIRE(a.t_tai_ns == b.t_tai_ns);
  REQUIRE(a.from.t_ert_ns == b.from.t_ert_ns);
  REQUIRE(a.from.vc == b.from.vc);
  REQUIRE(a.from.playback == b.from.playback);
  REQUIRE(a.from.sequence_count == b.from.sequence_count);
  REQUIRE(a.from.packet_hash == b.from.packet_hash);
  // Variant equality: the same alternative (int64 / uint64 / double) and the same value.
  REQUIRE(a.values == b.values);
}

void require_equal(const ingest::DecodedImage& a, const ingest::DecodedImage& b) {
  REQUIRE(a.camera == b.camera);
  REQUIRE(a.image_no == b.image_no);
  REQUIRE(a.exposure_us == b.exposure_us);
  REQUIRE(a.illumination == b.illumination);
  REQUIRE(a.encoding == b.encoding);
  REQUIRE(a.width == b.width);
  REQUIRE(a.height == b.height);
  REQUIRE(a.sclk_ticks == b.sclk_ticks);
  REQUIRE(a.t_tai_ns == b.t_tai_ns);
  REQUIRE(a.from.t_ert_ns == b.from.t_ert_ns);
  REQUIRE(a.from.vc == b.from.vc);
  REQUIRE(a.from.playback == b.from.playback);
  REQUIRE(a.from.sequence_count == b.from.sequence_count);
  REQUIRE(a.bytes == b.bytes);
}

// What a finished product holds: TAI from the final fit (if any), rows sorted by it (stable).
template <class T>
std::vector<T> finished_order(std::vector<T> rows, const ingest::TimeCorrelation& fit) {
  if (fit.valid())
    for (auto& r : rows) r.t_tai_ns = fit.to_tai_ns(r.sclk_ticks);
  std::stable_sort(rows.begin(), rows.end(),
                   [](const T& a, const T& b) { return a.t_tai_ns < b.t_tai_ns; });
  return rows;
}

std::vector<ingest::DecodedImage> by_camera(const std::vector<ingest::DecodedImage>& images,
                                            const ingest::TimeCorrelation& fit, bool finished) {
  std::vector<ingest::DecodedImage> out;
  for (int cam = 0; cam < kCameraCount; ++cam) {
    std::vector<ingest::DecodedImage> one;
    for (const auto& i : images)
      if (i.camera == cam) one.push_back(i);
    if (finished) one = finished_order(one, fit);
    out.insert(out.end(), one.begin(), one.end());
  }
  return out;
}

void require_stats_equal(const ingest::DecodeStats& a, const ingest::DecodeStats& b) {
  REQUIRE(a.bytes_in == b.bytes_in);
  REQUIRE(a.frames_ok == b.frames_ok);
  REQUIRE(a.frames_per_vc == b.frames_per_vc);
  REQUIRE(a.packets_ok == b.packets_ok);
  REQUIRE(a.samples_out == b.samples_out);
  REQUIRE(a.images_out == b.images_out);
  REQUIRE(a.rs_symbols_corrected == b.rs_symbols_corrected);
  REQUIRE(a.rejected == b.rejected);
}

}  // namespace

TEST_CASE("a finished product reads back exactly, in TAI order with the final fit's times",
          "[pass_reader]") {
  aosat::testing::TempDir dir("pass_reader");
  const auto path = dir.path() / "pass.h5";
  const Written w = write_product(path, true, true);
  PassReader r(path, test_streams());
  REQUIRE(r.complete());
  REQUIRE(r.info().pass_id == "TEST-READER-1");
  REQUIRE(r.info().station == "test-station");
  REQUIRE(r.info().dictionary == "test_dictionary");
  REQUIRE(r.info().tai_minus_utc_s == 37);
  REQUIRE(r.streams().size() == 3);
  REQUIRE(r.unknown_groups().empty());
  for (std::size_t s = 0; s < 3; ++s) {
    const auto expected = finished_order(w.samples[s], w.fit);
    const auto got = r.samples(s);
    REQUIRE(got.size() == expected.size());
    for (std::size_t i = 0; i < got.size(); ++i) require_equal(got[i], expected[i]);
  }
  const auto expected_images = by_camera(w.images, w.fit, true);
  const auto images = r.images();
  REQUIRE(images.size() == expected_images.size());
  for (std::size_t i = 0; i < images.size(); ++i) require_equal(images[i], expected_images[i]);
  const auto fit = r.time_correlation();
  REQUIRE(fit.segments.size() == 1);
  REQUIRE(fit.segments[0].sclk0_ticks == w.fit.segments[0].sclk0_ticks);
  REQUIRE(fit.segments[0].tai0_ns == w.fit.segments[0].tai0_ns);
  REQUIRE(fit.segments[0].rate == w.fit.segments[0].rate);
  REQUIRE(fit.segments[0].sclk_last_ticks == w.fit.segments[0].sclk_last_ticks);
  REQUIRE(fit.segments[0].points == 4);
  REQUIRE(fit.segments[0].rms_residual_ns == 12.5);
  REQUIRE(fit.tai_minus_utc_ns == 37'000'000'000LL);
  require_stats_equal(r.stats(), w.stats);
}

TEST_CASE("an unfinished product reads back in arrival order with the times as decoded",
          "[pass_reader]") {
  aosat::testing::TempDir dir("pass_reader");
  const auto path = dir.path() / "staging.h5";
  const Written w = write_product(path, false, true);  // destroyed without finish()
  PassReader r(path, test_streams());
  REQUIRE_FALSE(r.complete());
  for (std::size_t s = 0; s < 3; ++s) {
    const auto got = r.samples(s);
    REQUIRE(got.size() == w.samples[s].size());
    for (std::size_t i = 0; i < got.size(); ++i) require_equal(got[i], w.samples[s][i]);
  }
  const auto expected_images = by_camera(w.images, w.fit, false);
  const auto images = r.images();
  REQUIRE(images.size() == expected_images.size());
  for (std::size_t i = 0; i < images.size(); ++i) require_equal(images[i], expected_images[i]);
  require_stats_equal(r.stats(), w.stats);
}

TEST_CASE("the timeline walks every sample and image by TAI or by ERT", "[pass_reader]") {
  aosat::testing::TempDir dir("pass_reader");
  const auto path = dir.path() / "pass.h5";
  write_product(path, true, false);
  PassReader r(path, test_streams());
  std::vector<std::vector<ingest::Sample>> samples;
  for (std::size_t s = 0; s < r.streams().size(); ++s) samples.push_back(r.samples(s));
  const auto images = r.images();
  for (auto order : {PassOrder::kGeneration, PassOrder::kArrival}) {
    const auto t = PassReader::timeline(samples, images, order);
    REQUIRE(t.size() == 60 + 4 + 3 + 4);
    std::map<int, std::set<std::size_t>> seen;
    for (std::size_t i = 0; i < t.size(); ++i) {
      if (i > 0) REQUIRE(t[i - 1].t_ns <= t[i].t_ns);
      const auto& rec = t[i];
      const std::int64_t clock =
          rec.is_image()
              ? (order == PassOrder::kGeneration ? images[rec.index].t_tai_ns
                                                 : images[rec.index].from.t_ert_ns)
              : (order == PassOrder::kGeneration ? samples[rec.stream][rec.index].t_tai_ns
                                                 : samples[rec.stream][rec.index].from.t_ert_ns);
      REQUIRE(rec.t_ns == clock);
      REQUIRE(seen[rec.stream].insert(rec.index).second);  // each record once
    }
  }
}

TEST_CASE("a product written again from what was read is h5diff-equal", "[pass_reader]") {
  aosat::testing::TempDir dir("pass_reader");
  const auto first = dir.path() / "first.h5";
  const auto second = dir.path() / "second.h5";
  write_product(first, true, true);
  {
    PassReader r(first, test_streams());
    PassProduct p(second, r.info(), r.streams());
    for (std::size_t s = 0; s < r.streams().size(); ++s)
      for (const auto& x : r.samples(s)) p.add_sample(r.streams()[s], x);
    for (const auto& img : r.images()) p.add_image(img);
    p.set_stats(r.stats());
    p.set_time_correlation(r.time_correlation());
    p.finish();
  }
  const std::string cmd = "h5diff '" + first.string() + "' '" + second.string() + "'";
  INFO(cmd);
  REQUIRE(std::system(cmd.c_str()) == 0);
  // The comparison can fail: one raw value changed is a difference h5diff reports (exit 1).
  const auto third = dir.path() / "third.h5";
  {
    PassReader r(first, test_streams());
    PassProduct p(third, r.info(), r.streams());
    for (std::size_t s = 0; s < r.streams().size(); ++s) {
      auto rows = r.samples(s);
      if (s == 0) rows[5].values[3] = std::int64_t{12345};
      for (const auto& x : rows) p.add_sample(r.streams()[s], x);
    }
    for (const auto& img : r.images()) p.add_image(img);
    p.set_stats(r.stats());
    p.set_time_correlation(r.time_correlation());
    p.finish();
  }
  const std::string differs = "h5diff -q '" + first.string() + "' '" + third.string() + "'";
  REQUIRE(std::system(differs.c_str()) != 0);
}

TEST_CASE("a product column that contradicts the dictionary is an error naming it",
          "[pass_reader]") {
  aosat::testing::TempDir dir("pass_reader");
  const auto path = dir.path() / "pass.h5";
  write_product(path, true, false);
  auto streams = test_streams();
  streams[0].fields[1].type = ingest::ScalarType::kU16;  // temp_c is stored as i16
  REQUIRE_THROWS_WITH(PassReader(path, streams),
                      Catch::Contains("/telemetry/IMU_A") && Catch::Contains("temp_c"));
  streams = test_streams();
  streams[0].fields[0].count = 4;  // gyro is stored with 3 values a row
  REQUIRE_THROWS_WITH(PassReader(path, streams), Catch::Contains("gyro"));
  REQUIRE_THROWS_WITH(PassReader(dir.path() / "absent.h5", test_streams()),
                      Catch::Contains("absent.h5"));
  auto fewer = test_streams();
  fewer.pop_back();
  PassReader r(path, fewer);
  REQUIRE(r.unknown_groups() == std::vector<std::string>{"/events/EVENT_DOOR"});
}
