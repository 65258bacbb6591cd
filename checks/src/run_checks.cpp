// Evaluation of the check rules on a finished pass product (checks.hpp). Every table comes from
// products/ typed reads (pass_tables.hpp, twin_match.hpp); nothing here knows HDF5.
//
// One anomaly per run of consecutive violating samples (rows next to each other in the
// TAI-sorted stream), so an excursion of 40 samples is one anomaly with its TAI range, its worst
// value and the limit that value broke.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <set>

#include "aosat/checks/checks.hpp"
#include "aosat/checks/field_monitor.hpp"
#include "aosat/products/pass_product.hpp"
#include "aosat/products/pass_tables.hpp"
#include "aosat/products/twin_match.hpp"
#include "rule_parts.hpp"

namespace aosat::checks {

namespace {

using products::Anomaly;

constexpr double kRpmToRadS = 2.0 * M_PI / 60.0;

using detail::Merger;
using detail::num;
using detail::proto;

std::string group_of(const std::filesystem::path& h5, const std::string& stream) {
  for (const char* top : {"/telemetry/", "/events/"}) {
    const std::string g = top + stream;
    if (products::has_group(h5, g)) return g;
  }
  return "";
}

struct Context {
  const std::filesystem::path& h5;
  const CheckConfig& config;
  CheckReport& report;
  products::ProductSummary summary;
  std::vector<Anomaly>& out() { return report.anomalies; }
  void skip(const std::string& rule, const std::string& why) {
    report.skipped.push_back(rule + ": " + why);
  }
};

// ---- Per-field rules -------------------------------------------------------------------------

void check_field(Context& cx, const FieldRule& r) {
  const std::string group = group_of(cx.h5, r.stream);
  if (group.empty())
    throw CheckError(r.where + ": rule '" + r.name + "': the product " + cx.h5.string() +
                     " has no stream '" + r.stream + "'");
  const auto names = products::dataset_names(cx.h5, group);
  if (std::find(names.begin(), names.end(), r.field) == names.end())
    throw CheckError(r.where + ": rule '" + r.name + "': stream '" + r.stream + "' of " +
                     cx.h5.string() + " has no field '" + r.field + "'");
  const auto table = products::read_table(cx.h5, group, {r.field});
  const auto& col = table.column(r.field);
  cx.report.evaluated.push_back(r.name);
  if (table.rows() == 0) {
    cx.skip(r.name, "stream " + r.stream + " has no samples");
    return;
  }
  // The same incremental evaluation as the live daemon (field_monitor.hpp), fed every row.
  FieldMonitor monitor(r, col.width, col.units);
  for (std::size_t i = 0; i < table.rows(); ++i)
    monitor.add(table.t_tai_ns[i], &col.values[i * col.width]);
  monitor.finish();
  for (auto& a : monitor.take()) cx.out().push_back(std::move(a));
}

// ---- Rows the product flagged outside the dictionary's range ----------------------------------

void check_dictionary_range(Context& cx) {
  const auto& p = cx.config.pass;
  const std::string rule = "dictionary_range";
  if (!p.dictionary_range_enabled) return cx.skip(rule, "disabled in the config");
  cx.report.evaluated.push_back(rule);
  for (const char* top : {"/telemetry", "/events"}) {
    std::vector<std::string> streams;
    for (const auto& s : cx.summary.streams)
      if (s.group.rfind(std::string(top) + "/", 0) == 0) streams.push_back(s.group);
    for (const auto& group : streams) {
      const auto names = products::dataset_names(cx.h5, group);
      if (std::find(names.begin(), names.end(), "out_of_range") == names.end()) {
        cx.skip(rule, group + " has no out_of_range column (written before issue 20)");
        continue;
      }
      const auto flags = products::read_table(cx.h5, group, {"out_of_range"});
      bool any = false;
      for (double f : flags.column("out_of_range").values) any = any || f != 0;
      if (!any) continue;
      // Which field: those with a dictionary range, compared in physical units.
      std::vector<std::string> fields;
      for (const auto& nme : names)
        if (!products::is_provenance_column(nme)) fields.push_back(nme);
      const auto table = products::read_table(cx.h5, group, fields);
      const std::string stream = group.substr(group.rfind('/') + 1);
      for (const auto& [fname, col] : table.columns) {
        if (!col.dictionary_min && !col.dictionary_max) continue;
        for (std::size_t e = 0; e < col.width; ++e) {
          const std::string label = col.width > 1 ? fname + "[" + std::to_string(e) + "]" : fname;
          Merger m(cx.out(), proto(rule, "dictionary_range", stream, label, col.units),
                   stream + " " + label + " outside the telemetry dictionary's range (kept)");
          for (std::size_t i = 0; i < table.rows(); ++i) {
            const double x = col.values[i * col.width + e];
            const bool low = col.dictionary_min && !(x >= *col.dictionary_min);
            const bool high = col.dictionary_max && !(x <= *col.dictionary_max);
            if (!low && !high) continue;
            const double lim = low ? *col.dictionary_min : *col.dictionary_max;
            m.add(i, table.t_tai_ns[i], x, lim, std::isfinite(x) ? std::abs(x - lim) : 1e300,
                  p.dictionary_range_severity);
          }
        }
      }
    }
  }
  // Images kept with a header field outside its range (illumination: what does not frame the
  // image), one anomaly per run of consecutive flagged images of a camera.
  for (const auto& [camera, count] : cx.summary.images_by_camera) {
    if (count == 0) continue;
    const std::string group = "/images/cam" + std::to_string(camera);
    if (!products::has_group(cx.h5, group)) continue;
    const auto names = products::dataset_names(cx.h5, group);
    if (std::find(names.begin(), names.end(), "out_of_range") == names.end()) continue;
    const auto flags = products::read_table(cx.h5, group, {"out_of_range"});
    bool any = false;
    for (double f : flags.column("out_of_range").values) any = any || f != 0;
    if (!any) continue;
    std::vector<std::string> fields;
    for (const char* f : {"image_no", "exposure_us", "illumination", "encoding", "width", "height"})
      if (std::find(names.begin(), names.end(), f) != names.end()) fields.emplace_back(f);
    const auto table = products::read_table(cx.h5, group, fields);
    const std::string stream = "cam" + std::to_string(camera);
    std::size_t flagged_unexplained = 0;
    std::vector<bool> explained(table.rows(), false);
    for (const auto& [fname, col] : table.columns) {
      if (!col.dictionary_min && !col.dictionary_max) continue;
      Merger m(cx.out(), proto(rule, "dictionary_range", stream, fname, col.units),
               stream + " image header " + fname + " outside the telemetry dictionary's range " +
                   "(image kept)");
      for (std::size_t i = 0; i < table.rows(); ++i) {
        const double x = col.values[i];
        const bool low = col.dictionary_min && !(x >= *col.dictionary_min);
        const bool high = col.dictionary_max && !(x <= *col.dictionary_max);
        if (!low && !high) continue;
        explained[i] = true;
        const double lim = low ? *col.dictionary_min : *col.dictionary_max;
        m.add(i, table.t_tai_ns[i], x, lim, std::abs(x - lim), p.dictionary_range_severity);
      }
    }
    const auto& flag = flags.column("out_of_range").values;
    for (std::size_t i = 0; i < flag.size() && i < explained.size(); ++i)
      if (flag[i] != 0 && !explained[i]) ++flagged_unexplained;
    if (flagged_unexplained > 0)
      cx.skip(rule, group + ": " + std::to_string(flagged_unexplained) +
                        " flagged images without a range on their columns (written before the "
                        "image tables carried dictionary_min/max)");
  }
}

// ---- Link: frame loss, RS corrections --------------------------------------------------------

std::uint64_t counter(const products::ProductSummary& s, const std::string& name) {
  const auto it = s.link_counters.find(name);
  return it == s.link_counters.end() ? 0 : it->second;
}

std::optional<Severity> grade(double v, std::optional<double> warn, std::optional<double> crit) {
  if (crit && v > *crit) return Severity::kCritical;
  if (warn && v > *warn) return Severity::kWarning;
  return std::nullopt;
}

// Holes in the packet sequence counts of the streams sent only in real time (every row VC 0),
// per APID, as (last TAI before, first TAI after); clustered across streams (see check_link).
std::vector<std::pair<std::int64_t, std::int64_t>> realtime_sequence_holes(Context& cx,
                                                                           double merge_s) {
  std::vector<std::pair<std::int64_t, std::int64_t>> holes;
  std::map<std::uint16_t, std::vector<std::pair<std::int64_t, std::uint32_t>>> by_apid;
  std::set<std::uint16_t> not_realtime;
  for (const auto& st : cx.summary.streams) {
    const auto t = products::read_table(cx.h5, st.group, {"sequence_count", "vc"});
    auto& rows = by_apid[st.apid];
    for (std::size_t i = 0; i < t.rows(); ++i) {
      if (t.column("vc").values[i] != 0) not_realtime.insert(st.apid);
      rows.push_back(
          {t.t_tai_ns[i], static_cast<std::uint32_t>(t.column("sequence_count").values[i])});
    }
  }
  constexpr std::uint32_t kSequenceModulo = 16384;  // 14-bit packet sequence count
  for (auto& [apid, rows] : by_apid) {
    if (not_realtime.count(apid) || rows.size() < 2) continue;
    std::sort(rows.begin(), rows.end());
    for (std::size_t i = 1; i < rows.size(); ++i) {
      if (rows[i].second == rows[i - 1].second) continue;  // samples of one packet
      const std::uint32_t step =
          (rows[i].second + kSequenceModulo - rows[i - 1].second) % kSequenceModulo;
      if (step > 1) holes.push_back({rows[i - 1].first, rows[i].first});
    }
  }
  std::sort(holes.begin(), holes.end());
  // Cluster holes that overlap or lie within merge_s; date each cluster by the intersection.
  std::vector<std::pair<std::int64_t, std::int64_t>> out;
  std::int64_t cluster_end = 0;
  const auto merge_ns = static_cast<std::int64_t>(merge_s * 1e9);
  for (const auto& h : holes) {
    if (!out.empty() && h.first <= cluster_end + merge_ns) {
      cluster_end = std::max(cluster_end, h.second);
      auto& c = out.back();
      const auto lo = std::max(c.first, h.first), hi = std::min(c.second, h.second);
      if (lo <= hi) c = {lo, hi};
      continue;
    }
    out.push_back(h);
    cluster_end = h.second;
  }
  return out;
}

void check_link(Context& cx) {
  const auto& p = cx.config.pass;
  const auto& s = cx.summary;
  {
    const std::string rule = "frame_loss";
    const double lost = static_cast<double>(counter(s, "frames_lost_in_gaps"));
    // Of the data frames sent: frames_ok counts idle frames too, and a lost idle frame leaves
    // no VC counter gap (VC 7 carries no data), so the fraction is over data frames only.
    const std::uint64_t ok = counter(s, "frames_ok"), idle = counter(s, "frames_idle");
    const double got = static_cast<double>(ok > idle ? ok - idle : 0);
    cx.report.evaluated.push_back(rule);
    const double fraction = lost + got > 0 ? lost / (lost + got) : 0.0;
    if (const auto sev = grade(fraction, p.frame_loss_warning, p.frame_loss_critical)) {
      const double limit =
          *sev == Severity::kCritical ? *p.frame_loss_critical : *p.frame_loss_warning;
      // When: a receiver dates frames by their byte position, which lost CADUs no longer
      // occupy, so the reception times cannot show a fade. The real-time streams can: a
      // stream sent only on VC 0 (HK, TIMECORR) is generated as it is sent, and a hole in its
      // packet sequence count (CCSDS 133.0-B 4.1.3.4.3) lies between the last packet received
      // before the loss and the first after. Holes of different streams that overlap (or lie
      // within merge_s) are one loss, dated by their intersection (the tightest bound).
      const auto spans = realtime_sequence_holes(cx, p.frame_loss_merge_s);
      std::vector<std::pair<std::int64_t, std::int64_t>> dated = spans;
      if (dated.empty()) dated.push_back({s.start_tai_ns, s.stop_tai_ns});
      const std::string when = spans.empty()
                                   ? "no real-time sequence hole dates it: the whole pass"
                                   : "dated by the sequence-count holes of the real-time streams";
      for (const auto& [a, b] : dated) {
        Anomaly an = proto(rule, "frame_loss", "", "frames_lost_in_gaps", "1");
        an.severity = severity_name(*sev);
        an.start_tai_ns = a;
        an.stop_tai_ns = b;
        an.samples = 1;
        an.value = fraction;
        an.limit = limit;
        an.message = "frame loss " + num(100 * fraction) + " % of the pass (" + num(lost) +
                     " frames lost in VC counter gaps; limit " + num(100 * limit) + " %); " + when;
        cx.out().push_back(an);
      }
    }
  }
  {
    const std::string rule = "rs_corrected";
    const double corrected = static_cast<double>(counter(s, "codeblocks_corrected"));
    const double all = corrected + static_cast<double>(counter(s, "codeblocks_clean"));
    cx.report.evaluated.push_back(rule);
    const double fraction = all > 0 ? corrected / all : 0.0;
    if (const auto sev = grade(fraction, p.rs_corrected_warning, p.rs_corrected_critical)) {
      Anomaly an = proto(rule, "rs_corrected", "", "codeblocks_corrected", "1");
      an.severity = severity_name(*sev);
      an.start_tai_ns = s.start_tai_ns;
      an.stop_tai_ns = s.stop_tai_ns;
      an.samples = 1;
      an.value = fraction;
      an.limit = *sev == Severity::kCritical ? *p.rs_corrected_critical : *p.rs_corrected_warning;
      an.message = "RS corrected " + num(100 * fraction) + " % of the codeblocks (" +
                   num(counter(s, "rs_symbols_corrected")) + " symbols; limit " +
                   num(100 * an.limit) + " %): the link margin is low";
      cx.out().push_back(an);
    }
  }
}

// ---- Time correlation: residual per clock segment, clock jumps -------------------------------

void check_time_correlation(Context& cx) {
  const auto& p = cx.config.pass;
  const std::string group = "/time_correlation/segments";
  const auto seg = products::read_table(
      cx.h5, group,
      {"sclk0_ticks", "rate", "sclk_first_ticks", "sclk_last_ticks", "rms_residual_ns", "points"},
      "tai0_ns", true);
  if (seg.rows() == 0) {
    cx.skip("time_residual", "no time correlation in the product");
    cx.skip("clock_jump", "no time correlation in the product");
    return;
  }
  const auto c = [&](const char* name, std::size_t i) { return seg.column(name).values[i]; };
  const auto tai_at = [&](std::size_t i, double sclk) {
    return seg.t_tai_ns[i] + static_cast<std::int64_t>(std::llround((sclk - c("sclk0_ticks", i)) /
                                                                    65536.0 * c("rate", i) * 1e9));
  };
  std::vector<std::size_t> order(seg.rows());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(),
            [&](auto a, auto b) { return seg.t_tai_ns[a] < seg.t_tai_ns[b]; });
  cx.report.evaluated.push_back("time_residual");
  for (std::size_t i : order) {
    const double rms = c("rms_residual_ns", i);
    const auto sev = grade(rms, p.time_residual_warning_ns, p.time_residual_critical_ns);
    if (!sev) continue;
    Anomaly a = proto("time_residual", "time_residual", "TIMECORR", "rms_residual_ns", "ns");
    a.severity = severity_name(*sev);
    a.start_tai_ns = tai_at(i, c("sclk_first_ticks", i));
    a.stop_tai_ns = tai_at(i, c("sclk_last_ticks", i));
    a.samples = static_cast<std::uint64_t>(c("points", i));
    a.value = rms;
    a.limit =
        *sev == Severity::kCritical ? *p.time_residual_critical_ns : *p.time_residual_warning_ns;
    a.message = "time correlation residual " + num(rms) + " ns RMS over " + num(c("points", i)) +
                " TIMECORR points (limit " + num(a.limit) + " ns)";
    cx.out().push_back(a);
  }
  if (!p.clock_jump) return cx.skip("clock_jump", "disabled in the config");
  cx.report.evaluated.push_back("clock_jump");
  for (std::size_t k = 1; k < order.size(); ++k) {
    const std::size_t before = order[k - 1], after = order[k];
    Anomaly a = proto("clock_jump", "clock_jump", "TIMECORR", "sclk", "s");
    a.severity = severity_name(*p.clock_jump);
    // Between the last TIMECORR point of one segment and the first of the next.
    a.start_tai_ns = tai_at(before, c("sclk_last_ticks", before));
    a.stop_tai_ns = tai_at(after, c("sclk_first_ticks", after));
    a.samples = 1;
    // The step: SCLK of the new segment's first point against the old segment extrapolated.
    const double predicted = c("sclk0_ticks", before) + (a.stop_tai_ns - seg.t_tai_ns[before]) *
                                                            1e-9 / c("rate", before) * 65536.0;
    a.value = (c("sclk_first_ticks", after) - predicted) / 65536.0;
    a.limit = 0.0;
    a.message = "SCLK jumped by " + num(a.value) + " s (a new time-correlation segment starts)";
    cx.out().push_back(a);
  }
}

// ---- Spin rate against the last SPIN_CMD ------------------------------------------------------

void check_spin(Context& cx) {
  const auto& p = cx.config.pass;
  const std::string rule = "spin_command";
  if (!p.spin_enabled) return cx.skip(rule, "disabled in the config");
  const auto cmds =
      products::read_table(cx.h5, "/events/EVENT_SPIN_CMD", {"target_rpm"}, "time_tai_ns", true);
  if (cmds.rows() == 0) return cx.skip(rule, "no SPIN_CMD event in the pass");
  // The spin rate: the reconstructed state when the pass was reconstructed, else IMU A's gyro
  // (the same body rate, noisier, with its bias: well inside the tolerance).
  std::string source = "/reconstruct/spin omega_BN_B";
  products::Table w;
  if (products::has_group(cx.h5, "/reconstruct/spin")) {
    w = products::read_table(cx.h5, "/reconstruct/spin", {"omega_BN_B"});
    w.columns["rate"] = w.columns.at("omega_BN_B");
  } else {
    source = "IMU_A gyro (no /reconstruct/spin)";
    w = products::read_table(cx.h5, "/telemetry/IMU_A", {"gyro"}, "time_tai_ns", true);
    if (w.rows() > 0) w.columns["rate"] = w.columns.at("gyro");
  }
  if (w.rows() == 0) return cx.skip(rule, "no spin rate (no /reconstruct/spin, no IMU_A)");
  cx.report.evaluated.push_back(rule);
  const auto& rate = w.column("rate");
  const auto omega = [&](std::size_t i) {
    const double* r = &rate.values[i * rate.width];
    return std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
  };
  for (std::size_t k = 0; k < cmds.rows(); ++k) {
    const std::int64_t t_cmd = cmds.t_tai_ns[k];
    const std::int64_t t_next =
        k + 1 < cmds.rows() ? cmds.t_tai_ns[k + 1] : std::numeric_limits<std::int64_t>::max();
    const double target = cmds.column("target_rpm").values[k] * kRpmToRadS;
    // Rate when commanded: median over the second before (or the first sample after).
    std::vector<double> before;
    std::size_t first_after = w.rows();
    for (std::size_t i = 0; i < w.rows(); ++i) {
      if (w.t_tai_ns[i] <= t_cmd && w.t_tai_ns[i] > t_cmd - 1'000'000'000)
        before.push_back(omega(i));
      if (w.t_tai_ns[i] > t_cmd && first_after == w.rows()) first_after = i;
    }
    double w0 = target;
    if (!before.empty()) {
      std::nth_element(before.begin(), before.begin() + before.size() / 2, before.end());
      w0 = before[before.size() / 2];
    } else if (first_after < w.rows()) {
      w0 = omega(first_after);
    }
    // Allowed to reach the target: the slowest ramp the spacecraft may use, plus settling.
    const double allow_s =
        std::abs(target - w0) / (p.spin_min_ramp_rpm_s * kRpmToRadS) + p.spin_settle_s;
    const auto t_check = t_cmd + static_cast<std::int64_t>(allow_s * 1e9);
    Merger m(cx.out(), proto(rule, "spin_command", "EVENT_SPIN_CMD", "target_rpm", "rad/s"),
             "spin rate (" + source + ") does not follow SPIN_CMD " +
                 num(cmds.column("target_rpm").values[k]) + " rpm (" + num(allow_s) +
                 " s allowed to get there)");
    const double tol = p.spin_tolerance_fraction * target;
    for (std::size_t i = 0; i < w.rows(); ++i) {
      if (w.t_tai_ns[i] < t_check || w.t_tai_ns[i] >= t_next) continue;
      const double x = omega(i);
      if (std::abs(x - target) <= tol) continue;
      m.add(i, w.t_tai_ns[i], x, x > target ? target + tol : target - tol,
            std::abs(x - target) - tol, p.spin_severity);
    }
  }
}

// ---- Penetrometer force against its stroke ----------------------------------------------------

void check_penetrometer(Context& cx) {
  const auto& p = cx.config.pass;
  const std::string rule = "pen_force_stroke";
  if (!p.pen_enabled) return cx.skip(rule, "disabled in the config");
  const auto t = products::read_table(cx.h5, "/telemetry/PEN", {"position_mm", "force_n"},
                                      "time_tai_ns", true);
  if (t.rows() == 0) return cx.skip(rule, "no PEN samples");
  cx.report.evaluated.push_back(rule);
  const auto& pos = t.column("position_mm").values;
  const auto& force = t.column("force_n").values;
  {
    // With the rod at home the plate touches nothing: the load cell must read ~0 (an offset,
    // or force where there can be none).
    Merger m(cx.out(), proto(rule, "pen_home_force", "PEN", "force_n", "N"),
             "penetrometer force with the rod at home (position <= " + num(p.pen_home_mm) + " mm)");
    for (std::size_t i = 0; i < t.rows(); ++i)
      if (pos[i] <= p.pen_home_mm && std::abs(force[i]) > p.pen_home_force_n)
        m.add(i, t.t_tai_ns[i], force[i], force[i] > 0 ? p.pen_home_force_n : -p.pen_home_force_n,
              std::abs(force[i]) - p.pen_home_force_n, p.pen_severity);
  }
  {
    Merger m(cx.out(), proto(rule, "pen_stroke", "PEN", "position_mm", "mm"),
             "penetrometer position outside its stroke [0, " + num(p.pen_stroke_mm) + "] mm");
    // Position noise is 0.01 mm (emulator/README.md): allow 0.1 mm below home.
    for (std::size_t i = 0; i < t.rows(); ++i)
      if (pos[i] < -0.1 || pos[i] > p.pen_stroke_mm)
        m.add(i, t.t_tai_ns[i], pos[i], pos[i] < 0 ? -0.1 : p.pen_stroke_mm,
              pos[i] < 0 ? -0.1 - pos[i] : pos[i] - p.pen_stroke_mm, p.pen_severity);
  }
}

// ---- IMU A against IMU B ---------------------------------------------------------------------

void check_imu_pair(Context& cx) {
  const auto& p = cx.config.pass;
  const std::string rule = "imu_a_vs_b";
  if (!p.imu_pair_enabled) return cx.skip(rule, "disabled in the config");
  const auto a = products::read_table(cx.h5, "/telemetry/IMU_A", {"gyro"}, "time_tai_ns", true);
  const auto b = products::read_table(cx.h5, "/telemetry/IMU_B", {"gyro"}, "time_tai_ns", true);
  if (a.rows() == 0 || b.rows() == 0) return cx.skip(rule, "IMU_A or IMU_B has no samples");
  cx.report.evaluated.push_back(rule);
  // Both gyros measure the body rate of one rigid body in B (ICD 4): their window means must
  // agree to within the bias and noise of the pair.
  const auto win = static_cast<std::int64_t>(p.imu_window_s * 1e9);
  struct Acc {
    double sum[3] = {0, 0, 0};
    std::size_t n = 0;
  };
  std::map<std::int64_t, std::pair<Acc, Acc>> bins;
  const std::int64_t t0 = std::min(a.t_tai_ns.front(), b.t_tai_ns.front());
  auto fill = [&](const products::Table& t, bool second) {
    const auto& g = t.column("gyro").values;
    for (std::size_t i = 0; i < t.rows(); ++i) {
      Acc& acc =
          second ? bins[(t.t_tai_ns[i] - t0) / win].second : bins[(t.t_tai_ns[i] - t0) / win].first;
      for (int k = 0; k < 3; ++k) acc.sum[k] += g[i * 3 + k];
      ++acc.n;
    }
  };
  fill(a, false);
  fill(b, true);
  for (int k = 0; k < 3; ++k) {
    const std::string axis = "gyro[" + std::to_string(k) + "]";
    Merger m(cx.out(), proto(rule, "imu_pair", "IMU_A", axis, "rad/s"),
             "IMU_A and IMU_B " + axis + " disagree (" + num(p.imu_window_s) + " s means)");
    std::size_t row = 0;
    for (const auto& [bin, pair] : bins) {
      ++row;
      if (pair.first.n == 0 || pair.second.n == 0) continue;
      const double d = pair.first.sum[k] / pair.first.n - pair.second.sum[k] / pair.second.n;
      if (std::abs(d) <= p.imu_max_gyro_difference_rad_s) continue;
      m.add(row, t0 + bin * win, d,
            d > 0 ? p.imu_max_gyro_difference_rad_s : -p.imu_max_gyro_difference_rad_s,
            std::abs(d) - p.imu_max_gyro_difference_rad_s, p.imu_pair_severity);
    }
  }
}

// ---- Twin residuals beyond n sigma -----------------------------------------------------------

void check_twin(Context& cx) {
  const auto& p = cx.config.pass;
  const std::string rule = "twin_residual";
  if (!p.twin_enabled) return cx.skip(rule, "disabled in the config");
  if (!products::has_group(cx.h5, "/twin")) return cx.skip(rule, "no /twin runs in the product");
  cx.report.evaluated.push_back(rule);
  for (const auto& summary : products::list_twin_runs(cx.h5)) {
    const auto run = products::read_twin_run(cx.h5, summary.experiment_id, summary.run_name);
    for (const auto& s : run.series) {
      for (std::size_t ch = 0; ch < s.channels; ++ch) {
        const std::string label =
            s.name +
            (s.channels > 1
                 ? "[" + (ch < s.channel_names.size() ? s.channel_names[ch] : std::to_string(ch)) +
                       "]"
                 : "");
        Merger m(
            cx.out(),
            proto(rule, "twin_residual",
                  "twin/" + std::to_string(run.experiment_id) + "/" + run.run_name, label, "sigma"),
            "experiment " + std::to_string(run.experiment_id) + " twin run '" + run.run_name +
                "' " + label + " beyond " + num(p.twin_n_sigma) + " sigma of the telemetry",
            static_cast<std::int64_t>(p.twin_merge_s * 1e9));
        for (std::size_t i = 0; i < s.t_tai_ns.size(); ++i) {
          const std::size_t j = i * s.channels + ch;
          if (j >= s.observed.size() || j >= s.twin.size()) break;
          const double o = s.observed[j], tw = s.twin[j];
          if (!std::isfinite(o) || !std::isfinite(tw)) continue;
          const double so = j < s.observed_sigma.size() ? s.observed_sigma[j] : 0.0;
          const double st = j < s.twin_scatter.size() ? s.twin_scatter[j] : 0.0;
          const double sigma = std::sqrt(so * so + st * st);
          if (!(sigma > 0)) continue;
          const double r = (o - tw) / sigma;
          if (std::abs(r) <= p.twin_n_sigma) continue;
          m.add(i, s.t_tai_ns[i], r, r > 0 ? p.twin_n_sigma : -p.twin_n_sigma,
                std::abs(r) - p.twin_n_sigma, p.twin_severity);
        }
      }
    }
  }
}

}  // namespace

CheckReport run_checks(const std::filesystem::path& pass_h5, const CheckConfig& config) {
  CheckReport report;
  Context cx{pass_h5, config, report, products::read_summary(pass_h5)};
  if (!cx.summary.complete)
    throw products::ProductError(pass_h5.string() +
                                 ": the product is not finished (complete = 0): check it once "
                                 "ingest has finished it");
  for (const auto& r : config.fields) check_field(cx, r);
  check_dictionary_range(cx);
  check_link(cx);
  check_time_correlation(cx);
  check_spin(cx);
  check_penetrometer(cx);
  check_imu_pair(cx);
  check_twin(cx);
  std::stable_sort(report.anomalies.begin(), report.anomalies.end(),
                   [](const Anomaly& a, const Anomaly& b) {
                     if (a.start_tai_ns != b.start_tai_ns) return a.start_tai_ns < b.start_tai_ns;
                     return a.rule < b.rule;
                   });
  for (std::size_t i = 0; i < report.anomalies.size(); ++i)
    report.anomalies[i].id = cx.summary.pass_id + "-" + std::to_string(i + 1);
  return report;
}

}  // namespace aosat::checks
