// Grain detection and linking on synthetic images (tests/reconstruct/support/grain_synth.hpp):
// localisation error near the Cramer-Rao bound, sizes of resolved grains, the same detections
// from raw, PNG and JPEG bytes, tracks that survive missed detections, and laser-sheet lifting.
#include "aosat/reconstruct/grains.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "aosat/reconstruct/track_metrics.hpp"
#include "support/grain_synth.hpp"

using namespace aosat;
using namespace aosat::reconstruct;
namespace rt = aosat::reconstruct::testing;

namespace {
// Nearest detection to (x, y), or nullptr beyond max_px.
const Detection* nearest(const std::vector<Detection>& d, double x, double y, double max_px) {
  const Detection* best = nullptr;
  double bd = max_px;
  for (const auto& e : d) {
    const double r = std::hypot(e.x_px - x, e.y_px - y);
    if (r < bd) bd = r, best = &e;
  }
  return best;
}

double rmse_x(double snr, double sigma, int n, std::mt19937& rng) {
  const double noise = 4.0;
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  std::vector<rt::Spot> spots;
  for (int k = 0; k < n; ++k)  // a grid of spots 20 px apart, random subpixel phases
    spots.push_back(
        {20.0 + 20 * (k % 30) + u(rng), 20.0 + 20 * (k / 30) + u(rng), snr * noise, sigma});
  const cv::Mat img = rt::render(640, 480, spots, 20, noise, rng);
  DetectorDef def;
  def.psf_sigma_px = sigma;
  const auto det = detect_grains(img, def);
  double s = 0;
  int m = 0;
  for (const auto& sp : spots)
    if (const Detection* d = nearest(det, sp.x, sp.y, 2.0)) {
      s += (d->x_px - sp.x) * (d->x_px - sp.x);
      ++m;
    }
  REQUIRE(m > 0.95 * n);
  return std::sqrt(s / m);
}
}  // namespace

TEST_CASE("localisation error is within 1.5x of the Cramer-Rao bound at SNR >= 10", "[grains]") {
  std::mt19937 rng(3);
  for (double snr : {10.0, 20.0, 40.0}) {
    const double crb = rt::crb_x(snr * 4.0, 1.2, 4.0);
    const double rmse = rmse_x(snr, 1.2, 300, rng);
    INFO("SNR " << snr << ": RMSE " << rmse << " px, CRB " << crb << " px");
    CHECK(rmse < 1.5 * crb);
    CHECK(rmse > 0.7 * crb);  // a bound, not beaten: checks the CRB and the metric are sane
  }
}

TEST_CASE("every grain of a sparse field is found once, no false detections", "[grains]") {
  rt::MovieDef md;
  md.grains = 150;
  md.frames = 1;
  const auto movie = rt::make_movie(md);
  const auto det = detect_grains(movie.frames[0]);
  int found = 0;
  for (const auto& t : movie.truth)
    found += nearest(det, t.points[0].x_px, t.points[0].y_px, 1.5) != nullptr;
  // Grains placed at random overlap sometimes; all but a few percent are separable.
  CHECK(found >= 145);
  CHECK(det.size() <= 150);
}

TEST_CASE("resolved grains: centroid and equivalent radius of a blurred disk", "[grains]") {
  cv::Mat img(200, 200, CV_8UC1, cv::Scalar(15));
  // Disks drawn with 8 bits of subpixel precision, blurred by the PSF.
  cv::circle(img, cv::Point(80 * 256 + 77, 90 * 256 + 179), 12 * 256, cv::Scalar(200), cv::FILLED,
             cv::LINE_AA, 8);
  cv::circle(img, cv::Point(150 * 256, 40 * 256), 6 * 256, cv::Scalar(160), cv::FILLED, cv::LINE_AA,
             8);
  cv::GaussianBlur(img, img, cv::Size(0, 0), 1.2);
  const auto det = detect_grains(img);
  REQUIRE(det.size() == 2);
  const Detection* big = nearest(det, 80.3, 90.7, 1.0);
  REQUIRE(big);
  CHECK(big->resolved);
  CHECK(big->x_px == Approx(80 + 77 / 256.0).margin(0.1));
  CHECK(big->y_px == Approx(90 + 179 / 256.0).margin(0.1));
  CHECK(big->radius_px == Approx(12.0).epsilon(0.08));
  const Detection* small = nearest(det, 150, 40, 1.0);
  REQUIRE(small);
  CHECK(small->radius_px == Approx(6.0).epsilon(0.12));
}

TEST_CASE("a small grain on a large one and two small grains 2 px apart are each found",
          "[grains]") {
  // Same brightness, so only the outline tells the grains apart: a 4 px grain overlapping the
  // edge of a 20 px one (the distance transform has no maximum of its own there), and two
  // 4 px grains with a 2 px gap (merged by the blur into one component).
  std::mt19937 rng(11);
  std::normal_distribution<double> n01(0, 1);
  cv::Mat img(200, 240, CV_32F, cv::Scalar(20));
  auto disc = [&](double x, double y, double r) {
    cv::circle(img, cv::Point(static_cast<int>(x * 16), static_cast<int>(y * 16)),
               static_cast<int>(r * 16), cv::Scalar(55), cv::FILLED, cv::LINE_AA, 4);
  };
  disc(70, 100, 20);
  disc(70 + 21.5, 100 - 4, 4);  // overlaps the large disc by 2.5 px
  disc(170, 60, 4);
  disc(180, 60, 4);
  cv::GaussianBlur(img, img, cv::Size(0, 0), 1.0);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) img.at<float>(y, x) += static_cast<float>(4 * n01(rng));
  cv::Mat u8;
  img.convertTo(u8, CV_8U);
  const auto det = detect_grains(u8);
  CHECK(det.size() == 4);
  const Detection* big = nearest(det, 70, 100, 1.0);
  REQUIRE(big);
  CHECK(big->radius_px == Approx(20).epsilon(0.1));
  const Detection* on_big = nearest(det, 91.5, 96, 2.0);
  REQUIRE(on_big);
  CHECK(on_big->radius_px == Approx(4).margin(1.5));
  CHECK(nearest(det, 170, 60, 1.0));
  CHECK(nearest(det, 180, 60, 1.0));

  DetectorDef off;
  off.residual_min_px = 0;  // without the residual markers the small grain is swallowed
  CHECK_FALSE(nearest(detect_grains(u8, off), 91.5, 96, 2.0));
}

TEST_CASE("raw, PNG and JPEG bytes decode to the same detections", "[grains]") {
  rt::MovieDef md;
  md.grains = 60;
  md.frames = 1;
  md.amplitude = 150;
  const cv::Mat img = rt::make_movie(md).frames[0];
  const std::vector<std::uint8_t> raw(img.data, img.data + img.total());
  std::vector<std::uint8_t> png, jpg;
  cv::imencode(".png", img, png);
  cv::imencode(".jpg", img, jpg, {cv::IMWRITE_JPEG_QUALITY, 95});
  const auto r0 = decode_image(0, 640, 480, raw);
  const auto r1 = decode_image(1, 640, 480, png);
  const auto r2 = decode_image(2, 640, 480, jpg);
  REQUIRE(r0.ok());
  REQUIRE(r1.ok());
  REQUIRE(r2.ok());
  CHECK(cv::norm(r0.image, r1.image, cv::NORM_INF) == 0);  // PNG is lossless
  const auto d0 = detect_grains(r0.image), d2 = detect_grains(r2.image);
  int close = 0;
  for (const auto& d : d0) close += nearest(d2, d.x_px, d.y_px, 0.3) != nullptr;
  CHECK(close >= static_cast<int>(d0.size()) - 2);  // JPEG q95 moves centroids < 0.3 px
}

TEST_CASE("bad image bytes give a clear error naming the problem", "[grains]") {
  CHECK_THAT(decode_image(0, 640, 480, std::vector<std::uint8_t>(100)).error,
             Catch::Contains("exactly width x height"));
  CHECK_THAT(decode_image(1, 640, 480, std::vector<std::uint8_t>(100, 7)).error,
             Catch::Contains("not a valid PNG"));
  CHECK_THAT(decode_image(2, 640, 480, {}).error, Catch::Contains("no bytes"));
  CHECK_THAT(decode_image(9, 640, 480, {1}).error, Catch::Contains("unknown encoding"));
  CHECK_THAT(decode_image(0, 0, 480, {}).error, Catch::Contains("size out of range"));
  cv::Mat img(100, 80, CV_8UC1, cv::Scalar(3));
  std::vector<std::uint8_t> png;
  cv::imencode(".png", img, png);
  CHECK_THAT(decode_image(1, 640, 480, png).error, Catch::Contains("not the declared size"));
  CHECK(detect_grains(cv::Mat()).empty());
  CHECK(detect_grains(cv::Mat(480, 640, CV_8UC1, cv::Scalar(0))).empty());
}

TEST_CASE("tracks link across frames and survive missed detections", "[grains]") {
  rt::MovieDef md;
  md.grains = 120;
  md.frames = 15;
  md.miss_fraction = 0.05;
  const auto movie = rt::make_movie(md);
  Tracker tr;
  for (int f = 0; f < md.frames; ++f) tr.push(f, detect_grains(movie.frames[f]));
  const auto tracks = tr.finish();
  const auto m = track_metrics(movie.truth, tracks, 5.0);
  INFO("alpha " << m.alpha << " beta " << m.beta << " JSC " << m.jaccard_points << " JSCtheta "
                << m.jaccard_tracks);
  CHECK(m.jaccard_tracks >= 0.9);
  CHECK(m.alpha >= 0.85);
  CHECK(m.beta >= 0.8);
}

TEST_CASE("grains lit by a laser sheet are placed on the sheet in chamber coordinates",
          "[grains]") {
  const auto lab = geometry::nominal_laboratory();
  const auto& cam = lab.camera(2);  // at x = -0.10 looking +X: sees laser 1 (x = 0) face-on
  const auto& sheet = lab.laser(1);
  const Eigen::Vector3d r_true(0.0, 0.031, -0.12);
  Eigen::Vector2d px;
  REQUIRE(cam.project(r_true, px));
  const auto r = pixel_on_sheet(cam, sheet, px);
  REQUIRE(r);
  CHECK((*r - r_true).norm() < 1e-9);
  // Camera 0 looks along the sheet of laser 1 (its centre is in the plane): no triangulation.
  REQUIRE(lab.camera(0).project(Eigen::Vector3d(0, 0.0, -0.12), px));
  CHECK_FALSE(pixel_on_sheet(lab.camera(0), sheet, px));
  // With distortion, the detected (distorted) pixel is undistorted before triangulation.
  geometry::Camera dc = cam;
  dc.distortion = {-0.12, 0.03, 0.001, -0.0005, 0.0};
  Eigen::Vector2d ideal;
  REQUIRE(dc.project(r_true, ideal));
  std::vector<cv::Point3d> obj{
      {(dc.to_camera(r_true)).x(), dc.to_camera(r_true).y(), dc.to_camera(r_true).z()}};
  std::vector<cv::Point2d> img;
  const cv::Matx33d K(dc.fx_px, 0, dc.cx_px, 0, dc.fy_px, dc.cy_px, 0, 0, 1);
  cv::projectPoints(obj, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K,
                    cv::Vec<double, 5>(-0.12, 0.03, 0.001, -0.0005, 0.0), img);
  const auto rd = pixel_on_sheet(dc, sheet, {img[0].x, img[0].y});
  REQUIRE(rd);
  CHECK((*rd - r_true).norm() < 1e-6);
  std::vector<Track> tracks{
      {0, {{3, img[0].x, img[0].y, 0, 0, {}}, {4, img[0].x, img[0].y, 0, 0, {}}}, {}}};
  lift_to_sheet(tracks, dc, sheet, {4});
  CHECK_FALSE(tracks[0].points[0].r_B_m);
  REQUIRE(tracks[0].points[1].r_B_m);
  CHECK((*tracks[0].points[1].r_B_m - r_true).norm() < 1e-6);
}

namespace {
// Detections straight from positions (the linker's unit of input).
std::vector<Detection> dets_at(const std::vector<Eigen::Vector2d>& p, double r = 2.0) {
  std::vector<Detection> d;
  for (const auto& q : p) {
    Detection e;
    e.x_px = q.x();
    e.y_px = q.y();
    e.radius_px = r;
    e.sigma_px = 0.1;
    d.push_back(e);
  }
  return d;
}
}  // namespace

TEST_CASE("grains falling under the effective gravity link at speeds far beyond the old 8 px gate",
          "[grains][tracker]") {
  // 40 grains released from rest on a 60 px grid, a = 0.4 px/frame^2 down: after 25 frames they
  // move 10 px/frame. The prior acceleration is the gravity in the image.
  std::mt19937 rng(9);
  std::normal_distribution<double> n01(0, 1);
  const double a = 0.4;
  TrackerDef def;
  def.gravity_px_per_frame2 = {0, a};
  def.gravity_sigma_px_per_frame2 = 0.05;
  Tracker tr(def);
  std::vector<Track> truth(40);
  for (int f = 0; f < 26; ++f) {
    std::vector<Eigen::Vector2d> p;
    for (int g = 0; g < 40; ++g) {
      const Eigen::Vector2d q(30 + 60 * (g % 10) + 0.1 * n01(rng),
                              20 + 25 * (g / 10) + 0.5 * a * f * f + 0.1 * n01(rng));
      p.push_back(q);
      truth[g].id = g;
      truth[g].points.push_back({f, q.x(), q.y(), 2, 0, {}, 0.1});
    }
    tr.push(f, dets_at(p));
  }
  const auto tracks = tr.finish();
  const auto m = track_metrics(truth, tracks, 3.0);
  INFO("JSC tracks " << m.jaccard_tracks << ", tracks " << tracks.size());
  CHECK(m.jaccard_tracks == Approx(1.0));
  CHECK(tracks.size() == 40);
  // Per-track acceleration and velocity at the mean frame (12.5), within 3 sigma.
  for (const auto& t : tracks) {
    REQUIRE(t.kinematics.fitted);
    const auto& k = t.kinematics;
    CHECK(std::abs(k.acceleration_px_per_frame2.y() - a) <
          3 * k.acceleration_sigma_px_per_frame2.y());
    CHECK(std::abs(k.velocity_px_per_frame.y() - a * k.t_ref_frame) <
          3 * k.velocity_sigma_px_per_frame.y());
    CHECK(k.acceleration_sigma_px_per_frame2.y() < 0.01);
  }
}

TEST_CASE("global assignment resolves a crossing that greedy nearest-neighbour gets wrong",
          "[grains][tracker]") {
  // Two grains on known straight paths cross; at the crossing frame the detections are closer
  // to the other grain's prediction for one of them, never for both: the LAP keeps identities.
  Tracker tr;
  for (int f = 0; f < 12; ++f) {
    const Eigen::Vector2d a(100 + 3.0 * f, 100 + 1.0 * f), b(100 + 3.0 * f, 122 - 1.0 * f);
    tr.push(f, dets_at({a, b}));
  }
  const auto tracks = tr.finish();
  REQUIRE(tracks.size() == 2);
  for (const auto& t : tracks) {
    CHECK(t.points.size() == 12);
    const double dy = t.points.back().y_px - t.points.front().y_px;
    CHECK(std::abs(std::abs(dy) - 11.0) < 0.5);  // each kept its own direction through the crossing
  }
}

TEST_CASE("merge and split events are reported", "[grains][tracker]") {
  // A at rest; B approaches and vanishes onto A at frame 5 (merge); C leaves A at frame 10.
  Tracker tr;
  int merge_frame = 5, split_frame = 10;
  for (int f = 0; f < 15; ++f) {
    std::vector<Eigen::Vector2d> p{{200, 200}};
    if (f < merge_frame) p.push_back({200 + 2.0 * (merge_frame - f), 200});
    if (f >= split_frame) p.push_back({200, 200 - 2.0 * (f - split_frame + 1)});
    tr.push(f, dets_at(p, 2.5));
  }
  const auto tracks = tr.finish();
  const auto& ev = tr.events();
  REQUIRE(tracks.size() == 3);
  bool merge = false, split = false;
  for (const auto& e : ev) {
    if (e.kind == TrackEventKind::kMerge && e.frame == merge_frame) merge = true;
    if (e.kind == TrackEventKind::kSplit && e.frame == split_frame) split = true;
  }
  CHECK(merge);
  CHECK(split);
  CHECK(ev.size() == 2);
}
