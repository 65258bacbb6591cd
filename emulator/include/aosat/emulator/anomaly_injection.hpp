// Anomalies the emulator can inject on purpose, so the automated checks (checks/, `aosat
// check`) can be shown to raise each rule once with the right TAI range (emulator/README.md,
// "Anomaly injection"). Read from the [anomalies] table of the emulator config; all off by
// default. Times are seconds from the start of pass 1, like every PassConfig time.
#pragma once

#include <optional>

#include "aosat/common/toml_config.hpp"

namespace aosat::emulator {

struct AnomalyInjection {
  // HK temp_c[hk_temp_channel] (0..5, ICD 4 order) is offset by hk_temp_offset_c over
  // [hk_temp_from_s, hk_temp_to_s): a wall or battery beyond its limit; the noise stays.
  std::optional<int> hk_temp_channel;
  double hk_temp_offset_c = 40.0;
  double hk_temp_from_s = 0.0;
  double hk_temp_to_s = 0.0;
  // Gyro axis imu_stuck_axis (0..2) of IMU imu_stuck (0 = IMU_A, 1 = IMU_B) repeats the value
  // of its first sample at or after imu_stuck_from_s until imu_stuck_to_s: a stuck axis.
  std::optional<int> imu_stuck;
  int imu_stuck_axis = 0;
  double imu_stuck_from_s = 0.0;
  double imu_stuck_to_s = 1e12;
  // The SPIN_CMD is sent (event and HK spin_cmd_rpm) but the spin keeps its rate.
  bool spin_cmd_ignored = false;
  // Every CADU whose transmission starts in [drop_burst_from_s, drop_burst_from_s +
  // drop_burst_s) is lost whole: a burst of frame loss (a fade), unlike FaultConfig's
  // independent per-CADU drops.
  double drop_burst_from_s = 0.0;
  double drop_burst_s = 0.0;
  // Every CADU whose transmission starts in [rs_errors_from_s, rs_errors_from_s + rs_errors_s)
  // arrives with rs_symbol_errors symbols wrong in each of its 5 interleaved RS(255,223)
  // codewords (CCSDS 131.0-B 4.4: correctable up to 16): a low link margin that RS still hides.
  double rs_errors_from_s = 0.0;
  double rs_errors_s = 0.0;
  int rs_symbol_errors = 4;
  // TIMECORR points at PPS edges in [timecorr_offset_from_s, timecorr_offset_to_s) report a TAI
  // off by timecorr_offset_ns (a GPS receiver's bad fix): the SCLK->TAI fit's residual grows.
  // Keep it under ingest's clock-jump threshold (2e5 ns) or it starts a new segment instead.
  double timecorr_offset_ns = 0.0;
  double timecorr_offset_from_s = 0.0;
  double timecorr_offset_to_s = 0.0;
  // PEN force_n offset by pen_force_offset_n over [pen_force_from_s, pen_force_to_s): a load cell
  // offset (the rod at home then reads a force where there can be none).
  double pen_force_offset_n = 0.0;
  double pen_force_from_s = 0.0;
  double pen_force_to_s = 0.0;
  // IMU_B gyro axis imu_b_gyro_axis offset by imu_b_gyro_offset_rad_s over [imu_b_gyro_from_s,
  // imu_b_gyro_to_s): IMU B disagrees with IMU A (a bias step).
  int imu_b_gyro_axis = 0;
  double imu_b_gyro_offset_rad_s = 0.0;
  double imu_b_gyro_from_s = 0.0;
  double imu_b_gyro_to_s = 0.0;

  bool any() const {
    return hk_temp_channel || imu_stuck || spin_cmd_ignored || drop_burst_s > 0 ||
           rs_errors_s > 0 || timecorr_offset_ns != 0 || pen_force_offset_n != 0 ||
           imu_b_gyro_offset_rad_s != 0;
  }
};

// Reads the [anomalies] table (unknown keys rejected, file:line:key errors).
AnomalyInjection parse_anomaly_injection(const config::Table& table);

}  // namespace aosat::emulator
