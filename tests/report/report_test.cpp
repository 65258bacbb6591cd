// report::write_report and report::html_escape on products this test writes itself: hostile text
// from the product (pass id, station, stream and field names, descriptions, anomaly rows) reaches
// the page only escaped; the sections a product lacks become notes; a /anomalies group of any
// one-dimensional columns is listed row by row; an existing folder is replaced only when it holds
// an earlier report.
#include <hdf5.h>
#include <hdf5_hl.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "aosat/products/pass_product.hpp"
#include "aosat/report/report.hpp"
#include "temp_dir.hpp"

using aosat::testing::TempDir;
namespace fs = std::filesystem;
using namespace aosat;

namespace {

const std::string kHostile = "<script>alert(\"x&y\")</script>'";
const std::string kHostileEscaped = "&lt;script&gt;alert(&quot;x&amp;y&quot;)&lt;/script&gt;&#39;";

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// A finished product with one stream of 30 samples at 10 Hz (a gap of 1 s after sample 19), its
// pass id, station, stream name and field description all hostile.
void make_product(const fs::path& path) {
  ingest::StreamDef st{
      "PEN<b>",
      0x040,
      std::nullopt,
      {ingest::FieldDef{"force_n", ingest::ScalarType::kF32, 1, "N", 1.0, {}, {}, kHostile},
       ingest::FieldDef{"gyro", ingest::ScalarType::kF32, 3, "rad/s", 1.0, {}, {}, "body"}}};
  products::PassProduct p(path, {kHostile, "station & " + kHostile, "v", "d", 37}, {st});
  for (int i = 0; i < 30; ++i) {
    ingest::Sample s;
    s.sclk_ticks = 65536ull * (1000 + i);
    s.t_tai_ns = 1'000'000'000'000LL + i * 100'000'000LL + (i >= 20 ? 1'000'000'000LL : 0);
    s.values = {double(i), 0.1, 0.2, 0.3};
    p.add_sample(st, s);
  }
  p.finish();
}

// An /anomalies group laid out as `aosat check` writes it (start and stop times, strings,
// numbers; fewer columns), written here with plain HDF5 so the report's reading stays tolerant.
void add_anomalies(const fs::path& path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  REQUIRE(f >= 0);
  const hid_t g = H5Gcreate2(f, "/anomalies", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  REQUIRE(g >= 0);
  const long long t[2] = {1'000'000'000'000LL + 500'000'000LL,
                          1'000'000'000'000LL + 2'500'000'000LL};
  const hsize_t n = 2;
  REQUIRE(H5LTmake_dataset(g, "start_tai_ns", 1, &n, H5T_NATIVE_LLONG, t) >= 0);
  const long long stop[2] = {t[0] + 100'000'000LL, t[1]};
  REQUIRE(H5LTmake_dataset(g, "stop_tai_ns", 1, &n, H5T_NATIVE_LLONG, stop) >= 0);
  const double severity[2] = {2.0, 3.5};
  REQUIRE(H5LTmake_dataset_double(g, "severity", 1, &n, severity) >= 0);
  // Fixed-length strings of 64 bytes.
  const hid_t st = H5Tcopy(H5T_C_S1);
  H5Tset_size(st, 64);
  char text[2][64] = {};
  std::snprintf(text[0], 64, "%s", "PEN force above limit");
  std::snprintf(text[1], 64, "%s", kHostile.c_str());
  const hid_t sp = H5Screate_simple(1, &n, nullptr);
  const hid_t d = H5Dcreate2(g, "what", st, sp, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  REQUIRE(H5Dwrite(d, st, H5S_ALL, H5S_ALL, H5P_DEFAULT, text) >= 0);
  H5Dclose(d);
  H5Sclose(sp);
  H5Tclose(st);
  H5Gclose(g);
  H5Fclose(f);
}

}  // namespace

TEST_CASE("html_escape: markup, quotes, control bytes and broken UTF-8", "[report]") {
  CHECK(report::html_escape(kHostile) == kHostileEscaped);
  CHECK(report::html_escape("a\tb\nc") == "a\tb\nc");
  CHECK(report::html_escape(std::string("x\0y\x1b", 4)) == "x\xEF\xBF\xBDy\xEF\xBF\xBD");
  // Valid UTF-8 passes; a lone continuation byte, an overlong '<' and a surrogate do not.
  CHECK(report::html_escape("\xC2\xB5m 10\xE2\x80\xAF"
                            "N") ==
        "\xC2\xB5m 10\xE2\x80\xAF"
        "N");
  CHECK(report::html_escape("\x80") == "\xEF\xBF\xBD");
  CHECK(report::html_escape("\xC0\xBC") == "\xEF\xBF\xBD\xEF\xBF\xBD");
  CHECK(report::html_escape("\xED\xA0\x80") == "\xEF\xBF\xBD\xEF\xBF\xBD\xEF\xBF\xBD");
}

TEST_CASE("write_report: product text only escaped, lacking sections as notes", "[report]") {
  const TempDir d("report-lib");
  const fs::path h5 = d / "pass.h5";
  make_product(h5);
  const fs::path out = d / "r";
  const report::Written w = report::write_report(h5, out);
  CHECK(w.index_html == fs::absolute(out) / "index.html");
  const std::string html = slurp(out / "index.html");
  CHECK(html.find(kHostile) == std::string::npos);
  CHECK(html.find("<script") == std::string::npos);
  CHECK(html.find("<title>AOSAT+ pass " + kHostileEscaped + "</title>") != std::string::npos);
  CHECK(html.find("station &amp; " + kHostileEscaped) != std::string::npos);
  CHECK(html.find("<td class=\"name\">PEN&lt;b&gt;</td>") != std::string::npos);
  CHECK(html.find("<td class=\"samples\">30</td>") != std::string::npos);
  // The stream's figure file name is made safe; the page links it.
  CHECK(fs::exists(out / "telemetry_PEN_b_.png"));
  CHECK(html.find("src=\"telemetry_PEN_b_.png\"") != std::string::npos);
  // No images, no reconstruction, no twin, no anomalies, no rejections, no experiments.
  const std::vector<std::string> expect = {
      "No experiments in this pass.",
      "No /anomalies group in this product",
      "Spin state: the product is not reconstructed",
      "No camera images in this pass.",
      "Bed profiles: the product is not reconstructed",
      "No twin runs in this product",
  };
  for (const auto& e : expect) {
    INFO(e);
    CHECK(html.find(e) != std::string::npos);
    CHECK(std::any_of(w.notes.begin(), w.notes.end(),
                      [&](const std::string& n) { return n.rfind(e, 0) == 0; }));
  }
  CHECK(html.find("No rejections in this pass.") != std::string::npos);
  CHECK(w.figures == std::vector<std::string>{"timeline.png", "telemetry_PEN_b_.png"});
}

TEST_CASE("write_report: an /anomalies group is listed row by row, escaped", "[report]") {
  const TempDir d("report-anomalies");
  const fs::path h5 = d / "pass.h5";
  make_product(h5);
  add_anomalies(h5);
  const fs::path out = d / "r";
  report::write_report(h5, out);
  const std::string html = slurp(out / "index.html");
  CHECK(html.find("No /anomalies group") == std::string::npos);
  // Columns by name (HDF5 lists them in name order), with the UTC of the time column first.
  CHECK(html.find("<th>UTC</th><th>severity</th><th>start_tai_ns</th><th>stop_tai_ns</th>"
                  "<th>what</th>") != std::string::npos);
  // 1000.5 s after the TAI epoch 2000-01-01T12:00:00 TAI is 12:16:40.5 TAI, 12:16:03.5 UTC.
  CHECK(html.find(
            "<tr class=\"anomaly\"><td>2000-01-01T12:16:03.500Z</td><td>2</td>"
            "<td>1000500000000</td><td>1000600000000</td><td>PEN force above limit</td></tr>") !=
        std::string::npos);
  CHECK(html.find("<tr class=\"anomaly\"><td>2000-01-01T12:16:05.500Z</td><td>3.5</td>"
                  "<td>1002500000000</td><td>1002500000000</td><td>" +
                  kHostileEscaped + "</td></tr>") != std::string::npos);
  // Both are on the timeline: its figure has an "anomalies" row (drawn, not checked here).
  CHECK(fs::exists(out / "timeline.png"));
  CHECK(html.find(kHostile) == std::string::npos);
}

TEST_CASE("write_report: replaces an earlier report, refuses any other folder", "[report]") {
  const TempDir d("report-folder");
  const fs::path h5 = d / "pass.h5";
  make_product(h5);
  const fs::path out = d / "r";
  report::write_report(h5, out);
  std::ofstream(out / "stale.png") << "old";
  report::write_report(h5, out);
  CHECK_FALSE(fs::exists(out / "stale.png"));  // the whole folder was replaced
  CHECK(fs::exists(out / "index.html"));
  std::size_t n = 0;
  for (const auto& e : fs::directory_iterator(d.path())) {
    ++n;
    CHECK(e.path().filename().string().find(".tmp") == std::string::npos);
  }
  CHECK(n == 2);  // pass.h5 and r

  const fs::path other = d / "other";
  fs::create_directory(other);
  std::ofstream(other / "notes.txt") << "mine";
  CHECK_THROWS_WITH(report::write_report(h5, other),
                    Catch::Contains("not an earlier aosat report"));
  CHECK(slurp(other / "notes.txt") == "mine");
  // An empty folder is taken.
  const fs::path empty = d / "empty";
  fs::create_directory(empty);
  report::write_report(h5, empty);
  CHECK(fs::exists(empty / "index.html"));
  // An incomplete product (a killed ingest leaves complete = 0) is refused, naming the file.
  const fs::path part = d / "part.h5";
  {
    ingest::StreamDef st{
        "PWR",
        0x0A0,
        std::nullopt,
        {ingest::FieldDef{"v", ingest::ScalarType::kF32, 1, "V", 1.0, {}, {}, ""}}};
    products::PassProduct p(part, {"P", "s", "v", "d", 37}, {st});
    ingest::Sample s;
    s.t_tai_ns = 1'000'000'000'000LL;
    s.values = {1.0};
    p.add_sample(st, s);
    p.flush();
  }  // no finish()
  CHECK_THROWS_WITH(report::write_report(part, d / "p"),
                    Catch::Contains(part.string()) && Catch::Contains("incomplete"));
  CHECK_FALSE(fs::exists(d / "p"));
}
