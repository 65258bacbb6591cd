// CRC-16-CCITT of the frame error control field (CCSDS 132.0-B 4.1.6, ICD 2).
#include "crc16.hpp"

#include <catch2/catch.hpp>
#include <random>
#include <string_view>
#include <vector>

using aosat::ingest::crc16_ccitt;

namespace {
std::span<const std::uint8_t> bytes_of(std::string_view s) {
  return {reinterpret_cast<const std::uint8_t*>(s.data()), s.size()};
}
// Bit-at-a-time reference straight from the polynomial definition.
std::uint16_t crc_bitwise(const std::vector<std::uint8_t>& v) {
  std::uint16_t c = 0xFFFF;
  for (std::uint8_t b : v) {
    for (int i = 7; i >= 0; --i) {
      const bool top = ((c >> 15) ^ (b >> i)) & 1;
      c = static_cast<std::uint16_t>(c << 1);
      if (top) c ^= 0x1021;
    }
  }
  return c;
}
}  // namespace

TEST_CASE("CRC-16/CCITT-FALSE check value of \"123456789\" is 0x29B1", "[crc16]") {
  CHECK(crc16_ccitt(bytes_of("123456789")) == 0x29B1);
}

TEST_CASE("CRC of no bytes is the initial value 0xFFFF", "[crc16]") {
  CHECK(crc16_ccitt({}) == 0xFFFF);
}

TEST_CASE("CRC of known short messages", "[crc16]") {
  // Published CRC-16/CCITT-FALSE values.
  CHECK(crc16_ccitt(bytes_of("A")) == 0xB915);
  const std::vector<std::uint8_t> zeros(1, 0x00);
  CHECK(crc16_ccitt(zeros) == 0xE1F0);
}

TEST_CASE("table-driven CRC equals the bitwise definition on frame-sized data", "[crc16]") {
  std::mt19937 rng(1);
  for (int t = 0; t < 50; ++t) {
    std::vector<std::uint8_t> v(1 + rng() % 1113);
    for (auto& b : v) b = static_cast<std::uint8_t>(rng());
    REQUIRE(crc16_ccitt(v) == crc_bitwise(v));
  }
}

TEST_CASE("a message followed by its CRC has residue zero", "[crc16]") {
  std::vector<std::uint8_t> v = {0x2A, 0x54, 0x00, 0x07, 0x18, 0x00, 0xDE, 0xAD};
  const std::uint16_t c = crc16_ccitt(v);
  v.push_back(static_cast<std::uint8_t>(c >> 8));
  v.push_back(static_cast<std::uint8_t>(c & 0xFF));
  CHECK(crc16_ccitt(v) == 0x0000);
}
