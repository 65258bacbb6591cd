#include <cmath>
#include <limits>

#include "aosat/ingest/telemetry.hpp"

namespace aosat::ingest {

std::int64_t TimeCorrelation::to_tai_ns(std::uint64_t sclk_ticks) const {
  if (segments.empty()) return 0;
  // The segment whose SCLK range covers the tick; otherwise the nearest one.
  const TimeCorrelationSegment* best = &segments.front();
  double best_distance = std::numeric_limits<double>::infinity();
  for (const auto& s : segments) {
    double d = 0.0;
    if (sclk_ticks < s.sclk_first_ticks) d = double(s.sclk_first_ticks - sclk_ticks);
    else if (sclk_ticks > s.sclk_last_ticks) d = double(sclk_ticks - s.sclk_last_ticks);
    if (d < best_distance) { best_distance = d; best = &s; }
  }
  const double dt_sclk_s =
      (static_cast<double>(sclk_ticks) - static_cast<double>(best->sclk0_ticks)) / 65536.0;
  return best->tai0_ns + static_cast<std::int64_t>(std::llround(dt_sclk_s * best->rate * 1e9));
}

}  // namespace aosat::ingest
