// SCLK -> TAI correlation from TIMECORR points (APID 0x070, ICD 4): per clock segment, an
// ordinary least-squares line TAI = tai0 + rate * (SCLK - sclk0), refitted at every point. A point
// whose residual from the segment in force is far above the fit noise is a clock jump and starts
// a new segment (the approach of CCSDS 301.0-B time correlation: a linear fit between resets).
#include <cmath>
#include <cstdint>
#include <limits>

#include "aosat/ingest/telemetry.hpp"

namespace aosat::ingest {

namespace {
// TAI values come from the link: differences and sums wrap (two's complement) instead of
// overflowing (UB) when a corrupted point holds an absurd value; for real values they are exact.
std::int64_t wrap_sub(std::int64_t a, std::int64_t b) {
  return static_cast<std::int64_t>(static_cast<std::uint64_t>(a) - static_cast<std::uint64_t>(b));
}
std::int64_t wrap_add(std::int64_t a, std::int64_t b) {
  return static_cast<std::int64_t>(static_cast<std::uint64_t>(a) + static_cast<std::uint64_t>(b));
}
// llround of a finite double, clamped into the int64 range.
std::int64_t round_ns(double x) {
  if (!(x > -9.2e18)) return INT64_MIN / 2;
  if (!(x < 9.2e18)) return INT64_MAX / 2;
  return static_cast<std::int64_t>(std::llround(x));
}
}  // namespace

std::int64_t TimeCorrelation::to_tai_ns(std::uint64_t sclk_ticks,
                                        std::int32_t sclk_residual_ns) const {
  if (segments.empty()) return 0;
  // The segment whose SCLK range covers the tick; otherwise the nearest one.
  const TimeCorrelationSegment* best = &segments.front();
  double best_distance = std::numeric_limits<double>::infinity();
  for (const auto& s : segments) {
    double d = 0.0;
    if (sclk_ticks < s.sclk_first_ticks)
      d = double(s.sclk_first_ticks - sclk_ticks);
    else if (sclk_ticks > s.sclk_last_ticks)
      d = double(sclk_ticks - s.sclk_last_ticks);
    if (d < best_distance) {
      best_distance = d;
      best = &s;
    }
  }
  // The difference is taken in integers first so that large SCLK values lose no precision.
  const double dt_sclk_s =
      (sclk_ticks >= best->sclk0_ticks ? double(sclk_ticks - best->sclk0_ticks)
                                       : -double(best->sclk0_ticks - sclk_ticks)) /
      65536.0;
  return wrap_add(best->tai0_ns,
                  round_ns((dt_sclk_s * 1e9 + double(sclk_residual_ns)) * best->rate));
}

TimeCorrelationFitter::TimeCorrelationFitter(TimeCorrelationSettings settings)
    : settings_(settings) {
  fit_.tai_minus_utc_ns = settings_.tai_minus_utc_ns;
}

namespace {
double sclk_diff_s(std::uint64_t a, std::uint64_t b) {
  return (a >= b ? double(a - b) : -double(b - a)) / 65536.0;
}
}  // namespace

bool TimeCorrelationFitter::add(const TimeCorrelationPoint& point) {
  bool new_segment = points_.empty();
  if (!new_segment) {
    const auto& seg = fit_.segments.back();
    const auto& pts = points_.back();
    const double dt_s = sclk_diff_s(point.sclk_ticks, seg.sclk0_ticks);
    // Relative to tai0 so the large absolute TAI does not cost precision.
    const double residual_ns =
        std::abs(double(wrap_sub(point.tai_ns, seg.tai0_ns)) - dt_s * seg.rate * 1e9);
    double allowed_ns =
        std::max(settings_.jump_threshold_ns, settings_.jump_sigma * seg.rms_residual_ns);
    // With one point the rate is not yet known: allow the largest drift the ICD permits.
    if (pts.size() < 2) {
      allowed_ns += settings_.max_drift_ppm * 1e-6 * std::abs(dt_s) * 1e9;
    }
    new_segment = residual_ns > allowed_ns;
  }
  if (new_segment) {
    points_.emplace_back();
    fit_.segments.emplace_back();
  }
  points_.back().push_back(point);
  refit(points_.size() - 1);
  return new_segment && points_.size() > 1;
}

void TimeCorrelationFitter::refit(std::size_t index) {
  const auto& pts = points_[index];
  auto& seg = fit_.segments[index];
  const std::uint64_t sclk0 = pts.front().sclk_ticks;
  const std::int64_t tai_ref = pts.front().tai_ns;
  // Centred sums in seconds / nanoseconds relative to the first point keep every term small
  // (no cancellation): x in SCLK seconds, y in TAI ns.
  const double n = double(pts.size());
  double sx = 0, sy = 0;
  for (const auto& p : pts) {
    sx += sclk_diff_s(p.sclk_ticks, sclk0);
    sy += double(wrap_sub(p.tai_ns, tai_ref));
  }
  const double mx = sx / n, my = sy / n;
  double sxx = 0, sxy = 0;
  for (const auto& p : pts) {
    const double dx = sclk_diff_s(p.sclk_ticks, sclk0) - mx;
    const double dy = double(wrap_sub(p.tai_ns, tai_ref)) - my;
    sxx += dx * dx;
    sxy += dx * dy;
  }
  double rate_ns_per_s = 1e9;  // one point (or all at one SCLK): rate 1 until a second arrives
  if (pts.size() >= 2 && sxx > 0) rate_ns_per_s = sxy / sxx;
  const double a_ns = my - rate_ns_per_s * mx;  // fitted TAI at sclk0, relative to tai_ref
  seg.sclk0_ticks = sclk0;
  seg.tai0_ns = wrap_add(tai_ref, round_ns(a_ns));
  seg.rate = rate_ns_per_s / 1e9;
  seg.points = static_cast<std::uint32_t>(pts.size());
  seg.sclk_first_ticks = pts.front().sclk_ticks;
  seg.sclk_last_ticks = pts.front().sclk_ticks;
  double ss = 0;
  for (const auto& p : pts) {
    seg.sclk_first_ticks = std::min(seg.sclk_first_ticks, p.sclk_ticks);
    seg.sclk_last_ticks = std::max(seg.sclk_last_ticks, p.sclk_ticks);
    const double r = double(wrap_sub(p.tai_ns, tai_ref)) -
                     (a_ns + rate_ns_per_s * sclk_diff_s(p.sclk_ticks, sclk0));
    ss += r * r;
  }
  seg.rms_residual_ns = std::sqrt(ss / n);
}

}  // namespace aosat::ingest
