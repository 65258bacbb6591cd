#include "frame_decoder.hpp"

#include "crc16.hpp"

namespace aosat::ingest {

FrameHeader parse_frame_header(std::span<const std::uint8_t, kFrameBytes> f) {
  FrameHeader h;
  const unsigned id = (unsigned{f[0]} << 8) | f[1];
  h.version = static_cast<std::uint8_t>(id >> 14);
  h.spacecraft_id = static_cast<std::uint16_t>((id >> 4) & 0x3FF);
  h.vc = static_cast<std::uint8_t>((id >> 1) & 0x7);
  h.ocf_flag = (id & 1) != 0;
  h.mc_count = f[2];
  h.vc_count = f[3];
  const unsigned status = (unsigned{f[4]} << 8) | f[5];
  h.secondary_header = (status & 0x8000) != 0;
  h.synch_flag = (status & 0x4000) != 0;
  h.packet_order = (status & 0x2000) != 0;
  h.segment_length_id = static_cast<std::uint8_t>((status >> 11) & 0x3);
  h.first_header_pointer = static_cast<std::uint16_t>(status & 0x7FF);
  return h;
}

FrameStatus check_frame(std::span<const std::uint8_t, kFrameBytes> frame,
                        std::uint16_t spacecraft_id, FrameHeader& header) {
  const std::uint16_t want = crc16_ccitt(frame.first(kFrameCrcOffset));
  const std::uint16_t got =
      static_cast<std::uint16_t>((frame[kFrameCrcOffset] << 8) | frame[kFrameCrcOffset + 1]);
  if (want != got) return FrameStatus::kCrc;
  header = parse_frame_header(frame);
  if (header.version != 0) return FrameStatus::kBadVersion;
  if (header.spacecraft_id != spacecraft_id) return FrameStatus::kForeignSpacecraft;
  return FrameStatus::kOk;
}

}  // namespace aosat::ingest
