// RS(255,223), CCSDS dual basis (131.0-B section 4), interleave depth 5: codeblock symbol k
// belongs to codeword k mod 5. libfec's decode_rs_ccsds does every correction; a fast parity
// re-computation recognises clean codewords first, because libfec alone (~22 MB/s, STACK.md)
// is far below the 150 MB/s the receive chain needs on a clean link.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

#include "aosat/ingest/ccsds.hpp"

namespace aosat::ingest {

struct CodeblockResult {
  bool ok = false;            // every codeword clean or corrected
  bool clean = false;         // every codeword clean, nothing to correct
  int symbols_corrected = 0;  // sum over the codewords libfec corrected
  int codewords_uncorrectable = 0;
};

// True when the 255-symbol codeword (dual basis, 223 data then 32 check symbols) is a valid
// codeword, i.e. its check symbols equal those re-computed from its data symbols.
bool rs_codeword_is_clean(std::span<const std::uint8_t, 255> codeword);

// Decodes a derandomized 1275-byte codeblock in place: clean codewords are recognised by the
// fast check, the others are corrected by libfec. An uncorrectable codeword leaves ok = false.
CodeblockResult rs_decode_codeblock(std::span<std::uint8_t, kCodeblockBytes> codeblock);

// The same with libfec alone on every codeword (the benchmark's peer and the tests' reference).
CodeblockResult rs_decode_codeblock_libfec(std::span<std::uint8_t, kCodeblockBytes> codeblock);

}  // namespace aosat::ingest
