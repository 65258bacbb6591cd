// The emulator's hand-written ICD serialisation, checked byte for byte against hex written from
// the ICD tables (the same fixtures the ingest decoder tests read).
#include <catch2/catch.hpp>

#include "packet_encoder.hpp"

using namespace aosat::emulator;

namespace {
std::string hex(const std::vector<std::uint8_t>& b) {
  static const char* d = "0123456789abcdef";
  std::string s;
  for (auto x : b) {
    s.push_back(d[x >> 4]);
    s.push_back(d[x & 15]);
  }
  return s;
}
std::string strip(std::string s) {
  s.erase(std::remove(s.begin(), s.end(), ' '), s.end());
  return s;
}
}  // namespace

TEST_CASE("HK serialises per ICD 4 (record, big-endian, f32)", "[encoder]") {
  SequenceCounters seq;
  for (int k = 0; k < 5; ++k) seq.next(0x010);
  HkRecord r;
  r.mode = 2;
  r.experiment_id = 258;
  r.battery_v = 7.5f;
  r.battery_soc = 0.75f;
  r.temp_c = {20.0f, -5.25f, 1.5f, 0.0f, 100.0f, 0.5f};
  r.spin_cmd_rpm = 0.25f;
  r.store_used_mb = 12.5f;
  r.packets_generated = 66051;
  r.sw_errors = 7;
  const auto p = encode_hk(seq, (0x1000ull << 16) | 0x8000, r);
  CHECK(hex(p.bytes) ==
        strip("0810 c005 0036 00001000 8000 02 0102 40f00000 3f400000 41a00000 c0a80000 3fc00000 "
              "00000000 42c80000 3f000000 3e800000 41480000 00010203 0007"));
  REQUIRE(p.samples.size() == 1);
  CHECK(p.samples[0].values.size() == 14);
  CHECK(std::get<double>(p.samples[0].values[5]) == -5.25);
}

TEST_CASE("IMU groups serialise n, period and n samples with i16 temperature", "[encoder]") {
  SequenceCounters seq;
  for (int k = 0; k < 9; ++k) seq.next(0x020);
  std::vector<ImuSample> s(2);
  s[0].gyro = {0.5f, -0.25f, 0.125f};
  s[0].accel = {1.0f, 2.0f, -4.0f};
  s[0].temp_centi_c = 2150;
  s[1].gyro = {0.0f, 0.0f, 1.5f};
  s[1].accel = {-1.0f, 0.5f, 8.0f};
  s[1].temp_centi_c = -1234;
  const auto p = encode_imu(seq, 0x020, (0x2000ull << 16) | 0x0100, 10000, s);
  CHECK(hex(p.bytes) ==
        strip("0820 c009 003c 00002000 0100 02 2710 3f000000 be800000 3e000000 3f800000 40000000 "
              "c0800000 0866 00000000 00000000 3fc00000 bf800000 3f000000 41000000 fb2e"));
  REQUIRE(p.samples.size() == 2);
  CHECK(p.samples[1].sclk_ticks == ((0x2000ull << 16) | 0x0100) + 655);
}

TEST_CASE("events serialise their type and payload", "[encoder]") {
  SequenceCounters seq;
  for (int k = 0; k < 3; ++k) seq.next(0x050);
  const auto p = encode_event(seq, 0x3000ull << 16, event_vibrator(11, true, 40.0f, 20.5f));
  CHECK(hex(p.bytes) == strip("0850 c003 0010 00003000 0000 01 0b 01 42200000 41a40000"));
  CHECK(p.samples[0].stream == "EVENT_VIBRATOR");
  const auto q = encode_event(seq, (0x3000ull << 16) | 1, event_experiment(true, 513, 2));
  CHECK(hex(q.bytes) == strip("0850 c004 000a 00003000 0001 06 01 0201 02"));
}

TEST_CASE("TIMECORR carries TAI and the latched SCLK", "[encoder]") {
  SequenceCounters seq;
  const auto p = encode_timecorr(seq, (0x01E13380ull << 16) | 0x4000, 850435200123456789);
  CHECK(hex(p.bytes) == strip("0870 c000 0013 01e13380 4000 0bcd5a4f07d8cd15 01e13380 4000"));
}

TEST_CASE("SKIN interleaves taxel triplets in the packet, truth de-interleaved", "[encoder]") {
  SequenceCounters seq;
  SkinRecord r;
  r.scale_un = 0.01f;
  for (std::size_t k = 0; k < kTaxels; ++k) {
    r.fn[k] = static_cast<std::int16_t>(k);
    r.fs1[k] = -1;
    r.fs2[k] = 256;
  }
  const auto p = encode_skin(seq, 1, r);
  REQUIRE(p.bytes.size() == 12 + 1 + 4 + 142 * 6);
  // Taxel 1 starts at 12 + 5 + 6: fn = 0x0001, fs1 = 0xffff, fs2 = 0x0100.
  CHECK(hex({p.bytes.begin() + 23, p.bytes.begin() + 29}) == "0001ffff0100");
  const auto& v = p.samples[0].values;
  REQUIRE(v.size() == 2 + 3 * 142);
  CHECK(std::get<std::int64_t>(v[2 + 1]) == 1);
  CHECK(std::get<std::int64_t>(v[2 + 142 + 1]) == -1);
  CHECK(std::get<std::int64_t>(v[2 + 284 + 1]) == 256);
}

TEST_CASE("images split into segments of at most 4096 bytes with flags 01/00/10", "[encoder]") {
  SequenceCounters seq;
  for (int k = 0; k < 16383; ++k) seq.next(0x060);
  std::vector<std::uint8_t> img(9000, 0x5A);
  ImageHeader h{2, 300, 5000, 4, 0, 100, 90};
  const auto segs = encode_image(seq, 77, h, img);
  REQUIRE(segs.size() == 3);
  CHECK(segs[0].bytes[2] >> 6 == 0b01);
  CHECK(segs[1].bytes[2] >> 6 == 0b00);
  CHECK(segs[2].bytes[2] >> 6 == 0b10);
  // Consecutive sequence counts, wrapping at 16384.
  auto count = [](const EncodedPacket& p) { return ((p.bytes[2] & 0x3F) << 8) | p.bytes[3]; };
  CHECK(count(segs[0]) == 16383);
  CHECK(count(segs[1]) == 0);
  CHECK(count(segs[2]) == 1);
  CHECK(segs[0].bytes.size() == 12 + 19 + 4096);
  CHECK(segs[2].bytes.size() == 12 + 9000 - 8192);
  CHECK(hex({segs[0].bytes.begin() + 12, segs[0].bytes.begin() + 31}) ==
        "020000012c0000138804000064005a00002328");
  const auto single = encode_image(seq, 77, h, std::vector<std::uint8_t>(10, 1));
  REQUIRE(single.size() == 1);
  CHECK(single[0].bytes[2] >> 6 == 0b11);
}
