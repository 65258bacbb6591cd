// PassReader: the pass product (pass_product.cpp, docs/products.md) read back as ingest types.
#include "aosat/products/pass_reader.hpp"

#include <hdf5.h>

#include <algorithm>
#include <cstring>
#include <map>
#include <numeric>

#include "h5util.hpp"
#include "loss_counters.hpp"

namespace aosat::products {

using h5::Handle;

namespace {

// The provenance columns every stream and camera table carries (pass_product.cpp).
constexpr const char* kProvenance[] = {"time_tai_ns", "sclk_ticks", "t_ert_ns",
                                       "vc",          "playback",   "sequence_count"};

std::string group_of(const ingest::StreamDef& s) {
  return std::string(s.tag ? "/events/" : "/telemetry/") + s.name;
}

bool is_signed(ingest::ScalarType t) {
  using ingest::ScalarType;
  return t == ScalarType::kI8 || t == ScalarType::kI16 || t == ScalarType::kI32 ||
         t == ScalarType::kI64;
}
bool is_float(ingest::ScalarType t) {
  return t == ingest::ScalarType::kF32 || t == ingest::ScalarType::kF64;
}

Handle open_dataset(hid_t loc, const std::string& name, const std::string& where) {
  if (!h5::link_exists(loc, name)) throw ProductError(where + ": missing dataset '" + name + "'");
  return h5::dataset_handle(H5Dopen2(loc, name.c_str(), H5P_DEFAULT),
                            where + ": cannot open dataset '" + name + "'");
}

// The stored column must have the dictionary's scalar type (class, sign, size) and width, or the
// values could not come back exactly.
void check_field(hid_t ds, const ingest::FieldDef& f, const std::string& where) {
  Handle ftype = h5::type_handle(H5Dget_type(ds), where + ": type of '" + f.name + "'");
  const H5T_class_t cls = H5Tget_class(ftype);
  const std::size_t size = H5Tget_size(ftype);
  const bool ok_class = is_float(f.type) ? cls == H5T_FLOAT : cls == H5T_INTEGER;
  const bool ok_sign = is_float(f.type) || (H5Tget_sign(ftype) == H5T_SGN_2) == is_signed(f.type);
  if (!ok_class || !ok_sign || size != h5::scalar_bytes(f.type))
    throw ProductError(where + ": field '" + f.name +
                       "' is stored with another type than the dictionary declares");
  const hsize_t cols = h5::column_count(ds);
  if (cols != f.count)
    throw ProductError(where + ": field '" + f.name + "' has " + std::to_string(cols) +
                       " values per row, the dictionary " + std::to_string(f.count));
}

template <typename T>
std::vector<T> read_rows(hid_t ds, hid_t mem_type, hsize_t rows, hsize_t width) {
  std::vector<T> out(rows * width);
  if (rows == 0) return out;
  Handle fspace = h5::space_handle(H5Dget_space(ds), "dataspace");
  hsize_t start[2] = {0, 0}, count[2] = {rows, width};
  h5::check_status(H5Sselect_hyperslab(fspace, H5S_SELECT_SET, start, nullptr, count, nullptr),
                   "cannot select rows");
  const int rank = H5Sget_simple_extent_ndims(fspace);
  Handle mspace = h5::space_handle(H5Screate_simple(rank, count, nullptr), "memory space");
  h5::check_status(H5Dread(ds, mem_type, mspace, fspace, H5P_DEFAULT, out.data()),
                   "cannot read dataset");
  return out;
}

// Raw bytes of `rows` rows of a field column, in the dictionary's native type.
std::vector<std::uint8_t> read_field_bytes(hid_t ds, const ingest::FieldDef& f, hsize_t rows) {
  const std::size_t elem = h5::scalar_bytes(f.type);
  std::vector<std::uint8_t> out(rows * f.count * elem);
  if (rows == 0) return out;
  Handle fspace = h5::space_handle(H5Dget_space(ds), "dataspace");
  const int rank = H5Sget_simple_extent_ndims(fspace);
  hsize_t start[2] = {0, 0}, count[2] = {rows, f.count};
  h5::check_status(H5Sselect_hyperslab(fspace, H5S_SELECT_SET, start, nullptr, count, nullptr),
                   "cannot select rows");
  Handle mspace = h5::space_handle(H5Screate_simple(rank, count, nullptr), "memory space");
  h5::check_status(H5Dread(ds, h5::native_type(f.type), mspace, fspace, H5P_DEFAULT, out.data()),
                   "cannot read field '" + f.name + "'");
  return out;
}

template <typename T>
T load(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

// One stored element back to the decoder's FieldValue alternative for its type.
ingest::FieldValue to_value(ingest::ScalarType type, const std::uint8_t* p) {
  using ingest::ScalarType;
  switch (type) {
    case ScalarType::kU8:
      return std::uint64_t{load<std::uint8_t>(p)};
    case ScalarType::kU16:
      return std::uint64_t{load<std::uint16_t>(p)};
    case ScalarType::kU32:
      return std::uint64_t{load<std::uint32_t>(p)};
    case ScalarType::kU64:
      return std::uint64_t{load<std::uint64_t>(p)};
    case ScalarType::kI8:
      return std::int64_t{load<std::int8_t>(p)};
    case ScalarType::kI16:
      return std::int64_t{load<std::int16_t>(p)};
    case ScalarType::kI32:
      return std::int64_t{load<std::int32_t>(p)};
    case ScalarType::kI64:
      return std::int64_t{load<std::int64_t>(p)};
    case ScalarType::kF32:
      return static_cast<double>(load<float>(p));
    case ScalarType::kF64:
      return load<double>(p);
  }
  return std::uint64_t{0};
}

// Provenance columns of a stream or camera table, over its first `rows` rows.
struct ProvenanceRows {
  std::vector<std::int64_t> tai, ert;
  std::vector<std::uint64_t> sclk;
  std::vector<std::uint8_t> vc, playback;
  std::vector<std::uint16_t> seq;
};

ProvenanceRows read_provenance(hid_t g, hsize_t rows, const std::string& where) {
  ProvenanceRows p;
  Handle t = open_dataset(g, "time_tai_ns", where);
  Handle s = open_dataset(g, "sclk_ticks", where);
  Handle e = open_dataset(g, "t_ert_ns", where);
  Handle v = open_dataset(g, "vc", where);
  Handle b = open_dataset(g, "playback", where);
  Handle q = open_dataset(g, "sequence_count", where);
  p.tai = read_rows<std::int64_t>(t, H5T_NATIVE_INT64, rows, 1);
  p.sclk = read_rows<std::uint64_t>(s, H5T_NATIVE_UINT64, rows, 1);
  p.ert = read_rows<std::int64_t>(e, H5T_NATIVE_INT64, rows, 1);
  p.vc = read_rows<std::uint8_t>(v, H5T_NATIVE_UINT8, rows, 1);
  p.playback = read_rows<std::uint8_t>(b, H5T_NATIVE_UINT8, rows, 1);
  p.seq = read_rows<std::uint16_t>(q, H5T_NATIVE_UINT16, rows, 1);
  return p;
}

ingest::Provenance provenance_at(const ProvenanceRows& p, std::size_t i) {
  ingest::Provenance from;
  from.t_ert_ns = p.ert[i];
  from.vc = p.vc[i];
  from.playback = p.playback[i] != 0;
  from.sequence_count = p.seq[i];
  return from;  // packet_hash: not stored in the product
}

// Rows every listed column of a group holds: while a SWMR writer appends, the columns of one
// group can differ by the rows of one flush; only complete rows are read.
hsize_t complete_rows(hid_t g, const std::vector<std::string>& columns, const std::string& where) {
  hsize_t n = 0;
  bool first = true;
  for (const auto& c : columns) {
    Handle d = open_dataset(g, c, where);
    const hsize_t r = h5::row_count(d);
    n = first ? r : std::min(n, r);
    first = false;
  }
  return n;
}

}  // namespace

struct PassReader::Impl {
  std::filesystem::path path;
  std::string what;  // "product 'x.h5'"
  Handle file;
  PassInfo info;
  bool complete = false;
  bool opened_swmr = false;
  std::vector<ingest::StreamDef> streams;
  std::vector<std::string> unknown_groups;
};

PassReader::PassReader(const std::filesystem::path& path,
                       const std::vector<ingest::StreamDef>& dictionary)
    : impl_(std::make_unique<Impl>()) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  auto& m = *impl_;
  m.path = path;
  m.what = "product '" + path.string() + "'";
  const std::string cannot = "cannot open " + m.what;
  std::error_code ec;
  if (!std::filesystem::exists(path, ec))
    throw ProductError(cannot + ": No such file or directory");
  if (H5Fis_hdf5(path.c_str()) <= 0) throw ProductError(cannot + ": not an HDF5 file");
  hid_t fid = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (fid < 0) {
    // A killed SWMR writer leaves the file flagged open-for-write (../shared/STACK.md).
    Handle fapl = h5::plist_handle(H5Pcreate(H5P_FILE_ACCESS), cannot);
    H5Pset_libver_bounds(fapl, H5F_LIBVER_LATEST, H5F_LIBVER_LATEST);
    fid = H5Fopen(path.c_str(), H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, fapl);
    m.opened_swmr = fid >= 0;
  }
  m.file = h5::file_handle(fid, cannot + ": HDF5 cannot open it");
  try {
    if (!h5::has_attr(m.file, "format"))
      throw ProductError("no 'format' attribute: not a pass product");
    m.complete = h5::has_attr(m.file, "complete") && h5::read_attr_i64(m.file, "complete") == 1;
    m.info.pass_id = h5::read_attr_string(m.file, "pass_id");
    m.info.station = h5::read_attr_string(m.file, "station");
    m.info.software_version = h5::read_attr_string(m.file, "software_version");
    m.info.dictionary = h5::read_attr_string(m.file, "dictionary");
    if (h5::has_attr(m.file, "tai_minus_utc_s"))
      m.info.tai_minus_utc_s = h5::read_attr_i64(m.file, "tai_minus_utc_s");
    std::map<std::string, bool> known;
    for (const auto& s : dictionary) {
      const std::string g = group_of(s);
      known[g] = true;
      if (!h5::link_exists(m.file, g)) continue;
      Handle grp = h5::group_handle(H5Gopen2(m.file, g.c_str(), H5P_DEFAULT), "cannot open " + g);
      for (const auto& f : s.fields) {
        Handle d = open_dataset(grp, f.name, g);
        check_field(d, f, g);
      }
      m.streams.push_back(s);
    }
    for (const char* root : {"/telemetry", "/events"}) {
      if (!h5::link_exists(m.file, root)) continue;
      Handle top = h5::group_handle(H5Gopen2(m.file, root, H5P_DEFAULT), root);
      for (const auto& name : h5::child_names(top)) {
        const std::string g = std::string(root) + "/" + name;
        if (!known.count(g)) m.unknown_groups.push_back(g);
      }
    }
  } catch (const ProductError& e) {
    throw ProductError(cannot + ": " + e.what());
  }
}

PassReader::~PassReader() = default;

const std::filesystem::path& PassReader::path() const {
  return impl_->path;
}
const PassInfo& PassReader::info() const {
  return impl_->info;
}
bool PassReader::complete() const {
  return impl_->complete;
}
bool PassReader::opened_swmr() const {
  return impl_->opened_swmr;
}
const std::vector<ingest::StreamDef>& PassReader::streams() const {
  return impl_->streams;
}
const std::vector<std::string>& PassReader::unknown_groups() const {
  return impl_->unknown_groups;
}

std::vector<ingest::Sample> PassReader::samples(std::size_t stream) const {
  const auto& m = *impl_;
  if (stream >= m.streams.size())
    throw ProductError(m.what + ": no stream #" + std::to_string(stream));
  const auto& def = m.streams[stream];
  const std::string g = group_of(def);
  const std::string where = m.what + " " + g;
  try {
    Handle grp = h5::group_handle(H5Gopen2(m.file, g.c_str(), H5P_DEFAULT), "cannot open " + g);
    std::vector<std::string> cols(std::begin(kProvenance), std::end(kProvenance));
    for (const auto& f : def.fields) cols.push_back(f.name);
    const hsize_t rows = complete_rows(grp, cols, g);
    const auto prov = read_provenance(grp, rows, g);
    std::vector<std::vector<std::uint8_t>> fields;
    for (const auto& f : def.fields) {
      Handle d = open_dataset(grp, f.name, g);
      fields.push_back(read_field_bytes(d, f, rows));
    }
    // sclk_residual_ns: absent from products written before 2026-12-22 (read as 0)
    std::vector<std::int32_t> residual;
    if (h5::link_exists(grp, "sclk_residual_ns")) {
      Handle d = open_dataset(grp, "sclk_residual_ns", g);
      residual = read_rows<std::int32_t>(d, H5T_NATIVE_INT32, rows, 1);
    }
    std::vector<ingest::Sample> out(rows);
    const std::size_t values = def.value_count();
    for (std::size_t i = 0; i < rows; ++i) {
      auto& s = out[i];
      s.sclk_ticks = prov.sclk[i];
      s.t_tai_ns = prov.tai[i];
      if (i < residual.size()) s.sclk_residual_ns = residual[i];
      s.from = provenance_at(prov, i);
      s.values.reserve(values);
      for (std::size_t k = 0; k < def.fields.size(); ++k) {
        const auto& f = def.fields[k];
        const std::size_t elem = h5::scalar_bytes(f.type);
        const std::uint8_t* row = fields[k].data() + i * f.count * elem;
        for (std::uint32_t j = 0; j < f.count; ++j)
          s.values.push_back(to_value(f.type, row + j * elem));
      }
    }
    return out;
  } catch (const ProductError& e) {
    throw ProductError("cannot read " + where + ": " + e.what());
  }
}

std::vector<ingest::DecodedImage> PassReader::images() const {
  const auto& m = *impl_;
  std::vector<ingest::DecodedImage> out;
  for (int cam = 0; cam < kCameraCount; ++cam) {
    const std::string g = "/images/cam" + std::to_string(cam);
    if (!h5::link_exists(m.file, g)) continue;
    try {
      Handle grp = h5::group_handle(H5Gopen2(m.file, g.c_str(), H5P_DEFAULT), "cannot open " + g);
      const bool staging = h5::link_exists(grp, "staging_bytes");
      std::vector<std::string> cols(std::begin(kProvenance), std::end(kProvenance));
      for (const char* c :
           {"image_no", "exposure_us", "illumination", "encoding", "width", "height", "byte_count"})
        cols.emplace_back(c);
      if (staging) cols.emplace_back("staging_byte_offset");
      const hsize_t rows = complete_rows(grp, cols, g);
      const auto prov = read_provenance(grp, rows, g);
      auto col_u64 = [&](const char* name) {
        Handle d = open_dataset(grp, name, g);
        return read_rows<std::uint64_t>(d, H5T_NATIVE_UINT64, rows, 1);  // converted by HDF5
      };
      const auto image_no = col_u64("image_no");
      const auto exposure = col_u64("exposure_us");
      const auto illum = col_u64("illumination");
      const auto enc = col_u64("encoding");
      const auto width = col_u64("width");
      const auto height = col_u64("height");
      const auto byte_count = col_u64("byte_count");
      // out_of_range: absent from products written before 2026-12-22 (read as 0)
      const auto flagged = h5::link_exists(grp, "out_of_range") ? col_u64("out_of_range")
                                                                : std::vector<std::uint64_t>{};
      // Bytes: concatenated while the pass runs, one dataset per image (attribute row) after.
      std::vector<std::uint8_t> staged;
      std::vector<std::uint64_t> offsets;
      std::map<std::int64_t, std::string> dataset_of_row;
      if (staging) {
        offsets = col_u64("staging_byte_offset");
        Handle b = open_dataset(grp, "staging_bytes", g);
        staged = read_rows<std::uint8_t>(b, H5T_NATIVE_UINT8, h5::row_count(b), 1);
      } else {
        for (const auto& name : h5::child_names(grp)) {
          if (name.rfind("image_", 0) != 0) continue;
          Handle d = open_dataset(grp, name, g);
          if (h5::has_attr(d, "row")) dataset_of_row[h5::read_attr_i64(d, "row")] = name;
        }
      }
      for (std::size_t i = 0; i < rows; ++i) {
        ingest::DecodedImage img;
        img.camera = static_cast<std::uint8_t>(cam);
        img.image_no = static_cast<std::uint32_t>(image_no[i]);
        img.exposure_us = static_cast<std::uint32_t>(exposure[i]);
        img.illumination = static_cast<std::uint8_t>(illum[i]);
        img.encoding = static_cast<std::uint8_t>(enc[i]);
        img.width = static_cast<std::uint16_t>(width[i]);
        img.height = static_cast<std::uint16_t>(height[i]);
        img.out_of_range = i < flagged.size() && flagged[i] != 0;
        img.sclk_ticks = prov.sclk[i];
        img.t_tai_ns = prov.tai[i];
        img.from = provenance_at(prov, i);
        const std::string row = g + " row " + std::to_string(i);
        if (staging) {
          // The offset column is flushed with the row; the bytes before it: a row whose bytes
          // are not all there yet is the end of what is readable.
          if (offsets[i] + byte_count[i] > staged.size()) break;
          img.bytes.assign(
              staged.begin() + static_cast<std::ptrdiff_t>(offsets[i]),
              staged.begin() + static_cast<std::ptrdiff_t>(offsets[i] + byte_count[i]));
        } else {
          const auto it = dataset_of_row.find(static_cast<std::int64_t>(i));
          if (it == dataset_of_row.end())
            throw ProductError("no image dataset for row " + std::to_string(i));
          Handle d = open_dataset(grp, it->second, g);
          Handle space = h5::space_handle(H5Dget_space(d), it->second);
          const auto n = static_cast<std::uint64_t>(H5Sget_simple_extent_npoints(space));
          if (n != byte_count[i])
            throw ProductError(it->second + " holds " + std::to_string(n) + " bytes, byte_count " +
                               std::to_string(byte_count[i]));
          img.bytes.resize(n);
          if (n > 0)
            h5::check_status(
                H5Dread(d, H5T_NATIVE_UINT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, img.bytes.data()),
                "cannot read " + row);
        }
        out.push_back(std::move(img));
      }
    } catch (const ProductError& e) {
      throw ProductError("cannot read " + m.what + " " + g + ": " + e.what());
    }
  }
  return out;
}

ingest::TimeCorrelation PassReader::time_correlation() const {
  const auto& m = *impl_;
  ingest::TimeCorrelation fit;
  fit.tai_minus_utc_ns = m.info.tai_minus_utc_s * 1'000'000'000LL;
  const std::string g = "/time_correlation/segments";
  if (!h5::link_exists(m.file, g)) return fit;
  try {
    Handle grp = h5::group_handle(H5Gopen2(m.file, g.c_str(), H5P_DEFAULT), "cannot open " + g);
    const hsize_t rows = complete_rows(grp,
                                       {"sclk0_ticks", "tai0_ns", "rate", "sclk_first_ticks",
                                        "sclk_last_ticks", "points", "rms_residual_ns"},
                                       g);
    auto u64 = [&](const char* n) {
      Handle d = open_dataset(grp, n, g);
      return read_rows<std::uint64_t>(d, H5T_NATIVE_UINT64, rows, 1);
    };
    auto f64 = [&](const char* n) {
      Handle d = open_dataset(grp, n, g);
      return read_rows<double>(d, H5T_NATIVE_DOUBLE, rows, 1);
    };
    Handle t = open_dataset(grp, "tai0_ns", g);
    const auto tai0 = read_rows<std::int64_t>(t, H5T_NATIVE_INT64, rows, 1);
    const auto sclk0 = u64("sclk0_ticks"), first = u64("sclk_first_ticks"),
               last = u64("sclk_last_ticks"), points = u64("points");
    const auto rate = f64("rate"), rms = f64("rms_residual_ns");
    for (std::size_t i = 0; i < rows; ++i)
      fit.segments.push_back({sclk0[i], tai0[i], rate[i], first[i], last[i],
                              static_cast<std::uint32_t>(points[i]), rms[i]});
  } catch (const ProductError& e) {
    throw ProductError("cannot read " + m.what + " " + g + ": " + e.what());
  }
  return fit;
}

ingest::DecodeStats PassReader::stats() const {
  const auto& m = *impl_;
  ingest::DecodeStats s;
  try {
    if (h5::link_exists(m.file, "/losses/cause")) {
      Handle c = open_dataset(m.file, "/losses/cause", "/losses");
      Handle n = open_dataset(m.file, "/losses/count", "/losses");
      const auto causes = h5::read_strings(c);
      const auto counts = h5::read_column<std::uint64_t>(n, H5T_NATIVE_UINT64);
      for (std::size_t i = 0; i < causes.size() && i < counts.size(); ++i)
        for (std::size_t k = 0; k < ingest::kRejectCauseCount; ++k)
          if (causes[i] == ingest::reject_cause_name(static_cast<ingest::RejectCause>(k)))
            s.rejected[k] = counts[i];
    }
    if (h5::link_exists(m.file, "/losses/link/name")) {
      Handle c = open_dataset(m.file, "/losses/link/name", "/losses/link");
      Handle n = open_dataset(m.file, "/losses/link/value", "/losses/link");
      const auto names = h5::read_strings(c);
      const auto values = h5::read_column<std::uint64_t>(n, H5T_NATIVE_UINT64);
      for (std::size_t i = 0; i < names.size() && i < values.size(); ++i) {
        for (const auto& [name, member] : losses::link_fields())
          if (names[i] == name) s.*member = values[i];
        for (int vc = 0; vc < 8; ++vc)
          if (names[i] == losses::frames_vc_name(vc)) s.frames_per_vc[vc] = values[i];
      }
    }
  } catch (const ProductError& e) {
    throw ProductError("cannot read " + m.what + " /losses: " + e.what());
  }
  return s;
}

std::vector<PassRecord> PassReader::timeline(
    const std::vector<std::vector<ingest::Sample>>& samples,
    const std::vector<ingest::DecodedImage>& images, PassOrder order) {
  std::vector<PassRecord> out;
  const bool by_tai = order == PassOrder::kGeneration;
  for (std::size_t s = 0; s < samples.size(); ++s)
    for (std::size_t i = 0; i < samples[s].size(); ++i) {
      const auto& x = samples[s][i];
      out.push_back({by_tai ? x.t_tai_ns : x.from.t_ert_ns, static_cast<int>(s), i});
    }
  for (std::size_t i = 0; i < images.size(); ++i)
    out.push_back({by_tai ? images[i].t_tai_ns : images[i].from.t_ert_ns, -1, i});
  // Stable: equal times keep stream order and, within a stream, stored order.
  std::stable_sort(out.begin(), out.end(),
                   [](const PassRecord& a, const PassRecord& b) { return a.t_ns < b.t_ns; });
  return out;
}

}  // namespace aosat::products
