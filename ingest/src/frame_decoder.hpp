// TM Transfer Frame decoding (CCSDS 132.0-B section 4.1, ICD 2): primary header fields and the
// frame error control field.
#pragma once

#include <cstdint>
#include <span>

#include "aosat/ingest/ccsds.hpp"

namespace aosat::ingest {

// Primary header, 132.0-B 4.1.2 (bit 0 = most significant bit of byte 0).
struct FrameHeader {
  std::uint8_t version = 0;                // bits 0-1
  std::uint16_t spacecraft_id = 0;         // bits 2-11
  std::uint8_t vc = 0;                     // bits 12-14
  bool ocf_flag = false;                   // bit 15
  std::uint8_t mc_count = 0;               // bits 16-23
  std::uint8_t vc_count = 0;               // bits 24-31
  bool secondary_header = false;           // bit 32
  bool synch_flag = false;                 // bit 33
  bool packet_order = false;               // bit 34
  std::uint8_t segment_length_id = 0;      // bits 35-36
  std::uint16_t first_header_pointer = 0;  // bits 37-47

  bool is_idle() const { return vc == kVcIdle || first_header_pointer == kFhpIdleFrame; }
};

FrameHeader parse_frame_header(std::span<const std::uint8_t, kFrameBytes> frame);

enum class FrameStatus : std::uint8_t {
  kOk,
  kCrc,         // FECF does not match bytes 0..1112
  kBadVersion,  // transfer frame version is not 00
  kForeignSpacecraft,
};

// CRC first (a frame that fails it has no trustworthy header), then version and spacecraft id.
FrameStatus check_frame(std::span<const std::uint8_t, kFrameBytes> frame,
                        std::uint16_t spacecraft_id, FrameHeader& header);

}  // namespace aosat::ingest
