// Receive chain, link layer: CADU byte stream -> Space Packets.
// Stages (each its own unit, see ingest/README.md): ASM sync (CCSDS 131.0-B 9) -> derandomizer
// (131.0-B 10) -> RS(255,223) I=5 decode via libfec (131.0-B 4) -> TM frame decode with CRC and
// spacecraft-id filter (132.0-B 4.1) -> per-VC packet extraction by first header pointer
// (132.0-B 4.1.2.7, 133.0-B).
//
// Behaviour and counters (DecodeStats), stage by stage:
// - Sync: an exact ASM acquires; while locked, the ASM 1279 bytes on is accepted with up to 4 bit
//   errors (flywheel). A missing ASM loses lock (kLostSync, once per episode; garbage before the
//   first CADU counts one too) and the search restarts one byte after the last ASM, so byte slips,
//   garbage and truncated CADUs cost at most the damaged CADU. bytes_skipped = bytes in no synced
//   CADU; a partial CADU at finish() is skipped.
// - RS: a clean codeblock (codeblocks_clean) is recognised by re-computing the check symbols;
//   others go to libfec decode_rs_ccsds (codeblocks_corrected, rs_symbols_corrected). An
//   uncorrectable codeblock is kRsUncorrectable and its frame dropped.
// - Frame: CRC failure kCrc; version not 00 kBadField; other SCID kForeignSpacecraft (ignored).
//   frames_ok and frames_per_vc count good frames of our spacecraft, idle ones (VC 7 or FHP
//   0x7FE) included; frames_idle counts those, which go no further.
// - Packets: see ingest/src/packet_extractor.hpp (kFrameGap + frames_lost_in_gaps, kBadLength,
//   kBadField, packets_idle).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <span>

#include "aosat/ingest/decode_stats.hpp"
#include "aosat/ingest/space_packet.hpp"

namespace aosat::ingest {

// Earth reception time of a byte in the stream: the station gives the TAI time of the first
// byte and the link bit rate; ERT of a CADU = t_start + offset_bits / bit_rate. This makes ERT
// reproducible when a pass is decoded again from its raw archive.
struct LinkClock {
  std::int64_t t_start_tai_ns = 0;
  double bit_rate_bps = 1.0e6;
  std::int64_t ert_ns(std::uint64_t stream_offset_bytes) const {
    return t_start_tai_ns + static_cast<std::int64_t>(static_cast<double>(stream_offset_bytes) *
                                                      8.0e9 / bit_rate_bps);
  }
};

struct LinkDecoderConfig {
  std::uint16_t spacecraft_id = kSpacecraftId;
  LinkClock clock{};
  // true: a table-driven parity re-computation recognises clean RS codewords and only the others
  // go to libfec's decode_rs_ccsds. false: libfec decodes every codeword (the benchmark's peer).
  bool rs_fast_clean_check = true;
};

// Called once per complete, well-formed packet (idle packets included: the caller decides; they
// are counted in packets_idle). The link layer does not count packets_ok: the application layer
// does, once a packet is decoded.
using PacketSink = std::function<void(const SpacePacket&)>;

class LinkDecoder {
 public:
  LinkDecoder(LinkDecoderConfig config, PacketSink sink);
  ~LinkDecoder();
  LinkDecoder(const LinkDecoder&) = delete;
  LinkDecoder& operator=(const LinkDecoder&) = delete;

  // Feed any number of bytes; chunk boundaries are arbitrary (CADUs may straddle calls).
  void push(std::span<const std::uint8_t> bytes);
  // End of stream: a trailing partial CADU is counted as skipped; partial packets are discarded
  // and counted (bad_length).
  void finish();

  // Counters are cumulative; the application layer adds its own to the same struct type.
  const DecodeStats& stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace aosat::ingest
