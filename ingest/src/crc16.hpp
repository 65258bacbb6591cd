// CRC-16-CCITT of the TM frame error control field (CCSDS 132.0-B 4.1.6, ICD 2): polynomial
// 0x1021, initial value 0xFFFF, no reflection, no final XOR ("CRC-16/CCITT-FALSE").
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

namespace aosat::ingest {

std::uint16_t crc16_ccitt(std::span<const std::uint8_t> bytes);

}  // namespace aosat::ingest
