// Breaks and thinning of time series for the report's charts (series_prep.hpp).
#include "series_prep.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace aosat::report {

double gap_threshold_s(const std::vector<std::int64_t>& t) {
  if (t.size() < 3) return std::numeric_limits<double>::infinity();
  std::vector<std::int64_t> dt;
  dt.reserve(t.size() - 1);
  for (std::size_t i = 1; i < t.size(); ++i)
    if (t[i] > t[i - 1]) dt.push_back(t[i] - t[i - 1]);
  if (dt.empty()) return std::numeric_limits<double>::infinity();
  std::nth_element(dt.begin(), dt.begin() + dt.size() / 2, dt.end());
  return 10.0 * double(dt[dt.size() / 2]) * 1e-9;
}

std::vector<std::pair<std::int64_t, std::int64_t>> coverage_segments(
    const std::vector<std::int64_t>& t) {
  std::vector<std::pair<std::int64_t, std::int64_t>> out;
  if (t.empty()) return out;
  const double gap_s = gap_threshold_s(t);
  std::pair<std::int64_t, std::int64_t> cur{t.front(), t.front()};
  for (std::size_t i = 1; i < t.size(); ++i) {
    if (double(t[i] - cur.second) * 1e-9 > gap_s) {
      out.push_back(cur);
      cur = {t[i], t[i]};
    } else {
      cur.second = std::max(cur.second, t[i]);
    }
  }
  out.push_back(cur);
  return out;
}

namespace {

void append_run(Line& out, const std::vector<double>& x, const std::vector<double>& y,
                std::size_t from, std::size_t to, std::size_t points) {
  const std::size_t n = to - from;
  if (n <= points || points < 2) {
    out.x.insert(out.x.end(), x.begin() + std::ptrdiff_t(from), x.begin() + std::ptrdiff_t(to));
    out.y.insert(out.y.end(), y.begin() + std::ptrdiff_t(from), y.begin() + std::ptrdiff_t(to));
    return;
  }
  const std::size_t bins = points / 2;
  for (std::size_t b = 0; b < bins; ++b) {
    const std::size_t i0 = from + b * n / bins, i1 = from + (b + 1) * n / bins;
    std::size_t lo = i0, hi = i0;
    bool any = false;
    for (std::size_t i = i0; i < i1; ++i) {
      if (std::isnan(y[i])) continue;
      if (!any || y[i] < y[lo]) lo = i;
      if (!any || y[i] > y[hi]) hi = i;
      any = true;
    }
    if (!any) {
      out.x.push_back(x[i0]);
      out.y.push_back(std::numeric_limits<double>::quiet_NaN());
      continue;
    }
    const std::size_t a = std::min(lo, hi), c = std::max(lo, hi);
    out.x.push_back(x[a]);
    out.y.push_back(y[a]);
    if (c != a) {
      out.x.push_back(x[c]);
      out.y.push_back(y[c]);
    }
  }
}

}  // namespace

Line gapped_line(const std::vector<double>& x, const std::vector<double>& y, double gap_s,
                 std::size_t budget) {
  Line out;
  const std::size_t n = std::min(x.size(), y.size());
  if (n == 0) return out;
  std::size_t from = 0;
  for (std::size_t i = 1; i <= n; ++i) {
    if (i < n && !(x[i] - x[i - 1] > gap_s)) continue;
    const std::size_t share =
        std::max<std::size_t>(2, std::size_t(double(budget) * double(i - from) / double(n)));
    append_run(out, x, y, from, i, share);
    if (i < n) {
      out.x.push_back(0.5 * (x[i - 1] + x[i]));
      out.y.push_back(std::numeric_limits<double>::quiet_NaN());
    }
    from = i;
  }
  return out;
}

BandLine gapped_band(const std::vector<double>& x, const std::vector<double>& lower,
                     const std::vector<double>& upper, double gap_s, std::size_t budget) {
  BandLine out;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::size_t n = std::min({x.size(), lower.size(), upper.size()});
  std::size_t from = 0;
  for (std::size_t i = 1; i <= n; ++i) {
    if (i < n && !(x[i] - x[i - 1] > gap_s)) continue;
    const std::size_t run = i - from;
    const std::size_t bins = std::max<std::size_t>(
        1, std::min(run, std::size_t(double(budget) * double(run) / double(n)) / 2));
    for (std::size_t b = 0; b < bins; ++b) {
      const std::size_t i0 = from + b * run / bins, i1 = from + (b + 1) * run / bins;
      double lo = std::numeric_limits<double>::infinity(), hi = -lo;
      for (std::size_t k = i0; k < i1; ++k) {
        if (!std::isnan(lower[k])) lo = std::min(lo, lower[k]);
        if (!std::isnan(upper[k])) hi = std::max(hi, upper[k]);
      }
      // Each bin spans from its first to its last time, so the band covers the bin's width.
      const auto push = [&](std::size_t k) {
        out.x.push_back(x[k]);
        out.lower.push_back(std::isfinite(lo) ? lo : nan);
        out.upper.push_back(std::isfinite(hi) ? hi : nan);
      };
      push(i0);
      if (i1 - 1 != i0) push(i1 - 1);
    }
    if (i < n) {
      out.x.push_back(0.5 * (x[i - 1] + x[i]));
      out.lower.push_back(nan);
      out.upper.push_back(nan);
    }
    from = i;
  }
  return out;
}

}  // namespace aosat::report
