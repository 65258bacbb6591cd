// Space Packet extraction by first header pointer (CCSDS 132.0-B 4.1.2.7, 133.0-B; ICD 2-3),
// on hand-built data fields.
#include "packet_extractor.hpp"

#include <catch2/catch.hpp>
#include <vector>

using namespace aosat::ingest;

namespace {

std::vector<std::uint8_t> packet(std::uint16_t apid, std::size_t total, std::uint8_t fill) {
  std::vector<std::uint8_t> p(total, fill);
  p[0] = static_cast<std::uint8_t>((apid == kIdleApid ? 0x00 : 0x08) | (apid >> 8));
  p[1] = static_cast<std::uint8_t>(apid & 0xFF);
  p[2] = 0xC0;
  p[3] = fill;
  p[4] = static_cast<std::uint8_t>((total - 7) >> 8);
  p[5] = static_cast<std::uint8_t>((total - 7) & 0xFF);
  return p;
}

struct Harness {
  DecodeStats stats;
  std::vector<SpacePacket> got;
  PacketExtractor ex{stats, LinkClock{1000, 1.0e6},
                     [this](const SpacePacket& p) { got.push_back(p); }};

  // Frame with the given data field bytes (padded with 0xEE), VC count and FHP.
  void frame(std::uint8_t vc, std::uint8_t count, std::uint16_t fhp,
             const std::vector<std::uint8_t>& data, std::uint64_t offset = 0) {
    std::vector<std::uint8_t> d(data);
    d.resize(kFrameDataBytes, 0xEE);
    FrameHeader h;
    h.spacecraft_id = kSpacecraftId;
    h.vc = vc;
    h.vc_count = count;
    h.first_header_pointer = fhp;
    ex.on_frame(h, std::span<const std::uint8_t, kFrameDataBytes>(d.data(), kFrameDataBytes),
                offset);
  }
};

std::vector<std::uint8_t> cat(std::initializer_list<std::vector<std::uint8_t>> parts) {
  std::vector<std::uint8_t> v;
  for (const auto& p : parts) v.insert(v.end(), p.begin(), p.end());
  return v;
}
std::vector<std::uint8_t> slice(const std::vector<std::uint8_t>& v, std::size_t a, std::size_t b) {
  return {v.begin() + static_cast<std::ptrdiff_t>(a), v.begin() + static_cast<std::ptrdiff_t>(b)};
}

}  // namespace

TEST_CASE("packets within one frame, tiling the data field", "[packet_extractor]") {
  Harness t;
  const auto a = packet(0x010, 100, 1), b = packet(0x020, 1000, 2), c = packet(kIdleApid, 7, 0);
  t.frame(0, 0, 0, cat({a, b, c}), 5 * 1279);
  REQUIRE(t.got.size() == 3);
  CHECK(t.got[0].bytes == a);
  CHECK(t.got[1].bytes == b);
  CHECK(t.got[2].apid() == kIdleApid);
  CHECK(t.stats.packets_idle == 1);
  CHECK(t.got[0].stream_offset == 5 * 1279);
  CHECK(t.got[0].t_ert_ns == 1000 + 5 * 1279 * 8 * 1000);
}

TEST_CASE("a packet spanning three frames, ERT of its first frame", "[packet_extractor]") {
  Harness t;
  const auto big = packet(0x060, 3000, 9);
  const auto next = packet(0x060, 50, 8);
  // 1107 + 1107 + 786 = 3000; the third frame's FHP points right after it.
  t.frame(1, 10, 0, slice(big, 0, 1107), 100);
  t.frame(1, 11, kFhpNoPacketStart, slice(big, 1107, 2214), 200);
  t.frame(1, 12, 786, cat({slice(big, 2214, 3000), next, packet(kIdleApid, 1107 - 786 - 50, 0)}),
          300);
  REQUIRE(t.got.size() == 3);
  CHECK(t.got[0].bytes == big);
  CHECK(t.got[0].stream_offset == 100);
  CHECK(t.got[1].bytes == next);
  CHECK(t.got[1].stream_offset == 300);
  for (std::size_t c = 0; c < kRejectCauseCount; ++c) CHECK(t.stats.rejected[c] == 0);
}

TEST_CASE("a primary header split across frames", "[packet_extractor]") {
  Harness t;
  const auto a = packet(0x010, 1102, 1), b = packet(0x022, 40, 2);
  t.frame(0, 0, 0, cat({a, slice(b, 0, 5)}));
  t.frame(0, 1, 35, cat({slice(b, 5, 40), packet(kIdleApid, 1107 - 35, 0)}));
  REQUIRE(t.got.size() == 3);
  CHECK(t.got[1].bytes == b);
}

TEST_CASE("VC frame count jump: partial discarded, resumes at the next FHP", "[packet_extractor]") {
  Harness t;
  const auto big = packet(0x060, 2500, 3);
  t.frame(1, 254, 0, slice(big, 0, 1107));
  // Count 255 lost, then 0 and 1 lost too: the next frame seen is count 2 (mod-256 wrap).
  const auto after = packet(0x060, 60, 4);
  t.frame(1, 2, 100,
          cat({std::vector<std::uint8_t>(100, 0x77), after, packet(kIdleApid, 1107 - 160, 0)}));
  CHECK(t.stats.rejects(RejectCause::kFrameGap) == 1);
  CHECK(t.stats.frames_lost_in_gaps == 3);
  CHECK(t.stats.rejects(RejectCause::kBadLength) == 0);
  REQUIRE(t.got.size() == 2);
  CHECK(t.got[0].bytes == after);
}

TEST_CASE("count wrap 255 -> 0 is no gap; VCs are counted apart", "[packet_extractor]") {
  Harness t;
  const auto full = packet(0x010, 1107, 5);
  t.frame(0, 255, 0, full);
  t.frame(2, 17, 0, full);
  t.frame(0, 0, 0, full);
  t.frame(2, 18, 0, full);
  CHECK(t.stats.rejects(RejectCause::kFrameGap) == 0);
  CHECK(t.got.size() == 4);
}

TEST_CASE("a length that contradicts the next frame's FHP is rejected", "[packet_extractor]") {
  SECTION("packet longer than the bytes before the FHP") {
    Harness t;
    const auto big = packet(0x060, 2000, 3);  // needs 893 more bytes, the FHP says 500
    const auto good = packet(0x060, 200, 4);
    t.frame(1, 0, 0, slice(big, 0, 1107));
    t.frame(1, 1, 500, cat({slice(big, 1107, 1607), good, packet(kIdleApid, 1107 - 700, 0)}));
    CHECK(t.stats.rejects(RejectCause::kBadLength) == 1);
    REQUIRE(t.got.size() == 2);
    CHECK(t.got[0].bytes == good);
  }
  SECTION("packet shorter than the bytes before the FHP") {
    Harness t;
    const auto big = packet(0x060, 1500, 3);  // ends 393 bytes into frame 2, the FHP says 500
    t.frame(1, 0, 0, slice(big, 0, 1107));
    t.frame(1, 1, 500,
            cat({slice(big, 1107, 1500), std::vector<std::uint8_t>(107, 1),
                 packet(kIdleApid, 607, 0)}));
    CHECK(t.stats.rejects(RejectCause::kBadLength) == 1);
    REQUIRE(t.got.size() == 1);
    CHECK(t.got[0].apid() == kIdleApid);
  }
  SECTION("packet ending inside a frame whose FHP says no packet starts") {
    Harness t;
    const auto big = packet(0x060, 1500, 3);
    t.frame(1, 0, 0, slice(big, 0, 1107));
    t.frame(1, 1, kFhpNoPacketStart, slice(big, 1107, 1500));
    CHECK(t.stats.rejects(RejectCause::kBadLength) == 1);
    CHECK(t.got.empty());
  }
  SECTION("bytes before the FHP that no packet claims") {
    Harness t;
    t.frame(0, 0, 0, packet(0x010, 1107, 1));
    t.frame(0, 1, 10, cat({std::vector<std::uint8_t>(10, 0), packet(0x010, 1097, 2)}));
    CHECK(t.stats.rejects(RejectCause::kBadLength) == 1);
    CHECK(t.got.size() == 2);
  }
  SECTION("FHP past the data field") {
    Harness t;
    t.frame(0, 0, 1200, {});
    CHECK(t.stats.rejects(RejectCause::kBadLength) == 1);
    CHECK(t.got.empty());
  }
}

TEST_CASE("a header with a wrong version skips the rest of the frame", "[packet_extractor]") {
  Harness t;
  auto bad = packet(0x010, 50, 1);
  bad[0] |= 0x20;  // version 001
  const auto a = packet(0x010, 100, 2);
  t.frame(0, 0, 0, cat({a, bad, packet(0x010, 957, 3)}));
  CHECK(t.stats.rejects(RejectCause::kBadField) == 1);
  REQUIRE(t.got.size() == 1);
  CHECK(t.got[0].bytes == a);
  // The next frame's FHP brings it back.
  t.frame(0, 1, 0, packet(0x010, 1107, 4));
  CHECK(t.got.size() == 2);
}

TEST_CASE("a frame before any FHP, and end of stream mid-packet", "[packet_extractor]") {
  Harness t;
  // Continuation of a packet whose start was never seen: ignored, not counted.
  t.frame(2, 40, kFhpNoPacketStart, std::vector<std::uint8_t>(1107, 0x42));
  CHECK(t.stats.rejects(RejectCause::kBadLength) == 0);
  t.frame(2, 41, 0, slice(packet(0x020, 2000, 1), 0, 1107));
  t.ex.finish();
  CHECK(t.stats.rejects(RejectCause::kBadLength) == 1);
  CHECK(t.got.empty());
}

TEST_CASE("an idle-data frame (FHP 0x7FE) on a data VC keeps the count, not the bytes",
          "[packet_extractor]") {
  Harness t;
  const auto big = packet(0x020, 1500, 3);
  t.frame(2, 5, 0, slice(big, 0, 1107));
  t.frame(2, 6, kFhpIdleFrame, std::vector<std::uint8_t>(1107, 0x55));
  t.frame(2, 7, 393, cat({slice(big, 1107, 1500), packet(kIdleApid, 1107 - 393, 0)}));
  CHECK(t.stats.rejects(RejectCause::kFrameGap) == 0);
  CHECK(t.stats.rejects(RejectCause::kBadLength) == 0);
  REQUIRE(t.got.size() == 2);
  CHECK(t.got[0].bytes == big);
}
