// Decoded telemetry <-> DDS topics. The publisher is an ingest::TelemetrySink that writes every
// decoded sample, image and time-correlation fit on its typed topic (aosat/dds/topics.hpp); the
// subscriber reads those topics and hands back exactly the ingest::Sample / DecodedImage that was
// published (raw values restored: integers exact, f32 exact, scaled integers re-quantised), so
// the archiver writes the same product the in-process chain would. Fields are matched by the
// names of the telemetry dictionary (configs/telemetry_dictionary.toml) once, at construction:
// a dictionary that lacks a field a topic needs is a ConfigError naming stream and field.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "aosat/dds/qos_config.hpp"
#include "aosat/dds/topics.hpp"
#include "aosat/ingest/decode_stats.hpp"
#include "aosat/ingest/telemetry.hpp"
#include "aosat/ingest/telemetry_decoder.hpp"

namespace aosat::dds {

// Identity of one sample within a pass (SampleMeta in the IDL): (stream, sequence count, SCLK).
struct SampleId {
  std::string stream;
  std::uint16_t sequence_count = 0;
  std::uint64_t sclk_ticks = 0;
  auto operator<=>(const SampleId&) const = default;
};

void to_dds(const ingest::DecodeStats& stats, aosat_topics_DecodeStats& out);
ingest::DecodeStats from_dds(const aosat_topics_DecodeStats& in);

class TelemetryPublisher final : public ingest::TelemetrySink {
 public:
  // replay: set on everything published (SampleMeta.replay, TimeCorrelation.replay,
  // DecodeStats.replay); true only for `aosat replay` (services/playback), false for live data.
  TelemetryPublisher(const Node& node, const ingest::TelemetryDictionary& dictionary,
                     std::uint32_t pass_id, bool replay = false);
  ~TelemetryPublisher() override;

  void on_sample(const ingest::StreamDef& stream, const ingest::Sample& sample) override;
  void on_image(const ingest::DecodedImage& image) override;
  void on_time_correlation(const ingest::TimeCorrelation& fit) override;
  // Each rejection goes out on the Rejection topic (the log of the product), numbered from 0.
  void on_reject(ingest::RejectCause cause, const std::string& context,
                 std::int64_t t_ert_ns) override;

  void publish_stats(const ingest::DecodeStats& stats, bool pass_complete, std::uint32_t restarts);

  // Waits until every matched reliable reader acknowledged everything written so far (all
  // writers), up to timeout in total; false when some reader had not acknowledged in time.
  bool wait_for_acks(std::chrono::nanoseconds timeout) const;

  // Called each time a write timed out (a matched reliable reader did not acknowledge within the
  // topic's max_blocking_ms: a restarted archiver catching up on the pass, say): true writes it
  // again, false drops it (counted in write_timeouts). Without a handler it is dropped. A daemon
  // whose readers must get every sample retries (aosat-ingestd: its raw archive already holds
  // the bytes, and the link is read by another thread meanwhile).
  void set_stall_handler(std::function<bool()> retry);
  std::uint64_t write_stalls() const;  // timed-out writes, retried or not

  std::uint64_t samples_published() const { return samples_; }
  std::uint64_t images_published() const { return images_; }
  std::uint64_t write_timeouts() const { return timeouts_; }
  std::uint64_t unpublished_streams() const { return unknown_; }  // samples of streams w/o topic
  const std::string& last_reject() const { return last_reject_; }

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
  std::uint64_t samples_ = 0, images_ = 0, timeouts_ = 0, unknown_ = 0, rejections_ = 0;
  std::string last_reject_;
};

class TelemetrySubscriber {
 public:
  struct Handlers {
    std::function<void(const ingest::StreamDef&, const ingest::Sample&, std::uint32_t pass_id)>
        sample;
    std::function<void(const ingest::DecodedImage&, std::uint32_t pass_id)> image;
    std::function<void(const ingest::TimeCorrelation&, std::uint32_t pass_id)> time_correlation;
    std::function<void(const ingest::DecodeStats&, const aosat_topics_DecodeStats&)> stats;
    // One logged rejection (Rejection topic): index numbers them per ingest run.
    std::function<void(ingest::RejectCause cause, const std::string& context, std::int64_t t_ert_ns,
                       std::uint64_t index, std::uint32_t pass_id)>
        rejection;
    // Optional filter, asked before any handler above with the pass id and replay flag of what
    // arrived: false drops it (an archiver keeps one pass, live or replayed, never a mix).
    std::function<bool(std::uint32_t pass_id, bool replay)> accept;
  };
  // qos_class: "" = each topic's own class (science: the whole pass so far for a late joiner);
  // "live" for a display.
  TelemetrySubscriber(const Node& node, const ingest::TelemetryDictionary& dictionary,
                      const std::string& qos_class = "");
  ~TelemetrySubscriber();

  // Waits up to timeout for data on any topic, then takes everything available and calls the
  // handlers. Returns the number of samples handled.
  std::size_t poll(const Handlers& handlers, std::chrono::milliseconds timeout);

  // Inside a sample or image handler: when the writer published it (DDS source timestamp, UTC
  // ns since 1970), so a display can measure publication-to-screen latency.
  std::int64_t source_timestamp_ns() const;

  // Samples lost by the readers (as Cyclone counts them), summed over topics.
  std::uint64_t samples_lost() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace aosat::dds
