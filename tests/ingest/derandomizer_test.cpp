// CCSDS pseudo-randomizer (131.0-B section 10, ICD 1).
#include "derandomizer.hpp"

#include <catch2/catch.hpp>
#include <random>
#include <vector>

using namespace aosat::ingest;

TEST_CASE("sequence starts as the ICD and 131.0-B give it", "[derandomizer]") {
  // First 32 bytes of h(x) = x^8+x^7+x^5+x^3+1 from all ones (131.0-B 10.4 figure).
  const std::uint8_t fixture[32] = {0xFF, 0x48, 0x0E, 0xC0, 0x9A, 0x0D, 0x70, 0xBC,
                                    0x8E, 0x2C, 0x93, 0xAD, 0xA7, 0xB7, 0x46, 0xCE,
                                    0x5A, 0x97, 0x7D, 0xCC, 0x32, 0xA2, 0xBF, 0x3E,
                                    0x0A, 0x10, 0xF1, 0x88, 0x94, 0xCD, 0xEA, 0xB1};
  const auto& seq = pseudo_random_sequence();
  for (std::size_t i = 0; i < 32; ++i) {
    INFO("byte " << i);
    CHECK(seq[i] == fixture[i]);
  }
}

TEST_CASE("sequence has period 255 bytes and ends ... 78 C4 4A 66 F5 58", "[derandomizer]") {
  const auto& seq = pseudo_random_sequence();
  REQUIRE(seq.size() == 1275);
  for (std::size_t i = 255; i < seq.size(); ++i) REQUIRE(seq[i] == seq[i - 255]);
  const std::uint8_t tail[6] = {0x78, 0xC4, 0x4A, 0x66, 0xF5, 0x58};
  for (std::size_t i = 0; i < 6; ++i) CHECK(seq[1269 + i] == tail[i]);
}

TEST_CASE("derandomizing is an involution and XORs with the sequence", "[derandomizer]") {
  std::mt19937 rng(4);
  std::vector<std::uint8_t> v(1275);
  for (auto& b : v) b = static_cast<std::uint8_t>(rng());
  auto w = v;
  derandomize(w);
  for (std::size_t i = 0; i < v.size(); ++i) REQUIRE(w[i] == (v[i] ^ pseudo_random_sequence()[i]));
  derandomize(w);
  CHECK(w == v);
  // Odd lengths (the word loop's tail).
  std::vector<std::uint8_t> z(13, 0);
  derandomize(z);
  for (std::size_t i = 0; i < z.size(); ++i) CHECK(z[i] == pseudo_random_sequence()[i]);
}
