// Dictionary-driven decoding of each packet kind from hand-built hex fixtures (ICD 3-4), and one
// fixture per rejection cause, each followed by a good packet to show decoding goes on.
#include <catch2/catch.hpp>

#include "aosat/ingest/telemetry_decoder.hpp"
#include "app_fixtures.hpp"

using namespace aosat::ingest;
using namespace aosat::ingest::test;

namespace {
// APID 0x010 HK, seq 5, SCLK 0x00001000.8000: mode 2, experiment 258, 7.5 V, SoC 0.75,
// temps 20, -5.25, 1.5, 0, 100, 0.5 degC, spin 0.25 RPM, store 12.5 MB, 66051 packets, 7 errors.
const char* kHk =
    "0810 c005 0036 00001000 8000 02 0102 40f00000 3f400000 41a00000 c0a80000 3fc00000 00000000 "
    "42c80000 3f000000 3e800000 41480000 00010203 0007";
// APID 0x020 IMU_A, n = 2, period 10000 us; sample 0: gyro (0.5, -0.25, 0.125), accel (1, 2, -4),
// temp 2150 (21.50 degC); sample 1: gyro (0, 0, 1.5), accel (-1, 0.5, 8), temp -1234.
const char* kImu =
    "0820 c009 003c 00002000 0100 02 2710 3f000000 be800000 3e000000 3f800000 40000000 c0800000 "
    "0866 00000000 00000000 3fc00000 bf800000 3f000000 41000000 fb2e";
// APID 0x022 ADCS: q (0, 0, 0.6, 0.8), rate (0.02, -0.5, 0.25), status 1.
const char* kAdcs =
    "0822 c001 0022 00002000 0200 00000000 00000000 3f19999a 3f4ccccd 3ca3d70a bf000000 3e800000 "
    "01";
// APID 0x050 EVENT type 1 VIBRATOR: id 11, on, 40 Hz, 20.5 um.
const char* kVibrator = "0850 c003 0010 00003000 0000 01 0b 01 42200000 41a40000";
// APID 0x050 EVENT type 6 EXPERIMENT: start, id 513, kind 2.
const char* kExperiment = "0850 c004 000a 00003000 0001 06 01 0201 02";
// APID 0x070 TIMECORR: tai 850435200123456789 ns, SCLK 0x01E13380.4000.
const char* kTimecorr = "0870 c000 0013 01e13380 4000 0bcd5a4f07d8cd15 01e13380 4000";
// APID 0x030 PEN, n = 1: 12.5 mm, 2^-9 N, extending.
const char* kPen = "0830 c002 0011 00000010 0000 01 2710 41480000 3b000000 01";

struct Fixture {
  Recorder sink;
  TelemetryDecoder dec{TelemetryDictionary::embedded_default(), sink};
};
}  // namespace

TEST_CASE("a plain record (HK) decodes to its exact raw values", "[decoder]") {
  Fixture fx;
  fx.dec.on_packet(packet(kHk, 0));
  REQUIRE(fx.sink.samples.size() == 1);
  const auto& s = fx.sink.samples[0];
  CHECK(s.stream == "HK");
  CHECK(s.sample.sclk_ticks == ((0x1000ull << 16) | 0x8000));
  CHECK(s.sample.from.vc == 0);
  CHECK_FALSE(s.sample.from.playback);
  CHECK(s.sample.from.sequence_count == 5);
  const auto& v = s.sample.values;
  REQUIRE(v.size() == 14);
  CHECK(u(v[0]) == 2);
  CHECK(u(v[1]) == 258);
  CHECK(f(v[2]) == 7.5);
  CHECK(f(v[3]) == 0.75);
  CHECK(f(v[4]) == 20.0);
  CHECK(f(v[5]) == -5.25);
  CHECK(f(v[9]) == 0.5);
  CHECK(f(v[10]) == 0.25);
  CHECK(f(v[11]) == 12.5);
  CHECK(u(v[12]) == 66051);
  CHECK(u(v[13]) == 7);
  CHECK(fx.dec.stats().packets_ok == 1);
  CHECK(fx.dec.stats().samples_out == 1);
  CHECK(s.sample.t_tai_ns == 0);  // no TIMECORR yet
}

TEST_CASE("a time-sampled group (IMU) gives n samples at packet time + i x period", "[decoder]") {
  Fixture fx;
  fx.dec.on_packet(packet(kImu));
  REQUIRE(fx.sink.samples.size() == 2);
  const std::uint64_t sclk = (0x2000ull << 16) | 0x0100;
  CHECK(fx.sink.samples[0].sample.sclk_ticks == sclk);
  // 10000 us = 655.36 ticks, rounded to 655.
  CHECK(fx.sink.samples[1].sample.sclk_ticks == sclk + 655);
  const auto& a = fx.sink.samples[0].sample.values;
  const auto& b = fx.sink.samples[1].sample.values;
  CHECK(f(a[0]) == 0.5);
  CHECK(f(a[1]) == -0.25);
  CHECK(f(a[2]) == 0.125);
  CHECK(f(a[5]) == -4.0);
  CHECK(i(a[6]) == 2150);
  CHECK(f(b[2]) == 1.5);
  CHECK(f(b[5]) == 8.0);
  CHECK(i(b[6]) == -1234);
  CHECK(fx.sink.samples[0].sample.from.playback);

  fx.dec.on_packet(packet(kPen));
  REQUIRE(fx.sink.samples.size() == 3);
  CHECK(fx.sink.samples[2].stream == "PEN");
  CHECK(f(fx.sink.samples[2].sample.values[0]) == 12.5);
  CHECK(f(fx.sink.samples[2].sample.values[1]) == 0.001953125);
  CHECK(u(fx.sink.samples[2].sample.values[2]) == 1);
}

TEST_CASE("sample i of a time-sampled packet is at packet time + i x period exactly, not at a tick",
          "[decoder]") {
  Fixture fx;
  fx.dec.on_packet(packet(kTimecorr));  // one point: TAI = SCLK + offset, rate 1
  fx.dec.on_packet(packet(kImu));
  REQUIRE(fx.sink.samples.size() == 3);  // TIMECORR's own sample, then the two IMU samples
  const auto& s0 = fx.sink.samples[1].sample;
  const auto& s1 = fx.sink.samples[2].sample;
  REQUIRE(fx.sink.samples[1].stream == "IMU_A");
  // The tick still names the sample (its identity), 655 ticks = 9,994,506.8 ns after sample 0;
  // the 0.36 tick it leaves out (5,493.2 ns) is kept.
  CHECK(s1.sclk_ticks == s0.sclk_ticks + 655);
  CHECK(s0.sclk_residual_ns == 0);
  CHECK(s1.sclk_residual_ns == 5493);
  CHECK(s0.t_tai_ns != 0);
  CHECK(s1.t_tai_ns - s0.t_tai_ns == 10'000'000);  // the 10000 us period of the packet, to the ns
  // The time correlation applies its rate to the residual as to the ticks.
  TimeCorrelation tc;
  TimeCorrelationSegment seg;
  seg.sclk0_ticks = s0.sclk_ticks;
  seg.tai0_ns = 1'000'000'000;
  seg.rate = 1.0 + 50e-6;
  seg.sclk_first_ticks = 0;
  seg.sclk_last_ticks = ~0ull;
  tc.segments.push_back(seg);
  CHECK(tc.to_tai_ns(s1.sclk_ticks, s1.sclk_residual_ns) - tc.to_tai_ns(s0.sclk_ticks) ==
        10'000'500);
}

TEST_CASE("ADCS decodes the quaternion, rate and status", "[decoder]") {
  Fixture fx;
  fx.dec.on_packet(packet(kAdcs));
  REQUIRE(fx.sink.samples.size() == 1);
  const auto& v = fx.sink.samples[0].sample.values;
  CHECK(f(v[2]) == double(0.6f));
  CHECK(f(v[3]) == double(0.8f));
  CHECK(f(v[4]) == double(0.02f));
  CHECK(u(v[7]) == 1);
}

namespace {
std::vector<std::uint8_t> skin_payload(std::uint8_t n_taxels, std::size_t elements) {
  std::vector<std::uint8_t> p = {n_taxels, 0x3c, 0x23, 0xd7, 0x0a};  // scale 0.01f uN/LSB
  for (std::size_t k = 0; k < elements; ++k) {
    const auto fn = static_cast<std::int16_t>(k * 3);
    const auto fs1 = static_cast<std::int16_t>(-static_cast<int>(k));
    const std::int16_t fs2 = 1000;
    for (std::int16_t x : {fn, fs1, fs2}) {
      p.push_back(static_cast<std::uint8_t>(static_cast<std::uint16_t>(x) >> 8));
      p.push_back(static_cast<std::uint8_t>(x));
    }
  }
  return p;
}
}  // namespace

TEST_CASE("an array packet (SKIN) is de-interleaved into three 142-element fields", "[decoder]") {
  Fixture fx;
  fx.dec.on_packet(make_packet(0x040, 3, 0, 12345, skin_payload(142, 142)));
  REQUIRE(fx.sink.samples.size() == 1);
  const auto& v = fx.sink.samples[0].sample.values;
  REQUIRE(v.size() == 2 + 3 * 142);
  CHECK(u(v[0]) == 142);
  CHECK(f(v[1]) == double(0.01f));
  for (std::size_t k = 0; k < 142; ++k) {
    CHECK(i(v[2 + k]) == static_cast<std::int64_t>(3 * k));
    CHECK(i(v[2 + 142 + k]) == -static_cast<std::int64_t>(k));
    CHECK(i(v[2 + 284 + k]) == 1000);
  }
}

TEST_CASE("a tagged packet (EVENT) goes to the stream of its type", "[decoder]") {
  Fixture fx;
  fx.dec.on_packet(packet(kVibrator, 0));
  fx.dec.on_packet(packet(kExperiment, 0));
  REQUIRE(fx.sink.samples.size() == 2);
  CHECK(fx.sink.samples[0].stream == "EVENT_VIBRATOR");
  const auto& v = fx.sink.samples[0].sample.values;
  CHECK(u(v[0]) == 11);
  CHECK(u(v[1]) == 1);
  CHECK(f(v[2]) == 40.0);
  CHECK(f(v[3]) == 20.5);
  CHECK(fx.sink.samples[1].stream == "EVENT_EXPERIMENT");
  CHECK(u(fx.sink.samples[1].sample.values[1]) == 513);
  CHECK(u(fx.sink.samples[1].sample.values[2]) == 2);
}

TEST_CASE("TIMECORR is a sample and a time-correlation point; later samples get TAI", "[decoder]") {
  Fixture fx;
  fx.dec.on_packet(packet(kTimecorr, 0));
  REQUIRE(fx.sink.samples.size() == 1);
  CHECK(i(fx.sink.samples[0].sample.values[0]) == 850435200123456789);
  CHECK(fx.sink.fits == 1);
  REQUIRE(fx.dec.time_correlation().valid());
  // TIMECORR's own sample is stamped with the fit it creates: exactly its TAI.
  CHECK(fx.sink.samples[0].sample.t_tai_ns == 850435200123456789);
  CHECK(fx.dec.time_correlation().tai_minus_utc_ns == 37'000'000'000);
  // A sample 2^16 ticks (1 s) later is 1 s later in TAI (single point: rate 1).
  fx.dec.on_packet(make_packet(0x050, 3, 9, ((0x01E13380ull << 16) | 0x4000) + 65536,
                               {7, 0x3f, 0x00, 0x00, 0x00}, 0));
  REQUIRE(fx.sink.samples.size() == 2);
  CHECK(fx.sink.samples[1].stream == "EVENT_SPIN_CMD");
  CHECK(fx.sink.samples[1].sample.t_tai_ns == 850435200123456789 + 1'000'000'000);
}

TEST_CASE("rejections are counted by cause and decoding goes on", "[decoder][reject]") {
  Fixture fx;
  auto expect = [&](RejectCause cause, const SpacePacket& bad, const std::string& words) {
    const auto before = fx.dec.stats().rejects(cause);
    const auto n = fx.sink.samples.size();
    fx.dec.on_packet(bad);
    CHECK(fx.dec.stats().rejects(cause) == before + 1);
    CHECK(fx.sink.samples.size() == n);
    REQUIRE_FALSE(fx.sink.rejects.empty());
    CHECK(fx.sink.rejects.back().first == cause);
    CHECK_THAT(fx.sink.rejects.back().second, Catch::Contains(words));
    // The next good packet decodes.
    SpacePacket good = packet(kAdcs);
    good.bytes[7] = static_cast<std::uint8_t>(fx.sink.samples.size() + fx.sink.rejects.size());
    fx.dec.on_packet(good);
    CHECK(fx.sink.samples.size() == n + 1);
  };

  SECTION("bad_length: data length runs past the fields") {
    auto p = packet(kHk, 0);
    p.bytes.push_back(0xAA);
    p.bytes[5] += 1;
    expect(RejectCause::kBadLength, p, "1 bytes after the last field");
  }
  SECTION("bad_length: data field short of the fields") {
    auto p = packet(kHk, 0);
    p.bytes.pop_back();
    p.bytes[5] -= 1;
    expect(RejectCause::kBadLength, p, "ends inside field 'sw_errors'");
  }
  SECTION("bad_length: n samples need more bytes than the packet has") {
    auto p = packet(kImu);
    p.bytes[12] = 3;
    expect(RejectCause::kBadLength, p, "n=3");
  }
  SECTION("bad_field: n over the maximum of 16") {
    auto p = packet(kImu);
    p.bytes[12] = 40;
    expect(RejectCause::kBadField, p, "n=40 outside [1, 16]");
  }
  SECTION("bad_field: unknown event type") {
    auto p = packet(kVibrator, 0);
    p.bytes[12] = 9;
    expect(RejectCause::kBadField, p, "unknown type 9");
  }
  SECTION("bad_field: n_taxels != 142") {
    expect(RejectCause::kBadField, make_packet(0x040, 3, 0, 1, skin_payload(141, 141)),
           "n_taxels=141");
  }
  SECTION("unknown_apid") {
    auto p = packet(kHk, 0);
    p.bytes[1] = 0x11;
    expect(RejectCause::kUnknownApid, p, "APID 0x011");
  }
  SECTION("duplicate: same APID, SCLK and content") {
    fx.dec.on_packet(packet(kPen));
    expect(RejectCause::kDuplicate, packet(kPen), "same APID, SCLK and content");
  }
}

TEST_CASE("a value outside its dictionary range is kept, not rejected (issue 20)",
          "[decoder][range]") {
  Fixture fx;
  // VIBRATOR id = 12 is outside the dictionary's [0, 11]: not a field that decides the packet's
  // structure, so the event is delivered with the value as sent (the product flags its row).
  auto p = packet(kVibrator, 0);
  p.bytes[13] = 12;
  fx.dec.on_packet(p);
  CHECK(fx.sink.rejects.empty());
  CHECK(fx.dec.stats().rejects(RejectCause::kBadField) == 0);
  REQUIRE(fx.sink.samples.size() == 1);
  CHECK(fx.sink.samples[0].stream == "EVENT_VIBRATOR");
  CHECK(u(fx.sink.samples[0].sample.values[0]) == 12);
  // The event type (tag) and the sample count still decide structure: still rejected.
  auto q = packet(kImu);
  q.bytes[12] = 40;
  fx.dec.on_packet(q);
  CHECK(fx.dec.stats().rejects(RejectCause::kBadField) == 1);
  CHECK(fx.sink.samples.size() == 1);
}

TEST_CASE("idle packets are skipped and counted", "[decoder]") {
  Fixture fx;
  SpacePacket idle = packet("07ff c000 0003 55555555");
  fx.dec.on_packet(idle);
  CHECK(fx.dec.stats().packets_idle == 1);
  CHECK(fx.sink.rejects.empty());
  CHECK(fx.sink.samples.empty());
}

TEST_CASE("corrupted packets never crash: each is decoded, skipped or rejected exactly once",
          "[decoder][robustness]") {
  Fixture fx;
  std::uint64_t state = 0x9E3779B97F4A7C15ull;
  auto next = [&]() {  // xorshift64: a fixed, seeded corruption sequence
    state ^= state << 13;
    state ^= state >> 7;
    state ^= state << 17;
    return state;
  };
  const std::vector<SpacePacket> base = {
      packet(kHk, 0),         packet(kImu),         packet(kAdcs), packet(kVibrator, 0),
      packet(kExperiment, 0), packet(kTimecorr, 0), packet(kPen)};
  auto outcomes = [&]() {
    const auto& s = fx.dec.stats();
    std::uint64_t n = s.packets_ok + s.packets_idle;
    for (auto r : s.rejected) n += r;
    return n;
  };
  for (int k = 0; k < 20000; ++k) {
    SpacePacket p = base[next() % base.size()];
    const int flips = 1 + static_cast<int>(next() % 3);
    for (int j = 0; j < flips; ++j)
      p.bytes[next() % p.bytes.size()] ^= static_cast<std::uint8_t>(1 + next() % 255);
    if (next() % 4 == 0) p.bytes.resize(next() % (p.bytes.size() + 1));  // truncation
    const auto before = outcomes();
    fx.dec.on_packet(p);
    // Images only count once complete, so an image segment may leave the counters unchanged.
    const bool image = p.bytes.size() >= 2 && p.apid() == 0x060;
    if (!image) REQUIRE(outcomes() == before + 1);
  }
  fx.dec.finish();
  CHECK(fx.dec.stats().rejects(RejectCause::kBadLength) > 0);
  CHECK(fx.dec.stats().rejects(RejectCause::kBadField) > 0);
  CHECK(fx.dec.stats().rejects(RejectCause::kUnknownApid) > 0);
}
