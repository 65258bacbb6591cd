// Private: hand-written big-endian serialisation of every APID of ICD section 4 (written from
// the ICD, not from ingest's dictionary, so the round trip cross-checks the two), and the
// matching truth values (field order of the ICD, arrays expanded, SKIN de-interleaved).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "aosat/emulator/truth.hpp"

namespace aosat::emulator {

inline constexpr std::uint16_t kApidHk = 0x010;
inline constexpr std::uint16_t kApidImuA = 0x020;
inline constexpr std::uint16_t kApidImuB = 0x021;
inline constexpr std::uint16_t kApidAdcs = 0x022;
inline constexpr std::uint16_t kApidPen = 0x030;
inline constexpr std::uint16_t kApidSkin = 0x040;
inline constexpr std::uint16_t kApidEvent = 0x050;
inline constexpr std::uint16_t kApidImage = 0x060;
inline constexpr std::uint16_t kApidTimecorr = 0x070;
inline constexpr std::size_t kTaxels = 142;
inline constexpr std::size_t kMaxImageBytesPerSegment = 4096;

// Big-endian writer of one Space Packet (CCSDS 133.0-B primary header + CUC 4+2 secondary header).
class PacketWriter {
 public:
  PacketWriter(std::uint16_t apid, std::uint8_t sequence_flags, std::uint16_t sequence_count,
               std::uint64_t sclk_ticks);
  void u8(std::uint8_t v) { bytes_.push_back(v); }
  void u16(std::uint16_t v);
  void u32(std::uint32_t v);
  void u64(std::uint64_t v);
  void i16(std::int16_t v) { u16(static_cast<std::uint16_t>(v)); }
  void i64(std::int64_t v) { u64(static_cast<std::uint64_t>(v)); }
  void f32(float v);
  void raw(const std::uint8_t* p, std::size_t n) { bytes_.insert(bytes_.end(), p, p + n); }
  // Sets the data length field (bytes after the primary header minus 1) and returns the packet.
  std::vector<std::uint8_t> finish();

 private:
  std::vector<std::uint8_t> bytes_;
};

struct HkRecord {
  std::uint8_t mode = 3;
  std::uint16_t experiment_id = 0;
  float battery_v = 0, battery_soc = 0;
  std::array<float, 6> temp_c{};
  float spin_cmd_rpm = 0, store_used_mb = 0;
  std::uint32_t packets_generated = 0;
  std::uint16_t sw_errors = 0;
};
struct ImuSample {
  std::array<float, 3> gyro{}, accel{};
  std::int16_t temp_centi_c = 0;  // i16 x0.01 degC
};
struct AdcsRecord {
  std::array<float, 4> q{};  // x y z w, body to J2000
  std::array<float, 3> rate{};
  std::uint8_t status = 0;
};
struct PenSample {
  float position_mm = 0, force_n = 0;
  std::uint8_t status = 0;
};
struct SkinRecord {
  float scale_un = 0;
  std::array<std::int16_t, kTaxels> fn{}, fs1{}, fs2{};
};
// An event: its type, the payload bytes after the type and the values in ICD order.
struct EventRecord {
  std::uint8_t type = 0;
  std::string name;  // "VIBRATOR", ...
  std::vector<std::uint8_t> payload;
  std::vector<TruthValue> values;
};
EventRecord event_vibrator(std::uint8_t id, bool on, float freq_hz, float amplitude_um);
EventRecord event_gasjet(std::uint16_t valve_open_ms, float tank_pa);
EventRecord event_bead(std::uint8_t index, float cmd_speed_mps, float gate_speed_mps);
EventRecord event_pen_cmd(float target_mm, float speed_mm_s);
EventRecord event_door(bool open);
EventRecord event_experiment(bool start, std::uint16_t experiment_id, std::uint8_t kind);
EventRecord event_spin_cmd(float target_rpm);
EventRecord event_light(std::uint8_t led_mask, std::uint8_t laser_mask);

struct ImageHeader {
  std::uint8_t camera = 0;
  std::uint32_t image_no = 0, exposure_us = 0;
  std::uint8_t illumination = 0, encoding = 0;
  std::uint16_t width = 0, height = 0;
};

// One encoded packet and the truth samples it carries (sclk, values; stream name).
struct EncodedPacket {
  std::vector<std::uint8_t> bytes;
  std::uint16_t apid = 0;
  std::uint64_t sclk_ticks = 0;
  std::vector<TruthSample> samples;
};

// Per-APID sequence counters (CCSDS 133.0-B: mod 16384, per APID).
class SequenceCounters {
 public:
  std::uint16_t next(std::uint16_t apid);

 private:
  std::array<std::uint16_t, 2048> counts_{};
};

EncodedPacket encode_hk(SequenceCounters& seq, std::uint64_t sclk, const HkRecord& r);
// Sample i at sclk + round(i * period_us * 65536 / 1e6) ticks (docs/telemetry.md).
EncodedPacket encode_imu(SequenceCounters& seq, std::uint16_t apid, std::uint64_t sclk,
                         std::uint16_t period_us, const std::vector<ImuSample>& samples);
EncodedPacket encode_adcs(SequenceCounters& seq, std::uint64_t sclk, const AdcsRecord& r);
EncodedPacket encode_pen(SequenceCounters& seq, std::uint64_t sclk, std::uint16_t period_us,
                         const std::vector<PenSample>& samples);
EncodedPacket encode_skin(SequenceCounters& seq, std::uint64_t sclk, const SkinRecord& r);
EncodedPacket encode_event(SequenceCounters& seq, std::uint64_t sclk, const EventRecord& e);
EncodedPacket encode_timecorr(SequenceCounters& seq, std::uint64_t sclk, std::int64_t tai_ns);
// Segments of one image (flags 01, 00..., 10; a single-segment image is 11), consecutive counts.
std::vector<EncodedPacket> encode_image(SequenceCounters& seq, std::uint64_t sclk,
                                        const ImageHeader& h,
                                        const std::vector<std::uint8_t>& image_bytes);

std::uint64_t sample_offset_ticks(std::uint64_t i, std::uint64_t period_us);

}  // namespace aosat::emulator
