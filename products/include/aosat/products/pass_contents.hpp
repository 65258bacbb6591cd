// Typed reads for browsing a pass product whose exact contents are not known in advance (the
// static report, `aosat report`): the fields of a group with their units, the stored bytes of one
// camera image, the laser profiles under /reconstruct/cam<N>, the rejection log, and any group of
// one-dimensional columns as text (for groups later stages add, such as /anomalies, whose columns
// a reader should show without depending on their exact layout). Layout: docs/products.md.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace aosat::products {

// One dataset directly inside a group.
struct FieldInfo {
  std::string name;
  std::string units;      // attribute `units` ("" when absent)
  std::string long_name;  // attribute `long_name`, else `description` ("" when absent)
  std::uint64_t rows = 0;
  std::size_t width = 1;  // values per row (1 scalar, 3 vector, 142 taxels)
  bool numeric = true;    // false: strings (or another non-number type)
};

// The datasets of `group`, by name; empty when the group does not exist. Throws ProductError
// naming the file when it cannot be opened.
std::vector<FieldInfo> list_fields(const std::filesystem::path& path, const std::string& group);
// The child groups of `group`, by name; empty when it does not exist.
std::vector<std::string> list_groups(const std::filesystem::path& path, const std::string& group);

// One stored camera image: the bytes exactly as downlinked (raw mono8: height x width bytes, row
// major; PNG / JPEG: the encoded file) with its table row's metadata.
struct StoredImage {
  int camera = 0;
  std::uint32_t image_no = 0;
  std::int64_t t_tai_ns = 0;
  int encoding = 0;  // 0 raw mono8, 1 PNG, 2 JPEG (ICD section 4, APID 0x060)
  int width = 0, height = 0;
  int illumination = 0;  // bit0 LED, bit1 laser 1, bit2 laser 2
  std::vector<std::uint8_t> bytes;
};
// /images/cam<camera>/image_<image_no as 6 digits>; ProductError naming file and dataset when
// absent or unreadable, or when a raw image's size is not width x height.
StoredImage read_image(const std::filesystem::path& path, int camera, std::uint32_t image_no);

// One laser profile /reconstruct/cam<N>/profile_<image_no>_laser<L>: surface points on the sheet.
struct LaserProfile {
  int camera = 0;
  std::uint32_t image_no = 0;
  int laser = 0;
  std::int64_t t_tai_ns = 0;
  std::vector<double> points_B_m;  // M x 3, chamber (B) frame, metres
};
// Every profile of the camera, in time order; empty when there is none.
std::vector<LaserProfile> read_laser_profiles(const std::filesystem::path& path, int camera);

// One row of the rejection log /losses/rejections (the first 10000 of a pass).
struct Rejection {
  std::string cause;
  std::string context;
  std::int64_t t_ert_ns = 0;
};
std::vector<Rejection> read_rejections(const std::filesystem::path& path);

// Every one-dimensional dataset of a group as text, one string per row and column (numbers as
// the shortest "%.10g" of their physical value, raw * scale_factor; int64 exactly), at most
// max_rows rows. Datasets of another row count than the first column, or with more than one
// column, are left out and named in `skipped`. A missing group gives an empty table.
struct TextTable {
  std::string group;
  std::vector<std::string> columns;
  std::vector<std::vector<std::string>> rows;  // rows[i][j]: row i of columns[j]
  std::uint64_t total_rows = 0;                // before max_rows
  std::vector<std::string> skipped;
};
TextTable read_text_table(const std::filesystem::path& path, const std::string& group,
                          std::size_t max_rows);

}  // namespace aosat::products
