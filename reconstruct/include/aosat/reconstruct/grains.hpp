// Grains in camera images: decoding (raw mono8, PNG, JPEG), detection with subpixel centroids
// and sizes, linking into tracks, and lifting laser-lit track points to chamber coordinates.
//
// Detection (detect_grains), for grains from point-like to tens of pixels across: background and
// noise from the image histogram, a Gaussian matched filter (the PSF), then two scales of
// segmentation on the thresholded filtered image:
//  - resolved grains (a connected component wider than a point spot of its brightness): the
//    distance transform gives each grain's scale (its inscribed radius) and one marker per
//    grain (Soille 2003, Morphological Image Analysis, sec. 9.3); touching and overlapping
//    grains are split between the markers by the markers' power diagram (radical lines, exact
//    for overlapping discs) or cv::watershed on the intensity (Beucher & Meyer 1993); a small
//    grain on a larger one gets a marker from the residual outside the larger one's disc and its
//    centre from a circle fit to its outline; centroid and size from each cell's half-maximum
//    region;
//  - point-like grains: local maxima of the filtered image, the half-maximum region grown by
//    descent from each peak (never uphill, so touching spots stay separate) and the iterated
//    Gaussian-mask centroid of Thompson, Larson & Webb 2002 (Biophys. J. 82:2775), near the
//    Cramer-Rao bound.
// Each detection has position with its 1-sigma uncertainty, size, brightness and a quality (the
// matched-filter response in noise sigmas, TrackMate's "quality").
//
// Linking (Tracker): per frame a global linear assignment of tracks to detections (the frame-to-
// frame LAP of Jaqaman et al. 2008, Nat. Methods 5:695, as in TrackMate) on Kalman predictions
// of a constant-acceleration motion model (Bar-Shalom et al. 2001, sec. 6.3.3) whose prior
// acceleration is the chamber's effective gravity in the image where the caller knows it; cost
// the negative log-likelihood of the innovation, chi-square gated. Gaps: a track keeps
// predicting (with growing uncertainty) for max_gap_frames missed frames. At finish: merge and
// split events, and per-track velocity and acceleration with their uncertainties.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "aosat/geometry/geometry.hpp"

namespace aosat::reconstruct {

// ICD APID 0x060 encodings.
enum class ImageEncoding : std::uint8_t { kRawMono8 = 0, kPng = 1, kJpeg = 2 };

struct ImageDecodeResult {
  cv::Mat image;      // CV_8UC1, empty on error
  std::string error;  // empty on success; names the encoding, sizes and what was wrong
  bool ok() const { return error.empty(); }
};

// Decodes downlinked image bytes. Raw needs exactly width x height bytes; PNG/JPEG must decode
// to the declared size (colour is converted to grey). Never throws on bad bytes.
ImageDecodeResult decode_image(std::uint8_t encoding, int width, int height,
                               const std::vector<std::uint8_t>& bytes);

struct DetectorDef {
  double psf_sigma_px = 1.2;       // Gaussian PSF (blur) of the optics, 1 sigma
  double threshold_sigma = 5.0;    // peak threshold, in noise sigmas of the matched-filter image
  int max_iterations = 10;         // Gaussian-mask iterations
  double converge_px = 2e-3;       // well below the CRB (0.017 px at SNR 50)
  int max_region_radius_px = 40;   // half-maximum region growth bound (10 mm grain at 0.15 m)
  double min_separation_px = 2.0;  // peaks closer than this to a brighter detection are dropped
  bool split_resolved = true;      // resolved grains by distance transform + watershed
  double split_overlap = 1.0;      // a marker inside this fraction of a larger one's radius merges
  bool split_power = true;         // split between markers by their power diagram (discs of
                                   // equal brightness); false: cv::watershed on the intensity
  double residual_min_px = 2.0;    // depth of a protrusion beyond the markers' discs that is a
                                   // grain of its own (a small grain on a large one); 0: off
};

struct Detection {
  double x_px = 0, y_px = 0;  // subpixel centroid, pixel centres at integers (OpenCV convention)
  double amplitude = 0;       // peak above background (DN)
  double flux = 0;            // sum above background over the half-maximum region (DN)
  double radius_px = 0;       // equivalent radius of the half-maximum region
  double snr = 0;             // amplitude / noise sigma
  bool resolved = false;      // centroid from the region (true) or the Gaussian mask (false)
  double sigma_px = 0;        // 1-sigma centroid uncertainty per axis (noise model, see .cpp)
  double quality = 0;         // matched-filter response at the grain, in filtered-noise sigmas
};

struct DetectionStats {
  double background = 0, noise_sigma = 0;
  std::size_t peaks = 0, merged = 0;
  std::size_t resolved = 0, split = 0;  // resolved grains, extra grains from watershed splits
  std::size_t candidates = 0;           // components tested for resolved grains
  std::size_t residual = 0;             // markers of small grains on larger ones (protrusions)
};

std::vector<Detection> detect_grains(const cv::Mat& image_u8, const DetectorDef& def = {},
                                     DetectionStats* stats = nullptr);

// --- Tracks -------------------------------------------------------------------------------
struct TrackPoint {
  int frame = 0;
  double x_px = 0, y_px = 0;
  double radius_px = 0;
  double flux = 0;
  std::optional<Eigen::Vector3d> r_B_m;  // chamber coordinates, for laser-lit points
  double sigma_px = 0;                   // the detection's centroid uncertainty
};

// Constant-acceleration least-squares fit over the whole track, at its mean frame t_ref;
// time unit one frame (px/frame, px/frame^2). Acceleration NaN for tracks under four points.
struct TrackKinematics {
  bool fitted = false;
  double t_ref_frame = 0;
  Eigen::Vector2d position_px = Eigen::Vector2d::Zero();
  Eigen::Vector2d velocity_px_per_frame = Eigen::Vector2d::Zero();
  Eigen::Vector2d velocity_sigma_px_per_frame = Eigen::Vector2d::Zero();
  Eigen::Vector2d acceleration_px_per_frame2 = Eigen::Vector2d::Zero();
  Eigen::Vector2d acceleration_sigma_px_per_frame2 = Eigen::Vector2d::Zero();
};

struct Track {
  int id = 0;
  std::vector<TrackPoint> points;  // increasing frame; missed frames are absent
  TrackKinematics kinematics;      // filled by Tracker::finish
};

enum class TrackEventKind : std::uint8_t { kMerge, kSplit };
// kMerge: `track` ended at frame - 1 onto `other`; kSplit: `track` began at frame out of `other`.
struct TrackEvent {
  TrackEventKind kind = TrackEventKind::kMerge;
  int frame = 0;
  int track = 0, other = 0;
};

struct TrackerDef {
  double max_link_px = 25.0;  // largest step per frame of a track without a velocity yet
  int max_gap_frames = 3;     // missed detections a track survives (overlaps hide grains)
  int min_points = 2;         // shorter tracks are dropped from the output
  double gate_chi2 = 13.8;    // innovation gate, chi-square 2 dof at 99.9 %
  // Motion model (px, frames): white jerk and random-walk position per frame; the prior
  // acceleration of a new track (the effective gravity projected into the image, 0 when not
  // known) and its uncertainty.
  double jerk_px = 0.05, diffusion_px = 0.5;
  Eigen::Vector2d gravity_px_per_frame2 = Eigen::Vector2d::Zero();
  double gravity_sigma_px_per_frame2 = 0.5;
  double position_floor_px = 0.1;  // added in quadrature to each detection's sigma_px
  double nominal_sigma_px = 0.2;   // a typical detection's sigma (the no-link cost, search radius)
  double min_search_px = 4.0;      // gate floor for tracks with a velocity (bounces, collisions)
  double stop_switch_cost = 6.0;   // extra cost of linking a moving track as stopped (-2 ln p)
  bool rescue = true;  // a track no hypothesis continues may take a detection within max_link_px
};

class Tracker {
 public:
  explicit Tracker(TrackerDef def = {});
  // Frames must come in increasing order; a frame number may skip (a lost image).
  void push(int frame, const std::vector<Detection>& detections);
  // Ends all tracks and returns those with at least min_points points, in id order.
  std::vector<Track> finish();
  // Merge and split events found by the last finish(), by track id.
  const std::vector<TrackEvent>& events() const { return events_; }
  std::size_t active() const;

 private:
  struct Active {
    Track track;
    int last_frame = 0;
    Eigen::Vector3d sx = Eigen::Vector3d::Zero(), sy = Eigen::Vector3d::Zero();  // p, v, a
    Eigen::Matrix3d P = Eigen::Matrix3d::Zero();  // shared by both axes (isotropic noise)
  };
  TrackerDef def_;
  std::vector<Active> active_;
  std::vector<Track> done_;
  std::vector<TrackEvent> events_;
  int next_id_ = 0;
  int first_frame_ = -1, last_frame_ = -1;
  void retire(Active& a);
};

// --- Camera geometry ----------------------------------------------------------------------
// Removes lens distortion (Brown-Conrady, via cv::undistortPoints) from a detected pixel.
Eigen::Vector2d undistort_pixel(const geometry::Camera& cam, const Eigen::Vector2d& pixel);
// Point where the viewing ray of a (distorted) pixel meets a laser sheet, in B; empty when the
// ray is nearly parallel to the sheet (within min_angle_rad) or meets it behind the camera.
std::optional<Eigen::Vector3d> pixel_on_sheet(const geometry::Camera& cam,
                                              const geometry::LaserSheet& sheet,
                                              const Eigen::Vector2d& pixel,
                                              double min_angle_rad = 0.05);
// Fills r_B_m of every point whose frame is in lit_frames (frames lit by that sheet).
void lift_to_sheet(std::vector<Track>& tracks, const geometry::Camera& cam,
                   const geometry::LaserSheet& sheet, const std::vector<int>& lit_frames);

}  // namespace aosat::reconstruct
