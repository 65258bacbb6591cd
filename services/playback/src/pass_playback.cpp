#include "aosat/playback/pass_playback.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "aosat/dds/health.hpp"
#include "aosat/dds/telemetry_bridge.hpp"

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
  std::vector<products::PassRecord> timeline;  // the range only, in order
  std::int64_t range_from = 0, range_to = 0;   // clock of the range's first and last record

  dds::TelemetryPublisher publisher;
  dds::Topic<aosat_topics_ReplayControl> control_topic;
  dds::Reader<aosat_topics_ReplayControl> control;
  dds::Topic<aosat_topics_ReplayStatus> status_topic;
  dds::Writer<aosat_topics_ReplayStatus> status_writer;
  dds::WaitSet waitset;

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
        waitset(n.participant()) {
    products::PassReader reader(product, dictionary.streams());
    source_pass = reader.info().pass_id;
    streams = reader.streams();
    for (std::size_t s = 0; s < streams.size(); ++s) samples.push_back(reader.samples(s));
    images = reader.images();
    fit = reader.time_correlation();
    stats = reader.stats();
    auto all = products::PassReader::timeline(samples, images, opt.order);
    for (const auto& r : all) {
      if (opt.from_ns && r.t_ns < *opt.from_ns) continue;
      if (opt.to_ns && r.t_ns > *opt.to_ns) continue;
      timeline.push_back(r);
    }
    if (!timeline.empty()) {
      range_from = timeline.front().t_ns;
      range_to = timeline.back().t_ns;
    }
    cursor_ns = range_from;
    waitset.attach_data(control, 1);
  }

  void publish(const products::PassRecord& r) {
    if (r.is_image()) {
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

  // First record at or after t (the range's end when none).
  std::size_t lower_bound(std::int64_t t) const {
    return static_cast<std::size_t>(
        std::lower_bound(timeline.begin(), timeline.end(), t,
                         [](const products::PassRecord& r, std::int64_t v) { return r.t_ns < v; }) -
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
                                   double speed) {
  aosat_topics_ReplayControl c{};
  c.pass_id = impl_->pass_id;
  c.command_id = impl_->next_id++;
  c.command = command;
  c.t_ns = t_ns;
  c.speed = speed;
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
