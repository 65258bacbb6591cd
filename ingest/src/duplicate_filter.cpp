#include "aosat/ingest/telemetry_decoder.hpp"

namespace aosat::ingest {

std::uint64_t DuplicateFilter::hash(std::span<const std::uint8_t> bytes, std::uint64_t seed) {
  // FNV-1a, 64-bit (Fowler, Noll, Vo; IETF draft-eastlake-fnv): offset basis 0xcbf29ce484222325,
  // prime 0x100000001b3. Passing a previous result as `seed` continues the hash over more bytes.
  std::uint64_t h = seed;
  for (std::uint8_t b : bytes) {
    h ^= b;
    h *= 0x100000001b3ull;
  }
  return h;
}

}  // namespace aosat::ingest
