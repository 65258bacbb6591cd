// Convenience front of the whole receive chain for a byte stream: LinkDecoder (CADUs -> Space
// Packets) feeding TelemetryDecoder (packets -> samples, images, time correlation), with the two
// stages' DecodeStats merged into one.
#pragma once

#include <cstdint>
#include <span>

#include "aosat/ingest/decode_stats.hpp"
#include "aosat/ingest/link_decoder.hpp"
#include "aosat/ingest/telemetry_decoder.hpp"

namespace aosat::ingest {

// Link-layer counters from `link`, packet/application counters (packets_ok, packets_idle,
// samples_out, images_out) from `app`, rejections summed by cause.
DecodeStats merge_stats(const DecodeStats& link, const DecodeStats& app);

class Receiver {
 public:
  Receiver(LinkDecoderConfig link_config, TelemetryDictionary dictionary, TelemetrySink& sink);
  Receiver(const Receiver&) = delete;
  Receiver& operator=(const Receiver&) = delete;

  void push(std::span<const std::uint8_t> bytes) { link_.push(bytes); }
  // End of stream: flushes the link layer, then the application layer (incomplete images).
  void finish();

  DecodeStats stats() const { return merge_stats(link_.stats(), telemetry_.stats()); }
  TelemetryDecoder& telemetry() { return telemetry_; }
  const TelemetryDecoder& telemetry() const { return telemetry_; }
  const LinkDecoder& link() const { return link_; }

 private:
  TelemetryDecoder telemetry_;  // declared first: the link decoder's sink refers to it
  LinkDecoder link_;
};

}  // namespace aosat::ingest
