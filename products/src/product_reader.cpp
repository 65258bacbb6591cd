// Reading a pass product back: counts, coverage and losses, for `aosat info` and the catalogue.
#include <hdf5.h>

#include <algorithm>
#include <cstring>
#include <set>
#include <tuple>

#include "aosat/products/pass_product.hpp"
#include "experiment_table.hpp"
#include "h5util.hpp"

namespace aosat::products {

using h5::Handle;

std::uint64_t ProductSummary::samples_total() const {
  std::uint64_t n = 0;
  for (const auto& s : streams) n += s.samples;
  return n;
}

namespace {

Handle open_dataset(hid_t loc, const std::string& name) {
  return h5::dataset_handle(H5Dopen2(loc, name.c_str(), H5P_DEFAULT), "missing dataset " + name);
}

void summarize_streams(hid_t file, const std::string& root, ProductSummary& out) {
  if (!h5::link_exists(file, root)) return;
  Handle top = h5::group_handle(H5Gopen2(file, root.c_str(), H5P_DEFAULT), "cannot open " + root);
  for (const auto& name : h5::child_names(top)) {
    Handle g = h5::group_handle(H5Gopen2(top, name.c_str(), H5P_DEFAULT),
                                "cannot open " + root + "/" + name);
    StreamSummary s;
    s.name = name;
    s.group = root + "/" + name;
    if (h5::has_attr(g, "apid")) s.apid = static_cast<std::uint16_t>(h5::read_attr_i64(g, "apid"));
    Handle t = open_dataset(g, "time_tai_ns");
    const auto tai = h5::read_column<std::int64_t>(t, H5T_NATIVE_INT64);
    if (tai.empty()) continue;
    s.samples = tai.size();
    const auto [mn, mx] = std::minmax_element(tai.begin(), tai.end());
    s.first_tai_ns = *mn;
    s.last_tai_ns = *mx;
    // Packets: the samples of one packet share its provenance (VC, ERT, sequence count).
    Handle e = open_dataset(g, "t_ert_ns");
    Handle q = open_dataset(g, "sequence_count");
    Handle v = open_dataset(g, "vc");
    const auto ert = h5::read_column<std::int64_t>(e, H5T_NATIVE_INT64);
    const auto seq = h5::read_column<std::uint16_t>(q, H5T_NATIVE_UINT16);
    const auto vc = h5::read_column<std::uint8_t>(v, H5T_NATIVE_UINT8);
    std::set<std::tuple<std::uint8_t, std::int64_t, std::uint16_t>> packets;
    for (std::size_t i = 0; i < tai.size() && i < ert.size() && i < seq.size() && i < vc.size();
         ++i)
      packets.emplace(vc[i], ert[i], seq[i]);
    s.packets = packets.size();
    out.streams.push_back(std::move(s));
  }
}

}  // namespace

ProductSummary read_summary(const std::filesystem::path& path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  ProductSummary out;
  out.path = path.string();
  const std::string what = "cannot open product '" + path.string() + "'";
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw ProductError(what + ": No such file or directory");
  if (H5Fis_hdf5(path.c_str()) <= 0) throw ProductError(what + ": not an HDF5 file");
  hid_t fid = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (fid < 0) {
    // A killed SWMR writer leaves the superblock flagged "open for write": a normal open fails
    // (../shared/STACK.md) but a SWMR read open works.
    Handle fapl = h5::plist_handle(H5Pcreate(H5P_FILE_ACCESS), what);
    H5Pset_libver_bounds(fapl, H5F_LIBVER_LATEST, H5F_LIBVER_LATEST);
    fid = H5Fopen(path.c_str(), H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, fapl);
    out.opened_swmr = fid >= 0;
  }
  Handle file = h5::file_handle(fid, what + ": HDF5 cannot open it");
  try {
    if (!h5::has_attr(file, "format"))
      throw ProductError("no 'format' attribute: not a pass product");
    out.complete = h5::has_attr(file, "complete") && h5::read_attr_i64(file, "complete") == 1;
    out.pass_id = h5::read_attr_string(file, "pass_id");
    out.station = h5::read_attr_string(file, "station");
    out.software_version = h5::read_attr_string(file, "software_version");
    out.dictionary = h5::read_attr_string(file, "dictionary");
    if (h5::has_attr(file, "tai_minus_utc_s"))
      out.tai_minus_utc_s = h5::read_attr_i64(file, "tai_minus_utc_s");
    summarize_streams(file, "/telemetry", out);
    summarize_streams(file, "/events", out);
    bool any = false;
    for (const auto& s : out.streams) {
      if (!any || s.first_tai_ns < out.start_tai_ns) out.start_tai_ns = s.first_tai_ns;
      if (!any || s.last_tai_ns > out.stop_tai_ns) out.stop_tai_ns = s.last_tai_ns;
      any = true;
    }
    for (int cam = 0; cam < kCameraCount; ++cam) {
      const std::string g = "/images/cam" + std::to_string(cam);
      if (!h5::link_exists(file, g + "/time_tai_ns")) continue;
      Handle t = open_dataset(file, g + "/time_tai_ns");
      const auto tai = h5::read_column<std::int64_t>(t, H5T_NATIVE_INT64);
      out.images_by_camera[cam] = tai.size();
      out.images += tai.size();
      for (auto v : tai) {
        if (!any || v < out.start_tai_ns) out.start_tai_ns = v;
        if (!any || v > out.stop_tai_ns) out.stop_tai_ns = v;
        any = true;
      }
    }
    if (h5::link_exists(file, "/losses/cause")) {
      Handle c = open_dataset(file, "/losses/cause");
      Handle n = open_dataset(file, "/losses/count");
      const auto causes = h5::read_strings(c);
      const auto counts = h5::read_column<std::uint64_t>(n, H5T_NATIVE_UINT64);
      for (std::size_t i = 0; i < causes.size() && i < counts.size(); ++i)
        out.rejected_by_cause[causes[i]] = counts[i];
    }
    if (h5::link_exists(file, "/losses/link/name")) {
      Handle c = open_dataset(file, "/losses/link/name");
      Handle n = open_dataset(file, "/losses/link/value");
      const auto names = h5::read_strings(c);
      const auto values = h5::read_column<std::uint64_t>(n, H5T_NATIVE_UINT64);
      for (std::size_t i = 0; i < names.size() && i < values.size(); ++i)
        out.link_counters[names[i]] = values[i];
    }
    if (h5::link_exists(file, "/losses/rejections/t_ert_ns")) {
      Handle r = open_dataset(file, "/losses/rejections/t_ert_ns");
      out.rejections_logged = h5::row_count(r);
    }
    if (h5::link_exists(file, "/time_correlation/segments/tai0_ns")) {
      Handle r = open_dataset(file, "/time_correlation/segments/tai0_ns");
      out.time_correlation_segments = h5::row_count(r);
    }
    if (auto stored = experiment_table::read(file)) {
      out.experiments = std::move(*stored);
      out.experiments_stored = true;
    } else {
      out.experiments = derive_experiments(
          experiment_table::read_inputs(file, out.start_tai_ns, out.stop_tai_ns));
    }
  } catch (const ProductError& e) {
    throw ProductError(what + ": " + e.what());
  }
  return out;
}

std::vector<Experiment> read_experiments(const std::filesystem::path& path, bool* stored) {
  auto s = read_summary(path);
  if (stored != nullptr) *stored = s.experiments_stored;
  return std::move(s.experiments);
}

}  // namespace aosat::products
