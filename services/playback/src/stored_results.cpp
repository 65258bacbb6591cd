#include "stored_results.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>

namespace aosat::playback {

BedSample bed_sample(const products::ProfilePoints& p) {
  BedSample b;
  b.laser = static_cast<std::uint8_t>(p.laser);
  b.t_tai_ns = p.time_tai_ns;
  b.image_no = p.image_no;
  // (s, z) along the sheet: laser 1 in x = 0 runs along y, laser 2 in y = 0 along x.
  std::vector<std::pair<double, double>> sz;
  for (std::size_t i = 0; i + 2 < p.points_B_m.size(); i += 3) {
    const double s = p.laser == 1 ? p.points_B_m[i + 1] : p.points_B_m[i];
    const double z = p.points_B_m[i + 2];
    if (std::isfinite(s) && std::isfinite(z)) sz.emplace_back(s, z);
  }
  std::sort(sz.begin(), sz.end());
  if (sz.empty()) return b;
  const std::size_t n = sz.size();
  b.s0_m = static_cast<float>(sz.front().first);
  const double ds = n > 1 ? (sz.back().first - sz.front().first) / static_cast<double>(n - 1) : 0.0;
  b.ds_m = static_cast<float>(ds);
  std::size_t k = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double s = i + 1 == n ? sz.back().first : sz.front().first + ds * static_cast<double>(i);
    while (k + 2 < n && sz[k + 1].first < s) ++k;
    const auto& a = sz[k];
    const auto& c = sz[std::min(k + 1, n - 1)];
    const double w =
        c.first > a.first ? std::clamp((s - a.first) / (c.first - a.first), 0.0, 1.0) : 0.0;
    b.height_m.push_back(static_cast<float>(a.second + w * (c.second - a.second)));
  }
  return b;
}

StoredResults read_stored_results(const std::filesystem::path& product) {
  StoredResults r;
  r.reconstruct = products::read_reconstruct(product);
  if (r.reconstruct) {
    if (r.reconstruct->spin)
      for (std::size_t i = 0; i < r.reconstruct->spin->time_tai_ns.size(); ++i)
        r.events.push_back({r.reconstruct->spin->time_tai_ns[i], ResultKind::kSpin, i});
    for (const auto& cam : r.reconstruct->cameras) {
      for (const auto& p : cam.profiles) {
        r.events.push_back({p.time_tai_ns, ResultKind::kBed, r.beds.size()});
        r.beds.push_back(bed_sample(p));
      }
      // One GrainTrack per track id (rows grouped, in row order), due at its last point: the
      // track is complete then.
      std::map<std::uint32_t, std::vector<aosat_topics_TrackPoint>> by_id;
      for (std::size_t i = 0; i < cam.track_id.size(); ++i) {
        aosat_topics_TrackPoint tp{};
        tp.t_tai_ns = cam.track_time_tai_ns[i];
        for (int k = 0; k < 3; ++k) tp.r_B_m[k] = static_cast<float>(cam.track_r_B[3 * i + k]);
        tp.u_px = static_cast<float>(cam.track_pixel[2 * i]);
        tp.v_px = static_cast<float>(cam.track_pixel[2 * i + 1]);
        by_id[static_cast<std::uint32_t>(cam.track_id[i])].push_back(tp);
      }
      for (auto& [id, points] : by_id) {
        std::int64_t last = points.front().t_tai_ns;
        for (const auto& tp : points) last = std::max(last, tp.t_tai_ns);
        r.events.push_back({last, ResultKind::kTrack, r.tracks.size()});
        r.tracks.push_back({static_cast<std::uint8_t>(cam.camera), id, std::move(points)});
      }
    }
  }
  for (const auto& summary : products::list_twin_runs(product)) {
    const products::TwinRun run =
        products::read_twin_run(product, summary.experiment_id, summary.run_name);
    TwinRunEnd end;
    end.experiment_id = run.experiment_id;
    end.run_name = run.run_name;
    end.preset = run.preset;
    end.wall_time_s = run.wall_time_s;
    std::int64_t last_t = run.stop_tai_ns;
    std::ostringstream message;
    // As aosat-twind publishes a replay (services/twind/twin_daemon.cpp): one sample per time
    // and channel where both values exist, sigma = observed noise and ensemble scatter in
    // quadrature.
    for (const auto& s : run.series) {
      for (std::size_t i = 0; i < s.t_tai_ns.size(); ++i)
        for (std::size_t ch = 0; ch < s.channels; ++ch) {
          const std::size_t j = i * s.channels + ch;
          if (j >= s.observed.size() || j >= s.twin.size()) continue;
          ObservableSample o;
          o.name = s.channels > 1 ? s.name + "[" +
                                        (ch < s.channel_names.size() ? s.channel_names[ch]
                                                                     : std::to_string(ch)) +
                                        "]"
                                  : s.name;
          o.t_tai_ns = s.t_tai_ns[i];
          o.observed = s.observed[j];
          o.twin = s.twin[j];
          const double so = j < s.observed_sigma.size() ? s.observed_sigma[j] : 0.0;
          const double sc = j < s.twin_scatter.size() ? s.twin_scatter[j] : 0.0;
          o.sigma = std::sqrt(so * so + sc * sc);
          o.unit = s.unit;
          last_t = std::max(last_t, o.t_tai_ns);
          r.events.push_back({o.t_tai_ns, ResultKind::kObservable, r.observables.size()});
          r.observables.push_back(std::move(o));
          ++end.observables;
        }
      const auto res = products::summarise(s);
      if (&s == &run.series.front()) {
        end.chi2_per_dof = res.chi2_per_dof;
        end.rms_residual = res.rms_residual;
      }
      message << (message.tellp() > 0 ? "; " : "") << res.name << " rms " << res.rms_residual << " "
              << res.unit << " chi2/dof " << res.chi2_per_dof << " (" << res.points << " points)";
    }
    end.message = message.str();
    r.events.push_back({last_t, ResultKind::kTwinRunEnd, r.twin_runs.size()});
    r.twin_runs.push_back(std::move(end));
  }
  if (products::has_anomalies(product)) {
    r.anomalies = products::read_anomalies(product);
    // Due when over (as aosat-checkd publishes a live one): at its last violating sample.
    for (std::size_t i = 0; i < r.anomalies.size(); ++i)
      r.events.push_back({r.anomalies[i].stop_tai_ns, ResultKind::kAnomaly, i});
  }
  std::stable_sort(
      r.events.begin(), r.events.end(),
      [](const ResultEvent& a, const ResultEvent& b) { return a.t_tai_ns < b.t_tai_ns; });
  return r;
}

}  // namespace aosat::playback
