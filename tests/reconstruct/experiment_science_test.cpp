// The experiment science unit (experiment_science.hpp) on synthetic data with known answers:
// penetration force from the depth-linear-plus-quadratic law in a depth-dependent effective
// gravity, measured against a laser surface 2 mm off; the bed height at the penetrometer from two
// sheets of a separable surface; a paraboloid crater seen through the sheet's centre and along a
// chord; grains whose speeds decay exponentially (analytic settling time).
#include <catch2/catch.hpp>
#include <cmath>
#include <functional>
#include <random>

#include "aosat/reconstruct/experiment_science.hpp"
#include "aosat/reconstruct/grains.hpp"
#include "support/grain_synth.hpp"

using namespace aosat;
using namespace aosat::reconstruct;
namespace rt = aosat::reconstruct::testing;

namespace {

constexpr double kRho = 1650.0, kPlateD = 0.02, kK1 = 12.0, kK2 = 3.0;
const double kArea = M_PI * 0.25 * kPlateD * kPlateD;
const double kOmega = 0.25 * 2 * M_PI / 60;

double g_at(const Eigen::Vector3d& r) {
  return kOmega * kOmega * std::hypot(r.y(), r.z());  // spin about +X
}

struct PenCase {
  PenetrometerSamples s;
  double z_true = -0.09;
};

PenCase pen_case(const geometry::Penetrometer& pen, double max_extension_m) {
  PenCase c;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0.0, 2e-8);
  for (int i = 0; i <= 6000; ++i) {
    const double t = i * 0.01, ext = max_extension_m * i / 6000.0;
    const Eigen::Vector3d plate = pen.plate_centre_B(ext);
    const double d = c.z_true - plate.z();
    const double f = d > 0 ? kArea * kRho * g_at(plate) * (kK1 * d + kK2 * d * d / kPlateD) : 0.0;
    c.s.t_s.push_back(t);
    c.s.extension_m.push_back(ext);
    c.s.force_n.push_back(f + noise(rng));
    c.s.g_eff_mps2.push_back(g_at(plate));
  }
  return c;
}

SurfaceProfile sheet_profile(int laser, const std::function<double(double, double)>& z) {
  SurfaceProfile p;
  p.laser = laser;
  p.camera = laser == 1 ? 2 : 0;
  for (double s = -0.09; s <= 0.09; s += 0.0005) {
    // laser 1: plane x = 0, s = y; laser 2: plane y = 0, s = -x
    const double x = laser == 1 ? 0.0 : -s, y = laser == 1 ? s : 0.0;
    p.s_m.push_back(s);
    p.points_B.emplace_back(x, y, z(x, y));
  }
  return p;
}

// The emulator's crater shape (truth.hpp BedCrater): bowl, rim crest at r = R, r^-3 blanket.
double crater_dz(double r, double R, double h, double H) {
  if (r >= 2 * R) return 0.0;
  const double q = r / R;
  return q <= 1 ? H - (h + H) * (1 - q * q) : H / (q * q * q);
}

}  // namespace

TEST_CASE("penetration: k, c and the contact from a depth-dependent gravity", "[experiments]") {
  const auto lab = geometry::nominal_laboratory();
  const auto& pen = lab.penetrometer;
  const PenCase c = pen_case(pen, 0.15);
  const double laser_z = c.z_true + 0.002;  // the laser surface reads 2 mm high
  const auto r = analyse_penetration(pen, c.s, laser_z);
  const Eigen::Vector3d contact(pen.axis_xy_B.x(), pen.axis_xy_B.y(), c.z_true);
  const double g0 = g_at(contact);
  const double k_true = kArea * kRho * g0 * kK1, c_true = kArea * kRho * g0 * kK2 / kPlateD;
  INFO("k " << r.resistance_gradient_n_m << " +- " << r.resistance_gradient_sigma_n_m << " true "
            << k_true << "; c " << r.quadratic_n_m2 << " true " << c_true << "; offset "
            << r.contact_offset_m << "; " << r.note);
  REQUIRE(r.fitted);
  CHECK(r.gravity_normalised);
  CHECK(std::abs(r.resistance_gradient_n_m - k_true) < 0.01 * k_true);
  CHECK(std::abs(r.quadratic_n_m2 - c_true) < 0.02 * c_true);
  CHECK(std::abs(r.contact_offset_m - 0.002) < 1e-4);
  CHECK(std::abs(r.g_ref_mps2 - g0) < 1e-3 * g0);
  // Honest uncertainty: the error is within 4 sigma.
  CHECK(std::abs(r.resistance_gradient_n_m - k_true) <
        4 * r.resistance_gradient_sigma_n_m + 1e-3 * k_true);
  CHECK(r.rms_residual_n < 5e-8);
  // The depth axis is below the laser surface as given.
  CHECK(r.depth_m.back() == Approx(laser_z - pen.plate_centre_B(0.15).z()));
  // The mean gradient over the stroke exceeds the one at the contact (the quadratic term).
  CHECK(r.mean_gradient_n_m > r.resistance_gradient_n_m);

  SECTION("without the spin state gravity is taken as constant: the fit runs and says so") {
    PenetrometerSamples s = c.s;
    s.g_eff_mps2.clear();
    const auto q = analyse_penetration(pen, s, laser_z);
    REQUIRE(q.fitted);
    CHECK_FALSE(q.gravity_normalised);
    CHECK(std::isnan(q.g_ref_mps2));
  }
  SECTION("a plate that never reaches the surface gives no fit, and why") {
    const PenCase shallow = pen_case(pen, 0.10);  // plate stops at z = -0.07
    const auto q = analyse_penetration(pen, shallow.s, shallow.z_true);
    CHECK_FALSE(q.fitted);
    CHECK(q.note.rfind("no fit", 0) == 0);
    CHECK(q.depth_m.size() == shallow.s.t_s.size());
  }
  SECTION("mismatched arrays are refused") {
    PenetrometerSamples s = c.s;
    s.force_n.pop_back();
    CHECK_THROWS_AS(analyse_penetration(pen, s, laser_z), std::invalid_argument);
  }
}

TEST_CASE("bed height at the penetrometer from two sheets of a separable surface",
          "[experiments]") {
  const auto lab = geometry::nominal_laboratory();
  const auto z = [](double x, double y) {
    return -0.09 + 0.003 * std::cos(2 * M_PI * x / 0.1) + 0.002 * std::sin(2 * M_PI * y / 0.08);
  };
  const std::vector<SurfaceProfile> both = {sheet_profile(1, z), sheet_profile(2, z)};
  const auto h = surface_height_at(both, lab, 0.05, 0.05);
  REQUIRE(h);
  CHECK(*h == Approx(z(0.05, 0.05)).margin(2e-6));
  // One sheet only: its height at the foot of the perpendicular (laser 1: (0, 0.05)).
  const auto one = surface_height_at({both[0]}, lab, 0.05, 0.05);
  REQUIRE(one);
  CHECK(*one == Approx(z(0.0, 0.05)).margin(2e-6));
  CHECK_FALSE(surface_height_at({}, lab, 0.05, 0.05));
}

TEST_CASE("bead crater through the centre and along a chord", "[experiments]") {
  const auto lab = geometry::nominal_laboratory();
  const double R = 0.02, h = 0.0054, H = h / 3;
  const Eigen::Vector2d impact(0.0, 0.004);  // on sheet 1 (x = 0), 4 mm off sheet 2 (y = 0)
  const auto flat = [](double x, double y) { return -0.09 + 0.001 * x + 0.002 * y; };
  const auto cratered = [&](double x, double y) {
    return flat(x, y) + crater_dz(std::hypot(x - impact.x(), y - impact.y()), R, h, H);
  };
  std::vector<TimedProfile> profiles;
  for (int laser : {1, 2}) {
    profiles.push_back({5.0, sheet_profile(laser, flat)});
    profiles.push_back({20.0, sheet_profile(laser, cratered)});
    profiles.push_back({30.0, sheet_profile(laser, cratered)});
  }
  const auto r = analyse_bead_impact(profiles, 10.0, impact, lab);
  INFO(r.note);
  REQUIRE(r.found);
  REQUIRE(r.sheets.size() == 2);
  // The nearest sheet (through the centre) gives the crater.
  CHECK(r.diameter_m == Approx(2 * R).epsilon(0.03));
  CHECK(r.depth_m == Approx(h).epsilon(0.03));
  // The 1 mm median smoothing of measure_crater takes the sharp crest (a kink at r = R) down by
  // about half a sample's slope: 7 % here at 0.5 mm spacing.
  CHECK(r.rim_height_m == Approx(H).epsilon(0.10));
  CHECK(r.rim_height_m < H);
  for (const auto& s : r.sheets) {
    INFO("laser " << s.laser << " offset " << s.sheet_offset_m << " chord depth " << s.chord.depth_m
                  << " diameter " << s.diameter_m << " depth " << s.depth_m);
    CHECK(s.t_before_s == 5.0);
    CHECK(s.t_after_s == 30.0);
    // The chord 4 mm off the centre is shallower and narrower; the axisymmetric reading restores
    // the crater.
    if (s.laser == 2) {
      CHECK(s.sheet_offset_m == Approx(0.004));
      CHECK(s.chord.depth_m < 0.97 * h);
      CHECK(s.diameter_m == Approx(2 * R).epsilon(0.03));
      CHECK(s.depth_m == Approx(h).epsilon(0.05));
    }
    CHECK(s.change.points > 10);
    CHECK(s.change.mean_dz_m < 0);
  }
  SECTION("no crater on the sheets: not found, and why") {
    std::vector<TimedProfile> none;
    for (int laser : {1, 2}) {
      none.push_back({5.0, sheet_profile(laser, flat)});
      none.push_back({20.0, sheet_profile(laser, flat)});
    }
    const auto q = analyse_bead_impact(none, 10.0, impact, lab);
    CHECK_FALSE(q.found);
    CHECK(q.note.find("no depression") != std::string::npos);
  }
}

TEST_CASE("settling time of grains whose speeds decay exponentially", "[experiments]") {
  // Grain i moves at v_i exp(-t / tau) along a random direction, v_i uniform on [a, b]; it stops
  // counting as moving once v_i exp(-t / tau) < v_thr, so the moving fraction is
  // f(t) = (b - v_thr exp(t / tau)) / (b - a) and f = 0.1 at t* = tau ln((b - 0.1 (b - a)) /
  // v_thr).
  const double tau = 20.0, a = 2.0, b = 8.0, dt = 1.0;
  SettlingDef def;  // 1 px between points 1 s apart: v_thr = 1 px/s
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> loc(0.0, 0.05);  // centroid error, px
  std::vector<TimedTrack> tracks;
  for (int i = 0; i < 400; ++i) {
    const double v0 = a + (b - a) * u(rng), phi = 2 * M_PI * u(rng);
    TimedTrack tr;
    double s = 0;
    for (int k = 0; k <= 80; ++k) {
      const double t = k * dt;
      // distance travelled: integral of v0 exp(-t / tau)
      s = v0 * tau * (1 - std::exp(-t / tau));
      tr.push_back({t, 100 + s * std::cos(phi) + loc(rng), 100 + s * std::sin(phi) + loc(rng)});
    }
    tracks.push_back(tr);
  }
  const auto r = analyse_settling(tracks, 0.0, 80.0, def);
  // The segment speed is the mean over [t, t + dt], i.e. the speed at about t + dt / 2: the
  // segment's midpoint time, which analyse_settling uses.
  const double t_star = tau * std::log((b - 0.1 * (b - a)) / 1.0);
  INFO("settling " << r.settling_time_s << " +- " << r.settling_time_sigma_s << " (analytic "
                   << t_star << "); " << r.note);
  REQUIRE(r.settled);
  CHECK(r.speed_threshold_px_s == Approx(1.0));
  CHECK(r.bin_s == Approx(3.0));
  CHECK(std::abs(r.settling_time_s - t_star) < 0.05 * t_star);
  CHECK(std::abs(r.settling_time_s - t_star) < 3 * r.settling_time_sigma_s);
  CHECK(r.settling_time_sigma_s < 3.0);
  CHECK(r.fraction_moving.front() == 1.0);
  CHECK(r.fraction_moving.back() == 0.0);
  CHECK(r.mean_speed_px_s.front() == Approx(0.5 * (a + b)).epsilon(0.1));
  SECTION("grains that keep moving: not settled") {
    const auto q = analyse_settling(tracks, 0.0, 20.0, def);
    CHECK_FALSE(q.settled);
    CHECK(q.note.rfind("not settled", 0) == 0);
  }
}

TEST_CASE("settling time from detected and linked images within 10 % of the analytic one",
          "[experiments][tracker]") {
  // The same exponential decay as above, now rendered (Gaussian spots, SNR 20) and taken through
  // detect_grains and the Tracker (motion model, LAP, stop and rescue hypotheses), as `aosat
  // reconstruct` does: 80 grains, one per row 11 px apart in two columns, moving along x at
  // v_i exp(-t / tau), v_i uniform on [a, b]; frames 1 s apart.
  const double tau = 20.0, a = 2.0, b = 8.0;
  const int n_rows = 40, frames = 81;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> v0(2 * n_rows), x0(2 * n_rows), y0(2 * n_rows);
  for (int i = 0; i < 2 * n_rows; ++i) {
    v0[i] = a + (b - a) * u(rng);
    x0[i] = (i < n_rows ? 20.0 : 330.0) + u(rng);
    y0[i] = 20.0 + 11.0 * (i % n_rows) + u(rng);
  }
  Tracker tracker;
  std::vector<TimedTrack> truth(2 * n_rows);
  for (int k = 0; k < frames; ++k) {
    std::vector<rt::Spot> spots;
    for (int i = 0; i < 2 * n_rows; ++i) {
      const double x = x0[i] + v0[i] * tau * (1 - std::exp(-k / tau));
      spots.push_back({x, y0[i], 80.0, 1.2});
      truth[i].push_back({static_cast<double>(k), x, y0[i]});
    }
    tracker.push(k, detect_grains(rt::render(640, 480, spots, 20, 4.0, rng)));
  }
  std::vector<TimedTrack> linked;
  for (const auto& t : tracker.finish()) {
    TimedTrack tt;
    for (const auto& p : t.points) tt.push_back({static_cast<double>(p.frame), p.x_px, p.y_px});
    linked.push_back(tt);
  }
  const auto r = analyse_settling(linked, 0.0, frames - 1.0);
  const auto rt_truth = analyse_settling(truth, 0.0, frames - 1.0);
  const double t_star = tau * std::log((b - 0.1 * (b - a)) / 1.0);
  INFO(linked.size() << " tracks; settling " << r.settling_time_s << " +- "
                     << r.settling_time_sigma_s << " s, from the true tracks "
                     << rt_truth.settling_time_s << " s, analytic " << t_star << " s");
  REQUIRE(r.settled);
  CHECK(linked.size() <= 2 * n_rows + 4);  // at most a few broken tracks
  CHECK(std::abs(r.settling_time_s - t_star) < 0.1 * t_star);
  CHECK(std::abs(r.settling_time_s - rt_truth.settling_time_s) < 0.05 * t_star);
}
