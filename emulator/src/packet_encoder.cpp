// Serialisation per APID, field by field from ../shared/ICD.md section 4 (big-endian, IEEE-754).
#include "packet_encoder.hpp"

#include <bit>

namespace aosat::emulator {

PacketWriter::PacketWriter(std::uint16_t apid, std::uint8_t sequence_flags,
                           std::uint16_t sequence_count, std::uint64_t sclk_ticks) {
  // Primary header (CCSDS 133.0-B 4.1.3): version 000, type 0, secondary header flag 1, APID.
  bytes_.reserve(64);
  u8(static_cast<std::uint8_t>(0x08 | ((apid >> 8) & 0x07)));
  u8(static_cast<std::uint8_t>(apid & 0xFF));
  u16(static_cast<std::uint16_t>((std::uint16_t{sequence_flags} << 14) |
                                 (sequence_count & 0x3FFF)));
  u16(0);  // data length, set by finish()
  // Secondary header: CUC 4 bytes coarse seconds + 2 bytes fine (2^-16 s), P-field 0x2E implied.
  u32(static_cast<std::uint32_t>(sclk_ticks >> 16));
  u16(static_cast<std::uint16_t>(sclk_ticks & 0xFFFF));
}

void PacketWriter::u16(std::uint16_t v) {
  bytes_.push_back(static_cast<std::uint8_t>(v >> 8));
  bytes_.push_back(static_cast<std::uint8_t>(v));
}
void PacketWriter::u32(std::uint32_t v) {
  u16(static_cast<std::uint16_t>(v >> 16));
  u16(static_cast<std::uint16_t>(v));
}
void PacketWriter::u64(std::uint64_t v) {
  u32(static_cast<std::uint32_t>(v >> 32));
  u32(static_cast<std::uint32_t>(v));
}
void PacketWriter::f32(float v) {
  u32(std::bit_cast<std::uint32_t>(v));
}

std::vector<std::uint8_t> PacketWriter::finish() {
  const std::size_t len = bytes_.size() - 6 - 1;
  bytes_[4] = static_cast<std::uint8_t>(len >> 8);
  bytes_[5] = static_cast<std::uint8_t>(len);
  return std::move(bytes_);
}

std::uint16_t SequenceCounters::next(std::uint16_t apid) {
  const std::uint16_t c = counts_[apid & 0x7FF];
  counts_[apid & 0x7FF] = static_cast<std::uint16_t>((c + 1) % 16384);
  return c;
}

std::uint64_t sample_offset_ticks(std::uint64_t i, std::uint64_t period_us) {
  return (i * period_us * 65536 + 500000) / 1000000;
}

namespace {

TruthValue u(std::uint64_t v) {
  return v;
}
TruthValue s(std::int64_t v) {
  return v;
}
TruthValue f(float v) {
  return double{v};
}

TruthSample sample(std::uint16_t apid, std::string stream, std::uint64_t sclk) {
  TruthSample t;
  t.apid = apid;
  t.stream = std::move(stream);
  t.sclk_ticks = sclk;
  return t;
}

constexpr std::uint8_t kUnseg = 0b11;

}  // namespace

EncodedPacket encode_hk(SequenceCounters& seq, std::uint64_t sclk, const HkRecord& r) {
  PacketWriter w(kApidHk, kUnseg, seq.next(kApidHk), sclk);
  TruthSample t = sample(kApidHk, "HK", sclk);
  w.u8(r.mode), t.values.push_back(u(r.mode));
  w.u16(r.experiment_id), t.values.push_back(u(r.experiment_id));
  w.f32(r.battery_v), t.values.push_back(f(r.battery_v));
  w.f32(r.battery_soc), t.values.push_back(f(r.battery_soc));
  for (float x : r.temp_c) w.f32(x), t.values.push_back(f(x));
  w.f32(r.spin_cmd_rpm), t.values.push_back(f(r.spin_cmd_rpm));
  w.f32(r.store_used_mb), t.values.push_back(f(r.store_used_mb));
  w.u32(r.packets_generated), t.values.push_back(u(r.packets_generated));
  w.u16(r.sw_errors), t.values.push_back(u(r.sw_errors));
  return {w.finish(), kApidHk, sclk, {std::move(t)}};
}

EncodedPacket encode_imu(SequenceCounters& seq, std::uint16_t apid, std::uint64_t sclk,
                         std::uint16_t period_us, const std::vector<ImuSample>& samples) {
  PacketWriter w(apid, kUnseg, seq.next(apid), sclk);
  EncodedPacket p;
  w.u8(static_cast<std::uint8_t>(samples.size()));
  w.u16(period_us);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const ImuSample& m = samples[i];
    TruthSample t = sample(apid, apid == kApidImuA ? "IMU_A" : "IMU_B",
                           sclk + sample_offset_ticks(i, period_us));
    for (float x : m.gyro) w.f32(x), t.values.push_back(f(x));
    for (float x : m.accel) w.f32(x), t.values.push_back(f(x));
    w.i16(m.temp_centi_c), t.values.push_back(s(m.temp_centi_c));
    p.samples.push_back(std::move(t));
  }
  p.bytes = w.finish();
  p.apid = apid;
  p.sclk_ticks = sclk;
  return p;
}

EncodedPacket encode_adcs(SequenceCounters& seq, std::uint64_t sclk, const AdcsRecord& r) {
  PacketWriter w(kApidAdcs, kUnseg, seq.next(kApidAdcs), sclk);
  TruthSample t = sample(kApidAdcs, "ADCS", sclk);
  for (float x : r.q) w.f32(x), t.values.push_back(f(x));
  for (float x : r.rate) w.f32(x), t.values.push_back(f(x));
  w.u8(r.status), t.values.push_back(u(r.status));
  return {w.finish(), kApidAdcs, sclk, {std::move(t)}};
}

EncodedPacket encode_pen(SequenceCounters& seq, std::uint64_t sclk, std::uint16_t period_us,
                         const std::vector<PenSample>& samples) {
  PacketWriter w(kApidPen, kUnseg, seq.next(kApidPen), sclk);
  EncodedPacket p;
  w.u8(static_cast<std::uint8_t>(samples.size()));
  w.u16(period_us);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    TruthSample t = sample(kApidPen, "PEN", sclk + sample_offset_ticks(i, period_us));
    w.f32(samples[i].position_mm), t.values.push_back(f(samples[i].position_mm));
    w.f32(samples[i].force_n), t.values.push_back(f(samples[i].force_n));
    w.u8(samples[i].status), t.values.push_back(u(samples[i].status));
    p.samples.push_back(std::move(t));
  }
  p.bytes = w.finish();
  p.apid = kApidPen;
  p.sclk_ticks = sclk;
  return p;
}

EncodedPacket encode_skin(SequenceCounters& seq, std::uint64_t sclk, const SkinRecord& r) {
  PacketWriter w(kApidSkin, kUnseg, seq.next(kApidSkin), sclk);
  TruthSample t = sample(kApidSkin, "SKIN", sclk);
  w.u8(static_cast<std::uint8_t>(kTaxels)), t.values.push_back(u(kTaxels));
  w.f32(r.scale_un), t.values.push_back(f(r.scale_un));
  // Packet: 142 x {fn, fs1, fs2} interleaved; truth: fn[142], fs1[142], fs2[142].
  for (std::size_t i = 0; i < kTaxels; ++i) w.i16(r.fn[i]), w.i16(r.fs1[i]), w.i16(r.fs2[i]);
  for (auto x : r.fn) t.values.push_back(s(x));
  for (auto x : r.fs1) t.values.push_back(s(x));
  for (auto x : r.fs2) t.values.push_back(s(x));
  return {w.finish(), kApidSkin, sclk, {std::move(t)}};
}

namespace {
struct EventBuilder {
  EventRecord e;
  EventBuilder(std::uint8_t type, std::string name) {
    e.type = type;
    e.name = std::move(name);
  }
  EventBuilder& u8(std::uint8_t v) {
    e.payload.push_back(v);
    e.values.push_back(std::uint64_t{v});
    return *this;
  }
  EventBuilder& u16(std::uint16_t v) {
    e.payload.push_back(static_cast<std::uint8_t>(v >> 8));
    e.payload.push_back(static_cast<std::uint8_t>(v));
    e.values.push_back(std::uint64_t{v});
    return *this;
  }
  EventBuilder& f32(float v) {
    const std::uint32_t b = std::bit_cast<std::uint32_t>(v);
    for (int k = 3; k >= 0; --k) e.payload.push_back(static_cast<std::uint8_t>(b >> (8 * k)));
    e.values.push_back(double{v});
    return *this;
  }
};
}  // namespace

EventRecord event_vibrator(std::uint8_t id, bool on, float freq_hz, float amplitude_um) {
  return EventBuilder(1, "VIBRATOR").u8(id).u8(on ? 1 : 0).f32(freq_hz).f32(amplitude_um).e;
}
EventRecord event_gasjet(std::uint16_t valve_open_ms, float tank_pa) {
  return EventBuilder(2, "GASJET").u16(valve_open_ms).f32(tank_pa).e;
}
EventRecord event_bead(std::uint8_t index, float cmd_speed_mps, float gate_speed_mps) {
  return EventBuilder(3, "BEAD").u8(index).f32(cmd_speed_mps).f32(gate_speed_mps).e;
}
EventRecord event_pen_cmd(float target_mm, float speed_mm_s) {
  return EventBuilder(4, "PEN_CMD").f32(target_mm).f32(speed_mm_s).e;
}
EventRecord event_door(bool open) {
  return EventBuilder(5, "DOOR").u8(open ? 1 : 0).e;
}
EventRecord event_experiment(bool start, std::uint16_t experiment_id, std::uint8_t kind) {
  return EventBuilder(6, "EXPERIMENT").u8(start ? 1 : 0).u16(experiment_id).u8(kind).e;
}
EventRecord event_spin_cmd(float target_rpm) {
  return EventBuilder(7, "SPIN_CMD").f32(target_rpm).e;
}
EventRecord event_light(std::uint8_t led_mask, std::uint8_t laser_mask) {
  return EventBuilder(8, "LIGHT").u8(led_mask).u8(laser_mask).e;
}

EncodedPacket encode_event(SequenceCounters& seq, std::uint64_t sclk, const EventRecord& e) {
  PacketWriter w(kApidEvent, kUnseg, seq.next(kApidEvent), sclk);
  w.u8(e.type);
  w.raw(e.payload.data(), e.payload.size());
  TruthSample t = sample(kApidEvent, "EVENT_" + e.name, sclk);
  t.values = e.values;
  return {w.finish(), kApidEvent, sclk, {std::move(t)}};
}

EncodedPacket encode_timecorr(SequenceCounters& seq, std::uint64_t sclk, std::int64_t tai_ns) {
  PacketWriter w(kApidTimecorr, kUnseg, seq.next(kApidTimecorr), sclk);
  TruthSample t = sample(kApidTimecorr, "TIMECORR", sclk);
  const auto coarse = static_cast<std::uint32_t>(sclk >> 16);
  const auto fine = static_cast<std::uint16_t>(sclk & 0xFFFF);
  w.i64(tai_ns), t.values.push_back(s(tai_ns));
  w.u32(coarse), t.values.push_back(u(coarse));
  w.u16(fine), t.values.push_back(u(fine));
  return {w.finish(), kApidTimecorr, sclk, {std::move(t)}};
}

std::vector<EncodedPacket> encode_image(SequenceCounters& seq, std::uint64_t sclk,
                                        const ImageHeader& h,
                                        const std::vector<std::uint8_t>& image_bytes) {
  std::vector<EncodedPacket> out;
  std::size_t pos = 0;
  const std::size_t n = image_bytes.size();
  const std::size_t segments =
      n == 0 ? 1 : (n + kMaxImageBytesPerSegment - 1) / kMaxImageBytesPerSegment;
  for (std::size_t k = 0; k < segments; ++k) {
    std::uint8_t flags = 0b00;
    if (segments == 1)
      flags = 0b11;
    else if (k == 0)
      flags = 0b01;
    else if (k + 1 == segments)
      flags = 0b10;
    PacketWriter w(kApidImage, flags, seq.next(kApidImage), sclk);
    if (k == 0) {
      w.u8(h.camera);
      w.u32(h.image_no);
      w.u32(h.exposure_us);
      w.u8(h.illumination);
      w.u8(h.encoding);
      w.u16(h.width);
      w.u16(h.height);
      w.u32(static_cast<std::uint32_t>(n));
    }
    const std::size_t take = std::min(kMaxImageBytesPerSegment, n - pos);
    w.raw(image_bytes.data() + pos, take);
    pos += take;
    out.push_back({w.finish(), kApidImage, sclk, {}});
  }
  return out;
}

}  // namespace aosat::emulator
