// Grain detection and tracking benchmark on synthetic images (tests/reconstruct/support):
//  1. localisation RMSE against truth at several SNRs, next to the Cramer-Rao bound for that
//     blur and noise (goal: within 1.5x of the bound at SNR >= 10);
//  2. Particle Tracking Challenge metrics (Chenouard et al. 2014) at low, medium and high grain
//     density (goal: Jaccard index of tracks >= 0.9 at medium density);
//  3. throughput of detection + linking on 640x480 frames with 1,000 grains, one thread
//     (goal: >= 500 frames/s per core);
//  4. two-camera matching + triangulation (cameras 0 and 2 of ICD 5) at 1,000 grains per view
//     (goal: >= 100 frame pairs/s per core).
// Prints the tables and writes them to bench/results/reconstruct_grains.txt.
// Usage: reconstruct_bench_grains [output_file]
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <opencv2/core.hpp>
#include <sstream>
#include <string>

#include "aosat/reconstruct/grains.hpp"
#include "aosat/reconstruct/stereo.hpp"
#include "aosat/reconstruct/track_metrics.hpp"
#include "support/grain_synth.hpp"

using namespace aosat::reconstruct;
namespace rt = aosat::reconstruct::testing;

namespace {
// CPU time of this thread: the 2-core machine is shared, so wall time overstates a core's cost.
double cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
}  // namespace

int main(int argc, char** argv) {
  const std::string out_path =
      argc > 1 ? argv[1] : std::string(AOSAT_SOURCE_DIR) + "/bench/results/reconstruct_grains.txt";
  cv::setNumThreads(1);  // per-core figures
  std::ostringstream o;
  char line[400];

  o << "## 1. localisation error vs Cramer-Rao bound (Gaussian PSF, read noise 4 DN, 8-bit)\n";
  o << "| PSF sigma (px) | SNR (peak/noise) | spots | found | RMSE x (px) | RMSE y (px) | CRB (px) "
       "| RMSE / CRB |\n";
  o << "| --- | --- | --- | --- | --- | --- | --- | --- |\n";
  std::mt19937 rng(11);
  for (double sigma : {1.0, 1.5}) {
    for (double snr : {3.0, 5.0, 10.0, 20.0, 50.0}) {
      const double noise = 4.0;
      std::uniform_real_distribution<double> u(-0.5, 0.5);
      double sx = 0, sy = 0;
      int found = 0, total = 0;
      for (int rep = 0; rep < 4; ++rep) {
        std::vector<rt::Spot> spots;
        for (int k = 0; k < 600; ++k)
          spots.push_back(
              {16.0 + 20 * (k % 30) + u(rng), 16.0 + 20 * (k / 30) + u(rng), snr * noise, sigma});
        const cv::Mat img = rt::render(640, 480, spots, 20, noise, rng);
        DetectorDef def;
        def.psf_sigma_px = sigma;
        def.threshold_sigma = 4.0;
        const auto det = detect_grains(img, def);
        for (const auto& sp : spots) {
          ++total;
          double best = 2.0;
          const Detection* bd = nullptr;
          for (const auto& d : det) {
            const double r = std::hypot(d.x_px - sp.x, d.y_px - sp.y);
            if (r < best) best = r, bd = &d;
          }
          if (!bd) continue;
          ++found;
          sx += (bd->x_px - sp.x) * (bd->x_px - sp.x);
          sy += (bd->y_px - sp.y) * (bd->y_px - sp.y);
        }
      }
      const double crb = rt::crb_x(snr * noise, sigma, noise);
      const double rx = std::sqrt(sx / std::max(found, 1)), ry = std::sqrt(sy / std::max(found, 1));
      std::snprintf(line, sizeof line,
                    "| %.1f | %.0f | %d | %.1f %% | %.4f | %.4f | %.4f | %.2f |\n", sigma, snr,
                    total, 100.0 * found / total, rx, ry, crb, 0.5 * (rx + ry) / crb);
      o << line;
    }
  }
  o << "(CRB: x, y, amplitude unknown, background known, noise variance 16 + 1/12 DN^2; matched "
       "within 2 px)\n\n";

  o << "## 2. tracking, Particle Tracking Challenge metrics (eps = 5 px, 30 frames, SNR 30)\n";
  o << "| density | grains per frame | grains per 100x100 px | alpha | beta | JSC points | JSC "
       "tracks | RMSE (px) |\n";
  o << "| --- | --- | --- | --- | --- | --- | --- | --- |\n";
  struct Density {
    const char* name;
    int grains;
  };
  for (const Density& d : {Density{"low", 100}, Density{"medium", 400}, Density{"high", 1000}}) {
    rt::MovieDef md;
    md.grains = d.grains;
    md.frames = 30;
    md.speed_px = 1.5;
    md.diffusion_px = 0.3;
    md.amplitude = 120;
    md.noise = 4;
    md.miss_fraction = 0.02;
    const auto movie = rt::make_movie(md);
    Tracker tr;
    for (int f = 0; f < md.frames; ++f) tr.push(f, detect_grains(movie.frames[f]));
    const auto m = track_metrics(movie.truth, tr.finish(), 5.0);
    std::snprintf(line, sizeof line, "| %s | %d | %.1f | %.3f | %.3f | %.3f | %.3f | %.3f |\n",
                  d.name, d.grains, d.grains * 1e4 / (640.0 * 480.0), m.alpha, m.beta,
                  m.jaccard_points, m.jaccard_tracks, m.rmse_px);
    o << line;
  }
  o << "(grains move 1.5 px/frame rms plus a 0.3 px random walk; 2 % of detections hidden)\n\n";

  o << "## 3. throughput, one thread, 640x480, 1000 grains (detection + linking)\n";
  {
    rt::MovieDef md;
    md.grains = 1000;
    md.frames = 20;
    const auto movie = rt::make_movie(md);
    Tracker tr;
    const int reps = 10;
    std::size_t dets = 0;
    const auto w0 = std::chrono::steady_clock::now();
    const double c0 = cpu_s();
    double t_detect = 0;
    for (int r = 0; r < reps; ++r)
      for (int f = 0; f < md.frames; ++f) {
        const double a = cpu_s();
        const auto det = detect_grains(movie.frames[f]);
        t_detect += cpu_s() - a;
        dets += det.size();
        tr.push(r * md.frames + f, det);
      }
    const double total = cpu_s() - c0;
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
    const int frames = reps * md.frames;
    o << "| frames | detections per frame | detection ms/frame (CPU) | linking ms/frame (CPU) | "
         "frames/s per core (CPU) | frames/s (wall, shared machine) |\n";
    o << "| --- | --- | --- | --- | --- | --- |\n";
    std::snprintf(line, sizeof line, "| %d | %.0f | %.3f | %.3f | %.0f | %.0f |\n", frames,
                  static_cast<double>(dets) / frames, 1e3 * t_detect / frames,
                  1e3 * (total - t_detect) / frames, frames / total, frames / wall);
    o << line;
    o << "(goal >= 500 frames/s; RelWithDebInfo build, cv::setNumThreads(1))\n\n";
  }

  o << "## 4. two-camera matching + triangulation, cameras 0 and 2, 2 mm grains over the chamber\n";
  {
    const auto lab = aosat::geometry::nominal_laboratory();
    const auto& a = lab.camera(0);
    const auto& b = lab.camera(2);
    std::mt19937 rg(1);
    std::uniform_real_distribution<double> u(0, 1);
    std::vector<Detection> da, db;
    while (da.size() < 1000) {
      const Eigen::Vector3d r(-0.09 + 0.18 * u(rg), -0.09 + 0.18 * u(rg), -0.15 + 0.18 * u(rg));
      Eigen::Vector2d pa, pb;
      if (!a.project(r, pa) || !b.project(r, pb)) continue;
      if (pa.x() < 0 || pa.y() < 0 || pa.x() > 639 || pa.y() > 479 || pb.x() < 0 || pb.y() < 0 ||
          pb.x() > 639 || pb.y() > 479)
        continue;
      Detection x;
      x.x_px = pa.x();
      x.y_px = pa.y();
      x.radius_px = a.fx_px * 0.001 / a.to_camera(r).z();
      x.sigma_px = 0.1;
      Detection y = x;
      y.x_px = pb.x();
      y.y_px = pb.y();
      y.radius_px = b.fx_px * 0.001 / b.to_camera(r).z();
      da.push_back(x);
      db.push_back(y);
    }
    const int reps = 20;
    std::size_t matched = 0, correct = 0;
    const double c0 = cpu_s();
    for (int k = 0; k < reps; ++k) {
      const auto st = match_stereo(a, da, b, db);
      matched += st.size();
      for (const auto& g : st) correct += g.det_a == g.det_b;
    }
    const double dt = cpu_s() - c0;
    o << "| grains per view | ms per frame pair (CPU) | frame pairs/s per core | matched per pair "
         "| "
         "correct |\n| --- | --- | --- | --- | --- |\n";
    std::snprintf(line, sizeof line, "| 1000 | %.2f | %.0f | %.0f | %.4f |\n", 1e3 * dt / reps,
                  reps / dt, static_cast<double>(matched) / reps,
                  static_cast<double>(correct) / std::max<std::size_t>(matched, 1));
    o << line;
    o << "(exact projections, sigma 0.1 px: the matching cost alone; goal >= 100 pairs/s)\n";
  }
  std::fputs(o.str().c_str(), stdout);
  std::ofstream f(out_path);
  f << o.str();
  if (!f) {
    std::fprintf(stderr, "cannot write %s\n", out_path.c_str());
    return 1;
  }
  return 0;
}
