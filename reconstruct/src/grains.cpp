// Grain detection and linking (see grains.hpp for the methods and their sources).
#include "aosat/reconstruct/grains.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>

#include "image_stats.hpp"
#include "sparse_lap.hpp"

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

namespace {

constexpr int kFree = -1, kBlocked = -2;  // owner values besides detection ids

// Position uncertainty (1 sigma, px per axis) of a point-like grain: the Cramer-Rao bound of a
// Gaussian spot in white read noise, sqrt(2 / pi) noise / amplitude independent of its width
// (the Fisher information A^2 pi / (2 sigma_n^2)), times 1.1 for the Gaussian mask's measured
// efficiency (bench/results/reconstruct_grains.txt: RMSE / CRB 1.00-1.08).
double point_sigma_px(double noise, double amplitude) {
  return 1.1 * 0.798 * noise / std::max(amplitude, 1e-3) + 0.005;
}

// Resolved disc of radius R px, plateau A: the half-maximum contour moves by
// dr = s_noise sigma_t sqrt(2 pi) / A (noise over the edge slope), correlated over ~2 sigma_t
// of arc, so the region centroid moves by dr sqrt(2 sigma_t / (pi R)); the intensity weighting
// adds noise / (2 sqrt(pi) A). Checked against rendered discs in tests/reconstruct/stereo_test.
double disc_sigma_px(double noise, double s_noise, double sigma_t, double amplitude, double r) {
  const double a = std::max(amplitude, 1e-3);
  const double dr = s_noise * sigma_t * std::sqrt(2.0 * M_PI) / a;
  const double edge2 = dr * dr * 2.0 * sigma_t / (M_PI * std::max(r, 1.0));
  const double w = noise / (2.0 * std::sqrt(M_PI) * a);
  // Shape term: the rasterised edge of a disc a few px across moves its centroid by ~0.08-0.1 px
  // (measured on anti-aliased discs, tests/reconstruct/stereo_test.cpp), less for larger ones.
  const double shape = 0.1 * std::min(1.0, 8.0 / std::max(r, 1.0));
  return std::sqrt(edge2 + w * w + shape * shape);
}

// Resolved grains (a component of the thresholded matched-filter image wider than a point spot
// of its brightness): markers at the maxima of the distance transform of the component, each
// outside the inscribed circle of every larger one (two touching or overlapping discs keep
// one marker each), plus markers of small grains on larger ones from the residual; the power
// diagram of the markers (or cv::watershed on the smoothed intensity, Beucher & Meyer 1993)
// splits the component between them. Markers no wider than a point spot are left to the point
// path. Every pixel of a resolved grain's cell is owned, so the point path skips it.
void detect_resolved(const cv::Mat& f, const cv::Mat& s, float thr, double noise, double s_noise,
                     double sigma_t, const DetectorDef& def, std::vector<int>& owner,
                     std::vector<Detection>& out, DetectionStats* stats) {
  const int W = s.cols, H = s.rows;
  // Mask radius of a point spot of peak v: the blurred PSF crosses thr at sigma_t sqrt(2 ln v/thr).
  auto point_radius = [&](double v) {
    return sigma_t * std::sqrt(2.0 * std::log(std::max(v / thr, 1.0001)));
  };
  const double min_area = 1.5 * M_PI * std::pow(point_radius(255.0), 2);
  // Candidates from a 4x block-averaged copy: connected components of the full frame cost as
  // much as the whole point path, those of a sixteenth of it almost nothing; a resolved grain
  // (radius >= 4 px) survives the averaging, an isolated point spot mostly does not.
  constexpr int kBlock = 4;
  // Per-thread buffers; those sized per component are views into frame-sized pools, so that a
  // new component size does not reallocate (page faults on every heap component otherwise).
  thread_local cv::Mat small, small_mask, labels, cstats, cents, sub_stats, sub_cents, img3, grey;
  thread_local cv::Mat sub_mask_pool, sub_labels_pool, roi_mask_pool, dt_pool, markers_pool,
      residual_pool, rdt_pool, residual_labels_pool;
  auto pooled = [](cv::Mat& pool, cv::Size size, int type) {
    if (pool.type() != type || pool.cols < size.width || pool.rows < size.height)
      pool.create(std::max(size.height, pool.rows), std::max(size.width, pool.cols), type);
    return pool(cv::Rect(0, 0, size.width, size.height));
  };
  if (W < 4 * kBlock || H < 4 * kBlock) return;
  cv::resize(s, small, cv::Size(W / kBlock, H / kBlock), 0, 0, cv::INTER_AREA);
  cv::compare(small, thr, small_mask, cv::CMP_GT);
  // A block-wide erosion leaves a core only where the grain is at least ~3 blocks (12 px)
  // across: isolated spots and chains of spots have none, their boxes are never opened; smaller
  // resolved grains (radius < ~6 px) go through the point path, whose descent region sizes them.
  // The box is the whole (uneroded) component's, so a pile is segmented in one piece.
  thread_local cv::Mat core;
  cv::erode(small_mask, core, cv::Mat());
  const int n_small =
      cv::connectedComponentsWithStats(small_mask, labels, cstats, cents, 8, CV_32S);
  std::vector<char> has_core(static_cast<std::size_t>(n_small), 0);
  for (int y = 0; y < core.rows; ++y) {
    const std::uint8_t* cr = core.ptr<std::uint8_t>(y);
    const int* lr = labels.ptr<int>(y);
    for (int x = 0; x < core.cols; ++x)
      if (cr[x]) has_core[lr[x]] = 1;
  }
  for (int cs = 1; cs < n_small; ++cs) {
    if (!has_core[cs]) continue;
    const int bx0 = std::max(cstats.at<int>(cs, cv::CC_STAT_LEFT) * kBlock - 2 * kBlock, 0);
    const int by0 = std::max(cstats.at<int>(cs, cv::CC_STAT_TOP) * kBlock - 2 * kBlock, 0);
    const int bx1 = std::min(
        (cstats.at<int>(cs, cv::CC_STAT_LEFT) + cstats.at<int>(cs, cv::CC_STAT_WIDTH)) * kBlock +
            2 * kBlock,
        W);
    const int by1 = std::min(
        (cstats.at<int>(cs, cv::CC_STAT_TOP) + cstats.at<int>(cs, cv::CC_STAT_HEIGHT)) * kBlock +
            2 * kBlock,
        H);
    const cv::Rect box(bx0, by0, bx1 - bx0, by1 - by0);
    cv::Mat sub_mask = pooled(sub_mask_pool, box.size(), CV_8U);
    cv::Mat sub_labels = pooled(sub_labels_pool, box.size(), CV_32S);
    cv::compare(s(box), thr, sub_mask, cv::CMP_GT);
    const int n =
        cv::connectedComponentsWithStats(sub_mask, sub_labels, sub_stats, sub_cents, 8, CV_32S);
    for (int c = 1; c < n; ++c) {
      if (sub_stats.at<int>(c, cv::CC_STAT_AREA) < min_area) continue;
      const int rx0 = std::max(sub_stats.at<int>(c, cv::CC_STAT_LEFT) - 1, 0);
      const int ry0 = std::max(sub_stats.at<int>(c, cv::CC_STAT_TOP) - 1, 0);
      const int rx1 = std::min(rx0 + sub_stats.at<int>(c, cv::CC_STAT_WIDTH) + 2, box.width);
      const int ry1 = std::min(ry0 + sub_stats.at<int>(c, cv::CC_STAT_HEIGHT) + 2, box.height);
      const cv::Rect local(rx0, ry0, rx1 - rx0, ry1 - ry0);
      const cv::Rect roi(box.x + rx0, box.y + ry0, local.width, local.height);
      const int x0 = roi.x, y0 = roi.y;
      cv::Mat roi_mask = pooled(roi_mask_pool, local.size(), CV_8U);
      cv::compare(sub_labels(local), c, roi_mask, cv::CMP_EQ);
      {  // a component already segmented through an overlapping candidate box
        bool seen = false;
        for (int y = 0; y < roi.height && !seen; ++y) {
          const std::uint8_t* mr = roi_mask.ptr<std::uint8_t>(y);
          for (int x = 0; x < roi.width; ++x)
            if (mr[x] && owner[static_cast<std::size_t>(y0 + y) * W + x0 + x] != kFree) {
              seen = true;
              break;
            }
        }
        if (seen) continue;
      }
      {  // cheap necessary test: a resolved grain's half-maximum region is at least a disc of
         // twice a point spot's half-maximum radius (clusters of two or three spots are not)
        float vmax = 0;
        for (int y = 0; y < roi.height; ++y) {
          const std::uint8_t* mr = roi_mask.ptr<std::uint8_t>(y);
          const float* sr = s.ptr<float>(y0 + y) + x0;
          for (int x = 0; x < roi.width; ++x)
            if (mr[x]) vmax = std::max(vmax, sr[x]);
        }
        int half = 0;
        for (int y = 0; y < roi.height; ++y) {
          const std::uint8_t* mr = roi_mask.ptr<std::uint8_t>(y);
          const float* sr = s.ptr<float>(y0 + y) + x0;
          for (int x = 0; x < roi.width; ++x) half += mr[x] && sr[x] >= 0.5f * vmax;
        }
        const double r_half_point = 1.1774 * sigma_t;
        if (half < M_PI * 4.0 * r_half_point * r_half_point) continue;
      }
      if (stats) ++stats->candidates;
      cv::Mat dt = pooled(dt_pool, roi.size(), CV_32F);
      cv::distanceTransform(roi_mask, dt, cv::DIST_L2, cv::DIST_MASK_5);
      struct Marker {
        int x, y;
        float r;
        bool resolved;
        bool residual = false;  // from the residual of the larger grains' discs
      };
      std::vector<Marker> cand;
      for (int y = 1; y < dt.rows - 1; ++y) {
        const float* r0 = dt.ptr<float>(y - 1);
        const float* r1 = dt.ptr<float>(y);
        const float* r2 = dt.ptr<float>(y + 1);
        for (int x = 1; x < dt.cols - 1; ++x) {
          const float v = r1[x];
          if (v < 1.5f) continue;
          if (v < r0[x - 1] || v < r0[x] || v < r0[x + 1] || v < r1[x - 1] || v < r1[x + 1] ||
              v < r2[x - 1] || v < r2[x] || v < r2[x + 1])
            continue;
          cand.push_back({x, y, v, false});
        }
      }
      std::sort(cand.begin(), cand.end(),
                [](const Marker& a, const Marker& b) { return a.r > b.r; });
      std::vector<Marker> mk;
      std::size_t n_primary = 0;  // markers before the residual ones (0: none of those)
      cv::Mat residual, residual_labels;
      for (const auto& m : cand) {
        bool inside = false;
        for (const auto& k : mk) {
          const double d2 = (m.x - k.x) * (m.x - k.x) + (m.y - k.y) * (m.y - k.y);
          if (d2 < def.split_overlap * k.r * k.r * def.split_overlap) {
            inside = true;
            break;
          }
        }
        if (inside) continue;
        Marker m2 = m;
        m2.resolved = m.r >= point_radius(s.at<float>(y0 + m.y, x0 + m.x)) + 1.5;
        mk.push_back(m2);
      }
      if (std::none_of(mk.begin(), mk.end(), [](const Marker& m) { return m.resolved; })) continue;
      // A small grain touching or overlapping a much larger one has no maximum of its own in the
      // distance transform (it rises monotonically into the large disc), so it would be
      // swallowed: markers from the residual, the component less the inscribed disc of every
      // marker (+1 px), where it is at least def.residual_min_px deep (a protrusion at least twice
      // that wide; the ragged threshold edge of a single disc stays below).
      if (def.residual_min_px > 0) {
        residual = pooled(residual_pool, roi.size(), CV_8U);
        roi_mask.copyTo(residual);
        for (const auto& k : mk)
          cv::circle(residual, cv::Point(k.x, k.y), static_cast<int>(std::ceil(k.r)) + 1,
                     cv::Scalar(0), cv::FILLED);
        if (cv::countNonZero(residual) > 0) {
          cv::Mat rdt = pooled(rdt_pool, roi.size(), CV_32F);
          cv::distanceTransform(residual, rdt, cv::DIST_L2, cv::DIST_MASK_5);
          const float rmin = static_cast<float>(def.residual_min_px);
          std::vector<Marker> extra;
          for (int y = 1; y < rdt.rows - 1; ++y) {
            const float* r0 = rdt.ptr<float>(y - 1);
            const float* r1 = rdt.ptr<float>(y);
            const float* r2 = rdt.ptr<float>(y + 1);
            for (int x = 1; x < rdt.cols - 1; ++x) {
              const float v = r1[x];
              if (v < rmin) continue;
              if (v < r0[x - 1] || v < r0[x] || v < r0[x + 1] || v < r1[x - 1] || v < r1[x + 1] ||
                  v < r2[x - 1] || v < r2[x] || v < r2[x + 1])
                continue;
              extra.push_back({x, y, v, true, true});
            }
          }
          std::sort(extra.begin(), extra.end(),
                    [](const Marker& a, const Marker& b) { return a.r > b.r; });
          const std::size_t n_before = mk.size();
          for (const auto& m : extra) {
            bool inside = false;
            for (std::size_t j = n_before; j < mk.size(); ++j) {
              const auto& k = mk[j];
              const double d2 = (m.x - k.x) * (m.x - k.x) + (m.y - k.y) * (m.y - k.y);
              if (d2 < 4.0 * k.r * k.r) {
                inside = true;
                break;
              }
            }
            if (!inside) mk.push_back(m);
          }
          if (stats) stats->residual += mk.size() - n_before;
          if (mk.size() > n_before) {
            residual_labels = pooled(residual_labels_pool, roi.size(), CV_32S);
            cv::connectedComponents(residual, residual_labels, 8, CV_32S);
            n_primary = n_before;
          }
        }
      }
      const int bg_label = static_cast<int>(mk.size()) + 1;
      cv::Mat markers = pooled(markers_pool, roi.size(), CV_32S);
      markers.setTo(cv::Scalar(bg_label));
      markers.setTo(cv::Scalar(0), roi_mask);
      for (std::size_t k = 0; k < mk.size(); ++k)
        markers.at<int>(mk[k].y, mk[k].x) = static_cast<int>(k) + 1;
      // One grain plus small ones on it: their crescents are cut out below, the watershed has
      // nothing to split.
      const std::size_t n_flooded = n_primary > 0 ? n_primary : mk.size();
      if (n_flooded > 1) {
        if (def.split_power) {
          // Power diagram of the markers (Aurenhammer 1987, SIAM J. Comput. 16:78): a pixel goes
          // to the marker minimising d^2 - r^2, whose boundary between two overlapping discs is
          // their radical line through both intersection points, the exact split of two discs;
          // the intensity watershed on equally bright grains splits by flood order instead
          // (bench/results/reconstruct_scenes.txt: RMSE 0.64 -> 0.53 px on the 150-grain pile).
          for (int y = 0; y < roi.height; ++y) {
            const std::uint8_t* mr = roi_mask.ptr<std::uint8_t>(y);
            int* lr = markers.ptr<int>(y);
            for (int x = 0; x < roi.width; ++x) {
              if (!mr[x]) continue;
              int best = 0;
              double bp = 0;
              for (std::size_t k = 0; k < n_flooded; ++k) {
                const double p = (x - mk[k].x) * (x - mk[k].x) + (y - mk[k].y) * (y - mk[k].y) -
                                 double(mk[k].r) * mk[k].r;
                if (k == 0 || p < bp) best = static_cast<int>(k), bp = p;
              }
              lr[x] = best + 1;
            }
          }
        } else {
          double vmax = 0;
          cv::minMaxLoc(s(roi), nullptr, &vmax);
          s(roi).convertTo(grey, CV_8U, 255.0 / std::max(vmax, 1e-3));
          cv::cvtColor(grey, img3, cv::COLOR_GRAY2BGR);
          cv::watershed(img3, markers);
        }
      } else {
        markers.setTo(cv::Scalar(1), roi_mask);
      }
      if (stats) stats->split += mk.size() - 1;
      if (n_primary > 0) {
        // A residual marker's cell is its piece of the residual (the crescent outside the larger
        // grains' discs), shared by distance where one piece holds several: the intensity
        // watershed would let the larger grain's flood wrap around the small one.
        std::vector<int> piece_of(mk.size(), 0);
        for (std::size_t k = n_primary; k < mk.size(); ++k)
          piece_of[k] = residual_labels.at<int>(mk[k].y, mk[k].x);
        for (int y = 0; y < roi.height; ++y) {
          const int* pl = residual_labels.ptr<int>(y);
          int* lr = markers.ptr<int>(y);
          for (int x = 0; x < roi.width; ++x) {
            if (pl[x] == 0) continue;
            int best = -1;
            double best_d2 = 0;
            for (std::size_t k = n_primary; k < mk.size(); ++k) {
              if (piece_of[k] != pl[x]) continue;
              const double d2 = (x - mk[k].x) * (x - mk[k].x) + (y - mk[k].y) * (y - mk[k].y);
              if (best < 0 || d2 < best_d2) best = static_cast<int>(k), best_d2 = d2;
            }
            if (best >= 0) lr[x] = best + 1;
          }
        }
      }
      // Accumulate each resolved cell's half-maximum region.
      struct Acc {
        double sum = 0, sx = 0, sy = 0;
        int half = 0;
        // Outer edge of the cell (mask pixels next to the background), for the circle fit of a
        // small grain on a larger one: sums of x, y, x^2, xy, y^2, z, xz, yz with z = x^2 + y^2.
        double n = 0, ex = 0, ey = 0, exx = 0, exy = 0, eyy = 0, ez = 0, exz = 0, eyz = 0;
      };
      std::vector<Acc> acc(mk.size());
      std::vector<float> plateau(mk.size());
      std::vector<int> id_of(mk.size(), -1);
      for (std::size_t k = 0; k < mk.size(); ++k) {
        plateau[k] = s.at<float>(y0 + mk[k].y, x0 + mk[k].x);
        if (!mk[k].resolved) continue;
        id_of[k] = static_cast<int>(out.size());
        out.emplace_back();
      }
      for (int y = 0; y < roi.height; ++y) {
        const int* lr = markers.ptr<int>(y);
        const std::uint8_t* mr = roi_mask.ptr<std::uint8_t>(y);
        const float* sr = s.ptr<float>(y0 + y) + x0;
        const float* fr = f.ptr<float>(y0 + y) + x0;
        for (int x = 0; x < roi.width; ++x) {
          if (!mr[x]) continue;
          const std::size_t pidx = static_cast<std::size_t>(y0 + y) * W + (x0 + x);
          const int l = lr[x];
          if (l <= 0 || l > static_cast<int>(mk.size())) {
            owner[pidx] = kBlocked;  // a watershed line inside the component
            continue;
          }
          const int k = l - 1;
          if (id_of[k] < 0) continue;
          owner[pidx] = id_of[k];
          if (mk[k].residual) {
            const bool edge = x == 0 || y == 0 || x == roi.width - 1 || y == roi.height - 1 ||
                              !mr[x - 1] || !mr[x + 1] || !roi_mask.ptr<std::uint8_t>(y - 1)[x] ||
                              !roi_mask.ptr<std::uint8_t>(y + 1)[x];
            if (edge) {
              const double ex = x, ey = y, ez = ex * ex + ey * ey;
              Acc& a = acc[k];
              a.n += 1, a.ex += ex, a.ey += ey, a.exx += ex * ex, a.exy += ex * ey;
              a.eyy += ey * ey, a.ez += ez, a.exz += ex * ez, a.eyz += ey * ez;
            }
          }
          if (sr[x] < 0.5f * plateau[k]) continue;
          const double v = std::max(fr[x], 0.0f);
          acc[k].sum += v;
          acc[k].sx += v * (x0 + x);
          acc[k].sy += v * (y0 + y);
          ++acc[k].half;
        }
      }
      for (std::size_t k = 0; k < mk.size(); ++k) {
        if (id_of[k] < 0) continue;
        Detection& d = out[id_of[k]];
        d.resolved = true;
        d.radius_px = std::sqrt(std::max(acc[k].half, 1) / M_PI);
        d.flux = acc[k].sum;
        d.x_px = acc[k].sum > 0 ? acc[k].sx / acc[k].sum : x0 + mk[k].x;
        d.y_px = acc[k].sum > 0 ? acc[k].sy / acc[k].sum : y0 + mk[k].y;
        if (mk[k].residual && acc[k].n >= 6) {
          // The visible part of a grain on a larger one is a crescent whose centroid lies
          // outward of the grain's centre; its outer edge is an arc of the grain's (blurred,
          // thresholded) outline: algebraic circle fit (Kasa 1976, IEEE Trans. Instrum. Meas.
          // 25:8) of x^2 + y^2 + D x + E y + F = 0, centre (-D/2, -E/2).
          const Acc& a = acc[k];
          Eigen::Matrix3d N;
          N << a.exx, a.exy, a.ex, a.exy, a.eyy, a.ey, a.ex, a.ey, a.n;
          const Eigen::Vector3d b(-a.exz, -a.eyz, -a.ez);
          const Eigen::Vector3d p = N.ldlt().solve(b);
          const double cx = -0.5 * p(0), cy = -0.5 * p(1);
          const double rc2 = cx * cx + cy * cy - p(2);
          const double rc = rc2 > 0 ? std::sqrt(rc2) : 0;
          const double off = std::hypot(cx - mk[k].x, cy - mk[k].y);
          // Trusted only where it describes a grain about the crescent's size around it.
          if (std::isfinite(rc) && rc >= mk[k].r && rc <= 3.0 * mk[k].r + 3.0 && off <= rc) {
            d.x_px = x0 + cx;
            d.y_px = y0 + cy;
            // The threshold outline lies about sigma_t outside the grain's edge.
            d.radius_px = std::max(rc - sigma_t, 1.0);
          }
        }
        d.amplitude = plateau[k];
        d.snr = d.amplitude / noise;
        d.quality = d.amplitude / s_noise;
        d.sigma_px = disc_sigma_px(noise, s_noise, sigma_t, d.amplitude, d.radius_px);
        if (stats) ++stats->resolved;
      }
    }
  }
}

}  // namespace

std::vector<Detection> detect_grains(const cv::Mat& image, const DetectorDef& def,
                                     DetectionStats* stats) {
  std::vector<Detection> out;
  if (image.empty() || image.type() != CV_8UC1 || image.cols < 3 || image.rows < 3) return out;
  double bg = 0, noise = 1;
  detail::background_noise(image, bg, noise);
  // Per-thread buffers: a fresh 1.2 MB allocation per frame is a page-faulting mmap each time.
  thread_local cv::Mat f, s;
  thread_local std::vector<int> owner;
  image.convertTo(f, CV_32F, 1.0, -bg);
  const double sp = std::max(def.psf_sigma_px, 0.3);
  // Kernel cut at 3 sigma (OpenCV's default for float images is 4): the tails change the
  // matched filter by < 1 % and cost a quarter of the time.
  const int ks = 2 * static_cast<int>(std::ceil(3.0 * sp)) + 1;
  cv::GaussianBlur(f, s, cv::Size(ks, ks), sp, sp, cv::BORDER_REPLICATE);
  // White noise of sigma through a unit-sum Gaussian of sp: sigma / (2 sqrt(pi) sp).
  const double s_noise = std::max(noise / (2.0 * std::sqrt(M_PI) * sp), 0.05);
  const float thr = static_cast<float>(def.threshold_sigma * s_noise);
  const double sigma_t = std::sqrt(2.0) * sp;  // a point spot after the matched filter
  if (stats) {
    *stats = {};
    stats->background = bg;
    stats->noise_sigma = noise;
  }
  const int W = s.cols, H = s.rows;
  // Region ownership: which detection covers a pixel (kFree: none, kBlocked: a split line).
  owner.assign(static_cast<std::size_t>(W) * H, kFree);
  if (def.split_resolved)
    detect_resolved(f, s, thr, noise, s_noise, sigma_t, def, owner, out, stats);

  struct Peak {
    int x, y;
    float v;
  };
  std::vector<Peak> peaks;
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
  if (stats) stats->peaks = peaks.size();

  std::vector<int> stack, region;
  const int win = std::max(2, static_cast<int>(std::ceil(3.0 * sp)));
  const double inv2s2 = 1.0 / (2.0 * sp * sp);
  std::vector<double> wx(2 * win + 1), wy(2 * win + 1);
  out.reserve(out.size() + peaks.size());
  for (const Peak& pk : peaks) {
    const std::size_t pidx = static_cast<std::size_t>(pk.y) * W + pk.x;
    if (owner[pidx] != kFree) {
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
    // Climbing by the slack is allowed only on the plateau (within two slacks of the peak); on
    // the flank the region only descends (within one filtered-noise sigma), so it stops at the
    // saddle between two small grains a few px apart instead of crossing into the second one.
    const float plateau = pk.v - 2.0f * slack;
    const float flank_tol = static_cast<float>(s_noise);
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
        if (owner[n] != kFree) continue;
        const float nv = s.at<float>(ny, nx);
        if (nv < half || nv > pv + (pv >= plateau ? slack : flank_tol)) continue;
        owner[n] = id;
        stack.push_back(static_cast<int>(n));
      }
    }
    Detection d;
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
    const double unresolved_r = 1.1774 * sigma_t;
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
        const float u = s.at<float>(pk.y - 1, pk.x), dn = s.at<float>(pk.y + 1, pk.x);
        const double dxx = l - 2.0 * pk.v + r, dyy = u - 2.0 * pk.v + dn;
        if (dxx < 0) x0 += std::clamp(0.5 * (l - r) / dxx, -0.5, 0.5);
        if (dyy < 0) y0 += std::clamp(0.5 * (u - dn) / dyy, -0.5, 0.5);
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
    d.quality = pk.v / s_noise;
    d.sigma_px = d.resolved
                     ? disc_sigma_px(noise, s_noise, sigma_t, d.amplitude, d.radius_px)
                     : std::hypot(point_sigma_px(noise, d.amplitude),
                                  // a small disc rather than a PSF spot: the Gaussian mask meets
                                  // its rasterised edge (0.15-0.2 px measured, stereo_test.cpp)
                                  0.2 * std::clamp(d.radius_px / unresolved_r - 1.0, 0.0, 1.0));
    out.push_back(d);
  }
  return out;
}

// --- Tracker ------------------------------------------------------------------------------

namespace {

// Constant-acceleration Kalman model per image axis (Bar-Shalom, Li & Kirubarajan 2001,
// sec. 6.3.3, discrete Wiener process acceleration), plus a random-walk position term
// (TrackMate's Brownian component). Time unit: one frame.
using Mat3 = Eigen::Matrix3d;
using Vec3 = Eigen::Vector3d;

Mat3 transition(double dt) {
  Mat3 F;
  F << 1, dt, 0.5 * dt * dt, 0, 1, dt, 0, 0, 1;
  return F;
}

Mat3 process_noise(double dt, double jerk, double diffusion) {
  const double q = jerk * jerk;
  const double d2 = dt * dt, d3 = d2 * dt, d4 = d3 * dt, d5 = d4 * dt;
  Mat3 Q;
  Q << d5 / 20, d4 / 8, d3 / 6, d4 / 8, d3 / 3, d2 / 2, d3 / 6, d2 / 2, dt;
  Q *= q;
  Q(0, 0) += diffusion * diffusion * dt;
  return Q;
}

double measurement_var(const TrackerDef& def, double sigma_px) {
  return sigma_px * sigma_px + def.position_floor_px * def.position_floor_px;
}

}  // namespace

Tracker::Tracker(TrackerDef def) : def_(def) {}

void Tracker::retire(Active& a) {
  if (static_cast<int>(a.track.points.size()) >= def_.min_points)
    done_.push_back(std::move(a.track));
}

std::size_t Tracker::active() const {
  return active_.size();
}

void Tracker::push(int frame, const std::vector<Detection>& dets) {
  if (frame <= last_frame_) return;  // out of order: the caller sorts frames (documented)
  if (first_frame_ < 0) first_frame_ = frame;
  last_frame_ = frame;
  std::vector<Active> keep;
  keep.reserve(active_.size() + dets.size());
  for (auto& a : active_) {
    if (frame - a.last_frame > def_.max_gap_frames + 1)
      retire(a);
    else
      keep.push_back(std::move(a));
  }
  active_ = std::move(keep);

  // Grid of the detections (cell = first-link radius) by counting sort over their bounding box.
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
  std::vector<int> order(dets.size()), det_cell(dets.size());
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

  // Candidate links: Mahalanobis distance of the detection from the track's prediction within
  // the chi-square gate; cost = d^2 + ln det S (the negative log-likelihood of the link, as in
  // the Kalman variant of Jaqaman et al.'s frame-to-frame LAP). A track that has no velocity
  // yet (one point) may move at most max_link_px per frame.
  const double gate2 = def_.gate_chi2;
  const double r_nom = measurement_var(def_, def_.nominal_sigma_px);
  std::vector<detail::LapEdge> edges;
  std::vector<char> stop_edge;                        // parallel to edges: the stopped model's link
  std::vector<int> row_start(active_.size() + 1, 0);  // edges of track t: [row_start[t], [t+1])
  std::vector<double> no_match(active_.size());
  std::vector<Vec3> pred_x(active_.size()), pred_y(active_.size());
  std::vector<Mat3> pred_P(active_.size());
  const double min_s = def_.min_search_px * def_.min_search_px / gate2;
  for (int t = 0; t < static_cast<int>(active_.size()); ++t) {
    const Active& a = active_[t];
    const double dt = frame - a.last_frame;
    const Mat3 F = transition(dt);
    pred_x[t] = F * a.sx;
    pred_y[t] = F * a.sy;
    pred_P[t] = F * a.P * F.transpose() + process_noise(dt, def_.jerk_px, def_.diffusion_px);
    const double ppos = pred_P[t](0, 0);
    no_match[t] = gate2 + 2.0 * std::log(ppos + r_nom);
    row_start[t] = static_cast<int>(edges.size());
    row_start[t + 1] = row_start[t];
    if (!grid_ok) continue;
    const bool first_link = a.track.points.size() == 1;
    const double max_step = def_.max_link_px * dt;
    const double radius = std::min(std::sqrt(gate2 * (ppos + 4.0 * r_nom)), 3.0 * max_step);
    const double px = pred_x[t](0), py = pred_y[t](0);
    const int reach = static_cast<int>(std::ceil(radius / cell));
    const int cx = static_cast<int>(std::floor((px - minx) / cell));
    const int cy = static_cast<int>(std::floor((py - miny) / cell));
    for (int gy = std::max(cy - reach, 0); gy <= std::min(cy + reach, gh - 1); ++gy)
      for (int gx = std::max(cx - reach, 0); gx <= std::min(cx + reach, gw - 1); ++gx) {
        const int c = gy * gw + gx;
        for (int k = cell_start[c]; k < cell_start[c + 1]; ++k) {
          const int i = order[k];
          const double dx = dets[i].x_px - px, dy = dets[i].y_px - py;
          const double e2 = dx * dx + dy * dy;
          if (first_link && e2 > max_step * max_step) continue;
          // Floor on the gate (Jaqaman's minimum search radius): a wall bounce or a collision
          // turns the velocity within a frame, which no smooth motion model predicts.
          const double s =
              std::max(ppos + measurement_var(def_, dets[i].sigma_px), first_link ? 0.0 : min_s);
          const double d2 = e2 / s;
          if (d2 > gate2) continue;
          edges.push_back({t, i, d2 + 2.0 * std::log(s)});
          stop_edge.push_back(0);
        }
      }
    // Second hypothesis for a moving track: the grain stopped (landed on the floor or the heap,
    // hit a wall or another grain), searched around its last position. A cheap two-model
    // stand-in for an interacting-multiple-model filter (Blom & Bar-Shalom 1988, IEEE TAC
    // 33:780); the model switch costs stop_switch_cost on top of the likelihood.
    const double speed2 = a.sx(1) * a.sx(1) + a.sy(1) * a.sy(1);
    if (a.track.points.size() >= 2 && speed2 * dt * dt > r_nom * gate2) {
      const double lx = a.sx(0), ly = a.sy(0);
      const double ss = a.P(0, 0) + def_.diffusion_px * def_.diffusion_px * dt + 4.0 * r_nom;
      const double rs = std::sqrt(gate2 * ss);
      const int reach_s = static_cast<int>(std::ceil(rs / cell));
      const int sx = static_cast<int>(std::floor((lx - minx) / cell));
      const int sy = static_cast<int>(std::floor((ly - miny) / cell));
      for (int gy = std::max(sy - reach_s, 0); gy <= std::min(sy + reach_s, gh - 1); ++gy)
        for (int gx = std::max(sx - reach_s, 0); gx <= std::min(sx + reach_s, gw - 1); ++gx) {
          const int c = gy * gw + gx;
          for (int k = cell_start[c]; k < cell_start[c + 1]; ++k) {
            const int i = order[k];
            const double dx = dets[i].x_px - lx, dy = dets[i].y_px - ly;
            const double s = ss + measurement_var(def_, dets[i].sigma_px);
            const double d2 = (dx * dx + dy * dy) / s;
            if (d2 > gate2) continue;
            const double cost = d2 + 2.0 * std::log(s) + def_.stop_switch_cost;
            bool replaced = false;
            for (std::size_t e = edges.size(); e-- > 0 && edges[e].row == t;)
              if (edges[e].col == i) {
                if (cost < edges[e].cost) edges[e].cost = cost, stop_edge[e] = 1;
                replaced = true;
                break;
              }
            if (!replaced) {
              edges.push_back({t, i, cost});
              stop_edge.push_back(1);
            }
          }
        }
    }
    // Rescue for a track that no motion hypothesis can continue (a collision or a bounce between
    // two frames far apart): the detections within max_link_px per frame of its last position,
    // at a cost just under ending the track (nearest first), so that the LAP gives them to it
    // only where no track that predicts them claims them; its motion state restarts there.
    if (def_.rescue && static_cast<int>(edges.size()) == row_start[t] &&
        a.track.points.size() >= 2) {
      const double lx = a.sx(0), ly = a.sy(0);
      const int reach_r = static_cast<int>(std::ceil(max_step / cell));
      const int rx = static_cast<int>(std::floor((lx - minx) / cell));
      const int ry = static_cast<int>(std::floor((ly - miny) / cell));
      // The 16 nearest at most: where every track is lost at once (a jump of the whole scene)
      // all-pairs candidates within max_link_px would make the LAP dense.
      constexpr std::size_t kRescueCandidates = 16;
      std::array<std::pair<double, int>, kRescueCandidates> best{};
      std::size_t n_best = 0;
      for (int gy = std::max(ry - reach_r, 0); gy <= std::min(ry + reach_r, gh - 1); ++gy)
        for (int gx = std::max(rx - reach_r, 0); gx <= std::min(rx + reach_r, gw - 1); ++gx) {
          const int c = gy * gw + gx;
          for (int k = cell_start[c]; k < cell_start[c + 1]; ++k) {
            const int i = order[k];
            const double dx = dets[i].x_px - lx, dy = dets[i].y_px - ly;
            const double e2 = (dx * dx + dy * dy) / (max_step * max_step);
            if (e2 > 1.0) continue;
            if (n_best < kRescueCandidates) {
              best[n_best++] = {e2, i};
            } else {
              auto worst = std::max_element(best.begin(), best.end());
              if (e2 < worst->first) *worst = {e2, i};
            }
          }
        }
      for (std::size_t b = 0; b < n_best; ++b) {
        edges.push_back({t, best[b].second, no_match[t] - 1.0 + best[b].first});
        stop_edge.push_back(2);
      }
    }
    row_start[t + 1] = static_cast<int>(edges.size());
  }
  const auto link = detail::solve_sparse_lap(static_cast<int>(active_.size()),
                                             static_cast<int>(dets.size()), edges, no_match);
  std::vector<char> d_used(dets.size(), 0);
  for (int t = 0; t < static_cast<int>(active_.size()); ++t) {
    const int i = link.empty() ? -1 : link[t];
    if (i < 0) continue;
    d_used[i] = 1;
    Active& a = active_[t];
    const Detection& d = dets[i];
    char model = 0;  // 0: predicted, 1: stopped, 2: rescued
    for (int e = row_start[t]; e < row_start[t + 1]; ++e)
      if (edges[e].col == i) model = stop_edge[e];
    if (model != 0) {  // the grain stopped, or moved off every prediction: restart the state
      const double rv = measurement_var(def_, d.sigma_px);
      const double dt = frame - a.last_frame;
      const double vx = model == 2 ? (d.x_px - a.sx(0)) / dt : 0.0;
      const double vy = model == 2 ? (d.y_px - a.sy(0)) / dt : 0.0;
      const double sv = model == 2 ? def_.max_link_px / std::sqrt(def_.gate_chi2) : 1.0;
      a.sx = Vec3(d.x_px, vx, def_.gravity_px_per_frame2.x());
      a.sy = Vec3(d.y_px, vy, def_.gravity_px_per_frame2.y());
      a.P = Eigen::Vector3d(rv, sv * sv,
                            def_.gravity_sigma_px_per_frame2 * def_.gravity_sigma_px_per_frame2)
                .asDiagonal();
      a.last_frame = frame;
      a.track.points.push_back({frame, d.x_px, d.y_px, d.radius_px, d.flux, {}, d.sigma_px});
      continue;
    }
    const double s = pred_P[t](0, 0) + measurement_var(def_, d.sigma_px);
    const Vec3 K = pred_P[t].col(0) / s;
    a.sx = pred_x[t] + K * (d.x_px - pred_x[t](0));
    a.sy = pred_y[t] + K * (d.y_px - pred_y[t](0));
    a.P = pred_P[t] - K * pred_P[t].row(0);
    a.last_frame = frame;
    a.track.points.push_back({frame, d.x_px, d.y_px, d.radius_px, d.flux, {}, d.sigma_px});
  }
  for (int i = 0; i < static_cast<int>(dets.size()); ++i) {
    if (d_used[i]) continue;
    Active a;
    a.track.id = next_id_++;
    const Detection& d = dets[i];
    a.track.points.push_back({frame, d.x_px, d.y_px, d.radius_px, d.flux, {}, d.sigma_px});
    a.last_frame = frame;
    a.sx = Vec3(d.x_px, 0, def_.gravity_px_per_frame2.x());
    a.sy = Vec3(d.y_px, 0, def_.gravity_px_per_frame2.y());
    const double sv = def_.max_link_px / std::sqrt(def_.gate_chi2);
    a.P = Eigen::Vector3d(measurement_var(def_, d.sigma_px), sv * sv,
                          def_.gravity_sigma_px_per_frame2 * def_.gravity_sigma_px_per_frame2)
              .asDiagonal();
    active_.push_back(std::move(a));
  }
}

namespace {

// Weighted least squares x(t) = x0 + v (t - tm) + a (t - tm)^2 / 2 per axis (a = 0 with fewer
// than four points); covariance (A^T W A)^-1, scaled by the reduced chi-square where the model
// fits worse than the position errors say.
void fit_kinematics(Track& t, const TrackerDef& def) {
  auto& k = t.kinematics;
  const int n = static_cast<int>(t.points.size());
  if (n < 2) return;
  const int np = n >= 4 ? 3 : 2;
  double tm = 0;
  for (const auto& p : t.points) tm += p.frame;
  tm /= n;
  Eigen::MatrixXd A(n, np);
  Eigen::VectorXd w(n), bx(n), by(n);
  for (int i = 0; i < n; ++i) {
    const auto& p = t.points[i];
    const double tau = p.frame - tm;
    A(i, 0) = 1;
    A(i, 1) = tau;
    if (np == 3) A(i, 2) = 0.5 * tau * tau;
    w(i) = 1.0 / measurement_var(def, p.sigma_px);
    bx(i) = p.x_px;
    by(i) = p.y_px;
  }
  const Eigen::MatrixXd N = A.transpose() * w.asDiagonal() * A;
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(N);
  if (ldlt.info() != Eigen::Success) return;
  const Eigen::VectorXd cx = ldlt.solve(A.transpose() * w.asDiagonal() * bx);
  const Eigen::VectorXd cy = ldlt.solve(A.transpose() * w.asDiagonal() * by);
  const Eigen::MatrixXd C = ldlt.solve(Eigen::MatrixXd::Identity(np, np));
  const int dof = 2 * (n - np);
  double chi2 = 0;
  if (dof > 0) {
    const Eigen::VectorXd rx = A * cx - bx, ry = A * cy - by;
    chi2 = (rx.cwiseProduct(rx).dot(w) + ry.cwiseProduct(ry).dot(w)) / dof;
  }
  const double scale = std::max(1.0, chi2);
  k.fitted = true;
  k.t_ref_frame = tm;
  k.position_px = {cx(0), cy(0)};
  k.velocity_px_per_frame = {cx(1), cy(1)};
  k.velocity_sigma_px_per_frame = Eigen::Vector2d::Constant(std::sqrt(C(1, 1) * scale));
  if (np == 3) {
    k.acceleration_px_per_frame2 = {cx(2), cy(2)};
    k.acceleration_sigma_px_per_frame2 = Eigen::Vector2d::Constant(std::sqrt(C(2, 2) * scale));
  } else {
    k.acceleration_px_per_frame2.setConstant(NAN);
    k.acceleration_sigma_px_per_frame2.setConstant(NAN);
  }
}

}  // namespace

std::vector<Track> Tracker::finish() {
  for (auto& a : active_) retire(a);
  active_.clear();
  std::sort(done_.begin(), done_.end(), [](const Track& a, const Track& b) { return a.id < b.id; });
  for (auto& t : done_) fit_kinematics(t, def_);

  // Merge and split events (Jaqaman et al. 2008): a track that ends where another one goes on
  // (its last point within the sum of the two radii of the other's point in the next frame,
  // max_link_px at most) merged into it; a track that starts next to another one's point in the
  // previous frame split from it. Nearest candidate per end or start.
  events_.clear();
  std::map<int, std::vector<std::pair<int, const TrackPoint*>>> by_frame;
  for (int k = 0; k < static_cast<int>(done_.size()); ++k)
    for (const auto& p : done_[k].points) by_frame[p.frame].push_back({k, &p});
  auto nearest_other = [&](int self, const TrackPoint& p, int frame, bool need_before,
                           bool need_after) {
    int best = -1;
    double best_d = 0;
    const auto it = by_frame.find(frame);
    if (it == by_frame.end()) return best;
    for (const auto& [k, q] : it->second) {
      if (k == self) continue;
      const auto& pts = done_[k].points;
      if (need_before && pts.front().frame >= frame) continue;
      if (need_after && pts.back().frame <= frame) continue;
      const double d = std::hypot(q->x_px - p.x_px, q->y_px - p.y_px);
      const double lim = std::min(std::max(q->radius_px + p.radius_px, 2.0), def_.max_link_px);
      if (d <= lim && (best < 0 || d < best_d)) best = k, best_d = d;
    }
    return best;
  };
  for (int k = 0; k < static_cast<int>(done_.size()); ++k) {
    const auto& pts = done_[k].points;
    if (pts.back().frame < last_frame_) {
      const int o = nearest_other(k, pts.back(), pts.back().frame + 1, true, false);
      if (o >= 0)
        events_.push_back({TrackEventKind::kMerge, pts.back().frame + 1, done_[k].id, done_[o].id});
    }
    if (pts.front().frame > first_frame_) {
      const int o = nearest_other(k, pts.front(), pts.front().frame - 1, false, true);
      if (o >= 0)
        events_.push_back({TrackEventKind::kSplit, pts.front().frame, done_[k].id, done_[o].id});
    }
  }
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
