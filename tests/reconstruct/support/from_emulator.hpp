// Adapters from the emulator's ground truth (emulator/include/aosat/emulator/truth.hpp) to the
// reconstruct library's plain inputs, for accuracy tests and benches only: the samples are the
// values exactly as downlinked, in ICD field order, timed by their true TAI.
#pragma once

#include <cmath>
#include <map>
#include <variant>

#include "aosat/emulator/truth.hpp"
#include "aosat/reconstruct/spin_smoother.hpp"

namespace aosat::reconstruct::testing {

inline double as_double(const emulator::TruthValue& v) {
  return std::visit([](auto x) { return static_cast<double>(x); }, v);
}

struct SpinInputs {
  std::vector<ImuSample> imu[2];
  std::vector<AdcsSample> adcs;
  std::vector<SpinCommand> commands;
};

// Seconds from the emulator's time origin (pass start), the time base of PassTruth::spin.
inline double pass_time_s(const emulator::PassTruth& t, std::int64_t tai_ns) {
  return static_cast<double>(tai_ns - t.clock.pass_start_tai_ns) * 1e-9;
}

inline SpinInputs spin_inputs(const emulator::PassTruth& t) {
  SpinInputs in;
  std::map<std::pair<std::string, std::int64_t>, bool> seen;  // re-dumps and VC 0 + VC 2 copies
  for (const auto& s : t.samples) {
    if (!seen.emplace(std::make_pair(s.stream, s.t_tai_ns), true).second) continue;
    const double ts = pass_time_s(t, s.t_tai_ns);
    if (s.stream == "IMU_A" || s.stream == "IMU_B") {
      ImuSample m;
      m.t_s = ts;
      for (int k = 0; k < 3; ++k) {
        m.gyro_radps[k] = as_double(s.values[k]);
        m.accel_mps2[k] = as_double(s.values[3 + k]);
      }
      in.imu[s.stream == "IMU_A" ? 0 : 1].push_back(m);
    } else if (s.stream == "ADCS") {
      AdcsSample a;
      a.t_s = ts;
      a.q_NB = Eigen::Quaterniond(as_double(s.values[3]), as_double(s.values[0]),
                                  as_double(s.values[1]), as_double(s.values[2]));
      for (int k = 0; k < 3; ++k) a.rate_B_radps[k] = as_double(s.values[4 + k]);
      a.star_tracker_valid = (static_cast<int>(as_double(s.values[7])) & 1) != 0;
      in.adcs.push_back(a);
    } else if (s.stream == "EVENT_SPIN_CMD") {
      in.commands.push_back({ts, as_double(s.values[0])});
    }
  }
  return in;
}

}  // namespace aosat::reconstruct::testing
