// A vibration pass of the emulator (experiment kind 3: its grains segregate by size, truth.hpp
// SegregationTruth; cameras 0 and 2 take their LED images together), 60 s of recording at 2
// images/s with 400 grains, reduced to what the 3D tests need: each stereo pair's detections
// matched and triangulated (stereo.hpp), and the true grains of both views.
#pragma once

#include <map>
#include <vector>

#include "aosat/emulator/pass_emulator.hpp"
#include "aosat/reconstruct/grains.hpp"
#include "aosat/reconstruct/stereo.hpp"
#include "aosat/reconstruct/tracks3d.hpp"

namespace aosat::reconstruct::testing {

struct VibrationPass {
  emulator::PassTruth truth;
  std::vector<StereoFrame> frames;  // t_s: emulator time (s from the pass start)
  // Per frame, the true grains in view of both cameras (camera 0's truth records).
  std::vector<std::vector<emulator::TruthGrain>> seen;
  // Per frame, the ids of those whose disc no other drawn grain's disc touches in either view
  // (the centroid of a partly hidden disc is biased, by construction).
  std::vector<std::vector<int>> clean;
};

inline bool disc_clear(const std::vector<emulator::TruthGrain>& all,
                       const emulator::TruthGrain& g) {
  for (const auto& o : all)
    if (o.id != g.id && (o.pixel - g.pixel).norm() < o.radius_px + g.radius_px + 3) return false;
  return true;
}

inline const VibrationPass& vibration_pass() {
  static const VibrationPass pass = [] {
    emulator::PassConfig cfg;
    cfg.experiment_kind = 3;
    cfg.duration_s = 200;  // link time to bring down every image of the recording
    cfg.bit_rate_bps = 2e6;
    cfg.recorded_s = 60;
    cfg.playback_age_s = 5;
    cfg.image_rate_hz = 2.0;
    cfg.grains = 400;
    emulator::PassEmulator em(cfg);
    (void)em.run_to_bytes();
    VibrationPass p;
    p.truth = em.truth();
    const auto lab = geometry::nominal_laboratory();
    DetectorDef dd;
    dd.psf_sigma_px = 0.8;
    std::map<std::int64_t, const emulator::TruthImage*> cam0;
    std::map<std::int64_t, std::vector<Detection>> det0;
    for (const auto& im : p.truth.images) {
      if (im.illumination != 0x01 || (im.camera != 0 && im.camera != 2)) continue;
      const auto dec = decode_image(im.encoding, im.width, im.height, im.bytes);
      if (!dec.ok()) continue;
      auto det = detect_grains(dec.image, dd);
      if (im.camera == 0) {
        det0[im.t_tai_ns] = std::move(det);
        cam0[im.t_tai_ns] = &im;
        continue;
      }
      const auto a = det0.find(im.t_tai_ns);
      if (a == det0.end()) continue;
      const double t = static_cast<double>(im.t_tai_ns - p.truth.clock.pass_start_tai_ns) * 1e-9;
      p.frames.push_back({t, match_stereo(lab.camera(0), a->second, lab.camera(2), det)});
      std::map<int, bool> in2;
      for (const auto& g : im.grains) in2[g.id] = g.in_view;
      std::map<int, bool> clear2;
      for (const auto& g : im.grains) clear2[g.id] = disc_clear(im.grains, g);
      std::vector<emulator::TruthGrain> both;
      std::vector<int> clean;
      const auto& g0 = cam0[im.t_tai_ns]->grains;
      for (const auto& g : g0)
        if (g.in_view && in2[g.id]) {
          both.push_back(g);
          if (clear2[g.id] && disc_clear(g0, g)) clean.push_back(g.id);
        }
      p.seen.push_back(std::move(both));
      p.clean.push_back(std::move(clean));
    }
    return p;
  }();
  return pass;
}

}  // namespace aosat::reconstruct::testing
