// Grain detection and linking (see grains.hpp for the methods and their sources).
#include "aosat/reconstruct/grains.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "image_stats.hpp"

namespace aosat::reconstruct {

ImageDecodeResult decode_image(std::uint8_t encoding, int width, int height,
                               const std::vector<std::uint8_t>& bytes) {
  ImageDecodeResult r;
  const std::string what = "image (encoding " + std::to_string(encoding) + ", " +
                           std::to_string(width) + "x" + std::to_string(height) + ", " +
                           std::to_string(bytes.size()) + " bytes): ";
  if (width <= 0 || height <= 0 || width > 16384 || height > 16384) {
    r.error = what + "declared size out of range";
    return r;
  }
  if (encoding == static_cast<std::uint8_t>(ImageEncoding::kRawMono8)) {
    if (bytes.size() != static_cast<std::size_t>(width) * static_cast<std::size_t>(height)) {
      r.error = what + "raw mono8 needs exactly width x height bytes";
      return r;
    }
    r.image = cv::Mat(height, width, CV_8UC1);
    std::copy(bytes.begin(), bytes.end(), r.image.data);
    return r;
  }
  if (encoding != static_cast<std::uint8_t>(ImageEncoding::kPng) &&
      encoding != static_cast<std::uint8_t>(ImageEncoding::kJpeg)) {
    r.error = what + "unknown encoding";
    return r;
  }
  if (bytes.empty()) {
    r.error = what + "no bytes";
    return r;
  }
  cv::Mat img;
  try {
    img = cv::imdecode(cv::Mat(1, static_cast<int>(bytes.size()), CV_8UC1,
                               const_cast<std::uint8_t*>(bytes.data())),
                       cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception& e) {
    r.error = what + "decoder failed: " + e.what();
    return r;
  }
  if (img.empty()) {
    r.error = what + (encoding == 1 ? "not a valid PNG" : "not a valid JPEG");
    return r;
  }
  if (img.cols != width || img.rows != height) {
    r.error = what + "decodes to " + std::to_string(img.cols) + "x" + std::to_string(img.rows) +
              ", not the declared size";
    return r;
  }
  if (img.depth() != CV_8U) img.convertTo(img, CV_8U, 1.0 / 257.0);  // 16-bit PNG
  r.image = img;
  return r;
}

std::vector<Detection> detect_grains(const cv::Mat& image, const DetectorDef& def,
                                     DetectionStats* stats) {
  std::vector<Detection> out;
  if (image.empty() || image.type() != CV_8UC1 || image.cols < 3 || image.rows < 3) return out;
  double bg = 0, noise = 1;
  detail::background_noise(image, bg, noise);
  cv::Mat f, s;
  image.convertTo(f, CV_32F, 1.0, -bg);
  const double sp = std::max(def.psf_sigma_px, 0.3);
  // Kernel cut at 3 sigma (OpenCV's default for float images is 4): the tails change the
  // matched filter by < 1 % and cost a quarter of the time.
  const int ks = 2 * static_cast<int>(std::ceil(3.0 * sp)) + 1;
  cv::GaussianBlur(f, s, cv::Size(ks, ks), sp, sp, cv::BORDER_REPLICATE);
  // White noise of sigma through a unit-sum Gaussian of sp: sigma / (2 sqrt(pi) sp).
  const double s_noise = noise / (2.0 * std::sqrt(M_PI) * sp);
  const float thr = static_cast<float>(def.threshold_sigma * std::max(s_noise, 0.05));

  struct Peak {
    int x, y;
    float v;
  };
  std::vector<Peak> peaks;
  const int W = s.cols, H = s.rows;
  for (int y = 1; y < H - 1; ++y) {
    const float* r0 = s.ptr<float>(y - 1);
    const float* r1 = s.ptr<float>(y);
    const float* r2 = s.ptr<float>(y + 1);
    for (int x = 1; x < W - 1; ++x) {
      const float v = r1[x];
      if (v <= thr) continue;
      // Strict against already-scanned neighbours, >= against later ones: one pixel per plateau.
      if (v <= r0[x - 1] || v <= r0[x] || v <= r0[x + 1] || v <= r1[x - 1]) continue;
      if (v < r1[x + 1] || v < r2[x - 1] || v < r2[x] || v < r2[x + 1]) continue;
      peaks.push_back({x, y, v});
    }
  }
  std::sort(peaks.begin(), peaks.end(), [](const Peak& a, const Peak& b) { return a.v > b.v; });
  if (stats) {
    stats->background = bg;
    stats->noise_sigma = noise;
    stats->peaks = peaks.size();
  }

  // Region ownership: which detection's half-maximum region covers a pixel (-1: none).
  std::vector<int> owner(static_cast<std::size_t>(W) * H, -1);
  std::vector<int> stack, region;
  const int win = std::max(2, static_cast<int>(std::ceil(3.0 * sp)));
  const double inv2s2 = 1.0 / (2.0 * sp * sp);
  std::vector<double> wx(2 * win + 1), wy(2 * win + 1);
  out.reserve(peaks.size());
  for (const Peak& pk : peaks) {
    const std::size_t pidx = static_cast<std::size_t>(pk.y) * W + pk.x;
    if (owner[pidx] >= 0) {
      if (stats) ++stats->merged;
      continue;
    }
    // A brighter detection right next to it (a noise bump on its flank): look up the owners of
    // the pixels around the peak instead of scanning every detection (O(1) per peak).
    bool close = false;
    const int sep = static_cast<int>(std::ceil(def.min_separation_px));
    for (int j = std::max(0, pk.y - sep); j <= std::min(H - 1, pk.y + sep) && !close; ++j)
      for (int i = std::max(0, pk.x - sep); i <= std::min(W - 1, pk.x + sep); ++i) {
        const int o = owner[static_cast<std::size_t>(j) * W + i];
        if (o < 0) continue;
        const double dx = out[o].x_px - pk.x, dy = out[o].y_px - pk.y;
        if (dx * dx + dy * dy < def.min_separation_px * def.min_separation_px) {
          close = true;
          break;
        }
      }
    if (close) {
      if (stats) ++stats->merged;
      continue;
    }
    const int id = static_cast<int>(out.size());
    // Half-maximum region by descent from the peak on the smoothed image. The slack (3 noise
    // sigmas or 10 % of the peak) lets it cross the noise ripple of a resolved grain's plateau,
    // which would otherwise split into several detections.
    const float half = 0.5f * pk.v;
    const float slack = std::max(static_cast<float>(3.0 * s_noise), 0.1f * pk.v);
    region.clear();
    stack.clear();
    stack.push_back(static_cast<int>(pidx));
    owner[pidx] = id;
    const int rmax2 = def.max_region_radius_px * def.max_region_radius_px;
    while (!stack.empty()) {
      const int p = stack.back();
      stack.pop_back();
      region.push_back(p);
      const int px = p % W, py = p / W;
      const float pv = s.at<float>(py, px);
      static constexpr int kDx[4] = {1, -1, 0, 0}, kDy[4] = {0, 0, 1, -1};
      for (int k = 0; k < 4; ++k) {
        const int nx = px + kDx[k], ny = py + kDy[k];
        if (nx < 0 || ny < 0 || nx >= W || ny >= H) continue;
        if ((nx - pk.x) * (nx - pk.x) + (ny - pk.y) * (ny - pk.y) > rmax2) continue;
        const std::size_t n = static_cast<std::size_t>(ny) * W + nx;
        if (owner[n] >= 0) continue;
        const float nv = s.at<float>(ny, nx);
        if (nv < half || nv > pv + slack) continue;
        owner[n] = id;
        stack.push_back(static_cast<int>(n));
      }
    }
    Detection d;
    d.amplitude = pk.v;  // refined below from the raw image
    d.radius_px = std::sqrt(static_cast<double>(region.size()) / M_PI);
    double sum = 0, sx = 0, sy = 0;
    for (int p : region) {
      const double v = f.at<float>(p / W, p % W);
      sum += v;
      sx += v * (p % W);
      sy += v * (p / W);
    }
    d.flux = sum;
    // An unresolved spot's half-maximum radius is 1.18 sigma of the blurred PSF; a larger region
    // is a resolved grain.
    const double unresolved_r = 1.1774 * std::sqrt(sp * sp + sp * sp);
    d.resolved = d.radius_px > 2.0 * unresolved_r;
    if (d.resolved && sum > 0) {
      d.x_px = sx / sum;
      d.y_px = sy / sum;
    } else {
      // Iterated Gaussian mask (Thompson et al. 2002, eq. 4) on the background-subtracted image.
      // Start from the parabolic peak of the matched-filter image: the mask then converges in
      // two or three iterations instead of five or six.
      double x0 = pk.x, y0 = pk.y;
      if (pk.x > 0 && pk.y > 0 && pk.x < W - 1 && pk.y < H - 1) {
        const float l = s.at<float>(pk.y, pk.x - 1), r = s.at<float>(pk.y, pk.x + 1);
        const float u = s.at<float>(pk.y - 1, pk.x), d = s.at<float>(pk.y + 1, pk.x);
        const double dxx = l - 2.0 * pk.v + r, dyy = u - 2.0 * pk.v + d;
        if (dxx < 0) x0 += std::clamp(0.5 * (l - r) / dxx, -0.5, 0.5);
        if (dyy < 0) y0 += std::clamp(0.5 * (u - d) / dyy, -0.5, 0.5);
      }
      for (int it = 0; it < def.max_iterations; ++it) {
        const int cx = static_cast<int>(std::lround(x0)), cy = static_cast<int>(std::lround(y0));
        for (int k = -win; k <= win; ++k) {
          wx[k + win] = std::exp(-(cx + k - x0) * (cx + k - x0) * inv2s2);
          wy[k + win] = std::exp(-(cy + k - y0) * (cy + k - y0) * inv2s2);
        }
        double n = 0, nx = 0, ny = 0;
        for (int j = -win; j <= win; ++j) {
          const int yy = cy + j;
          if (yy < 0 || yy >= H) continue;
          const float* row = f.ptr<float>(yy);
          for (int i = -win; i <= win; ++i) {
            const int xx = cx + i;
            if (xx < 0 || xx >= W) continue;
            const double w = wx[i + win] * wy[j + win] * row[xx];
            n += w;
            nx += w * xx;
            ny += w * yy;
          }
        }
        if (!(n > 0)) break;
        const double x1 = nx / n, y1 = ny / n;
        // A step out of the window means the mask lost the spot: keep the last estimate.
        if (std::abs(x1 - pk.x) > win || std::abs(y1 - pk.y) > win) break;
        const double step = std::hypot(x1 - x0, y1 - y0);
        x0 = x1;
        y0 = y1;
        if (step < def.converge_px) break;
      }
      d.x_px = x0;
      d.y_px = y0;
    }
    d.amplitude = std::max<double>(f.at<float>(pk.y, pk.x), pk.v);
    d.snr = d.amplitude / noise;
    out.push_back(d);
  }
  return out;
}

// --- Tracker ------------------------------------------------------------------------------

Tracker::Tracker(TrackerDef def) : def_(def) {}

void Tracker::retire(Active& a) {
  if (static_cast<int>(a.track.points.size()) >= def_.min_points)
    done_.push_back(std::move(a.track));
}

void Tracker::push(int frame, const std::vector<Detection>& dets) {
  if (frame <= last_frame_) return;  // out of order: the caller sorts frames (documented)
  last_frame_ = frame;
  // End tracks that have been missing too long.
  std::vector<Active> keep;
  keep.reserve(active_.size());
  for (auto& a : active_) {
    if (frame - a.last_frame > def_.max_gap_frames + 1)
      retire(a);
    else
      keep.push_back(std::move(a));
  }
  active_ = std::move(keep);

  // Grid of the detections (cell = gate size) by counting sort over their bounding box: no
  // per-cell allocation, so 1000 detections index in a few microseconds.
  const double cell = std::max(def_.max_link_px, 1.0);
  double minx = 0, miny = 0, maxx = 0, maxy = 0;
  for (std::size_t i = 0; i < dets.size(); ++i) {
    if (i == 0 || dets[i].x_px < minx) minx = dets[i].x_px;
    if (i == 0 || dets[i].y_px < miny) miny = dets[i].y_px;
    if (i == 0 || dets[i].x_px > maxx) maxx = dets[i].x_px;
    if (i == 0 || dets[i].y_px > maxy) maxy = dets[i].y_px;
  }
  const int gw = static_cast<int>((maxx - minx) / cell) + 1;
  const int gh = static_cast<int>((maxy - miny) / cell) + 1;
  const bool grid_ok = !dets.empty() && static_cast<double>(gw) * gh < 4e6;
  std::vector<int> cell_start(grid_ok ? static_cast<std::size_t>(gw) * gh + 1 : 1, 0);
  std::vector<int> order(dets.size());
  std::vector<int> det_cell(dets.size());
  if (grid_ok) {
    for (std::size_t i = 0; i < dets.size(); ++i) {
      const int cx = static_cast<int>((dets[i].x_px - minx) / cell);
      const int cy = static_cast<int>((dets[i].y_px - miny) / cell);
      det_cell[i] = cy * gw + cx;
      ++cell_start[det_cell[i] + 1];
    }
    for (std::size_t c = 1; c < cell_start.size(); ++c) cell_start[c] += cell_start[c - 1];
    std::vector<int> fill(cell_start.begin(), cell_start.end() - 1);
    for (std::size_t i = 0; i < dets.size(); ++i) order[fill[det_cell[i]]++] = static_cast<int>(i);
  }

  struct Cand {
    double d2;
    int track, det;
  };
  std::vector<Cand> cands;
  const double gate2 = def_.max_link_px * def_.max_link_px;
  for (int t = 0; t < static_cast<int>(active_.size()); ++t) {
    const auto& pts = active_[t].track.points;
    const TrackPoint& last = pts.back();
    double px = last.x_px, py = last.y_px;
    if (pts.size() >= 2) {  // constant-velocity prediction from the last two points
      const TrackPoint& prev = pts[pts.size() - 2];
      const double df = last.frame - prev.frame;
      const double ahead = frame - last.frame;
      px += (last.x_px - prev.x_px) / df * ahead;
      py += (last.y_px - prev.y_px) / df * ahead;
    }
    if (!grid_ok) continue;
    const int cx = static_cast<int>(std::floor((px - minx) / cell));
    const int cy = static_cast<int>(std::floor((py - miny) / cell));
    for (int gy = std::max(cy - 1, 0); gy <= std::min(cy + 1, gh - 1); ++gy)
      for (int gx = std::max(cx - 1, 0); gx <= std::min(cx + 1, gw - 1); ++gx) {
        const int c = gy * gw + gx;
        for (int k = cell_start[c]; k < cell_start[c + 1]; ++k) {
          const int i = order[k];
          const double dx = dets[i].x_px - px, dy = dets[i].y_px - py;
          const double d2 = dx * dx + dy * dy;
          if (d2 <= gate2) cands.push_back({d2, t, i});
        }
      }
  }
  std::sort(cands.begin(), cands.end(), [](const Cand& a, const Cand& b) { return a.d2 < b.d2; });
  std::vector<char> t_used(active_.size(), 0), d_used(dets.size(), 0);
  for (const Cand& c : cands) {
    if (t_used[c.track] || d_used[c.det]) continue;
    t_used[c.track] = d_used[c.det] = 1;
    const Detection& d = dets[c.det];
    active_[c.track].track.points.push_back({frame, d.x_px, d.y_px, d.radius_px, d.flux, {}});
    active_[c.track].last_frame = frame;
  }
  for (int i = 0; i < static_cast<int>(dets.size()); ++i) {
    if (d_used[i]) continue;
    Active a;
    a.track.id = next_id_++;
    a.track.points.push_back(
        {frame, dets[i].x_px, dets[i].y_px, dets[i].radius_px, dets[i].flux, {}});
    a.last_frame = frame;
    active_.push_back(std::move(a));
  }
}

std::vector<Track> Tracker::finish() {
  for (auto& a : active_) retire(a);
  active_.clear();
  std::sort(done_.begin(), done_.end(), [](const Track& a, const Track& b) { return a.id < b.id; });
  return std::move(done_);
}

// --- Camera geometry ----------------------------------------------------------------------

Eigen::Vector2d undistort_pixel(const geometry::Camera& cam, const Eigen::Vector2d& pixel) {
  bool any = false;
  for (double k : cam.distortion) any = any || k != 0.0;
  if (!any) return pixel;
  const cv::Matx33d k(cam.fx_px, 0, cam.cx_px, 0, cam.fy_px, cam.cy_px, 0, 0, 1);
  const cv::Vec<double, 5> dist(cam.distortion[0], cam.distortion[1], cam.distortion[2],
                                cam.distortion[3], cam.distortion[4]);
  std::vector<cv::Point2d> in{{pixel.x(), pixel.y()}}, out;
  cv::undistortPoints(in, out, k, dist, cv::noArray(), k);  // P = K: back to pixels
  return {out[0].x, out[0].y};
}

std::optional<Eigen::Vector3d> pixel_on_sheet(const geometry::Camera& cam,
                                              const geometry::LaserSheet& sheet,
                                              const Eigen::Vector2d& pixel, double min_angle_rad) {
  const Eigen::Vector3d ray = cam.ray_B(undistort_pixel(cam, pixel));
  const Eigen::Vector3d n = sheet.normal_B.normalized();
  const double c = n.dot(ray);
  if (std::abs(c) < std::sin(min_angle_rad)) return std::nullopt;
  const double t = (sheet.offset_m / sheet.normal_B.norm() - n.dot(cam.position_B)) / c;
  if (!(t > 0)) return std::nullopt;
  return cam.position_B + t * ray;
}

void lift_to_sheet(std::vector<Track>& tracks, const geometry::Camera& cam,
                   const geometry::LaserSheet& sheet, const std::vector<int>& lit_frames) {
  std::vector<int> lit = lit_frames;
  std::sort(lit.begin(), lit.end());
  for (auto& t : tracks)
    for (auto& p : t.points)
      if (std::binary_search(lit.begin(), lit.end(), p.frame))
        p.r_B_m = pixel_on_sheet(cam, sheet, {p.x_px, p.y_px});
}

}  // namespace aosat::reconstruct
