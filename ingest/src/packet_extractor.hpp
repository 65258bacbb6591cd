// Space Packet extraction from the data fields of one spacecraft's TM frames, per virtual
// channel, by the first header pointer (CCSDS 132.0-B 4.1.2.7, 133.0-B 4.1): packets span any
// number of frames of their VC.
//
// Rules (ICD 2 and 3):
// - VC frame count jump (mod 256): frames lost; the packet under reassembly is discarded, one
//   kFrameGap per jump, the lost frames added to frames_lost_in_gaps; reassembly restarts at the
//   next first header pointer.
// - The bytes before a frame's FHP must complete the packet under reassembly exactly; a packet
//   whose length contradicts that (too short or too long), or that ends inside a frame whose FHP
//   says no packet starts there, is rejected kBadLength. Bytes before an FHP that no packet
//   claims (the previous packet ended with its frame) are counted kBadLength too.
// - A packet that ends exactly at a frame end is passed on at once (its length agrees with the
//   frame boundary) rather than held until the VC's next frame, which can be minutes away.
// - A primary header with a version other than 000 means the packet zone is misaligned:
//   kBadField, the rest of the frame is skipped until the next FHP.
// - Idle packets (APID 0x7FF) are counted packets_idle and passed on like any packet.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "aosat/ingest/decode_stats.hpp"
#include "aosat/ingest/link_decoder.hpp"
#include "aosat/ingest/space_packet.hpp"
#include "frame_decoder.hpp"

namespace aosat::ingest {

class PacketExtractor {
 public:
  PacketExtractor(DecodeStats& stats, LinkClock clock, PacketSink sink);

  // One frame of our spacecraft on VC 0..6; data = its 1107-byte data field. An idle-data frame
  // (FHP 0x7FE) only advances the VC frame count.
  void on_frame(const FrameHeader& header, std::span<const std::uint8_t, kFrameDataBytes> data,
                std::uint64_t cadu_offset);
  // End of stream: packets under reassembly are discarded (kBadLength).
  void finish();

 private:
  struct VcState {
    bool have_count = false;
    std::uint8_t last_count = 0;
    bool in_sync = false;  // packet boundaries known (an FHP seen since the last gap)
    bool assembling = false;
    std::uint64_t first_offset = 0;
    std::vector<std::uint8_t> partial;
  };

  // Appends up to the bytes the packet under reassembly still needs; returns how many it took.
  std::size_t take(VcState& s, const std::uint8_t* p, std::size_t n) const;
  bool complete(const VcState& s) const;
  void emit(std::uint8_t vc, std::uint64_t offset, const std::uint8_t* p, std::size_t n);
  void reject(VcState& s, RejectCause cause);

  DecodeStats& stats_;
  LinkClock clock_;
  PacketSink sink_;
  std::array<VcState, 8> vcs_{};
  SpacePacket out_;
};

}  // namespace aosat::ingest
