#include "aosat/products/time_format.hpp"

#include <chrono>
#include <cstdio>
#include <stdexcept>

namespace aosat::products {

namespace {
// The TAI epoch read as a calendar date: 2000-01-01T12:00:00. Counting uniform seconds from it
// gives the TAI calendar reading (TAI has no leap seconds); subtracting TAI-UTC gives UTC.
constexpr std::int64_t kEpochDaysFrom1970 = 10957;  // 2000-01-01
constexpr std::int64_t kEpochSecondsOfDay = 12 * 3600;
}  // namespace

std::string tai_ns_to_utc_iso(std::int64_t t_tai_ns, std::int64_t tai_minus_utc_s) {
  using namespace std::chrono;
  const std::int64_t ns_from_1970 =
      (kEpochDaysFrom1970 * 86400 + kEpochSecondsOfDay - tai_minus_utc_s) * 1'000'000'000LL +
      t_tai_ns;
  std::int64_t secs = ns_from_1970 / 1'000'000'000LL;
  std::int64_t frac = ns_from_1970 % 1'000'000'000LL;
  if (frac < 0) {
    frac += 1'000'000'000LL;
    secs -= 1;
  }
  std::int64_t days = secs / 86400;
  std::int64_t sod = secs % 86400;
  if (sod < 0) {
    sod += 86400;
    days -= 1;
  }
  const year_month_day ymd{sys_days{std::chrono::days{days}}};
  char buf[64];
  std::snprintf(buf, sizeof buf, "%04d-%02u-%02uT%02lld:%02lld:%02lld.%09lldZ", int(ymd.year()),
                unsigned(ymd.month()), unsigned(ymd.day()), static_cast<long long>(sod / 3600),
                static_cast<long long>((sod / 60) % 60), static_cast<long long>(sod % 60),
                static_cast<long long>(frac));
  return buf;
}

std::int64_t utc_iso_to_tai_ns(const std::string& utc, std::int64_t tai_minus_utc_s) {
  using namespace std::chrono;
  int y = 0, mo = 0, d = 0, h = 0, mi = 0, s = 0, consumed = 0;
  if (std::sscanf(utc.c_str(), "%4d-%2d-%2dT%2d:%2d:%2d%n", &y, &mo, &d, &h, &mi, &s, &consumed) !=
          6 ||
      mo < 1 || mo > 12 || d < 1 || d > 31 || h > 23 || mi > 59 || s > 60)
    throw std::invalid_argument("bad UTC time '" + utc + "': expected YYYY-MM-DDTHH:MM:SS[.f][Z]");
  std::int64_t frac_ns = 0;
  std::size_t i = static_cast<std::size_t>(consumed);
  if (i < utc.size() && utc[i] == '.') {
    std::int64_t scale = 100'000'000;
    for (++i; i < utc.size() && utc[i] >= '0' && utc[i] <= '9'; ++i) {
      frac_ns += (utc[i] - '0') * scale;
      scale /= 10;
    }
  }
  if (i < utc.size() && utc[i] == 'Z') ++i;
  if (i != utc.size())
    throw std::invalid_argument("bad UTC time '" + utc + "': trailing '" + utc.substr(i) + "'");
  const sys_days day{year{y} / month{unsigned(mo)} / std::chrono::day{unsigned(d)}};
  const std::int64_t days_from_1970 = day.time_since_epoch().count();
  const std::int64_t utc_s = days_from_1970 * 86400 + h * 3600 + mi * 60 + s;
  const std::int64_t tai_s_from_epoch =
      utc_s + tai_minus_utc_s - (kEpochDaysFrom1970 * 86400 + kEpochSecondsOfDay);
  return tai_s_from_epoch * 1'000'000'000LL + frac_ns;
}

}  // namespace aosat::products
