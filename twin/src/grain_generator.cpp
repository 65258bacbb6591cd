#include "aosat/twin/grain_generator.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <vector>

namespace aosat::twin {

// ---- random numbers -------------------------------------------------------------------------
// xoshiro256** and splitmix64 (Blackman & Vigna 2018, "Scrambled linear pseudorandom number
// generators"): written out because the standard library fixes no algorithm for distributions.
Rng::Rng(std::uint64_t seed) {
  std::uint64_t z = seed;
  for (auto& s : s_) {
    z += 0x9e3779b97f4a7c15ULL;
    std::uint64_t x = z;
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
    s = x ^ (x >> 31);
  }
}

std::uint64_t Rng::next() {
  auto rotl = [](std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); };
  const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
  const std::uint64_t t = s_[1] << 17;
  s_[2] ^= s_[0];
  s_[3] ^= s_[1];
  s_[1] ^= s_[2];
  s_[0] ^= s_[3];
  s_[2] ^= t;
  s_[3] = rotl(s_[3], 45);
  return result;
}

double Rng::uniform() {
  return static_cast<double>(next() >> 11) * 0x1.0p-53;
}

double Rng::normal() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  double u1 = 0;
  while (u1 <= 0) u1 = uniform();
  const double u2 = uniform();
  const double r = std::sqrt(-2.0 * std::log(u1));
  spare_ = r * std::sin(2 * std::numbers::pi * u2);
  has_spare_ = true;
  return r * std::cos(2 * std::numbers::pi * u2);
}

// ---- size distribution ----------------------------------------------------------------------
// Power law dN/dd ~ d^a on [d0, d1]: F(d) = (d^(a+1) - d0^(a+1)) / (d1^(a+1) - d0^(a+1)), with the
// logarithmic form for a = -1.
double SizeDistribution::cdf(double d) const {
  const double d0 = diameter_min_m, d1 = diameter_max_m, b = exponent + 1;
  if (d <= d0) return 0;
  if (d >= d1) return 1;
  if (std::abs(b) < 1e-12) return std::log(d / d0) / std::log(d1 / d0);
  return (std::pow(d, b) - std::pow(d0, b)) / (std::pow(d1, b) - std::pow(d0, b));
}

double SizeDistribution::quantile(double u) const {
  const double d0 = diameter_min_m, d1 = diameter_max_m, b = exponent + 1;
  if (diameter_max_m <= diameter_min_m) return d0;
  if (std::abs(b) < 1e-12) return d0 * std::pow(d1 / d0, u);
  const double d = std::pow(std::pow(d0, b) + u * (std::pow(d1, b) - std::pow(d0, b)), 1.0 / b);
  return std::clamp(d, d0, d1);
}

double SizeDistribution::mean_cube_m3() const {
  // <d^3> = int d^(a+3) / int d^a over [d0, d1].
  const double d0 = diameter_min_m, d1 = diameter_max_m, a = exponent;
  if (d1 <= d0) return d0 * d0 * d0;
  auto integral = [&](double p) {  // int_d0^d1 d^p dd
    if (std::abs(p + 1) < 1e-12) return std::log(d1 / d0);
    return (std::pow(d1, p + 1) - std::pow(d0, p + 1)) / (p + 1);
  };
  return integral(a + 3) / integral(a);
}

// ---- gas ------------------------------------------------------------------------------------
namespace {

[[noreturn]] void bad(const std::string& what, double value, const std::string& bound) {
  std::ostringstream s;
  s << "grain generator: " << what << " = " << value << " " << bound;
  throw GeneratorError(s.str());
}

// Uniform grid of cells for the overlap test of random sequential insertion.
class Grid {
 public:
  Grid(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double cell) : lo_(lo), cell_(cell) {
    for (int a = 0; a < 3; ++a)
      n_[a] = std::max(1, static_cast<int>(std::ceil((hi[a] - lo[a]) / cell)));
    cells_.resize(static_cast<std::size_t>(n_[0]) * n_[1] * n_[2]);
  }
  int coord(double x, int a) const {
    return std::clamp(static_cast<int>((x - lo_[a]) / cell_), 0, n_[a] - 1);
  }
  std::size_t index(int i, int j, int k) const {
    return (static_cast<std::size_t>(k) * n_[1] + j) * n_[0] + i;
  }
  void insert(const Eigen::Vector3d& r, std::size_t id) {
    cells_[index(coord(r.x(), 0), coord(r.y(), 1), coord(r.z(), 2))].push_back(id);
  }
  template <class F>
  bool any_near(const Eigen::Vector3d& r, double reach, F&& overlaps) const {
    int lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
      lo[a] = coord(r[a] - reach, a);
      hi[a] = coord(r[a] + reach, a);
    }
    for (int k = lo[2]; k <= hi[2]; ++k)
      for (int j = lo[1]; j <= hi[1]; ++j)
        for (int i = lo[0]; i <= hi[0]; ++i)
          for (auto id : cells_[index(i, j, k)])
            if (overlaps(id)) return true;
    return false;
  }

 private:
  Eigen::Vector3d lo_;
  double cell_;
  int n_[3];
  std::vector<std::vector<std::size_t>> cells_;
};

}  // namespace

GrainSample generate_gas(const GasDef& def, GeneratorReport* report) {
  const auto& s = def.sizes;
  if (!(s.diameter_min_m > 0)) bad("sizes.diameter_min_m", s.diameter_min_m, "must be > 0");
  if (!(s.diameter_max_m >= s.diameter_min_m))
    bad("sizes.diameter_max_m", s.diameter_max_m, "must be >= diameter_min_m");
  if (!(def.density_kg_m3 > 0)) bad("density_kg_m3", def.density_kg_m3, "must be > 0");
  const auto& f = def.fidelity;
  if (!(f.coarse_grain_factor >= 1.0))
    bad("fidelity.coarse_grain_factor", f.coarse_grain_factor, "must be >= 1");
  if (!(f.keep_diameter_min_m >= 0) || f.keep_diameter_min_m > s.diameter_max_m)
    bad("fidelity.keep_diameter_min_m", f.keep_diameter_min_m, "must be in [0, diameter_max_m]");
  if (f.grain_count < 0) bad("fidelity.grain_count", double(f.grain_count), "must be >= 0");
  if (!(def.velocity_rms_m_s >= 0)) bad("velocity_rms_m_s", def.velocity_rms_m_s, "must be >= 0");
  const Eigen::Vector3d extent = def.region_hi_B_m - def.region_lo_B_m;
  if (!(extent.minCoeff() > 0)) bad("region height/width", extent.minCoeff(), "must be > 0");

  const double unit_mass = def.density_kg_m3 * std::numbers::pi / 6.0;  // m = unit_mass * d^3
  GeneratorReport rep;
  if (def.physical_mass_kg > 0) {
    rep.physical_mass_kg = def.physical_mass_kg;
    rep.physical_count = std::llround(def.physical_mass_kg / (unit_mass * s.mean_cube_m3()));
  } else {
    if (def.physical_grain_count <= 0)
      bad("physical_grain_count", double(def.physical_grain_count), "must be > 0");
    rep.physical_count = def.physical_grain_count;
    rep.physical_mass_kg = double(rep.physical_count) * unit_mass * s.mean_cube_m3();
  }

  // Knob 1: truncate at keep_diameter_min_m, same mass from the kept range.
  SizeDistribution kept = s;
  kept.diameter_min_m = std::max(s.diameter_min_m, f.keep_diameter_min_m);
  double count = rep.physical_mass_kg / (unit_mass * kept.mean_cube_m3());
  // Knob 2: coarse-grain, same mass in fewer, larger grains.
  const double cg = f.coarse_grain_factor;
  count /= cg * cg * cg;
  // Knob 3: explicit count.
  std::int64_t n =
      f.grain_count > 0 ? f.grain_count : std::max<std::int64_t>(1, std::llround(count));
  rep.simulated_count = n;
  rep.simulated_sizes = kept;
  rep.simulated_sizes.diameter_min_m *= cg;
  rep.simulated_sizes.diameter_max_m *= cg;
  if (rep.simulated_sizes.diameter_max_m >= extent.minCoeff())
    bad("largest simulated diameter", rep.simulated_sizes.diameter_max_m,
        "does not fit in the region (coarse_grain_factor too large?)");

  Rng rng(def.seed);
  std::vector<double> d(static_cast<std::size_t>(n));
  for (auto& x : d) x = cg * kept.quantile(rng.uniform());
  // Largest first: random sequential insertion then reaches higher solid fractions.
  std::sort(d.begin(), d.end(), std::greater<>());

  double solid = 0;
  for (double x : d) solid += std::numbers::pi / 6 * x * x * x;
  const double volume = extent.prod();
  rep.solid_fraction = solid / volume;
  if (rep.solid_fraction > 0.35)
    bad("solid fraction", rep.solid_fraction,
        "is above 0.35: random insertion cannot place that many grains; settle a bed instead");

  GrainSample g;
  g.reserve(d.size());
  Grid grid(def.region_lo_B_m, def.region_hi_B_m, d.front());
  for (std::size_t i = 0; i < d.size(); ++i) {
    const double r = d[i] / 2;
    bool placed = false;
    for (int attempt = 0; attempt < def.max_attempts_per_grain && !placed; ++attempt) {
      Eigen::Vector3d p;
      for (int a = 0; a < 3; ++a)
        p[a] = def.region_lo_B_m[a] + r + rng.uniform() * (extent[a] - 2 * r);
      const bool hit = grid.any_near(p, r + d.front() / 2, [&](std::size_t j) {
        const double rr = r + g.radius_m[j];
        return (g.position_B_m[j] - p).squaredNorm() < rr * rr;
      });
      if (!hit) {
        grid.insert(p, g.size());
        g.push(static_cast<std::int64_t>(i + 1), def.material, r, def.density_kg_m3, p,
               Eigen::Vector3d::Zero());
        placed = true;
      }
    }
    if (!placed) {
      std::ostringstream m;
      m << "grain generator: could not place grain " << i + 1 << " of " << n << " (d = " << d[i]
        << " m) after " << def.max_attempts_per_grain
        << " attempts: the region is too full for random insertion (solid fraction "
        << rep.solid_fraction << ")";
      throw GeneratorError(m.str());
    }
  }

  // Velocities: isotropic Gaussian, net momentum removed, then scaled to the exact RMS speed.
  const double sigma = def.velocity_rms_m_s / std::sqrt(3.0);
  Eigen::Vector3d p_total = Eigen::Vector3d::Zero();
  double m_total = 0;
  for (std::size_t i = 0; i < g.size(); ++i) {
    g.velocity_B_m_s[i] = sigma * Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
    p_total += g.mass_kg(i) * g.velocity_B_m_s[i];
    m_total += g.mass_kg(i);
  }
  if (g.size() > 1 && def.velocity_rms_m_s > 0) {
    const Eigen::Vector3d v_cm = p_total / m_total;
    double sum_v2 = 0;
    for (auto& v : g.velocity_B_m_s) {
      v -= v_cm;
      sum_v2 += v.squaredNorm();
    }
    const double scale = def.velocity_rms_m_s / std::sqrt(sum_v2 / double(g.size()));
    for (auto& v : g.velocity_B_m_s) v *= scale;
  }
  rep.simulated_mass_kg = g.total_mass_kg();
  if (report) *report = rep;
  return g;
}

}  // namespace aosat::twin

// ---- settled beds ---------------------------------------------------------------------------
namespace aosat::twin {

double mean_speed_m_s(const Engine& e) {
  const auto& v = e.velocities_B();
  if (v.empty()) return 0;
  double s = 0;
  for (const auto& x : v) s += x.norm();
  return s / double(v.size());
}

void measure_bed(const Engine& e, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                 double& height, double& packing) {
  const auto& r = e.positions_B();
  const auto& rad = e.radii_m();
  double dmax = 0, solid = 0;
  for (double x : rad) {
    dmax = std::max(dmax, 2 * x);
    solid += 4.0 / 3.0 * std::numbers::pi * x * x * x;
  }
  // Column tops on a grid of cells one largest diameter wide; the bed height is their median
  // (robust to a few grains resting on top of the surface).
  const int nx = std::max(1, int((hi.x() - lo.x()) / std::max(dmax, 1e-9)));
  const int ny = std::max(1, int((hi.y() - lo.y()) / std::max(dmax, 1e-9)));
  std::vector<double> top(static_cast<std::size_t>(nx * ny), lo.z());
  for (std::size_t i = 0; i < r.size(); ++i) {
    const int cx = std::clamp(int((r[i].x() - lo.x()) / (hi.x() - lo.x()) * nx), 0, nx - 1);
    const int cy = std::clamp(int((r[i].y() - lo.y()) / (hi.y() - lo.y()) * ny), 0, ny - 1);
    auto& t = top[static_cast<std::size_t>(cy * nx + cx)];
    t = std::max(t, r[i].z() + rad[i]);
  }
  std::nth_element(top.begin(), top.begin() + top.size() / 2, top.end());
  height = top[top.size() / 2] - lo.z();
  const double area = (hi.x() - lo.x()) * (hi.y() - lo.y());
  packing = height > 0 ? solid / (area * height) : 0;
}

SettleReport settle_bed(Engine& e, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                        const SettleCriteria& c) {
  SettleReport rep;
  double dsum = 0;
  for (double x : e.radii_m()) dsum += 2 * x;
  const double d_mean = e.grain_count() ? dsum / double(e.grain_count()) : 0;
  const Eigen::Vector3d floor_centre(0.5 * (lo.x() + hi.x()), 0.5 * (lo.y() + hi.y()), lo.z());
  const double dt = e.dt_s();
  const auto every = std::max<std::uint64_t>(1, std::uint64_t(std::llround(c.check_every_s / dt)));
  const double t_end = e.time_s() + c.max_time_s;
  bool holding = false;
  std::vector<Eigen::Vector3d> hold_start;
  while (e.time_s() < t_end) {
    e.step(every);
    const Eigen::Vector3d w = e.spin_at(e.time_s()).omega_BN_B_rad_s;
    rep.field_m_s2 = w.cross(w.cross(floor_centre)).norm();
    rep.threshold_m_s = c.speed_factor * std::sqrt(rep.field_m_s2 * d_mean);
    rep.mean_speed_m_s = mean_speed_m_s(e);
    rep.max_speed_m_s = 0;
    for (const auto& v : e.velocities_B())
      rep.max_speed_m_s = std::max(rep.max_speed_m_s, v.norm());
    const double v0 = std::sqrt(rep.field_m_s2 * d_mean);
    if (rep.mean_speed_m_s < rep.threshold_m_s && rep.max_speed_m_s < c.max_speed_factor * v0) {
      if (!holding) {
        holding = true;
        rep.settled_at_s = e.time_s();
        hold_start = e.positions_B();
      } else if (e.time_s() - rep.settled_at_s >= c.hold_s) {
        rep.max_creep_m = 0;
        for (std::size_t i = 0; i < hold_start.size(); ++i)
          rep.max_creep_m = std::max(rep.max_creep_m, (e.positions_B()[i] - hold_start[i]).norm());
        if (rep.max_creep_m < c.max_creep_factor * d_mean) {
          rep.settled = true;
          break;
        }
        rep.settled_at_s = e.time_s();  // still creeping: hold again from here
        hold_start = e.positions_B();
      }
    } else {
      holding = false;
    }
  }
  measure_bed(e, lo, hi, rep.bed_height_m, rep.packing_fraction);
  return rep;
}

}  // namespace aosat::twin
