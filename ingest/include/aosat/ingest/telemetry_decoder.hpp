// Receive chain, application layer: Space Packets -> samples, events, images, time correlation,
// by the telemetry dictionary (configs/telemetry_dictionary.toml), with duplicate suppression.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <unordered_set>
#include <vector>

#include "aosat/ingest/decode_stats.hpp"
#include "aosat/ingest/space_packet.hpp"
#include "aosat/ingest/telemetry.hpp"

namespace aosat::ingest {

// Parsed telemetry dictionary. Throws aosat::config::ConfigError (message names file, line and key)
// on bad input.
class TelemetryDictionary {
 public:
  static TelemetryDictionary load(const std::filesystem::path& toml_file);
  static TelemetryDictionary parse(const std::string& toml_text, const std::string& source_name);
  // The dictionary shipped in configs/ (compiled in, so tools run with embedded defaults).
  static TelemetryDictionary embedded_default();

  const std::vector<StreamDef>& streams() const;
  const StreamDef* find_stream(const std::string& name) const;
  // The stream of an APID (tag: the case of a tagged APID such as EVENT); null if not declared.
  const StreamDef* find_stream(std::uint16_t apid, std::optional<std::uint8_t> tag = {}) const;
  // First-segment header of the segmented IMAGE APID (camera ... total_bytes), for products.
  const StreamDef* image_header() const;
  bool knows_apid(std::uint16_t apid) const;
  // [time] table: TAI - UTC and the clock-jump detection of the time correlation fit.
  const TimeCorrelationSettings& time_settings() const;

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
  // One per rejection, with a human-readable context ("APID 0x020 seq 17: n=40 over max 16") and
  // the Earth reception time of the rejected packet's first frame (at the end of the pass: of the
  // last packet decoded), so every path that archives the rejection log gives it the same time.
  virtual void on_reject(RejectCause /*cause*/, const std::string& /*context*/,
                         std::int64_t /*t_ert_ns*/) {}
};

// Duplicate key of a packet (ICD 3: a re-dump has the same APID, same SCLK, same content).
struct DuplicateKey {
  std::uint16_t apid = 0;
  std::uint64_t sclk_ticks = 0;
  std::uint64_t content_hash = 0;  // DuplicateFilter::hash of the packet data field
  bool operator==(const DuplicateKey&) const = default;
};

struct DuplicateKeyHash {
  std::size_t operator()(const DuplicateKey& k) const noexcept {
    return static_cast<std::size_t>(k.content_hash ^ (k.sclk_ticks * 0x9E3779B97F4A7C15ull) ^
                                    (std::uint64_t{k.apid} << 48));
  }
};

// Remembers every packet accepted so far. Its state can be saved (keys()) and preloaded (seed())
// from what an archive already holds, so data dumped again in a later pass is suppressed.
class DuplicateFilter {
 public:
  // FNV-1a 64: written here, not std::hash, because the value is persisted across runs and builds
  // and std::hash is neither specified nor stable.
  static std::uint64_t hash(std::span<const std::uint8_t> bytes,
                            std::uint64_t seed = 0xcbf29ce484222325ull);
  void seed(const DuplicateKey& key) { keys_.insert(key); }
  bool contains(const DuplicateKey& key) const { return keys_.count(key) != 0; }
  // Returns false (and keeps the set) when the key was already known.
  bool insert(const DuplicateKey& key) { return keys_.insert(key).second; }
  std::vector<DuplicateKey> keys() const { return {keys_.begin(), keys_.end()}; }
  std::size_t size() const { return keys_.size(); }
  void clear() { keys_.clear(); }

 private:
  std::unordered_set<DuplicateKey, DuplicateKeyHash> keys_;
};

class TelemetryDecoder {
 public:
  TelemetryDecoder(TelemetryDictionary dictionary, TelemetrySink& sink);
  ~TelemetryDecoder();
  TelemetryDecoder(const TelemetryDecoder&) = delete;
  TelemetryDecoder& operator=(const TelemetryDecoder&) = delete;

  void on_packet(const SpacePacket& packet);
  void finish();  // end of pass: incomplete images are rejected (bad_length)

  // The fit in force (the final fit once the pass is decoded; products use it to recompute
  // t_tai_ns from sclk_ticks), and the points it was fitted to.
  const TimeCorrelation& time_correlation() const;
  const TimeCorrelationFitter& time_correlation_fitter() const;
  // Seeded by the caller with keys from an archive before decoding a later pass.
  DuplicateFilter& duplicate_filter();
  // Application-layer counters (packets_ok, samples_out, images_out, rejects by cause).
  const DecodeStats& stats() const;
  // Accepted packets per APID (an image counts each of its segments).
  const std::map<std::uint16_t, std::uint64_t>& packets_per_apid() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace aosat::ingest
