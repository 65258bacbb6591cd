// Detection and tracking on two scene families, side by side with a LoG + LAP baseline
// (bench/reconstruct/baseline_log_lap.py: scikit-image blob_log + SciPy linear_sum_assignment)
// run on the same frames in the same run:
//  - "emulator": the LED images of the spacecraft emulator (emulator/src/image_renderer.cpp);
//  - "pile": a family the emulator did not make, drawn here by a different renderer: resolved
//    discs of 6-60 px diameter with a d^-3 size spread, SNR 6-10, overlapping in projection,
//    falling under a constant acceleration and piling up on the floor; raw and PNG bytes.
// Per family: detection precision, recall and Jaccard (all visible grains, and grains that do
// not overlap another in projection), Particle Tracking Challenge metrics (Chenouard et al. 2014:
// alpha, beta, Jaccard of points and of tracks, RMSE), and CPU time per frame.
// Prints the table and writes it to bench/results/reconstruct_scenes.txt.
// Usage: reconstruct_bench_scenes [output_file [ours]]   ("ours": skip the baseline)
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <sstream>
#include <string>

#include "aosat/emulator/pass_emulator.hpp"
#include "aosat/reconstruct/grains.hpp"
#include "aosat/reconstruct/track_metrics.hpp"

using namespace aosat;
using namespace aosat::reconstruct;
namespace fs = std::filesystem;

namespace {

double cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

struct Disc {
  int id;
  double x, y, r, depth;
};

struct Scene {
  std::string name;
  std::vector<std::vector<std::uint8_t>> bytes;  // as downlinked
  std::vector<std::uint8_t> encoding;
  std::vector<cv::Mat> frames;  // decoded, for the baseline's PNG files
  std::vector<std::vector<Disc>> truth;
  double psf_sigma_px = 1.2;
};

// The pile family: its own renderer (discs drawn at 1/16 px, blur 1.0 px, read noise 4 DN).
Scene make_pile(int grains, int frames, unsigned seed, std::uint8_t encoding) {
  const int W = 640, H = 480;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u01(0, 1);
  std::normal_distribution<double> n01(0, 1);
  struct G {
    double x, y, vx, vy, r, depth, amp;
    bool rest;
  };
  std::vector<G> g;
  const double dmin = 6, dmax = 60, noise = 4, accel = 0.15;  // px, DN, px/frame^2
  for (int k = 0; k < grains; ++k) {
    const double u = u01(rng);
    const double d =
        1.0 / std::sqrt(1 / (dmin * dmin) - u * (1 / (dmin * dmin) - 1 / (dmax * dmax)));
    const double r = 0.5 * d;
    g.push_back({r + u01(rng) * (W - 2 * r), r + u01(rng) * 0.7 * H, 0.6 * n01(rng),
                 0.5 + 0.5 * n01(rng), r, u01(rng), (6 + 4 * u01(rng)) * noise, false});
  }
  std::vector<double> top(W, H - 8.0);  // the heap's surface per column
  Scene s;
  s.name = std::string("pile, ") + std::to_string(grains) + " grains, " +
           (encoding == 0 ? "raw" : "PNG");
  s.psf_sigma_px = 1.2;  // left at the detector's default, as a user would
  for (int f = 0; f < frames; ++f) {
    cv::Mat img(H, W, CV_32F, cv::Scalar(20));
    std::vector<int> order(grains);
    for (int k = 0; k < grains; ++k) order[k] = k;
    std::sort(order.begin(), order.end(), [&](int a, int b) { return g[a].depth > g[b].depth; });
    std::vector<Disc> truth;
    for (int k : order) {
      cv::circle(img,
                 cv::Point(static_cast<int>(std::lround(g[k].x * 16)),
                           static_cast<int>(std::lround(g[k].y * 16))),
                 static_cast<int>(std::lround(g[k].r * 16)), cv::Scalar(20 + g[k].amp), cv::FILLED,
                 cv::LINE_AA, 4);
      truth.push_back({k, g[k].x, g[k].y, g[k].r, g[k].depth});
    }
    cv::GaussianBlur(img, img, cv::Size(0, 0), 1.0);
    cv::Mat nz(img.size(), CV_32F);
    cv::RNG(seed * 7919u + f).fill(nz, cv::RNG::NORMAL, 0.0, noise);
    img += nz;
    cv::Mat u8;
    img.convertTo(u8, CV_8U);
    std::vector<std::uint8_t> b;
    if (encoding == 0)
      b.assign(u8.data, u8.data + u8.total());
    else
      cv::imencode(".png", u8, b);
    s.bytes.push_back(std::move(b));
    s.encoding.push_back(encoding);
    s.frames.push_back(u8);
    s.truth.push_back(std::move(truth));
    // Motion: fall, bounce off the side walls, come to rest on the floor or on the heap (lowest
    // grains first, so the heap builds from the bottom).
    std::vector<int> by_y(grains);
    for (int k = 0; k < grains; ++k) by_y[k] = k;
    std::sort(by_y.begin(), by_y.end(), [&](int a, int b) { return g[a].y > g[b].y; });
    for (int k : by_y) {
      G& q = g[k];
      if (q.rest) continue;
      q.vy += accel;
      q.x += q.vx;
      q.y += q.vy;
      if (q.x < q.r || q.x > W - q.r) q.vx = -q.vx, q.x = std::clamp(q.x, q.r, W - q.r);
      const int c0 = std::max(0, static_cast<int>(q.x - q.r)),
                c1 = std::min(W - 1, static_cast<int>(q.x + q.r));
      double support = H;
      for (int c = c0; c <= c1; ++c) {
        const double dx = c - q.x;
        support = std::min(support, top[c] - std::sqrt(std::max(q.r * q.r - dx * dx, 0.0)) + q.r);
      }
      if (q.y + q.r >= support) {
        q.y = support - q.r;
        q.rest = true;
        for (int c = c0; c <= c1; ++c) {
          const double dx = c - q.x;
          top[c] = std::min(top[c], q.y - std::sqrt(std::max(q.r * q.r - dx * dx, 0.0)));
        }
      }
    }
  }
  return s;
}

// The emulator's LED images of one camera (2 images a second over 160 s, 300 grains).
Scene make_emulator(int camera) {
  emulator::PassConfig cfg;
  cfg.duration_s = 160;  // ~20 LED frames per camera: enough grains for the scores
  cfg.recorded_s = 160;
  cfg.playback_age_s = 0;
  cfg.image_rate_hz = 2.0;
  cfg.grains = 300;
  emulator::PassEmulator em(cfg);
  (void)em.run_to_bytes();
  Scene s;
  s.name = "emulator cam " + std::to_string(camera) + ", 300 grains";
  s.psf_sigma_px = 0.8;  // the emulator's blur (emulator_truth_bench does the same)
  std::vector<const emulator::TruthImage*> imgs;
  for (const auto& im : em.truth().images)
    if (!im.redump && im.camera == camera && (im.illumination & 1)) imgs.push_back(&im);
  std::sort(imgs.begin(), imgs.end(), [](auto* a, auto* b) { return a->t_tai_ns < b->t_tai_ns; });
  const auto lab = geometry::nominal_laboratory();
  for (const auto* im : imgs) {
    const auto dec = decode_image(im->encoding, im->width, im->height, im->bytes);
    if (!dec.ok()) continue;
    s.bytes.push_back(im->bytes);
    s.encoding.push_back(im->encoding);
    s.frames.push_back(dec.image);
    std::vector<Disc> t;
    for (const auto& gr : im->grains)
      if (gr.in_view)
        t.push_back({gr.id, gr.pixel.x(), gr.pixel.y(), gr.radius_px,
                     lab.camera(camera).to_camera(gr.position_B).z()});
    s.truth.push_back(std::move(t));
  }
  return s;
}

struct Det {
  double x, y, r;
};

struct DetScore {
  std::size_t tp = 0, fp = 0, fn = 0, dets = 0;
  double precision() const { return tp + fp ? double(tp) / (tp + fp) : 0; }
  double recall() const { return tp + fn ? double(tp) / (tp + fn) : 0; }
  double jaccard() const { return tp + fp + fn ? double(tp) / (tp + fp + fn) : 0; }
};

// visible: the centre is not covered by a nearer grain; alone: no other disc overlaps it.
void classify(const std::vector<Disc>& t, std::vector<char>& visible, std::vector<char>& alone) {
  visible.assign(t.size(), 1);
  alone.assign(t.size(), 1);
  for (std::size_t i = 0; i < t.size(); ++i)
    for (std::size_t j = 0; j < t.size(); ++j) {
      if (i == j) continue;
      const double d = std::hypot(t[i].x - t[j].x, t[i].y - t[j].y);
      if (d < t[i].r + t[j].r) alone[i] = 0;
      if (t[j].depth < t[i].depth && d < t[j].r) visible[i] = 0;
    }
}

// One-to-one pairing of truth and detections (Kuhn-Munkres, assign_min_cost) within
// max(3 px, half the truth radius); scored on the truth subset `in`; a detection paired with a
// truth grain outside the subset, or lying inside such a grain's disc, counts for nothing.
void score_frame(const std::vector<Disc>& t, const std::vector<Det>& d, const std::vector<char>& in,
                 DetScore& s, std::vector<std::pair<int, int>>* pairs = nullptr) {
  const double big = 1e9;
  const int n = static_cast<int>(t.size()), m = static_cast<int>(d.size());
  std::vector<int> det_truth(m, -1);
  if (n > 0 && m > 0) {
    std::vector<std::vector<double>> c(n, std::vector<double>(m + n, big));
    for (int i = 0; i < n; ++i) {
      const double gate = std::max(3.0, 0.5 * t[i].r);
      for (int j = 0; j < m; ++j) {
        const double e = std::hypot(t[i].x - d[j].x, t[i].y - d[j].y);
        if (e <= gate) c[i][j] = e * e;
      }
      c[i][m + i] = gate * gate + 1;
    }
    const auto a = assign_min_cost(c);
    for (int i = 0; i < n; ++i)
      if (a[i] >= 0 && a[i] < m && c[i][a[i]] < big) det_truth[a[i]] = i;
  }
  std::vector<char> matched(n, 0);
  for (int j = 0; j < m; ++j)
    if (det_truth[j] >= 0) matched[det_truth[j]] = 1;
  for (int i = 0; i < n; ++i)
    if (in[i]) matched[i] ? ++s.tp : ++s.fn;
  for (int j = 0; j < m; ++j) {
    if (det_truth[j] >= 0) {
      if (pairs && in[det_truth[j]]) pairs->push_back({det_truth[j], j});
      continue;
    }
    bool excused = false;
    for (int i = 0; i < n && !excused; ++i)
      excused = !in[i] && std::hypot(t[i].x - d[j].x, t[i].y - d[j].y) < t[i].r + 2;
    if (!excused) ++s.fp;
  }
  s.dets += m;
}

struct Result {
  DetScore all, alone;
  TrackMetrics tm;
  double ms_per_frame = 0;
};

Result score(const Scene& s, const std::vector<std::vector<Det>>& dets,
             const std::vector<Track>& tracks) {
  Result r;
  std::map<int, Track> truth_tracks;
  for (std::size_t f = 0; f < s.truth.size(); ++f) {
    std::vector<char> vis, alone;
    classify(s.truth[f], vis, alone);
    score_frame(s.truth[f], dets[f], vis, r.all);
    score_frame(s.truth[f], dets[f], alone, r.alone);
    for (std::size_t i = 0; i < s.truth[f].size(); ++i) {
      if (!vis[i]) continue;
      const auto& t = s.truth[f][i];
      auto& tt = truth_tracks[t.id];
      tt.id = t.id;
      tt.points.push_back({static_cast<int>(f), t.x, t.y, t.r, 0, {}, 0});
    }
  }
  std::vector<Track> tt;
  for (auto& [id, t] : truth_tracks)
    if (t.points.size() >= 2) tt.push_back(t);
  r.tm = track_metrics(tt, tracks, 5.0);
  return r;
}

std::string row(const std::string& scene, const std::string& method, const Result& r) {
  char b[600];
  std::snprintf(b, sizeof b,
                "| %s | %s | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | "
                "%.3f | %.3f |\n",
                scene.c_str(), method.c_str(), r.all.precision(), r.all.recall(), r.all.jaccard(),
                r.alone.precision(), r.alone.recall(), r.alone.jaccard(), r.tm.alpha, r.tm.beta,
                r.tm.jaccard_points, r.tm.jaccard_tracks, r.tm.rmse_px, r.ms_per_frame);
  return b;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string out_path =
      argc > 1 ? argv[1] : std::string(AOSAT_SOURCE_DIR) + "/bench/results/reconstruct_scenes.txt";
  cv::setNumThreads(1);
  std::fputs(
      "| scene | method | P | R | J | P alone | R alone | J alone | alpha | beta | JSC pts | "
      "JSC trk | RMSE px | ms/frame |\n",
      stdout);
  std::vector<Scene> scenes;
  scenes.push_back(make_emulator(0));
  scenes.push_back(make_emulator(2));
  for (int n : {60, 150})
    for (std::uint8_t enc : {std::uint8_t{0}, std::uint8_t{1}})
      scenes.push_back(make_pile(n, 30, 100u + n, enc));

  std::ostringstream o;
  o << "# detection and tracking: this library against a LoG + LAP baseline (scikit-image "
       "blob_log + SciPy linear_sum_assignment), same frames, same run\n";
  o << "P, R, J: detection precision, recall, Jaccard (visible grains; 'alone': grains that "
       "overlap no other in projection). alpha, beta, JSC pts, JSC trk, RMSE: Chenouard et al. "
       "2014, eps 5 px. ms/frame: CPU per frame, decoding + detection + linking (not the "
       "scoring), one thread, after one untimed frame for both methods\n\n";
  o << "| scene | method | P | R | J | P alone | R alone | J alone | alpha | beta | JSC pts | "
       "JSC trk | RMSE px | ms/frame |\n";
  o << "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
  char tmpl[] = "/tmp/aosat_scenes_bench_XXXXXX";
  const char* tmp = mkdtemp(tmpl);
  if (!tmp) {
    std::fprintf(stderr, "cannot create a temporary folder\n");
    return 1;
  }
  double worst_speedup = std::numeric_limits<double>::infinity();
  for (const Scene& s : scenes) {
    // This library, from the downlinked bytes.
    DetectorDef dd;
    dd.psf_sigma_px = s.psf_sigma_px;
    Tracker tr;
    std::vector<std::vector<Det>> ours;
    // Timed: decoding, detection and linking (what the baseline's time covers); the scoring
    // against truth below is not.
    // Steady state: one untimed frame first (buffers, caches), as the baseline does.
    if (!s.bytes.empty())
      (void)detect_grains(
          decode_image(s.encoding[0], s.frames[0].cols, s.frames[0].rows, s.bytes[0]).image, dd);
    double t_decode = 0, t_detect = 0, t_link = 0;
    for (std::size_t f = 0; f < s.bytes.size(); ++f) {
      const double c0 = cpu_s();
      const auto dec = decode_image(s.encoding[f], s.frames[f].cols, s.frames[f].rows, s.bytes[f]);
      const double c1 = cpu_s();
      const auto det = detect_grains(dec.image, dd);
      const double c2 = cpu_s();
      tr.push(static_cast<int>(f), det);
      t_decode += c1 - c0;
      t_detect += c2 - c1;
      t_link += cpu_s() - c2;
      std::vector<Det> dv;
      for (const auto& d : det) dv.push_back({d.x_px, d.y_px, d.radius_px});
      ours.push_back(std::move(dv));
    }
    const double c3 = cpu_s();
    const auto tracks = tr.finish();
    t_link += cpu_s() - c3;
    Result r_ours = score(s, ours, tracks);
    const double nf = static_cast<double>(std::max<std::size_t>(s.frames.size(), 1));
    r_ours.ms_per_frame = 1e3 * (t_decode + t_detect + t_link) / nf;
    std::fprintf(stderr, "%s: %zu frames, ms/frame decode %.3f, detect %.3f, link %.3f\n",
                 s.name.c_str(), s.frames.size(), 1e3 * t_decode / nf, 1e3 * t_detect / nf,
                 1e3 * t_link / nf);

    // The baseline, on the same frames as PNG files.
    const fs::path dir = fs::path(tmp) / "scene";
    fs::remove_all(dir);
    fs::create_directories(dir);
    {
      std::ofstream names(dir / "frames.txt");
      for (std::size_t f = 0; f < s.frames.size(); ++f) {
        char n[32];
        std::snprintf(n, sizeof n, "f%04zu.png", f);
        cv::imwrite((dir / n).string(), s.frames[f]);
        names << n << "\n";
      }
      std::ofstream p(dir / "baseline_params.txt");
      // Scales from the PSF to the largest grain (radius 30 px = sqrt(2) sigma); threshold a
      // few noise sigmas of an 8-bit image with 3-4 DN of noise, as a user would set it.
      p << "min_sigma " << s.psf_sigma_px << "\nmax_sigma 22\nthreshold 0.02\n";
    }
    // Debian's interpreter, where python3-skimage and python3-scipy live (a pyenv python3 on
    // PATH would not see them).
    const std::string py = fs::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3";
    const std::string cmd = py + " '" + std::string(AOSAT_SOURCE_DIR) +
                            "/bench/reconstruct/baseline_log_lap.py' '" + dir.string() + "'";
    Result r_base;
    const bool skip_base = argc > 2 && std::string(argv[2]) == "ours";
    bool have_base = !skip_base && std::system(cmd.c_str()) == 0;
    if (have_base) {
      std::vector<std::vector<Det>> bd(s.frames.size());
      std::ifstream in(dir / "baseline_detections.csv");
      int f;
      double x, y, rr;
      char c1, c2, c3;
      while (in >> f >> c1 >> x >> c2 >> y >> c3 >> rr)
        if (f >= 0 && f < static_cast<int>(bd.size())) bd[f].push_back({x, y, rr});
      std::map<int, Track> bt;
      std::ifstream tin(dir / "baseline_tracks.csv");
      int id;
      while (tin >> id >> c1 >> f >> c2 >> x >> c3 >> y) {
        bt[id].id = id;
        bt[id].points.push_back({f, x, y, 0, 0, {}, 0});
      }
      std::vector<Track> btv;
      for (auto& [k, t] : bt) btv.push_back(t);
      r_base = score(s, bd, btv);
      std::ifstream tt(dir / "baseline_time.txt");
      double td = 0, tl = 0, nf = 1;
      tt >> td >> tl >> nf;
      r_base.ms_per_frame = 1e3 * (td + tl) / std::max(nf, 1.0);
      worst_speedup = std::min(worst_speedup, r_base.ms_per_frame / r_ours.ms_per_frame);
    }
    std::string rows = row(s.name, "this library", r_ours);
    if (have_base)
      rows += row(s.name, "LoG + LAP baseline", r_base);
    else
      rows += "| " + s.name + " | baseline failed (python3-skimage, python3-scipy installed?) |\n";
    o << rows;
    std::fputs(rows.c_str(), stdout);
    std::fflush(stdout);
  }
  fs::remove_all(tmp);
  char line[200];
  std::snprintf(line, sizeof line,
                "\nspeed-up over the baseline (CPU per frame), worst scene: %.0fx\n",
                worst_speedup);
  o << line;
  o << "(shared 2-core machine: CPU times are noisy; both methods ran in the same process tree)\n";
  std::fputs(line, stdout);
  std::ofstream f(out_path);
  f << o.str();
  if (!f) {
    std::fprintf(stderr, "cannot write %s\n", out_path.c_str());
    return 1;
  }
  return 0;
}
