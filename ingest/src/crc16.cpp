#include "crc16.hpp"

#include <array>

namespace aosat::ingest {
namespace {

// libfec has no CRC; the 256-entry table (one byte per step instead of one bit) keeps the CRC
// of a 1113-byte frame well under a microsecond.
constexpr std::array<std::uint16_t, 256> make_table() {
  std::array<std::uint16_t, 256> t{};
  for (unsigned v = 0; v < 256; ++v) {
    std::uint16_t r = static_cast<std::uint16_t>(v << 8);
    for (int b = 0; b < 8; ++b) {
      r = static_cast<std::uint16_t>((r & 0x8000) ? (r << 1) ^ 0x1021 : (r << 1));
    }
    t[v] = r;
  }
  return t;
}
constexpr auto kTable = make_table();

}  // namespace

std::uint16_t crc16_ccitt(std::span<const std::uint8_t> bytes) {
  std::uint16_t crc = 0xFFFF;
  for (std::uint8_t b : bytes) {
    crc = static_cast<std::uint16_t>((crc << 8) ^ kTable[((crc >> 8) ^ b) & 0xFF]);
  }
  return crc;
}

}  // namespace aosat::ingest
