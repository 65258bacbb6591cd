// Two-camera matching and triangulation (see stereo.hpp).
#include "aosat/reconstruct/stereo.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <opencv2/calib3d.hpp>

#include "sparse_lap.hpp"

namespace aosat::reconstruct {

namespace {

std::vector<Eigen::Vector2d> undistorted(const geometry::Camera& cam,
                                         const std::vector<Detection>& dets) {
  std::vector<Eigen::Vector2d> out;
  out.reserve(dets.size());
  bool any = false;
  for (double k : cam.distortion) any = any || k != 0.0;
  if (!any) {
    for (const auto& d : dets) out.emplace_back(d.x_px, d.y_px);
    return out;
  }
  std::vector<cv::Point2d> in, und;
  for (const auto& d : dets) in.emplace_back(d.x_px, d.y_px);
  if (in.empty()) return out;
  const cv::Matx33d k(cam.fx_px, 0, cam.cx_px, 0, cam.fy_px, cam.cy_px, 0, 0, 1);
  const cv::Vec<double, 5> dist(cam.distortion[0], cam.distortion[1], cam.distortion[2],
                                cam.distortion[3], cam.distortion[4]);
  cv::undistortPoints(in, und, k, dist, cv::noArray(), k);  // P = K: back to pixels
  for (const auto& p : und) out.emplace_back(p.x, p.y);
  return out;
}

Eigen::Matrix3d skew(const Eigen::Vector3d& t) {
  Eigen::Matrix3d s;
  s << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  return s;
}

// Jacobian of the pinhole projection of r_B (2 x 3, px per m).
Eigen::Matrix<double, 2, 3> projection_jacobian(const geometry::Camera& cam,
                                                const Eigen::Vector3d& r_B) {
  const Eigen::Vector3d c = cam.to_camera(r_B);
  Eigen::Matrix<double, 2, 3> j;
  j << cam.fx_px / c.z(), 0, -cam.fx_px * c.x() / (c.z() * c.z()), 0, cam.fy_px / c.z(),
      -cam.fy_px * c.y() / (c.z() * c.z());
  return j * cam.R_C_from_B;
}

}  // namespace

std::vector<StereoGrain> match_stereo(const geometry::Camera& a, const std::vector<Detection>& da,
                                      const geometry::Camera& b, const std::vector<Detection>& db,
                                      const StereoDef& def) {
  std::vector<StereoGrain> out;
  if (da.empty() || db.empty()) return out;
  const auto ua = undistorted(a, da), ub = undistorted(b, db);
  // x_Cb = R x_Ca + t.
  const Eigen::Matrix3d R = b.R_C_from_B * a.R_C_from_B.transpose();
  const Eigen::Vector3d t = b.R_C_from_B * (a.position_B - b.position_B);
  if (t.norm() < 1e-9) return out;  // one centre: no parallax
  const Eigen::Matrix3d F =
      b.intrinsic_matrix().inverse().transpose() * skew(t) * R * a.intrinsic_matrix().inverse();
  const double floor2 = def.sigma_floor_px * def.sigma_floor_px;
  const double gate2 = def.gate_sigma * def.gate_sigma;
  std::vector<Eigen::Vector3d> la(da.size());  // epipolar lines in b of a's points
  for (std::size_t i = 0; i < da.size(); ++i) la[i] = F * Eigen::Vector3d(ua[i].x(), ua[i].y(), 1);
  // b's epipolar lines in a, rays and variances, once per detection (not per pair).
  std::vector<double> nb_of(db.size()), sb2_of(db.size());
  std::vector<Eigen::Vector3d> rb_of(db.size());
  for (std::size_t j = 0; j < db.size(); ++j) {
    const Eigen::Vector3d lb = F.transpose() * Eigen::Vector3d(ub[j].x(), ub[j].y(), 1);
    nb_of[j] = std::hypot(lb.x(), lb.y());
    sb2_of[j] = db[j].sigma_px * db[j].sigma_px + floor2;
    rb_of[j] = b.ray_B(ub[j]);
  }
  std::vector<detail::LapEdge> edges;
  for (std::size_t i = 0; i < da.size(); ++i) {
    const Eigen::Vector3d& l = la[i];
    const double nl = std::hypot(l.x(), l.y());
    if (!(nl > 0)) continue;
    const double sa2 = da[i].sigma_px * da[i].sigma_px + floor2;
    const Eigen::Vector3d ra = a.ray_B(ua[i]);
    for (std::size_t j = 0; j < db.size(); ++j) {
      const double sb2 = sb2_of[j];
      const double e = l.x() * ub[j].x() + l.y() * ub[j].y() + l.z();
      // Symmetric: the same residual measured in both images.
      const double nb = nb_of[j];
      if (!(nb > 0)) continue;
      if (e * e > gate2 * (nl * nl * sb2 + nb * nb * sa2)) continue;  // cheap reject first
      // e = x_b^T F x_a moves by nl per px of x_b and by nb per px of x_a: its variance.
      const double chi2 = e * e / (nl * nl * sb2 + nb * nb * sa2);
      if (chi2 > gate2) continue;
      // Closest points of the two rays: depths along each.
      const Eigen::Vector3d& rb = rb_of[j];
      const Eigen::Vector3d w0 = a.position_B - b.position_B;
      const double bb = ra.dot(rb), dd = ra.dot(w0), ee = rb.dot(w0);
      const double den = 1 - bb * bb;
      if (den < 1e-9) continue;
      const double sa = (bb * ee - dd) / den, sb = (ee - bb * dd) / den;
      if (sa < def.min_depth_m || sb < def.min_depth_m) continue;
      const Eigen::Vector3d X = 0.5 * (a.position_B + sa * ra + b.position_B + sb * rb);
      const double za = a.to_camera(X).z(), zb = b.to_camera(X).z();
      if (za < def.min_depth_m || zb < def.min_depth_m) continue;
      const double size_a = da[i].radius_px * za / a.fx_px, size_b = db[j].radius_px * zb / b.fx_px;
      const double ratio = std::max(size_a, size_b) / std::max(std::min(size_a, size_b), 1e-9);
      if (ratio > def.size_ratio_max) continue;
      const double lr = std::log(ratio) / std::log(def.size_ratio_max);
      edges.push_back({static_cast<int>(i), static_cast<int>(j), chi2 + gate2 * lr * lr});
    }
  }
  const std::vector<double> no_match(da.size(), gate2);
  const auto m = detail::solve_sparse_lap(static_cast<int>(da.size()), static_cast<int>(db.size()),
                                          edges, no_match);
  std::vector<cv::Point2d> pa, pb;
  std::vector<int> ia, ib;
  for (std::size_t i = 0; i < m.size(); ++i) {
    if (m[i] < 0) continue;
    ia.push_back(static_cast<int>(i));
    ib.push_back(m[i]);
    pa.emplace_back(ua[i].x(), ua[i].y());
    pb.emplace_back(ub[m[i]].x(), ub[m[i]].y());
  }
  if (pa.empty()) return out;
  auto projection = [](const geometry::Camera& c) {
    Eigen::Matrix<double, 3, 4> rt;
    rt.leftCols<3>() = c.R_C_from_B;
    rt.col(3) = -c.R_C_from_B * c.position_B;
    const Eigen::Matrix<double, 3, 4> p = c.intrinsic_matrix() * rt;
    cv::Matx34d m;
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 4; ++k) m(r, k) = p(r, k);
    return m;
  };
  cv::Mat X4;
  cv::triangulatePoints(projection(a), projection(b), pa, pb, X4);
  X4.convertTo(X4, CV_64F);
  out.reserve(pa.size());
  for (std::size_t k = 0; k < pa.size(); ++k) {
    const double w = X4.at<double>(3, static_cast<int>(k));
    if (!(std::abs(w) > 0)) continue;
    StereoGrain g;
    g.det_a = ia[k];
    g.det_b = ib[k];
    g.r_B_m = Eigen::Vector3d(X4.at<double>(0, static_cast<int>(k)),
                              X4.at<double>(1, static_cast<int>(k)),
                              X4.at<double>(2, static_cast<int>(k))) /
              w;
    const Detection& A = da[g.det_a];
    const Detection& B = db[g.det_b];
    const double wa = 1.0 / (A.sigma_px * A.sigma_px + floor2);
    const double wb = 1.0 / (B.sigma_px * B.sigma_px + floor2);
    const auto ja = projection_jacobian(a, g.r_B_m), jb = projection_jacobian(b, g.r_B_m);
    const Eigen::Matrix3d info = wa * ja.transpose() * ja + wb * jb.transpose() * jb;
    g.cov_B_m2 = info.inverse();
    const double za = a.to_camera(g.r_B_m).z(), zb = b.to_camera(g.r_B_m).z();
    g.diameter_m = A.radius_px * za / a.fx_px + B.radius_px * zb / b.fx_px;
    const Eigen::Vector3d l = la[g.det_a];
    const Eigen::Vector3d lb = F.transpose() * Eigen::Vector3d(pb[k].x, pb[k].y, 1);
    const double e = l.x() * pb[k].x + l.y() * pb[k].y + l.z();
    g.epipolar_chi2 =
        e * e / ((l.x() * l.x() + l.y() * l.y()) / wb + (lb.x() * lb.x() + lb.y() * lb.y()) / wa);
    out.push_back(g);
  }
  return out;
}

bool fuse_with_sheet(StereoGrain& g, const geometry::LaserSheet& sheet, double sheet_sigma_m) {
  const double nn = sheet.normal_B.norm();
  if (!(nn > 0) || !(sheet_sigma_m > 0)) return false;
  const Eigen::Vector3d n = sheet.normal_B / nn;
  const double innov = sheet.offset_m / nn - n.dot(g.r_B_m);
  const double s = n.dot(g.cov_B_m2 * n) + sheet_sigma_m * sheet_sigma_m;
  if (innov * innov > 16.0 * s) return false;
  const Eigen::Vector3d k = g.cov_B_m2 * n / s;
  g.r_B_m += k * innov;
  g.cov_B_m2 -= k * n.transpose() * g.cov_B_m2;
  return true;
}

}  // namespace aosat::reconstruct
