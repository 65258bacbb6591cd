// The fit (fit.hpp, docs/fit.md): objective, BOBYQA through NLopt, quadratic uncertainty, plan.
#include "aosat/fit/fit.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <nlopt.hpp>
#include <sstream>

namespace aosat::fit {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// Physical range of a parameter: (lo, hi] when lo_open, [lo, hi] otherwise. The twin validates
// the same ranges (twin/src/defs.cpp validate_material); default bounds are where a regolith
// simulant is expected (Schwartz et al. 2012 and Yu et al. 2014 used e_n 0.1-0.9, mu_s 0.2-1.3,
// mu_r up to ~0.5 for lunar/asteroid simulants).
struct Known {
  const char* name;
  double lo, hi;
  bool lo_open;
  double bound_lo, bound_hi;
  const char* range_text;
};
const std::vector<Known>& known() {
  static const std::vector<Known> k = {
      {"e_n", 0.0, 1.0, true, 0.05, 1.0, "in (0, 1]"},
      {"e_t", 0.0, 1.0, true, 0.05, 1.0, "in (0, 1]"},
      {"mu_s", 0.0, kInf, false, 0.05, 1.5, ">= 0"},
      {"mu_r", 0.0, kInf, false, 0.0, 0.5, ">= 0"},
      {"mu_t", 0.0, kInf, false, 0.0, 0.5, ">= 0"},
      {"surface_energy_j_m2", 0.0, kInf, false, 0.0, 0.1, ">= 0"},
  };
  return k;
}
const Known& known_named(const std::string& name) {
  for (const auto& k : known())
    if (name == k.name) return k;
  std::string list;
  for (const auto& k : known()) list += (list.empty() ? "" : ", ") + std::string(k.name);
  throw FitError("unknown parameter '" + name + "' (the fit knows " + list + ")");
}
bool inside(const Known& k, double v) {
  if (!std::isfinite(v)) return false;
  return (k.lo_open ? v > k.lo : v >= k.lo) && v <= k.hi;
}

std::string num(double v) {
  std::ostringstream os;
  os.precision(6);
  os << v;
  return os.str();
}

// Pseudo-inverse of a symmetric positive part: variance directions with eigenvalue above the
// threshold only; which parameters lean on a flat direction (weight > 1 %).
struct PseudoInverse {
  Eigen::MatrixXd inverse;
  std::vector<bool> on_flat;
};
PseudoInverse positive_inverse(const Eigen::MatrixXd& h, const std::vector<bool>& significant) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(h);
  const auto& lam = es.eigenvalues();
  const auto& v = es.eigenvectors();
  const Eigen::Index p = h.rows();
  PseudoInverse r{Eigen::MatrixXd::Zero(p, p), std::vector<bool>(std::size_t(p), false)};
  for (Eigen::Index k = 0; k < p; ++k) {
    if (significant[std::size_t(k)] && lam(k) > 0) {
      r.inverse += v.col(k) * v.col(k).transpose() / lam(k);
    } else {
      for (Eigen::Index i = 0; i < p; ++i)
        if (v(i, k) * v(i, k) > 0.01) r.on_flat[std::size_t(i)] = true;
    }
  }
  return r;
}

// Fills sigma, intervals, covariance and correlation from a covariance in scaled units.
void finish_uncertainty(const std::vector<Parameter>& ps, const std::vector<double>& best,
                        const Eigen::MatrixXd& cov_u, const std::vector<bool>& on_flat,
                        const std::string& flat_note, Uncertainty& u) {
  const std::size_t p = ps.size();
  u.sigma.assign(p, kNaN);
  u.constrained.assign(p, false);
  u.notes.assign(p, "");
  u.lower1.resize(p);
  u.upper1.resize(p);
  u.lower2.resize(p);
  u.upper2.resize(p);
  u.covariance.assign(p, std::vector<double>(p, kNaN));
  u.correlation.assign(p, std::vector<double>(p, kNaN));
  for (std::size_t i = 0; i < p; ++i) {
    const double range = ps[i].upper - ps[i].lower;
    const double su = std::sqrt(std::max(0.0, cov_u(Eigen::Index(i), Eigen::Index(i))));
    if (on_flat[i]) {
      u.notes[i] = ps[i].name + ": not constrained by these experiments (" + flat_note +
                   "); its interval is its bounds";
    } else if (!(su > 0) || 4.0 * su >= 1.0) {
      u.notes[i] = ps[i].name + ": not constrained by these experiments (its 2-sigma interval, +-" +
                   num(2 * su * range) + ", is as wide as its bounds [" + num(ps[i].lower) + ", " +
                   num(ps[i].upper) + "]); its interval is its bounds";
    } else {
      u.constrained[i] = true;
      u.sigma[i] = su * range;
    }
    if (u.constrained[i]) {
      u.lower1[i] = std::max(ps[i].lower, best[i] - u.sigma[i]);
      u.upper1[i] = std::min(ps[i].upper, best[i] + u.sigma[i]);
      u.lower2[i] = std::max(ps[i].lower, best[i] - 2 * u.sigma[i]);
      u.upper2[i] = std::min(ps[i].upper, best[i] + 2 * u.sigma[i]);
    } else {
      u.lower1[i] = u.lower2[i] = ps[i].lower;
      u.upper1[i] = u.upper2[i] = ps[i].upper;
    }
  }
  for (std::size_t i = 0; i < p; ++i)
    for (std::size_t j = 0; j < p; ++j) {
      if (!u.constrained[i] || !u.constrained[j]) continue;
      const double ri = ps[i].upper - ps[i].lower, rj = ps[j].upper - ps[j].lower;
      const double c = cov_u(Eigen::Index(i), Eigen::Index(j));
      u.covariance[i][j] = c * ri * rj;
      u.correlation[i][j] = c / std::sqrt(cov_u(Eigen::Index(i), Eigen::Index(i)) *
                                          cov_u(Eigen::Index(j), Eigen::Index(j)));
    }
}

std::vector<double> to_unit(const std::vector<Parameter>& ps, const std::vector<double>& x) {
  std::vector<double> u(ps.size());
  for (std::size_t i = 0; i < ps.size(); ++i)
    u[i] = (x[i] - ps[i].lower) / (ps[i].upper - ps[i].lower);
  return u;
}
std::vector<double> from_unit(const std::vector<Parameter>& ps, const std::vector<double>& u) {
  std::vector<double> x(ps.size());
  for (std::size_t i = 0; i < ps.size(); ++i) {
    // the bounds themselves exactly (lower + 1 * range may round past upper)
    x[i] = u[i] <= 0 ? ps[i].lower
                     : (u[i] >= 1 ? ps[i].upper : ps[i].lower + u[i] * (ps[i].upper - ps[i].lower));
  }
  return x;
}

}  // namespace

std::vector<std::string> known_parameters() {
  std::vector<std::string> n;
  for (const auto& k : known()) n.emplace_back(k.name);
  return n;
}

Parameter default_bounds(const std::string& name) {
  const Known& k = known_named(name);
  return {name, k.bound_lo, k.bound_hi};
}

void check_physical_value(const std::string& name, double value) {
  const Known& k = known_named(name);
  if (!inside(k, value))
    throw FitError("parameter " + name + " = " + num(value) + " is outside its physical range (" +
                   name + " " + k.range_text + ")");
}

void check_physical(const Parameter& p) {
  const Known& k = known_named(p.name);
  for (const auto& [what, v] : {std::pair{"lower", p.lower}, std::pair{"upper", p.upper}})
    if (!inside(k, v))
      throw FitError("parameter " + p.name + ": " + what + " bound " + num(v) +
                     " is outside its physical range (" + p.name + " " + k.range_text + ")");
  if (!(p.lower < p.upper))
    throw FitError("parameter " + p.name + ": lower bound " + num(p.lower) +
                   " is not below the upper bound " + num(p.upper));
}

// ---- objective ------------------------------------------------------------------------------

EnsembleStats ensemble_stats(const std::vector<std::vector<double>>& members) {
  EnsembleStats s;
  if (members.empty()) return s;
  const std::size_t n = members.front().size();
  s.mean.assign(n, kNaN);
  s.scatter.assign(n, kNaN);
  for (std::size_t i = 0; i < n; ++i) {
    double sum = 0;
    int k = 0;
    for (const auto& m : members)
      if (i < m.size() && std::isfinite(m[i])) {
        sum += m[i];
        ++k;
      }
    if (k == 0) continue;
    const double mean = sum / k;
    double ss = 0;  // two-pass: no cancellation when the scatter is tiny against the mean
    for (const auto& m : members)
      if (i < m.size() && std::isfinite(m[i])) ss += (m[i] - mean) * (m[i] - mean);
    s.mean[i] = mean;
    if (k > 1) s.scatter[i] = std::sqrt(ss / (k - 1));
  }
  return s;
}

double expected_chi2_per_dof(int n) {
  return n > 3 ? double(n - 1) / double(n - 3) : kInf;
}

Residuals residuals(const std::vector<SeriesEnsemble>& series, const ObjectiveOptions& options) {
  Residuals out;
  for (const auto& s : series) {
    const bool summarised = s.members.empty() && s.ensemble > 0;
    const int n = summarised ? s.ensemble : int(s.members.size());
    if (n < 2)
      throw FitError(s.experiment + " " + s.name + ": an ensemble of " + std::to_string(n) +
                     " bed(s) has no bed-to-bed scatter (at least 2; 6 or more for a chi2 "
                     "near its expectation)");
    if (out.ensemble == 0) out.ensemble = n;
    const EnsembleStats st =
        summarised ? EnsembleStats{s.mean, s.scatter} : ensemble_stats(s.members);
    SeriesResidual r;
    r.experiment = s.experiment;
    r.name = s.name;
    double peak = 0;
    for (double v : s.observed)
      if (std::isfinite(v)) peak = std::max(peak, std::abs(v));
    const auto f = options.floor_fraction_of_peak.find(s.name);
    r.sigma_floor = f == options.floor_fraction_of_peak.end() ? 0.0 : f->second * peak;
    r.normalised.assign(s.observed.size(), kNaN);
    const double inflate = 1.0 + 1.0 / double(n);
    for (std::size_t i = 0; i < s.observed.size(); ++i) {
      if (i >= st.mean.size() || !std::isfinite(s.observed[i]) || !std::isfinite(st.mean[i]))
        continue;
      const double sd = std::isfinite(st.scatter[i]) ? st.scatter[i] : 0.0;
      const double so = i < s.observed_sigma.size() ? s.observed_sigma[i] : 0.0;
      const double var = so * so + inflate * sd * sd + r.sigma_floor * r.sigma_floor;
      if (!(var > 0)) continue;
      const double z = (s.observed[i] - st.mean[i]) / std::sqrt(var);
      r.normalised[i] = z;
      r.chi2 += z * z;
      ++r.points;
    }
    out.chi2 += r.chi2;
    out.points += r.points;
    out.series.push_back(std::move(r));
  }
  if (out.points == 0)
    throw FitError("no observable with both a telemetry value and a twin value: nothing to fit");
  return out;
}

// ---- the fit --------------------------------------------------------------------------------

FitResult fit(const std::vector<Parameter>& ps, const Objective& objective, const FitOptions& o) {
  if (ps.empty()) throw FitError("no parameters to fit");
  for (const auto& p : ps) check_physical(p);
  const std::size_t n = ps.size();
  FitResult r;
  r.parameters = ps;
  std::vector<double> u(n, 0.5);
  if (!o.start.empty()) {
    if (o.start.size() != n) throw FitError("start: one value per parameter");
    u = to_unit(ps, o.start);
    for (std::size_t i = 0; i < n; ++i)
      if (!(u[i] >= 0 && u[i] <= 1))
        throw FitError("start: " + ps[i].name + " = " + num(o.start[i]) + " is outside its bounds");
  }
  std::exception_ptr failure;
  auto evaluate = [&](const std::vector<double>& uu, const std::string& stage) {
    Evaluation e = objective(from_unit(ps, uu), stage);
    e.x = from_unit(ps, uu);
    e.stage = stage;
    r.evaluations.push_back(e);
    return e.chi2;
  };
  const nlopt::algorithm algo = nlopt::LN_BOBYQA;  // Powell 2009, derivative-free, bounded
  nlopt::opt opt(algo, unsigned(n));
  opt.set_lower_bounds(std::vector<double>(n, 0.0));
  opt.set_upper_bounds(std::vector<double>(n, 1.0));
  opt.set_xtol_abs(o.xtol);
  opt.set_maxeval(o.max_evaluations);
  opt.set_initial_step(o.initial_step);
  struct Ctx {
    decltype(evaluate)* eval;
    std::exception_ptr* failure;
    nlopt::opt* opt;
  } ctx{&evaluate, &failure, &opt};
  opt.set_min_objective(
      [](const std::vector<double>& x, std::vector<double>&, void* data) -> double {
        auto* c = static_cast<Ctx*>(data);
        try {
          return (*c->eval)(x, "optimise");
        } catch (...) {
          *c->failure = std::current_exception();
          c->opt->force_stop();
          return HUGE_VAL;
        }
      },
      &ctx);
  double minf = 0;
  nlopt::result res = nlopt::FAILURE;
  try {
    res = opt.optimize(u, minf);
  } catch (const nlopt::forced_stop&) {
  } catch (const nlopt::roundoff_limited&) {
    res = nlopt::ROUNDOFF_LIMITED;
  } catch (const std::exception& e) {
    if (!failure) throw FitError(std::string("NLopt: ") + e.what());
  }
  if (failure) std::rethrow_exception(failure);
  switch (res) {
    case nlopt::XTOL_REACHED:
      r.stop_reason = "xtol reached (step < " + num(o.xtol) + " of each range)";
      break;
    case nlopt::MAXEVAL_REACHED:
      r.stop_reason = "max evaluations reached (" + std::to_string(o.max_evaluations) + ")";
      break;
    case nlopt::FTOL_REACHED:
      r.stop_reason = "ftol reached";
      break;
    case nlopt::ROUNDOFF_LIMITED:
      r.stop_reason = "roundoff limited";
      break;
    default:
      r.stop_reason = "NLopt result " + std::to_string(int(res));
      break;
  }
  r.stop_reason = "BOBYQA: " + r.stop_reason;

  // the best so far, then the design around it: +-h on each axis (one-sided at a bound), and
  // one corner per pair, so that a full quadratic is determined even if the optimiser's own
  // points lie on a line.
  auto best_index = [&] {
    std::size_t b = 0;
    for (std::size_t i = 1; i < r.evaluations.size(); ++i)
      if (r.evaluations[i].chi2 < r.evaluations[b].chi2) b = i;
    return b;
  };
  const std::vector<double> ub = to_unit(ps, r.evaluations[best_index()].x);
  const double h = o.hessian_step;
  auto step_dir = [&](std::size_t i, double s) {
    return (ub[i] + s * h > 1.0 || ub[i] + s * h < 0.0) ? -s : s;
  };
  std::vector<std::vector<double>> design;
  for (std::size_t i = 0; i < n; ++i) {
    for (double s : {-1.0, 1.0}) {
      std::vector<double> d = ub;
      if (ub[i] + s * h < 0.0 || ub[i] + s * h > 1.0)
        d[i] = ub[i] - s * 2 * h;  // one-sided: two steps inwards
      else
        d[i] = ub[i] + s * h;
      design.push_back(d);
    }
  }
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j) {
      std::vector<double> d = ub;
      d[i] += step_dir(i, 1.0) * h;
      d[j] += step_dir(j, 1.0) * h;
      design.push_back(d);
    }
  for (auto& d : design) {
    for (auto& v : d) v = std::clamp(v, 0.0, 1.0);
    evaluate(d, "hessian");
  }
  const std::size_t b = best_index();
  r.best = r.evaluations[b].x;
  r.chi2 = r.evaluations[b].chi2;
  r.points = r.evaluations[b].points;
  r.uncertainty = fit_uncertainty(ps, r.best, r.evaluations, h);
  return r;
}

Uncertainty fit_uncertainty(const std::vector<Parameter>& ps, const std::vector<double>& best,
                            const std::vector<Evaluation>& evals, double step) {
  const std::size_t p = ps.size();
  const std::vector<double> ub = to_unit(ps, best);
  const std::size_t nq = 1 + p + p * (p + 1) / 2;
  // distinct evaluations near the best
  std::vector<std::pair<std::vector<double>, double>> near;
  for (const auto& e : evals) {
    if (!std::isfinite(e.chi2)) continue;
    const auto uu = to_unit(ps, e.x);
    double dmax = 0;
    for (std::size_t i = 0; i < p; ++i) dmax = std::max(dmax, std::abs(uu[i] - ub[i]));
    if (dmax > 2.5 * step + 1e-12) continue;
    bool seen = false;
    for (const auto& [x, c] : near) seen = seen || x == uu;
    if (!seen) near.emplace_back(uu, e.chi2);
  }
  Uncertainty u;
  u.points_used = near.size();
  if (near.size() < nq) {
    finish_uncertainty(ps, best, Eigen::MatrixXd::Zero(Eigen::Index(p), Eigen::Index(p)),
                       std::vector<bool>(p, true),
                       "only " + std::to_string(near.size()) + " evaluations near the best, " +
                           std::to_string(nq) + " needed for a quadratic",
                       u);
    return u;
  }
  // columns: 1, d_i, d_i d_j (i <= j); chi2 = c + g.d + 1/2 d^T H d
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(Eigen::Index(near.size()), Eigen::Index(nq));
  Eigen::VectorXd y = Eigen::VectorXd::Zero(Eigen::Index(near.size()));
  for (std::size_t r = 0; r < near.size(); ++r) {
    std::vector<double> d(p);
    for (std::size_t i = 0; i < p; ++i) d[i] = (near[r].first[i] - ub[i]) / step;  // O(1) columns
    Eigen::Index c = 0;
    a(Eigen::Index(r), c++) = 1.0;
    for (std::size_t i = 0; i < p; ++i) a(Eigen::Index(r), c++) = d[i];
    for (std::size_t i = 0; i < p; ++i)
      for (std::size_t j = i; j < p; ++j) a(Eigen::Index(r), c++) = d[i] * d[j];
    y(Eigen::Index(r)) = near[r].second;
  }
  const Eigen::VectorXd coef = a.colPivHouseholderQr().solve(y);
  const Eigen::Index dof = Eigen::Index(near.size()) - Eigen::Index(nq);
  // residual scatter of the quadratic (the ensemble's noise on chi2, and the cubic terms)
  const double rss = (a * coef - y).squaredNorm();
  const double noise = dof > 0 ? std::sqrt(rss / double(dof)) : 0.0;
  Eigen::MatrixXd hs =
      Eigen::MatrixXd::Zero(Eigen::Index(p), Eigen::Index(p));  // Hessian in units of step
  {
    Eigen::Index c = 1 + Eigen::Index(p);
    for (std::size_t i = 0; i < p; ++i)
      for (std::size_t j = i; j < p; ++j) {
        const double v = coef(c++);
        if (i == j)
          hs(Eigen::Index(i), Eigen::Index(i)) = 2.0 * v;
        else
          hs(Eigen::Index(i), Eigen::Index(j)) = hs(Eigen::Index(j), Eigen::Index(i)) = v;
      }
  }
  // An eigen-direction is significant when chi2 rises over one design step by more than 3x the
  // quadratic's residual scatter (the ensemble's noise on chi2, and the cubic terms): a smaller
  // rise is noise, not curvature. A weak but real curvature passes, and the 2-sigma rule of
  // finish_uncertainty then decides whether the interval says anything.
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(hs);
  std::vector<bool> significant(p);
  for (std::size_t k = 0; k < p; ++k) {
    const double rise = 0.5 * es.eigenvalues()(Eigen::Index(k));
    significant[k] = rise > 3.0 * noise && rise > 0.0;
  }
  const PseudoInverse pi = positive_inverse(hs, significant);
  // back to unit scale: H_u = H_s / step^2, cov_u = 2 H_u^-1
  const Eigen::MatrixXd cov_u = 2.0 * pi.inverse * step * step;
  finish_uncertainty(ps, best, cov_u, pi.on_flat,
                     "its curvature is insignificant: chi2 changes by less than 3 x the "
                     "quadratic's scatter, " +
                         num(3 * noise) + ", over a step of " + num(step) + " of its range",
                     u);
  return u;
}

// ---- plan -----------------------------------------------------------------------------------

Plan plan(const std::vector<Parameter>& ps, const std::vector<double>& at, const Predictor& predict,
          double step) {
  if (ps.empty()) throw FitError("no parameters to plan for");
  if (at.size() != ps.size()) throw FitError("plan: one value per parameter");
  for (std::size_t i = 0; i < ps.size(); ++i) {
    check_physical(ps[i]);
    check_physical_value(ps[i].name, at[i]);
  }
  const std::size_t p = ps.size();
  Plan pl;
  pl.parameters = ps;
  pl.at = at;
  const Prediction p0 = predict(at);
  ++pl.evaluations;
  const std::size_t m = p0.model.size();
  Eigen::MatrixXd j = Eigen::MatrixXd::Zero(Eigen::Index(m), Eigen::Index(p));
  const std::vector<double> u0 = to_unit(ps, at);
  for (std::size_t k = 0; k < p; ++k) {
    std::vector<double> up = u0, dn = u0;
    up[k] = std::min(1.0, u0[k] + step);
    dn[k] = std::max(0.0, u0[k] - step);
    const Prediction a = predict(from_unit(ps, up)), b = predict(from_unit(ps, dn));
    pl.evaluations += 2;
    if (a.model.size() != m || b.model.size() != m)
      throw FitError("plan: the prediction changed length between parameter values");
    for (std::size_t i = 0; i < m; ++i) {
      const double s = p0.sigma[i];
      if (!(s > 0) || !std::isfinite(a.model[i]) || !std::isfinite(b.model[i])) continue;
      j(Eigen::Index(i), Eigen::Index(k)) = (a.model[i] - b.model[i]) / (up[k] - dn[k]) / s;
    }
  }
  const Eigen::MatrixXd f = j.transpose() * j;  // per unit of each range
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(f);
  const double lmax = std::max(es.eigenvalues().maxCoeff(), 0.0);
  std::vector<bool> significant(p);
  for (std::size_t k = 0; k < p; ++k)
    significant[k] = es.eigenvalues()(Eigen::Index(k)) > std::max(1e-12 * lmax, 1e-300);
  const PseudoInverse pi = positive_inverse(f, significant);
  Uncertainty u;
  finish_uncertainty(ps, at, pi.inverse, pi.on_flat,
                     "its observables do not change with it (Fisher information 0)", u);
  pl.fisher.assign(p, std::vector<double>(p));
  for (std::size_t a = 0; a < p; ++a)
    for (std::size_t b = 0; b < p; ++b)
      pl.fisher[a][b] = f(Eigen::Index(a), Eigen::Index(b)) /
                        ((ps[a].upper - ps[a].lower) * (ps[b].upper - ps[b].lower));
  pl.covariance = u.covariance;
  pl.correlation = u.correlation;
  pl.sigma = u.sigma;
  pl.constrained = u.constrained;
  pl.notes = u.notes;
  return pl;
}

}  // namespace aosat::fit
