// libFuzzer target for the layers behind RS and CRC, which random CADU bytes almost never reach:
// the input is cut into 1115-byte TM frames, each gets a correct FECF and is coded into a CADU
// by the emulator's independent encoder, and the CADU stream goes through LinkDecoder ->
// TelemetryDecoder. So the fuzzer drives frame headers (SCID, VC, counts, FHP) and packet
// headers and lengths directly.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "aosat/emulator/link_encoder.hpp"
#include "aosat/ingest/link_decoder.hpp"
#include "aosat/ingest/telemetry_decoder.hpp"

namespace {
constexpr std::size_t kFrame = 1115;

const aosat::ingest::TelemetryDictionary& dictionary() {
  static const auto dict = aosat::ingest::TelemetryDictionary::embedded_default();
  return dict;
}

// CRC-16-CCITT (ICD 2), bitwise: the fuzz target keeps its own so it depends on no private header.
std::uint16_t crc16(const std::uint8_t* p, std::size_t n) {
  std::uint16_t c = 0xFFFF;
  for (std::size_t i = 0; i < n; ++i) {
    c ^= static_cast<std::uint16_t>(p[i] << 8);
    for (int b = 0; b < 8; ++b) {
      c = static_cast<std::uint16_t>((c & 0x8000) ? (c << 1) ^ 0x1021 : (c << 1));
    }
  }
  return c;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::vector<std::uint8_t> stream;
  for (std::size_t off = 0; off < size && stream.size() < 64 * 1279; off += kFrame) {
    std::vector<std::uint8_t> frame(kFrame, 0);
    const std::size_t n = std::min(kFrame, size - off);
    std::copy(data + off, data + off + n, frame.begin());
    const std::uint16_t c = crc16(frame.data(), kFrame - 2);
    frame[kFrame - 2] = static_cast<std::uint8_t>(c >> 8);
    frame[kFrame - 1] = static_cast<std::uint8_t>(c & 0xFF);
    aosat::emulator::LinkEncoder::encode_cadu(frame, stream);
  }
  aosat::ingest::TelemetrySink sink;
  aosat::ingest::TelemetryDecoder app(dictionary(), sink);
  aosat::ingest::LinkDecoder link({},
                                  [&](const aosat::ingest::SpacePacket& p) { app.on_packet(p); });
  link.push(stream);
  link.finish();
  app.finish();
  return 0;
}
