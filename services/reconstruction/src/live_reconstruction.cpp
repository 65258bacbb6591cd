#include "aosat/reconstruction/live_reconstruction.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <variant>

#include "aosat/reconstruct/grains.hpp"
#include "aosat/reconstruct/laser_profile.hpp"
#include "aosat/reconstruct/spin_smoother.hpp"

namespace aosat::reconstruction {

namespace {

// Physical value (raw x scale) of field `name`, element k, of one sample; NaN when absent.
double value(const ingest::StreamDef& def, const ingest::Sample& s, const std::string& name,
             std::size_t k = 0) {
  std::size_t offset = 0;
  for (const auto& f : def.fields) {
    if (f.name == name) {
      if (k >= f.count || offset + k >= s.values.size()) return NAN;
      return std::visit([](auto v) { return static_cast<double>(v); }, s.values[offset + k]) *
             f.scale;
    }
    offset += f.count;
  }
  return NAN;
}

}  // namespace

void LiveSpin::add(const ingest::StreamDef& def, const ingest::Sample& s) {
  Row r{-1, s.t_tai_ns, {}};
  if (def.name == "IMU_A" || def.name == "IMU_B") {
    r.kind = def.name == "IMU_A" ? 0 : 1;
    for (int k = 0; k < 3; ++k) {
      r.v[k] = value(def, s, "gyro", k);
      r.v[3 + k] = value(def, s, "accel", k);
    }
  } else if (def.name == "ADCS") {
    r.kind = 2;
    for (int k = 0; k < 4; ++k) r.v[k] = value(def, s, "q", k);
    for (int k = 0; k < 3; ++k) r.v[4 + k] = value(def, s, "rate", k);
    r.v[7] = (static_cast<int>(value(def, s, "status")) & 1) != 0 ? 1.0 : 0.0;  // star tracker
  } else if (def.name == "EVENT_SPIN_CMD") {
    r.kind = 3;
    r.v[0] = value(def, s, "target_rpm");
  } else {
    return;
  }
  if (r.kind == 3) {
    commands_.push_back(r);  // every command: the manoeuvre window may reach into the window
  } else {
    rows_.push_back(r);
  }
  ++new_samples_;
  // Keep the window (samples arrive roughly in time order; playback may be older: kept too).
  const std::int64_t newest = s.t_tai_ns;
  const auto window_ns = static_cast<std::int64_t>(window_s_ * 1e9);
  while (!rows_.empty() && rows_.front().t_tai_ns < newest - window_ns) rows_.pop_front();
}

std::optional<LiveSpinState> LiveSpin::estimate(const geometry::Laboratory& lab) {
  new_samples_ = 0;
  if (rows_.empty()) {
    last_error_ = "no IMU or ADCS sample in the window";
    return std::nullopt;
  }
  std::int64_t t0 = INT64_MAX, t_last = INT64_MIN;
  for (const Row& r : rows_) {
    t0 = std::min(t0, r.t_tai_ns);
    t_last = std::max(t_last, r.t_tai_ns);
  }
  if (t0 == INT64_MAX) return std::nullopt;
  const auto ts = [&](std::int64_t t) { return static_cast<double>(t - t0) * 1e-9; };
  std::vector<reconstruct::ImuSample> imu[2];
  std::vector<reconstruct::AdcsSample> adcs;
  std::vector<reconstruct::SpinCommand> commands;
  for (const Row& r : rows_) {
    if (r.kind == 0 || r.kind == 1)
      imu[r.kind].push_back({ts(r.t_tai_ns), {r.v[0], r.v[1], r.v[2]}, {r.v[3], r.v[4], r.v[5]}});
    else if (r.kind == 2) {
      reconstruct::AdcsSample a;
      a.t_s = ts(r.t_tai_ns);
      a.q_NB = Eigen::Quaterniond(r.v[3], r.v[0], r.v[1], r.v[2]);  // x y z w
      a.rate_B_radps = {r.v[4], r.v[5], r.v[6]};
      a.star_tracker_valid = r.v[7] > 0;
      adcs.push_back(a);
    }
  }
  for (const Row& c : commands_)
    if (c.t_tai_ns <= t_last) commands.push_back({ts(c.t_tai_ns), c.v[0]});
  reconstruct::SpinSolution sol;
  try {
    sol = reconstruct::filter_spin(lab, imu[0], imu[1], adcs, commands);
  } catch (const std::invalid_argument& e) {
    last_error_ = e.what();  // too little in the window yet
    return std::nullopt;
  }
  if (sol.empty()) {
    last_error_ = "no filter step in the window";
    return std::nullopt;
  }
  last_error_.clear();
  const reconstruct::SpinState& st = sol.states.back();
  LiveSpinState out;
  out.t_tai_ns = t0 + static_cast<std::int64_t>(std::llround(st.t_s * 1e9));
  for (int k = 0; k < 4; ++k) out.q_BN[k] = st.q_NB.coeffs()[k];
  const Eigen::Vector3d sw = st.sigma(1);
  for (int k = 0; k < 3; ++k) {
    out.omega_BN_B_radps[k] = st.omega_B_radps[k];
    out.omega_dot_BN_B_radps2[k] = st.omega_dot_B_radps2[k];
    out.sigma_omega_radps[k] = sw[k];
  }
  out.g_floor_mps2 =
      reconstruct::effective_acceleration(st, Eigen::Vector3d(0, 0, -0.16)).a_B_mps2.norm();
  return out;
}

std::vector<LiveBedProfile> bed_profiles(const ingest::DecodedImage& img,
                                         const geometry::Laboratory& lab) {
  std::vector<LiveBedProfile> out;
  if ((img.illumination & 1) || !(img.illumination & 6)) return out;  // LED: a grain image
  const auto dec = reconstruct::decode_image(img.encoding, img.width, img.height, img.bytes);
  if (!dec.ok()) return out;
  for (int l = 1; l <= 2; ++l) {
    if (!(img.illumination & (1 << l))) continue;
    try {
      const auto prof =
          reconstruct::triangulate_profile(reconstruct::extract_laser_line(dec.image),
                                           lab.camera(img.camera), lab.laser(l), lab.chamber);
      if (prof.s_m.size() < 2) continue;
      LiveBedProfile p;
      p.laser = l;
      p.t_tai_ns = img.t_tai_ns;
      p.image_no = img.image_no;
      const std::size_t n = prof.s_m.size();
      p.s0_m = prof.s_m.front();
      p.ds_m = (prof.s_m.back() - prof.s_m.front()) / static_cast<double>(n - 1);
      for (std::size_t i = 0; i < n; ++i)
        p.height_m.push_back(prof.z_at(p.s0_m + p.ds_m * static_cast<double>(i)));
      out.push_back(std::move(p));
    } catch (const std::invalid_argument&) {
      // This camera lies in that sheet's plane (ICD 5 geometry): no triangulation possible.
    }
  }
  return out;
}

}  // namespace aosat::reconstruction
