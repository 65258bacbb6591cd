// A reassembled CCSDS Space Packet (133.0-B) as the link layer hands it to the application layer.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "aosat/ingest/ccsds.hpp"

namespace aosat::ingest {

struct SpacePacket {
  std::uint8_t vc = 0;              // virtual channel it arrived on
  std::int64_t t_ert_ns = 0;        // Earth reception time (TAI ns since J2000) of its first frame
  std::uint64_t stream_offset = 0;  // byte offset in the CADU stream of its first frame's CADU
  std::vector<std::uint8_t> bytes;  // whole packet: primary header + data field

  // Primary-header accessors; valid once bytes.size() >= 6 (the link layer guarantees it).
  std::uint16_t apid() const {
    return static_cast<std::uint16_t>(((bytes[0] & 0x07) << 8) | bytes[1]);
  }
  bool has_secondary_header() const { return (bytes[0] & 0x08) != 0; }
  std::uint8_t sequence_flags() const { return static_cast<std::uint8_t>(bytes[2] >> 6); }
  std::uint16_t sequence_count() const {
    return static_cast<std::uint16_t>(((bytes[2] & 0x3F) << 8) | bytes[3]);
  }
  // Packet data length field + 1 = bytes after the primary header.
  std::size_t data_field_bytes() const { return ((std::size_t{bytes[4]} << 8) | bytes[5]) + 1; }
};

}  // namespace aosat::ingest
