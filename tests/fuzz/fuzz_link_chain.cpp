// libFuzzer target: raw bytes as the ground station would deliver them -> LinkDecoder (sync,
// derandomize, RS, CRC, frames, packets) -> TelemetryDecoder with a no-op sink. The first input
// byte picks the chunk size, so CADUs straddle push() calls in every way.
#include <cstddef>
#include <cstdint>
#include <span>

#include "aosat/ingest/link_decoder.hpp"
#include "aosat/ingest/telemetry_decoder.hpp"

namespace {
const aosat::ingest::TelemetryDictionary& dictionary() {
  static const auto dict = aosat::ingest::TelemetryDictionary::embedded_default();
  return dict;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  aosat::ingest::TelemetrySink sink;
  aosat::ingest::TelemetryDecoder app(dictionary(), sink);
  aosat::ingest::LinkDecoder link({},
                                  [&](const aosat::ingest::SpacePacket& p) { app.on_packet(p); });
  const std::size_t chunk = 1 + std::size_t{data[0]} * 13;
  for (std::size_t i = 1; i < size; i += chunk) {
    link.push(std::span<const std::uint8_t>(data + i, std::min(chunk, size - i)));
  }
  link.finish();
  app.finish();
  return 0;
}
