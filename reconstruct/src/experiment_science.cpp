#include "aosat/reconstruct/experiment_science.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <map>
#include <stdexcept>

namespace aosat::reconstruct {

namespace {

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// Height of a profile at the point of its sheet with along-sheet coordinate s; nullopt outside.
std::optional<double> height_on(const SurfaceProfile& p, double s) {
  if (p.empty() || s < p.s_m.front() || s > p.s_m.back()) return std::nullopt;
  return p.z_at(s);
}

}  // namespace

std::optional<double> surface_height_at(const std::vector<SurfaceProfile>& profiles,
                                        const geometry::Laboratory& lab, double x_m, double y_m) {
  std::map<int, const SurfaceProfile*> by_laser;
  for (const auto& p : profiles)
    if (!p.empty()) by_laser.emplace(p.laser, &p);
  if (by_laser.empty()) return std::nullopt;
  const Eigen::Vector3d q(x_m, y_m, 0.0);
  if (by_laser.size() == 1) {
    const auto& [id, p] = *by_laser.begin();
    return height_on(*p, sheet_axis_B(lab.laser(id)).dot(q));
  }
  const auto it = by_laser.begin();
  const auto& s1 = lab.laser(it->first);
  const auto& s2 = lab.laser(std::next(it)->first);
  const SurfaceProfile& p1 = *it->second;
  const SurfaceProfile& p2 = *std::next(it)->second;
  const Eigen::Vector3d n1 = s1.normal_B.normalized(), n2 = s2.normal_B.normalized();
  const Eigen::Vector3d u1 = sheet_axis_B(s1), u2 = sheet_axis_B(s2);
  // Move along u2 until on sheet 1 (and along u1 until on sheet 2).
  const double a12 = n1.dot(u2), a21 = n2.dot(u1);
  if (std::abs(a12) < 1e-6 || std::abs(a21) < 1e-6) {
    // Parallel sheets: the nearer one's height at the foot of the perpendicular.
    const bool first = std::abs(n1.dot(q) - s1.offset_m) <= std::abs(n2.dot(q) - s2.offset_m);
    return first ? height_on(p1, u1.dot(q)) : height_on(p2, u2.dot(q));
  }
  const Eigen::Vector3d on1 = q + u2 * ((s1.offset_m - n1.dot(q)) / a12);
  const Eigen::Vector3d on2 = q + u1 * ((s2.offset_m - n2.dot(q)) / a21);
  // Crossing O of the two sheets' horizontal lines: from on1 along u1 onto sheet 2.
  const Eigen::Vector3d o = on1 + u1 * ((s2.offset_m - n2.dot(on1)) / a21);
  const auto z1 = height_on(p1, u1.dot(on1)), z2 = height_on(p2, u2.dot(on2));
  const auto z1o = height_on(p1, u1.dot(o)), z2o = height_on(p2, u2.dot(o));
  if (!z1 || !z2 || !z1o || !z2o) return std::nullopt;
  return *z1 + *z2 - 0.5 * (*z1o + *z2o);
}

// ---- Penetration ------------------------------------------------------------------------------

namespace {

struct PenFitData {
  std::vector<double> d, f, g;  // depth below the laser surface, force, g_eff (or 1)
};

// g_eff at the contact: the sample whose depth is nearest the contact depth.
double g_at_depth(const PenFitData& data, double depth) {
  double best = INFINITY, g = data.g.empty() ? 1.0 : data.g.front();
  for (std::size_t i = 0; i < data.d.size(); ++i)
    if (std::abs(data.d[i] - depth) < best) best = std::abs(data.d[i] - depth), g = data.g[i];
  return g;
}

struct QuadFit {
  double k = 0, c = 0, ssr = INFINITY;
  std::size_t below = 0;
};

// Linear least squares of F = w (k x + c x^2), x = max(0, d - delta), for a fixed delta.
QuadFit fit_at_offset(const PenFitData& data, double delta, double g_ref) {
  Eigen::Matrix2d a = Eigen::Matrix2d::Zero();
  Eigen::Vector2d b = Eigen::Vector2d::Zero();
  QuadFit q;
  for (std::size_t i = 0; i < data.d.size(); ++i) {
    const double x = std::max(0.0, data.d[i] - delta);
    if (x <= 0) continue;
    ++q.below;
    const double w = data.g[i] / g_ref;
    const Eigen::Vector2d j(w * x, w * x * x);
    a += j * j.transpose();
    b += j * data.f[i];
  }
  if (q.below < 3 || std::abs(a.determinant()) < 1e-300) return q;
  const Eigen::Vector2d p = a.ldlt().solve(b);
  q.k = p[0];
  q.c = p[1];
  q.ssr = 0;
  for (std::size_t i = 0; i < data.d.size(); ++i) {
    const double x = std::max(0.0, data.d[i] - delta);
    const double r = data.f[i] - data.g[i] / g_ref * (q.k * x + q.c * x * x);
    q.ssr += r * r;
  }
  return q;
}

}  // namespace

Penetration analyse_penetration(const geometry::Penetrometer& pen, const PenetrometerSamples& s,
                                double surface_z_m, const PenetrationDef& def) {
  const std::size_t n = s.t_s.size();
  if (s.extension_m.size() != n || s.force_n.size() != n ||
      (!s.g_eff_mps2.empty() && s.g_eff_mps2.size() != n))
    throw std::invalid_argument(
        "penetration: t_s, extension_m, force_n (and g_eff_mps2 when given) differ in length");
  Penetration out;
  out.surface_z_m = surface_z_m;
  out.gravity_normalised = !s.g_eff_mps2.empty();
  PenFitData data;
  for (std::size_t i = 0; i < n; ++i) {
    const double z = pen.plate_centre_B(s.extension_m[i]).z();
    out.t_s.push_back(s.t_s[i]);
    out.plate_z_m.push_back(z);
    out.depth_m.push_back(surface_z_m - z);
    out.force_n.push_back(s.force_n[i]);
    out.model_force_n.push_back(NAN);
    // The fit needs the samples near and below the surface only (those far above carry no force
    // and would only weigh the noise).
    const double d = surface_z_m - z;
    const double g = out.gravity_normalised ? s.g_eff_mps2[i] : 1.0;
    if (d > -2.0 * def.max_offset_m && std::isfinite(s.force_n[i]) && std::isfinite(d) &&
        std::isfinite(g) && g > 0) {
      data.d.push_back(d);
      data.f.push_back(s.force_n[i]);
      data.g.push_back(g);
    }
  }
  out.g_ref_mps2 = NAN;
  // Contact search: profile least squares over a grid of offsets, then Gauss-Newton on all three.
  QuadFit best;
  double best_delta = 0;
  const int steps = static_cast<int>(std::lround(def.max_offset_m / def.offset_step_m));
  for (int k = -steps; k <= steps; ++k) {
    const double delta = k * def.offset_step_m;
    const QuadFit q = fit_at_offset(data, delta, g_at_depth(data, delta));
    if (q.ssr < best.ssr) best = q, best_delta = delta;
  }
  std::size_t below = 0;
  double dmin = INFINITY, dmax = -INFINITY;
  for (double d : data.d)
    if (d > best_delta) ++below, dmin = std::min(dmin, d), dmax = std::max(dmax, d);
  out.points_below_contact = below;
  if (!std::isfinite(best.ssr) || below < def.min_points || dmax - dmin < def.min_depth_span_m) {
    out.note = "no fit: " + std::to_string(below) + " samples below the surface over " +
               std::to_string(std::isfinite(dmax - dmin) ? (dmax - dmin) * 1e3 : 0.0) +
               " mm (needs " + std::to_string(def.min_points) + " over " +
               std::to_string(def.min_depth_span_m * 1e3) + " mm)";
    return out;
  }
  double k = best.k, c = best.c, delta = best_delta;
  const double g_ref = g_at_depth(data, delta);
  Eigen::Matrix3d jtj = Eigen::Matrix3d::Zero();
  double ssr = best.ssr;
  for (int it = 0; it < 20; ++it) {
    jtj.setZero();
    Eigen::Vector3d jtr = Eigen::Vector3d::Zero();
    ssr = 0;
    for (std::size_t i = 0; i < data.d.size(); ++i) {
      const double x = std::max(0.0, data.d[i] - delta);
      const double w = data.g[i] / g_ref;
      const double r = data.f[i] - w * (k * x + c * x * x);
      const Eigen::Vector3d j(w * x, w * x * x, x > 0 ? -w * (k + 2 * c * x) : 0.0);
      jtj += j * j.transpose();
      jtr += j * r;
      ssr += r * r;
    }
    const Eigen::Vector3d step = jtj.ldlt().solve(jtr);
    if (!step.allFinite()) break;
    k += step[0];
    c += step[1];
    delta += step[2];
    if (std::abs(step[2]) < 1e-9 && std::abs(step[0]) < 1e-9 * std::abs(k)) break;
  }
  const double dof = static_cast<double>(data.d.size()) - 3.0;
  const double s2 = ssr / std::max(1.0, dof);
  const Eigen::Matrix3d cov = jtj.inverse() * s2;
  out.fitted = true;
  out.g_ref_mps2 = out.gravity_normalised ? g_ref : NAN;
  out.resistance_gradient_n_m = k;
  out.resistance_gradient_sigma_n_m = std::sqrt(cov(0, 0));
  out.quadratic_n_m2 = c;
  out.quadratic_sigma_n_m2 = std::sqrt(cov(1, 1));
  out.contact_offset_m = delta;
  out.contact_offset_sigma_m = std::sqrt(cov(2, 2));
  out.rms_residual_n = std::sqrt(ssr / static_cast<double>(data.d.size()));
  if (std::abs(delta) >= def.max_offset_m)
    out.note = "contact at the edge of the search (" + std::to_string(def.max_offset_m * 1e3) +
               " mm from the laser surface): check the surface";
  for (std::size_t i = 0; i < n; ++i) {
    const double x = std::max(0.0, out.depth_m[i] - delta);
    const double w = out.gravity_normalised ? s.g_eff_mps2[i] / g_ref : 1.0;
    out.model_force_n[i] = w * (k * x + c * x * x);
  }
  // Mean gradient: straight line over the samples below the contact.
  double sw = 0, sd = 0, sf = 0;
  for (std::size_t i = 0; i < data.d.size(); ++i)
    if (data.d[i] > delta) sw += 1, sd += data.d[i], sf += data.f[i];
  const double dbar = sd / sw, fbar = sf / sw;
  double sdd = 0, sdf = 0;
  for (std::size_t i = 0; i < data.d.size(); ++i)
    if (data.d[i] > delta)
      sdd += (data.d[i] - dbar) * (data.d[i] - dbar),
          sdf += (data.d[i] - dbar) * (data.f[i] - fbar);
  const double b = sdf / sdd, a = fbar - b * dbar;
  double rss = 0;
  for (std::size_t i = 0; i < data.d.size(); ++i)
    if (data.d[i] > delta) rss += std::pow(data.f[i] - a - b * data.d[i], 2);
  out.mean_gradient_n_m = b;
  out.mean_gradient_sigma_n_m = std::sqrt(rss / std::max(1.0, sw - 2.0) / sdd);
  return out;
}

// ---- Bead impact ------------------------------------------------------------------------------

BeadImpact analyse_bead_impact(const std::vector<TimedProfile>& profiles, double impact_t_s,
                               const Eigen::Vector2d& impact_xy_B, const geometry::Laboratory& lab,
                               const BeadImpactDef& def) {
  BeadImpact out;
  // Per (camera, laser): the last profile before the impact and the last one after it (the
  // crater has formed by then whatever its formation time).
  std::map<std::pair<int, int>, std::pair<const TimedProfile*, const TimedProfile*>> pairs;
  for (const auto& tp : profiles) {
    auto& [before, after] = pairs[{tp.profile.camera, tp.profile.laser}];
    if (tp.t_s < impact_t_s && (!before || tp.t_s > before->t_s)) before = &tp;
    if (tp.t_s > impact_t_s && (!after || tp.t_s > after->t_s)) after = &tp;
  }
  std::vector<std::string> why;
  double best_offset = INFINITY;
  for (const auto& [key, pa] : pairs) {
    const std::string name =
        "camera " + std::to_string(key.first) + " laser " + std::to_string(key.second);
    if (!pa.first || !pa.second) {
      why.push_back(name + ": no profile " + (pa.first ? "after" : "before") + " the impact");
      continue;
    }
    const auto& sheet = lab.laser(key.second);
    const Eigen::Vector3d n = sheet.normal_B.normalized(), u = sheet_axis_B(sheet);
    const Eigen::Vector3d q(impact_xy_B.x(), impact_xy_B.y(), 0.0);
    const double offset = std::abs(n.dot(q) - sheet.offset_m);
    const double s0 = u.dot(q);
    // The window of the after profile around the impact point's foot on the sheet.
    SurfaceProfile win;
    win.camera = key.first;
    win.laser = key.second;
    const auto& a = pa.second->profile;
    for (std::size_t i = 0; i < a.s_m.size(); ++i)
      if (std::abs(a.s_m[i] - s0) <= def.search_half_width_m) {
        win.s_m.push_back(a.s_m[i]);
        win.points_B.push_back(a.points_B[i]);
      }
    CraterDef cd;
    cd.max_radius_m = def.search_half_width_m;
    const auto m = measure_crater(win, &pa.first->profile, cd);
    if (!m) {
      why.push_back(name + ": no crater measure (too few points around the impact point)");
      continue;
    }
    // Surface noise: after - before over the whole profile beyond the ejecta blanket (one
    // diameter from the centre: the blanket reaches about 2 R); measure_crater's baseline rms
    // (outside the rim crests) would count the blanket as noise.
    double sq = 0;
    std::size_t k = 0;
    for (std::size_t i = 0; i < a.s_m.size(); ++i) {
      const auto zb = height_on(pa.first->profile, a.s_m[i]);
      if (!zb || std::abs(a.s_m[i] - m->centre_s_m) <= m->diameter_m) continue;
      sq += std::pow(a.points_B[i].z() - *zb, 2);
      ++k;
    }
    const double noise =
        std::max(k >= 10 ? std::sqrt(sq / static_cast<double>(k)) : m->baseline_rms_m, 1e-5);
    if (m->depth_m < def.min_depth_sigmas * noise) {
      why.push_back(name + ": no depression deeper than " + std::to_string(def.min_depth_sigmas) +
                    " x the " + std::to_string(noise * 1e3) + " mm surface noise within " +
                    std::to_string(def.search_half_width_m * 1e3) + " mm of the impact point (" +
                    std::to_string(offset * 1e3) + " mm off the sheet)");
      continue;
    }
    CraterOnSheet c;
    c.camera = key.first;
    c.laser = key.second;
    c.t_before_s = pa.first->t_s;
    c.t_after_s = pa.second->t_s;
    c.sheet_offset_m = offset;
    c.chord = *m;
    c.noise_rms_m = noise;
    const double half_chord = 0.5 * m->diameter_m;
    if (const auto ch = surface_change(pa.first->profile, a, m->centre_s_m - half_chord,
                                       m->centre_s_m + half_chord))
      c.change = *ch;
    // Axisymmetric paraboloid bowl behind the chord: the rim crest circle of radius R meets the
    // sheet at +-half_chord, so R^2 = half_chord^2 + b^2; the depth below the crest scales as
    // 1 - b^2 / R^2 along the chord; the crest height is the rim's.
    const double r2 = half_chord * half_chord + offset * offset;
    if (offset > def.max_offset_fraction * std::sqrt(r2)) {
      why.push_back(name + ": sheet " + std::to_string(offset * 1e3) +
                    " mm from the impact point, too far out on the crater for its size");
      continue;
    }
    c.diameter_m = 2.0 * std::sqrt(r2);
    c.rim_height_m = m->rim_height_m;
    c.depth_m = m->depth_below_rim_m / (1.0 - offset * offset / r2) - m->rim_height_m;
    if (offset < best_offset) {
      best_offset = offset;
      out.found = true;
      out.diameter_m = c.diameter_m;
      out.depth_m = c.depth_m;
      out.rim_height_m = c.rim_height_m;
    }
    out.sheets.push_back(c);
  }
  if (pairs.empty()) why.push_back("no laser profiles in the experiment");
  for (const auto& w : why) out.note += (out.note.empty() ? "" : "; ") + w;
  return out;
}

// ---- Settling ---------------------------------------------------------------------------------

Settling analyse_settling(const std::vector<TimedTrack>& tracks, double t_start_s, double t_stop_s,
                          const SettlingDef& def) {
  Settling out;
  struct Segment {
    double t_s, speed;
  };
  std::vector<Segment> seg;
  std::vector<double> dts;
  for (const auto& tr : tracks)
    for (std::size_t i = 1; i < tr.size(); ++i) {
      const double dt = tr[i].t_s - tr[i - 1].t_s;
      const double tm = 0.5 * (tr[i].t_s + tr[i - 1].t_s);
      if (dt <= 0 || tm < t_start_s || tm > t_stop_s) continue;
      dts.push_back(dt);
      seg.push_back(
          {tm, std::hypot(tr[i].x_px - tr[i - 1].x_px, tr[i].y_px - tr[i - 1].y_px) / dt});
    }
  if (seg.empty()) {
    out.note = "no track segments in the experiment";
    return out;
  }
  const double dt_med = median(dts);
  out.speed_threshold_px_s = def.min_displacement_px / dt_med;
  out.bin_s = def.bin_s > 0 ? def.bin_s : 3.0 * dt_med;
  const int bins = std::max(1, static_cast<int>(std::ceil((t_stop_s - t_start_s) / out.bin_s)));
  std::vector<std::vector<double>> speeds(static_cast<std::size_t>(bins));
  for (const auto& sg : seg) {
    const int b = std::clamp(static_cast<int>((sg.t_s - t_start_s) / out.bin_s), 0, bins - 1);
    speeds[static_cast<std::size_t>(b)].push_back(sg.speed);
  }
  for (int b = 0; b < bins; ++b) {
    const auto& v = speeds[static_cast<std::size_t>(b)];
    if (v.size() < def.min_segments_per_bin) continue;
    const double m = static_cast<double>(v.size());
    double moving = 0, sum = 0, sq = 0;
    for (double x : v) moving += x > out.speed_threshold_px_s, sum += x, sq += x * x;
    const double f = moving / m, mean = sum / m;
    out.t_s.push_back(t_start_s + (b + 0.5) * out.bin_s);
    out.fraction_moving.push_back(f);
    // Binomial; at f = 0 or 1 the rule-of-three-like floor 1 / (m + 1) keeps it nonzero.
    out.fraction_sigma.push_back(std::max(std::sqrt(f * (1 - f) / m), 1.0 / (m + 1)));
    out.mean_speed_px_s.push_back(mean);
    out.mean_speed_sigma_px_s.push_back(std::sqrt(std::max(0.0, sq / m - mean * mean) / m));
    out.segments.push_back(v.size());
  }
  if (out.t_s.empty()) {
    out.note = "fewer than " + std::to_string(def.min_segments_per_bin) +
               " track segments in every time bin";
    return out;
  }
  // Settled: the first bin from which the fraction stays below the threshold to the end.
  const double f0 = def.fraction_threshold;
  std::size_t first = out.t_s.size();
  for (std::size_t i = out.t_s.size(); i-- > 0;) {
    if (out.fraction_moving[i] >= f0) break;
    first = i;
  }
  if (first == out.t_s.size()) {
    out.note = "not settled: the moving fraction is " + std::to_string(out.fraction_moving.back()) +
               " at the end (threshold " + std::to_string(f0) + ")";
    return out;
  }
  if (first == 0) {
    out.note = "settled from the first time bin: the settling time is at most " +
               std::to_string(out.t_s[0] - t_start_s) + " s after the start";
    out.settled = true;
    out.settling_time_s = out.t_s[0];
    out.settling_time_sigma_s = out.bin_s / std::sqrt(12.0);
    return out;
  }
  // Linear interpolation of the crossing between the last bin above and the first below; its
  // uncertainty from the binomial sigma of the two fractions through the interpolation, and the
  // bin width (uniform, sigma = width / sqrt(12)) in quadrature.
  const std::size_t a = first - 1, b = first;
  const double fa = out.fraction_moving[a], fb = out.fraction_moving[b];
  const double ta = out.t_s[a], tb = out.t_s[b];
  const double lam = (fa - f0) / (fa - fb);
  out.settled = true;
  out.settling_time_s = ta + lam * (tb - ta);
  const double dtdf = (tb - ta) / (fa - fb);
  const double sa = (1 - lam) * out.fraction_sigma[a], sb = lam * out.fraction_sigma[b];
  out.settling_time_sigma_s =
      std::sqrt(dtdf * dtdf * (sa * sa + sb * sb) + out.bin_s * out.bin_s / 12.0);
  return out;
}

namespace {

struct LineFit {
  bool ok = false;
  double slope = NAN, slope_sigma = NAN;
};

// Weighted least squares y = a + b t; sigma(b) from the weights, scaled by sqrt(chi^2 / dof)
// where the scatter exceeds the weights (the per-bin errors leave something out).
LineFit fit_line(const std::vector<double>& t, const std::vector<double>& y,
                 const std::vector<double>& sigma) {
  double sw = 0, st = 0, sy = 0, stt = 0, sty = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (!std::isfinite(y[i]) || !(sigma[i] > 0)) continue;
    const double w = 1.0 / (sigma[i] * sigma[i]);
    sw += w, st += w * t[i], sy += w * y[i], stt += w * t[i] * t[i], sty += w * t[i] * y[i];
    ++n;
  }
  LineFit f;
  const double det = sw * stt - st * st;
  if (n < 2 || !(det > 0)) return f;
  f.slope = (sw * sty - st * sy) / det;
  const double a = (sy - f.slope * st) / sw;
  double chi2 = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (!std::isfinite(y[i]) || !(sigma[i] > 0)) continue;
    const double r = (y[i] - a - f.slope * t[i]) / sigma[i];
    chi2 += r * r;
  }
  const double scale = n > 2 ? std::max(1.0, chi2 / static_cast<double>(n - 2)) : 1.0;
  f.slope_sigma = std::sqrt(sw / det * scale);
  f.ok = true;
  return f;
}

}  // namespace

Segregation analyse_segregation(const std::vector<SizedGrainPoint>& points, double t_start_s,
                                double t_stop_s, const SegregationDef& def) {
  const auto& edges = def.class_edges_m;
  if (edges.size() < 2) throw std::invalid_argument("segregation: fewer than two class edges");
  for (std::size_t i = 1; i < edges.size(); ++i)
    if (!(edges[i] > edges[i - 1]))
      throw std::invalid_argument("segregation: class edges must be strictly ascending");
  Segregation out;
  out.class_edges_m = edges;
  out.classes = edges.size() - 1;
  const std::size_t nc = out.classes;
  const double span = t_stop_s - t_start_s;
  out.bin_s = def.bin_s > 0 ? def.bin_s : span / 8.0;
  if (!(span > 0) || !(out.bin_s > 0)) {
    out.note = "empty time range";
    return out;
  }
  const std::size_t bins =
      std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(span / out.bin_s - 1e-9)));
  std::vector<double> sum(bins * nc, 0.0), sum2(bins * nc, 0.0);
  out.count.assign(bins * nc, 0);
  std::size_t used = 0;
  for (const auto& p : points) {
    if (!(p.t_s >= t_start_s && p.t_s <= t_stop_s) || !std::isfinite(p.z_m) || !(p.diameter_m > 0))
      continue;
    const std::size_t b =
        std::min(bins - 1, static_cast<std::size_t>((p.t_s - t_start_s) / out.bin_s));
    const auto it = std::upper_bound(edges.begin() + 1, edges.end() - 1, p.diameter_m);
    const std::size_t c = static_cast<std::size_t>(it - (edges.begin() + 1));
    sum[b * nc + c] += p.z_m;
    sum2[b * nc + c] += p.z_m * p.z_m;
    ++out.count[b * nc + c];
    ++used;
  }
  out.mean_height_m.assign(bins * nc, NAN);
  out.mean_height_sigma_m.assign(bins * nc, NAN);
  for (std::size_t k = 0; k < bins * nc; ++k) {
    const double n = static_cast<double>(out.count[k]);
    if (out.count[k] < std::max<std::size_t>(def.min_per_cell, 2)) continue;
    const double m = sum[k] / n;
    const double var = std::max(0.0, (sum2[k] - n * m * m) / (n - 1));
    out.mean_height_m[k] = m;
    out.mean_height_sigma_m[k] = std::sqrt(var / n);
  }
  for (std::size_t b = 0; b < bins; ++b) {
    out.t_s.push_back(t_start_s + (b + 0.5) * span / static_cast<double>(bins));
    const double lo = out.mean_height_m[b * nc], hi = out.mean_height_m[b * nc + nc - 1];
    const double slo = out.mean_height_sigma_m[b * nc],
                 shi = out.mean_height_sigma_m[b * nc + nc - 1];
    out.height_difference_m.push_back(hi - lo);  // NaN where either is
    out.height_difference_sigma_m.push_back(std::hypot(slo, shi));
  }
  for (std::size_t c = 0; c < nc; ++c) {
    std::vector<double> y, sy;
    for (std::size_t b = 0; b < bins; ++b) {
      y.push_back(out.mean_height_m[b * nc + c]);
      sy.push_back(out.mean_height_sigma_m[b * nc + c]);
    }
    const LineFit f = fit_line(out.t_s, y, sy);
    out.class_rate_m_s.push_back(f.slope);
    out.class_rate_sigma_m_s.push_back(f.slope_sigma);
  }
  std::size_t both = 0;
  for (double d : out.height_difference_m) both += std::isfinite(d);
  if (nc < 2) {
    out.note = "one size class: no segregation trend";
  } else if (both < def.min_bins_for_fit) {
    out.note = std::to_string(both) + " time bins hold both the smallest and the largest class (" +
               std::to_string(used) + " grain positions in 3D); the trend needs " +
               std::to_string(def.min_bins_for_fit);
  } else {
    const LineFit f = fit_line(out.t_s, out.height_difference_m, out.height_difference_sigma_m);
    out.fitted = f.ok;
    out.trend_m_s = f.slope;
    out.trend_sigma_m_s = f.slope_sigma;
    if (!f.ok) out.note = "the trend fit is singular";
  }
  return out;
}

void add_track_rates(Segregation& s, const std::vector<Track3d>& tracks, double t_start_s,
                     double t_stop_s, std::size_t min_track_points, double min_span_s) {
  const auto& edges = s.class_edges_m;
  if (edges.size() < 2) throw std::invalid_argument("segregation: fewer than two class edges");
  const std::size_t nc = edges.size() - 1;
  std::vector<double> sum(nc, 0.0), sum2(nc, 0.0);
  s.track_class_tracks.assign(nc, 0);
  for (const auto& t : tracks) {
    Track3d w;
    for (const auto& p : t.points)
      if (p.t_s >= t_start_s && p.t_s <= t_stop_s) w.points.push_back(p);
    if (w.points.size() < std::max<std::size_t>(2, min_track_points) ||
        w.points.back().t_s - w.points.front().t_s < min_span_s)
      continue;
    fit_track_velocity(w);
    if (!w.has_velocity) continue;
    const auto it = std::upper_bound(edges.begin() + 1, edges.end() - 1, w.diameter_m);
    const std::size_t c = static_cast<std::size_t>(it - (edges.begin() + 1));
    sum[c] += w.v_B_m_s.z();
    sum2[c] += w.v_B_m_s.z() * w.v_B_m_s.z();
    ++s.track_class_tracks[c];
  }
  s.track_class_rate_m_s.assign(nc, NAN);
  s.track_class_rate_sigma_m_s.assign(nc, NAN);
  for (std::size_t c = 0; c < nc; ++c) {
    const double n = static_cast<double>(s.track_class_tracks[c]);
    if (n < 2) continue;
    const double m = sum[c] / n;
    s.track_class_rate_m_s[c] = m;
    s.track_class_rate_sigma_m_s[c] = std::sqrt(std::max(0.0, (sum2[c] - n * m * m) / (n - 1)) / n);
  }
  s.track_fitted = nc >= 2 && std::isfinite(s.track_class_rate_m_s.front()) &&
                   std::isfinite(s.track_class_rate_m_s.back());
  if (s.track_fitted) {
    s.track_trend_m_s = s.track_class_rate_m_s.back() - s.track_class_rate_m_s.front();
    s.track_trend_sigma_m_s =
        std::hypot(s.track_class_rate_sigma_m_s.back(), s.track_class_rate_sigma_m_s.front());
  }
}

}  // namespace aosat::reconstruct
