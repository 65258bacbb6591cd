// Decoded telemetry: what the application layer produces from Space Packets, by dictionary.
// These plain types are the ingest library's output contract: products, services and
// reconstruct consume them; nothing here knows of HDF5, DDS or the twin.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace aosat::ingest {

enum class ScalarType : std::uint8_t { kU8, kU16, kU32, kU64, kI8, kI16, kI32, kI64, kF32, kF64 };

// One field of a stream, as declared in the telemetry dictionary
// (configs/telemetry_dictionary.toml).
struct FieldDef {
  std::string name;  // e.g. "gyro"
  ScalarType type = ScalarType::kU8;
  std::uint32_t count = 1;    // array length (gyro f32[3] -> 3)
  std::string unit;           // physical unit after scaling, e.g. "rad/s", "degC", "1"
  double scale = 1.0;         // physical = raw * scale (temp_c i16 x0.01 -> 0.01)
  std::optional<double> min;  // valid raw range; outside: kept, the product flags the row
                              // (only structural fields, count and tag, reject: bad_field)
  std::optional<double> max;
  std::string description;
};

// A stream is one time series: an APID, or one case of a tagged APID (EVENT type 1 ->
// "EVENT_VIBRATOR").
struct StreamDef {
  std::string name;  // HDF5 group / DDS topic stem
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
  std::int64_t t_ert_ns = 0;  // Earth reception time of the packet's first frame (TAI ns, J2000)
  std::uint8_t vc = 0;
  bool playback = false;  // true for VC 1 and 2 (on-board store), false for real-time VC 0
  std::uint16_t sequence_count = 0;
  // Stable 64-bit hash of the packet data field (FNV-1a, see DuplicateFilter; for an image, over
  // all its segments' data fields in order); with the APID and
  // SCLK it is the duplicate key, so an archive can seed the filter of a later pass from it.
  std::uint64_t packet_hash = 0;
};

struct Sample {
  // Spacecraft clock of the sample, units of 2^-16 s (coarse<<16|fine). For time-sampled groups
  // (IMU, PEN) sample i is at packet SCLK + round(i * period_us * 65536 / 1e6) ticks
  // (docs/telemetry.md): the tick that names the sample (its identity with apid and sequence).
  std::uint64_t sclk_ticks = 0;
  // From the time correlation in force when decoded; 0 while no TIMECORR point has arrived.
  // Products recompute it from sclk_ticks with the final fit (TelemetryDecoder::time_correlation).
  std::int64_t t_tai_ns = 0;
  Provenance from;
  std::vector<FieldValue> values;  // flattened over StreamDef::fields (arrays expanded in order)
  // What the tick leaves out: the sample's exact SCLK time (packet SCLK + i x period, ICD 4)
  // minus sclk_ticks, in SCLK nanoseconds (|.| <= 7630, half a tick); 0 for one-sample packets.
  // t_tai_ns is taken at the exact time (TimeCorrelation::to_tai_ns with both).
  // (Last, so that brace initialisers of the fields above stay as they are.)
  std::int32_t sclk_residual_ns = 0;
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
  // A header field that does not frame the image (illumination) lies outside its dictionary
  // range: the image is kept and its row flagged (products' out_of_range column).
  bool out_of_range = false;
};

// SCLK -> TAI: t_tai_ns = tai0_ns + (sclk - sclk0) * 2^-16 s * (1 + drift), fitted by least
// squares over the TIMECORR points of one clock segment; a new segment starts after a clock jump.
struct TimeCorrelationSegment {
  std::uint64_t sclk0_ticks = 0;       // reference SCLK of the segment (its first point)
  std::int64_t tai0_ns = 0;            // fitted TAI at sclk0
  double rate = 1.0;                   // TAI seconds per SCLK second (1 + drift)
  std::uint64_t sclk_first_ticks = 0;  // range of SCLK covered by the points of this segment
  std::uint64_t sclk_last_ticks = 0;
  std::uint32_t points = 0;
  double rms_residual_ns = 0.0;
};

struct TimeCorrelation {
  std::vector<TimeCorrelationSegment> segments;  // in arrival order
  // TAI - UTC from the dictionary's [time] table (37 s for the whole mission, ICD 4).
  std::int64_t tai_minus_utc_ns = 0;
  // TAI for a given SCLK using the segment that covers it (nearest segment otherwise); 0 if none.
  std::int64_t to_tai_ns(std::uint64_t sclk_ticks) const { return to_tai_ns(sclk_ticks, 0); }
  // TAI of SCLK sclk_ticks + sclk_residual_ns (Sample::sclk_residual_ns), the rate applied to both.
  std::int64_t to_tai_ns(std::uint64_t sclk_ticks, std::int32_t sclk_residual_ns) const;
  std::int64_t to_utc_ns(std::uint64_t sclk_ticks) const {
    return to_tai_ns(sclk_ticks) - tai_minus_utc_ns;
  }
  bool valid() const { return !segments.empty(); }
};

// One TIMECORR point (APID 0x070): TAI of a PPS edge and the SCLK latched at that edge.
struct TimeCorrelationPoint {
  std::uint64_t sclk_ticks = 0;
  std::int64_t tai_ns = 0;
};

struct TimeCorrelationSettings {
  // A point whose residual from the segment in force exceeds
  //   max(jump_threshold_ns, jump_sigma * rms_residual)  (+ max_drift * dt while the segment
  // has a single point and no rate yet) starts a new segment (a clock jump).
  double jump_threshold_ns = 2.0e5;
  double jump_sigma = 10.0;
  double max_drift_ppm = 50.0;  // ICD 3: SCLK drifts up to 50 ppm
  std::int64_t tai_minus_utc_ns = 0;
};

// Least-squares fit of TAI against SCLK, per clock segment, refitted as each point arrives.
class TimeCorrelationFitter {
 public:
  explicit TimeCorrelationFitter(TimeCorrelationSettings settings = {});
  // Adds a point and refits; returns true when the point started a new segment (clock jump).
  bool add(const TimeCorrelationPoint& point);
  const TimeCorrelation& fit() const { return fit_; }
  const std::vector<std::vector<TimeCorrelationPoint>>& points() const { return points_; }
  const TimeCorrelationSettings& settings() const { return settings_; }

 private:
  void refit(std::size_t segment);
  TimeCorrelationSettings settings_;
  std::vector<std::vector<TimeCorrelationPoint>> points_;  // per segment
  TimeCorrelation fit_;
};

}  // namespace aosat::ingest
