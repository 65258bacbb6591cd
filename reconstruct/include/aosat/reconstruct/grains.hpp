// Grains in camera images: decoding (raw mono8, PNG, JPEG), detection with subpixel centroids
// and sizes, linking into tracks, and lifting laser-lit track points to chamber coordinates.
//
// Detection: background and noise from the image histogram (median, 1.4826 MAD), a Gaussian
// matched filter (the PSF) for finding peaks, then per grain:
//  - unresolved grains (image smaller than ~2.5 PSF widths): the iterated Gaussian-mask
//    centroid of Thompson, Larson & Webb 2002 (Biophys. J. 82:2775), close to the maximum-
//    likelihood estimate for a Gaussian spot and far faster than a full least-squares fit;
//  - resolved grains: the intensity-weighted centroid of the half-maximum region, which a flat
//    disk's plateau needs (a Gaussian mask wanders on it).
// The half-maximum region is grown by descent from the peak (never uphill), so touching grains
// stay separate, and it gives the size: equivalent radius sqrt(area / pi).
//
// Linking: constant-velocity prediction per track, gating at max_link_px, global nearest-
// neighbour assignment by ascending distance (greedy; Crocker & Grier 1996, J. Colloid Interface
// Sci. 179:298 use the same gated nearest-neighbour idea), tracks survive max_gap_frames missed
// detections. Greedy instead of Hungarian assignment keeps 1000 grains per frame well under a
// millisecond; ambiguous pairs are rare when the gate is below half the grain spacing.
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
};

struct Detection {
  double x_px = 0, y_px = 0;  // subpixel centroid, pixel centres at integers (OpenCV convention)
  double amplitude = 0;       // peak above background (DN)
  double flux = 0;            // sum above background over the half-maximum region (DN)
  double radius_px = 0;       // equivalent radius of the half-maximum region
  double snr = 0;             // amplitude / noise sigma
  bool resolved = false;      // centroid from the region (true) or the Gaussian mask (false)
};

struct DetectionStats {
  double background = 0, noise_sigma = 0;
  std::size_t peaks = 0, merged = 0;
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
};

struct Track {
  int id = 0;
  std::vector<TrackPoint> points;  // increasing frame; missed frames are absent
};

struct TrackerDef {
  double max_link_px = 8.0;  // gate on the distance to the predicted position
  int max_gap_frames = 3;    // missed detections a track survives (overlaps hide grains)
  int min_points = 2;        // shorter tracks are dropped from the output
};

class Tracker {
 public:
  explicit Tracker(TrackerDef def = {});
  // Frames must come in increasing order; a frame number may skip (a lost image).
  void push(int frame, const std::vector<Detection>& detections);
  // Ends all tracks and returns those with at least min_points points, in id order.
  std::vector<Track> finish();
  std::size_t active() const { return active_.size(); }

 private:
  struct Active {
    Track track;
    int last_frame = 0;
  };
  TrackerDef def_;
  std::vector<Active> active_;
  std::vector<Track> done_;
  int next_id_ = 0;
  int last_frame_ = -1;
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
