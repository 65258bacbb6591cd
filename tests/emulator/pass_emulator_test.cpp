// PassEmulator: configuration (defaults, TOML loader, validation), the chunked CADU stream and
// link budget, progress reporting, playback order and the exported truth.
#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <variant>

#include "aosat/common/toml_config.hpp"
#include "aosat/emulator/pass_emulator.hpp"
#include "temp_dir.hpp"

using namespace aosat::emulator;

namespace {
PassConfig tiny() {
  PassConfig c;
  c.duration_s = 12.0;
  c.recorded_s = 10.0;
  c.playback_age_s = 5.0;
  c.spin_cmd_at_s = 1.0;
  c.image_rate_hz = 0.5;
  c.grains = 10;
  return c;
}
}  // namespace

TEST_CASE("defaults follow the ICD and the issue", "[emulator]") {
  const PassConfig c;
  CHECK(c.duration_s == 600.0);
  CHECK(c.bit_rate_bps == 1.0e6);
  CHECK(c.spin_rpm == 0.25);
  CHECK(c.skin_rate_hz == 10.0);
  CHECK(c.image_rate_hz == 0.5);
  CHECK_NOTHROW(c.validate());
}

TEST_CASE("the TOML loader reads [pass] and rejects unknown keys and bad values", "[emulator]") {
  const PassConfig c =
      parse_pass_config("[pass]\nseed = 9\nbit_rate_bps = 2e6\nclock_jump = true\n", "emu.toml");
  CHECK(c.seed == 9);
  CHECK(c.bit_rate_bps == 2e6);
  CHECK(c.clock_jump);
  CHECK(c.duration_s == 600.0);
  CHECK_THROWS_WITH(parse_pass_config("[pass]\nseed = 1\nbitrate = 3\n", "emu.toml"),
                    Catch::Contains("emu.toml:3") && Catch::Contains("bitrate") &&
                        Catch::Contains("unknown key"));
  CHECK_THROWS_WITH(parse_pass_config("[pass]\nbit_rate_bps = 5e6\n", "emu.toml"),
                    Catch::Contains("emu.toml:2") && Catch::Contains("bit_rate_bps"));
  CHECK_THROWS_WITH(parse_pass_config("[pass]\nsclk_drift_ppm = 80\n", "emu.toml"),
                    Catch::Contains("sclk_drift_ppm"));
  CHECK_THROWS_WITH(load_pass_config("/nonexistent/emulator.toml"), Catch::Contains("cannot open"));
  // The shipped configs/emulator.toml loads.
  CHECK_NOTHROW(load_pass_config(std::string(AOSAT_CONFIG_DIR) + "/emulator.toml"));
}

TEST_CASE("invalid configurations name the parameter and the bound", "[emulator]") {
  PassConfig c = tiny();
  c.bit_rate_bps = 3e6;
  CHECK_THROWS_WITH(PassEmulator(c), Catch::Contains("bit_rate_bps") && Catch::Contains("2e6"));
  c = tiny();
  c.spin_rpm = 5;
  CHECK_THROWS_WITH(PassEmulator(c), Catch::Contains("spin_rpm"));
}

TEST_CASE("the stream is whole CADUs at the link rate, pulled in chunks", "[emulator]") {
  PassEmulator emu(tiny());
  std::vector<double> progress;
  emu.set_progress_callback([&](double f) { progress.push_back(f); });
  std::vector<std::uint8_t> all, chunk;
  std::size_t chunks = 0;
  while (true) {
    chunk.clear();
    const bool more = emu.next_chunk(chunk, 1279 * 50);
    all.insert(all.end(), chunk.begin(), chunk.end());
    CHECK(chunk.size() % 1279 == 0);
    ++chunks;
    if (!more) break;
  }
  CHECK(emu.done());
  CHECK(chunks > 10);
  const auto& t = emu.truth();
  CHECK(all.size() == t.cadus * 1279);
  // Every CADU starts with the ASM (ICD 1).
  for (std::size_t k = 0; k < all.size(); k += 1279) {
    REQUIRE(all[k] == 0x1A);
    REQUIRE(all[k + 3] == 0x1D);
  }
  // The pass lasts its duration at 1 Mbit/s (plus the flush of the last queued frames).
  const double seconds = static_cast<double>(t.cadus) * emu.seconds_per_cadu();
  CHECK(seconds >= 12.0);
  CHECK(seconds < 13.0);
  CHECK(t.idle_cadus > 0);  // the link has room to spare
  REQUIRE_FALSE(progress.empty());
  CHECK(progress.back() == 1.0);
  CHECK(std::is_sorted(progress.begin(), progress.end()));
  CHECK(progress.size() > 50);
}

TEST_CASE("every APID is sent at its ICD rate on its VC", "[emulator]") {
  PassConfig c = tiny();
  c.duration_s = 30.0;
  c.recorded_s = 20.0;
  c.skin_rate_hz = 20.0;
  PassEmulator emu(c);
  emu.run_to_bytes();
  const auto& t = emu.truth();
  CHECK(t.packets_left_in_store == 0);
  const auto& n = t.packets_per_apid;
  CHECK(n.at(0x010) == 30);   // HK 1 Hz over the pass
  CHECK(n.at(0x070) == 3);    // TIMECORR 0.1 Hz
  CHECK(n.at(0x020) == 200);  // IMU 100 Hz in packets of 10, over the recording
  CHECK(n.at(0x021) == 200);
  CHECK(n.at(0x022) == 200);  // ADCS 10 Hz
  CHECK(n.at(0x030) == 200);  // PEN
  CHECK(n.at(0x040) == 400);  // SKIN at 20 Hz
  std::size_t images = 0;
  for (const auto& im : t.images) images += im.redump ? 0 : 1;
  CHECK(images == 10);  // 0.5 images/s
  for (const auto& p : t.packets) {
    if (p.apid == 0x010 || p.apid == 0x070) CHECK(p.vc == 0);
    if (p.apid == 0x060) CHECK(p.vc == 1);
    if (p.apid >= 0x020 && p.apid <= 0x040) CHECK(p.vc == 2);
  }
  // Playback is out of order across APIDs: SCLK goes backwards somewhere on VC 2.
  bool backwards = false;
  std::uint64_t last = 0;
  for (const auto& p : t.packets) {
    if (p.vc != 2) continue;
    backwards = backwards || p.sclk_ticks < last;
    last = p.sclk_ticks;
  }
  CHECK(backwards);
  // Playback is older than the pass: every VC 2 sample precedes the first real-time sample.
  std::int64_t first_rt = INT64_MAX;
  for (const auto& s : t.samples)
    if (s.vc == 0) first_rt = std::min(first_rt, s.t_tai_ns);
  for (const auto& s : t.samples)
    if (s.stream == "IMU_A") REQUIRE(s.t_tai_ns < first_rt + 15'000'000'000ll);
}

TEST_CASE("ground truth: spin states, grains in view, laser line on the bed", "[emulator]") {
  PassEmulator emu(tiny());
  emu.run_to_bytes();
  const auto& t = emu.truth();
  CHECK(t.spin_states.size() == 1000);  // IMU_A at 100 Hz over 10 s
  const auto& s0 = t.spin_states.front();
  CHECK(s0.omega_BN_B.x() == Approx(0.25 * 2 * M_PI / 60));
  bool led = false, laser = false;
  for (const auto& im : t.images) {
    if (im.illumination == 0x01) {
      led = true;
      int in_view = 0;
      for (const auto& g : im.grains) {
        in_view += g.in_view ? 1 : 0;
        CHECK(g.diameter_m >= 0.001);
        CHECK(g.diameter_m <= 0.010);
      }
      CHECK(in_view > 0);
    } else {
      laser = true;
      REQUIRE(im.laser_line.size() > 50);
      // The bed as it is at the image's time (a bead crater appears at the impact).
      const double t_s = static_cast<double>(im.t_tai_ns - t.clock.pass_start_tai_ns) * 1e-9;
      for (const auto& p : im.laser_line)
        CHECK(p.position_B.z() == Approx(t.bed.height_m(p.position_B.x(), p.position_B.y(), t_s)));
    }
  }
  CHECK(led);
  CHECK(laser);
}

TEST_CASE("the same seed gives the same stream; write_to_file writes it", "[emulator]") {
  PassEmulator a(tiny()), b(tiny());
  const auto bytes = a.run_to_bytes();
  const auto path = aosat::testing::process_temp_root() / "aosat_pass_emulator_test.cadu";
  b.write_to_file(path);
  std::ifstream in(path, std::ios::binary);
  std::vector<std::uint8_t> file((std::istreambuf_iterator<char>(in)), {});
  CHECK(file == bytes);
  std::filesystem::remove(path);
}

TEST_CASE("fault settings pass through to the FaultInjector", "[emulator][faults]") {
  PassConfig c = tiny();
  const auto clean = PassEmulator(c).run_to_bytes();
  FaultConfig f;
  f.seed = 3;
  f.bit_error_rate = 1e-5;
  c.faults = f;
  PassEmulator emu(c);
  const auto damaged = emu.run_to_bytes();
  CHECK(emu.fault_report().cadus.size() == emu.truth().cadus);
  CHECK(emu.fault_report().bits_flipped > 0);
  CHECK(damaged.size() == clean.size());
  CHECK(damaged != clean);
  c.faults->truncate_to_bytes = 1000;
  CHECK_THROWS_WITH(PassEmulator(c), Catch::Contains("truncate_to_bytes"));
}

TEST_CASE("test-pass options: APIDs left out, a camera's images lost, the experiment's kind",
          "[emulator]") {
  PassConfig cfg;
  cfg.duration_s = 30;
  cfg.recorded_s = 20;
  cfg.playback_age_s = 25;
  cfg.image_rate_hz = 1.0;
  cfg.omit_apids = {0x020, 0x021, 0x022};
  cfg.lost_camera = 1;
  cfg.lost_camera_from_s = -20;
  cfg.lost_camera_to_s = -10;
  cfg.experiment_kind = 5;
  PassEmulator em(cfg);
  (void)em.run_to_bytes();
  const auto& t = em.truth();
  std::size_t imu = 0, pen = 0, kind5 = 0, cam1 = 0, cam1_in_loss = 0;
  for (const auto& s : t.samples) {
    imu += s.apid == 0x020 || s.apid == 0x021 || s.apid == 0x022;
    pen += s.apid == 0x030;
    if (s.stream == "EVENT_EXPERIMENT")
      kind5 += std::visit([](auto x) { return static_cast<double>(x); }, s.values.at(2)) == 5.0;
  }
  for (const auto& im : t.images) {
    if (im.camera != 1) continue;
    ++cam1;
    const double ts = static_cast<double>(im.t_tai_ns - t.clock.pass_start_tai_ns) * 1e-9;
    cam1_in_loss += ts >= -20 && ts < -10;
  }
  CHECK(imu == 0);
  CHECK(t.packets_per_apid.count(0x020) == 0);
  CHECK(pen > 1000);
  CHECK(kind5 >= 2);  // start and stop
  CHECK(cam1 > 0);
  CHECK(cam1_in_loss == 0);
  CHECK_THROWS_AS(parse_pass_config("[pass]\nexperiment_kind = 7\n", "x.toml"), std::exception);
  CHECK(parse_pass_config("[pass]\nomit_apids = [0x020, 34]\n", "x.toml").omit_apids ==
        std::vector<std::uint16_t>{0x020, 0x022});
}

TEST_CASE("the BEAD event leaves the crater of the gravity-regime scaling in the bed",
          "[emulator]") {
  PassConfig cfg;
  cfg.duration_s = 20;
  cfg.recorded_s = 20;
  cfg.playback_age_s = 25;
  PassEmulator em(cfg);
  (void)em.run_to_bytes();
  const auto& bed = em.truth().bed;
  REQUIRE(bed.craters.size() == 1);
  const auto& c = bed.craters[0];
  // Holsapple (1993), dry sand: rho V / m = 0.132 (g a / U^2)^-0.51, R = 1.33 V^(1/3).
  const double a = 0.00125, m = 2700 * 4.0 / 3.0 * M_PI * a * a * a;
  const double v = 0.132 * std::pow(c.g_eff_m_s2 * a / (0.4875 * 0.4875), -0.51) * m / 1650.0;
  CHECK(c.volume_m3 == Approx(v).epsilon(1e-5));
  CHECK(c.radius_m == Approx(1.33 * std::cbrt(v)).epsilon(1e-5));
  CHECK(c.x_m == -0.05);
  CHECK(c.y_m == 0.05);
  // 0.25 RPM: g_eff = omega^2 r at the bed below the muzzle (r = hypot(0.05, z)).
  const double w = 0.25 * 2 * M_PI / 60, z0 = bed.height_m(c.x_m, c.y_m);
  CHECK(c.g_eff_m_s2 == Approx(w * w * std::hypot(0.05, z0)).epsilon(1e-6));
  CHECK(2 * c.radius_m == Approx(0.040).epsilon(0.1));  // about 40 mm across here
  // The bed: unchanged before the impact; after it the bowl's bottom h below, the crest H above.
  CHECK(bed.height_m(c.x_m, c.y_m, c.t_s - 1e-3) == z0);
  CHECK(bed.height_m(c.x_m, c.y_m, c.t_s) == Approx(z0 - c.depth_m));
  CHECK(bed.height_m(c.x_m + c.radius_m, c.y_m, c.t_s + 1) -
            bed.height_m(c.x_m + c.radius_m, c.y_m) ==
        Approx(c.rim_height_m));
  CHECK(c.rim_height_m == Approx(c.depth_m / 3));
  // Excavated volume = deposited volume (rim + blanket to 2 R): numerically, on a polar grid.
  double vol = 0;
  const int n = 4000;
  for (int i = 0; i < n; ++i) {
    const double r = (i + 0.5) * 2 * c.radius_m / n;
    vol += c.dz_m(r) * 2 * M_PI * r * (2 * c.radius_m / n);
  }
  CHECK(std::abs(vol) < 1e-3 * c.volume_m3);
}
