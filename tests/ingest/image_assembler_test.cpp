// Segmented IMAGE reassembly (APID 0x060, ICD 4; CCSDS 133.0-B sequence flags 01/00/10).
#include <catch2/catch.hpp>

#include "aosat/ingest/telemetry_decoder.hpp"
#include "app_fixtures.hpp"

using namespace aosat::ingest;
using namespace aosat::ingest::test;

namespace {
constexpr std::uint64_t kSclk = 0x123456789Aull;

std::vector<std::uint8_t> header(std::uint8_t encoding, std::uint16_t w, std::uint16_t h,
                                 std::uint32_t total) {
  return {2,
          0,
          0,
          0x01,
          0x2C,  // camera 2, image_no 300
          0,
          0,
          0x13,
          0x88,  // exposure 5000 us
          0x04,
          encoding,  // laser 2
          static_cast<std::uint8_t>(w >> 8),
          static_cast<std::uint8_t>(w),
          static_cast<std::uint8_t>(h >> 8),
          static_cast<std::uint8_t>(h),
          static_cast<std::uint8_t>(total >> 24),
          static_cast<std::uint8_t>(total >> 16),
          static_cast<std::uint8_t>(total >> 8),
          static_cast<std::uint8_t>(total)};
}

std::vector<std::uint8_t> ramp(std::size_t n, std::size_t start) {
  std::vector<std::uint8_t> v(n);
  for (std::size_t k = 0; k < n; ++k) v[k] = static_cast<std::uint8_t>((start + k) * 7);
  return v;
}

// A raw 100 x 90 image (9000 bytes) in three segments: 4096 + 4096 + 808.
std::vector<SpacePacket> raw_image_segments(std::uint16_t first_seq) {
  auto first = header(0, 100, 90, 9000);
  auto b0 = ramp(4096, 0);
  first.insert(first.end(), b0.begin(), b0.end());
  auto seq = [&](int k) { return static_cast<std::uint16_t>((first_seq + k) % 16384); };
  return {make_packet(0x060, 1, seq(0), kSclk, first, 1),
          make_packet(0x060, 0, seq(1), kSclk, ramp(4096, 4096), 1),
          make_packet(0x060, 2, seq(2), kSclk, ramp(808, 8192), 1)};
}

struct Fixture {
  Recorder sink;
  TelemetryDecoder dec{TelemetryDictionary::embedded_default(), sink};
  void feed(const std::vector<SpacePacket>& ps) {
    for (const auto& p : ps) dec.on_packet(p);
  }
};
}  // namespace

TEST_CASE("three segments reassemble into the exact image with its header", "[image]") {
  Fixture fx;
  fx.feed(raw_image_segments(16382));  // sequence counts wrap 16382, 16383, 0
  REQUIRE(fx.sink.images.size() == 1);
  const auto& im = fx.sink.images[0];
  CHECK(im.camera == 2);
  CHECK(im.image_no == 300);
  CHECK(im.exposure_us == 5000);
  CHECK(im.illumination == 4);
  CHECK(im.encoding == 0);
  CHECK(im.width == 100);
  CHECK(im.height == 90);
  CHECK(im.sclk_ticks == kSclk);
  CHECK(im.from.vc == 1);
  CHECK(im.bytes == ramp(9000, 0));
  CHECK(fx.dec.stats().images_out == 1);
  CHECK(fx.dec.packets_per_apid().at(0x060) == 3);
  CHECK(fx.sink.rejects.empty());
}

TEST_CASE("a missing segment (sequence gap) discards the image, counted once", "[image]") {
  Fixture fx;
  auto segs = raw_image_segments(10);
  fx.feed({segs[0], segs[2]});
  CHECK(fx.sink.images.empty());
  CHECK(fx.dec.stats().rejects(RejectCause::kBadLength) == 1);
  CHECK_THAT(fx.sink.rejects.at(0).second, Catch::Contains("sequence gap (expected 11, got 12)"));
  // The next image decodes.
  fx.feed(raw_image_segments(13));
  CHECK(fx.sink.images.size() == 1);
  CHECK(fx.dec.stats().rejects(RejectCause::kBadLength) == 1);
}

TEST_CASE("segments without their first segment are rejected once", "[image]") {
  Fixture fx;
  auto segs = raw_image_segments(10);
  fx.feed({segs[1], segs[2]});
  CHECK(fx.sink.images.empty());
  CHECK(fx.dec.stats().rejects(RejectCause::kBadLength) == 1);
  CHECK_THAT(fx.sink.rejects.at(0).second, Catch::Contains("without its first segment"));
}

TEST_CASE("segments that do not add up to total_bytes are rejected", "[image]") {
  Fixture fx;
  auto segs = raw_image_segments(10);
  // Last segment 8 bytes short; total still says 9000 (and width x height agrees).
  segs[2] = make_packet(0x060, 2, 12, kSclk, ramp(800, 8192), 1);
  fx.feed(segs);
  CHECK(fx.sink.images.empty());
  CHECK(fx.dec.stats().rejects(RejectCause::kBadLength) == 1);
  CHECK_THAT(fx.sink.rejects.at(0).second, Catch::Contains("8992 bytes, total_bytes 9000"));
}

TEST_CASE("a raw image whose total_bytes is not width x height is rejected", "[image]") {
  Fixture fx;
  auto first = header(0, 100, 91, 9000);
  first.push_back(1);
  fx.dec.on_packet(make_packet(0x060, 3, 0, kSclk, first, 1));
  CHECK(fx.dec.stats().rejects(RejectCause::kBadLength) == 1);
  CHECK_THAT(fx.sink.rejects.at(0).second, Catch::Contains("!= width x height 100 x 91"));
}

TEST_CASE("a segment over 4096 image bytes is rejected", "[image]") {
  Fixture fx;
  auto first = header(1, 640, 480, 5000);  // PNG: total_bytes is the encoded size
  auto b = ramp(4097, 0);
  first.insert(first.end(), b.begin(), b.end());
  fx.dec.on_packet(make_packet(0x060, 1, 0, kSclk, first, 1));
  CHECK(fx.dec.stats().rejects(RejectCause::kBadLength) == 1);
  CHECK_THAT(fx.sink.rejects.at(0).second, Catch::Contains("4097 image bytes"));
}

TEST_CASE("an image header field out of range is a bad field", "[image]") {
  Fixture fx;
  auto first = header(0, 10, 10, 100);
  first[0] = 4;  // camera 4 does not exist
  fx.dec.on_packet(make_packet(0x060, 3, 0, kSclk, first, 1));
  CHECK(fx.dec.stats().rejects(RejectCause::kBadField) == 1);
  CHECK_THAT(fx.sink.rejects.at(0).second, Catch::Contains("camera=4"));
}

TEST_CASE("an illumination outside its range keeps the image, flagged; a structural field rejects",
          "[image]") {
  Fixture fx;
  auto first = header(0, 10, 10, 100);
  first[9] = 0x0C;  // bit 3: no such light (dictionary 0..7); the image is still a 10 x 10 image
  const auto px = ramp(100, 0);
  first.insert(first.end(), px.begin(), px.end());
  fx.dec.on_packet(make_packet(0x060, 3, 0, kSclk, first, 1));
  CHECK(fx.dec.stats().rejects(RejectCause::kBadField) == 0);
  REQUIRE(fx.sink.images.size() == 1);
  CHECK(fx.sink.images[0].illumination == 12);
  CHECK(fx.sink.images[0].out_of_range);
  CHECK(fx.sink.images[0].bytes == px);
  // the next, in range, is not flagged
  auto second = header(0, 10, 10, 100);
  second.insert(second.end(), px.begin(), px.end());
  fx.dec.on_packet(make_packet(0x060, 3, 1, kSclk + 65536, second, 1));
  REQUIRE(fx.sink.images.size() == 2);
  CHECK_FALSE(fx.sink.images[1].out_of_range);
  // encoding 3 would be read as nothing we know: rejected
  auto third = header(3, 10, 10, 100);
  third.insert(third.end(), px.begin(), px.end());
  fx.dec.on_packet(make_packet(0x060, 3, 2, kSclk + 131072, third, 1));
  CHECK(fx.dec.stats().rejects(RejectCause::kBadField) == 1);
  CHECK(fx.sink.images.size() == 2);
}

TEST_CASE("an image still incomplete at the end of the pass is rejected", "[image]") {
  Fixture fx;
  auto segs = raw_image_segments(0);
  fx.feed({segs[0], segs[1]});
  CHECK(fx.dec.stats().rejects(RejectCause::kBadLength) == 0);
  fx.dec.finish();
  CHECK(fx.dec.stats().rejects(RejectCause::kBadLength) == 1);
  CHECK_THAT(fx.sink.rejects.at(0).second, Catch::Contains("incomplete (8192 of 9000 bytes)"));
}

TEST_CASE("an image dumped again is a duplicate, counted once", "[image][duplicate]") {
  Fixture fx;
  fx.feed(raw_image_segments(0));
  fx.feed(raw_image_segments(0));
  CHECK(fx.sink.images.size() == 1);
  CHECK(fx.dec.stats().rejects(RejectCause::kDuplicate) == 1);
}

TEST_CASE("an image's provenance hash is its duplicate key, so archives can seed it",
          "[image][duplicate]") {
  Fixture first;
  first.feed(raw_image_segments(0));
  REQUIRE(first.sink.images.size() == 1);
  const auto& im = first.sink.images[0];
  Fixture later;
  later.dec.duplicate_filter().seed({0x060, im.sclk_ticks, im.from.packet_hash});
  later.feed(raw_image_segments(0));
  CHECK(later.sink.images.empty());
  CHECK(later.dec.stats().rejects(RejectCause::kDuplicate) == 1);
}

TEST_CASE("corrupted, reordered and dropped segments never crash the assembler",
          "[image][robustness]") {
  Fixture fx;
  std::uint64_t state = 12345;
  auto next = [&]() {
    state ^= state << 13;
    state ^= state >> 7;
    state ^= state << 17;
    return state;
  };
  std::size_t good = 0;
  for (int k = 0; k < 3000; ++k) {
    auto segs = raw_image_segments(static_cast<std::uint16_t>(k * 3 % 16384));
    for (auto& s : segs) {
      // Fresh content per image so clean ones are not duplicates.
      s.bytes[11] = static_cast<std::uint8_t>(k);
      s.bytes[10] = static_cast<std::uint8_t>(k >> 8);
    }
    const int mode = static_cast<int>(next() % 4);
    if (mode == 0) {
      ++good;  // left intact
    } else if (mode == 1) {
      auto& s = segs[next() % segs.size()];
      s.bytes[next() % s.bytes.size()] ^= static_cast<std::uint8_t>(1 + next() % 255);
    } else if (mode == 2) {
      segs.erase(segs.begin() + static_cast<long>(next() % segs.size()));
    } else {
      std::swap(segs[next() % segs.size()], segs[next() % segs.size()]);
    }
    fx.feed(segs);
  }
  fx.dec.finish();
  CHECK(fx.sink.images.size() >= good);
  for (const auto& im : fx.sink.images) CHECK(im.bytes.size() <= 9000);
}
