// End-to-end round trip: PassEmulator -> LinkEncoder (CADUs) -> LinkDecoder -> TelemetryDecoder
// must give back exactly what the emulator generated (every sample, event and image; integers and
// images bit-exact, floats exact, counts per APID), and a second pass that re-dumps part of the
// first pass's playback must have every re-dump suppressed and counted as a duplicate.
#include <catch2/catch.hpp>
#include <map>
#include <set>
#include <tuple>

#include "aosat/emulator/pass_emulator.hpp"
#include "aosat/ingest/receiver.hpp"

using namespace aosat;
using ingest::RejectCause;

namespace {

struct Collector : ingest::TelemetrySink {
  std::map<std::pair<std::string, std::uint64_t>, std::vector<ingest::FieldValue>> samples;
  std::map<std::pair<std::string, std::uint64_t>, ingest::Sample> full;
  std::size_t sample_count = 0;
  std::vector<ingest::DecodedImage> images;
  std::vector<std::string> rejects;
  std::size_t fits = 0;
  void on_sample(const ingest::StreamDef& s, const ingest::Sample& x) override {
    ++sample_count;
    samples[{s.name, x.sclk_ticks}] = x.values;
    full[{s.name, x.sclk_ticks}] = x;
  }
  void on_image(const ingest::DecodedImage& im) override { images.push_back(im); }
  void on_time_correlation(const ingest::TimeCorrelation&) override { ++fits; }
  void on_reject(RejectCause c, const std::string& what, std::int64_t) override {
    rejects.push_back(std::string(ingest::reject_cause_name(c)) + ": " + what);
  }
};

emulator::PassConfig short_pass() {
  emulator::PassConfig c;
  c.seed = 7;
  // Short enough to stay fast under ASan, long enough for 4 TIMECORR points (0, 10, 20, 30 s).
  c.duration_s = 31.0;
  c.recorded_s = 20.0;
  c.playback_age_s = 10.0;
  c.spin_cmd_at_s = 4.0;  // inside both the recording and the real-time window
  c.image_rate_hz = 0.5;
  c.raw_image_every = 4;
  c.grains = 40;
  c.pass_interval_s = 100.0;
  return c;
}

bool same(const emulator::TruthValue& a, const ingest::FieldValue& b) {
  if (a.index() != b.index()) return false;
  return std::visit(
      [&](auto x) {
        using T = decltype(x);
        return std::get<T>(b) == x;
      },
      a);
}

struct Decoded {
  Collector sink;
  ingest::DecodeStats stats;
  std::map<std::uint16_t, std::uint64_t> per_apid;
  ingest::TimeCorrelation fit;
  std::vector<ingest::DuplicateKey> keys;
};

void decode(const std::vector<std::uint8_t>& bytes, Decoded& out,
            const std::vector<ingest::DuplicateKey>& seed_keys = {}) {
  ingest::Receiver rx({}, ingest::TelemetryDictionary::embedded_default(), out.sink);
  for (const auto& k : seed_keys) rx.telemetry().duplicate_filter().seed(k);
  // Arbitrary chunk boundaries, as from a socket.
  for (std::size_t pos = 0; pos < bytes.size(); pos += 40000) {
    const std::size_t n = std::min<std::size_t>(40000, bytes.size() - pos);
    rx.push({bytes.data() + pos, n});
  }
  rx.finish();
  out.stats = rx.stats();
  out.per_apid = rx.telemetry().packets_per_apid();
  out.fit = rx.telemetry().time_correlation();
  out.keys = rx.telemetry().duplicate_filter().keys();
}

std::uint64_t expected_duplicates(const emulator::PassTruth& t) {
  std::uint64_t n = t.images_redumped;
  for (const auto& p : t.packets)
    if (p.redump && p.apid != 0x060) ++n;
  return n;
}

}  // namespace

TEST_CASE("an emulated pass decodes to exactly what the emulator generated", "[round_trip]") {
  emulator::PassEmulator emu(short_pass());
  const std::vector<std::uint8_t> bytes = emu.run_to_bytes();
  const emulator::PassTruth& truth = emu.truth();
  REQUIRE(emu.done());
  REQUIRE(bytes.size() == truth.cadus * 1279);
  REQUIRE(truth.packets_left_in_store == 0);  // the whole store fitted in the pass

  Decoded d;
  decode(bytes, d);
  INFO((d.sink.rejects.empty() ? std::string("no rejects") : d.sink.rejects.front()));

  // Nothing lost on a clean link; the only rejections are the recorded copies of real-time events.
  CHECK(d.stats.rejects(RejectCause::kCrc) == 0);
  CHECK(d.stats.rejects(RejectCause::kRsUncorrectable) == 0);
  CHECK(d.stats.rejects(RejectCause::kBadLength) == 0);
  CHECK(d.stats.rejects(RejectCause::kBadField) == 0);
  CHECK(d.stats.rejects(RejectCause::kUnknownApid) == 0);
  CHECK(d.stats.rejects(RejectCause::kFrameGap) == 0);
  CHECK(d.stats.rejects(RejectCause::kDuplicate) == expected_duplicates(truth));
  CHECK(expected_duplicates(truth) > 0);

  // Every sample, exact.
  std::size_t expected_samples = 0;
  std::size_t mismatches = 0;
  for (const auto& s : truth.samples) {
    if (s.redump) continue;
    ++expected_samples;
    auto it = d.sink.samples.find({s.stream, s.sclk_ticks});
    if (it == d.sink.samples.end()) {
      ++mismatches;
      UNSCOPED_INFO("missing " << s.stream << " sclk " << s.sclk_ticks);
      continue;
    }
    bool ok = it->second.size() == s.values.size();
    for (std::size_t i = 0; ok && i < s.values.size(); ++i) ok = same(s.values[i], it->second[i]);
    if (!ok) {
      ++mismatches;
      UNSCOPED_INFO("values differ: " << s.stream << " sclk " << s.sclk_ticks);
    }
    const auto& full = d.sink.full.at({s.stream, s.sclk_ticks});
    if (full.from.vc != s.vc) ++mismatches;
  }
  CHECK(mismatches == 0);
  CHECK(d.sink.sample_count == expected_samples);
  CHECK(d.stats.samples_out == expected_samples);

  // Every image, bit-exact, with its header.
  REQUIRE(d.sink.images.size() == truth.images.size());
  std::map<std::uint32_t, const ingest::DecodedImage*> by_no;
  for (const auto& im : d.sink.images) by_no[im.image_no] = &im;
  std::set<int> encodings;
  for (const auto& ti : truth.images) {
    REQUIRE(by_no.count(ti.image_no));
    const auto& im = *by_no[ti.image_no];
    CHECK(im.bytes == ti.bytes);
    CHECK(im.camera == ti.camera);
    CHECK(im.encoding == ti.encoding);
    CHECK(im.illumination == ti.illumination);
    CHECK(im.exposure_us == ti.exposure_us);
    CHECK(im.width == ti.width);
    CHECK(im.height == ti.height);
    CHECK(im.sclk_ticks == ti.sclk_ticks);
    CHECK(im.from.vc == 1);
    encodings.insert(ti.encoding);
  }
  CHECK(encodings == std::set<int>{0, 1, 2});

  // Counts per APID: everything queued but the duplicates.
  std::map<std::uint16_t, std::uint64_t> expected;
  for (const auto& p : truth.packets)
    if (!p.redump) ++expected[p.apid];
  CHECK(d.per_apid == expected);
  CHECK(expected.size() == 9);

  // Time correlation: the fit maps SCLK to the true TAI within the 2^-16 s SCLK quantisation.
  REQUIRE(d.fit.segments.size() == 1);
  // 4 points over 30 s, each with up to 15 us of SCLK quantisation: drift known to ~1 ppm.
  CHECK(d.fit.segments[0].rate == Approx(1.0 / (1.0 + 20e-6)).epsilon(1e-6));
  for (const auto& s : truth.samples) {
    if (s.stream != "IMU_A") continue;
    CHECK(std::abs(d.fit.to_tai_ns(s.sclk_ticks) - s.t_tai_ns) < 40000);
  }
}

TEST_CASE("a second pass re-dumping the first pass's playback is suppressed as duplicates",
          "[round_trip][duplicate]") {
  emulator::PassConfig c1 = short_pass();
  emulator::PassEmulator pass1(c1);
  const auto bytes1 = pass1.run_to_bytes();
  Decoded d1;
  decode(bytes1, d1);

  emulator::PassConfig c2 = c1;
  c2.pass_number = 2;
  c2.redump_fraction = 0.5;
  emulator::PassEmulator pass2(c2);
  const auto bytes2 = pass2.run_to_bytes();
  const auto& t2 = pass2.truth();
  REQUIRE(t2.packets_redumped > 100);
  REQUIRE(t2.images_redumped > 0);

  // The archive of pass 1 seeds the filter of a fresh decoder for pass 2.
  Decoded d2;
  decode(bytes2, d2, d1.keys);
  CHECK(d2.stats.rejects(RejectCause::kDuplicate) == expected_duplicates(t2));
  CHECK(d2.sink.images.empty());
  // What gets through is the new real-time data of pass 2 only.
  for (const auto& [key, values] : d2.sink.samples) {
    CHECK((key.first == "HK" || key.first == "TIMECORR"));
  }
  std::size_t new_samples = 0;
  for (const auto& s : t2.samples) new_samples += s.redump ? 0 : 1;
  CHECK(d2.sink.sample_count == new_samples);

  // Without the seeded state the re-dumps would decode again: the filter is what stops them.
  Decoded fresh;
  decode(bytes2, fresh);
  CHECK(fresh.sink.images.size() == t2.images_redumped);
  CHECK(fresh.stats.rejects(RejectCause::kDuplicate) == 0);
}

TEST_CASE("a clock jump in the pass splits the time correlation; each side maps to true TAI",
          "[round_trip][time]") {
  emulator::PassConfig c = short_pass();
  c.clock_jump = true;
  c.clock_jump_at_s = 15.0;  // between the TIMECORR points at 10 s and 20 s
  c.clock_jump_s = 0.5;
  c.recorded_s = 30.0;  // recorded over [0, 30] s: samples on both sides of the jump
  c.playback_age_s = 0.0;
  emulator::PassEmulator emu(c);
  const auto bytes = emu.run_to_bytes();
  Decoded d;
  decode(bytes, d);
  REQUIRE(d.fit.segments.size() == 2);
  CHECK(d.fit.segments[0].points == 2);
  CHECK(d.fit.segments[1].points == 2);
  // Samples on either side of the gap between the two segments' points map within the SCLK
  // quantisation; inside the gap (10 s .. 20 s) the jump time is unknown to the ground.
  const auto& clk = emu.truth().clock;
  std::size_t checked = 0;
  for (const auto& s : emu.truth().samples) {
    if (s.stream != "IMU_A") continue;
    const double t_s = double(s.t_tai_ns - clk.pass_start_tai_ns) * 1e-9;
    if (t_s > 10.0 && t_s < 20.0) continue;
    CHECK(std::abs(d.fit.to_tai_ns(s.sclk_ticks) - s.t_tai_ns) < 60000);
    ++checked;
  }
  CHECK(checked > 1000);
}
