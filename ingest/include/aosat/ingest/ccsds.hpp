// Link-layer constants of the AOSAT+ downlink, from ../shared/ICD.md sections 1-3
// (CCSDS 131.0-B synchronization and channel coding, 132.0-B TM frames, 133.0-B space packets).
#pragma once

#include <cstddef>
#include <cstdint>

namespace aosat::ingest {

inline constexpr std::uint32_t kAttachedSyncMarker = 0x1ACFFC1D;  // CCSDS 131.0-B 9.3
inline constexpr std::size_t kAsmBytes = 4;
inline constexpr std::size_t kRsInterleave = 5;     // I = 5
inline constexpr std::size_t kRsDataSymbols = 223;  // RS(255,223)
inline constexpr std::size_t kRsParitySymbols = 32;
inline constexpr std::size_t kRsMaxCorrectable = 16;                 // symbol errors per codeword
inline constexpr std::size_t kCodeblockBytes = 255 * kRsInterleave;  // 1275
inline constexpr std::size_t kCaduBytes = kAsmBytes + kCodeblockBytes;      // 1279
inline constexpr std::size_t kFrameBytes = kRsDataSymbols * kRsInterleave;  // 1115
inline constexpr std::size_t kFramePrimaryHeaderBytes = 6;
inline constexpr std::size_t kFrameDataBytes = 1107;  // bytes 6..1112
inline constexpr std::size_t kFrameCrcOffset = 1113;  // FECF, bytes 1113..1114
inline constexpr std::uint16_t kSpacecraftId = 0x2A5;
inline constexpr std::uint16_t kFhpNoPacketStart = 0x7FF;
inline constexpr std::uint16_t kFhpIdleFrame = 0x7FE;

inline constexpr std::uint8_t kVcRealTime = 0;
inline constexpr std::uint8_t kVcImages = 1;
inline constexpr std::uint8_t kVcRecordedScience = 2;
inline constexpr std::uint8_t kVcIdle = 7;

inline constexpr std::size_t kPacketPrimaryHeaderBytes = 6;
inline constexpr std::size_t kPacketSecondaryHeaderBytes = 6;  // CUC 4+2, P-field 0x2E implied
inline constexpr std::uint16_t kIdleApid = 0x7FF;
inline constexpr std::uint16_t kSequenceCountModulo = 16384;

// Packet sequence flags (CCSDS 133.0-B 4.1.3.4.2).
inline constexpr std::uint8_t kSeqContinuation = 0b00;
inline constexpr std::uint8_t kSeqFirst = 0b01;
inline constexpr std::uint8_t kSeqLast = 0b10;
inline constexpr std::uint8_t kSeqUnsegmented = 0b11;

}  // namespace aosat::ingest
