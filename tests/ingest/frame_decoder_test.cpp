// TM transfer frame header and FECF (CCSDS 132.0-B 4.1, ICD 2).
#include "frame_decoder.hpp"

#include <catch2/catch.hpp>
#include <vector>

#include "aosat/emulator/link_encoder.hpp"
#include "crc16.hpp"

using namespace aosat::ingest;

namespace {
std::span<const std::uint8_t, kFrameBytes> as_frame(const std::vector<std::uint8_t>& f) {
  return std::span<const std::uint8_t, kFrameBytes>(f.data(), kFrameBytes);
}
void set_crc(std::vector<std::uint8_t>& f) {
  const std::uint16_t c = crc16_ccitt(std::span<const std::uint8_t>(f.data(), kFrameCrcOffset));
  f[kFrameCrcOffset] = static_cast<std::uint8_t>(c >> 8);
  f[kFrameCrcOffset + 1] = static_cast<std::uint8_t>(c & 0xFF);
}
}  // namespace

TEST_CASE("primary header fields from a hex fixture", "[frame_decoder]") {
  // SCID 0x2A5, VC 2, OCF 0, MC 0x12, VC count 0x34, segment length id 11, FHP 0x123.
  std::vector<std::uint8_t> f(kFrameBytes, 0);
  const std::uint8_t hdr[6] = {0x2A, 0x54, 0x12, 0x34, 0x19, 0x23};
  std::copy(hdr, hdr + 6, f.begin());
  const FrameHeader h = parse_frame_header(as_frame(f));
  CHECK(h.version == 0);
  CHECK(h.spacecraft_id == 0x2A5);
  CHECK(h.vc == 2);
  CHECK_FALSE(h.ocf_flag);
  CHECK(h.mc_count == 0x12);
  CHECK(h.vc_count == 0x34);
  CHECK_FALSE(h.secondary_header);
  CHECK_FALSE(h.synch_flag);
  CHECK_FALSE(h.packet_order);
  CHECK(h.segment_length_id == 3);
  CHECK(h.first_header_pointer == 0x123);
  CHECK_FALSE(h.is_idle());
  // Idle frame: VC 7, FHP 0x7FE.
  const std::uint8_t idle[6] = {0x2A, 0x5E, 0x00, 0x00, 0x1F, 0xFE};
  std::copy(idle, idle + 6, f.begin());
  const FrameHeader hi = parse_frame_header(as_frame(f));
  CHECK(hi.vc == 7);
  CHECK(hi.first_header_pointer == kFhpIdleFrame);
  CHECK(hi.is_idle());
}

TEST_CASE("frames of the independent encoder pass the check", "[frame_decoder]") {
  aosat::emulator::LinkEncoder enc;
  std::vector<std::uint8_t> p(300, 0);
  p[0] = 0x08;
  p[1] = 0x20;
  p[2] = 0xC0;
  p[4] = 0x01;
  p[5] = 0x25;  // data length 293 -> 300 bytes
  enc.queue_packet(2, p);
  const auto f = enc.build_frame(2);
  FrameHeader h;
  REQUIRE(check_frame(as_frame(f), kSpacecraftId, h) == FrameStatus::kOk);
  CHECK(h.vc == 2);
  CHECK(h.first_header_pointer == 0);
  CHECK(h.vc_count == 0);
  const auto idle = enc.build_frame(7);
  REQUIRE(check_frame(as_frame(idle), kSpacecraftId, h) == FrameStatus::kOk);
  CHECK(h.is_idle());
  CHECK(h.mc_count == 1);
}

TEST_CASE("single-byte corruption anywhere in a frame fails the CRC", "[frame_decoder]") {
  aosat::emulator::LinkEncoder enc;
  const auto good = enc.build_frame(0);
  for (std::size_t k = 0; k < kFrameBytes; ++k) {
    for (std::uint8_t x : {std::uint8_t{0x01}, std::uint8_t{0x80}, std::uint8_t{0xFF}}) {
      auto f = good;
      f[k] ^= x;
      FrameHeader h;
      INFO("byte " << k << " xor " << int(x));
      REQUIRE(check_frame(as_frame(f), kSpacecraftId, h) == FrameStatus::kCrc);
    }
  }
}

TEST_CASE("foreign spacecraft and wrong version are told apart", "[frame_decoder]") {
  aosat::emulator::LinkEncoder other(0x123);
  FrameHeader h;
  const auto f = other.build_frame(1);
  CHECK(check_frame(as_frame(f), kSpacecraftId, h) == FrameStatus::kForeignSpacecraft);
  CHECK(h.spacecraft_id == 0x123);
  auto v = f;
  v[0] |= 0x40;  // version 01
  set_crc(v);
  CHECK(check_frame(as_frame(v), 0x123, h) == FrameStatus::kBadVersion);
}
