// TAI <-> UTC text, ICD section 4 (UTC = TAI - 37 s).
#include "aosat/products/time_format.hpp"

#include <catch2/catch.hpp>
#include <stdexcept>

using namespace aosat::products;

TEST_CASE("TAI ns since the J2000 TAI epoch print as UTC", "[time_format]") {
  CHECK(tai_ns_to_utc_iso(0, 37) == "2000-01-01T11:59:23.000000000Z");
  CHECK(tai_ns_to_utc_iso(37'000'000'000LL, 37) == "2000-01-01T12:00:00.000000000Z");
  CHECK(tai_ns_to_utc_iso(-1, 0) == "2000-01-01T11:59:59.999999999Z");
  // 2027-01-01T00:00:00 UTC: 9862 days after 2000-01-01, minus 12 h, plus 37 s.
  const std::int64_t t = ((9862LL * 86400 - 43200) + 37) * 1'000'000'000LL + 250'000'000;
  CHECK(tai_ns_to_utc_iso(t, 37) == "2027-01-01T00:00:00.250000000Z");
}

TEST_CASE("UTC text parses back to TAI ns", "[time_format]") {
  CHECK(utc_iso_to_tai_ns("2000-01-01T12:00:00Z", 37) == 37'000'000'000LL);
  CHECK(utc_iso_to_tai_ns("2027-01-01T00:00:00.25Z", 37) ==
        ((9862LL * 86400 - 43200) + 37) * 1'000'000'000LL + 250'000'000);
  const std::int64_t t = 851'774'412'345'678'901LL;
  CHECK(utc_iso_to_tai_ns(tai_ns_to_utc_iso(t, 37), 37) == t);
  CHECK_THROWS_AS(utc_iso_to_tai_ns("yesterday", 37), std::invalid_argument);
  CHECK_THROWS_WITH(utc_iso_to_tai_ns("2027-01-01T00:00:00xyz", 37), Catch::Contains("xyz"));
}
