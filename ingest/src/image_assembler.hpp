// Private: reassembly of segmented IMAGE packets (ICD 4, CCSDS 133.0-B 4.1.3.4.2 sequence flags
// 01 first, 00 continuation, 10 last). Segments of one image are consecutive in the APID's
// sequence counts; a gap, a missing first segment, a size mismatch or a truncated pass discards
// the image, counted once.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "aosat/ingest/decode_stats.hpp"
#include "aosat/ingest/space_packet.hpp"
#include "aosat/ingest/telemetry.hpp"
#include "dictionary_impl.hpp"

namespace aosat::ingest {

class ImageAssembler {
 public:
  struct Reject {
    RejectCause cause;
    std::string what;
  };
  struct Result {
    std::vector<Reject> rejects;
    std::optional<DecodedImage> image;  // complete image (t_tai_ns left to the caller)
    std::uint64_t content_hash = 0;     // FNV-1a over every segment's data field, in order
    std::uint32_t segments = 0;
  };

  // data/size: the packet data field (secondary header included).
  Result push(const PacketDef& def, const SpacePacket& packet, const std::uint8_t* data,
              std::size_t size, std::uint64_t sclk, std::uint64_t segment_hash,
              const Provenance& from);
  // End of pass: images still being assembled are rejected (bad_length).
  std::vector<Reject> finish();

 private:
  enum class Mode : std::uint8_t { kIdle, kAssembling, kDiscarding };
  struct State {
    Mode mode = Mode::kIdle;
    DecodedImage image;
    std::uint32_t total_bytes = 0;
    std::uint16_t next_sequence = 0;
    std::uint32_t segments = 0;
    std::uint64_t hash = 0;
  };
  std::map<std::uint16_t, State> states_;
};

}  // namespace aosat::ingest
