// Decoded telemetry: what the application layer produces from Space Packets, by dictionary.
// These plain types are the ingest library's output contract: products, services and
// reconstruct consume them; nothing here knows of HDF5, DDS or the twin.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace aosat::ingest {

enum class ScalarType : std::uint8_t { kU8, kU16, kU32, kU64, kI8, kI16, kI32, kI64, kF32, kF64 };

// One field of a stream, as declared in the telemetry dictionary (configs/telemetry_dictionary.toml).
struct FieldDef {
  std::string name;        // e.g. "gyro"
  ScalarType type = ScalarType::kU8;
  std::uint32_t count = 1; // array length (gyro f32[3] -> 3)
  std::string unit;        // physical unit after scaling, e.g. "rad/s", "degC", "1"
  double scale = 1.0;      // physical = raw * scale (temp_c i16 x0.01 -> 0.01)
  std::optional<double> min;  // valid raw range; outside -> rejected as bad_field
  std::optional<double> max;
  std::string description;
};

// A stream is one time series: an APID, or one case of a tagged APID (EVENT type 1 -> "EVENT_VIBRATOR").
struct StreamDef {
  std::string name;          // HDF5 group / DDS topic stem
  std::uint16_t apid = 0;
  std::optional<std::uint8_t> tag;  // discriminator value for tagged APIDs
  std::vector<FieldDef> fields;     // per-sample fields, in packet order
  std::size_t value_count() const {
    std::size_t n = 0;
    for (const auto& f : fields) n += f.count;
    return n;
  }
};

// A raw value, exactly as in the packet: integers stay integers (i64 tai_ns is not exact in a
// double), f32 and f64 are held as double (exact for f32).
using FieldValue = std::variant<std::int64_t, std::uint64_t, double>;

// Where a sample came from on the link.
struct Provenance {
  std::int64_t t_ert_ns = 0;   // Earth reception time of the packet's first frame (TAI ns, J2000)
  std::uint8_t vc = 0;
  bool playback = false;       // true for VC 1 and 2 (on-board store), false for real-time VC 0
  std::uint16_t sequence_count = 0;
};

struct Sample {
  std::uint64_t sclk_ticks = 0;  // spacecraft clock of the sample, units of 2^-16 s (coarse<<16|fine)
  std::int64_t t_tai_ns = 0;     // from the time correlation in force when decoded
  Provenance from;
  std::vector<FieldValue> values;  // flattened over StreamDef::fields (arrays expanded in order)
};

struct DecodedImage {
  std::uint8_t camera = 0;
  std::uint32_t image_no = 0;
  std::uint32_t exposure_us = 0;
  std::uint8_t illumination = 0;  // bit0 LED, bit1 laser 1, bit2 laser 2
  std::uint8_t encoding = 0;      // 0 raw mono8, 1 PNG, 2 JPEG
  std::uint16_t width = 0;
  std::uint16_t height = 0;
  std::vector<std::uint8_t> bytes;  // exactly as downlinked (encoded for PNG/JPEG)
  std::uint64_t sclk_ticks = 0;
  std::int64_t t_tai_ns = 0;
  Provenance from;
};

// SCLK -> TAI: t_tai_ns = tai0_ns + (sclk - sclk0) * 2^-16 s * (1 + drift), fitted by least
// squares over the TIMECORR points of one clock segment; a new segment starts after a clock jump.
struct TimeCorrelationSegment {
  std::uint64_t sclk0_ticks = 0;    // reference SCLK of the segment (its first point)
  std::int64_t tai0_ns = 0;         // fitted TAI at sclk0
  double rate = 1.0;                // TAI seconds per SCLK second (1 + drift)
  std::uint64_t sclk_first_ticks = 0;  // range of SCLK covered by the points of this segment
  std::uint64_t sclk_last_ticks = 0;
  std::uint32_t points = 0;
  double rms_residual_ns = 0.0;
};

struct TimeCorrelation {
  std::vector<TimeCorrelationSegment> segments;  // in arrival order
  // TAI for a given SCLK using the segment that covers it (nearest segment otherwise).
  std::int64_t to_tai_ns(std::uint64_t sclk_ticks) const;
  bool valid() const { return !segments.empty(); }
};

}  // namespace aosat::ingest
