// ASM search, flywheel and re-sync (CCSDS 131.0-B 9; see ingest/src/cadu_sync.hpp).
#include "cadu_sync.hpp"

#include <catch2/catch.hpp>
#include <random>
#include <vector>

using namespace aosat::ingest;

namespace {

// CADUs with the real ASM and seeded random codeblocks (RS validity is not this unit's concern).
std::vector<std::uint8_t> cadus(std::size_t n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<std::uint8_t> v;
  for (std::size_t c = 0; c < n; ++c) {
    v.insert(v.end(), {0x1A, 0xCF, 0xFC, 0x1D});
    for (std::size_t i = 0; i < kCodeblockBytes; ++i) v.push_back(static_cast<std::uint8_t>(rng()));
  }
  return v;
}

struct Run {
  DecodeStats stats;
  std::vector<std::uint64_t> offsets;
};

Run sync(const std::vector<std::uint8_t>& s, std::size_t chunk) {
  Run r;
  CaduSync cs(r.stats, [&](std::span<const std::uint8_t, kCodeblockBytes> cb, std::uint64_t off) {
    // The codeblock handed on is the 1275 bytes after the ASM.
    REQUIRE(cb.data()[0] == s[off + 4]);
    REQUIRE(cb.data()[kCodeblockBytes - 1] == s[off + kCaduBytes - 1]);
    r.offsets.push_back(off);
  });
  for (std::size_t i = 0; i < s.size(); i += chunk) {
    cs.push(std::span<const std::uint8_t>(s.data() + i, std::min(chunk, s.size() - i)));
  }
  cs.finish();
  return r;
}

std::vector<std::uint64_t> every_cadu(std::size_t n, std::uint64_t first = 0) {
  std::vector<std::uint64_t> v;
  for (std::size_t c = 0; c < n; ++c) v.push_back(first + c * kCaduBytes);
  return v;
}

}  // namespace

TEST_CASE("aligned CADUs are synced whatever the chunk size", "[cadu_sync]") {
  const auto s = cadus(12, 1);
  for (std::size_t chunk : {1u, 3u, 4u, 1000u, 1279u, 1280u, 100000u}) {
    const auto r = sync(s, chunk);
    INFO("chunk " << chunk);
    CHECK(r.offsets == every_cadu(12));
    CHECK(r.stats.bytes_skipped == 0);
    CHECK(r.stats.cadus_synced == 12);
    CHECK(r.stats.rejects(RejectCause::kLostSync) == 0);
  }
}

TEST_CASE("garbage before the first ASM is skipped and counted", "[cadu_sync]") {
  auto s = cadus(3, 2);
  std::vector<std::uint8_t> g(777, 0x1A);  // many false first bytes
  s.insert(s.begin(), g.begin(), g.end());
  const auto r = sync(s, 500);
  CHECK(r.offsets == every_cadu(3, 777));
  CHECK(r.stats.bytes_skipped == 777);
  CHECK(r.stats.rejects(RejectCause::kLostSync) == 1);
}

TEST_CASE("flywheel accepts an ASM with up to 4 bit errors while locked", "[cadu_sync]") {
  auto s = cadus(4, 3);
  s[2 * kCaduBytes + 0] ^= 0x81;  // 2 bits
  s[2 * kCaduBytes + 3] ^= 0x41;  // 2 more: 4 in all
  const auto r = sync(s, 64);
  CHECK(r.offsets == every_cadu(4));
  CHECK(r.stats.rejects(RejectCause::kLostSync) == 0);
}

TEST_CASE("an ASM with 5 bit errors loses lock and that CADU only", "[cadu_sync]") {
  auto s = cadus(4, 4);
  s[2 * kCaduBytes + 1] ^= 0x1F;  // 5 bits
  const auto r = sync(s, 64);
  CHECK(r.offsets == std::vector<std::uint64_t>{0, kCaduBytes, 3 * kCaduBytes});
  CHECK(r.stats.rejects(RejectCause::kLostSync) == 1);
  CHECK(r.stats.bytes_skipped == kCaduBytes);
}

TEST_CASE("acquisition needs an exact ASM", "[cadu_sync]") {
  auto s = cadus(3, 5);
  s[0] ^= 0x01;
  const auto r = sync(s, 64);
  CHECK(r.offsets == std::vector<std::uint64_t>{kCaduBytes, 2 * kCaduBytes});
}

TEST_CASE("bytes inserted or deleted inside a CADU: next CADU found", "[cadu_sync]") {
  for (int slip : {-20, -3, -1, 1, 2, 7, 100}) {
    auto s = cadus(5, 6);
    const std::size_t at = 2 * kCaduBytes + 600;
    if (slip > 0) {
      s.insert(s.begin() + at, static_cast<std::size_t>(slip), 0x55);
    } else {
      s.erase(s.begin() + at, s.begin() + at + (-slip));
    }
    const auto r = sync(s, 333);
    INFO("slip " << slip);
    const std::uint64_t shift = static_cast<std::uint64_t>(3 * kCaduBytes + slip);
    CHECK(r.offsets ==
          std::vector<std::uint64_t>{0, kCaduBytes, 2 * kCaduBytes, shift, shift + kCaduBytes});
    CHECK(r.stats.rejects(RejectCause::kLostSync) == 1);
    CHECK(r.stats.bytes_skipped == static_cast<std::uint64_t>(slip > 0 ? slip : 0));
  }
}

TEST_CASE("a trailing partial CADU counts as skipped at finish", "[cadu_sync]") {
  auto s = cadus(3, 7);
  s.erase(s.end() - 100, s.end());
  const auto r = sync(s, 4096);
  CHECK(r.offsets == every_cadu(2));
  CHECK(r.stats.bytes_skipped == kCaduBytes - 100);
}

TEST_CASE("a stream shorter than an ASM is all skipped", "[cadu_sync]") {
  const std::vector<std::uint8_t> s = {0x1A, 0xCF};
  const auto r = sync(s, 1);
  CHECK(r.offsets.empty());
  CHECK(r.stats.bytes_skipped == 2);
}
