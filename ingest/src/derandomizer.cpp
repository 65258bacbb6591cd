#include "derandomizer.hpp"

#include <cstring>

namespace aosat::ingest {
namespace {

// libfec has no CCSDS randomizer, so the sequence is generated here, once.
std::array<std::uint8_t, kCodeblockBytes> make_sequence() {
  // 8-bit shift register, most significant stage out first; the new bit is the sum of the
  // stages for x^8 (out), x^7, x^5 and x^3 terms of h(x), i.e. register bits 7, 4, 2, 0.
  std::array<std::uint8_t, kCodeblockBytes> seq{};
  unsigned reg = 0xFF;
  for (auto& byte : seq) {
    unsigned v = 0;
    for (int b = 0; b < 8; ++b) {
      const unsigned out = (reg >> 7) & 1u;
      const unsigned fb = ((reg >> 7) ^ (reg >> 4) ^ (reg >> 2) ^ reg) & 1u;
      reg = ((reg << 1) | fb) & 0xFFu;
      v = (v << 1) | out;
    }
    byte = static_cast<std::uint8_t>(v);
  }
  return seq;
}

}  // namespace

const std::array<std::uint8_t, kCodeblockBytes>& pseudo_random_sequence() {
  static const auto seq = make_sequence();
  return seq;
}

void derandomize(std::span<std::uint8_t> bytes) {
  const auto& seq = pseudo_random_sequence();
  const std::size_t n = bytes.size() < seq.size() ? bytes.size() : seq.size();
  std::size_t i = 0;
  // Eight bytes per step; memcpy keeps it free of alignment and aliasing assumptions.
  for (; i + 8 <= n; i += 8) {
    std::uint64_t a, b;
    std::memcpy(&a, bytes.data() + i, 8);
    std::memcpy(&b, seq.data() + i, 8);
    a ^= b;
    std::memcpy(bytes.data() + i, &a, 8);
  }
  for (; i < n; ++i) bytes[i] ^= seq[i];
}

}  // namespace aosat::ingest
