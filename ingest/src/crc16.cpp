#include "crc16.hpp"

#include <array>

namespace aosat::ingest {
namespace {

// libfec has no CRC. Table-driven, eight bytes per step ("slicing by 8"): T[0] is the usual
// byte table, T[k][v] is the CRC register after v followed by k zero bytes, so eight table
// look-ups that do not depend on each other replace eight dependent ones. On a 1113-byte frame
// this made the CRC cheaper than the RS clean check instead of dearer (bench/ingest).
using Tables = std::array<std::array<std::uint16_t, 256>, 8>;

constexpr Tables make_tables() {
  Tables t{};
  for (unsigned v = 0; v < 256; ++v) {
    std::uint16_t r = static_cast<std::uint16_t>(v << 8);
    for (int b = 0; b < 8; ++b) {
      r = static_cast<std::uint16_t>((r & 0x8000) ? (r << 1) ^ 0x1021 : (r << 1));
    }
    t[0][v] = r;
  }
  for (std::size_t k = 1; k < 8; ++k) {
    for (unsigned v = 0; v < 256; ++v) {
      const std::uint16_t prev = t[k - 1][v];
      t[k][v] = static_cast<std::uint16_t>((prev << 8) ^ t[0][prev >> 8]);
    }
  }
  return t;
}
constexpr Tables kT = make_tables();

}  // namespace

std::uint16_t crc16_ccitt(std::span<const std::uint8_t> bytes) {
  std::uint16_t crc = 0xFFFF;
  const std::uint8_t* p = bytes.data();
  std::size_t n = bytes.size();
  for (; n >= 8; n -= 8, p += 8) {
    // The register's two bytes meet the first two message bytes; each byte b_i is then followed
    // by 7 - i more bytes of this block, hence table T[7 - i].
    const unsigned b0 = p[0] ^ (crc >> 8), b1 = p[1] ^ (crc & 0xFF);
    crc = static_cast<std::uint16_t>(kT[7][b0] ^ kT[6][b1] ^ kT[5][p[2]] ^ kT[4][p[3]] ^
                                     kT[3][p[4]] ^ kT[2][p[5]] ^ kT[1][p[6]] ^ kT[0][p[7]]);
  }
  for (; n > 0; --n, ++p) {
    crc = static_cast<std::uint16_t>((crc << 8) ^ kT[0][((crc >> 8) ^ *p) & 0xFF]);
  }
  return crc;
}

}  // namespace aosat::ingest
