#include "aosat/emulator/anomaly_injection.hpp"

#include <string>

namespace aosat::emulator {

AnomalyInjection parse_anomaly_injection(const config::Table& t) {
  t.allow_only({"hk_temp_channel",
                "hk_temp_offset_c",
                "hk_temp_from_s",
                "hk_temp_to_s",
                "imu_stuck",
                "imu_stuck_axis",
                "imu_stuck_from_s",
                "imu_stuck_to_s",
                "spin_cmd_ignored",
                "drop_burst_from_s",
                "drop_burst_s",
                "rs_errors_from_s",
                "rs_errors_s",
                "rs_symbol_errors",
                "timecorr_offset_ns",
                "timecorr_offset_from_s",
                "timecorr_offset_to_s",
                "pen_force_offset_n",
                "pen_force_from_s",
                "pen_force_to_s",
                "imu_b_gyro_axis",
                "imu_b_gyro_offset_rad_s",
                "imu_b_gyro_from_s",
                "imu_b_gyro_to_s"});
  AnomalyInjection a;
  auto index = [&](std::string_view key, std::int64_t hi) {
    const std::int64_t v = t.integer(key);
    if (v < 0 || v > hi)
      t.fail(key, "value " + std::to_string(v) + " outside [0, " + std::to_string(hi) + "]");
    return static_cast<int>(v);
  };
  if (t.has("hk_temp_channel")) a.hk_temp_channel = index("hk_temp_channel", 5);
  a.hk_temp_offset_c = t.number_in_or("hk_temp_offset_c", -500, 500, a.hk_temp_offset_c);
  a.hk_temp_from_s = t.number_or("hk_temp_from_s", a.hk_temp_from_s);
  a.hk_temp_to_s = t.number_or("hk_temp_to_s", a.hk_temp_to_s);
  if (a.hk_temp_to_s < a.hk_temp_from_s) t.fail("hk_temp_to_s", "is before hk_temp_from_s");
  if (t.has("imu_stuck")) a.imu_stuck = index("imu_stuck", 1);
  if (t.has("imu_stuck_axis")) a.imu_stuck_axis = index("imu_stuck_axis", 2);
  a.imu_stuck_from_s = t.number_or("imu_stuck_from_s", a.imu_stuck_from_s);
  a.imu_stuck_to_s = t.number_or("imu_stuck_to_s", a.imu_stuck_to_s);
  if (a.imu_stuck_to_s < a.imu_stuck_from_s) t.fail("imu_stuck_to_s", "is before imu_stuck_from_s");
  a.spin_cmd_ignored = t.boolean_or("spin_cmd_ignored", a.spin_cmd_ignored);
  a.drop_burst_from_s = t.number_or("drop_burst_from_s", a.drop_burst_from_s);
  a.drop_burst_s = t.number_in_or("drop_burst_s", 0, 3600, a.drop_burst_s);
  a.rs_errors_from_s = t.number_or("rs_errors_from_s", a.rs_errors_from_s);
  a.rs_errors_s = t.number_in_or("rs_errors_s", 0, 3600, a.rs_errors_s);
  if (t.has("rs_symbol_errors")) a.rs_symbol_errors = index("rs_symbol_errors", 16);
  a.timecorr_offset_ns = t.number_in_or("timecorr_offset_ns", -1e9, 1e9, a.timecorr_offset_ns);
  a.timecorr_offset_from_s = t.number_or("timecorr_offset_from_s", a.timecorr_offset_from_s);
  a.timecorr_offset_to_s = t.number_or("timecorr_offset_to_s", a.timecorr_offset_to_s);
  if (a.timecorr_offset_to_s < a.timecorr_offset_from_s)
    t.fail("timecorr_offset_to_s", "is before timecorr_offset_from_s");
  a.pen_force_offset_n = t.number_in_or("pen_force_offset_n", -100, 100, a.pen_force_offset_n);
  a.pen_force_from_s = t.number_or("pen_force_from_s", a.pen_force_from_s);
  a.pen_force_to_s = t.number_or("pen_force_to_s", a.pen_force_to_s);
  if (a.pen_force_to_s < a.pen_force_from_s) t.fail("pen_force_to_s", "is before pen_force_from_s");
  if (t.has("imu_b_gyro_axis")) a.imu_b_gyro_axis = index("imu_b_gyro_axis", 2);
  a.imu_b_gyro_offset_rad_s =
      t.number_in_or("imu_b_gyro_offset_rad_s", -10, 10, a.imu_b_gyro_offset_rad_s);
  a.imu_b_gyro_from_s = t.number_or("imu_b_gyro_from_s", a.imu_b_gyro_from_s);
  a.imu_b_gyro_to_s = t.number_or("imu_b_gyro_to_s", a.imu_b_gyro_to_s);
  if (a.imu_b_gyro_to_s < a.imu_b_gyro_from_s)
    t.fail("imu_b_gyro_to_s", "is before imu_b_gyro_from_s");
  return a;
}

}  // namespace aosat::emulator
