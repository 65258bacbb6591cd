// RS(255,223) I=5 dual basis (131.0-B section 4): the fast clean-codeword check against libfec.
#include "reed_solomon.hpp"

#include <array>
#include <catch2/catch.hpp>
#include <numeric>
#include <random>
#include <vector>

extern "C" {
#include <fec.h>
}

using namespace aosat::ingest;

namespace {

std::array<std::uint8_t, 255> random_codeword(std::mt19937& rng) {
  std::array<std::uint8_t, 255> cw{};
  for (std::size_t i = 0; i < 223; ++i) cw[i] = static_cast<std::uint8_t>(rng());
  encode_rs_ccsds(cw.data(), cw.data() + 223, 0);
  return cw;
}

void damage(std::array<std::uint8_t, 255>& cw, int errors, std::mt19937& rng) {
  std::vector<std::size_t> pos(255);
  std::iota(pos.begin(), pos.end(), 0);
  std::shuffle(pos.begin(), pos.end(), rng);
  std::uniform_int_distribution<int> nonzero(1, 255);
  for (int e = 0; e < errors; ++e) cw[pos[e]] ^= static_cast<std::uint8_t>(nonzero(rng));
}

std::array<std::uint8_t, kCodeblockBytes> random_codeblock(std::mt19937& rng) {
  std::array<std::uint8_t, kCodeblockBytes> b{};
  for (std::size_t j = 0; j < 5; ++j) {
    const auto cw = random_codeword(rng);
    for (std::size_t i = 0; i < 255; ++i) b[j + 5 * i] = cw[i];
  }
  return b;
}

}  // namespace

TEST_CASE("fast check and libfec agree that random codewords are clean", "[reed_solomon]") {
  std::mt19937 rng(1);
  for (int t = 0; t < 300; ++t) {
    auto cw = random_codeword(rng);
    REQUIRE(rs_codeword_is_clean(cw));
    REQUIRE(decode_rs_ccsds(cw.data(), nullptr, 0, 0) == 0);
  }
  std::array<std::uint8_t, 255> zero{};
  CHECK(rs_codeword_is_clean(zero));  // the all-zero word is a codeword
}

TEST_CASE("fast check and libfec agree on damaged codewords, 1..16 errors and beyond",
          "[reed_solomon]") {
  std::mt19937 rng(2);
  for (int errors : {1, 2, 3, 5, 8, 12, 15, 16, 17, 18, 20, 24, 32, 33, 64, 128, 255}) {
    for (int t = 0; t < 20; ++t) {
      const auto sent = random_codeword(rng);
      auto cw = sent;
      damage(cw, errors, rng);
      INFO(errors << " symbol errors");
      REQUIRE_FALSE(rs_codeword_is_clean(cw));
      auto fixed = cw;
      const int n = decode_rs_ccsds(fixed.data(), nullptr, 0, 0);
      REQUIRE(n != 0);  // libfec agrees it is not clean
      if (errors <= 16) {
        REQUIRE(n == errors);
        REQUIRE(fixed == sent);
        REQUIRE(rs_codeword_is_clean(fixed));
      }
    }
  }
}

TEST_CASE("codeblock decode equals libfec-only decode byte for byte", "[reed_solomon]") {
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> nonzero(1, 255);
  for (int t = 0; t < 60; ++t) {
    auto block = random_codeblock(rng);
    // Between 0 and 120 random symbol errors over the 1275 bytes: clean, corrected, lost.
    const int errors = (t % 6) * 24;
    for (int e = 0; e < errors; ++e)
      block[rng() % kCodeblockBytes] ^= static_cast<std::uint8_t>(nonzero(rng));
    auto a = block, b = block;
    const auto ra = rs_decode_codeblock(a);
    const auto rb = rs_decode_codeblock_libfec(b);
    REQUIRE(a == b);
    REQUIRE(ra.ok == rb.ok);
    REQUIRE(ra.clean == rb.clean);
    REQUIRE(ra.symbols_corrected == rb.symbols_corrected);
    REQUIRE(ra.codewords_uncorrectable == rb.codewords_uncorrectable);
    if (errors == 0) REQUIRE(ra.clean);
  }
}

TEST_CASE("codeblock symbol k belongs to codeword k mod 5", "[reed_solomon]") {
  std::mt19937 rng(4);
  const auto sent = random_codeblock(rng);
  auto block = sent;
  // 16 errors on codeword 2 only: the limit, corrected.
  for (std::size_t i = 0; i < 16; ++i) block[2 + 5 * (i * 15)] ^= 0x5A;
  auto r = rs_decode_codeblock(block);
  CHECK(r.ok);
  CHECK_FALSE(r.clean);
  CHECK(r.symbols_corrected == 16);
  CHECK(block == sent);
  // 17 on codeword 3: that codeword is lost, the others untouched.
  for (std::size_t i = 0; i < 17; ++i) block[3 + 5 * (i * 14)] ^= 0xA5;
  r = rs_decode_codeblock(block);
  CHECK_FALSE(r.ok);
  CHECK(r.codewords_uncorrectable == 1);
  // 16 errors in each of the 5 codewords = 80 consecutive bytes: all corrected.
  block = sent;
  for (std::size_t k = 400; k < 480; ++k) block[k] ^= 0xFF;
  r = rs_decode_codeblock(block);
  CHECK(r.ok);
  CHECK(r.symbols_corrected == 80);
  CHECK(block == sent);
}
