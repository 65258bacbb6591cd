// What aosat-reconstructd computes while a pass arrives, before the pass's final reconstruction
// (pass_reconstruction.hpp): a forward-filter spin estimate over the most recent samples and the
// bed profile of every laser image as it arrives. DDS-free: the daemon hands in the samples it
// received (plain ingest types) and publishes what comes back.
#pragma once

#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "aosat/geometry/geometry.hpp"
#include "aosat/ingest/telemetry.hpp"

namespace aosat::reconstruction {

struct LiveSpinState {
  std::int64_t t_tai_ns = 0;
  double q_BN[4] = {0, 0, 0, 1};  // x y z w, the convention of /reconstruct/spin q_BN
  double omega_BN_B_radps[3] = {0, 0, 0};
  double omega_dot_BN_B_radps2[3] = {0, 0, 0};
  double sigma_omega_radps[3] = {0, 0, 0};
  double g_floor_mps2 = 0;  // |apparent acceleration| at the chamber floor centre (0, 0, -0.16) m
};

// The spin filter run live: the multiplicative EKF of reconstruct::filter_spin (forward only,
// docs/reconstruct.md 1) over the samples of the last window_s seconds, so one estimate costs the
// same however long the pass has run. The smoothed (RTS) state comes at pass end.
class LiveSpin {
 public:
  explicit LiveSpin(double window_s = 20.0) : window_s_(window_s) {}
  // Samples of IMU_A, IMU_B, ADCS and EVENT_SPIN_CMD; other streams are ignored. Times are the
  // samples' t_tai_ns as received (the time correlation in force at the ingest).
  void add(const ingest::StreamDef& stream, const ingest::Sample& sample);
  bool has_new() const { return new_samples_ > 0; }
  // The filter's state at the newest sample; none while the window holds too little to solve.
  std::optional<LiveSpinState> estimate(const geometry::Laboratory& lab);
  // Why the last estimate gave none ("" after one that succeeded).
  const std::string& last_error() const { return last_error_; }

 private:
  struct Row {
    int kind;  // 0 IMU_A, 1 IMU_B, 2 ADCS, 3 SPIN_CMD
    std::int64_t t_tai_ns;
    double v[8];  // IMU: gyro, accel; ADCS: q (x y z w), rate, star tracker valid; SPIN_CMD: rpm
  };
  double window_s_;
  std::deque<Row> rows_;       // IMU and ADCS samples of the window
  std::vector<Row> commands_;  // every SPIN_CMD of the pass
  std::size_t new_samples_ = 0;
  std::string last_error_;
};

// The bed profile of one laser sheet in one image, resampled on a uniform grid along the sheet
// (the BedProfile topic's form): height z in B at s0_m + i ds_m, linear between the
// triangulated points (reconstruct::SurfaceProfile::z_at).
struct LiveBedProfile {
  int laser = 1;
  std::int64_t t_tai_ns = 0;
  std::uint32_t image_no = 0;
  double s0_m = 0, ds_m = 0;
  std::vector<double> height_m;
};
// Profiles of a laser-lit image without LED light (the images the bed profiles come from; docs/
// reconstruct.md 3); none for other images, undecodable ones, or a camera in the sheet's plane.
std::vector<LiveBedProfile> bed_profiles(const ingest::DecodedImage& image,
                                         const geometry::Laboratory& lab);

}  // namespace aosat::reconstruction
