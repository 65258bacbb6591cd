// Time series made ready for a chart of the whole pass: breaks where samples are missing, and
// thinning of dense streams to what the chart's pixels can show. Private to report/.
#pragma once

#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

namespace aosat::report {

// A gap is a step between consecutive sample times longer than ten median steps (the stream's
// own cadence, whatever it is: 100 Hz IMU or 1 Hz HK). In seconds; +inf with fewer than 3 times.
double gap_threshold_s(const std::vector<std::int64_t>& t_tai_ns);

// The spans [first, last] of t (sorted) without a gap; one point alone is a span of zero length.
std::vector<std::pair<std::int64_t, std::int64_t>> coverage_segments(
    const std::vector<std::int64_t>& t_tai_ns);

struct Line {
  std::vector<double> x, y;
};
// x sorted. A NaN is put between two points further apart than gap_s (so the chart breaks the
// line there); runs longer than their share of `budget` points are thinned to the minimum and
// maximum of each of budget/2 equal-count bins, in time order (an envelope: spikes survive).
Line gapped_line(const std::vector<double>& x, const std::vector<double>& y, double gap_s,
                 std::size_t budget);

struct BandLine {
  std::vector<double> x, lower, upper;
};
// The same for a band: each thinned bin keeps the smallest lower and the largest upper value.
BandLine gapped_band(const std::vector<double>& x, const std::vector<double>& lower,
                     const std::vector<double>& upper, double gap_s, std::size_t budget);

}  // namespace aosat::report
