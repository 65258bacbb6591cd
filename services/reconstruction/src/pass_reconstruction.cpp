#include "aosat/reconstruction/pass_reconstruction.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <numeric>
#include <set>
#include <stdexcept>
#include <tuple>
#include <variant>

#include "aosat/ingest/telemetry_decoder.hpp"
#include "aosat/products/pass_product.hpp"
#include "aosat/products/pass_reader.hpp"
#include "aosat/reconstruct/experiment_science.hpp"
#include "aosat/reconstruct/grains.hpp"
#include "aosat/reconstruct/laser_profile.hpp"
#include "aosat/reconstruct/spin_smoother.hpp"
#include "aosat/reconstruct/stereo.hpp"
#include "aosat/reconstruct/tracks3d.hpp"

namespace aosat::reconstruction {

namespace {

// Physical values of one field of a stream's samples (raw x the dictionary's scale), flattened:
// count values per sample. A stream without the field is an error naming both.
std::vector<double> field(const ingest::StreamDef& def, const std::vector<ingest::Sample>& rows,
                          const std::string& name, std::size_t count) {
  std::size_t offset = 0;
  const ingest::FieldDef* f = nullptr;
  for (const auto& fd : def.fields) {
    if (fd.name == name) {
      f = &fd;
      break;
    }
    offset += fd.count;
  }
  if (!f || f->count != count)
    throw std::invalid_argument(def.name + ": no field '" + name + "' of " + std::to_string(count) +
                                " values");
  std::vector<double> out;
  out.reserve(rows.size() * count);
  for (const auto& s : rows) {
    if (s.values.size() < offset + count)
      throw std::invalid_argument(def.name + ": a sample has too few values for '" + name + "'");
    for (std::size_t k = 0; k < count; ++k) {
      const double raw =
          std::visit([](auto v) { return static_cast<double>(v); }, s.values[offset + k]);
      out.push_back(raw * f->scale);
    }
  }
  return out;
}

std::vector<std::int64_t> times(const std::vector<ingest::Sample>& rows) {
  std::vector<std::int64_t> t;
  t.reserve(rows.size());
  for (const auto& s : rows) t.push_back(s.t_tai_ns);
  return t;
}

struct Inputs {
  bool any = false;            // IMU or ADCS samples exist (else the spin state is skipped)
  std::int64_t t0_tai_ns = 0;  // time origin of the solver (first IMU/ADCS sample)
  std::vector<reconstruct::ImuSample> imu[2];
  std::vector<reconstruct::AdcsSample> adcs;
  std::vector<reconstruct::SpinCommand> commands;
};

Inputs spin_inputs(const PassData& d) {
  Inputs in;
  std::int64_t t0 = INT64_MAX;
  for (const char* s : {"IMU_A", "IMU_B", "ADCS"})
    if (const auto* rows = d.find(s); rows && !rows->empty())
      t0 = std::min(t0, rows->front().t_tai_ns);
  if (t0 == INT64_MAX) return in;  // images only: nothing for the smoother
  in.any = true;
  in.t0_tai_ns = t0;
  auto ts = [&](std::int64_t t) { return static_cast<double>(t - t0) * 1e-9; };
  for (int i = 0; i < 2; ++i) {
    const ingest::StreamDef* def = nullptr;
    const auto* rows = d.find(i == 0 ? "IMU_A" : "IMU_B", &def);
    if (!rows) continue;
    const auto t = times(*rows);
    const auto gy = field(*def, *rows, "gyro", 3), ac = field(*def, *rows, "accel", 3);
    for (std::size_t k = 0; k < t.size(); ++k)
      in.imu[i].push_back({ts(t[k]),
                           {gy[3 * k], gy[3 * k + 1], gy[3 * k + 2]},
                           {ac[3 * k], ac[3 * k + 1], ac[3 * k + 2]}});
  }
  const ingest::StreamDef* def = nullptr;
  if (const auto* rows = d.find("ADCS", &def)) {
    const auto t = times(*rows);
    const auto q = field(*def, *rows, "q", 4), r = field(*def, *rows, "rate", 3);
    const auto st = field(*def, *rows, "status", 1);
    for (std::size_t k = 0; k < t.size(); ++k) {
      reconstruct::AdcsSample a;
      a.t_s = ts(t[k]);
      a.q_NB = Eigen::Quaterniond(q[4 * k + 3], q[4 * k], q[4 * k + 1], q[4 * k + 2]);  // x y z w
      a.rate_B_radps = {r[3 * k], r[3 * k + 1], r[3 * k + 2]};
      a.star_tracker_valid = (static_cast<int>(st[k]) & 1) != 0;
      in.adcs.push_back(a);
    }
  }
  if (const auto* rows = d.find("EVENT_SPIN_CMD", &def)) {
    const auto t = times(*rows);
    const auto rpm = field(*def, *rows, "target_rpm", 1);
    for (std::size_t k = 0; k < t.size(); ++k) in.commands.push_back({ts(t[k]), rpm[k]});
  }
  return in;
}

products::SpinTable spin_table(const Inputs& in, const reconstruct::SpinSolution& sol) {
  products::SpinTable s;
  const Eigen::Vector3d floor_B(0, 0, -0.16);  // ICD 5: chamber floor centre
  for (const auto& st : sol.states) {
    s.time_tai_ns.push_back(in.t0_tai_ns + static_cast<std::int64_t>(std::llround(st.t_s * 1e9)));
    for (int k = 0; k < 3; ++k) {
      s.omega_BN_B.push_back(st.omega_B_radps[k]);
      s.omega_BN_B_sigma.push_back(st.sigma(1)[k]);
      s.omega_dot_BN_B.push_back(st.omega_dot_B_radps2[k]);
      s.omega_dot_BN_B_sigma.push_back(st.sigma(2)[k]);
      s.attitude_sigma.push_back(st.sigma(0)[k]);
      for (int i = 0; i < 2; ++i) {
        s.gyro_bias[i].push_back(st.gyro_bias_radps[i][k]);
        s.gyro_bias_sigma[i].push_back(st.sigma(3 + i)[k]);
      }
    }
    for (int k = 0; k < 4; ++k) s.q_BN.push_back(st.q_NB.coeffs()[k]);  // Eigen coeffs: x y z w
    const auto e = reconstruct::effective_acceleration(st, floor_B);
    for (int k = 0; k < 3; ++k) s.floor_acceleration_B.push_back(e.a_B_mps2[k]);
    s.floor_acceleration_sigma.push_back(e.norm_sigma());
  }
  s.model =
      "multiplicative EKF + RTS smoother (Lefferts, Markley & Shuster 1982; Rauch, Tung & "
      "Striebel 1965); docs/reconstruct.md";
  s.sample_counts = {sol.stats.imu_samples_used[0],
                     sol.stats.imu_samples_used[1],
                     sol.stats.imu_samples_rejected[0],
                     sol.stats.imu_samples_rejected[1],
                     sol.stats.adcs_used,
                     sol.stats.adcs_rejected};
  return s;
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
  // LED detections of the stereo pair's cameras (ICD 5: cameras 0 and 2 at right angles) by
  // image time, for the 3D tracks.
  std::map<std::int64_t, std::vector<reconstruct::Detection>> stereo_detections[2];
  // Laser-lit track points: grains placed in 3D by a sheet, with the diameter their image radius
  // implies at that depth.
  struct SheetPoint {
    std::int64_t t_tai_ns = 0;
    double z_m = 0.0, diameter_m = 0.0;
  };
  std::vector<SheetPoint> sheet_points;
  // The 3D tracks of the stereo pair (empty without simultaneous images), their time origin.
  std::vector<reconstruct::Track3d> tracks3d;
  std::int64_t tracks3d_origin_tai_ns = 0;
};

constexpr int kStereoCameras[2] = {0, 2};
// Images of the two cameras within this of each other count as one stereo pair (one trigger).
constexpr std::int64_t kStereoPairToleranceNs = 1'000'000;

void reconstruct_images(const PassData& d, const geometry::Laboratory& lab, Reconstruction& out,
                        ImageScienceInputs& science) {
  for (int cam = 0; cam < products::kCameraCount; ++cam) {
    reconstruct::Tracker tracker;
    std::map<int, std::int64_t> frame_time;
    std::vector<int> lit[3];
    products::CameraTables ct;
    ct.camera = cam;
    int frame = 0;
    for (const ingest::DecodedImage& img : d.images) {
      if (img.camera != cam) continue;
      const auto dec = reconstruct::decode_image(img.encoding, img.width, img.height, img.bytes);
      if (!dec.ok()) {
        out.warnings.push_back("camera " + std::to_string(cam) + " image " +
                               std::to_string(img.image_no) + ": " + dec.error);
        ++out.counts.images_skipped;
        continue;
      }
      const int illum = img.illumination;
      if (illum & 1) {  // LED: grains
        frame_time[frame] = img.t_tai_ns;
        for (int l = 1; l <= 2; ++l)
          if (illum & (1 << l)) lit[l].push_back(frame);
        auto det = reconstruct::detect_grains(dec.image);
        for (int k = 0; k < 2; ++k)
          if (cam == kStereoCameras[k]) science.stereo_detections[k][img.t_tai_ns] = det;
        tracker.push(frame++, std::move(det));
      } else {
        for (int l = 1; l <= 2; ++l) {
          if (!(illum & (1 << l))) continue;
          try {
            const auto prof =
                reconstruct::triangulate_profile(reconstruct::extract_laser_line(dec.image),
                                                 lab.camera(cam), lab.laser(l), lab.chamber);
            if (prof.empty()) continue;
            const auto h = reconstruct::bed_height(prof, -0.1, 0.1);
            products::ProfilePoints pts{img.image_no, l, img.t_tai_ns, {}};
            for (std::size_t i = 0; i < prof.s_m.size(); ++i)
              for (int c = 0; c < 3; ++c) pts.points_B_m.push_back(prof.points_B[i][c]);
            ct.profiles.push_back(std::move(pts));
            ct.bed_time_tai_ns.push_back(img.t_tai_ns);
            ct.bed_height_z_B.push_back(h.value_or(NAN));
            ct.bed_laser.push_back(l);
            ct.bed_image_no.push_back(img.image_no);
            science.profiles.emplace_back(img.t_tai_ns, prof);
            ++out.counts.profiles;
          } catch (const std::invalid_argument&) {
            // This camera lies in that sheet's plane (ICD 5 geometry): no triangulation possible.
          }
        }
      }
    }
    auto tracks = tracker.finish();
    for (int l = 1; l <= 2; ++l)
      reconstruct::lift_to_sheet(tracks, lab.camera(cam), lab.laser(l), lit[l]);
    for (const auto& tr : tracks) {
      ImageScienceInputs::Track st;
      st.camera = cam;
      for (const auto& p : tr.points) {
        st.t_tai_ns.push_back(frame_time[p.frame]);
        st.x_px.push_back(p.x_px);
        st.y_px.push_back(p.y_px);
        ct.track_time_tai_ns.push_back(frame_time[p.frame]);
        ct.track_id.push_back(tr.id);
        ct.track_pixel.push_back(p.x_px);
        ct.track_pixel.push_back(p.y_px);
        ct.track_radius.push_back(p.radius_px);
        for (int c = 0; c < 3; ++c) ct.track_r_B.push_back(p.r_B_m ? (*p.r_B_m)[c] : NAN);
        if (p.r_B_m) {
          const double depth = lab.camera(cam).to_camera(*p.r_B_m).z();
          if (depth > 0)
            science.sheet_points.push_back({frame_time[p.frame], (*p.r_B_m).z(),
                                            2.0 * p.radius_px * depth / lab.camera(cam).fx_px});
        }
      }
      science.tracks.push_back(std::move(st));
    }
    out.counts.tracks += tracks.size();
    out.tables.cameras.push_back(std::move(ct));
  }
}

struct PenInputs {
  std::vector<std::int64_t> t_tai_ns;
  std::vector<double> extension_m, force_n;
};

PenInputs pen_inputs(const PassData& d) {
  PenInputs p;
  const ingest::StreamDef* def = nullptr;
  const auto* rows = d.find("PEN", &def);
  if (!rows) return p;
  p.t_tai_ns = times(*rows);
  p.extension_m = field(*def, *rows, "position_mm", 1);
  p.force_n = field(*def, *rows, "force_n", 1);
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

// The stereo pairs (camera 0 and camera 2 LED images taken together) matched, triangulated and
// linked into 3D tracks (stereo.hpp, tracks3d.hpp): /reconstruct/tracks3d.
void reconstruct_tracks3d(const geometry::Laboratory& lab, ImageScienceInputs& science,
                          Reconstruction& out) {
  const auto& a = science.stereo_detections[0];
  const auto& b = science.stereo_detections[1];
  std::vector<reconstruct::StereoFrame> frames;
  std::vector<std::int64_t> frame_t;
  for (const auto& [t, det_a] : a) {
    auto it = b.lower_bound(t - kStereoPairToleranceNs);
    if (it == b.end() || it->first > t + kStereoPairToleranceNs) continue;
    if (frames.empty()) science.tracks3d_origin_tai_ns = t;
    frames.push_back({seconds(t, science.tracks3d_origin_tai_ns),
                      reconstruct::match_stereo(lab.camera(kStereoCameras[0]), det_a,
                                                lab.camera(kStereoCameras[1]), it->second)});
    frame_t.push_back(t);
  }
  if (frames.empty()) return;
  science.tracks3d = reconstruct::link_tracks_3d(frames);
  products::Tracks3dTable tab;
  tab.camera_a = kStereoCameras[0];
  tab.camera_b = kStereoCameras[1];
  tab.method =
      "epipolar matching and DLT triangulation of simultaneous LED images with first-order "
      "covariance (Hartley & Zisserman 2004), frame-to-frame LAP linking on the Mahalanobis "
      "distance to a constant-velocity prediction (Jaqaman et al. 2008), generalised least-squares "
      "velocity; docs/reconstruct.md";
  for (const auto& tr : science.tracks3d) {
    for (const auto& p : tr.points) {
      tab.time_tai_ns.push_back(frame_t[p.frame]);
      tab.track_id.push_back(tr.id);
      for (int i = 0; i < 3; ++i) tab.r_B.push_back(p.r_B_m[i]);
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) tab.cov_B.push_back(p.cov_B_m2(i, j));
      tab.diameter.push_back(p.diameter_m);
    }
    tab.velocity_track_id.push_back(tr.id);
    for (int i = 0; i < 3; ++i) tab.velocity_B.push_back(tr.has_velocity ? tr.v_B_m_s[i] : NAN);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        tab.velocity_cov_B.push_back(tr.has_velocity ? tr.v_cov_m2_s2(i, j) : NAN);
  }
  out.counts.tracks3d = science.tracks3d.size();
  out.tables.tracks3d = std::move(tab);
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

void segregation_science(const ScienceContext& c, const products::Experiment& e,
                         products::ExperimentScience& out) {
  out.analysis = "segregation";
  out.method =
      "mean height z_B by size class against time of the grains placed in 3D by the stereo pair "
      "or a laser sheet (their size from the detections), standard error of each mean; class "
      "rise rates from the 3D tracks' velocity fits; trend = rate of the largest class minus the "
      "smallest (> 0: large grains rise, the Brazil-nut sign, Rosato et al. 1987, Knight et al. "
      "1993); docs/reconstruct.md 5";
  const auto& im = c.images;
  std::vector<reconstruct::SizedGrainPoint> pts;
  std::set<std::int64_t> stereo_times;
  for (const auto& tr : im.tracks3d)
    for (const auto& p : tr.points) {
      const std::int64_t t =
          im.tracks3d_origin_tai_ns + static_cast<std::int64_t>(std::llround(p.t_s * 1e9));
      stereo_times.insert(t);
      pts.push_back({seconds(t, e.start_tai_ns), p.r_B_m.z(), p.diameter_m});
    }
  std::size_t sheet = 0;
  for (const auto& p : im.sheet_points)  // a sheet's points where no stereo pair placed them
    if (!stereo_times.count(p.t_tai_ns)) {
      pts.push_back({seconds(p.t_tai_ns, e.start_tai_ns), p.z_m, p.diameter_m});
      ++sheet;
    }
  const double span = seconds(e.stop_tai_ns, e.start_tai_ns);
  const reconstruct::SegregationDef def;
  auto r = reconstruct::analyse_segregation(pts, 0.0, span, def);
  // The tracks on the experiment's clock.
  std::vector<reconstruct::Track3d> tracks = im.tracks3d;
  const double shift = seconds(im.tracks3d_origin_tai_ns, e.start_tai_ns);
  for (auto& t : tracks)
    for (auto& p : t.points) p.t_s += shift;
  reconstruct::add_track_rates(r, tracks, 0.0, span);
  for (double t : r.t_s)
    out.time_tai_ns.push_back(e.start_tai_ns + static_cast<std::int64_t>(std::llround(t * 1e9)));
  std::vector<double> counts(r.count.begin(), r.count.end());
  std::vector<double> track_counts(r.track_class_tracks.begin(), r.track_class_tracks.end());
  out.series = {
      {"mean_height_m", "m", "mean z_B of the grains of each size class (columns)", r.mean_height_m,
       r.classes},
      {"mean_height_sigma_m", "m", "standard error of mean_height_m", r.mean_height_sigma_m,
       r.classes},
      {"grains", "1", "grain positions in each (time bin, size class)", counts, r.classes},
      {"height_difference_m", "m", "largest class mean height minus the smallest's",
       r.height_difference_m},
      {"height_difference_sigma_m", "m", "1 sigma", r.height_difference_sigma_m},
      {"class_edges_m", "m", "size class edges (classes = edges - 1)", r.class_edges_m, 1, false},
      {"class_rate_m_s", "m/s", "rate of each class's mean height (weighted line fit)",
       r.class_rate_m_s, 1, false},
      {"class_rate_sigma_m_s", "m/s", "1 sigma", r.class_rate_sigma_m_s, 1, false},
      {"track_class_rate_m_s", "m/s", "mean vertical velocity of each class's 3D tracks",
       r.track_class_rate_m_s, 1, false},
      {"track_class_rate_sigma_m_s", "m/s", "standard error", r.track_class_rate_sigma_m_s, 1,
       false},
      {"track_class_tracks", "1", "3D tracks in each class", track_counts, 1, false}};
  out.scalars = {{"grain_positions", static_cast<double>(pts.size())},
                 {"sheet_positions", static_cast<double>(sheet)},
                 {"bin_s", r.bin_s},
                 {"trend_m_s", r.fitted ? r.trend_m_s : NAN},
                 {"trend_sigma_m_s", r.fitted ? r.trend_sigma_m_s : NAN},
                 {"track_trend_m_s", r.track_fitted ? r.track_trend_m_s : NAN},
                 {"track_trend_sigma_m_s", r.track_fitted ? r.track_trend_sigma_m_s : NAN}};
  if (pts.empty()) {
    out.status =
        "skipped: no grain placed in 3D (no simultaneous camera 0 and 2 LED images, "
        "no laser-lit grain) during the experiment";
    out.summary = "segregation: " + out.status.substr(9);
  } else if (!r.fitted && !r.track_fitted) {
    out.status = "partial: " + r.note;
    out.summary = "segregation: mean heights only; " + r.note;
  } else {
    out.status = r.fitted && r.track_fitted ? "ok" : "partial: " + r.note;
    out.summary =
        fmt("segregation: large minus small rise %.2f +- %.2f mm/s (3D tracks), mean "
            "height trend in view %.2f +- %.2f mm/s",
            r.track_fitted ? r.track_trend_m_s * 1e3 : NAN,
            r.track_fitted ? r.track_trend_sigma_m_s * 1e3 : NAN,
            r.fitted ? r.trend_m_s * 1e3 : NAN, r.fitted ? r.trend_sigma_m_s * 1e3 : NAN);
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
      case 3:
        segregation_science(c, e, x);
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

const std::vector<ingest::Sample>* PassData::find(const std::string& stream,
                                                  const ingest::StreamDef** def) const {
  for (std::size_t i = 0; i < streams.size() && i < samples.size(); ++i)
    if (streams[i].name == stream) {
      if (def) *def = &streams[i];
      return &samples[i];
    }
  return nullptr;
}

PassData read_pass(const std::filesystem::path& product) {
  const auto dictionary = ingest::TelemetryDictionary::embedded_default();
  const products::PassReader reader(product, dictionary.streams());
  PassData d;
  d.streams = reader.streams();
  for (std::size_t i = 0; i < d.streams.size(); ++i) d.samples.push_back(reader.samples(i));
  d.images = reader.images();
  d.experiments = products::read_experiments(product);
  return d;
}

void sort_like_product(PassData& d) {
  for (auto& rows : d.samples)
    std::stable_sort(rows.begin(), rows.end(),
                     [](const auto& a, const auto& b) { return a.t_tai_ns < b.t_tai_ns; });
  std::stable_sort(d.images.begin(), d.images.end(), [](const auto& a, const auto& b) {
    return std::tie(a.camera, a.t_tai_ns) < std::tie(b.camera, b.t_tai_ns);
  });
}

std::string Reconstruction::summary_line() const {
  char buf[512];
  if (spin_smoothed)
    std::snprintf(buf, sizeof buf,
                  "spin states=%zu (IMU samples %zu+%zu, ADCS %zu, SPIN_CMD %zu), grain "
                  "tracks=%zu, laser profiles=%zu, images skipped=%zu",
                  counts.spin_states, counts.imu_samples[0], counts.imu_samples[1],
                  counts.adcs_samples, counts.spin_commands, counts.tracks, counts.profiles,
                  counts.images_skipped);
  else
    std::snprintf(buf, sizeof buf,
                  "spin state SKIPPED (no IMU or ADCS samples: /reconstruct/spin and the "
                  "effective gravity not computed), grain tracks=%zu, laser profiles=%zu, images "
                  "skipped=%zu",
                  counts.tracks, counts.profiles, counts.images_skipped);
  return buf;
}

Reconstruction reconstruct_pass(const PassData& data, const geometry::Laboratory& lab,
                                const std::string& software) {
  Reconstruction r;
  r.tables.software = software;
  const Inputs in = spin_inputs(data);
  reconstruct::SpinSolution sol;
  if (in.any) {
    sol = reconstruct::smooth_spin(lab, in.imu[0], in.imu[1], in.adcs, in.commands);
    r.tables.spin = spin_table(in, sol);
    r.tables.spin_state = "smoothed: /reconstruct/spin";
    r.spin_smoothed = true;
    r.counts.spin_states = sol.states.size();
    r.counts.imu_samples[0] = in.imu[0].size();
    r.counts.imu_samples[1] = in.imu[1].size();
    r.counts.adcs_samples = in.adcs.size();
    r.counts.spin_commands = in.commands.size();
  } else {
    r.tables.spin_state =
        "skipped: no IMU or ADCS samples in /telemetry; not computed: /reconstruct/spin, the "
        "floor acceleration, the effective gravity of the penetration fit";
  }
  ImageScienceInputs images;
  reconstruct_images(data, lab, r, images);
  reconstruct_tracks3d(lab, images, r);
  const PenInputs pen = pen_inputs(data);
  const ScienceContext ctx{lab, images, pen, in, in.any ? &sol : nullptr};
  r.science = experiment_science(ctx, data.experiments);
  return r;
}

void write_reconstruction(const std::filesystem::path& product, const Reconstruction& r) {
  products::write_reconstruct(product, r.tables);
  products::write_experiment_science(product, r.science);
}

}  // namespace aosat::reconstruction
