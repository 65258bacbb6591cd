// Losses are data: every rejection anywhere in the receive chain is counted by cause.
#pragma once

#include <array>
#include <cstdint>
#include <string_view>

namespace aosat::ingest {

enum class RejectCause : std::uint8_t {
  kLostSync = 0,       // a sync loss: bytes skipped while searching for the ASM (see bytes_skipped)
  kRsUncorrectable,    // codeblock beyond RS capacity: its frame dropped
  kCrc,                // frame CRC failed after RS decoding
  kFrameGap,           // VC frame count jump: frames lost; packet under reassembly discarded
  kBadLength,          // packet length runs past what its frames deliver / inconsistent length
  kBadField,           // a field contradicts the ICD (range, n_samples, image size, event type)
  kUnknownApid,        // APID not in the telemetry dictionary
  kDuplicate,          // same APID, same SCLK, same content seen before (re-dump)
  kForeignSpacecraft,  // frame of another spacecraft id: counted and ignored
  kCount
};

inline constexpr std::size_t kRejectCauseCount = static_cast<std::size_t>(RejectCause::kCount);

constexpr std::string_view reject_cause_name(RejectCause cause) {
  switch (cause) {
    case RejectCause::kLostSync:
      return "lost_sync";
    case RejectCause::kRsUncorrectable:
      return "rs_uncorrectable";
    case RejectCause::kCrc:
      return "crc";
    case RejectCause::kFrameGap:
      return "frame_gap";
    case RejectCause::kBadLength:
      return "bad_length";
    case RejectCause::kBadField:
      return "bad_field";
    case RejectCause::kUnknownApid:
      return "unknown_apid";
    case RejectCause::kDuplicate:
      return "duplicate";
    case RejectCause::kForeignSpacecraft:
      return "foreign_spacecraft";
    case RejectCause::kCount:
      break;
  }
  return "unknown";
}

struct DecodeStats {
  // Link layer.
  std::uint64_t bytes_in = 0;
  std::uint64_t bytes_skipped = 0;         // bytes not part of any accepted CADU (garbage, slips)
  std::uint64_t cadus_synced = 0;          // codeblocks handed to RS
  std::uint64_t codeblocks_clean = 0;      // recognised as error-free without correction
  std::uint64_t codeblocks_corrected = 0;  // needed (and got) RS correction
  std::uint64_t rs_symbols_corrected = 0;
  std::uint64_t frames_ok = 0;  // passed RS and CRC, our spacecraft
  std::uint64_t frames_idle = 0;
  std::array<std::uint64_t, 8> frames_per_vc{};
  std::uint64_t frames_lost_in_gaps = 0;  // sum of VC frame-count jumps
  // Packet and application layer.
  std::uint64_t packets_ok = 0;  // reassembled and decoded (idle packets not included)
  std::uint64_t packets_idle = 0;
  std::uint64_t samples_out = 0;
  std::uint64_t images_out = 0;
  std::array<std::uint64_t, kRejectCauseCount> rejected{};

  std::uint64_t& rejects(RejectCause c) { return rejected[static_cast<std::size_t>(c)]; }
  std::uint64_t rejects(RejectCause c) const { return rejected[static_cast<std::size_t>(c)]; }
};

}  // namespace aosat::ingest
