// `aosat reconstruct PRODUCT.h5`: reads a finished pass product (docs/products.md), runs the
// reconstruct library on it (spin-state smoother, grain detection and tracking per camera, laser
// bed profiles) and writes the results into the same file under /reconstruct (docs/reconstruct.md).
// The library takes plain arrays; everything that knows the product's HDF5 layout is here, but
// for the experiment science products, which go through products/ (write_experiment_science).
// Without IMU and ADCS samples (an images-only pass) the spin state is skipped, and so is what
// needs it; the product and the output line say so.
#include <hdf5.h>
#include <hdf5_hl.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "aosat/geometry/geometry.hpp"
#include "aosat/products/experiment_science.hpp"
#include "aosat/products/experiments.hpp"
#include "aosat/products/pass_product.hpp"
#include "aosat/reconstruct/experiment_science.hpp"
#include "aosat/reconstruct/grains.hpp"
#include "aosat/reconstruct/laser_profile.hpp"
#include "aosat/reconstruct/spin_smoother.hpp"
#include "cli_util.hpp"
#include "commands.hpp"

namespace aosat::cli {
namespace {

constexpr const char* kCmd = "reconstruct";

struct H5Error : std::runtime_error {
  using std::runtime_error::runtime_error;
};

bool exists(hid_t loc, const std::string& path) {
  // Walk the path so a missing parent is "no" rather than an HDF5 error.
  std::size_t pos = 0;
  while ((pos = path.find('/', pos + 1)) != std::string::npos)
    if (H5Lexists(loc, path.substr(0, pos).c_str(), H5P_DEFAULT) <= 0) return false;
  return H5Lexists(loc, path.c_str(), H5P_DEFAULT) > 0;
}

// Reads a whole numeric dataset as double (HDF5 converts), with its shape.
std::vector<double> read_doubles(hid_t f, const std::string& path,
                                 std::vector<hsize_t>* dims = nullptr) {
  const hid_t d = H5Dopen2(f, path.c_str(), H5P_DEFAULT);
  if (d < 0) throw H5Error("cannot open dataset " + path);
  const hid_t sp = H5Dget_space(d);
  const int rank = H5Sget_simple_extent_ndims(sp);
  std::vector<hsize_t> dd(static_cast<std::size_t>(std::max(rank, 0)));
  if (rank > 0) H5Sget_simple_extent_dims(sp, dd.data(), nullptr);
  hsize_t n = 1;
  for (hsize_t x : dd) n *= x;
  std::vector<double> v(n);
  const herr_t st = n ? H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) : 0;
  double scale = 1.0;
  if (H5Aexists(d, "scale_factor") > 0) {
    const hid_t a = H5Aopen(d, "scale_factor", H5P_DEFAULT);
    H5Aread(a, H5T_NATIVE_DOUBLE, &scale);
    H5Aclose(a);
  }
  H5Sclose(sp);
  H5Dclose(d);
  if (st < 0) throw H5Error("cannot read dataset " + path);
  if (scale != 1.0)
    for (double& x : v) x *= scale;
  if (dims) *dims = dd;
  return v;
}

// A whole 1-D (or flattened) dataset read as memory type `type` into T.
template <class T>
std::vector<T> read_all(hid_t f, const std::string& path, hid_t type) {
  const hid_t d = H5Dopen2(f, path.c_str(), H5P_DEFAULT);
  if (d < 0) throw H5Error("cannot open dataset " + path);
  const hid_t sp = H5Dget_space(d);
  const hssize_t n = H5Sget_simple_extent_npoints(sp);
  std::vector<T> v(static_cast<std::size_t>(std::max<hssize_t>(n, 0)));
  const herr_t st = n > 0 ? H5Dread(d, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) : 0;
  H5Sclose(sp);
  H5Dclose(d);
  if (st < 0) throw H5Error("cannot read dataset " + path);
  return v;
}

std::vector<std::int64_t> read_i64(hid_t f, const std::string& path) {
  return read_all<std::int64_t>(f, path, H5T_NATIVE_INT64);
}

std::vector<std::uint8_t> read_bytes(hid_t f, const std::string& path) {
  return read_all<std::uint8_t>(f, path, H5T_NATIVE_UINT8);
}

void write(hid_t g, const char* name, const std::vector<double>& v, std::size_t cols,
           const char* units, const char* description) {
  const hsize_t dims[2] = {cols ? v.size() / cols : 0, cols};
  if (H5LTmake_dataset_double(g, name, cols > 1 ? 2 : 1, dims, v.data()) < 0)
    throw H5Error(std::string("cannot write dataset ") + name);
  H5LTset_attribute_string(g, name, "units", units);
  H5LTset_attribute_string(g, name, "long_name", description);
}

void write_i64(hid_t g, const char* name, const std::vector<std::int64_t>& v, const char* desc) {
  const hsize_t dims[1] = {v.size()};
  const hid_t sp = H5Screate_simple(1, dims, nullptr);
  const hid_t d = H5Dcreate2(g, name, H5T_STD_I64LE, sp, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  if (d < 0) throw H5Error(std::string("cannot write dataset ") + name);
  if (!v.empty()) H5Dwrite(d, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  H5Sclose(sp);
  H5Dclose(d);
  H5LTset_attribute_string(g, name, "long_name", desc);
}

hid_t make_group(hid_t loc, const std::string& path) {
  const hid_t lcpl = H5Pcreate(H5P_LINK_CREATE);
  H5Pset_create_intermediate_group(lcpl, 1);
  const hid_t g = H5Gcreate2(loc, path.c_str(), lcpl, H5P_DEFAULT, H5P_DEFAULT);
  H5Pclose(lcpl);
  if (g < 0) throw H5Error("cannot create group " + path);
  return g;
}

struct Inputs {
  bool any = false;            // IMU or ADCS samples exist (else the spin state is skipped)
  std::int64_t t0_tai_ns = 0;  // time origin of the solver (first IMU/ADCS sample)
  std::vector<reconstruct::ImuSample> imu[2];
  std::vector<reconstruct::AdcsSample> adcs;
  std::vector<reconstruct::SpinCommand> commands;
};

Inputs read_spin_inputs(hid_t f) {
  Inputs in;
  std::int64_t t0 = INT64_MAX;
  for (const char* s : {"/telemetry/IMU_A/time_tai_ns", "/telemetry/IMU_B/time_tai_ns",
                        "/telemetry/ADCS/time_tai_ns"})
    if (exists(f, s)) {
      const auto t = read_i64(f, s);
      if (!t.empty()) t0 = std::min(t0, t.front());
    }
  if (t0 == INT64_MAX) return in;  // images only: nothing for the smoother
  in.any = true;
  in.t0_tai_ns = t0;
  auto ts = [&](std::int64_t t) { return static_cast<double>(t - t0) * 1e-9; };
  for (int i = 0; i < 2; ++i) {
    const std::string g = i == 0 ? "/telemetry/IMU_A" : "/telemetry/IMU_B";
    if (!exists(f, g + "/time_tai_ns")) continue;
    const auto t = read_i64(f, g + "/time_tai_ns");
    const auto gy = read_doubles(f, g + "/gyro"), ac = read_doubles(f, g + "/accel");
    if (gy.size() != 3 * t.size() || ac.size() != 3 * t.size())
      throw H5Error(g + ": gyro/accel rows do not match time_tai_ns");
    for (std::size_t k = 0; k < t.size(); ++k)
      in.imu[i].push_back({ts(t[k]),
                           {gy[3 * k], gy[3 * k + 1], gy[3 * k + 2]},
                           {ac[3 * k], ac[3 * k + 1], ac[3 * k + 2]}});
  }
  if (exists(f, "/telemetry/ADCS/time_tai_ns")) {
    const auto t = read_i64(f, "/telemetry/ADCS/time_tai_ns");
    const auto q = read_doubles(f, "/telemetry/ADCS/q"),
               r = read_doubles(f, "/telemetry/ADCS/rate");
    const auto st = read_doubles(f, "/telemetry/ADCS/status");
    if (q.size() != 4 * t.size() || r.size() != 3 * t.size() || st.size() != t.size())
      throw H5Error("/telemetry/ADCS: q/rate/status rows do not match time_tai_ns");
    for (std::size_t k = 0; k < t.size(); ++k) {
      reconstruct::AdcsSample a;
      a.t_s = ts(t[k]);
      a.q_NB = Eigen::Quaterniond(q[4 * k + 3], q[4 * k], q[4 * k + 1], q[4 * k + 2]);  // x y z w
      a.rate_B_radps = {r[3 * k], r[3 * k + 1], r[3 * k + 2]};
      a.star_tracker_valid = (static_cast<int>(st[k]) & 1) != 0;
      in.adcs.push_back(a);
    }
  }
  if (exists(f, "/events/EVENT_SPIN_CMD/time_tai_ns")) {
    const auto t = read_i64(f, "/events/EVENT_SPIN_CMD/time_tai_ns");
    const auto rpm = read_doubles(f, "/events/EVENT_SPIN_CMD/target_rpm");
    for (std::size_t k = 0; k < t.size() && k < rpm.size(); ++k)
      in.commands.push_back({ts(t[k]), rpm[k]});
  }
  return in;
}

void write_spin(hid_t root, const Inputs& in, const reconstruct::SpinSolution& sol) {
  const hid_t g = make_group(root, "spin");
  std::vector<std::int64_t> t;
  std::vector<double> w, ws, a, as, q, qs, bg[2], bgs[2], fl, fls;
  const Eigen::Vector3d floor_B(0, 0, -0.16);  // ICD 5: chamber floor centre
  for (const auto& s : sol.states) {
    t.push_back(in.t0_tai_ns + static_cast<std::int64_t>(std::llround(s.t_s * 1e9)));
    for (int k = 0; k < 3; ++k) {
      w.push_back(s.omega_B_radps[k]);
      ws.push_back(s.sigma(1)[k]);
      a.push_back(s.omega_dot_B_radps2[k]);
      as.push_back(s.sigma(2)[k]);
      qs.push_back(s.sigma(0)[k]);
      for (int i = 0; i < 2; ++i) {
        bg[i].push_back(s.gyro_bias_radps[i][k]);
        bgs[i].push_back(s.sigma(3 + i)[k]);
      }
    }
    for (int k = 0; k < 4; ++k) q.push_back(s.q_NB.coeffs()[k]);  // Eigen coeffs: x y z w
    const auto e = reconstruct::effective_acceleration(s, floor_B);
    for (int k = 0; k < 3; ++k) fl.push_back(e.a_B_mps2[k]);
    fls.push_back(e.norm_sigma());
  }
  write_i64(g, "time_tai_ns", t, "smoother step time, TAI ns since 2000-01-01T12:00:00 TAI");
  write(g, "omega_BN_B", w, 3, "rad/s", "spin rate of B relative to N, body components");
  write(g, "omega_BN_B_sigma", ws, 3, "rad/s", "1-sigma of omega_BN_B");
  write(g, "omega_dot_BN_B", a, 3, "rad/s^2", "time derivative of omega_BN_B");
  write(g, "omega_dot_BN_B_sigma", as, 3, "rad/s^2", "1-sigma of omega_dot_BN_B");
  write(g, "q_BN", q, 4, "1", "attitude, body to J2000, x y z w");
  write(g, "attitude_sigma", qs, 3, "rad", "1-sigma attitude error, body axes");
  write(g, "gyro_bias_IMU_A", bg[0], 3, "rad/s", "IMU_A gyro bias, sensor axes");
  write(g, "gyro_bias_IMU_A_sigma", bgs[0], 3, "rad/s", "1-sigma");
  write(g, "gyro_bias_IMU_B", bg[1], 3, "rad/s", "IMU_B gyro bias, sensor axes");
  write(g, "gyro_bias_IMU_B_sigma", bgs[1], 3, "rad/s", "1-sigma");
  write(g, "floor_acceleration_B", fl, 3, "m/s^2", "apparent acceleration at (0, 0, -0.16) m");
  write(g, "floor_acceleration_sigma", fls, 1, "m/s^2", "1-sigma of its magnitude");
  H5LTset_attribute_string(
      g, ".", "model",
      "multiplicative EKF + RTS smoother (Lefferts, Markley & Shuster 1982; Rauch, Tung & "
      "Striebel 1965); docs/reconstruct.md");
  const unsigned long counts[6] = {sol.stats.imu_samples_used[0],
                                   sol.stats.imu_samples_used[1],
                                   sol.stats.imu_samples_rejected[0],
                                   sol.stats.imu_samples_rejected[1],
                                   sol.stats.adcs_used,
                                   sol.stats.adcs_rejected};
  H5LTset_attribute_ulong(
      g, ".", "imu_a_used_imu_b_used_imu_a_rejected_imu_b_rejected_adcs_used_adcs_rejected", counts,
      6);
  H5Gclose(g);
}

// What the experiment science needs from the images: every camera's tracks with TAI times and
// every laser profile with its image time.
struct ImageScienceInputs {
  struct Track {
    int camera = 0;
    std::vector<std::int64_t> t_tai_ns;
    std::vector<double> x_px, y_px;
  };
  std::vector<Track> tracks;
  std::vector<std::pair<std::int64_t, reconstruct::SurfaceProfile>> profiles;
};

void reconstruct_images(hid_t f, hid_t root, const geometry::Laboratory& lab, std::size_t& n_tracks,
                        std::size_t& n_profiles, std::size_t& n_bad, ImageScienceInputs& science) {
  for (int cam = 0; cam < 4; ++cam) {
    const std::string g = "/images/cam" + std::to_string(cam);
    if (!exists(f, g + "/image_no")) continue;
    const auto t = read_i64(f, g + "/time_tai_ns");
    const auto no = read_doubles(f, g + "/image_no"), il = read_doubles(f, g + "/illumination"),
               en = read_doubles(f, g + "/encoding"), wi = read_doubles(f, g + "/width"),
               he = read_doubles(f, g + "/height");
    reconstruct::Tracker tracker;
    std::map<int, std::int64_t> frame_time;
    std::vector<int> lit[3];
    std::vector<std::int64_t> bed_t;
    std::vector<double> bed_h, bed_laser, bed_no;
    const hid_t cg = make_group(root, "cam" + std::to_string(cam));
    int frame = 0;
    for (std::size_t k = 0; k < t.size() && k < no.size(); ++k) {
      const int image_no = static_cast<int>(no[k]);
      // products names image datasets image_%06u (docs/products.md says image_<image_no>).
      char padded[32];
      std::snprintf(padded, sizeof padded, "/image_%06d", image_no);
      std::string ds = g + padded;
      if (!exists(f, ds)) ds = g + "/image_" + std::to_string(image_no);
      if (!exists(f, ds)) {
        ++n_bad;
        continue;
      }
      const auto dec =
          reconstruct::decode_image(static_cast<std::uint8_t>(en[k]), static_cast<int>(wi[k]),
                                    static_cast<int>(he[k]), read_bytes(f, ds));
      if (!dec.ok()) {
        std::fprintf(stderr, "aosat reconstruct: %s: %s\n", ds.c_str(), dec.error.c_str());
        ++n_bad;
        continue;
      }
      const int illum = static_cast<int>(il[k]);
      if (illum & 1) {  // LED: grains
        frame_time[frame] = t[k];
        for (int l = 1; l <= 2; ++l)
          if (illum & (1 << l)) lit[l].push_back(frame);
        tracker.push(frame++, reconstruct::detect_grains(dec.image));
      } else {
        for (int l = 1; l <= 2; ++l) {
          if (!(illum & (1 << l))) continue;
          try {
            const auto prof =
                reconstruct::triangulate_profile(reconstruct::extract_laser_line(dec.image),
                                                 lab.camera(cam), lab.laser(l), lab.chamber);
            if (prof.empty()) continue;
            const auto h = reconstruct::bed_height(prof, -0.1, 0.1);
            std::vector<double> pts;
            for (std::size_t i = 0; i < prof.s_m.size(); ++i)
              for (int c = 0; c < 3; ++c) pts.push_back(prof.points_B[i][c]);
            const std::string name =
                "profile_" + std::to_string(image_no) + "_laser" + std::to_string(l);
            write(cg, name.c_str(), pts, 3, "m",
                  "bed surface points on the laser sheet, chamber frame B");
            const long long t_ns = t[k];
            H5LTset_attribute_long_long(cg, name.c_str(), "time_tai_ns", &t_ns, 1);
            bed_t.push_back(t[k]);
            bed_h.push_back(h.value_or(NAN));
            bed_laser.push_back(l);
            bed_no.push_back(image_no);
            science.profiles.emplace_back(t[k], prof);
            ++n_profiles;
          } catch (const std::invalid_argument&) {
            // This camera lies in that sheet's plane (ICD 5 geometry): no triangulation possible.
          }
        }
      }
    }
    auto tracks = tracker.finish();
    for (int l = 1; l <= 2; ++l)
      reconstruct::lift_to_sheet(tracks, lab.camera(cam), lab.laser(l), lit[l]);
    std::vector<std::int64_t> pt_t;
    std::vector<double> id, xy, rad, rb;
    for (const auto& tr : tracks) {
      ImageScienceInputs::Track st;
      st.camera = cam;
      for (const auto& p : tr.points) {
        st.t_tai_ns.push_back(frame_time[p.frame]);
        st.x_px.push_back(p.x_px);
        st.y_px.push_back(p.y_px);
      }
      science.tracks.push_back(std::move(st));
    }
    for (const auto& tr : tracks)
      for (const auto& p : tr.points) {
        pt_t.push_back(frame_time[p.frame]);
        id.push_back(tr.id);
        xy.push_back(p.x_px);
        xy.push_back(p.y_px);
        rad.push_back(p.radius_px);
        for (int c = 0; c < 3; ++c) rb.push_back(p.r_B_m ? (*p.r_B_m)[c] : NAN);
      }
    n_tracks += tracks.size();
    write_i64(cg, "track_time_tai_ns", pt_t, "image time of each track point");
    write(cg, "track_id", id, 1, "1", "track of each point");
    write(cg, "track_pixel", xy, 2, "px",
          "subpixel centroid (x right, y down; pixel centres at integers)");
    write(cg, "track_radius", rad, 1, "px", "equivalent radius of the half-maximum region");
    write(cg, "track_r_B", rb, 3, "m", "chamber coordinates for laser-lit points, NaN otherwise");
    write_i64(cg, "bed_time_tai_ns", bed_t, "laser image time");
    write(cg, "bed_height_z_B", bed_h, 1, "m", "median bed surface z along the sheet");
    write(cg, "bed_laser", bed_laser, 1, "1", "laser sheet id");
    write(cg, "bed_image_no", bed_no, 1, "1", "image number");
    H5Gclose(cg);
  }
}

struct PenInputs {
  std::vector<std::int64_t> t_tai_ns;
  std::vector<double> extension_m, force_n;
};

PenInputs read_pen(hid_t f) {
  PenInputs p;
  if (!exists(f, "/telemetry/PEN/time_tai_ns")) return p;
  p.t_tai_ns = read_i64(f, "/telemetry/PEN/time_tai_ns");
  p.extension_m = read_doubles(f, "/telemetry/PEN/position_mm");
  p.force_n = read_doubles(f, "/telemetry/PEN/force_n");
  if (p.extension_m.size() != p.t_tai_ns.size() || p.force_n.size() != p.t_tai_ns.size())
    throw H5Error("/telemetry/PEN: position_mm/force_n rows do not match time_tai_ns");
  for (double& x : p.extension_m) x *= 1e-3;  // ICD 0x030: mm
  return p;
}

std::string fmt(const char* f, double a, double b = 0, double c = 0, double d = 0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, f, a, b, c, d);
  return buf;
}

double seconds(std::int64_t t, std::int64_t origin) {
  return static_cast<double>(t - origin) * 1e-9;
}

// Everything the experiment products are computed from, and what is known of the spin.
struct ScienceContext {
  const geometry::Laboratory& lab;
  const ImageScienceInputs& images;
  const PenInputs& pen;
  const Inputs& spin_inputs;
  const reconstruct::SpinSolution* spin;  // null: no spin state (images-only pass)
};

void penetration_science(const ScienceContext& c, const products::Experiment& e,
                         products::ExperimentScience& out) {
  out.analysis = "penetration";
  out.method =
      "force against the plate's depth below the laser-measured surface; F = (g_eff / g_ref) (k x "
      "+ "
      "c x^2), x below the contact, fitted by least squares (Brzinski, Mayor & Durian 2013, PRL "
      "111:168002; quasi-static Katsuragi & Durian 2007, Nat. Phys. 3:420); docs/reconstruct.md 5";
  // The bed surface at the plate axis from each laser's profile nearest the experiment start.
  std::map<int, std::pair<std::int64_t, const reconstruct::SurfaceProfile*>> nearest;
  for (const auto& [t, p] : c.images.profiles) {
    auto it = nearest.find(p.laser);
    if (it == nearest.end() ||
        std::llabs(t - e.start_tai_ns) < std::llabs(it->second.first - e.start_tai_ns))
      nearest[p.laser] = {t, &p};
  }
  std::vector<reconstruct::SurfaceProfile> at_start;
  for (const auto& [l, tp] : nearest) at_start.push_back(*tp.second);
  const auto& axis = c.lab.penetrometer.axis_xy_B;
  const auto surface = reconstruct::surface_height_at(at_start, c.lab, axis.x(), axis.y());
  if (!surface) {
    out.status = "skipped: no laser profile covers the penetrometer axis";
    out.summary = "penetration: " + out.status;
    return;
  }
  reconstruct::PenetrometerSamples s;
  for (std::size_t i = 0; i < c.pen.t_tai_ns.size(); ++i) {
    const std::int64_t t = c.pen.t_tai_ns[i];
    if (t < e.start_tai_ns || t > e.stop_tai_ns) continue;
    out.time_tai_ns.push_back(t);
    s.t_s.push_back(seconds(t, e.start_tai_ns));
    s.extension_m.push_back(c.pen.extension_m[i]);
    s.force_n.push_back(c.pen.force_n[i]);
    if (c.spin) {
      double g = NAN;
      try {
        const auto st = c.spin->at(seconds(t, c.spin_inputs.t0_tai_ns));
        g = reconstruct::effective_acceleration(
                st, c.lab.penetrometer.plate_centre_B(c.pen.extension_m[i]))
                .a_B_mps2.norm();
      } catch (const std::out_of_range&) {
        // outside the spin solution's span: this sample has no g_eff and stays out of the fit
      }
      s.g_eff_mps2.push_back(g);
    }
  }
  if (s.t_s.empty()) {
    out.status = "skipped: no PEN samples in the experiment";
    out.summary = "penetration: " + out.status;
    return;
  }
  const auto r = reconstruct::analyse_penetration(c.lab.penetrometer, s, *surface);
  out.series.push_back(
      {"extension_m", "m", "rod extension from home (PEN position)", s.extension_m});
  out.series.push_back({"plate_z_m", "m", "plate face z, chamber frame B", r.plate_z_m});
  out.series.push_back({"depth_m", "m", "plate face below the laser-measured surface", r.depth_m});
  out.series.push_back({"force_n", "N", "penetrometer resisting force", r.force_n});
  out.series.push_back(
      {"model_force_n", "N", "fitted F = (g/g_ref)(k x + c x^2); NaN: no fit", r.model_force_n});
  if (!s.g_eff_mps2.empty())
    out.series.push_back({"g_eff_mps2", "m/s^2",
                          "effective gravity magnitude at the plate, from /reconstruct/spin",
                          s.g_eff_mps2});
  out.scalars = {{"surface_z_m", r.surface_z_m},
                 {"points_below_contact", static_cast<double>(r.points_below_contact)},
                 {"gravity_normalised", r.gravity_normalised ? 1.0 : 0.0},
                 {"g_ref_mps2", r.g_ref_mps2}};
  if (r.fitted) {
    out.scalars.insert(out.scalars.end(),
                       {{"resistance_gradient_n_m", r.resistance_gradient_n_m},
                        {"resistance_gradient_sigma_n_m", r.resistance_gradient_sigma_n_m},
                        {"quadratic_n_m2", r.quadratic_n_m2},
                        {"quadratic_sigma_n_m2", r.quadratic_sigma_n_m2},
                        {"contact_offset_m", r.contact_offset_m},
                        {"contact_offset_sigma_m", r.contact_offset_sigma_m},
                        {"mean_gradient_n_m", r.mean_gradient_n_m},
                        {"mean_gradient_sigma_n_m", r.mean_gradient_sigma_n_m},
                        {"rms_residual_n", r.rms_residual_n}});
  }
  if (!r.fitted)
    out.status = "partial: " + r.note;
  else if (!c.spin)
    out.status =
        "partial: no spin state (no IMU or ADCS samples): effective gravity not divided out of "
        "the fit";
  else
    out.status = r.note.empty() ? "ok" : "ok: " + r.note;
  out.summary =
      r.fitted ? fmt("penetration: dF/dd = %.4g +- %.2g N/m at the contact, quadratic %.3g N/m^2, "
                     "contact %.2f mm below the laser surface",
                     r.resistance_gradient_n_m, r.resistance_gradient_sigma_n_m, r.quadratic_n_m2,
                     r.contact_offset_m * 1e3) +
                     (c.spin ? "" : " (g_eff not divided out: no spin state)")
               : "penetration: " + r.note;
}

void bead_science(const ScienceContext& c, const products::Experiment& e,
                  products::ExperimentScience& out) {
  out.analysis = "bead_impact";
  out.method =
      "laser profiles before and after the BEAD event: measure_crater (rim crest to rim crest, "
      "depth from the pre-impact profile; Melosh 1989) and surface_change; a chord off the "
      "impact point is read as an axisymmetric paraboloid bowl; docs/reconstruct.md 5";
  const products::ExperimentCommand* bead = nullptr;
  for (const auto& cmd : e.commands)
    if (cmd.name == "BEAD") bead = &cmd;
  if (!bead) {
    out.status = "skipped: no BEAD event in the experiment";
    out.summary = "bead impact: " + out.status;
    return;
  }
  std::vector<reconstruct::TimedProfile> profiles;
  for (const auto& [t, p] : c.images.profiles)
    if (t >= e.start_tai_ns && t <= e.stop_tai_ns)
      profiles.push_back({seconds(t, e.start_tai_ns), p});
  // The bead flies along the muzzle axis (ICD 5: -Z) to the bed below it.
  const Eigen::Vector2d impact(c.lab.bead_muzzle.position_B.x(), c.lab.bead_muzzle.position_B.y());
  const auto r = reconstruct::analyse_bead_impact(profiles, seconds(bead->t_tai_ns, e.start_tai_ns),
                                                  impact, c.lab);
  out.scalars = {{"impact_x_m", impact.x()}, {"impact_y_m", impact.y()}};
  std::vector<double> cam, laser, offset, cd, cdia, crim, dia, dep, rim, noise, dz;
  for (const auto& sh : r.sheets) {
    cam.push_back(sh.camera);
    laser.push_back(sh.laser);
    offset.push_back(sh.sheet_offset_m);
    cd.push_back(sh.chord.depth_m);
    cdia.push_back(sh.chord.diameter_m);
    crim.push_back(sh.chord.rim_height_m);
    dia.push_back(sh.diameter_m);
    dep.push_back(sh.depth_m);
    rim.push_back(sh.rim_height_m);
    noise.push_back(sh.noise_rms_m);
    dz.push_back(sh.change.mean_dz_m);
  }
  auto per_sheet = [&](const char* n, const char* u, const char* d, std::vector<double> v) {
    products::ScienceSeries x{n, u, d, std::move(v)};
    x.on_time_scale = false;
    out.series.push_back(std::move(x));
  };
  per_sheet("sheet_camera", "1", "camera of each sheet's measure", cam);
  per_sheet("sheet_laser", "1", "laser sheet of each measure", laser);
  per_sheet("sheet_offset_m", "m", "distance of the impact point from the sheet", offset);
  per_sheet("chord_depth_m", "m", "depth on the sheet below the pre-impact profile", cd);
  per_sheet("chord_diameter_m", "m", "rim crest to rim crest on the sheet", cdia);
  per_sheet("chord_rim_height_m", "m", "mean rim crest above the pre-impact profile", crim);
  per_sheet("sheet_diameter_m", "m", "axisymmetric crater diameter from this sheet", dia);
  per_sheet("sheet_depth_m", "m", "axisymmetric crater depth from this sheet", dep);
  per_sheet("sheet_rim_height_m", "m", "rim height from this sheet", rim);
  per_sheet("sheet_noise_rms_m", "m", "after - before outside the crater, rms", noise);
  per_sheet("sheet_mean_dz_m", "m", "mean surface change inside the rim (surface_change)", dz);
  if (r.found) {
    out.scalars.insert(out.scalars.end(), {{"crater_diameter_m", r.diameter_m},
                                           {"crater_depth_m", r.depth_m},
                                           {"rim_height_m", r.rim_height_m}});
    out.status = "ok";
    out.summary = fmt("bead impact: crater diameter %.1f mm, depth %.2f mm, rim %.2f mm",
                      r.diameter_m * 1e3, r.depth_m * 1e3, r.rim_height_m * 1e3) +
                  " (" + std::to_string(r.sheets.size()) + " sheet" +
                  (r.sheets.size() == 1 ? "" : "s") + ")";
  } else {
    out.status = "skipped: no crater on a laser sheet: " + r.note;
    out.summary = "bead impact: no crater on a laser sheet";
  }
}

void settling_science(const ScienceContext& c, const products::Experiment& e,
                      products::ExperimentScience& out) {
  out.analysis = "settling";
  out.method =
      "fraction of track segments moving faster than a threshold (1 px between track points) and "
      "their mean image speed per time bin; settling time where the fraction falls below 0.1 for "
      "good, interpolated, binomial uncertainty; docs/reconstruct.md 5";
  std::vector<reconstruct::TimedTrack> tracks;
  for (const auto& tr : c.images.tracks) {
    reconstruct::TimedTrack t;
    for (std::size_t i = 0; i < tr.t_tai_ns.size(); ++i)
      if (tr.t_tai_ns[i] >= e.start_tai_ns && tr.t_tai_ns[i] <= e.stop_tai_ns)
        t.push_back({seconds(tr.t_tai_ns[i], e.start_tai_ns), tr.x_px[i], tr.y_px[i]});
    if (t.size() >= 2) tracks.push_back(std::move(t));
  }
  const reconstruct::SettlingDef def;
  const auto r =
      reconstruct::analyse_settling(tracks, 0.0, seconds(e.stop_tai_ns, e.start_tai_ns), def);
  for (double t : r.t_s)
    out.time_tai_ns.push_back(e.start_tai_ns + static_cast<std::int64_t>(std::llround(t * 1e9)));
  std::vector<double> segs(r.segments.begin(), r.segments.end());
  out.series = {{"fraction_moving", "1", "fraction of track segments moving", r.fraction_moving},
                {"fraction_moving_sigma", "1", "binomial 1 sigma", r.fraction_sigma},
                {"mean_speed_px_s", "px/s", "mean image-plane speed", r.mean_speed_px_s},
                {"mean_speed_sigma_px_s", "px/s", "1 sigma of the mean", r.mean_speed_sigma_px_s},
                {"segments", "1", "track segments in the bin", segs}};
  out.scalars = {{"tracks", static_cast<double>(tracks.size())},
                 {"speed_threshold_px_s", r.speed_threshold_px_s},
                 {"fraction_threshold", def.fraction_threshold},
                 {"bin_s", r.bin_s},
                 {"settled", r.settled ? 1.0 : 0.0},
                 {"settling_time_s", r.settled ? r.settling_time_s : NAN},
                 {"settling_time_sigma_s", r.settled ? r.settling_time_sigma_s : NAN}};
  if (r.t_s.empty()) {
    out.status = "skipped: " + r.note;
    out.summary = "settling: " + r.note;
  } else if (r.settled) {
    out.status = r.note.empty() ? "ok" : "ok: " + r.note;
    out.summary = fmt("settling: settled %.1f +- %.1f s after the start (moving fraction < %.2f)",
                      r.settling_time_s, r.settling_time_sigma_s, def.fraction_threshold);
  } else {
    out.status = "ok: " + r.note;
    out.summary =
        fmt("settling: not settled; moving fraction %.2f, mean speed %.2f px/s at the end",
            r.fraction_moving.back(), r.mean_speed_px_s.back());
  }
}

std::vector<products::ExperimentScience> experiment_science(
    const ScienceContext& c, const std::vector<products::Experiment>& experiments) {
  std::vector<products::ExperimentScience> out;
  std::set<std::uint32_t> seen;
  for (const auto& e : experiments) {
    // An id run twice in a pass: the first run's products (one group per id).
    if (!seen.insert(e.experiment_id).second) continue;
    products::ExperimentScience x;
    x.experiment_id = e.experiment_id;
    x.kind = e.kind;
    x.kind_name = products::experiment_kind_name(e.kind);
    x.start_tai_ns = e.start_tai_ns;
    x.stop_tai_ns = e.stop_tai_ns;
    switch (e.kind) {
      case 1:
        settling_science(c, e, x);
        break;
      case 2:
        penetration_science(c, e, x);
        break;
      case 5:
        bead_science(c, e, x);
        break;
      default:
        x.analysis = "none";
        x.status =
            std::string("skipped: no science product for ") + x.kind_name + " experiments yet";
        x.summary = x.status;
    }
    out.push_back(std::move(x));
  }
  return out;
}

}  // namespace

int cmd_reconstruct(int argc, char** argv) {
  std::string path, geometry_file;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      std::printf(
          "usage: aosat reconstruct PRODUCT.h5 [--geometry FILE]\n"
          "Reconstructs the spin state (MEKF + RTS smoother over both IMUs, ADCS and SPIN_CMD),\n"
          "grain tracks per camera, laser bed profiles and the science of each experiment\n"
          "(penetration, bead impact crater, settling) from a finished pass product, and writes\n"
          "them under /reconstruct in the same file (replacing an earlier run). A pass without\n"
          "IMU and ADCS samples gets tracks and profiles; what needs the spin state is skipped\n"
          "and marked so. --geometry: the laboratory (configs/geometry.toml form; default the\n"
          "nominal one of ICD 5). Layout: docs/reconstruct.md.\n");
      return kExitOk;
    }
    if (a == "--geometry") {
      if (i + 1 >= argc) return usage_error(kCmd, "--geometry needs a file");
      geometry_file = argv[++i];
      continue;
    }
    if (!a.empty() && a[0] == '-') return usage_error(kCmd, "unknown option " + a);
    if (!path.empty()) return usage_error(kCmd, "one product at a time");
    path = a;
  }
  if (path.empty()) return usage_error(kCmd, "missing PRODUCT.h5");
  geometry::Laboratory lab;
  try {
    lab = geometry_file.empty() ? geometry::nominal_laboratory()
                                : geometry::load_laboratory(geometry_file);
  } catch (const std::exception& e) {
    return failure(kCmd, e.what());
  }
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // errors are reported by us, with the path
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  if (f < 0)
    return failure(kCmd,
                   "cannot open '" + path +
                       "' for writing (missing, not HDF5, or left flagged by a killed ingest: "
                       "h5clear -s)");
  Inputs in;
  reconstruct::SpinSolution sol;
  ImageScienceInputs images;
  PenInputs pen;
  std::size_t tracks = 0, profiles = 0, bad = 0;
  try {
    if (exists(f, "/reconstruct") && H5Ldelete(f, "/reconstruct", H5P_DEFAULT) < 0)
      throw H5Error("cannot replace /reconstruct");
    const hid_t root = make_group(f, "/reconstruct");
    H5LTset_attribute_string(root, ".", "software", "aosat reconstruct (aosat_reconstruct)");
    in = read_spin_inputs(f);
    if (in.any) {
      sol = reconstruct::smooth_spin(lab, in.imu[0], in.imu[1], in.adcs, in.commands);
      write_spin(root, in, sol);
      H5LTset_attribute_string(root, ".", "spin_state", "smoothed: /reconstruct/spin");
    } else {
      H5LTset_attribute_string(
          root, ".", "spin_state",
          "skipped: no IMU or ADCS samples in /telemetry; not computed: /reconstruct/spin, the "
          "floor acceleration, the effective gravity of the penetration fit");
    }
    reconstruct_images(f, root, lab, tracks, profiles, bad, images);
    pen = read_pen(f);
    H5Gclose(root);
  } catch (const std::exception& e) {
    H5Fclose(f);
    return failure(kCmd, path + ": " + e.what());
  }
  H5Fclose(f);
  if (in.any)
    std::printf(
        "aosat reconstruct: %s: spin states=%zu (IMU samples %zu+%zu, ADCS %zu, SPIN_CMD %zu), "
        "grain tracks=%zu, laser profiles=%zu, images skipped=%zu\n",
        path.c_str(), sol.states.size(), in.imu[0].size(), in.imu[1].size(), in.adcs.size(),
        in.commands.size(), tracks, profiles, bad);
  else
    std::printf(
        "aosat reconstruct: %s: spin state SKIPPED (no IMU or ADCS samples: /reconstruct/spin "
        "and the effective gravity not computed), grain tracks=%zu, laser profiles=%zu, images "
        "skipped=%zu\n",
        path.c_str(), tracks, profiles, bad);
  try {
    const ScienceContext ctx{lab, images, pen, in, in.any ? &sol : nullptr};
    const auto science = experiment_science(ctx, products::read_experiments(path));
    products::write_experiment_science(path, science);
    for (const auto& x : science)
      std::printf("aosat reconstruct: experiment %u (%s): %s\n", x.experiment_id,
                  x.kind_name.c_str(), x.summary.c_str());
  } catch (const std::exception& e) {
    return failure(kCmd, path + ": experiment products: " + e.what());
  }
  return kExitOk;
}

}  // namespace aosat::cli
