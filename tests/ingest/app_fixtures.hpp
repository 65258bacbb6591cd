// Helpers shared by the application-layer tests: hex fixtures -> SpacePacket, a recording sink.
#pragma once

#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "aosat/ingest/telemetry_decoder.hpp"

namespace aosat::ingest::test {

inline std::vector<std::uint8_t> from_hex(const std::string& hex) {
  std::vector<std::uint8_t> out;
  std::string digits;
  for (char c : hex)
    if (!std::isspace(static_cast<unsigned char>(c))) digits.push_back(c);
  if (digits.size() % 2) throw std::invalid_argument("odd hex length");
  for (std::size_t i = 0; i < digits.size(); i += 2)
    out.push_back(static_cast<std::uint8_t>(std::stoul(digits.substr(i, 2), nullptr, 16)));
  return out;
}

inline SpacePacket packet(const std::string& hex, std::uint8_t vc = 2) {
  SpacePacket p;
  p.vc = vc;
  p.bytes = from_hex(hex);
  return p;
}

// Builds a packet from fields (primary + secondary header written here by hand, ICD 3).
inline SpacePacket make_packet(std::uint16_t apid, std::uint8_t flags, std::uint16_t seq,
                               std::uint64_t sclk_ticks, const std::vector<std::uint8_t>& payload,
                               std::uint8_t vc = 2) {
  SpacePacket p;
  p.vc = vc;
  const std::size_t len = 6 + payload.size() - 1;
  p.bytes.reserve(12 + payload.size());
  for (unsigned v :
       {0x08u | (apid >> 8), apid & 0xFFu, (unsigned{flags} << 6) | ((seq >> 8) & 0x3Fu),
        seq & 0xFFu, unsigned(len >> 8), unsigned(len & 0xFF)})
    p.bytes.push_back(static_cast<std::uint8_t>(v));
  for (int shift = 40; shift >= 0; shift -= 8)
    p.bytes.push_back(static_cast<std::uint8_t>(sclk_ticks >> shift));
  for (std::uint8_t b : payload) p.bytes.push_back(b);
  return p;
}

struct Recorder : TelemetrySink {
  struct Got {
    std::string stream;
    Sample sample;
  };
  std::vector<Got> samples;
  std::vector<DecodedImage> images;
  std::vector<std::pair<RejectCause, std::string>> rejects;
  std::size_t fits = 0;
  void on_sample(const StreamDef& s, const Sample& x) override { samples.push_back({s.name, x}); }
  void on_image(const DecodedImage& im) override { images.push_back(im); }
  void on_time_correlation(const TimeCorrelation&) override { ++fits; }
  void on_reject(RejectCause c, const std::string& what, std::int64_t) override {
    rejects.emplace_back(c, what);
  }
};

inline double f(const FieldValue& v) {
  return std::get<double>(v);
}
inline std::uint64_t u(const FieldValue& v) {
  return std::get<std::uint64_t>(v);
}
inline std::int64_t i(const FieldValue& v) {
  return std::get<std::int64_t>(v);
}

}  // namespace aosat::ingest::test
