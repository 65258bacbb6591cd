// SCLK -> TAI least-squares fit (TIMECORR, ICD 4): offset and drift, refit per point, clock jumps.
#include <catch2/catch.hpp>
#include <cmath>

#include "aosat/ingest/telemetry.hpp"

using namespace aosat::ingest;

namespace {
constexpr std::int64_t kTai0 = 850435200000000000;   // 2026-12-13T12:00 TAI
constexpr std::uint64_t kSclk0 = 31536000ull << 16;  // SCLK 31536000 s

// Noiseless points: TAI exactly linear in SCLK (drift_ppm: SCLK runs fast by that much), taken
// at SCLK values that are whole ticks so nothing is quantised.
TimeCorrelationPoint point(double sclk_s_after, double drift_ppm, std::int64_t offset_ns = 0) {
  const std::int64_t ticks = std::llround(sclk_s_after * 65536.0);
  const double tai_s = static_cast<double>(ticks) / 65536.0 / (1.0 + drift_ppm * 1e-6);
  return {static_cast<std::uint64_t>(static_cast<std::int64_t>(kSclk0) + ticks),
          kTai0 + offset_ns + static_cast<std::int64_t>(std::llround(tai_s * 1e9))};
}
}  // namespace

TEST_CASE("the fit recovers offset and a 50 ppm drift to well under a microsecond", "[time]") {
  TimeCorrelationFitter fit;
  for (int k = 0; k < 60; ++k) CHECK_FALSE(fit.add(point(10.0 * k, 50.0)));
  const auto& tc = fit.fit();
  REQUIRE(tc.segments.size() == 1);
  CHECK(tc.segments[0].points == 60);
  CHECK(tc.segments[0].rate == Approx(1.0 / (1.0 + 50e-6)).epsilon(1e-12));
  CHECK(std::abs(tc.segments[0].tai0_ns - kTai0) < 1000);
  CHECK(tc.segments[0].rms_residual_ns < 1000);
  // Any SCLK, inside and outside the points, maps within 1 us of the truth.
  for (double s : {0.0, 123.456, 590.0, 1200.0, -300.0}) {
    const auto p = point(s, 50.0);
    CHECK(std::abs(tc.to_tai_ns(p.sclk_ticks) - p.tai_ns) < 1000);
  }
}

TEST_CASE("one point gives the offset; the rate follows from the second", "[time]") {
  TimeCorrelationFitter fit;
  fit.add(point(0.0, -20.0));
  CHECK(fit.fit().segments[0].rate == 1.0);
  CHECK(fit.fit().to_tai_ns(kSclk0) == kTai0);
  fit.add(point(10.0, -20.0));
  CHECK(fit.fit().segments[0].rate == Approx(1.0 / (1.0 - 20e-6)).epsilon(1e-12));
}

TEST_CASE("a clock jump starts a new segment and each side maps with its own fit", "[time]") {
  TimeCorrelationFitter fit;
  for (int k = 0; k < 10; ++k) fit.add(point(10.0 * k, 30.0));
  // SCLK jumps forward by 0.5 s after 95 s: same TAI progression, SCLK 0.5 s ahead.
  bool jumped = false;
  for (int k = 10; k < 20; ++k) {
    auto p = point(10.0 * k, 30.0);
    p.sclk_ticks += 32768;  // +0.5 s
    jumped = fit.add(p) || jumped;
  }
  CHECK(jumped);
  const auto& tc = fit.fit();
  REQUIRE(tc.segments.size() == 2);
  CHECK(tc.segments[0].points == 10);
  CHECK(tc.segments[1].points == 10);
  CHECK(tc.segments[1].rate == Approx(1.0 / (1.0 + 30e-6)).epsilon(1e-9));
  const auto before = point(45.0, 30.0);
  CHECK(std::abs(tc.to_tai_ns(before.sclk_ticks) - before.tai_ns) < 1000);
  auto after = point(150.0, 30.0);
  after.sclk_ticks += 32768;
  CHECK(std::abs(tc.to_tai_ns(after.sclk_ticks) - after.tai_ns) < 1000);
}

TEST_CASE("quantised points (2^-16 s SCLK) do not look like jumps", "[time]") {
  TimeCorrelationFitter fit;
  for (int k = 0; k < 60; ++k) {
    // TAI at whole seconds, SCLK truncated to the tick: up to 15.3 us of quantisation.
    const double sclk_s = (10.0 * k) * (1.0 + 45e-6);
    const auto ticks = static_cast<std::uint64_t>(std::floor(sclk_s * 65536.0));
    fit.add({kSclk0 + ticks, kTai0 + static_cast<std::int64_t>(10'000'000'000ll * k)});
  }
  REQUIRE(fit.fit().segments.size() == 1);
  CHECK(fit.fit().segments[0].rms_residual_ns < 10000);
}

TEST_CASE("UTC is TAI minus the configured offset", "[time]") {
  TimeCorrelationSettings s;
  s.tai_minus_utc_ns = 37'000'000'000;
  TimeCorrelationFitter fit(s);
  fit.add(point(0.0, 0.0));
  CHECK(fit.fit().to_utc_ns(kSclk0) == kTai0 - 37'000'000'000);
}
