// The emulator's link encoder checked against the ICD (sections 1-3) with its own small
// reference pieces: the randomizer fixture, libfec's decoder, a bitwise CRC.
#include "aosat/emulator/link_encoder.hpp"

#include <array>
#include <catch2/catch.hpp>
#include <vector>

extern "C" {
#include <fec.h>
}

using aosat::emulator::LinkEncoder;

namespace {

std::vector<std::uint8_t> packet(std::uint16_t apid, std::size_t total, std::uint8_t fill) {
  std::vector<std::uint8_t> p(total, fill);
  p[0] = static_cast<std::uint8_t>(0x08 | (apid >> 8));
  p[1] = static_cast<std::uint8_t>(apid & 0xFF);
  p[2] = 0xC0;
  p[4] = static_cast<std::uint8_t>((total - 7) >> 8);
  p[5] = static_cast<std::uint8_t>((total - 7) & 0xFF);
  return p;
}

std::uint16_t fhp(const std::vector<std::uint8_t>& f) {
  return static_cast<std::uint16_t>(((f[4] & 0x07) << 8) | f[5]);
}

std::uint16_t crc_ref(const std::uint8_t* p, std::size_t n) {
  std::uint16_t c = 0xFFFF;
  for (std::size_t i = 0; i < n; ++i) {
    for (int b = 7; b >= 0; --b) {
      const bool top = ((c >> 15) ^ (p[i] >> b)) & 1;
      c = static_cast<std::uint16_t>(c << 1);
      if (top) c ^= 0x1021;
    }
  }
  return c;
}

}  // namespace

TEST_CASE("frame header fields and CRC follow ICD 2", "[link_encoder]") {
  LinkEncoder enc;
  enc.queue_packet(2, packet(0x020, 500, 1));
  const auto f = enc.build_frame(2);
  REQUIRE(f.size() == 1115);
  CHECK(f[0] == 0x2A);           // version 00, SCID 0x2A5 ...
  CHECK(f[1] == 0x54);           // ... VC 2, OCF 0
  CHECK(f[2] == 0);              // MC count
  CHECK(f[3] == 0);              // VC count
  CHECK((f[4] & 0xF8) == 0x18);  // flags 0, segment length id 11
  CHECK(fhp(f) == 0);
  CHECK(((f[1113] << 8) | f[1114]) == crc_ref(f.data(), 1113));
  // The rest of the data field after the 500-byte packet is one idle packet (APID 0x7FF,
  // secondary header flag 0) running to the end of the frame.
  const std::uint8_t* idle = f.data() + 6 + 500;
  CHECK(idle[0] == 0x07);
  CHECK(idle[1] == 0xFF);
  CHECK(((idle[4] << 8) | idle[5]) + 7 == 1107 - 500);
  CHECK(enc.pending_bytes(2) == 0);
}

TEST_CASE("FHP points at the first packet header, 0x7FF when none starts", "[link_encoder]") {
  LinkEncoder enc;
  enc.queue_packet(1, packet(0x060, 3000, 7));
  enc.queue_packet(1, packet(0x060, 100, 8));
  const auto f0 = enc.build_frame(1);
  const auto f1 = enc.build_frame(1);
  const auto f2 = enc.build_frame(1);
  CHECK(fhp(f0) == 0);
  CHECK(fhp(f1) == 0x7FF);
  CHECK(fhp(f2) == 3000 - 2 * 1107);  // 786
  CHECK(f2[6 + 786 + 1] == 0x60);
  CHECK(f0[3] == 0);
  CHECK(f1[3] == 1);
  CHECK(f2[3] == 2);
  CHECK(f2[2] == 2);
}

TEST_CASE("an idle packet too big for the space left continues in the next frame",
          "[link_encoder]") {
  LinkEncoder enc;
  enc.queue_packet(0, packet(0x010, 1104, 1));  // 3 bytes left: a 7-byte idle packet spans
  const auto f0 = enc.build_frame(0);
  CHECK(enc.pending_bytes(0) == 4);
  enc.queue_packet(0, packet(0x010, 50, 2));
  const auto f1 = enc.build_frame(0);
  CHECK(fhp(f1) == 4);
  CHECK(f1[6 + 4 + 1] == 0x10);
  CHECK(f0[6 + 1104] == 0x07);
}

TEST_CASE("idle frames are VC 7 with FHP 0x7FE; MC count runs over all VCs", "[link_encoder]") {
  LinkEncoder enc;
  enc.queue_packet(0, packet(0x010, 30, 1));
  (void)enc.build_frame(0);
  const auto idle = enc.build_frame(7);
  CHECK(((idle[1] >> 1) & 7) == 7);
  CHECK(fhp(idle) == 0x7FE);
  CHECK(idle[2] == 1);
  CHECK(idle[3] == 0);
  CHECK(((idle[1113] << 8) | idle[1114]) == crc_ref(idle.data(), 1113));
}

TEST_CASE("CADU = ASM + randomized RS(255,223) I=5 codeblock over the frame", "[link_encoder]") {
  LinkEncoder enc;
  enc.queue_packet(2, packet(0x030, 900, 3));
  const auto frame = enc.build_frame(2);
  std::vector<std::uint8_t> cadu;
  LinkEncoder::encode_cadu(frame, cadu);
  REQUIRE(cadu.size() == 1279);
  CHECK(cadu[0] == 0x1A);
  CHECK(cadu[1] == 0xCF);
  CHECK(cadu[2] == 0xFC);
  CHECK(cadu[3] == 0x1D);
  // Randomizer fixture (ICD 1): the first codeblock bytes are XORed with FF 48 0E C0 9A 0D 70 BC.
  const std::uint8_t pn[8] = {0xFF, 0x48, 0x0E, 0xC0, 0x9A, 0x0D, 0x70, 0xBC};
  for (int i = 0; i < 8; ++i) CHECK((cadu[4 + i] ^ pn[i]) == frame[i]);
  // Derandomize with the sequence regenerated here, then every codeword is clean for libfec.
  std::vector<std::uint8_t> block(cadu.begin() + 4, cadu.end());
  unsigned reg = 0xFF;
  for (auto& b : block) {
    unsigned v = 0;
    for (int k = 0; k < 8; ++k) {
      v = (v << 1) | ((reg >> 7) & 1u);
      reg = ((reg << 1) | (((reg >> 7) ^ (reg >> 4) ^ (reg >> 2) ^ reg) & 1u)) & 0xFFu;
    }
    b ^= static_cast<std::uint8_t>(v);
  }
  for (std::size_t k = 0; k < 1115; ++k) REQUIRE(block[k] == frame[k]);
  for (std::size_t j = 0; j < 5; ++j) {
    std::array<unsigned char, 255> cw;
    for (std::size_t i = 0; i < 255; ++i) cw[i] = block[j + 5 * i];
    CHECK(decode_rs_ccsds(cw.data(), nullptr, 0, 0) == 0);
    cw[100] ^= 0x33;  // and a damaged one is corrected back
    CHECK(decode_rs_ccsds(cw.data(), nullptr, 0, 0) == 1);
  }
}

TEST_CASE("bad arguments are rejected with a message", "[link_encoder]") {
  LinkEncoder enc;
  CHECK_THROWS_AS(enc.queue_packet(7, packet(0x010, 20, 0)), std::invalid_argument);
  CHECK_THROWS_AS(enc.queue_packet(0, std::vector<std::uint8_t>(3, 0)), std::invalid_argument);
  CHECK_THROWS_AS(enc.build_frame(8), std::invalid_argument);
  std::vector<std::uint8_t> out;
  CHECK_THROWS_AS(LinkEncoder::encode_cadu(std::vector<std::uint8_t>(100, 0), out),
                  std::invalid_argument);
  CHECK_THROWS_AS(LinkEncoder(0x400), std::invalid_argument);
}
