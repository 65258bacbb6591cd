#include "aosat/ingest/receiver.hpp"

namespace aosat::ingest {

DecodeStats merge_stats(const DecodeStats& link, const DecodeStats& app) {
  DecodeStats s = link;
  s.packets_ok = app.packets_ok;
  s.packets_idle = app.packets_idle;
  s.samples_out = app.samples_out;
  s.images_out = app.images_out;
  for (std::size_t i = 0; i < kRejectCauseCount; ++i)
    s.rejected[i] = link.rejected[i] + app.rejected[i];
  return s;
}

Receiver::Receiver(LinkDecoderConfig link_config, TelemetryDictionary dictionary,
                   TelemetrySink& sink)
    : telemetry_(std::move(dictionary), sink),
      link_(link_config, [this](const SpacePacket& p) { telemetry_.on_packet(p); }) {}

void Receiver::finish() {
  link_.finish();
  telemetry_.finish();
}

}  // namespace aosat::ingest
