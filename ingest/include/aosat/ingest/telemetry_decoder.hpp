// Receive chain, application layer: Space Packets -> samples, events, images, time correlation,
// by the telemetry dictionary (configs/telemetry_dictionary.toml), with duplicate suppression.
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "aosat/ingest/decode_stats.hpp"
#include "aosat/ingest/space_packet.hpp"
#include "aosat/ingest/telemetry.hpp"

namespace aosat::ingest {

// Parsed telemetry dictionary. Throws aosat::config::ConfigError (message names file, line and key) on bad input.
class TelemetryDictionary {
 public:
  static TelemetryDictionary load(const std::filesystem::path& toml_file);
  static TelemetryDictionary parse(const std::string& toml_text, const std::string& source_name);
  // The dictionary shipped in configs/ (compiled in, so tools run with embedded defaults).
  static TelemetryDictionary embedded_default();

  const std::vector<StreamDef>& streams() const;
  const StreamDef* find_stream(const std::string& name) const;

  struct Impl;
  std::shared_ptr<const Impl> impl;  // shared, immutable
};

// Receives decoded products, in arrival order. Default implementations ignore.
class TelemetrySink {
 public:
  virtual ~TelemetrySink() = default;
  virtual void on_sample(const StreamDef& /*stream*/, const Sample& /*sample*/) {}
  virtual void on_image(const DecodedImage& /*image*/) {}
  // Called whenever the fit changes (a TIMECORR point arrived).
  virtual void on_time_correlation(const TimeCorrelation& /*fit*/) {}
  // One per rejection, with a human-readable context ("APID 0x020 seq 17: n=40 over max 16").
  virtual void on_reject(RejectCause /*cause*/, const std::string& /*context*/) {}
};

class TelemetryDecoder {
 public:
  TelemetryDecoder(TelemetryDictionary dictionary, TelemetrySink& sink);
  ~TelemetryDecoder();
  TelemetryDecoder(const TelemetryDecoder&) = delete;
  TelemetryDecoder& operator=(const TelemetryDecoder&) = delete;

  void on_packet(const SpacePacket& packet);
  void finish();  // end of pass: incomplete images are rejected (bad_length)

  const TimeCorrelation& time_correlation() const;
  // Application-layer counters (packets_ok, samples_out, images_out, rejects by cause).
  const DecodeStats& stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace aosat::ingest
