// CADU synchronisation (CCSDS 131.0-B section 9; strategy after the search / lock scheme of the
// TM synchronization green book, CCSDS 130.1-G): finds the ASM 0x1ACFFC1D in an unaligned byte
// stream whose chunk boundaries are arbitrary, and hands each 1275-byte codeblock on.
//
// Choices (summarised for users in aosat/ingest/link_decoder.hpp):
// - Search: an ASM is acquired only on an exact 32-bit match (false acquisition in random data
//   about 3e-7 per CADU).
// - Lock (flywheel): once a CADU was synced, the next ASM is expected 1279 bytes later and
//   accepted with up to kFlywheelMaxAsmBitErrors wrong bits (random data passes that test with
//   probability 4e-5), so a bit error in an ASM costs no frame on a noisy link.
// - Lock is lost when the expected ASM is not there (one kLostSync per episode). The search then
//   restarts one byte after the last ASM: after bytes were deleted in that CADU the next ASM lies
//   inside the 1279 bytes already read (even when RS corrected the damage, a deletion near the
//   codeblock's end). So the next intact CADU after a slip, garbage or a truncated CADU is found:
//   recovery within one CADU. bytes_skipped counts bytes in no synced CADU (overlaps not twice).
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include "aosat/ingest/ccsds.hpp"
#include "aosat/ingest/decode_stats.hpp"

namespace aosat::ingest {

inline constexpr int kFlywheelMaxAsmBitErrors = 4;

class CaduSync {
 public:
  // Receives the raw (still randomized) codeblock and the stream offset of its ASM.
  using CodeblockFn =
      std::function<void(std::span<const std::uint8_t, kCodeblockBytes>, std::uint64_t asm_offset)>;

  CaduSync(DecodeStats& stats, CodeblockFn on_codeblock);

  void push(std::span<const std::uint8_t> bytes);
  // End of stream: trailing bytes that are not a whole CADU count as skipped.
  void finish();

  bool locked() const { return locked_; }

 private:
  void run();
  void deliver(std::uint64_t asm_offset);
  const std::uint8_t* at(std::uint64_t offset) const { return buf_.data() + (offset - buf_start_); }
  std::uint64_t end() const { return buf_start_ + buf_.size(); }

  DecodeStats& stats_;
  CodeblockFn on_codeblock_;
  std::vector<std::uint8_t> buf_;
  std::uint64_t buf_start_ = 0;  // stream offset of buf_[0]
  bool locked_ = false;
  bool ever_locked_ = false;
  std::uint64_t expected_ = 0;     // next ASM offset while locked
  std::uint64_t search_from_ = 0;  // next offset to try while searching
  std::uint64_t last_asm_ = 0;
  std::uint64_t covered_end_ = 0;  // end of the last synced CADU
};

}  // namespace aosat::ingest
