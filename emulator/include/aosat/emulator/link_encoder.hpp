// Spacecraft side of the link, written from ../shared/ICD.md independently of ingest's decoder:
// Space Packets per virtual channel -> TM transfer frames (CRC-16-CCITT) -> RS(255,223) I=5
// codeblocks (libfec encode_rs_ccsds, dual basis) -> CCSDS randomizer -> CADUs with ASM.
#pragma once

#include <cstdint>
#include <deque>
#include <memory>
#include <span>
#include <vector>

namespace aosat::emulator {

class LinkEncoder {
 public:
  explicit LinkEncoder(std::uint16_t spacecraft_id = 0x2A5);
  ~LinkEncoder();
  LinkEncoder(const LinkEncoder&) = delete;
  LinkEncoder& operator=(const LinkEncoder&) = delete;

  // Appends a complete packet (primary header included) to a VC's packet stream (VC 0..6).
  void queue_packet(std::uint8_t vc, std::span<const std::uint8_t> packet);
  // Bytes queued on a VC and not yet put into frames.
  std::size_t pending_bytes(std::uint8_t vc) const;

  // Builds the next frame of a VC from its queue (idle-packet fill when the queue runs short
  // within a frame that has data) and appends its 1279-byte CADU to out. vc = 7 emits an idle
  // frame.
  void emit_frame(std::uint8_t vc, std::vector<std::uint8_t>& out);
  // Frame without coding, for tests of the frame layer alone (1115 bytes).
  std::vector<std::uint8_t> build_frame(std::uint8_t vc);

  // Codes a 1115-byte frame into a 1279-byte CADU (ASM + randomized RS codeblock).
  static void encode_cadu(std::span<const std::uint8_t> frame, std::vector<std::uint8_t>& out);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace aosat::emulator
