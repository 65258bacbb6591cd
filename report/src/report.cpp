// The static report of a pass product (report.hpp). One function per section of the page; each
// reads what it needs through products/ and says on the page when the product lacks it.
#include "aosat/report/report.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <numeric>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>

#include "aosat/plots/chart.hpp"
#include "aosat/products/pass_contents.hpp"
#include "aosat/products/pass_product.hpp"
#include "aosat/products/pass_tables.hpp"
#include "aosat/products/time_format.hpp"
#include "aosat/products/twin_match.hpp"
#include "aosat/report/twin_figure.hpp"
#include "html.hpp"
#include "series_prep.hpp"

namespace aosat::report {

namespace fs = std::filesystem;
namespace palette = plots::palette;
using plots::Band;
using plots::Color;
using plots::Figure;
using plots::Panel;
using plots::Series;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kRpmPerRadPerS = 60.0 / (2.0 * M_PI);

const Color kCycle[] = {palette::kBlue,   palette::kOrange, palette::kGreen, palette::kRed,
                        palette::kPurple, palette::kBrown,  palette::kPink,  palette::kOlive,
                        palette::kCyan,   palette::kGrey};
Color cycle_colour(std::size_t i) {
  return kCycle[i % std::size(kCycle)];
}

std::string fmt(double v, const char* f = "%.4g") {
  if (!std::isfinite(v)) return "n/a";
  char buf[48];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

std::string with_unit(const std::string& what, const std::string& unit) {
  return unit.empty() || unit == "1" ? what : what + " [" + unit + "]";
}

// A file name from product text: letters, digits, '-' and '_' only.
std::string safe_name(const std::string& s) {
  std::string out;
  for (char c : s)
    out += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '_';
  return out.empty() ? "x" : out.substr(0, 60);
}

// Everything a section needs: the product, the page, the folder, the pass's time axis.
struct Context {
  fs::path product;
  fs::path dir;  // the temporary folder being written
  const Options& options;
  products::ProductSummary summary;
  HtmlPage page;
  Written written;
  std::int64_t t0_tai_ns = 0;  // x = 0 of every time axis: the first sample or image
  double span_s = 0.0;

  double seconds(std::int64_t t_tai_ns) const { return double(t_tai_ns - t0_tai_ns) * 1e-9; }
  std::string utc(std::int64_t t_tai_ns) const {
    // Milliseconds are enough on a page; the product keeps the nanoseconds.
    const std::string s = products::tai_ns_to_utc_iso(t_tai_ns, summary.tai_minus_utc_s);
    return s.size() > 24 ? s.substr(0, 23) + "Z" : s;
  }
  std::string time_title() const {
    return "time since " + utc(t0_tai_ns) + " UTC [s] (TAI = UTC + " +
           std::to_string(summary.tai_minus_utc_s) + " s)";
  }
  Figure pass_figure(const std::string& title) const {
    Figure f;
    f.title = title;
    f.x_title = time_title();
    f.width_px = options.width_px;
    if (span_s > 0) f.x_range = {0.0, span_s};
    return f;
  }
  void note(const std::string& text) {
    page.note(text);
    written.notes.push_back(text);
  }
  // Renders, writes DIR/name and puts it on the page with its caption.
  void figure(const Figure& f, const std::string& name, const std::string& caption) {
    const plots::Rendered r = plots::render(f);
    write_image(r.bgr, name);
    page.image(name, r.bgr.cols, r.bgr.rows, caption);
  }
  void write_image(const cv::Mat& bgr, const std::string& name) {
    std::vector<std::uint8_t> png;
    if (!cv::imencode(".png", bgr, png, {cv::IMWRITE_PNG_COMPRESSION, 6}))
      throw ReportError("cannot encode " + name);
    const fs::path p = dir / name;
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(png.data()), std::streamsize(png.size()));
    out.close();
    if (!out) throw ReportError("cannot write '" + p.string() + "': " + std::strerror(errno));
    written.figures.push_back(name);
  }
};

// The names of the datasets in a group (empty when there is no such group).
std::set<std::string> field_names(const Context& c, const std::string& group) {
  std::set<std::string> out;
  for (const auto& fi : products::list_fields(c.product, group)) out.insert(fi.name);
  return out;
}

// ---- summary --------------------------------------------------------------------------------

void section_summary(Context& c) {
  const auto& s = c.summary;
  c.page.heading(2, "Pass", "pass");
  std::vector<std::vector<std::string>> rows = {
      {"pass id", s.pass_id},
      {"station", s.station},
      {"product", c.product.filename().string()},
      {"written by", s.software_version},
      {"dictionary", s.dictionary},
      {"start (UTC)", c.utc(s.start_tai_ns)},
      {"stop (UTC)", c.utc(s.stop_tai_ns)},
      {"start / stop (TAI ns since 2000-01-01T12:00:00 TAI)",
       std::to_string(s.start_tai_ns) + " / " + std::to_string(s.stop_tai_ns)},
      {"duration", fmt(c.span_s, "%.1f") + " s"},
      {"samples", std::to_string(s.samples_total())},
      {"images", std::to_string(s.images)},
      {"rejections", std::to_string(std::accumulate(
                         s.rejected_by_cause.begin(), s.rejected_by_cause.end(), std::uint64_t{0},
                         [](std::uint64_t a, const auto& kv) { return a + kv.second; }))},
      {"experiments", std::to_string(s.experiments.size()) +
                          (s.experiments_stored ? "" : " (derived now: no /experiments table)")},
      {"time correlation segments", std::to_string(s.time_correlation_segments)},
  };
  c.page.table({"", ""}, rows);

  c.page.heading(3, "Streams", "streams");
  std::vector<std::vector<std::string>> streams;
  for (const auto& st : s.streams) {
    const double dt = double(st.last_tai_ns - st.first_tai_ns) * 1e-9;
    char apid[16];
    std::snprintf(apid, sizeof apid, "0x%03X", unsigned(st.apid));
    streams.push_back({st.name, st.group, apid, std::to_string(st.samples),
                       std::to_string(st.packets), c.utc(st.first_tai_ns), c.utc(st.last_tai_ns),
                       dt > 0 && st.samples > 1 ? fmt(double(st.samples - 1) / dt, "%.3g") : ""});
  }
  c.page.table({"stream", "group", "APID", "samples", "packets", "first (UTC)", "last (UTC)",
                "mean rate [Hz]"},
               streams, "stream", {"name", "", "", "samples", "num", "", "", "num"});
  if (!s.images_by_camera.empty()) {
    std::vector<std::vector<std::string>> cams;
    for (const auto& [cam, n] : s.images_by_camera)
      cams.push_back(
          {"cam" + std::to_string(cam), "/images/cam" + std::to_string(cam), std::to_string(n)});
    c.page.table({"camera", "group", "images"}, cams, "camera", {"name", "", "count"});
  }
}

// ---- timeline -------------------------------------------------------------------------------

struct AnomalyTable {
  products::TextTable text;
  std::vector<std::int64_t> t_tai_ns;  // from its *_tai_ns column, when it has one
  std::string time_column;
  std::vector<std::int64_t> stop_tai_ns;  // from stop_tai_ns, when it has one: a span
};

// /anomalies itself and each group inside it (the layout belongs to `aosat check`; this reads
// whatever one-dimensional columns it has).
std::vector<AnomalyTable> read_anomalies(const Context& c) {
  std::vector<AnomalyTable> out;
  if (!products::has_group(c.product, "/anomalies")) return out;
  std::vector<std::string> groups = {"/anomalies"};
  for (const auto& g : products::list_groups(c.product, "/anomalies"))
    groups.push_back("/anomalies/" + g);
  for (const auto& g : groups) {
    AnomalyTable a;
    a.text = products::read_text_table(c.product, g, std::numeric_limits<std::size_t>::max());
    if (a.text.columns.empty()) continue;
    for (std::size_t j = 0; j < a.text.columns.size(); ++j) {
      const std::string& name = a.text.columns[j];
      if (name == "time_tai_ns" || name == "t_tai_ns" ||
          (a.time_column.empty() && name.size() > 7 &&
           name.compare(name.size() - 7, 7, "_tai_ns") == 0)) {
        a.time_column = name;
        a.t_tai_ns.clear();
        for (const auto& row : a.text.rows) {
          try {
            a.t_tai_ns.push_back(std::stoll(row[j]));
          } catch (const std::exception&) {
            a.t_tai_ns.clear();  // not a time column after all
            a.time_column.clear();
            break;
          }
        }
      }
    }
    const auto stop = std::find(a.text.columns.begin(), a.text.columns.end(), "stop_tai_ns");
    if (!a.t_tai_ns.empty() && a.time_column != "stop_tai_ns" && stop != a.text.columns.end()) {
      const std::size_t j = std::size_t(stop - a.text.columns.begin());
      try {
        for (const auto& row : a.text.rows) a.stop_tai_ns.push_back(std::stoll(row[j]));
      } catch (const std::exception&) {
        a.stop_tai_ns.clear();
      }
    }
    out.push_back(std::move(a));
  }
  return out;
}

void section_timeline(Context& c, const std::vector<AnomalyTable>& anomalies) {
  c.page.heading(2, "Timeline", "timeline");
  struct Row {
    std::string label;
    std::vector<std::int64_t> t;
    bool sparse;  // events: markers, not coverage bars
    Color colour;
  };
  std::vector<Row> rows;
  for (const auto& st : c.summary.streams) {
    const bool event = st.group.rfind("/events/", 0) == 0;
    rows.push_back({st.name, products::read_table(c.product, st.group, {}).t_tai_ns, event,
                    event ? palette::kPurple : palette::kBlue});
  }
  for (const auto& [cam, n] : c.summary.images_by_camera)
    if (n > 0)
      rows.push_back(
          {"cam" + std::to_string(cam),
           products::read_table(c.product, "/images/cam" + std::to_string(cam), {}).t_tai_ns, true,
           palette::kGreen});
  std::vector<std::pair<std::size_t, const AnomalyTable*>> spans;  // rows drawn as spans
  for (const auto& a : anomalies)
    if (!a.t_tai_ns.empty()) {
      if (a.stop_tai_ns.size() == a.t_tai_ns.size()) spans.emplace_back(rows.size(), &a);
      rows.push_back({a.text.group.substr(1), a.t_tai_ns, true, palette::kRed});
    }
  if (rows.empty()) {
    c.note("The product holds no samples or images: there is no timeline to draw.");
    return;
  }

  Figure f = c.pass_figure("pass timeline: coverage per stream, events, experiments");
  Panel p;
  p.title = "coverage (bars: samples present, breaks: gaps), events and images (markers)";
  const double n = double(rows.size());
  p.y_range = {-0.7, n - 0.3};
  p.height_px = std::max(120, int(rows.size()) * 22);
  p.legend = true;
  for (std::size_t i = 0; i < c.summary.experiments.size(); ++i) {
    const auto& e = c.summary.experiments[i];
    const double a = c.seconds(e.start_tai_ns), b = c.seconds(e.stop_tai_ns);
    std::string label = "experiment " + std::to_string(e.experiment_id) + " " +
                        products::experiment_kind_name(e.kind);
    if (e.start_lost) label += " (start lost)";
    if (e.stop_lost) label += " (stop lost)";
    p.bands.push_back(
        Band{label, {a, b}, {-0.7, -0.7}, {n - 0.3, n - 0.3}, cycle_colour(i + 1), 0.18});
  }
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const double y = n - 1.0 - double(i);
    p.y_labels.emplace_back(y, rows[i].label);
    Series s;
    s.color = rows[i].colour;
    if (rows[i].sparse) {
      s.style = plots::Style::kScatter;
      s.marker_radius_px = 3;
      for (auto t : rows[i].t) {
        s.x.push_back(c.seconds(t));
        s.y.push_back(y);
      }
    } else {
      s.line_width_px = 8;
      for (const auto& seg : coverage_segments(rows[i].t)) {
        s.x.insert(s.x.end(), {c.seconds(seg.first), c.seconds(seg.second), kNaN});
        s.y.insert(s.y.end(), {y, y, kNaN});
      }
    }
    p.series.push_back(std::move(s));
  }
  // Anomalies with a stop: a red bar from start to stop behind the start marker.
  for (const auto& [row, a] : spans) {
    const double y = n - 1.0 - double(row);
    Series s{"", {}, {}, palette::kRed, plots::Style::kLine, 4};
    for (std::size_t i = 0; i < a->t_tai_ns.size(); ++i) {
      s.x.insert(s.x.end(), {c.seconds(a->t_tai_ns[i]), c.seconds(a->stop_tai_ns[i]), kNaN});
      s.y.insert(s.y.end(), {y, y, kNaN});
    }
    p.series.push_back(std::move(s));
  }
  f.panels.push_back(std::move(p));
  c.figure(f, "timeline.png",
           "Timeline of the pass. Bars: each telemetry stream's coverage, broken where no sample "
           "arrived for longer than " +
               std::string("ten median sample intervals") +
               "; markers: event packets, camera images" +
               (anomalies.empty() ? "" : ", anomalies") +
               "; shaded: the experiments of the /experiments table.");
}

// ---- losses ---------------------------------------------------------------------------------

void section_losses(Context& c) {
  c.page.heading(2, "Losses", "losses");
  std::uint64_t biggest = 0, total = 0;
  for (const auto& [_, n] : c.summary.rejected_by_cause) {
    biggest = std::max(biggest, n);
    total += n;
  }
  std::string table = "<table>\n<tr><th>cause</th><th>rejections</th><th></th></tr>\n";
  for (const auto& [cause, n] : c.summary.rejected_by_cause) {
    const int w = biggest > 0 ? int(std::lround(300.0 * double(n) / double(biggest))) : 0;
    table += "<tr class=\"loss\"><td>" + html_escape(cause) + "</td><td class=\"count\">" +
             std::to_string(n) + "</td><td><span class=\"bar\" style=\"width:" + std::to_string(w) +
             "px\"></span></td></tr>\n";
  }
  table += "</table>\n";
  c.page.raw(table);
  if (!c.summary.link_counters.empty()) {
    std::vector<std::vector<std::string>> rows;
    for (const auto& [name, v] : c.summary.link_counters) rows.push_back({name, std::to_string(v)});
    c.page.raw("<details><summary>receive-chain counters</summary>\n");
    c.page.table({"counter", "value"}, rows, "", {"", "num"});
    c.page.raw("</details>\n");
  }
  const auto log = products::read_rejections(c.product);
  if (total == 0 || log.empty()) {
    c.page.paragraph(total == 0 ? "No rejections in this pass."
                                : "The rejection log is empty although rejections were counted.");
    return;
  }
  // Rejections per time bin and cause, on the Earth reception time of each.
  std::map<std::string, std::vector<std::int64_t>> by_cause;
  std::int64_t lo = log.front().t_ert_ns, hi = lo;
  for (const auto& r : log) {
    by_cause[r.cause].push_back(r.t_ert_ns);
    lo = std::min(lo, r.t_ert_ns);
    hi = std::max(hi, r.t_ert_ns);
  }
  const double from_s = std::min(0.0, c.seconds(lo)), to_s = std::max(c.span_s, c.seconds(hi));
  const double bin_s = std::max(1.0, plots::nice_ticks(0.0, (to_s - from_s) / 60.0, 2).step);
  Figure f = c.pass_figure("rejections per " + fmt(bin_s, "%g") + " s by cause");
  f.x_title = "Earth reception time since " + c.utc(c.t0_tai_ns) + " UTC [s]";
  f.x_range = {from_s, to_s};
  Panel p;
  p.title = "rejections of the log (first " + std::to_string(log.size()) + " of " +
            std::to_string(total) + ") per " + fmt(bin_s, "%g") + " s bin";
  p.y_title = "rejections per bin";
  std::size_t k = 0;
  for (const auto& [cause, times] : by_cause) {
    const auto bins = std::size_t(std::ceil((to_s - from_s) / bin_s)) + 1;
    std::vector<double> count(bins, 0.0);
    for (auto t : times) {
      const auto b =
          std::size_t(std::clamp((c.seconds(t) - from_s) / bin_s, 0.0, double(bins - 1)));
      count[b] += 1.0;
    }
    Series s{cause + " (" + std::to_string(times.size()) + ")",
             {},
             {},
             cycle_colour(k++ + 3),
             plots::Style::kLineAndMarkers};
    for (std::size_t b = 0; b < bins; ++b) {
      s.x.push_back(from_s + (double(b) + 0.5) * bin_s);
      s.y.push_back(count[b]);
    }
    p.series.push_back(std::move(s));
  }
  p.horizontal_lines = {0.0};
  f.panels.push_back(std::move(p));
  c.figure(f, "losses.png",
           "Rejections over the pass by cause, counted from the rejection log (/losses/rejections) "
           "in bins of " +
               fmt(bin_s, "%g") + " s of Earth reception time.");
  std::vector<std::vector<std::string>> rows;
  for (std::size_t i = 0; i < log.size() && i < c.options.max_table_rows; ++i)
    rows.push_back({c.utc(log[i].t_ert_ns), log[i].cause, log[i].context});
  c.page.raw("<details><summary>rejection log</summary>\n");
  c.page.table({"ERT (UTC)", "cause", "what"}, rows, "rejection");
  if (log.size() > rows.size())
    c.page.paragraph(std::to_string(log.size() - rows.size()) +
                     " more rows in /losses/rejections.");
  c.page.raw("</details>\n");
}

// ---- experiments, events, anomalies ---------------------------------------------------------

void section_experiments(Context& c) {
  c.page.heading(2, "Experiments", "experiments");
  if (c.summary.experiments.empty()) {
    c.note("No experiments in this pass.");
    return;
  }
  std::vector<std::vector<std::string>> rows;
  for (const auto& e : c.summary.experiments) {
    std::string cmds;
    for (const auto& cmd : e.commands) {
      if (!cmds.empty()) cmds += "; ";
      cmds += fmt(double(cmd.t_tai_ns - e.start_tai_ns) * 1e-9, "%.1f") + " s " + cmd.name + " " +
              cmd.fields_json;
    }
    rows.push_back({std::to_string(e.experiment_id), products::experiment_kind_name(e.kind),
                    c.utc(e.start_tai_ns) + (e.start_lost ? " (lost; bound: " : " (") +
                        products::experiment_bound_name(e.start_bound) + ")",
                    c.utc(e.stop_tai_ns) + (e.stop_lost ? " (lost; bound: " : " (") +
                        products::experiment_bound_name(e.stop_bound) + ")",
                    fmt(double(e.stop_tai_ns - e.start_tai_ns) * 1e-9, "%.1f"),
                    std::to_string(e.commands.size()), cmds});
  }
  c.page.table({"id", "kind", "start (UTC)", "stop (UTC)", "duration [s]", "commands",
                "commands (time since start, fields)"},
               rows, "experiment", {"num", "", "", "", "num", "num", ""});
}

// Every event packet of the pass in time order, with its fields (physical values).
void section_events(Context& c) {
  c.page.heading(2, "Events", "events");
  struct Row {
    std::int64_t t;
    std::string name, fields;
  };
  std::vector<Row> rows;
  for (const auto& st : c.summary.streams) {
    if (st.group.rfind("/events/", 0) != 0) continue;
    const auto t =
        products::read_text_table(c.product, st.group, std::numeric_limits<std::size_t>::max());
    const auto it = std::find(t.columns.begin(), t.columns.end(), "time_tai_ns");
    if (it == t.columns.end()) continue;
    const std::size_t tc = std::size_t(it - t.columns.begin());
    for (const auto& r : t.rows) {
      Row row{std::stoll(r[tc]), st.name.rfind("EVENT_", 0) == 0 ? st.name.substr(6) : st.name, ""};
      for (std::size_t j = 0; j < r.size(); ++j) {
        if (products::is_provenance_column(t.columns[j])) continue;
        if (!row.fields.empty()) row.fields += ", ";
        row.fields += t.columns[j] + " = " + r[j];
      }
      rows.push_back(std::move(row));
    }
  }
  if (rows.empty()) {
    c.note("No event packets in this pass.");
    return;
  }
  std::stable_sort(rows.begin(), rows.end(), [](const Row& a, const Row& b) { return a.t < b.t; });
  std::vector<std::vector<std::string>> cells;
  for (std::size_t i = 0; i < rows.size() && i < c.options.max_table_rows; ++i)
    cells.push_back(
        {c.utc(rows[i].t), fmt(c.seconds(rows[i].t), "%.3f"), rows[i].name, rows[i].fields});
  c.page.table({"UTC", "t [s]", "event", "fields (physical units: /events/EVENT_<name>)"}, cells,
               "event", {"", "num", "", ""});
  if (rows.size() > cells.size())
    c.page.paragraph(std::to_string(rows.size() - cells.size()) + " more events in /events.");
}

void section_anomalies(Context& c, const std::vector<AnomalyTable>& anomalies) {
  c.page.heading(2, "Anomalies", "anomalies");
  if (anomalies.empty()) {
    c.note("No /anomalies group in this product: `aosat check` has not run on it.");
    return;
  }
  for (const auto& a : anomalies) {
    c.page.heading(3, a.text.group);
    if (a.text.total_rows == 0) {
      c.page.paragraph("No anomalies.");
      continue;
    }
    std::vector<std::vector<std::string>> rows;
    for (std::size_t i = 0; i < a.text.rows.size() && i < c.options.max_table_rows; ++i) {
      auto r = a.text.rows[i];
      if (!a.time_column.empty()) r.insert(r.begin(), c.utc(a.t_tai_ns[i]));
      rows.push_back(std::move(r));
    }
    auto header = a.text.columns;
    if (!a.time_column.empty()) header.insert(header.begin(), "UTC");
    c.page.table(header, rows, "anomaly");
    if (a.text.total_rows > rows.size())
      c.page.paragraph(std::to_string(a.text.total_rows - rows.size()) + " more rows in " +
                       a.text.group + ".");
  }
}

// ---- telemetry ------------------------------------------------------------------------------

// One panel per numeric field; vectors as one line per component, wide fields (taxels) as the
// mean over channels with the min..max band.
void add_field_panel(Figure& f, const Context& c, const products::Table& t,
                     const products::FieldInfo& fi) {
  const auto& col = t.column(fi.name);
  Panel p;
  p.title = fi.name + (fi.long_name.empty() ? "" : ": " + fi.long_name);
  p.y_title = with_unit(fi.name, col.units);
  p.height_px = 150;
  const std::size_t w = col.width, n = t.rows();
  std::vector<double> x(n);
  for (std::size_t i = 0; i < n; ++i) x[i] = c.seconds(t.t_tai_ns[i]);
  const double gap_s = gap_threshold_s(t.t_tai_ns);
  const std::size_t budget = std::size_t(std::max(400, 2 * c.options.width_px));
  auto component = [&](std::size_t k) {
    std::vector<double> y(n);
    for (std::size_t i = 0; i < n; ++i) y[i] = col.values[i * w + k];
    return y;
  };
  if (w <= 8) {
    static const char* kAxes3[] = {"x", "y", "z"};
    static const char* kAxes4[] = {"x", "y", "z", "w"};
    for (std::size_t k = 0; k < w; ++k) {
      const std::string label = w == 1   ? ""
                                : w == 3 ? kAxes3[k]
                                : w == 4 ? kAxes4[k]
                                         : "[" + std::to_string(k) + "]";
      const Line l = gapped_line(x, component(k), gap_s, budget);
      p.series.push_back(Series{label, l.x, l.y, cycle_colour(k), plots::Style::kLine, 1});
    }
    p.legend = w > 1;
  } else {
    std::vector<double> mean(n), lo(n), hi(n);
    for (std::size_t i = 0; i < n; ++i) {
      double s = 0, mn = std::numeric_limits<double>::infinity(), mx = -mn;
      for (std::size_t k = 0; k < w; ++k) {
        const double v = col.values[i * w + k];
        s += v;
        mn = std::min(mn, v);
        mx = std::max(mx, v);
      }
      mean[i] = s / double(w);
      lo[i] = mn;
      hi[i] = mx;
    }
    const Line m = gapped_line(x, mean, gap_s, budget);
    const BandLine b = gapped_band(x, lo, hi, gap_s, budget);
    p.bands.push_back(Band{"min..max over " + std::to_string(w) + " channels", b.x, b.lower,
                           b.upper, palette::kBlue, 0.2});
    p.series.push_back(Series{"mean over " + std::to_string(w) + " channels", m.x, m.y,
                              palette::kBlue, plots::Style::kLine, 1});
    p.title += " (" + std::to_string(w) + " channels)";
  }
  f.panels.push_back(std::move(p));
}

void section_telemetry(Context& c) {
  c.page.heading(2, "Telemetry", "telemetry");
  bool any = false;
  for (const auto& st : c.summary.streams) {
    if (st.group.rfind("/telemetry/", 0) != 0) continue;
    std::vector<products::FieldInfo> fields;
    for (auto& fi : products::list_fields(c.product, st.group)) {
      // Times (TAI ns) are the x axis, not a value to plot.
      const bool is_time = fi.name.size() > 3 && fi.name.compare(fi.name.size() - 3, 3, "_ns") == 0;
      if (fi.numeric && !products::is_provenance_column(fi.name) && !is_time &&
          fi.rows == st.samples)
        fields.push_back(fi);
    }
    if (fields.empty()) continue;
    std::vector<std::string> names;
    for (const auto& fi : fields) names.push_back(fi.name);
    const products::Table t = products::read_table(c.product, st.group, names);
    Figure f =
        c.pass_figure(st.name + " (" + st.group + "), " + std::to_string(t.rows()) + " samples");
    for (const auto& fi : fields) add_field_panel(f, c, t, fi);
    c.page.heading(3, st.name, "telemetry-" + safe_name(st.name));
    c.figure(f, "telemetry_" + safe_name(st.name) + ".png",
             st.name + ": every field of " + st.group +
                 " in physical units (raw x scale_factor), "
                 "against time; lines break where no sample arrived; dense streams drawn as the "
                 "minimum and maximum of each pixel column.");
    any = true;
  }
  if (!any) c.note("No telemetry streams with samples in this product.");
}

// ---- spin state -----------------------------------------------------------------------------

void section_spin(Context& c) {
  c.page.heading(2, "Spin state", "spin");
  if (!products::has_group(c.product, "/reconstruct/spin")) {
    c.note(
        "Spin state: the product is not reconstructed (no /reconstruct/spin); run `aosat "
        "reconstruct` on it.");
    return;
  }
  std::set<std::string> present;
  for (const auto& fi : products::list_fields(c.product, "/reconstruct/spin"))
    present.insert(fi.name);
  std::vector<std::string> want;
  for (const char* n :
       {"omega_BN_B", "omega_BN_B_sigma", "floor_acceleration_B", "floor_acceleration_sigma"})
    if (present.count(n)) want.push_back(n);
  if (!present.count("omega_BN_B")) {
    c.note("Spin state: /reconstruct/spin has no omega_BN_B.");
    return;
  }
  const products::Table t = products::read_table(c.product, "/reconstruct/spin", want);
  const std::size_t n = t.rows();
  std::vector<double> x(n), rate(n), rate_lo(n), rate_hi(n);
  const auto& w = t.column("omega_BN_B");
  const bool has_sigma = present.count("omega_BN_B_sigma") > 0;
  for (std::size_t i = 0; i < n; ++i) {
    x[i] = c.seconds(t.t_tai_ns[i]);
    const double wx = w.values[3 * i], wy = w.values[3 * i + 1], wz = w.values[3 * i + 2];
    const double norm = std::sqrt(wx * wx + wy * wy + wz * wz);
    rate[i] = norm * kRpmPerRadPerS;
    double sigma = 0.0;
    if (has_sigma && norm > 0) {
      // First-order propagation of independent component sigmas into |omega|.
      const auto& s = t.column("omega_BN_B_sigma").values;
      sigma = std::sqrt(std::pow(wx * s[3 * i], 2) + std::pow(wy * s[3 * i + 1], 2) +
                        std::pow(wz * s[3 * i + 2], 2)) /
              norm;
    }
    rate_lo[i] = (norm - sigma) * kRpmPerRadPerS;
    rate_hi[i] = (norm + sigma) * kRpmPerRadPerS;
  }
  Figure f = c.pass_figure("spin state (/reconstruct/spin, smoothed)");
  Panel p1;
  p1.title = "spin rate |omega_BN_B|" + std::string(has_sigma ? " with its 1-sigma band" : "");
  p1.y_title = "spin rate [rpm]";
  if (has_sigma) p1.bands.push_back(Band{"+-1 sigma", x, rate_lo, rate_hi, palette::kBlue, 0.3});
  p1.series.push_back(Series{"|omega|", x, rate, palette::kBlue});
  p1.legend = false;
  f.panels.push_back(std::move(p1));
  Panel p2;
  p2.title = "omega_BN_B, body frame";
  p2.y_title = "omega [rad/s]";
  for (int k = 0; k < 3; ++k) {
    std::vector<double> y(n);
    for (std::size_t i = 0; i < n; ++i) y[i] = w.values[3 * i + k];
    p2.series.push_back(
        Series{std::string(1, "xyz"[k]), x, y, cycle_colour(k), plots::Style::kLine, 1});
  }
  p2.height_px = 160;
  f.panels.push_back(std::move(p2));
  if (present.count("floor_acceleration_B")) {
    const auto& a = t.column("floor_acceleration_B");
    Panel p3;
    p3.title = "effective acceleration at the chamber floor (0, 0, -0.16) m, B frame";
    p3.y_title = "accel [m/s^2]";
    for (int k = 0; k < 3; ++k) {
      std::vector<double> y(n);
      for (std::size_t i = 0; i < n; ++i) y[i] = a.values[3 * i + k];
      p3.series.push_back(
          Series{std::string(1, "xyz"[k]), x, y, cycle_colour(k), plots::Style::kLine, 1});
    }
    p3.height_px = 160;
    f.panels.push_back(std::move(p3));
  }
  c.figure(f, "spin.png",
           "Reconstructed spin state: rate about the spin axis in rpm (1-sigma band from the "
           "smoother's covariance), the body-frame angular velocity, and the centrifugal + Euler "
           "acceleration felt at the chamber floor.");
}

// ---- cameras, tracks, bed profiles ----------------------------------------------------------

// The display stretch: the median (the background) to black, the 99.95 % point of the pixel
// values to white, and a square root between, so the dim grains a tracker follows show beside
// the bright ones (the caption says so; the product keeps the downlinked bytes). Grains are well
// under 1 % of a frame, so a lower top point would lie in the background noise.
cv::Mat stretched_bgr(const cv::Mat& grey) {
  int hist[256] = {0};
  for (int y = 0; y < grey.rows; ++y)
    for (int x = 0; x < grey.cols; ++x) ++hist[grey.at<std::uint8_t>(y, x)];
  const double total = double(grey.total());
  int lo = 0, hi = 255;
  for (double acc = hist[0]; lo < 255 && acc < 0.5 * total;) acc += hist[++lo];
  for (double acc = hist[255]; hi > 0 && acc < 0.0005 * total;) acc += hist[--hi];
  cv::Mat lut(1, 256, CV_8U);
  for (int v = 0; v < 256; ++v) {
    const double u = hi > lo ? std::clamp(double(v - lo) / double(hi - lo), 0.0, 1.0) : v / 255.0;
    lut.at<std::uint8_t>(0, v) = static_cast<std::uint8_t>(std::lround(255.0 * std::sqrt(u)));
  }
  cv::Mat out;
  cv::LUT(grey, lut, out);
  cv::cvtColor(out, out, cv::COLOR_GRAY2BGR);
  return out;
}

cv::Scalar bgr_of(Color c) {
  return cv::Scalar(c.b, c.g, c.r);
}

// The frames to show out of n: first, last and evenly spaced between.
std::vector<std::size_t> picks(std::size_t n, std::size_t k) {
  std::vector<std::size_t> out;
  if (n == 0 || k == 0) return out;
  if (k == 1) return {0};
  for (std::size_t j = 0; j < k && j < n; ++j) {
    const std::size_t i =
        std::size_t(std::llround(double(j) * double(n - 1) / double(std::min(k, n) - 1)));
    if (out.empty() || out.back() != i) out.push_back(i);
  }
  return out;
}

void section_cameras(Context& c, bool reconstructed) {
  c.page.heading(2, "Camera frames and grain tracks", "cameras");
  if (c.summary.images == 0) {
    c.note("No camera images in this pass.");
    return;
  }
  if (!reconstructed)
    c.note(
        "Grain tracks: the product is not reconstructed (no /reconstruct); frames are shown "
        "without tracks. Run `aosat reconstruct` on it.");
  for (const auto& [cam, count] : c.summary.images_by_camera) {
    if (count == 0) continue;
    const std::string group = "/images/cam" + std::to_string(cam);
    const products::Table tab = products::read_table(c.product, group, {"image_no"});
    products::Table tracks;
    const std::string rg = "/reconstruct/cam" + std::to_string(cam);
    const auto have = reconstructed ? field_names(c, rg) : std::set<std::string>{};
    if (have.count("track_time_tai_ns") && have.count("track_id") && have.count("track_pixel"))
      tracks =
          products::read_table(c.product, rg, {"track_id", "track_pixel"}, "track_time_tai_ns");
    c.page.heading(3, "cam" + std::to_string(cam) + ": " + std::to_string(count) + " images");
    // Frames in time order (the table is sorted by TAI in a finished product).
    std::vector<std::size_t> order(tab.rows());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
      return tab.t_tai_ns[a] < tab.t_tai_ns[b];
    });
    for (std::size_t pick : picks(order.size(), c.options.max_images_per_camera)) {
      const std::size_t row = order[pick];
      const auto image_no = std::uint32_t(tab.column("image_no").values[row]);
      const products::StoredImage im = products::read_image(c.product, cam, image_no);
      cv::Mat grey;
      if (im.encoding == 0) {
        grey = cv::Mat(im.height, im.width, CV_8UC1, const_cast<std::uint8_t*>(im.bytes.data()))
                   .clone();
      } else {
        grey = cv::imdecode(im.bytes, cv::IMREAD_GRAYSCALE);
      }
      const std::string what = "cam" + std::to_string(cam) + " image " + std::to_string(image_no);
      if (grey.empty()) {
        c.note(what + ": its " + std::to_string(im.bytes.size()) + " stored bytes (encoding " +
               std::to_string(im.encoding) + ") do not decode as an image.");
        continue;
      }
      cv::Mat bgr = stretched_bgr(grey);
      std::size_t drawn = 0;
      if (tracks.rows() > 0) {
        const auto& id = tracks.column("track_id").values;
        const auto& px = tracks.column("track_pixel").values;
        // Trails: every track seen in this frame, drawn through its points up to this frame.
        std::map<long long, std::vector<cv::Point2d>> trail;
        std::set<long long> here;
        for (std::size_t i = 0; i < tracks.rows(); ++i) {
          if (tracks.t_tai_ns[i] > im.t_tai_ns) continue;
          const auto k = static_cast<long long>(id[i]);
          if (!std::isfinite(px[2 * i]) || !std::isfinite(px[2 * i + 1])) continue;
          trail[k].push_back({px[2 * i], px[2 * i + 1]});
          if (tracks.t_tai_ns[i] == im.t_tai_ns) here.insert(k);
        }
        for (long long k : here) {
          const auto& pts = trail[k];
          const cv::Scalar colour = bgr_of(cycle_colour(std::size_t(k)));
          for (std::size_t j = 1; j < pts.size(); ++j)
            cv::line(bgr, cv::Point(int(std::lround(pts[j - 1].x)), int(std::lround(pts[j - 1].y))),
                     cv::Point(int(std::lround(pts[j].x)), int(std::lround(pts[j].y))), colour, 1,
                     cv::LINE_AA);
          cv::circle(bgr, cv::Point(int(std::lround(pts.back().x)), int(std::lround(pts.back().y))),
                     8, colour, 2, cv::LINE_AA);
          ++drawn;
        }
      }
      const std::string name =
          "cam" + std::to_string(cam) + "_image_" + std::to_string(image_no) + ".png";
      c.write_image(bgr, name);
      static const char* kEnc[] = {"raw mono8", "PNG", "JPEG"};
      std::string light;
      if (im.illumination & 1) light += " LED";
      if (im.illumination & 2) light += " laser1";
      if (im.illumination & 4) light += " laser2";
      c.page.image(name, bgr.cols, bgr.rows,
                   what + " at " + c.utc(im.t_tai_ns) + " UTC, " + std::to_string(im.width) + "x" +
                       std::to_string(im.height) + " " +
                       (im.encoding >= 0 && im.encoding <= 2 ? kEnc[im.encoding] : "?") +
                       ", light:" + (light.empty() ? " none" : light) +
                       " (display: median to black, 99.95 % point to white, square root between)" +
                       (reconstructed ? ", " + std::to_string(drawn) +
                                            " grain tracks drawn (circle: the grain in this "
                                            "frame, line: its track so far)"
                                      : ""));
    }
  }
}

void section_bed(Context& c, bool reconstructed) {
  c.page.heading(2, "Laser bed profiles", "bed");
  if (!reconstructed) {
    c.note(
        "Bed profiles: the product is not reconstructed (no /reconstruct); run `aosat "
        "reconstruct` on it.");
    return;
  }
  Figure heights = c.pass_figure("bed height from the laser profiles (/reconstruct/cam<N>)");
  Panel hp;
  hp.title = "median bed surface height z_B over each profile";
  hp.y_title = "bed height z_B [mm]";
  std::vector<products::LaserProfile> all;
  for (int cam = 0; cam < products::kCameraCount; ++cam) {
    const std::string g = "/reconstruct/cam" + std::to_string(cam);
    auto profiles = products::read_laser_profiles(c.product, cam);
    all.insert(all.end(), std::make_move_iterator(profiles.begin()),
               std::make_move_iterator(profiles.end()));
    const auto have = field_names(c, g);
    if (!have.count("bed_time_tai_ns") || !have.count("bed_height_z_B") || !have.count("bed_laser"))
      continue;
    const auto t =
        products::read_table(c.product, g, {"bed_height_z_B", "bed_laser"}, "bed_time_tai_ns");
    std::map<int, Series> by_laser;
    for (std::size_t i = 0; i < t.rows(); ++i) {
      const int laser = int(t.column("bed_laser").values[i]);
      auto& s = by_laser[laser];
      s.label = "cam" + std::to_string(cam) + " laser " + std::to_string(laser);
      s.style = plots::Style::kLineAndMarkers;
      s.x.push_back(c.seconds(t.t_tai_ns[i]));
      s.y.push_back(t.column("bed_height_z_B").values[i] * 1e3);
    }
    for (auto& [_, s] : by_laser) {
      s.color = cycle_colour(hp.series.size());
      hp.series.push_back(std::move(s));
    }
  }
  if (hp.series.empty() && all.empty()) {
    c.note("Bed profiles: no laser-lit frame gave a profile in this pass.");
    return;
  }
  if (!hp.series.empty()) {
    heights.panels.push_back(std::move(hp));
    c.figure(heights, "bed_height.png",
             "Bed height: the median height z_B (chamber frame, mm) of the surface points of "
             "each laser profile, per camera and laser sheet.");
  }
  if (all.empty()) return;
  std::sort(all.begin(), all.end(),
            [](const auto& a, const auto& b) { return a.t_tai_ns < b.t_tai_ns; });
  Figure prof;
  prof.title = "laser profiles: first, middle and last of the pass";
  prof.x_title = "position along the sheet s [mm] (laser 1: s = y_B, laser 2: s = -x_B)";
  prof.width_px = c.options.width_px;
  Panel pp;
  pp.title = "surface points on the laser sheet";
  pp.y_title = "z_B [mm]";
  pp.height_px = 300;
  std::size_t k = 0;
  for (std::size_t i : picks(all.size(), 3)) {
    const auto& p = all[i];
    Series s;
    s.label = "cam" + std::to_string(p.camera) + " image " + std::to_string(p.image_no) +
              " laser " + std::to_string(p.laser) + " at " + c.utc(p.t_tai_ns);
    s.color = cycle_colour(k++);
    s.style = plots::Style::kScatter;
    s.marker_radius_px = 2;
    // Profile coordinate of docs/reconstruct.md section 3: s = u . r with u = unit(+Z x n).
    for (std::size_t j = 0; j + 2 < p.points_B_m.size(); j += 3) {
      s.x.push_back((p.laser == 2 ? -p.points_B_m[j] : p.points_B_m[j + 1]) * 1e3);
      s.y.push_back(p.points_B_m[j + 2] * 1e3);
    }
    pp.series.push_back(std::move(s));
  }
  prof.panels.push_back(std::move(pp));
  c.figure(prof, "bed_profiles.png",
           "Laser bed profiles: the surface points triangulated on the laser sheet (chamber "
           "frame, mm) of the first, middle and last profile of the pass.");
}

// ---- twin -----------------------------------------------------------------------------------

void section_twin(Context& c) {
  c.page.heading(2, "Twin against telemetry", "twin");
  const auto runs = products::list_twin_runs(c.product);
  if (runs.empty()) {
    c.note("No twin runs in this product (no /twin): run `aosat twin --pass` on an experiment.");
    return;
  }
  std::size_t k = 0;
  for (const auto& info : runs) {
    const products::TwinRun run =
        products::read_twin_run(c.product, info.experiment_id, info.run_name);
    c.page.heading(3, "experiment " + std::to_string(info.experiment_id) + ", run '" +
                          info.run_name + "' (preset '" + info.preset + "')");
    std::vector<std::vector<std::string>> rows;
    for (const auto& r : info.residuals)
      rows.push_back({r.name, r.unit, std::to_string(r.points), std::to_string(r.gaps),
                      fmt(r.rms_residual), fmt(r.chi2_per_dof), fmt(r.max_abs_normalised)});
    c.page.table(
        {"observable", "units", "points", "gaps", "RMS(obs - twin)", "chi2/dof", "max |r|"}, rows,
        "residual", {"", "", "num", "num", "num", "num", "num"});
    if (run.series.empty()) {
      c.note("Twin run '" + info.run_name + "' of experiment " +
             std::to_string(info.experiment_id) + " holds no matched series.");
      continue;
    }
    c.figure(twin_run_figure(run, false, c.options.width_px),
             "twin_" + std::to_string(info.experiment_id) + "_" + safe_name(info.run_name) + "_" +
                 std::to_string(k++) + ".png",
             "Experiment " + std::to_string(info.experiment_id) + ", twin run '" + info.run_name +
                 "': each observable's telemetry (blue, 1-sigma band) against the twin (orange, "
                 "ensemble band when an ensemble ran), and under it the normalised residual "
                 "(obs - twin) / sigma; multi-channel observables summed over channels, with the "
                 "per-channel RMS residual as a heat strip.");
  }
}

// ---- the folder -----------------------------------------------------------------------------

bool is_earlier_report(const fs::path& dir) {
  std::error_code ec;
  if (fs::is_empty(dir, ec) && !ec) return true;
  std::ifstream in(dir / "index.html");
  std::string head(512, '\0');
  in.read(head.data(), std::streamsize(head.size()));
  head.resize(std::size_t(std::max<std::streamsize>(in.gcount(), 0)));
  return head.find("<meta name=\"generator\" content=\"aosat report\">") != std::string::npos;
}

struct TempFolder {
  fs::path path;
  bool keep = false;
  ~TempFolder() {
    std::error_code ec;
    if (!keep && !path.empty()) fs::remove_all(path, ec);
  }
};

}  // namespace

Written write_report(const fs::path& product, const fs::path& out_dir, const Options& options) {
  if (options.max_images_per_camera > 1000)
    throw ReportError("at most 1000 images per camera, not " +
                      std::to_string(options.max_images_per_camera));
  products::ProductSummary summary;
  try {
    summary = products::read_summary(product);
  } catch (const std::exception& e) {
    throw ReportError(e.what());
  }
  if (!summary.complete)
    throw ReportError("'" + product.string() +
                      "' is an incomplete pass product (complete = 0: its writer stopped before "
                      "finishing it); decode its raw archive again with `aosat ingest` first");

  const fs::path target = fs::absolute(out_dir).lexically_normal();
  const fs::path parent =
      target.has_filename() ? target.parent_path() : target.parent_path().parent_path();
  const std::string leaf = (target.has_filename() ? target : target.parent_path()).filename();
  std::error_code ec;
  if (fs::exists(target, ec) && (!fs::is_directory(target, ec) || !is_earlier_report(target)))
    throw ReportError("'" + out_dir.string() +
                      "' exists and is not an earlier aosat report: refusing to replace it");
  if (!fs::is_directory(parent, ec))
    throw ReportError("cannot write the report into '" + out_dir.string() + "': '" +
                      parent.string() + "' is not a folder");
  TempFolder tmp;
  tmp.path = parent / ("." + leaf + ".report-" + std::to_string(::getpid()) + ".tmp");
  fs::remove_all(tmp.path, ec);
  if (!fs::create_directory(tmp.path, ec))
    throw ReportError("cannot write the report into '" + out_dir.string() + "': cannot create '" +
                      tmp.path.string() + "': " + ec.message());

  Context c{product, tmp.path, options, std::move(summary), HtmlPage(""), {}, 0, 0.0};
  c.t0_tai_ns = c.summary.start_tai_ns;
  c.span_s = double(c.summary.stop_tai_ns - c.summary.start_tai_ns) * 1e-9;
  try {
    c.page = HtmlPage("AOSAT+ pass " + c.summary.pass_id);
    c.page.heading(1, "AOSAT+ pass " + c.summary.pass_id);
    c.page.raw(
        "<nav><a href=\"#pass\">pass</a><a href=\"#timeline\">timeline</a>"
        "<a href=\"#losses\">losses</a><a href=\"#experiments\">experiments</a>"
        "<a href=\"#events\">events</a>"
        "<a href=\"#anomalies\">anomalies</a><a href=\"#telemetry\">telemetry</a>"
        "<a href=\"#spin\">spin</a><a href=\"#cameras\">cameras</a><a href=\"#bed\">bed</a>"
        "<a href=\"#twin\">twin</a></nav>\n");
    const bool reconstructed = products::has_group(product, "/reconstruct");
    const auto anomalies = read_anomalies(c);
    section_summary(c);
    section_timeline(c, anomalies);
    section_losses(c);
    section_experiments(c);
    section_events(c);
    section_anomalies(c, anomalies);
    section_telemetry(c);
    section_spin(c);
    section_cameras(c, reconstructed);
    section_bed(c, reconstructed);
    section_twin(c);
    c.page.paragraph("Written by aosat report from " + product.filename().string() +
                     ". Times: UTC = TAI - " + std::to_string(c.summary.tai_minus_utc_s) +
                     " s. What each figure shows: docs/report.md.");
    const fs::path index = tmp.path / "index.html";
    std::ofstream out(index, std::ios::binary | std::ios::trunc);
    out << c.page.finish();
    out.close();
    if (!out) throw ReportError("cannot write '" + index.string() + "': " + std::strerror(errno));
  } catch (const ReportError&) {
    throw;
  } catch (const std::exception& e) {
    throw ReportError("cannot report on '" + product.string() + "': " + e.what());
  }

  // Into place: an earlier report is moved aside first (a folder cannot be renamed over a
  // non-empty one), then removed.
  fs::path aside;
  if (fs::exists(target, ec)) {
    aside = parent / ("." + leaf + ".old-" + std::to_string(::getpid()));
    fs::remove_all(aside, ec);
    fs::rename(target, aside, ec);
    if (ec) throw ReportError("cannot replace '" + out_dir.string() + "': " + ec.message());
  }
  fs::rename(tmp.path, target, ec);
  if (ec) {
    std::error_code back;
    if (!aside.empty()) fs::rename(aside, target, back);
    throw ReportError("cannot move the report into '" + out_dir.string() + "': " + ec.message());
  }
  tmp.keep = true;
  if (!aside.empty()) fs::remove_all(aside, ec);
  c.written.index_html = target / "index.html";
  return c.written;
}

}  // namespace aosat::report
