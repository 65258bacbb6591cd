// Small dictionaries and samples shared by the product tests (not the flight dictionary: the
// tests must not depend on its exact fields).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "aosat/ingest/telemetry.hpp"

namespace aosat::products::testing {

// IMU-like (gyro f32[3], temp_c i16 x0.01), TIMECORR-like (tai_ns i64, sclk u32/u16) and one
// tagged event stream (EVENT_DOOR: open u8).
std::vector<ingest::StreamDef> test_streams();
ingest::Sample imu_sample(int i);  // t_tai_ns = 1e9 + i * 1e7, values from i
ingest::Sample timecorr_sample(int i);
ingest::Sample door_sample(int i);
std::filesystem::path temp_path(const std::string& name);  // unique file under the temp dir

}  // namespace aosat::products::testing
