// Playback of a stored pass on DDS (`aosat replay`, docs/dds.md "Playback"): the samples, images,
// time correlation and decode statistics of a pass product (read with products::PassReader) are
// republished on the topics and QoS classes the ingest daemon uses, with SampleMeta.replay set
// and a pass id of the playback's own, paced at a multiple of the pass's own clock (generation
// TAI or arrival ERT) or as fast as the readers take them. Pause, resume, seek, step and speed
// come in on aosat_gs_REPLAY_CONTROL (keyed by the playback's pass id); the cursor goes out on
// aosat_gs_REPLAY_STATUS. Named "playback" to keep it apart from the DEM twin replay
// (services/replay).
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include "aosat/dds/qos_config.hpp"
#include "aosat/dds/topics.hpp"
#include "aosat/ingest/telemetry_decoder.hpp"
#include "aosat/products/pass_reader.hpp"

namespace aosat::playback {

// Pass time -> wall-clock deadline at a speed: t is due at wall0 + (t - pass0) / speed. Every
// change (pause, resume, seek, new speed) re-anchors at the current pass time, so the clock never
// jumps. Speed 0 is "as fast as possible": everything is due at once.
class Pacer {
 public:
  using Clock = std::chrono::steady_clock;
  Pacer(double speed, std::int64_t start_ns, Clock::time_point now);
  Clock::time_point due(std::int64_t t_ns) const;
  std::int64_t pass_time(Clock::time_point now) const;  // frozen while paused
  void pause(Clock::time_point now);
  void resume(Clock::time_point now);
  void seek(std::int64_t t_ns, Clock::time_point now);
  void set_speed(double speed, Clock::time_point now);
  bool paused() const { return paused_; }
  double speed() const { return speed_; }

 private:
  double speed_;
  std::int64_t pass0_ns_;
  Clock::time_point wall0_;
  bool paused_ = false;
};

struct Options {
  products::PassOrder order = products::PassOrder::kGeneration;
  std::optional<std::int64_t> from_ns, to_ns;  // range on the order's clock, inclusive
  double speed = 1.0;                          // x the pass's clock; 0 = as fast as possible
  bool step = false;  // start paused; each PLAYBACK_STEP delivers one record
  bool loop = false;  // play the range again until stopped
  std::uint32_t pass_id = 0;
  // Replay the results later stages stored in the product too (/reconstruct, /twin, /anomalies)
  // on SpinState, BedProfile, GrainTrack, PassReconstruction, TwinObservable, TwinRunStatus and
  // Anomaly, each at the TAI instant it describes (docs/console.md "Replay").
  bool results = true;
  std::chrono::milliseconds status_period{200};
  // At the end of the range: wait this long at most for readers to acknowledge everything.
  std::chrono::milliseconds ack_timeout{30000};
};

// The default pass id of a playback of a product: FNV-1a of its pass_id attribute with the top
// bit set. The ingest daemon's ids (configs/ingestd.toml) stay below 2^31, so a playback never
// takes the id of a live pass unless told to.
std::uint32_t default_pass_id(const std::string& source_pass);

struct Result {
  std::uint64_t delivered = 0;       // records published, over all rounds
  std::uint32_t rounds = 0;          // complete passes over the range
  bool stopped = false;              // by the stop flag or PLAYBACK_STOP before the end
  bool acknowledged = true;          // every reader acknowledged everything at the end
  std::uint64_t write_timeouts = 0;  // writes a full reader refused for max_blocking_ms (lost)
};

class PassPlayback {
 public:
  // Reads the whole product (ProductError naming it when it cannot) and creates the writers and
  // the control reader. The dictionary must outlive the playback.
  PassPlayback(const dds::Node& node, const ingest::TelemetryDictionary& dictionary,
               const std::filesystem::path& product, const Options& options);
  ~PassPlayback();
  PassPlayback(const PassPlayback&) = delete;
  PassPlayback& operator=(const PassPlayback&) = delete;

  std::size_t records() const;    // samples, images and stored results in the range
  std::int64_t first_ns() const;  // clock of the first and last record in range (0 if none)
  std::int64_t last_ns() const;
  const std::string& source_pass() const;
  std::uint32_t pass_id() const;

  // Plays until the range is done (with loop: until stopped), PLAYBACK_STOP, or stop is set
  // (from a signal handler: only an atomic is touched there).
  Result run(const std::atomic<bool>& stop);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The other end of the control topic, for a console or a test: sends commands to the playback
// of one pass id and keeps its latest status.
class PlaybackRemote {
 public:
  PlaybackRemote(const dds::Node& node, std::uint32_t pass_id);
  ~PlaybackRemote();
  // Returns the command id sent (status().last_command_id equals it once applied).
  // PLAYBACK_RANGE: t_ns is the range's start and to_ns its end.
  std::uint64_t send(aosat_topics_PlaybackCommand command, std::int64_t t_ns = 0,
                     double speed = 0.0, std::int64_t to_ns = 0);
  // Takes status updates for up to timeout; the latest one, if any has arrived.
  std::optional<aosat_topics_ReplayStatus> poll_status(std::chrono::milliseconds timeout);
  // Polls until pred(status) holds or timeout; the status that satisfied it.
  template <class Pred>
  std::optional<aosat_topics_ReplayStatus> wait_for(Pred pred, std::chrono::milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      auto s = poll_status(std::chrono::milliseconds(20));
      if (s && pred(*s)) return s;
    }
    return std::nullopt;
  }
  bool playback_matched() const;  // the control topic has a matched reader

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace aosat::playback
