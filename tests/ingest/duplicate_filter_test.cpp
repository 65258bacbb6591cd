// Duplicate suppression (ICD 3: re-dumps carry the same APID, SCLK and content) with state that
// persists across passes.
#include <catch2/catch.hpp>
#include <string_view>

#include "aosat/ingest/telemetry_decoder.hpp"
#include "app_fixtures.hpp"

using namespace aosat::ingest;
using namespace aosat::ingest::test;

namespace {
std::uint64_t fnv(std::string_view s) {
  return DuplicateFilter::hash({reinterpret_cast<const std::uint8_t*>(s.data()), s.size()});
}
const char* kPen = "0830 c002 0011 00000010 0000 01 2710 41480000 3b000000 01";
}  // namespace

TEST_CASE("the content hash is FNV-1a 64 (published test vectors)", "[duplicate]") {
  CHECK(fnv("") == 0xcbf29ce484222325ull);
  CHECK(fnv("a") == 0xaf63dc4c8601ec8cull);
  CHECK(fnv("foobar") == 0x85944171f73967e8ull);
  // Continuing a hash over a second span equals hashing the concatenation.
  const std::string_view b = "bar";
  CHECK(DuplicateFilter::hash({reinterpret_cast<const std::uint8_t*>(b.data()), b.size()},
                              fnv("foo")) == fnv("foobar"));
}

TEST_CASE("the filter keeps keys and can be saved and preloaded", "[duplicate]") {
  DuplicateFilter a;
  CHECK(a.insert({0x20, 100, 7}));
  CHECK_FALSE(a.insert({0x20, 100, 7}));
  CHECK(a.insert({0x20, 100, 8}));  // same APID and SCLK, other content: not a duplicate
  CHECK(a.insert({0x21, 100, 7}));
  CHECK(a.size() == 3);
  DuplicateFilter b;
  for (const auto& k : a.keys()) b.seed(k);
  CHECK(b.contains({0x20, 100, 8}));
  CHECK_FALSE(b.contains({0x20, 101, 8}));
}

TEST_CASE("a packet dumped again is suppressed, also in a later pass via seeded keys",
          "[duplicate]") {
  Recorder sink;
  TelemetryDecoder first(TelemetryDictionary::embedded_default(), sink);
  first.on_packet(packet(kPen));
  first.on_packet(packet(kPen));
  CHECK(sink.samples.size() == 1);
  CHECK(first.stats().rejects(RejectCause::kDuplicate) == 1);
  // The provenance carries the key an archive stores.
  CHECK(sink.samples[0].sample.from.packet_hash != 0);

  // Pass 2: a fresh decoder seeded with what the archive holds.
  Recorder sink2;
  TelemetryDecoder second(TelemetryDictionary::embedded_default(), sink2);
  second.duplicate_filter().seed({0x030, 0x10ull << 16, sink.samples[0].sample.from.packet_hash});
  second.on_packet(packet(kPen));
  CHECK(sink2.samples.empty());
  CHECK(second.stats().rejects(RejectCause::kDuplicate) == 1);

  // Same SCLK, different content (a corrected value): not a duplicate.
  auto changed = packet(kPen);
  changed.bytes.back() = 0;
  second.on_packet(changed);
  CHECK(sink2.samples.size() == 1);
}
