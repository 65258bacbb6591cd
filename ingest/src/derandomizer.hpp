// CCSDS pseudo-randomizer (131.0-B section 10): h(x) = x^8 + x^7 + x^5 + x^3 + 1, register all
// ones at the first bit after the ASM; the whole 1275-byte codeblock is XORed with it, so
// derandomizing is the same XOR.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "aosat/ingest/ccsds.hpp"

namespace aosat::ingest {

// The sequence for one codeblock, computed once: FF 48 0E C0 9A 0D 70 BC ...
const std::array<std::uint8_t, kCodeblockBytes>& pseudo_random_sequence();

// XORs bytes[i] with sequence[i]; bytes.size() <= 1275.
void derandomize(std::span<std::uint8_t> bytes);

}  // namespace aosat::ingest
