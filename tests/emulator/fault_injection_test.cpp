// FaultInjector: seeded damage, and the damage report tests rely on.
#include "aosat/emulator/fault_injection.hpp"

#include <catch2/catch.hpp>
#include <random>
#include <vector>

using namespace aosat::emulator;

namespace {
std::vector<std::uint8_t> cadus(std::size_t n) {
  std::mt19937 rng(1);
  std::vector<std::uint8_t> v;
  for (std::size_t c = 0; c < n; ++c) {
    v.insert(v.end(), {0x1A, 0xCF, 0xFC, 0x1D});
    for (int i = 0; i < 1275; ++i) v.push_back(static_cast<std::uint8_t>(rng()));
  }
  return v;
}
}  // namespace

TEST_CASE("no faults configured: the stream is unchanged", "[fault_injection]") {
  const auto in = cadus(10);
  FaultInjector inj(FaultConfig{});
  FaultReport rep;
  CHECK(inj.apply(in, rep) == in);
  CHECK(rep.cadus.size() == 10);
  CHECK(rep.count_beyond_rs() == 0);
  CHECK(rep.cadus[3].out_offset == 3 * 1279);
}

TEST_CASE("same seed, same damage; the BER is met", "[fault_injection]") {
  const auto in = cadus(400);
  FaultConfig fc;
  fc.seed = 42;
  fc.bit_error_rate = 1e-3;
  FaultReport r1, r2;
  const auto a = FaultInjector(fc).apply(in, r1);
  const auto b = FaultInjector(fc).apply(in, r2);
  CHECK(a == b);
  std::size_t flipped = 0;
  for (std::size_t i = 0; i < in.size(); ++i) flipped += __builtin_popcount(in[i] ^ a[i]);
  CHECK(flipped == r1.bits_flipped);
  const double bits = 8.0 * in.size();
  // 4.09e6 bits at 1e-3: 4093 expected, sd 64.
  CHECK(static_cast<double>(flipped) == Approx(bits * 1e-3).margin(5 * 64));
}

TEST_CASE("symbol errors per codeword are counted where they land", "[fault_injection]") {
  const auto in = cadus(50);
  FaultConfig fc;
  fc.seed = 3;
  fc.burst_probability = 1.0;
  fc.burst_length_bytes = 81;  // 17 symbols of one codeword, 16 of the others
  FaultReport rep;
  const auto out = FaultInjector(fc).apply(in, rep);
  for (const auto& f : rep.cadus) {
    REQUIRE(f.max_symbol_errors() == 17);
    int sum = 0;
    for (int e : f.symbol_errors) sum += e;
    REQUIRE(sum == 81);
    REQUIRE(f.beyond_rs());
  }
  fc.burst_length_bytes = 80;
  const auto out2 = FaultInjector(fc).apply(in, rep);
  CHECK(rep.count_beyond_rs() == 0);
}

TEST_CASE("drops, garbage, slips and truncation are reported", "[fault_injection]") {
  const auto in = cadus(200);
  FaultConfig fc;
  fc.seed = 5;
  fc.drop_probability = 0.1;
  fc.garbage_probability = 0.1;
  fc.slip_probability = 0.1;
  fc.truncate_to_bytes = 150 * 1279;
  FaultReport rep;
  const auto out = FaultInjector(fc).apply(in, rep);
  CHECK(out.size() == 150 * 1279);
  CHECK(rep.count_dropped() > 5);
  CHECK(rep.count_slipped() > 5);
  CHECK(rep.garbage_bytes > 0);
  std::size_t truncated = 0;
  for (const auto& f : rep.cadus) {
    if (f.truncated) ++truncated;
    if (!f.dropped && !f.truncated && !f.slipped) {
      // Untouched CADUs sit intact at their reported offset.
      REQUIRE(std::equal(out.begin() + static_cast<std::ptrdiff_t>(f.out_offset),
                         out.begin() + static_cast<std::ptrdiff_t>(f.out_offset + 1279),
                         in.begin() + static_cast<std::ptrdiff_t>(&f - rep.cadus.data()) * 1279));
    }
  }
  CHECK(truncated > 10);
}

TEST_CASE("bad configurations and inputs are rejected", "[fault_injection]") {
  FaultConfig fc;
  fc.bit_error_rate = 1.5;
  CHECK_THROWS_AS(FaultInjector(fc), std::invalid_argument);
  FaultInjector ok(FaultConfig{});
  FaultReport rep;
  CHECK_THROWS_AS(ok.apply(std::vector<std::uint8_t>(1000, 0), rep), std::invalid_argument);
}
