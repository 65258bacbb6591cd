// Laser-sheet bed profiles on synthetic images (tests/reconstruct/support/laser_synth.hpp):
// bed height within 0.5 mm, crater depth and diameter within 10 %, rim height, surface change,
// and the degenerate camera/sheet pairs refused with a message.
#include "aosat/reconstruct/laser_profile.hpp"

#include <catch2/catch.hpp>
#include <cmath>

#include "support/laser_synth.hpp"

using namespace aosat;
using namespace aosat::reconstruct;
namespace rt = aosat::reconstruct::testing;

TEST_CASE("flat and tilted beds: height within 0.5 mm from camera 0 and laser 2",
          "[laser_profile]") {
  const auto lab = geometry::nominal_laboratory();
  const auto& cam = lab.camera(0);
  const auto& sheet = lab.laser(2);
  for (double tilt : {0.0, 0.05}) {
    auto z = [&](double s) { return -0.09 + tilt * s; };
    const cv::Mat img = rt::render_laser(cam, sheet, z, 2.0, 5);
    const auto line = extract_laser_line(img);
    CHECK(line.size() > 500);
    const auto prof = triangulate_profile(line, cam, sheet, lab.chamber);
    REQUIRE(prof.s_m.size() > 500);
    double worst = 0;
    for (std::size_t i = 0; i < prof.s_m.size(); ++i) {
      worst = std::max(worst, std::abs(prof.points_B[i].z() - z(prof.s_m[i])));
      CHECK(prof.points_B[i].y() == Approx(0.0).margin(1e-12));  // on the sheet y = 0
    }
    INFO("tilt " << tilt << " worst height error " << worst * 1e3 << " mm");
    CHECK(worst < 0.5e-3);
    const auto h = bed_height(prof, -0.05, 0.05);
    REQUIRE(h);
    CHECK(*h == Approx(z(0.0)).margin(0.1e-3));
  }
}

TEST_CASE("crater after a bead impact: depth and diameter within 10 %, rim height",
          "[laser_profile]") {
  const auto lab = geometry::nominal_laboratory();
  const auto& cam = lab.camera(2);  // laser 1 (x = 0) face-on
  const auto& sheet = lab.laser(1);
  rt::Crater c;
  c.centre_s = 0.02;
  c.depth = 0.004;
  c.radius = 0.012;
  c.rim = 0.0012;
  // The bed at z = -0.085 (camera 2 sees z in [-0.10, -0.02] on the sheet).
  auto flat = [](double) { return -0.085; };
  auto cratered = [&](double s) { return -0.085 + c.dz(s); };
  const auto before = triangulate_profile(
      extract_laser_line(rt::render_laser(cam, sheet, flat, 2.0, 1)), cam, sheet, lab.chamber);
  const auto after = triangulate_profile(
      extract_laser_line(rt::render_laser(cam, sheet, cratered, 2.0, 2)), cam, sheet, lab.chamber);
  for (const SurfaceProfile* ref : {&before, static_cast<const SurfaceProfile*>(nullptr)}) {
    const auto m = measure_crater(after, ref);
    REQUIRE(m);
    INFO((ref ? "with" : "without")
         << " pre-impact profile: depth " << m->depth_m * 1e3 << " mm, diameter "
         << m->diameter_m * 1e3 << " mm, rim " << m->rim_height_m * 1e3 << " mm");
    CHECK(m->centre_s_m == Approx(c.centre_s).margin(1e-3));
    CHECK(m->depth_m == Approx(c.depth).epsilon(0.10));
    CHECK(m->diameter_m == Approx(2 * c.radius).epsilon(0.10));
    CHECK(m->rim_height_m == Approx(c.rim).margin(0.3e-3));
    CHECK(m->depth_below_rim_m == Approx(c.depth + c.rim).epsilon(0.10));
  }
}

TEST_CASE("surface change under the penetrometer plate", "[laser_profile]") {
  const auto lab = geometry::nominal_laboratory();
  const auto& cam = lab.camera(1);  // at y = +0.10 looking -Y: laser 2 face-on
  const auto& sheet = lab.laser(2);
  // A 2 mm deep, 20 mm wide depression at s = 0.03 (the plate pressed in), flat elsewhere.
  auto flat = [](double) { return -0.08; };
  auto pressed = [](double s) { return -0.08 - (std::abs(s - 0.03) < 0.01 ? 0.002 : 0.0); };
  const auto b = triangulate_profile(extract_laser_line(rt::render_laser(cam, sheet, flat, 2.0, 3)),
                                     cam, sheet, lab.chamber);
  const auto a = triangulate_profile(
      extract_laser_line(rt::render_laser(cam, sheet, pressed, 2.0, 4)), cam, sheet, lab.chamber);
  const auto under = surface_change(b, a, 0.025, 0.035);
  REQUIRE(under);
  CHECK(under->mean_dz_m == Approx(-0.002).margin(0.2e-3));
  const auto away = surface_change(b, a, -0.05, -0.02);
  REQUIRE(away);
  CHECK(away->mean_dz_m == Approx(0.0).margin(0.1e-3));
  CHECK_FALSE(surface_change(b, a, 0.5, 0.6));
}

TEST_CASE("degenerate or empty input is refused with a message, not a crash", "[laser_profile]") {
  const auto lab = geometry::nominal_laboratory();
  CHECK_THROWS_WITH(triangulate_profile({}, lab.camera(0), lab.laser(1), lab.chamber),
                    Catch::Contains("lies in the plane of laser 1"));
  CHECK(extract_laser_line(cv::Mat()).empty());
  CHECK(extract_laser_line(cv::Mat(480, 640, CV_8UC1, cv::Scalar(9))).empty());
  SurfaceProfile empty;
  CHECK_FALSE(measure_crater(empty));
  CHECK_FALSE(bed_height(empty, -1, 1));
}
