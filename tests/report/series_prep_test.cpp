// The report's chart preparation (report/src/series_prep.hpp): gaps from the stream's own
// cadence, coverage spans, NaN breaks at gaps, and envelope thinning that keeps every extreme.
#include "series_prep.hpp"

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <limits>

using namespace aosat::report;

TEST_CASE("gap threshold and coverage spans follow the stream's cadence", "[report]") {
  // 10 Hz for 2 s, nothing for 3 s, 10 Hz for 1 s.
  std::vector<std::int64_t> t;
  for (int i = 0; i < 20; ++i) t.push_back(i * 100'000'000LL);
  for (int i = 0; i < 10; ++i) t.push_back(5'000'000'000LL + i * 100'000'000LL);
  CHECK(gap_threshold_s(t) == Approx(1.0));  // ten median steps of 0.1 s
  const auto spans = coverage_segments(t);
  REQUIRE(spans.size() == 2);
  CHECK(spans[0] == std::make_pair(std::int64_t(0), std::int64_t(1'900'000'000LL)));
  CHECK(spans[1] == std::make_pair(std::int64_t(5'000'000'000LL), std::int64_t(5'900'000'000LL)));
  // Too few times to know a cadence: one span.
  CHECK(std::isinf(gap_threshold_s({0, 10})));
  CHECK(coverage_segments({0, 10}).size() == 1);
  CHECK(coverage_segments({}).empty());
}

TEST_CASE("gapped_line breaks at gaps and thins to an envelope", "[report]") {
  std::vector<double> x, y;
  for (int i = 0; i < 10; ++i) {
    x.push_back(0.1 * i);
    y.push_back(i);
  }
  for (int i = 0; i < 10; ++i) {
    x.push_back(5.0 + 0.1 * i);
    y.push_back(-i);
  }
  Line l = gapped_line(x, y, 1.0, 1000);
  REQUIRE(l.x.size() == 21);  // every point and one NaN between the runs
  CHECK(std::isnan(l.y[10]));
  CHECK(l.x[10] == Approx(0.5 * (0.9 + 5.0)));
  CHECK(l.y[9] == 9.0);
  CHECK(l.y[11] == 0.0);

  // 100000 samples of noise with two spikes, thinned to about 1000 points: both spikes kept,
  // points in time order, and no NaN inside (no gap).
  std::vector<double> xs(100000), ys(100000);
  for (std::size_t i = 0; i < xs.size(); ++i) {
    xs[i] = 0.01 * double(i);
    ys[i] = std::sin(0.37 * double(i));
  }
  ys[12345] = 50.0;
  ys[77777] = -40.0;
  l = gapped_line(xs, ys, 1.0, 1000);
  CHECK(l.x.size() <= 1000);
  CHECK(l.x.size() >= 900);
  CHECK(*std::max_element(l.y.begin(), l.y.end()) == 50.0);
  CHECK(*std::min_element(l.y.begin(), l.y.end()) == -40.0);
  CHECK(std::is_sorted(l.x.begin(), l.x.end()));
  CHECK(std::none_of(l.y.begin(), l.y.end(), [](double v) { return std::isnan(v); }));
}

TEST_CASE("gapped_band keeps the widest extent of each bin", "[report]") {
  std::vector<double> x(10000), lo(10000), hi(10000);
  for (std::size_t i = 0; i < x.size(); ++i) {
    x[i] = 0.001 * double(i);
    lo[i] = -1.0;
    hi[i] = 1.0;
  }
  lo[4321] = -7.0;
  hi[999] = 9.0;
  const BandLine b = gapped_band(x, lo, hi, 1.0, 200);
  CHECK(b.x.size() <= 200);
  CHECK(b.x.size() == b.lower.size());
  CHECK(b.x.size() == b.upper.size());
  CHECK(*std::min_element(b.lower.begin(), b.lower.end()) == -7.0);
  CHECK(*std::max_element(b.upper.begin(), b.upper.end()) == 9.0);
  CHECK(b.x.front() == 0.0);
  CHECK(b.x.back() == Approx(9.999));
}
