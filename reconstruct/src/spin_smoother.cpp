// Multiplicative EKF + RTS smoother for the spin state (see spin_smoother.hpp for sources).
//
// Error state (21): dtheta (body-frame attitude error, q = q_hat * Exp(dtheta)), domega, dalpha
// (alpha = omega_dot), gyro biases A/B, accelerometer biases A/B (sensor axes).
// Dynamics: omega_dot is a random walk driven by white jerk (a constant-acceleration model,
// Bar-Shalom, Li & Kirubarajan 2001, "Estimation with Applications to Tracking and Navigation",
// sec. 6.3.3), so no inertia tensor is needed; biases are random walks.
// Measurements, per filter step (IMU samples are binned per step after spike rejection, then
// averaged: the mean of n samples has variance sigma^2/n):
//   gyro_i  = R_i (omega + alpha tau) + bg_i
//   accel_i = R_i (w x (w x r_i) + alpha x r_i) + ba_i,   w = omega + alpha tau
//     (specific force of a point fixed in a body whose centre of mass is in free fall; gravity
//      gradient and drag are below 1e-6 m/s^2 at 0.1 m in LEO and are neglected)
//   ADCS rate = omega + alpha tau,   ADCS attitude = q Exp(w tau)
// where tau is the offset of the (mean) sample time from the step time.
#include "aosat/reconstruct/spin_smoother.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace aosat::reconstruct {
namespace {

constexpr int kN = SpinState::kN;
using Mat = SpinState::Cov;
using Vec = Eigen::Matrix<double, kN, 1>;
using H3 = Eigen::Matrix<double, 3, kN>;
enum Block { kAtt = 0, kOmega = 3, kAlpha = 6, kBg0 = 9, kBg1 = 12, kBa0 = 15, kBa1 = 18 };

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

// Rotation vector -> unit quaternion, and back (small-angle safe).
Eigen::Quaterniond exp_q(const Eigen::Vector3d& phi) {
  const double a = phi.norm();
  if (a < 1e-12)
    return Eigen::Quaterniond(1.0, 0.5 * phi.x(), 0.5 * phi.y(), 0.5 * phi.z()).normalized();
  return Eigen::Quaterniond(Eigen::AngleAxisd(a, phi / a));
}
Eigen::Vector3d log_q(Eigen::Quaterniond q) {
  if (q.w() < 0) q.coeffs() = -q.coeffs();  // shortest rotation
  const Eigen::AngleAxisd aa(q.normalized());
  return aa.angle() * aa.axis();
}

struct Nominal {
  double t = 0;
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  Eigen::Vector3d w = Eigen::Vector3d::Zero();
  Eigen::Vector3d alpha = Eigen::Vector3d::Zero();
  Eigen::Vector3d bg[2] = {Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  Eigen::Vector3d ba[2] = {Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
};

void inject(Nominal& x, const Vec& d) {
  x.q = (x.q * exp_q(d.segment<3>(kAtt))).normalized();
  x.w += d.segment<3>(kOmega);
  x.alpha += d.segment<3>(kAlpha);
  x.bg[0] += d.segment<3>(kBg0);
  x.bg[1] += d.segment<3>(kBg1);
  x.ba[0] += d.segment<3>(kBa0);
  x.ba[1] += d.segment<3>(kBa1);
}

Vec difference(const Nominal& a, const Nominal& b) {  // a [-] b
  Vec d;
  d.segment<3>(kAtt) = log_q(b.q.conjugate() * a.q);
  d.segment<3>(kOmega) = a.w - b.w;
  d.segment<3>(kAlpha) = a.alpha - b.alpha;
  d.segment<3>(kBg0) = a.bg[0] - b.bg[0];
  d.segment<3>(kBg1) = a.bg[1] - b.bg[1];
  d.segment<3>(kBa0) = a.ba[0] - b.ba[0];
  d.segment<3>(kBa1) = a.ba[1] - b.ba[1];
  return d;
}

class Model {
 public:
  Model(const geometry::Laboratory& lab, const SpinSmootherDef& def,
        const std::vector<SpinCommand>& commands)
      : def_(def) {
    if (lab.imus.size() < 2)
      throw std::invalid_argument("spin smoother: geometry has fewer than 2 IMUs");
    for (int i = 0; i < 2; ++i) {
      r_[i] = lab.imus[i].position_B;
      R_[i] = lab.imus[i].R_sensor_from_B;
    }
    for (const auto& c : commands)
      if (std::isfinite(c.t_s) && std::isfinite(c.target_rpm)) cmds_.push_back(c);
    std::sort(cmds_.begin(), cmds_.end(),
              [](const auto& a, const auto& b) { return a.t_s < b.t_s; });
    for (const auto& c : cmds_) cmd_t_.push_back(c.t_s);
  }

  bool in_manoeuvre(double t) const {
    for (double tc : cmd_t_)
      if (t >= tc && t <= tc + def_.manoeuvre_window_s) return true;
    return false;
  }

  Nominal propagate(const Nominal& x, double dt) const {
    Nominal y = x;
    y.t = x.t + dt;
    y.q = (x.q * exp_q(x.w * dt + 0.5 * x.alpha * dt * dt)).normalized();
    y.w = x.w + x.alpha * dt;
    return y;
  }

  // State transition and process noise from x (at t) over dt; impulse_h >= 0 adds a jerk impulse
  // that many seconds before the end of the step (alpha += u, omega += u h, theta += u h^2/2).
  void transition(const Nominal& x, double dt, double impulse_h, Mat& phi, Mat& q) const {
    Mat f = Mat::Zero();
    f.block<3, 3>(kAtt, kAtt) = -skew(x.w);
    f.block<3, 3>(kAtt, kOmega).setIdentity();
    f.block<3, 3>(kOmega, kAlpha).setIdentity();
    const Mat fdt = f * dt;
    phi = Mat::Identity() + fdt + fdt * fdt / 2.0 + fdt * fdt * fdt / 6.0;
    q.setZero();
    const double qa = std::pow(
        in_manoeuvre(x.t + 0.5 * dt) ? def_.alpha_walk_manoeuvre : def_.alpha_walk_quiet, 2);
    const double d2 = dt * dt, d3 = d2 * dt, d4 = d3 * dt, d5 = d4 * dt;
    const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
    // White jerk through the chain alpha -> omega -> attitude (per axis, rotation coupling of
    // the attitude error neglected over one step).
    q.block<3, 3>(kAtt, kAtt) = I * qa * d5 / 20.0;
    q.block<3, 3>(kAtt, kOmega) = q.block<3, 3>(kOmega, kAtt) = I * qa * d4 / 8.0;
    q.block<3, 3>(kAtt, kAlpha) = q.block<3, 3>(kAlpha, kAtt) = I * qa * d3 / 6.0;
    q.block<3, 3>(kOmega, kOmega) = I * qa * d3 / 3.0;
    q.block<3, 3>(kOmega, kAlpha) = q.block<3, 3>(kAlpha, kOmega) = I * qa * d2 / 2.0;
    q.block<3, 3>(kAlpha, kAlpha) = I * qa * dt;
    for (int b : {kBg0, kBg1})
      q.block<3, 3>(b, b) = I * def_.gyro_bias_walk * def_.gyro_bias_walk * dt;
    for (int b : {kBa0, kBa1})
      q.block<3, 3>(b, b) = I * def_.accel_bias_walk * def_.accel_bias_walk * dt;
    if (impulse_h >= 0) {
      Eigen::Matrix<double, 9, 3> g;
      g << I * 0.5 * impulse_h * impulse_h, I * impulse_h, I;
      q.topLeftCorner<9, 9>() += std::pow(def_.alpha_impulse_radps2, 2) * g * g.transpose();
    }
  }

  // Commands whose start falls inside (t, t + dt], for the impulse at the torque switch-on.
  const std::vector<SpinCommand>& commands() const { return cmds_; }

  Eigen::Vector3d gyro_pred(const Nominal& x, int i, double tau, H3& h) const {
    h.setZero();
    h.block<3, 3>(0, kOmega) = R_[i];
    h.block<3, 3>(0, kAlpha) = R_[i] * tau;
    h.block<3, 3>(0, i == 0 ? kBg0 : kBg1).setIdentity();
    return R_[i] * (x.w + x.alpha * tau) + x.bg[i];
  }

  Eigen::Vector3d accel_pred(const Nominal& x, int i, double tau, H3& h) const {
    const Eigen::Vector3d w = x.w + x.alpha * tau;
    const Eigen::Vector3d& r = r_[i];
    // d/dw [w x (w x r)] = d/dw [w (w.r) - r (w.w)] = w r^T + (w.r) I - 2 r w^T
    const Eigen::Matrix3d dw =
        w * r.transpose() + w.dot(r) * Eigen::Matrix3d::Identity() - 2.0 * r * w.transpose();
    const Eigen::Matrix3d da = -skew(r);  // d/dalpha [alpha x r]
    h.setZero();
    h.block<3, 3>(0, kOmega) = R_[i] * dw;
    h.block<3, 3>(0, kAlpha) = R_[i] * (dw * tau + da);
    h.block<3, 3>(0, i == 0 ? kBa0 : kBa1).setIdentity();
    return R_[i] * (w.cross(w.cross(r)) + x.alpha.cross(r)) + x.ba[i];
  }

  const SpinSmootherDef& def() const { return def_; }
  Eigen::Vector3d gyro_to_body(int i, const Eigen::Vector3d& g) const {
    return R_[i].transpose() * g;
  }

 private:
  SpinSmootherDef def_;
  Eigen::Vector3d r_[2];
  Eigen::Matrix3d R_[2];
  std::vector<double> cmd_t_;
  std::vector<SpinCommand> cmds_;
};

// One 3-dof measurement update (Joseph form); returns false when gated out.
bool update(Nominal& x, Mat& P, const Eigen::Vector3d& residual, const H3& h,
            const Eigen::Matrix3d& r, double gate, bool force) {
  const Eigen::Matrix3d s = h * P * h.transpose() + r;
  const Eigen::LDLT<Eigen::Matrix3d> ldlt(s);
  const double chi2 = residual.dot(ldlt.solve(residual));
  if (!std::isfinite(chi2)) return false;
  if (!force && chi2 > gate) return false;
  const Eigen::Matrix<double, kN, 3> k = (ldlt.solve(h * P)).transpose();
  const Mat ikh = Mat::Identity() - k * h;
  P = ikh * P * ikh.transpose() + k * r * k.transpose();
  P = 0.5 * (P + P.transpose());
  inject(x, k * residual);
  return true;
}

bool finite(const ImuSample& s) {
  return s.gyro_radps.allFinite() && s.accel_mps2.allFinite() && std::isfinite(s.t_s);
}

double median(std::vector<double>& v) {
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

struct ImuBin {
  int n = 0;
  double tau = 0;
  Eigen::Vector3d gyro = Eigen::Vector3d::Zero(), accel = Eigen::Vector3d::Zero();
};

// Mean of one bin's samples after rejecting spikes: a sample is dropped when any axis lies more
// than k robust sigmas (1.4826 MAD, floored at the nominal sensor sigma) from the bin median.
ImuBin bin_mean(const std::vector<ImuSample>& s, std::size_t b, std::size_t e, double t_step,
                const SpinSmootherDef& def, std::size_t& rejected) {
  ImuBin out;
  if (b == e) return out;
  std::vector<bool> keep(e - b, true);
  if (e - b >= 3) {
    std::vector<double> v;
    for (int sensor = 0; sensor < 2; ++sensor) {
      const double floor_sigma = sensor == 0 ? def.gyro_sigma_radps : def.accel_sigma_mps2;
      for (int ax = 0; ax < 3; ++ax) {
        v.clear();
        for (std::size_t i = b; i < e; ++i)
          v.push_back(sensor == 0 ? s[i].gyro_radps[ax] : s[i].accel_mps2[ax]);
        const double med = median(v);
        for (auto& x : v) x = std::abs(x - med);
        const double sig = std::max(1.4826 * median(v), floor_sigma);
        for (std::size_t i = b; i < e; ++i) {
          const double x = sensor == 0 ? s[i].gyro_radps[ax] : s[i].accel_mps2[ax];
          if (std::abs(x - med) > def.outlier_mad_k * sig) keep[i - b] = false;
        }
      }
    }
  }
  for (std::size_t i = b; i < e; ++i) {
    if (!keep[i - b]) {
      ++rejected;
      continue;
    }
    ++out.n;
    out.tau += s[i].t_s - t_step;
    out.gyro += s[i].gyro_radps;
    out.accel += s[i].accel_mps2;
  }
  if (out.n > 0) {
    out.tau /= out.n;
    out.gyro /= out.n;
    out.accel /= out.n;
  }
  return out;
}

struct Run {
  std::vector<Nominal> xf;
  std::vector<Mat> pf;
  std::vector<double> impulse_h;  // per transition into step k (k >= 1); < 0: none
  SpinSmootherStats stats;
};

void check_def(const SpinSmootherDef& d) {
  auto pos = [](double v, const char* name) {
    if (!(v > 0) || !std::isfinite(v))
      throw std::invalid_argument(std::string("spin smoother: ") + name + " must be > 0, got " +
                                  std::to_string(v));
  };
  pos(d.step_s, "step_s");
  pos(d.gyro_sigma_radps, "gyro_sigma_radps");
  pos(d.accel_sigma_mps2, "accel_sigma_mps2");
  pos(d.adcs_rate_sigma_radps, "adcs_rate_sigma_radps");
  pos(d.adcs_attitude_sigma_rad, "adcs_attitude_sigma_rad");
  pos(d.gyro_bias_prior_radps, "gyro_bias_prior_radps");
  pos(d.accel_bias_prior_mps2, "accel_bias_prior_mps2");
  pos(d.alpha_walk_quiet, "alpha_walk_quiet");
  pos(d.alpha_walk_manoeuvre, "alpha_walk_manoeuvre");
  pos(d.outlier_mad_k, "outlier_mad_k");
  pos(d.gate_chi2, "gate_chi2");
  if (d.gyro_bias_walk < 0 || d.accel_bias_walk < 0 || d.manoeuvre_window_s < 0)
    throw std::invalid_argument("spin smoother: bias walks and manoeuvre window must be >= 0");
}

Run forward(const Model& model, std::vector<ImuSample> imu[2], std::vector<AdcsSample>& adcs) {
  const SpinSmootherDef& def = model.def();
  Run run;
  for (int i = 0; i < 2; ++i) {
    const auto bad =
        std::remove_if(imu[i].begin(), imu[i].end(), [](const ImuSample& s) { return !finite(s); });
    run.stats.imu_samples_rejected[i] += static_cast<std::size_t>(imu[i].end() - bad);
    imu[i].erase(bad, imu[i].end());
    std::sort(imu[i].begin(), imu[i].end(),
              [](const auto& a, const auto& b) { return a.t_s < b.t_s; });
  }
  {
    const auto bad = std::remove_if(adcs.begin(), adcs.end(), [](const AdcsSample& s) {
      return !std::isfinite(s.t_s) || !s.q_NB.coeffs().allFinite() || !s.rate_B_radps.allFinite() ||
             std::abs(s.q_NB.norm() - 1.0) > 1e-3;
    });
    run.stats.adcs_rejected += static_cast<std::size_t>(adcs.end() - bad);
    adcs.erase(bad, adcs.end());
    std::sort(adcs.begin(), adcs.end(), [](const auto& a, const auto& b) { return a.t_s < b.t_s; });
  }
  double t_min = INFINITY, t_max = -INFINITY;
  for (int i = 0; i < 2; ++i)
    if (!imu[i].empty()) {
      t_min = std::min(t_min, imu[i].front().t_s);
      t_max = std::max(t_max, imu[i].back().t_s);
    }
  if (!adcs.empty()) {
    t_min = std::min(t_min, adcs.front().t_s);
    t_max = std::max(t_max, adcs.back().t_s);
  }
  if (!std::isfinite(t_min))
    throw std::invalid_argument("spin smoother: no valid IMU or ADCS samples");
  const double span = t_max - t_min;
  const auto steps = static_cast<std::size_t>(std::floor(span / def.step_s)) + 1;
  if (steps > 20'000'000)
    throw std::invalid_argument("spin smoother: pass spans too many steps (" +
                                std::to_string(span) + " s)");

  // Initial state: ADCS attitude/rate when available, otherwise the gyros' mean.
  Nominal x;
  x.t = t_min + 0.5 * def.step_s;
  Mat P = Mat::Zero();
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  const AdcsSample* first_att = nullptr;
  for (const auto& a : adcs)
    if (a.star_tracker_valid) {
      first_att = &a;
      break;
    }
  if (first_att) {
    x.q = first_att->q_NB.normalized();
    P.block<3, 3>(kAtt, kAtt) = I * std::pow(10 * def.adcs_attitude_sigma_rad, 2);
  } else {
    P.block<3, 3>(kAtt, kAtt) = I * 1.0;  // attitude unknown until a star-tracker fix
  }
  if (!adcs.empty()) {
    x.w = adcs.front().rate_B_radps;
  } else {
    int n = 0;
    for (int i = 0; i < 2; ++i)
      for (std::size_t k = 0; k < std::min<std::size_t>(imu[i].size(), 10); ++k, ++n)
        x.w += model.gyro_to_body(i, imu[i][k].gyro_radps);
    if (n) x.w /= n;
  }
  P.block<3, 3>(kOmega, kOmega) = I * std::pow(0.01, 2);
  P.block<3, 3>(kAlpha, kAlpha) = I * std::pow(1e-3, 2);
  for (int b : {kBg0, kBg1}) P.block<3, 3>(b, b) = I * std::pow(def.gyro_bias_prior_radps, 2);
  for (int b : {kBa0, kBa1}) P.block<3, 3>(b, b) = I * std::pow(def.accel_bias_prior_mps2, 2);

  run.xf.reserve(steps);
  run.pf.reserve(steps);
  std::size_t cursor[2] = {0, 0}, acur = 0;
  int gated_run[4] = {0, 0, 0, 0};  // consecutive gated updates per kind: a diverging filter
  constexpr int kMaxGatedRun = 10;  // must not lock itself out, so a long run forces the update
  const Eigen::Matrix3d r_gyro = I * def.gyro_sigma_radps * def.gyro_sigma_radps;
  const Eigen::Matrix3d r_accel = I * def.accel_sigma_mps2 * def.accel_sigma_mps2;
  // Spin-change bookkeeping: a command starts a manoeuvre towards target_rpm; the end is seen
  // when the estimated |omega| crosses the target (the torque switches off there).
  std::size_t next_cmd = 0;
  double target_radps = -1, start_sign = 0;
  const auto& cmds = model.commands();
  run.impulse_h.reserve(steps);
  for (std::size_t k = 0; k < steps; ++k) {
    double impulse_h = -1;
    if (k > 0) {
      const double t0 = x.t, t1 = x.t + def.step_s;
      while (next_cmd < cmds.size() && cmds[next_cmd].t_s <= t1) {
        if (cmds[next_cmd].t_s > t0 || k == 1) {
          impulse_h = std::clamp(t1 - cmds[next_cmd].t_s, 0.0, def.step_s);
          target_radps = std::abs(cmds[next_cmd].target_rpm) * 2.0 * M_PI / 60.0;
          start_sign = x.w.norm() > target_radps ? 1 : -1;
        }
        ++next_cmd;
      }
      if (impulse_h < 0 && target_radps >= 0 && x.w.norm() > 0) {
        // Predicted crossing of the target inside this step (rate along the spin axis).
        const double wn = x.w.norm();
        const double rate = x.w.dot(x.alpha) / wn;
        const double tau_c = std::abs(rate) > 0 ? (target_radps - wn) / rate : INFINITY;
        if ((wn - target_radps) * start_sign <= 0) {  // already past: switch-off seen late
          impulse_h = 0.5 * def.step_s;
          target_radps = -1;
        } else if (tau_c > 0 && tau_c <= def.step_s) {
          impulse_h = def.step_s - tau_c;
          target_radps = -1;
        }
      }
      Mat phi, q;
      model.transition(x, def.step_s, impulse_h, phi, q);
      x = model.propagate(x, def.step_s);
      P = phi * P * phi.transpose() + q;
    }
    const double t_lo = t_min + static_cast<double>(k) * def.step_s;
    const double t_hi = t_lo + def.step_s;
    bool any = false;
    for (int i = 0; i < 2; ++i) {
      const std::size_t b = cursor[i];
      std::size_t e = b;
      while (e < imu[i].size() && (imu[i][e].t_s < t_hi || k + 1 == steps)) ++e;
      cursor[i] = e;
      const ImuBin bin = bin_mean(imu[i], b, e, x.t, def, run.stats.imu_samples_rejected[i]);
      if (bin.n == 0) continue;
      any = true;
      H3 h;
      const Eigen::Vector3d gp = model.gyro_pred(x, i, bin.tau, h);
      const bool g_ok = update(x, P, bin.gyro - gp, h, r_gyro / bin.n, def.gate_chi2,
                               gated_run[0] >= kMaxGatedRun);
      const Eigen::Vector3d ap = model.accel_pred(x, i, bin.tau, h);
      const bool a_ok = update(x, P, bin.accel - ap, h, r_accel / bin.n, def.gate_chi2,
                               gated_run[1] >= kMaxGatedRun);
      gated_run[0] = g_ok ? 0 : gated_run[0] + 1;
      gated_run[1] = a_ok ? 0 : gated_run[1] + 1;
      if (g_ok && a_ok)
        run.stats.imu_samples_used[i] += static_cast<std::size_t>(bin.n);
      else {
        ++run.stats.bins_gated;
        if (g_ok || a_ok)
          run.stats.imu_samples_used[i] += static_cast<std::size_t>(bin.n);
        else
          run.stats.imu_samples_rejected[i] += static_cast<std::size_t>(bin.n);
      }
    }
    while (acur < adcs.size() && (adcs[acur].t_s < t_hi || k + 1 == steps)) {
      const AdcsSample& a = adcs[acur++];
      any = true;
      const double tau = a.t_s - x.t;
      const Eigen::Vector3d w = x.w + x.alpha * tau;
      H3 h = H3::Zero();
      h.block<3, 3>(0, kOmega) = I;
      h.block<3, 3>(0, kAlpha) = I * tau;
      bool ok = update(x, P, a.rate_B_radps - w, h, I * std::pow(def.adcs_rate_sigma_radps, 2),
                       def.gate_chi2, gated_run[2] >= kMaxGatedRun);
      gated_run[2] = ok ? 0 : gated_run[2] + 1;
      if (a.star_tracker_valid) {
        const Eigen::Quaterniond q_pred = x.q * exp_q(w * tau);
        const Eigen::Vector3d res = log_q(q_pred.conjugate() * a.q_NB.normalized());
        h.setZero();
        h.block<3, 3>(0, kAtt) = exp_q(w * tau).toRotationMatrix().transpose();
        h.block<3, 3>(0, kOmega) = I * tau;
        h.block<3, 3>(0, kAlpha) = I * 0.5 * tau * tau;
        const bool ok_att = update(x, P, res, h, I * std::pow(def.adcs_attitude_sigma_rad, 2),
                                   def.gate_chi2, gated_run[3] >= kMaxGatedRun);
        gated_run[3] = ok_att ? 0 : gated_run[3] + 1;
        ok = ok && ok_att;
      }
      if (ok)
        ++run.stats.adcs_used;
      else
        ++run.stats.adcs_rejected;
    }
    if (!any) ++run.stats.empty_steps;
    run.impulse_h.push_back(impulse_h);
    run.xf.push_back(x);
    run.pf.push_back(P);
  }
  return run;
}

SpinState to_state(const Nominal& x, const Mat& P) {
  SpinState s;
  s.t_s = x.t;
  s.q_NB = x.q;
  s.omega_B_radps = x.w;
  s.omega_dot_B_radps2 = x.alpha;
  for (int i = 0; i < 2; ++i) {
    s.gyro_bias_radps[i] = x.bg[i];
    s.accel_bias_mps2[i] = x.ba[i];
  }
  s.P = P;
  return s;
}

}  // namespace

double SpinState::omega_norm_sigma() const {
  const double n = omega_B_radps.norm();
  if (n <= 0) return std::sqrt(P.block<3, 3>(3, 3).trace());
  const Eigen::Vector3d u = omega_B_radps / n;
  return std::sqrt(u.dot(P.block<3, 3>(3, 3) * u));
}

double EffectiveAcceleration::norm_sigma() const {
  const double n = a_B_mps2.norm();
  if (n <= 0) return std::sqrt(cov.trace());
  const Eigen::Vector3d u = a_B_mps2 / n;
  return std::sqrt(u.dot(cov * u));
}

EffectiveAcceleration effective_acceleration(const SpinState& s, const Eigen::Vector3d& r,
                                             const Eigen::Vector3d& v) {
  const Eigen::Vector3d& w = s.omega_B_radps;
  const Eigen::Vector3d& al = s.omega_dot_B_radps2;
  EffectiveAcceleration out;
  out.a_B_mps2 = -w.cross(w.cross(r)) - al.cross(r) - 2.0 * w.cross(v);
  // Jacobians of a with respect to omega and omega_dot (see accel_pred for the first term).
  Eigen::Matrix<double, 3, 6> j;
  j.block<3, 3>(0, 0) =
      -(w * r.transpose() + w.dot(r) * Eigen::Matrix3d::Identity() - 2.0 * r * w.transpose()) +
      2.0 * skew(v);
  j.block<3, 3>(0, 3) = skew(r);
  out.cov = j * s.P.block<6, 6>(3, 3) * j.transpose();
  return out;
}

SpinState SpinSolution::at(double t) const {
  if (states.empty() || t < states.front().t_s - 1e-9 || t > states.back().t_s + 1e-9)
    throw std::out_of_range("spin solution: time " + std::to_string(t) + " s outside the solution");
  auto it = std::lower_bound(states.begin(), states.end(), t,
                             [](const SpinState& s, double v) { return s.t_s < v; });
  if (it == states.begin()) return *it;
  if (it == states.end()) return states.back();
  const SpinState& b = *it;
  const SpinState& a = *(it - 1);
  const double f = (t - a.t_s) / (b.t_s - a.t_s);
  SpinState s = f < 0.5 ? a : b;
  s.t_s = t;
  s.q_NB = a.q_NB.slerp(f, b.q_NB);
  s.omega_B_radps = (1 - f) * a.omega_B_radps + f * b.omega_B_radps;
  s.omega_dot_B_radps2 = (1 - f) * a.omega_dot_B_radps2 + f * b.omega_dot_B_radps2;
  for (int i = 0; i < 2; ++i) {
    s.gyro_bias_radps[i] = (1 - f) * a.gyro_bias_radps[i] + f * b.gyro_bias_radps[i];
    s.accel_bias_mps2[i] = (1 - f) * a.accel_bias_mps2[i] + f * b.accel_bias_mps2[i];
  }
  return s;
}

SpinSolution filter_spin(const geometry::Laboratory& lab, std::vector<ImuSample> imu_a,
                         std::vector<ImuSample> imu_b, std::vector<AdcsSample> adcs,
                         const std::vector<SpinCommand>& commands, const SpinSmootherDef& def) {
  check_def(def);
  const Model model(lab, def, commands);
  std::vector<ImuSample> imu[2] = {std::move(imu_a), std::move(imu_b)};
  Run run = forward(model, imu, adcs);
  SpinSolution sol;
  sol.stats = run.stats;
  sol.states.reserve(run.xf.size());
  for (std::size_t k = 0; k < run.xf.size(); ++k)
    sol.states.push_back(to_state(run.xf[k], run.pf[k]));
  return sol;
}

SpinSolution smooth_spin(const geometry::Laboratory& lab, std::vector<ImuSample> imu_a,
                         std::vector<ImuSample> imu_b, std::vector<AdcsSample> adcs,
                         const std::vector<SpinCommand>& commands, const SpinSmootherDef& def) {
  check_def(def);
  const Model model(lab, def, commands);
  std::vector<ImuSample> imu[2] = {std::move(imu_a), std::move(imu_b)};
  Run run = forward(model, imu, adcs);
  const std::size_t n = run.xf.size();
  SpinSolution sol;
  sol.stats = run.stats;
  sol.states.resize(n);
  Nominal xs = run.xf[n - 1];
  Mat ps = run.pf[n - 1];
  sol.states[n - 1] = to_state(xs, ps);
  // RTS backward pass on the error state: the prediction P_{k+1|k} and Phi_k are recomputed from
  // the stored filter state instead of stored, which halves the memory of a long pass.
  for (std::size_t k = n - 1; k-- > 0;) {
    Mat phi, q;
    model.transition(run.xf[k], def.step_s, run.impulse_h[k + 1], phi, q);
    const Nominal xp = model.propagate(run.xf[k], def.step_s);
    const Mat pp = phi * run.pf[k] * phi.transpose() + q;
    // C = P_f Phi^T P_p^-1, solved with P_p scaled to unit diagonal: the blocks span ~10 decades.
    const Vec d = pp.diagonal().cwiseSqrt().cwiseMax(1e-300);
    const Mat pps = d.cwiseInverse().asDiagonal() * pp * d.cwiseInverse().asDiagonal();
    const Mat b = d.cwiseInverse().asDiagonal() * (phi * run.pf[k]);  // D^-1 Phi P_f
    const Mat ct =
        d.cwiseInverse().asDiagonal() * Eigen::LDLT<Mat>(pps).solve(b);  // P_p^-1 Phi P_f
    const Mat c = ct.transpose();
    const Vec dx = c * difference(xs, xp);
    Nominal x = run.xf[k];
    inject(x, dx);
    Mat p = run.pf[k] + c * (ps - pp) * c.transpose();
    p = 0.5 * (p + p.transpose());
    xs = x;
    ps = p;
    sol.states[k] = to_state(xs, ps);
  }
  return sol;
}

}  // namespace aosat::reconstruct
