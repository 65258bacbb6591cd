// PassProduct: written with out-of-order arrivals, read back with the plain HDF5 C API.
#include "aosat/products/pass_product.hpp"

#include <hdf5.h>
#include <hdf5_hl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cstring>
#include <numeric>
#include <random>

#include "product_fixtures.hpp"

using namespace aosat;
using namespace aosat::products;
using namespace aosat::products::testing;

namespace {

PassInfo test_info() {
  return {"TEST-PASS-1", "test-station", "0.1.0-test", "test_dictionary", 37};
}

template <typename T>
std::vector<T> read_ds(hid_t file, const std::string& path, hid_t type) {
  const hid_t ds = H5Dopen2(file, path.c_str(), H5P_DEFAULT);
  REQUIRE(ds >= 0);
  const hid_t sp = H5Dget_space(ds);
  const hssize_t n = H5Sget_simple_extent_npoints(sp);
  std::vector<T> out(static_cast<std::size_t>(n));
  if (n > 0) REQUIRE(H5Dread(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) >= 0);
  H5Sclose(sp);
  H5Dclose(ds);
  return out;
}

std::string attr_string(hid_t file, const std::string& obj, const std::string& name) {
  char buf[256] = {0};
  REQUIRE(H5LTget_attribute_string(file, obj.c_str(), name.c_str(), buf) >= 0);
  return buf;
}

hid_t dataset_type_class_size(hid_t file, const std::string& path, H5T_class_t& cls,
                              H5T_sign_t& sign) {
  const hid_t ds = H5Dopen2(file, path.c_str(), H5P_DEFAULT);
  const hid_t t = H5Dget_type(ds);
  cls = H5Tget_class(t);
  sign = cls == H5T_INTEGER ? H5Tget_sign(t) : H5T_SGN_ERROR;
  const hid_t size = static_cast<hid_t>(H5Tget_size(t));
  H5Tclose(t);
  H5Dclose(ds);
  return size;
}

// Arrival order: real-time and playback interleaved, i.e. a shuffled permutation.
std::vector<int> shuffled(int n, unsigned seed) {
  std::vector<int> v(n);
  std::iota(v.begin(), v.end(), 0);
  std::mt19937 rng(seed);
  std::shuffle(v.begin(), v.end(), rng);
  return v;
}

}  // namespace

TEST_CASE("samples arriving out of order are stored sorted by TAI, bit-exact, with units",
          "[pass_product]") {
  const auto streams = test_streams();
  const auto path = temp_path("roundtrip.h5");
  const int n = 537;  // not a multiple of any chunk size
  {
    PassProduct product(path, test_info(), streams);
    const auto order = shuffled(n, 7);
    for (std::size_t k = 0; k < order.size(); ++k) {
      product.add_sample(streams[0], imu_sample(order[k]));
      if (k % 100 == 99) product.flush();  // several appends before the final sort
    }
    for (int i : {3, 1, 2, 0}) product.add_sample(streams[1], timecorr_sample(i));
    for (int i : {1, 0}) product.add_sample(streams[2], door_sample(i));
    const auto w = product.flush();
    CHECK(w.samples == static_cast<std::uint64_t>(n + 6));
    CHECK(w.samples_by_stream.at("IMU_A") == static_cast<std::uint64_t>(n));
    product.finish();
  }
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  REQUIRE(f >= 0);
  const auto t = read_ds<std::int64_t>(f, "/telemetry/IMU_A/time_tai_ns", H5T_NATIVE_INT64);
  REQUIRE(t.size() == static_cast<std::size_t>(n));
  CHECK(std::is_sorted(t.begin(), t.end()));
  const auto gyro = read_ds<float>(f, "/telemetry/IMU_A/gyro", H5T_NATIVE_FLOAT);
  const auto temp = read_ds<std::int16_t>(f, "/telemetry/IMU_A/temp_c", H5T_NATIVE_INT16);
  const auto seq = read_ds<std::uint16_t>(f, "/telemetry/IMU_A/sequence_count", H5T_NATIVE_UINT16);
  const auto sclk = read_ds<std::uint64_t>(f, "/telemetry/IMU_A/sclk_ticks", H5T_NATIVE_UINT64);
  REQUIRE(gyro.size() == static_cast<std::size_t>(3 * n));
  for (int i = 0; i < n; ++i) {
    const auto s = imu_sample(i);
    CHECK(t[i] == s.t_tai_ns);
    CHECK(sclk[i] == s.sclk_ticks);
    CHECK(seq[i] == s.from.sequence_count);
    for (int k = 0; k < 3; ++k) {
      const float expect = static_cast<float>(std::get<double>(s.values[k]));
      CHECK(std::memcmp(&gyro[3 * i + k], &expect, sizeof(float)) == 0);
    }
    CHECK(temp[i] == std::get<std::int64_t>(s.values[3]));
  }
  // Raw types kept exactly: i16 stays a 2-byte signed integer, f32 a 4-byte float.
  H5T_class_t cls;
  H5T_sign_t sign;
  CHECK(dataset_type_class_size(f, "/telemetry/IMU_A/temp_c", cls, sign) == 2);
  CHECK(cls == H5T_INTEGER);
  CHECK(sign == H5T_SGN_2);
  CHECK(dataset_type_class_size(f, "/telemetry/IMU_A/gyro", cls, sign) == 4);
  CHECK(cls == H5T_FLOAT);
  // int64 beyond 2^53 survives (it would not through a double).
  const auto tai = read_ds<std::int64_t>(f, "/telemetry/TIMECORR/tai_ns", H5T_NATIVE_INT64);
  REQUIRE(tai.size() == 4);
  for (int i = 0; i < 4; ++i) CHECK(tai[i] == (1LL << 62) + i);
  // Raw TIMECORR points linked from /time_correlation.
  CHECK(read_ds<std::int64_t>(f, "/time_correlation/points/tai_ns", H5T_NATIVE_INT64) == tai);
  const auto door_open = read_ds<std::uint8_t>(f, "/events/EVENT_DOOR/open", H5T_NATIVE_UINT8);
  CHECK(door_open == std::vector<std::uint8_t>{0, 1});

  // Attributes: units, scale_factor, description, epoch.
  CHECK(attr_string(f, "/telemetry/IMU_A/gyro", "units") == "rad/s");
  CHECK(attr_string(f, "/telemetry/IMU_A/temp_c", "units") == "degC");
  CHECK(attr_string(f, "/telemetry/IMU_A/temp_c", "long_name") == "sensor temperature");
  double scale = 0;
  REQUIRE(H5LTget_attribute_double(f, "/telemetry/IMU_A/temp_c", "scale_factor", &scale) >= 0);
  CHECK(scale == 0.01);
  CHECK(attr_string(f, "/telemetry/IMU_A/time_tai_ns", "units") == "ns");
  CHECK(attr_string(f, "/telemetry/IMU_A/time_tai_ns", "epoch") == "2000-01-01T12:00:00 TAI");
  // Dimension scales: time_tai_ns is a scale, attached to dim 0 of every field.
  const hid_t tds = H5Dopen2(f, "/telemetry/IMU_A/time_tai_ns", H5P_DEFAULT);
  CHECK(H5DSis_scale(tds) > 0);
  for (const char* field : {"gyro", "temp_c", "sclk_ticks", "t_ert_ns", "vc", "playback"}) {
    const hid_t ds = H5Dopen2(f, (std::string("/telemetry/IMU_A/") + field).c_str(), H5P_DEFAULT);
    CHECK(H5DSis_attached(ds, tds, 0) > 0);
    H5Dclose(ds);
  }
  H5Dclose(tds);
  // Root attributes.
  CHECK(attr_string(f, "/", "pass_id") == "TEST-PASS-1");
  CHECK(attr_string(f, "/", "station") == "test-station");
  CHECK(attr_string(f, "/", "start_utc") == "2000-01-01T11:59:24.000000000Z");
  long long complete = 0;
  REQUIRE(H5LTget_attribute_long_long(f, "/", "complete", &complete) >= 0);
  CHECK(complete == 1);
  H5Fclose(f);

  const auto summary = read_summary(path);
  CHECK(summary.complete);
  CHECK_FALSE(summary.opened_swmr);
  CHECK(summary.samples_total() == static_cast<std::uint64_t>(n + 6));
  const auto imu = std::find_if(summary.streams.begin(), summary.streams.end(),
                                [](const auto& s) { return s.name == "IMU_A"; });
  REQUIRE(imu != summary.streams.end());
  CHECK(imu->apid == 0x020);
  CHECK(imu->packets == static_cast<std::uint64_t>((n + 9) / 10));  // 10 samples a packet
  CHECK(imu->first_tai_ns == 1'000'000'000LL);
  CHECK(imu->last_tai_ns == 1'000'000'000LL + (n - 1) * 10'000'000LL);
}

TEST_CASE("images are stored as downlinked, raw mono8 as a (height,width) HDF5 image",
          "[pass_product]") {
  const auto path = temp_path("images.h5");
  ingest::DecodedImage raw;
  raw.camera = 2;
  raw.image_no = 42;
  raw.exposure_us = 1500;
  raw.illumination = 0b011;
  raw.encoding = 0;
  raw.width = 8;
  raw.height = 3;
  for (int i = 0; i < 24; ++i) raw.bytes.push_back(static_cast<std::uint8_t>(i * 10));
  raw.sclk_ticks = 123456;
  raw.t_tai_ns = 9'000'000'000LL;
  raw.from = {9'500'000'000LL, 1, true, 77};
  ingest::DecodedImage png = raw;
  png.image_no = 41;
  png.encoding = 1;
  png.bytes = {0x89, 'P', 'N', 'G', 0x0D, 0x0A, 0x1A, 0x0A, 1, 2, 3};
  png.t_tai_ns = 8'000'000'000LL;  // older, arrives later
  {
    PassProduct product(path, test_info(), test_streams());
    product.add_image(raw);
    product.flush();
    product.add_image(png);
    product.finish();
  }
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  REQUIRE(f >= 0);
  CHECK(read_ds<std::uint32_t>(f, "/images/cam2/image_no", H5T_NATIVE_UINT32) ==
        std::vector<std::uint32_t>{41, 42});
  CHECK(H5IMis_image(f, "/images/cam2/image_000042") > 0);
  hsize_t w = 0, h = 0, planes = 0;
  char interlace[32] = {0};
  hssize_t npals = 0;
  REQUIRE(H5IMget_image_info(f, "/images/cam2/image_000042", &w, &h, &planes, interlace, &npals) >=
          0);
  CHECK(w == 8);
  CHECK(h == 3);
  CHECK(read_ds<std::uint8_t>(f, "/images/cam2/image_000042", H5T_NATIVE_UINT8) == raw.bytes);
  CHECK(read_ds<std::uint8_t>(f, "/images/cam2/image_000041", H5T_NATIVE_UINT8) == png.bytes);
  long long exposure = 0, ert = 0;
  REQUIRE(H5LTget_attribute_long_long(f, "/images/cam2/image_000042", "exposure_us", &exposure) >=
          0);
  REQUIRE(H5LTget_attribute_long_long(f, "/images/cam2/image_000042", "t_ert_ns", &ert) >= 0);
  CHECK(exposure == 1500);
  CHECK(ert == 9'500'000'000LL);
  CHECK(attr_string(f, "/images/cam2/image_000041", "encoding_name") == "png");
  H5Fclose(f);
  const auto summary = read_summary(path);
  CHECK(summary.images == 2);
  CHECK(summary.images_by_camera.at(2) == 2);
  CHECK(summary.start_tai_ns == 8'000'000'000LL);
}

TEST_CASE("losses are counted by cause and logged, bounded", "[pass_product]") {
  const auto path = temp_path("losses.h5");
  ingest::DecodeStats stats;
  stats.bytes_in = 1279 * 100;
  stats.frames_ok = 97;
  stats.rejects(ingest::RejectCause::kCrc) = 2;
  stats.rejects(ingest::RejectCause::kBadField) = kMaxRejectionLog + 5;
  {
    PassProduct product(path, test_info(), test_streams());
    for (std::size_t i = 0; i < kMaxRejectionLog + 5; ++i)
      product.add_rejection(ingest::RejectCause::kBadField, "APID 0x020 seq " + std::to_string(i),
                            static_cast<std::int64_t>(i));
    product.set_stats(stats);
    product.finish();
  }
  const auto s = read_summary(path);
  CHECK(s.rejected_by_cause.at("crc") == 2);
  CHECK(s.rejected_by_cause.at("bad_field") == kMaxRejectionLog + 5);
  CHECK(s.rejected_by_cause.at("rs_uncorrectable") == 0);
  CHECK(s.rejected_by_cause.size() == ingest::kRejectCauseCount);
  CHECK(s.link_counters.at("bytes_in") == 127900);
  CHECK(s.link_counters.at("frames_ok") == 97);
  CHECK(s.rejections_logged == kMaxRejectionLog);
}

TEST_CASE("time correlation segments are stored", "[pass_product]") {
  const auto path = temp_path("timecorr.h5");
  ingest::TimeCorrelation fit;
  fit.segments.push_back({65536000, 1'000'000'000LL, 1.0 + 20e-6, 65536000, 65536000 * 2, 7, 12.5});
  {
    PassProduct product(path, test_info(), test_streams());
    product.set_time_correlation(fit);
    product.flush();
    fit.segments.push_back(
        {65536000 * 3, 5'000'000'000LL, 1.0 - 3e-6, 65536000 * 3, 65536000 * 4, 3, 1.0});
    product.set_time_correlation(fit);
    product.finish();
  }
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  CHECK(read_ds<double>(f, "/time_correlation/segments/rate", H5T_NATIVE_DOUBLE) ==
        std::vector<double>{1.0 + 20e-6, 1.0 - 3e-6});
  CHECK(read_ds<std::uint32_t>(f, "/time_correlation/segments/points", H5T_NATIVE_UINT32) ==
        std::vector<std::uint32_t>{7, 3});
  H5Fclose(f);
  CHECK(read_summary(path).time_correlation_segments == 2);
}

TEST_CASE("a writer killed mid-pass leaves a product holding everything flush() reported",
          "[pass_product][crash]") {
  const auto streams = test_streams();
  const auto path = temp_path("killed.h5");
  const auto report = temp_path("killed.count");
  const pid_t child = ::fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    // Child: write, flush, write more without flushing, then die as SIGKILL would leave it.
    PassProduct product(path, test_info(), streams);
    for (int i = 0; i < 300; ++i) product.add_sample(streams[0], imu_sample(i));
    const auto w = product.flush();
    FILE* out = std::fopen(report.c_str(), "w");
    std::fprintf(out, "%llu\n", static_cast<unsigned long long>(w.samples));
    std::fclose(out);
    for (int i = 300; i < 400; ++i) product.add_sample(streams[0], imu_sample(i));
    ::raise(SIGKILL);
    ::_exit(3);
  }
  int status = 0;
  REQUIRE(::waitpid(child, &status, 0) == child);
  REQUIRE(WIFSIGNALED(status));
  FILE* in = std::fopen(report.c_str(), "r");
  REQUIRE(in != nullptr);
  unsigned long long reported = 0;
  REQUIRE(std::fscanf(in, "%llu", &reported) == 1);
  std::fclose(in);
  CHECK(reported == 300);
  const auto s = read_summary(path);
  CHECK_FALSE(s.complete);
  CHECK(s.opened_swmr);  // the normal open failed on the flagged superblock
  CHECK(s.samples_total() >= reported);
  CHECK(s.pass_id == "TEST-PASS-1");
  // Re-creating the product over the crashed one works (a second ingest from the raw archive).
  {
    PassProduct again(path, test_info(), streams);
    again.add_sample(streams[0], imu_sample(0));
    again.finish();
  }
  CHECK(read_summary(path).complete);
}

TEST_CASE("bad input to the product is a clear error naming what and where", "[pass_product]") {
  const auto streams = test_streams();
  CHECK_THROWS_WITH(PassProduct("/nonexistent-dir/x.h5", test_info(), streams),
                    Catch::Contains("cannot create product '/nonexistent-dir/x.h5'"));
  const auto path = temp_path("bad.h5");
  PassProduct product(path, test_info(), streams);
  ingest::StreamDef unknown{"NOPE", 0x123, std::nullopt, {}};
  CHECK_THROWS_WITH(product.add_sample(unknown, imu_sample(0)), Catch::Contains("stream 'NOPE'"));
  auto short_sample = imu_sample(0);
  short_sample.values.pop_back();
  CHECK_THROWS_WITH(product.add_sample(streams[0], short_sample),
                    Catch::Contains("IMU_A") && Catch::Contains("3 values"));
  CHECK_THROWS_WITH(read_summary("/nonexistent.h5"),
                    Catch::Contains("cannot open product '/nonexistent.h5'"));
  const auto junk = temp_path("junk.h5");
  FILE* f = std::fopen(junk.c_str(), "w");
  std::fputs("not hdf5", f);
  std::fclose(f);
  CHECK_THROWS_WITH(read_summary(junk), Catch::Contains("not an HDF5 file"));
}

TEST_CASE("the final product times every sample by the final time correlation", "[pass_product]") {
  // Samples decoded before the first TIMECORR point carry t_tai_ns = 0 (no fit yet); the final
  // layout re-times every row from its SCLK with the fit that covers the whole pass, then sorts.
  const auto streams = test_streams();
  const auto path = temp_path("retimed.h5");
  ingest::TimeCorrelation fit;
  // TAI = 7e18 ns + (sclk - 1000 s) * (1 + 20 ppm).
  fit.segments.push_back({65536ull * 1000, 7'000'000'000'000'000'000LL, 1.0 + 20e-6,
                          65536ull * 1000, 65536ull * 2000, 5, 0.0});
  {
    PassProduct product(path, test_info(), streams);
    for (int i : {4, 2, 0}) {  // before any fit, out of order
      auto s = imu_sample(i);
      s.t_tai_ns = 0;
      product.add_sample(streams[0], s);
    }
    product.flush();
    product.set_time_correlation(fit);
    for (int i : {3, 1}) product.add_sample(streams[0], imu_sample(i));
    product.finish();
  }
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  REQUIRE(f >= 0);
  const auto t = read_ds<std::int64_t>(f, "/telemetry/IMU_A/time_tai_ns", H5T_NATIVE_INT64);
  const auto sclk = read_ds<std::uint64_t>(f, "/telemetry/IMU_A/sclk_ticks", H5T_NATIVE_UINT64);
  H5Fclose(f);
  REQUIRE(t.size() == 5);
  for (int i = 0; i < 5; ++i) {
    CHECK(sclk[i] == imu_sample(i).sclk_ticks);  // sorted by generation time
    CHECK(t[i] == fit.to_tai_ns(sclk[i]));
    const double expect_ns = 7e18 + (i * 655 / 65536.0) * (1.0 + 20e-6) * 1e9;
    CHECK(static_cast<double>(t[i]) == Approx(expect_ns).margin(1.0));
  }
}
