#include "aosat/playback/pass_playback.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <iterator>
#include <vector>

#include "aosat/dds/anomaly_bridge.hpp"
#include "aosat/dds/health.hpp"
#include "aosat/dds/reconstruct_bridge.hpp"
#include "aosat/dds/telemetry_bridge.hpp"
#include "stored_results.hpp"

namespace aosat::playback {

using Clock = std::chrono::steady_clock;

// ---- Pacer ---------------------------------------------------------------------------------

Pacer::Pacer(double speed, std::int64_t start_ns, Clock::time_point now)
    : speed_(speed), pass0_ns_(start_ns), wall0_(now) {}

Clock::time_point Pacer::due(std::int64_t t_ns) const {
  if (speed_ <= 0.0) return Clock::time_point::min();
  const double wall_ns = static_cast<double>(t_ns - pass0_ns_) / speed_;
  return wall0_ + std::chrono::nanoseconds(static_cast<std::int64_t>(std::llround(wall_ns)));
}

std::int64_t Pacer::pass_time(Clock::time_point now) const {
  if (paused_ || speed_ <= 0.0) return pass0_ns_;
  const auto dt = std::chrono::duration_cast<std::chrono::nanoseconds>(now - wall0_).count();
  return pass0_ns_ + static_cast<std::int64_t>(std::llround(static_cast<double>(dt) * speed_));
}

void Pacer::pause(Clock::time_point now) {
  if (paused_) return;
  pass0_ns_ = pass_time(now);
  paused_ = true;
}

void Pacer::resume(Clock::time_point now) {
  if (!paused_) return;
  paused_ = false;
  wall0_ = now;
}

void Pacer::seek(std::int64_t t_ns, Clock::time_point now) {
  pass0_ns_ = t_ns;
  wall0_ = now;
}

void Pacer::set_speed(double speed, Clock::time_point now) {
  pass0_ns_ = pass_time(now);
  wall0_ = now;
  speed_ = speed;
}

std::uint32_t default_pass_id(const std::string& source_pass) {
  std::uint32_t h = 2166136261u;  // FNV-1a, 32 bit (as ingest's duplicate filter uses FNV-1a)
  for (unsigned char c : source_pass) {
    h ^= c;
    h *= 16777619u;
  }
  return 0x80000000u | (h & 0x7FFFFFFFu);
}

namespace {

template <std::size_t N>
void copy_bounded(char (&dst)[N], const std::string& src) {
  const std::size_t n = std::min(N - 1, src.size());
  std::memcpy(dst, src.data(), n);
  dst[n] = '\0';
}

// One entry of the playback's timeline: a stored sample (stream >= 0), an image or a stored
// result of a later stage, at t_ns on the playback's clock.
constexpr int kImage = -1;
constexpr int kResult = -2;
struct Record {
  std::int64_t t_ns = 0;
  int stream = kImage;
  std::size_t index = 0;  // row in the stream's samples, images, or StoredResults::events
};

// An IDL sequence pointing into vec (the writer copies it; nothing is freed).
template <class Seq, class Vec>
void borrow(Seq& seq, Vec& vec) {
  seq._buffer = vec.data();
  seq._length = seq._maximum = static_cast<std::uint32_t>(vec.size());
  seq._release = false;
}

}  // namespace

// ---- PassPlayback --------------------------------------------------------------------------

struct PassPlayback::Impl {
  const dds::Node& node;
  Options opt;
  std::string source_pass;
  std::vector<ingest::StreamDef> streams;
  std::vector<std::vector<ingest::Sample>> samples;
  std::vector<ingest::DecodedImage> images;
  ingest::TimeCorrelation fit;
  ingest::DecodeStats stats;
  StoredResults results;
  std::vector<Record> all;                    // the whole pass, in order
  std::vector<Record> timeline;               // the range only, in order
  std::int64_t range_from = 0, range_to = 0;  // clock of the range's first and last record

  dds::TelemetryPublisher publisher;
  dds::Topic<aosat_topics_ReplayControl> control_topic;
  dds::Reader<aosat_topics_ReplayControl> control;
  dds::Topic<aosat_topics_ReplayStatus> status_topic;
  dds::Writer<aosat_topics_ReplayStatus> status_writer;
  dds::WaitSet waitset;
  // The later stages' topics, as their daemons publish them (docs/dds.md).
  dds::Topic<aosat_topics_SpinState> spin_topic;
  dds::Writer<aosat_topics_SpinState> spin_writer;
  dds::Topic<aosat_topics_GrainTrack> track_topic;
  dds::Writer<aosat_topics_GrainTrack> track_writer;
  dds::Topic<aosat_topics_BedProfile> bed_topic;
  dds::Writer<aosat_topics_BedProfile> bed_writer;
  dds::Topic<aosat_topics_TwinObservable> observable_topic;
  dds::Writer<aosat_topics_TwinObservable> observable_writer;
  dds::Topic<aosat_topics_TwinRunStatus> twin_status_topic;
  dds::Writer<aosat_topics_TwinRunStatus> twin_status_writer;
  dds::Topic<aosat_topics_Anomaly> anomaly_topic;
  dds::Writer<aosat_topics_Anomaly> anomaly_writer;
  dds::ReconstructPublisher reconstruction;

  // Run state.
  std::size_t cursor = 0;  // next record to publish
  std::uint64_t delivered_round = 0, delivered_total = 0;
  std::uint32_t rounds = 0;
  std::uint64_t last_command_id = 0;
  aosat_topics_PlaybackState state = aosat_topics_PLAYBACK_PLAYING;
  std::int64_t cursor_ns = 0;

  Impl(const dds::Node& n, const ingest::TelemetryDictionary& dictionary,
       const std::filesystem::path& product, const Options& o)
      : node(n),
        opt(o),
        publisher(n, dictionary, o.pass_id, true),
        control_topic(n.topic<aosat_topics_ReplayControl>(dds::topic::kReplayControl)),
        control(n.reader(control_topic)),
        status_topic(n.topic<aosat_topics_ReplayStatus>(dds::topic::kReplayStatus)),
        status_writer(n.writer(status_topic)),
        waitset(n.participant()),
        spin_topic(n.topic<aosat_topics_SpinState>(dds::topic::kSpinState)),
        spin_writer(n.writer(spin_topic)),
        track_topic(n.topic<aosat_topics_GrainTrack>(dds::topic::kGrainTrack)),
        track_writer(n.writer(track_topic)),
        bed_topic(n.topic<aosat_topics_BedProfile>(dds::topic::kBedProfile)),
        bed_writer(n.writer(bed_topic)),
        observable_topic(n.topic<aosat_topics_TwinObservable>(dds::topic::kTwinObservable)),
        observable_writer(n.writer(observable_topic)),
        twin_status_topic(n.topic<aosat_topics_TwinRunStatus>(dds::topic::kTwinRunStatus)),
        twin_status_writer(n.writer(twin_status_topic)),
        anomaly_topic(n.topic<aosat_topics_Anomaly>(dds::topic::kAnomaly)),
        anomaly_writer(n.writer(anomaly_topic)),
        reconstruction(n) {
    products::PassReader reader(product, dictionary.streams());
    source_pass = reader.info().pass_id;
    streams = reader.streams();
    for (std::size_t s = 0; s < streams.size(); ++s) samples.push_back(reader.samples(s));
    images = reader.images();
    fit = reader.time_correlation();
    stats = reader.stats();
    std::vector<Record> telemetry;
    for (const auto& r : products::PassReader::timeline(samples, images, opt.order))
      telemetry.push_back({r.t_ns, r.stream, r.index});
    // The later stages' results at the TAI instants they describe; in arrival order too (their
    // daemons computed them from what had arrived, so no ERT of their own exists).
    if (opt.results) results = read_stored_results(product);
    std::vector<Record> derived;
    for (std::size_t i = 0; i < results.events.size(); ++i)
      derived.push_back({results.events[i].t_tai_ns, kResult, i});
    all.reserve(telemetry.size() + derived.size());
    // Telemetry first at equal times: a result never precedes the sample it was made from.
    std::merge(telemetry.begin(), telemetry.end(), derived.begin(), derived.end(),
               std::back_inserter(all),
               [](const Record& a, const Record& b) { return a.t_ns < b.t_ns; });
    select(opt.from_ns, opt.to_ns);
    waitset.attach_data(control, 1);
  }

  // The records of [from, to] (open ends: the whole pass) become the range played.
  void select(std::optional<std::int64_t> from, std::optional<std::int64_t> to) {
    timeline.clear();
    for (const auto& r : all) {
      if (from && r.t_ns < *from) continue;
      if (to && r.t_ns > *to) continue;
      timeline.push_back(r);
    }
    range_from = timeline.empty() ? 0 : timeline.front().t_ns;
    range_to = timeline.empty() ? 0 : timeline.back().t_ns;
    cursor = 0;
    delivered_round = 0;
    cursor_ns = range_from;
  }

  void publish_result(const ResultEvent& e) {
    switch (e.kind) {
      case ResultKind::kSpin: {
        spin_writer.write(
            dds::spin_state_of(*results.reconstruct->spin, e.index, opt.pass_id, true));
        break;
      }
      case ResultKind::kTrack: {
        TrackSample& t = results.tracks[e.index];
        aosat_topics_GrainTrack o{};
        o.camera = t.camera;
        o.track_id = t.track_id;
        o.pass_id = opt.pass_id;
        o.replay = true;
        o.diameter_m = NAN;  // as aosat-reconstructd: the tracker measures radii in pixels only
        borrow(o.points, t.points);
        track_writer.write(o);
        break;
      }
      case ResultKind::kBed: {
        BedSample& b = results.beds[e.index];
        aosat_topics_BedProfile o{};
        o.laser = b.laser;
        o.pass_id = opt.pass_id;
        o.replay = true;
        o.t_tai_ns = b.t_tai_ns;
        o.image_no = b.image_no;
        o.s0_m = b.s0_m;
        o.ds_m = b.ds_m;
        borrow(o.height_m, b.height_m);
        bed_writer.write(o);
        break;
      }
      case ResultKind::kObservable: {
        const ObservableSample& s = results.observables[e.index];
        aosat_topics_TwinObservable o{};
        dds::copy_bounded(o.name, s.name);
        o.pass_id = opt.pass_id;
        o.replay = true;
        o.t_tai_ns = s.t_tai_ns;
        o.observed = s.observed;
        o.twin = s.twin;
        o.sigma = s.sigma;
        dds::copy_bounded(o.unit, s.unit);
        observable_writer.write(o);
        break;
      }
      case ResultKind::kTwinRunEnd: {
        const TwinRunEnd& r = results.twin_runs[e.index];
        aosat_topics_TwinRunStatus o{};
        o.pass_id = opt.pass_id;
        o.experiment_id = r.experiment_id;
        dds::copy_bounded(o.pass_name, source_pass);
        dds::copy_bounded(o.run_name, r.run_name);
        dds::copy_bounded(o.preset, r.preset);
        o.ok = true;  // only finished runs are stored
        o.attempts = 1;
        o.observables = r.observables;
        o.chi2_per_dof = r.chi2_per_dof;
        o.rms_residual = r.rms_residual;
        o.wall_time_s = r.wall_time_s;
        dds::copy_bounded(o.message, r.message);
        o.t_utc_ns = dds::utc_now_ns();
        o.replay = true;
        twin_status_writer.write(o);
        break;
      }
      case ResultKind::kAnomaly: {
        aosat_topics_Anomaly o{};
        dds::to_dds(results.anomalies[e.index], opt.pass_id, source_pass, "aosat replay", false, o);
        o.replay = true;
        anomaly_writer.write(o);
        break;
      }
    }
  }

  // The whole reconstruction, as aosat-reconstructd publishes it at the pass end.
  void publish_reconstruction() {
    if (!results.reconstruct) return;
    dds::PassResult r;
    r.pass_id = opt.pass_id;
    r.replay = true;
    r.product_pass = source_pass;
    r.tables = *results.reconstruct;
    reconstruction.publish(r);
  }

  void publish(const Record& r) {
    if (r.stream == kResult) {
      publish_result(results.events[r.index]);
    } else if (r.stream == kImage) {
      publisher.on_image(images[r.index]);
    } else {
      publisher.on_sample(streams[static_cast<std::size_t>(r.stream)],
                          samples[static_cast<std::size_t>(r.stream)][r.index]);
    }
  }

  void publish_status(const Pacer& pacer) {
    aosat_topics_ReplayStatus s{};
    s.pass_id = opt.pass_id;
    copy_bounded(s.source_pass, source_pass);
    s.state = state;
    s.arrival_order = opt.order == products::PassOrder::kArrival;
    s.speed = pacer.speed();
    s.from_ns = range_from;
    s.to_ns = range_to;
    s.cursor_ns = cursor_ns;
    s.delivered = delivered_round;
    s.total = timeline.size();
    s.last_command_id = last_command_id;
    s.rounds = rounds;
    s.t_utc_ns = dds::utc_now_ns();
    status_writer.write(s);
  }

  // First record of the whole pass at or after t.
  std::size_t lower_bound_all(std::int64_t t) const {
    return static_cast<std::size_t>(
        std::lower_bound(all.begin(), all.end(), t,
                         [](const Record& r, std::int64_t v) { return r.t_ns < v; }) -
        all.begin());
  }

  // First record at or after t (the range's end when none).
  std::size_t lower_bound(std::int64_t t) const {
    return static_cast<std::size_t>(
        std::lower_bound(timeline.begin(), timeline.end(), t,
                         [](const Record& r, std::int64_t v) { return r.t_ns < v; }) -
        timeline.begin());
  }
};

PassPlayback::PassPlayback(const dds::Node& node, const ingest::TelemetryDictionary& dictionary,
                           const std::filesystem::path& product, const Options& options)
    : impl_(std::make_unique<Impl>(node, dictionary, product, options)) {}

PassPlayback::~PassPlayback() = default;

std::size_t PassPlayback::records() const {
  return impl_->timeline.size();
}
std::int64_t PassPlayback::first_ns() const {
  return impl_->range_from;
}
std::int64_t PassPlayback::last_ns() const {
  return impl_->range_to;
}
const std::string& PassPlayback::source_pass() const {
  return impl_->source_pass;
}
std::uint32_t PassPlayback::pass_id() const {
  return impl_->opt.pass_id;
}

Result PassPlayback::run(const std::atomic<bool>& stop) {
  Impl& m = *impl_;
  Result result;
  // The fit first: a reader recomputes TAI from SCLK with it (as the archiver's finish does).
  m.publisher.on_time_correlation(m.fit);
  m.publisher.publish_stats(m.stats, false, 0);
  Pacer pacer(m.opt.speed, m.range_from, Clock::now());
  if (m.opt.step) {
    pacer.pause(Clock::now());
    m.state = aosat_topics_PLAYBACK_PAUSED;
  }
  bool step_pending = false;
  bool stop_requested = false;
  auto last_status = Clock::now() - m.opt.status_period;
  bool status_dirty = true;

  const auto apply = [&](const aosat_topics_ReplayControl& c) {
    if (c.pass_id != m.opt.pass_id) return;  // another playback's command
    const auto now = Clock::now();
    switch (c.command) {
      case aosat_topics_PLAYBACK_PAUSE:
        pacer.pause(now);
        if (m.state == aosat_topics_PLAYBACK_PLAYING) m.state = aosat_topics_PLAYBACK_PAUSED;
        break;
      case aosat_topics_PLAYBACK_RESUME:
        if (m.state == aosat_topics_PLAYBACK_PAUSED) {
          // Resume from the record we stopped before, not from where the clock had drifted.
          if (m.cursor < m.timeline.size())
            pacer.seek(std::max(pacer.pass_time(now), m.cursor_ns), now);
          pacer.resume(now);
          m.state = aosat_topics_PLAYBACK_PLAYING;
        }
        break;
      case aosat_topics_PLAYBACK_SEEK: {
        const std::int64_t t = std::clamp<std::int64_t>(c.t_ns, m.range_from, m.range_to);
        m.cursor = m.lower_bound(t);
        m.cursor_ns = t;
        pacer.seek(t, now);
        if (m.state == aosat_topics_PLAYBACK_FINISHED) {
          m.state = aosat_topics_PLAYBACK_PAUSED;
          pacer.pause(now);
        }
        break;
      }
      case aosat_topics_PLAYBACK_SPEED:
        if (std::isfinite(c.speed) && c.speed >= 0.0) pacer.set_speed(c.speed, now);
        break;
      case aosat_topics_PLAYBACK_STEP:
        if (m.state != aosat_topics_PLAYBACK_FINISHED) {
          pacer.pause(now);
          m.state = aosat_topics_PLAYBACK_PAUSED;
          step_pending = true;
        }
        break;
      case aosat_topics_PLAYBACK_STOP:
        stop_requested = true;
        break;
      case aosat_topics_PLAYBACK_RANGE: {
        // Clamped to the pass; a range holding no record (or from > to) is refused: the status
        // keeps the range in force, so the sender sees it was not applied.
        if (c.t_ns > c.to_ns || m.all.empty()) break;
        const std::int64_t from = std::max(c.t_ns, m.all.front().t_ns);
        const std::int64_t to = std::min(c.to_ns, m.all.back().t_ns);
        if (from > to || m.lower_bound_all(from) == m.lower_bound_all(to + 1)) break;
        m.select(from, to);
        pacer.seek(m.range_from, now);
        if (m.state == aosat_topics_PLAYBACK_FINISHED) {
          m.state = aosat_topics_PLAYBACK_PAUSED;
          pacer.pause(now);
        }
        break;
      }
    }
    m.last_command_id = c.command_id;
    status_dirty = true;
  };

  while (!stop.load() && !stop_requested) {
    m.control.take_each(
        [&](const aosat_topics_ReplayControl& c, const dds_sample_info_t&) { apply(c); });
    const auto now = Clock::now();
    if (status_dirty || now - last_status >= m.opt.status_period) {
      if (m.state == aosat_topics_PLAYBACK_PLAYING && m.cursor < m.timeline.size())
        m.cursor_ns =
            std::max(m.cursor_ns, std::min(pacer.pass_time(now), m.timeline[m.cursor].t_ns));
      m.publish_status(pacer);
      last_status = now;
      status_dirty = false;
    }
    if (m.cursor >= m.timeline.size()) {
      if (m.state != aosat_topics_PLAYBACK_FINISHED && m.state != aosat_topics_PLAYBACK_PAUSED) {
        // End of the range: the pass is complete for its readers (the archiver finishes on it).
        m.publish_reconstruction();
        m.publisher.publish_stats(m.stats, true, 0);
        ++m.rounds;
        ++result.rounds;
        if (m.opt.loop) {
          m.cursor = 0;
          m.delivered_round = 0;
          m.cursor_ns = m.range_from;
          pacer.seek(m.range_from, Clock::now());
          status_dirty = true;
          continue;
        }
        m.state = aosat_topics_PLAYBACK_FINISHED;
        m.publish_status(pacer);
        break;
      }
      if (m.state == aosat_topics_PLAYBACK_PAUSED && !step_pending) {
        m.waitset.wait(std::chrono::milliseconds(50));
        continue;
      }
      step_pending = false;
      continue;
    }
    if (m.state == aosat_topics_PLAYBACK_PAUSED && !step_pending) {
      m.waitset.wait(std::chrono::milliseconds(50));
      continue;
    }
    const auto& rec = m.timeline[m.cursor];
    if (!step_pending) {
      const auto due = pacer.due(rec.t_ns);
      if (due > now) {
        // Sleep until due, woken early by a command; capped so the status keeps flowing.
        const auto wait = std::min<Clock::duration>(due - now, m.opt.status_period);
        m.waitset.wait(std::chrono::duration_cast<std::chrono::nanoseconds>(wait));
        continue;
      }
    }
    m.publish(rec);
    ++m.cursor;
    ++m.delivered_round;
    ++m.delivered_total;
    m.cursor_ns = rec.t_ns;
    if (step_pending) {
      step_pending = false;
      pacer.seek(rec.t_ns, Clock::now());
      status_dirty = true;
    }
  }
  result.delivered = m.delivered_total;
  result.write_timeouts = m.publisher.write_timeouts();
  result.stopped = stop.load() || stop_requested;
  if (result.stopped) {
    m.state = aosat_topics_PLAYBACK_STOPPED;
    m.publish_status(pacer);
  }
  // Reliable readers get everything before the writers go (their history goes with them); an
  // operator's Ctrl-C waits at most 2 s for that.
  const auto ack_timeout = result.stopped ? std::min<std::chrono::milliseconds>(
                                                m.opt.ack_timeout, std::chrono::seconds(2))
                                          : m.opt.ack_timeout;
  result.acknowledged = m.publisher.wait_for_acks(ack_timeout);
  const auto rest = std::chrono::milliseconds(500);
  result.acknowledged =
      result.acknowledged && m.spin_writer.wait_for_acks(rest) &&
      m.track_writer.wait_for_acks(rest) && m.bed_writer.wait_for_acks(rest) &&
      m.observable_writer.wait_for_acks(rest) && m.twin_status_writer.wait_for_acks(rest) &&
      m.anomaly_writer.wait_for_acks(rest) && m.reconstruction.wait_for_acks(rest);
  m.status_writer.wait_for_acks(std::chrono::milliseconds(500));
  return result;
}

// ---- PlaybackRemote ------------------------------------------------------------------------

struct PlaybackRemote::Impl {
  std::uint32_t pass_id;
  dds::Topic<aosat_topics_ReplayControl> control_topic;
  dds::Writer<aosat_topics_ReplayControl> control;
  dds::Topic<aosat_topics_ReplayStatus> status_topic;
  dds::Reader<aosat_topics_ReplayStatus> status;
  dds::WaitSet waitset;
  std::uint64_t next_id = 1;
  Impl(const dds::Node& n, std::uint32_t id)
      : pass_id(id),
        control_topic(n.topic<aosat_topics_ReplayControl>(dds::topic::kReplayControl)),
        control(n.writer(control_topic)),
        status_topic(n.topic<aosat_topics_ReplayStatus>(dds::topic::kReplayStatus)),
        status(n.reader(status_topic)),
        waitset(n.participant()) {
    waitset.attach_data(status, 1);
  }
};

PlaybackRemote::PlaybackRemote(const dds::Node& node, std::uint32_t pass_id)
    : impl_(std::make_unique<Impl>(node, pass_id)) {}

PlaybackRemote::~PlaybackRemote() = default;

std::uint64_t PlaybackRemote::send(aosat_topics_PlaybackCommand command, std::int64_t t_ns,
                                   double speed, std::int64_t to_ns) {
  aosat_topics_ReplayControl c{};
  c.pass_id = impl_->pass_id;
  c.command_id = impl_->next_id++;
  c.command = command;
  c.t_ns = t_ns;
  c.speed = speed;
  c.to_ns = to_ns;
  impl_->control.write(c);
  return c.command_id;
}

std::optional<aosat_topics_ReplayStatus> PlaybackRemote::poll_status(
    std::chrono::milliseconds timeout) {
  impl_->waitset.wait(timeout);
  std::optional<aosat_topics_ReplayStatus> latest;
  impl_->status.take_each([&](const aosat_topics_ReplayStatus& s, const dds_sample_info_t&) {
    if (s.pass_id == impl_->pass_id) latest = s;
  });
  return latest;
}

bool PlaybackRemote::playback_matched() const {
  dds_publication_matched_status_t st{};
  if (dds_get_publication_matched_status(impl_->control.handle(), &st) < 0) return false;
  return st.current_count > 0;
}

}  // namespace aosat::playback
