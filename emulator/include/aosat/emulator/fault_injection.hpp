// Seeded channel faults on a CADU byte stream (ICD 1): random bit errors at a BER, burst errors,
// dropped CADUs, byte slips (bytes inserted or deleted inside a CADU), garbage between CADUs and
// truncation. After damaging the stream it measures, for every input CADU, how many RS symbols of
// each of its 5 codewords differ at the place a receiver would read them, so tests can compare the
// decoder's losses with the damage actually done.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <random>
#include <span>
#include <vector>

namespace aosat::emulator {

struct FaultConfig {
  std::uint64_t seed = 1;
  double bit_error_rate = 0.0;          // independent bit flips over every byte, ASM included
  double burst_probability = 0.0;       // per CADU: probability of one burst in its codeblock
  std::size_t burst_length_bytes = 0;   // every byte of a burst is replaced by a different value
  double drop_probability = 0.0;        // per CADU: removed whole (a VC frame-count gap)
  double slip_probability = 0.0;        // per CADU: bytes inserted or deleted in its codeblock
  std::size_t max_slip_bytes = 8;       // slip size uniform in 1..max_slip_bytes
  double garbage_probability = 0.0;     // per CADU: random bytes inserted before it
  std::size_t max_garbage_bytes = 200;  // garbage size uniform in 1..max_garbage_bytes
  std::optional<std::size_t> truncate_to_bytes;  // cut the damaged stream after this many bytes
};

// What happened to one input CADU.
struct CaduFate {
  bool dropped = false;
  bool slipped = false;
  bool truncated = false;          // the stream ends before this CADU's last byte
  std::size_t garbage_before = 0;  // garbage bytes inserted right before it
  std::size_t out_offset = 0;      // offset of its ASM in the damaged stream (if not dropped)
  int asm_bit_errors = 0;
  std::array<int, 5> symbol_errors{};  // per codeword, measured on the bytes a receiver reads

  // RS(255,223) corrects up to 16 symbol errors per codeword (CCSDS 131.0-B 4).
  bool beyond_rs() const {
    if (dropped) return false;
    if (truncated) return true;
    for (int e : symbol_errors) {
      if (e > 16) return true;
    }
    return false;
  }
  int max_symbol_errors() const {
    int m = 0;
    for (int e : symbol_errors) m = e > m ? e : m;
    return m;
  }
};

struct FaultReport {
  std::vector<CaduFate> cadus;  // one per input CADU, in input order
  std::size_t garbage_bytes = 0;
  std::size_t bits_flipped = 0;

  std::size_t count_beyond_rs() const;
  std::size_t count_dropped() const;
  std::size_t count_slipped() const;
};

class FaultInjector {
 public:
  explicit FaultInjector(FaultConfig config);

  // `cadus` is a whole number of aligned 1279-byte CADUs (throws std::invalid_argument otherwise).
  // Returns the damaged stream; `report` is overwritten.
  std::vector<std::uint8_t> apply(std::span<const std::uint8_t> cadus, FaultReport& report);

 private:
  FaultConfig config_;
  std::mt19937_64 rng_;
};

}  // namespace aosat::emulator
