// Helpers shared by the link-layer tests: space packets built from the ICD (section 3) and
// streams of CADUs from the independent emulator encoder.
#pragma once

#include <cstdint>
#include <map>
#include <random>
#include <vector>

#include "aosat/emulator/link_encoder.hpp"
#include "aosat/ingest/link_decoder.hpp"

namespace aosat::test {

// Telemetry packet: version 000, type 0, secondary header flag 1, unsegmented, SCLK secondary
// header, then payload bytes from the seeded generator; total = 6 + 6 + payload_bytes.
inline std::vector<std::uint8_t> make_packet(std::uint16_t apid, std::uint16_t seq,
                                             std::size_t payload_bytes, std::mt19937& rng) {
  const std::size_t data_field = 6 + payload_bytes;
  std::vector<std::uint8_t> p(6 + data_field);
  p[0] = static_cast<std::uint8_t>(0x08 | ((apid >> 8) & 0x07));
  p[1] = static_cast<std::uint8_t>(apid & 0xFF);
  p[2] = static_cast<std::uint8_t>(0xC0 | ((seq >> 8) & 0x3F));
  p[3] = static_cast<std::uint8_t>(seq & 0xFF);
  p[4] = static_cast<std::uint8_t>((data_field - 1) >> 8);
  p[5] = static_cast<std::uint8_t>((data_field - 1) & 0xFF);
  std::uniform_int_distribution<int> byte(0, 255);
  for (std::size_t i = 6; i < p.size(); ++i) p[i] = static_cast<std::uint8_t>(byte(rng));
  return p;
}

// A pass: packets of random sizes queued on VCs 0, 1 and 2, frames emitted with the VCs taking
// turns at random and idle frames (VC 7) in between, until every queue is empty.
struct Pass {
  std::vector<std::uint8_t> cadus;
  std::vector<std::uint8_t> frame_vc;                             // VC of each CADU, in order
  std::map<int, std::vector<std::vector<std::uint8_t>>> packets;  // per VC, in queue order
  std::size_t frame_count() const { return frame_vc.size(); }
};

inline Pass make_pass(std::uint32_t seed, std::size_t packets_per_vc, std::size_t max_payload,
                      double idle_frame_share = 0.1) {
  std::mt19937 rng(seed);
  Pass pass;
  emulator::LinkEncoder enc;
  std::uniform_int_distribution<std::size_t> size(1, max_payload);
  const std::uint8_t vcs[3] = {0, 1, 2};
  for (std::uint8_t vc : vcs) {
    for (std::size_t i = 0; i < packets_per_vc; ++i) {
      auto p = make_packet(static_cast<std::uint16_t>(0x010 + vc), static_cast<std::uint16_t>(i),
                           size(rng), rng);
      enc.queue_packet(vc, p);
      pass.packets[vc].push_back(std::move(p));
    }
  }
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::uniform_int_distribution<int> pick(0, 2);
  for (;;) {
    if (u(rng) < idle_frame_share) {
      enc.emit_frame(7, pass.cadus);
      pass.frame_vc.push_back(7);
      continue;
    }
    bool any = false;
    for (std::uint8_t vc : vcs) any = any || enc.pending_bytes(vc) > 0;
    if (!any) break;
    std::uint8_t vc = vcs[pick(rng)];
    while (enc.pending_bytes(vc) == 0) vc = vcs[pick(rng)];
    enc.emit_frame(vc, pass.cadus);
    pass.frame_vc.push_back(vc);
  }
  return pass;
}

// Decodes a stream pushed in chunks of random sizes; collects non-idle packets per VC.
struct Decoded {
  std::map<int, std::vector<ingest::SpacePacket>> packets;
  std::size_t idle_packets = 0;
  ingest::DecodeStats stats;
};

inline Decoded decode(const std::vector<std::uint8_t>& stream, std::uint32_t chunk_seed = 7,
                      ingest::LinkDecoderConfig cfg = {}) {
  Decoded out;
  ingest::LinkDecoder dec(cfg, [&](const ingest::SpacePacket& p) {
    if (p.apid() == ingest::kIdleApid) {
      ++out.idle_packets;
    } else {
      out.packets[p.vc].push_back(p);
    }
  });
  std::mt19937 rng(chunk_seed);
  std::uniform_int_distribution<std::size_t> chunk(1, 3000);
  for (std::size_t i = 0; i < stream.size();) {
    const std::size_t n = std::min(chunk(rng), stream.size() - i);
    dec.push(std::span<const std::uint8_t>(stream.data() + i, n));
    i += n;
  }
  dec.finish();
  out.stats = dec.stats();
  return out;
}

// True when every decoded packet of the VC equals a sent one, in sending order (a subsequence):
// nothing damaged, invented or reordered was passed on.
inline bool is_exact_subsequence(const std::vector<ingest::SpacePacket>& got,
                                 const std::vector<std::vector<std::uint8_t>>& sent) {
  std::size_t j = 0;
  for (const auto& p : got) {
    while (j < sent.size() && sent[j] != p.bytes) ++j;
    if (j == sent.size()) return false;
    ++j;
  }
  return true;
}

}  // namespace aosat::test
