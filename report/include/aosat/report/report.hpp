// The static report of one pass product (`aosat report PASS.h5 --out DIR`): DIR/index.html and
// the PNG figures it links, self-contained (relative links, inline CSS, no script), for a pass
// archive or an email. What each section and figure shows: docs/report.md.
//
// Everything is read through products/ (the typed reads of pass_product.hpp, pass_tables.hpp,
// pass_contents.hpp, twin_match.hpp) and drawn with plots/ (charts) and OpenCV (camera frames).
// A section the product lacks (not reconstructed, no twin run, no /anomalies) is a note on the
// page, never a failure.
#pragma once

#include <cstddef>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace aosat::report {

class ReportError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Options {
  // Camera frames shown per camera: the first, the last and evenly spaced ones between.
  std::size_t max_images_per_camera = 3;
  int width_px = 1200;  // of the charts
  // Rows of a text table (anomalies, rejection log) shown on the page; the page says how many
  // more there are.
  std::size_t max_table_rows = 200;
};

struct Written {
  std::filesystem::path index_html;
  std::vector<std::string> figures;  // PNG file names inside the report folder
  std::vector<std::string> notes;    // what the product lacks, as said on the page
};

// Writes the report of the finished pass product at `product` into the folder `out_dir`. The
// report is made in a temporary folder beside out_dir and renamed into place at the end, so a
// failure leaves nothing half-written; an existing out_dir that holds an earlier report (or
// nothing) is replaced, any other existing out_dir is refused. Throws ReportError naming the file
// and what is wrong: no such file, not a pass product, an incomplete product (a killed ingest),
// unreadable contents, an unwritable folder.
Written write_report(const std::filesystem::path& product, const std::filesystem::path& out_dir,
                     const Options& options = {});

// Text for HTML element content and quoted attribute values: & < > " ' escaped, bytes that are
// not valid UTF-8 and control characters (but tab and newline) replaced by U+FFFD.
std::string html_escape(std::string_view text);

}  // namespace aosat::report
