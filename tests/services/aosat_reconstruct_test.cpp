// `aosat reconstruct` end to end (emulate -> ingest -> reconstruct through the executable) on short
// emulated passes, against the emulator's truth:
//  - an images-only pass (IMU and ADCS APIDs left out on board) gets the same grain tracks and
//    bed profiles as the full pass of the same seed, and says that the spin state was skipped;
//  - a pass whose camera 1 images are lost in the middle: the other cameras' tracks are those of
//    the full pass, camera 1 has no track point in the loss;
//  - the experiment science products: the penetrometer's resistance gradient within 10 % of the
//    emulator's analytic one, a bead crater's depth and diameter within 10 % of the crater the
//    emulator made, a settling product on the emulator's drift model (grains never settle there)
//    and the one-line summaries of `aosat experiments`.
#include <hdf5.h>
#include <hdf5_hl.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <regex>
#include <string>
#include <vector>

#include "run_process.hpp"
#include "temp_dir.hpp"

using aosat::testing::run;
using aosat::testing::slurp;
using aosat::testing::TempDir;

namespace {

const std::string kAosat = AOSAT_EXE;

// The [pass] table every pass here shares: recorded over [-70, -70 + recorded_s] s of pass time,
// dumped in an 80 s pass at 2 Mbit/s (every image arrives), no spin change inside the recording.
std::string pass_toml(const std::string& extra, double image_rate_hz = 1.0,
                      double recorded_s = 60.0) {
  return "[pass]\nseed = 5\nduration_s = 80\nplayback_age_s = 70\nbit_rate_bps = 2000000\n"
         "spin_cmd_at_s = 500\nimage_rate_hz = " +
         std::to_string(image_rate_hz) + "\nrecorded_s = " + std::to_string(recorded_s) + "\n" +
         extra;
}

struct Pass {
  TempDir dir;
  std::string h5;
  nlohmann::json truth;
  aosat::testing::Result reconstruct;
  explicit Pass(const std::string& label) : dir(label) {}
};

// Emulates (config text), ingests and reconstructs one pass.
std::unique_ptr<Pass> make_pass(const std::string& label, const std::string& toml,
                                const std::vector<std::string>& reconstruct_extra = {}) {
  auto p = std::make_unique<Pass>(label);
  const auto d = p->dir.path();
  { std::ofstream(d / "pass.toml") << toml; }
  const auto em =
      run({kAosat, "emulate", "--config", (d / "pass.toml").string(), "--out",
           (d / "pass.cadu").string(), "--truth", (d / "truth.json").string(), "--quiet"},
          d);
  INFO(em.err);
  REQUIRE(em.exit_code == 0);
  p->truth = nlohmann::json::parse(slurp(d / "truth.json"));
  p->h5 = (d / "pass.h5").string();
  const auto in = run({kAosat, "ingest", (d / "pass.cadu").string(), "--out", p->h5}, d);
  INFO(in.err);
  REQUIRE(in.exit_code == 0);
  std::vector<std::string> rc = {kAosat, "reconstruct", p->h5};
  rc.insert(rc.end(), reconstruct_extra.begin(), reconstruct_extra.end());
  p->reconstruct = run(rc, d);
  INFO(p->reconstruct.err);
  REQUIRE(p->reconstruct.exit_code == 0);
  return p;
}

// ---- reading the product back (HDF5 C API: the test checks the layout docs/reconstruct.md gives)
struct File {
  hid_t id;
  explicit File(const std::string& path) : id(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT)) {
    REQUIRE(id >= 0);
  }
  ~File() { H5Fclose(id); }
  bool has(const std::string& path) const {
    std::size_t pos = 0;
    while ((pos = path.find('/', pos + 1)) != std::string::npos)
      if (H5Lexists(id, path.substr(0, pos).c_str(), H5P_DEFAULT) <= 0) return false;
    return H5Lexists(id, path.c_str(), H5P_DEFAULT) > 0;
  }
  std::vector<double> doubles(const std::string& path) const {
    REQUIRE(has(path));
    const hid_t d = H5Dopen2(id, path.c_str(), H5P_DEFAULT);
    const hid_t s = H5Dget_space(d);
    std::vector<double> v(static_cast<std::size_t>(H5Sget_simple_extent_npoints(s)));
    if (!v.empty()) H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
    H5Sclose(s);
    H5Dclose(d);
    return v;
  }
  double attr(const std::string& obj, const std::string& name) const {
    INFO(obj << " attribute " << name);
    REQUIRE(H5Aexists_by_name(id, obj.c_str(), name.c_str(), H5P_DEFAULT) > 0);
    double v = NAN;
    REQUIRE(H5LTget_attribute_double(id, obj.c_str(), name.c_str(), &v) >= 0);
    return v;
  }
  std::string text(const std::string& obj, const std::string& name) const {
    INFO(obj << " attribute " << name);
    REQUIRE(H5Aexists_by_name(id, obj.c_str(), name.c_str(), H5P_DEFAULT) > 0);
    const hid_t a = H5Aopen_by_name(id, obj.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
    const hid_t t = H5Aget_type(a);
    std::string s(H5Tget_size(t), '\0');
    H5Aread(a, t, s.data());
    H5Tclose(t);
    H5Aclose(a);
    return s.substr(0, s.find('\0'));
  }
};

std::string experiment_group(const Pass& p) {
  // The one experiment of an emulated pass: its id is 1 + seed % 60000 (emulator timeline).
  return "/reconstruct/experiments/" + std::to_string(1 + p.truth.at("seed").get<int>() % 60000);
}

const Pass& full_pass() {
  static const auto p = make_pass("reconstruct-full", pass_toml(""));
  return *p;
}

}  // namespace

TEST_CASE("an images-only pass gets tracks and profiles, the spin state is skipped and said so",
          "[reconstruct_cli]") {
  const Pass& full = full_pass();
  const auto p =
      make_pass("reconstruct-images-only", pass_toml("omit_apids = [0x020, 0x021, 0x022]\n"));
  // Nothing of IMU_A, IMU_B, ADCS left the spacecraft; the rest did.
  CHECK_FALSE(p->truth.at("streams").contains("IMU_A"));
  CHECK_FALSE(p->truth.at("streams").contains("ADCS"));
  CHECK(p->truth.at("streams").contains("PEN"));
  CHECK(p->reconstruct.out.find("spin state SKIPPED") != std::string::npos);
  File f(p->h5), g(full.h5);
  CHECK_FALSE(f.has("/reconstruct/spin"));
  CHECK(g.has("/reconstruct/spin/omega_BN_B"));
  CHECK(f.text("/reconstruct", "spin_state").rfind("skipped: no IMU or ADCS", 0) == 0);
  CHECK(g.text("/reconstruct", "spin_state").rfind("smoothed", 0) == 0);
  // Tracks and profiles are those of the full pass of the same seed (the images are the same).
  for (int cam = 0; cam < 4; ++cam) {
    const std::string c = "/reconstruct/cam" + std::to_string(cam);
    INFO(c);
    const auto px = f.doubles(c + "/track_pixel");
    CHECK(px == g.doubles(c + "/track_pixel"));
    CHECK(f.doubles(c + "/bed_height_z_B") == g.doubles(c + "/bed_height_z_B"));
    if (cam == 0) CHECK(px.size() > 100);
  }
  CHECK(f.doubles("/reconstruct/cam2/bed_height_z_B").size() >= 8);
  // The penetration product is there, without the effective-gravity normalisation, and says so.
  const std::string e = experiment_group(*p);
  CHECK(f.text(e, "status").rfind("partial: no spin state", 0) == 0);
  CHECK(f.attr(e, "gravity_normalised") == 0.0);
  CHECK_FALSE(f.has(e + "/g_eff_mps2"));
  CHECK(f.has(e + "/force_n"));
  CHECK(g.attr(e, "gravity_normalised") == 1.0);
}

TEST_CASE("camera 1's images lost in the middle: the other cameras' tracks are unaffected",
          "[reconstruct_cli]") {
  const Pass& full = full_pass();
  // Recording spans [-70, -10] s of pass time: camera 1 loses [-50, -30).
  const auto p =
      make_pass("reconstruct-lost-camera", pass_toml("lost_camera = 1\nlost_camera_from_s = -50.0\n"
                                                     "lost_camera_to_s = -30.0\n"));
  CHECK(p->truth.at("images").at("by_camera").at("cam1").get<int>() <
        full.truth.at("images").at("by_camera").at("cam1").get<int>());
  File f(p->h5), g(full.h5);
  for (int cam : {0, 2, 3}) {
    const std::string c = "/reconstruct/cam" + std::to_string(cam);
    INFO(c);
    CHECK(f.doubles(c + "/track_pixel") == g.doubles(c + "/track_pixel"));
    CHECK(f.doubles(c + "/track_id") == g.doubles(c + "/track_id"));
  }
  const auto t = f.doubles("/reconstruct/cam1/track_time_tai_ns");
  REQUIRE_FALSE(t.empty());
  const double start_ns = 850435200000000000.0;  // PassConfig::pass_start_tai_ns (pass time 0)
  std::size_t inside = 0, outside = 0;
  for (double x : t) {
    const double ts = (x - start_ns) * 1e-9;
    (ts >= -50 && ts < -30 ? inside : outside)++;
  }
  CHECK(inside == 0);
  CHECK(outside > 0);
}

TEST_CASE("penetration: the resistance gradient within 10 % of the emulator's analytic one",
          "[reconstruct_cli]") {
  const Pass& p = full_pass();
  File f(p.h5);
  const std::string e = experiment_group(p);
  INFO(f.text(e, "status") << " | " << f.text(e, "summary"));
  REQUIRE(f.text(e, "status") == "ok");
  CHECK(f.text(e, "analysis") == "penetration");
  const auto& pen = p.truth.at("penetration");
  // Emulator: F = A rho g_eff (k1 d + k2 d^2 / D) with g_eff = omega^2 r at the plate, so at the
  // contact (the plate axis at the true surface) dF/dd = A rho g_eff k1.
  const double omega = 0.25 * 2 * M_PI / 60;  // spin_rpm, constant in this recording
  const double z0 = pen.at("surface_z_m").get<double>();
  const double g_contact = omega * omega * std::hypot(0.05, z0);  // axis +X, plate at y = 0.05
  const double k_true = pen.at("plate_area_m2").get<double>() *
                        pen.at("bulk_density_kg_m3").get<double>() * g_contact *
                        pen.at("k1").get<double>();
  const double c_true = pen.at("plate_area_m2").get<double>() *
                        pen.at("bulk_density_kg_m3").get<double>() * g_contact *
                        pen.at("k2").get<double>() / pen.at("plate_diameter_m").get<double>();
  const double k = f.attr(e, "resistance_gradient_n_m");
  const double ks = f.attr(e, "resistance_gradient_sigma_n_m");
  const double c = f.attr(e, "quadratic_n_m2");
  const double contact = f.attr(e, "surface_z_m") - f.attr(e, "contact_offset_m");
  INFO("k " << k << " +- " << ks << " (true " << k_true << "), c " << c << " (true " << c_true
            << "), contact z " << contact << " (true " << z0 << "), g_ref "
            << f.attr(e, "g_ref_mps2") << " (true " << g_contact << ")");
  CHECK(std::abs(k - k_true) < 0.10 * k_true);
  CHECK(std::abs(c - c_true) < 0.25 * c_true);
  CHECK(ks > 0);
  CHECK(std::abs(contact - z0) < 1e-3);  // the force onset finds the true surface
  CHECK(std::abs(f.attr(e, "g_ref_mps2") - g_contact) < 0.01 * g_contact);
  CHECK(f.doubles(e + "/force_n").size() == f.doubles(e + "/time_tai_ns").size());
  // `aosat experiments` prints the one-line summary.
  const auto ex = run({kAosat, "experiments", p.h5}, p.dir.path());
  REQUIRE(ex.exit_code == 0);
  CHECK(ex.out.find("science: penetration: dF/dd = ") != std::string::npos);
}

TEST_CASE("bead impact: crater depth and diameter within 10 % of the emulator's crater",
          "[reconstruct_cli]") {
  // A laboratory whose bead muzzle fires at the crossing of the two laser sheets (in the ICD
  // geometry it aims 50 mm off both, where no profile sees the crater).
  TempDir gd("reconstruct-geometry");
  std::string geo = slurp(AOSAT_SOURCE_DIR "/configs/geometry.toml");
  const std::regex muzzle(R"(muzzle_m = \[-0\.05, 0\.05, 0\.03\])");
  REQUIRE(std::regex_search(geo, muzzle));
  geo = std::regex_replace(geo, muzzle, "muzzle_m = [0.0, 0.0, 0.03]");
  const auto geo_path = (gd.path() / "geometry.toml").string();
  std::ofstream(geo_path) << geo;
  const auto p = make_pass("reconstruct-bead",
                           pass_toml("experiment_kind = 5\ngeometry_file = \"" + geo_path + "\"\n"),
                           {"--geometry", geo_path});
  REQUIRE(p->truth.at("craters").size() == 1);
  const auto& c = p->truth.at("craters").at(0);
  CHECK(c.at("x_m").get<double>() == 0.0);
  File f(p->h5);
  const std::string e = experiment_group(*p);
  INFO(f.text(e, "status") << " | " << f.text(e, "summary"));
  REQUIRE(f.text(e, "status") == "ok");
  const double d_true = c.at("diameter_m"), h_true = c.at("depth_m"),
               rim_true = c.at("rim_height_m");
  const double d = f.attr(e, "crater_diameter_m"), h = f.attr(e, "crater_depth_m"),
               rim = f.attr(e, "rim_height_m");
  INFO("diameter " << d << " (true " << d_true << "), depth " << h << " (true " << h_true
                   << "), rim " << rim << " (true " << rim_true << ")");
  CHECK(std::abs(d - d_true) < 0.10 * d_true);
  CHECK(std::abs(h - h_true) < 0.10 * h_true);
  CHECK(std::abs(rim - rim_true) < 0.30 * rim_true);
  CHECK(f.doubles(e + "/sheet_laser").size() == 2);  // both sheets cross the impact point
  const auto ex = run({kAosat, "experiments", p->h5}, p->dir.path());
  CHECK(ex.out.find("science: bead impact: crater diameter") != std::string::npos);
}

TEST_CASE("settling on the emulator's drift model: grains never settle, and the product says so",
          "[reconstruct_cli]") {
  // Grains drift at a constant ~0.5 mm/s (emulator/README.md): the moving fraction stays near 1
  // and no settling time exists. 2 images/s so consecutive LED frames of a camera are 3 s apart.
  const auto p = make_pass("reconstruct-settle", pass_toml("experiment_kind = 1\n", 2.0, 40.0));
  File f(p->h5);
  const std::string e = experiment_group(*p);
  INFO(f.text(e, "status") << " | " << f.text(e, "summary"));
  CHECK(f.text(e, "analysis") == "settling");
  const auto frac = f.doubles(e + "/fraction_moving");
  REQUIRE(frac.size() >= 3);
  for (double x : frac) CHECK(x > 0.8);
  CHECK(f.attr(e, "settled") == 0.0);
  CHECK(std::isnan(f.attr(e, "settling_time_s")));
  CHECK(f.text(e, "summary").rfind("settling: not settled", 0) == 0);
}

TEST_CASE("a vibration pass: 3D tracks from cameras 0 and 2 and the size segregation product",
          "[reconstruct_cli]") {
  // The emulator's vibration pass segregates its grains by size (large ones rise) and takes the
  // LED images of cameras 0 and 2 together; truth.json "segregation" holds the true drift.
  const auto p = make_pass("reconstruct-vibration",
                           pass_toml("experiment_kind = 3\ngrains = 200\n", 2.0, 60.0));
  File f(p->h5);
  const auto r_B = f.doubles("/reconstruct/tracks3d/r_B");
  const auto ids = f.doubles("/reconstruct/tracks3d/track_id");
  const auto cov = f.doubles("/reconstruct/tracks3d/cov_B");
  REQUIRE(ids.size() > 100);
  CHECK(r_B.size() == 3 * ids.size());
  CHECK(cov.size() == 9 * ids.size());
  const std::string e = experiment_group(*p);
  INFO(f.text(e, "status") << " | " << f.text(e, "summary"));
  CHECK(f.text(e, "analysis") == "segregation");
  CHECK(f.doubles(e + "/mean_height_m").size() == 8 * 3);
  const double trend = f.attr(e, "track_trend_m_s"), sigma = f.attr(e, "track_trend_sigma_m_s");
  const double truth = p->truth.at("segregation").at("drift_trend_m_s").get<double>();
  CHECK(truth > 0);
  CHECK(trend > 0);  // the Brazil-nut sign
  CHECK(std::abs(trend - truth) < std::max(3 * sigma, 0.1 * truth));
  WARN("vibration pass: track trend " << trend * 1e3 << " +- " << sigma * 1e3
                                      << " mm/s against the true drift " << truth * 1e3 << " mm/s; "
                                      << ids.size() << " 3D track points");
}
