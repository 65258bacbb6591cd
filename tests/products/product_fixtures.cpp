#include "product_fixtures.hpp"

#include <unistd.h>
#include "temp_dir.hpp"

namespace aosat::products::testing {

using ingest::FieldDef;
using ingest::ScalarType;

std::vector<ingest::StreamDef> test_streams() {
  ingest::StreamDef imu{
      "IMU_A",
      0x020,
      std::nullopt,
      {FieldDef{"gyro", ScalarType::kF32, 3, "rad/s", 1.0, {}, {}, "angular rate, body"},
       FieldDef{"temp_c", ScalarType::kI16, 1, "degC", 0.01, {}, {}, "sensor temperature"}}};
  ingest::StreamDef tc{
      "TIMECORR",
      0x070,
      std::nullopt,
      {FieldDef{"tai_ns", ScalarType::kI64, 1, "ns", 1.0, {}, {}, "TAI at PPS"},
       FieldDef{"sclk_coarse", ScalarType::kU32, 1, "s", 1.0, {}, {}, "SCLK coarse"},
       FieldDef{"sclk_fine", ScalarType::kU16, 1, "2^-16 s", 1.0, {}, {}, "SCLK fine"}}};
  ingest::StreamDef door{"EVENT_DOOR",
                         0x050,
                         std::uint8_t{5},
                         {FieldDef{"open", ScalarType::kU8, 1, "1", 1.0, {}, {}, "door open"}}};
  return {imu, tc, door};
}

ingest::Sample imu_sample(int i) {
  ingest::Sample s;
  s.sclk_ticks = 65536ull * 1000 + static_cast<std::uint64_t>(i) * 655;
  s.t_tai_ns = 1'000'000'000LL + i * 10'000'000LL;
  s.from = {5'000'000'000LL + (i / 10) * 1000, 2, true, static_cast<std::uint16_t>(i / 10)};
  // f32 values held exactly as double (as the decoder holds them), and a negative i16.
  s.values = {static_cast<double>(static_cast<float>(0.1 * i + 1e-7)),
              static_cast<double>(static_cast<float>(-0.25 * i)),
              static_cast<double>(3.0e-5f * static_cast<float>(i)), std::int64_t{-1000 + 7 * i}};
  return s;
}

ingest::Sample timecorr_sample(int i) {
  ingest::Sample s;
  s.sclk_ticks = 65536ull * (1000 + 10ull * i);
  s.t_tai_ns = 1'000'000'000LL + i * 10'000'000'000LL;
  s.from = {5'000'000'000LL + i * 10'000'000'000LL, 0, false, static_cast<std::uint16_t>(i)};
  // 2^62 + i: exact only if kept as int64 (a double would round it).
  s.values = {std::int64_t{(1LL << 62) + i}, std::uint64_t{1000u + 10u * i}, std::uint64_t{0}};
  return s;
}

ingest::Sample door_sample(int i) {
  ingest::Sample s;
  s.sclk_ticks = 65536ull * (1001 + i);
  s.t_tai_ns = 2'000'000'000LL + i * 1'000'000'000LL;
  s.from = {6'000'000'000LL + i, 0, false, static_cast<std::uint16_t>(100 + i)};
  s.values = {std::uint64_t(i % 2)};
  return s;
}

std::filesystem::path temp_path(const std::string& name) {
  static int counter = 0;
  auto dir =
      aosat::testing::process_temp_root() / ("aosat-products-test-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return dir / (std::to_string(counter++) + "-" + name);
}

}  // namespace aosat::products::testing
