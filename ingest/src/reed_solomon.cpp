#include "reed_solomon.hpp"

// fec.h declares C functions without extern "C" guards.
extern "C" {
#include <fec.h>
}

#include <array>
#include <cstring>

namespace aosat::ingest {
namespace {

constexpr std::size_t kN = 255;
constexpr std::size_t kK = kRsDataSymbols;    // 223
constexpr std::size_t kP = kRsParitySymbols;  // 32
constexpr std::size_t kI = kRsInterleave;     // 5

// The systematic encoder is a shift register over the 32 check symbols (the remainder of
// data(x) x^32 mod g(x)): per data symbol d, with r0 the register's first symbol,
//   r <- shift(r) xor T[d xor r0].
// In the conventional basis T[v] = v * g(x) terms; the CCSDS dual basis is a GF(2)-linear
// re-labelling of the symbols (131.0-B annex on the Berlekamp/conventional transformation), so the
// same recursion holds on dual-basis bytes with T_dual[w] = dual(T[conv(w)]). T_dual[w] is exactly
// the check-symbol vector libfec's encode_rs_ccsds produces for the data word (0, ..., 0, w), so
// the table is taken from libfec itself rather than from a second copy of the generator polynomial.
// The register is held as four 64-bit words, symbol i in byte i % 8 of word i / 8, so a shift is
// four word shifts and the XOR four word XORs.
struct Register {
  std::uint64_t w[4];
};

struct ParityTable {
  std::array<Register, 256> t{};
  ParityTable() {
    for (unsigned v = 0; v < 256; ++v) {
      std::array<unsigned char, kN> cw{};
      cw[kK - 1] = static_cast<unsigned char>(v);
      encode_rs_ccsds(cw.data(), cw.data() + kK, 0);
      for (std::size_t i = 0; i < kP; ++i) {
        t[v].w[i / 8] |= std::uint64_t{cw[kK + i]} << (8 * (i % 8));
      }
    }
  }
};

const ParityTable& parity_table() {
  static const ParityTable table;
  return table;
}

inline void step(Register& r, std::uint8_t d, const ParityTable& pt) {
  const Register& g = pt.t[(d ^ r.w[0]) & 0xFF];
  r.w[0] = ((r.w[0] >> 8) | (r.w[1] << 56)) ^ g.w[0];
  r.w[1] = ((r.w[1] >> 8) | (r.w[2] << 56)) ^ g.w[1];
  r.w[2] = ((r.w[2] >> 8) | (r.w[3] << 56)) ^ g.w[2];
  r.w[3] = (r.w[3] >> 8) ^ g.w[3];
}

// Check symbols of codeword j as received (interleaved: symbol 223+i at byte 1115 + 5 i + j).
inline Register received_parity(const std::uint8_t* block, std::size_t j) {
  Register r{{0, 0, 0, 0}};
  for (std::size_t i = 0; i < kP; ++i) {
    r.w[i / 8] |= std::uint64_t{block[kK * kI + kI * i + j]} << (8 * (i % 8));
  }
  return r;
}

inline bool equal(const Register& a, const Register& b) {
  return ((a.w[0] ^ b.w[0]) | (a.w[1] ^ b.w[1]) | (a.w[2] ^ b.w[2]) | (a.w[3] ^ b.w[3])) == 0;
}

// Codeword j corrected by libfec (gather, decode, scatter); returns libfec's count or -1.
int libfec_decode(std::uint8_t* block, std::size_t j) {
  std::array<unsigned char, kN> cw;
  for (std::size_t i = 0; i < kN; ++i) cw[i] = block[j + kI * i];
  const int n = decode_rs_ccsds(cw.data(), nullptr, 0, 0);
  if (n > 0) {
    for (std::size_t i = 0; i < kN; ++i) block[j + kI * i] = cw[i];
  }
  return n;
}

}  // namespace

bool rs_codeword_is_clean(std::span<const std::uint8_t, 255> codeword) {
  const ParityTable& pt = parity_table();
  Register r{{0, 0, 0, 0}};
  for (std::size_t i = 0; i < kK; ++i) step(r, codeword[i], pt);
  Register got{{0, 0, 0, 0}};
  for (std::size_t i = 0; i < kP; ++i) {
    got.w[i / 8] |= std::uint64_t{codeword[kK + i]} << (8 * (i % 8));
  }
  return equal(r, got);
}

CodeblockResult rs_decode_codeblock(std::span<std::uint8_t, kCodeblockBytes> codeblock) {
  const ParityTable& pt = parity_table();
  std::uint8_t* b = codeblock.data();
  // The five registers advance together over the interleaved bytes: five independent
  // dependency chains keep the core busy.
  Register r[kI] = {};
  for (std::size_t i = 0; i < kK; ++i) {
    const std::uint8_t* p = b + kI * i;
    step(r[0], p[0], pt);
    step(r[1], p[1], pt);
    step(r[2], p[2], pt);
    step(r[3], p[3], pt);
    step(r[4], p[4], pt);
  }
  CodeblockResult res;
  res.ok = true;
  res.clean = true;
  for (std::size_t j = 0; j < kI; ++j) {
    if (equal(r[j], received_parity(b, j))) continue;
    res.clean = false;
    const int n = libfec_decode(b, j);
    if (n < 0) {
      res.ok = false;
      ++res.codewords_uncorrectable;
    } else {
      res.symbols_corrected += n;
    }
  }
  return res;
}

CodeblockResult rs_decode_codeblock_libfec(std::span<std::uint8_t, kCodeblockBytes> codeblock) {
  CodeblockResult res;
  res.ok = true;
  res.clean = true;
  for (std::size_t j = 0; j < kI; ++j) {
    const int n = libfec_decode(codeblock.data(), j);
    if (n < 0) {
      res.ok = false;
      res.clean = false;
      ++res.codewords_uncorrectable;
    } else if (n > 0) {
      res.clean = false;
      res.symbols_corrected += n;
    }
  }
  return res;
}

}  // namespace aosat::ingest
