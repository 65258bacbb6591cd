// Typed reads for browsing a pass product (pass_contents.hpp).
#include "aosat/products/pass_contents.hpp"

#include <hdf5.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <regex>
#include <tuple>

#include "aosat/products/pass_product.hpp"
#include "h5util.hpp"

namespace aosat::products {

using h5::Handle;

namespace {

Handle open_file(const std::filesystem::path& path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // our exceptions carry the message
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw ProductError(path.string() + ": no such file");
  const hid_t fid = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (fid < 0)
    throw ProductError(path.string() +
                       ": not a readable HDF5 pass product (or left open by a killed writer: "
                       "h5clear -s it)");
  return Handle(fid, H5Fclose);
}

Handle open_group(hid_t file, const std::string& where, const std::string& group) {
  return h5::group_handle(H5Gopen2(file, group.c_str(), H5P_DEFAULT),
                          where + ": cannot open group " + group);
}

bool is_group(hid_t loc, const std::string& name) {
  H5O_info_t info;
  if (H5Oget_info_by_name(loc, name.c_str(), &info, H5P_DEFAULT) < 0) return false;
  return info.type == H5O_TYPE_GROUP;
}

bool is_dataset(hid_t loc, const std::string& name) {
  H5O_info_t info;
  if (H5Oget_info_by_name(loc, name.c_str(), &info, H5P_DEFAULT) < 0) return false;
  return info.type == H5O_TYPE_DATASET;
}

int rank_of(hid_t dataset) {
  Handle sp = h5::space_handle(H5Dget_space(dataset), "cannot read dataspace");
  return H5Sget_simple_extent_ndims(sp);
}

bool is_string(hid_t dataset) {
  Handle t = h5::type_handle(H5Dget_type(dataset), "cannot read type");
  return H5Tget_class(t) == H5T_STRING;
}

bool is_number(hid_t dataset) {
  Handle t = h5::type_handle(H5Dget_type(dataset), "cannot read type");
  const H5T_class_t c = H5Tget_class(t);
  return c == H5T_INTEGER || c == H5T_FLOAT;
}

bool is_int64(hid_t dataset) {
  Handle t = h5::type_handle(H5Dget_type(dataset), "cannot read type");
  return H5Tget_class(t) == H5T_INTEGER && H5Tget_size(t) == 8 && H5Tget_sign(t) == H5T_SGN_2;
}

// Fixed-length or variable-length strings, one per row.
std::vector<std::string> read_any_strings(hid_t dataset) {
  Handle ftype = h5::type_handle(H5Dget_type(dataset), "cannot read string type");
  if (H5Tis_variable_str(ftype) <= 0) return h5::read_strings(dataset);
  const hsize_t n = h5::row_count(dataset);
  std::vector<char*> ptrs(n, nullptr);
  Handle mtype = h5::type_handle(H5Tcopy(H5T_C_S1), "string type");
  H5Tset_size(mtype, H5T_VARIABLE);
  if (n > 0)
    h5::check_status(H5Dread(dataset, mtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, ptrs.data()),
                     "cannot read strings");
  std::vector<std::string> out;
  out.reserve(n);
  for (char* p : ptrs) out.emplace_back(p != nullptr ? p : "");
  if (n > 0) {
    Handle sp = h5::space_handle(H5Dget_space(dataset), "cannot read dataspace");
    H5Dvlen_reclaim(mtype, sp, H5P_DEFAULT, ptrs.data());
  }
  return out;
}

std::string attr_text(hid_t obj, const std::string& name) {
  if (!h5::has_attr(obj, name)) return "";
  try {
    return h5::read_attr_string(obj, name);
  } catch (const ProductError&) {
    return "";  // an attribute of another type is not a label
  }
}

std::string number_text(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

}  // namespace

std::vector<FieldInfo> list_fields(const std::filesystem::path& path, const std::string& group) {
  const Handle f = open_file(path);
  std::vector<FieldInfo> out;
  if (!h5::link_exists(f, group) || !is_group(f, group)) return out;
  const Handle g = open_group(f, path.string(), group);
  for (const auto& name : h5::child_names(g)) {
    if (!is_dataset(g, name)) continue;
    const Handle d = h5::dataset_handle(H5Dopen2(g, name.c_str(), H5P_DEFAULT),
                                        path.string() + ":" + group + "/" + name);
    FieldInfo fi;
    fi.name = name;
    fi.units = attr_text(d, "units");
    fi.long_name = attr_text(d, "long_name");
    if (fi.long_name.empty()) fi.long_name = attr_text(d, "description");
    fi.numeric = is_number(d);
    const int rank = rank_of(d);
    fi.rows = rank >= 1 ? h5::row_count(d) : 1;
    fi.width = rank >= 2 ? h5::column_count(d) : 1;
    out.push_back(std::move(fi));
  }
  return out;
}

std::vector<std::string> list_groups(const std::filesystem::path& path, const std::string& group) {
  const Handle f = open_file(path);
  std::vector<std::string> out;
  if (!h5::link_exists(f, group) || !is_group(f, group)) return out;
  const Handle g = open_group(f, path.string(), group);
  for (const auto& name : h5::child_names(g))
    if (is_group(g, name)) out.push_back(name);
  return out;
}

StoredImage read_image(const std::filesystem::path& path, int camera, std::uint32_t image_no) {
  const Handle f = open_file(path);
  // The dataset name of products::PassProduct::finish (docs/products.md): image_%06u.
  char leaf[32];
  std::snprintf(leaf, sizeof leaf, "image_%06lu", static_cast<unsigned long>(image_no));
  const std::string name = "/images/cam" + std::to_string(camera) + "/" + leaf;
  const std::string where = path.string() + ":" + name;
  if (!h5::link_exists(f, name)) throw ProductError(where + ": no such image");
  const Handle d = h5::dataset_handle(H5Dopen2(f, name.c_str(), H5P_DEFAULT), where);
  StoredImage im;
  im.camera = camera;
  im.image_no = image_no;
  try {
    im.t_tai_ns = h5::read_attr_i64(d, "time_tai_ns");
    im.encoding = int(h5::read_attr_i64(d, "encoding"));
    im.width = int(h5::read_attr_i64(d, "width"));
    im.height = int(h5::read_attr_i64(d, "height"));
    im.illumination =
        h5::has_attr(d, "illumination") ? int(h5::read_attr_i64(d, "illumination")) : 0;
    Handle sp = h5::space_handle(H5Dget_space(d), where + ": cannot read dataspace");
    const hssize_t n = H5Sget_simple_extent_npoints(sp);
    im.bytes.resize(std::size_t(std::max<hssize_t>(n, 0)));
    if (n > 0)
      h5::check_status(H5Dread(d, H5T_NATIVE_UINT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, im.bytes.data()),
                       "cannot read the image bytes");
  } catch (const ProductError& e) {
    throw ProductError(where + ": " + e.what());
  }
  if (im.encoding == 0 && im.bytes.size() != std::size_t(im.width) * std::size_t(im.height))
    throw ProductError(where + ": raw image of " + std::to_string(im.bytes.size()) +
                       " bytes, not width x height = " + std::to_string(im.width) + " x " +
                       std::to_string(im.height));
  return im;
}

std::vector<LaserProfile> read_laser_profiles(const std::filesystem::path& path, int camera) {
  const Handle f = open_file(path);
  const std::string group = "/reconstruct/cam" + std::to_string(camera);
  std::vector<LaserProfile> out;
  if (!h5::link_exists(f, group)) return out;
  const Handle g = open_group(f, path.string(), group);
  static const std::regex kName(R"(profile_([0-9]+)_laser([0-9]+))");
  for (const auto& name : h5::child_names(g)) {
    std::smatch m;
    if (!std::regex_match(name, m, kName)) continue;
    const std::string where = path.string() + ":" + group + "/" + name;
    const Handle d = h5::dataset_handle(H5Dopen2(g, name.c_str(), H5P_DEFAULT), where);
    if (rank_of(d) != 2 || h5::column_count(d) != 3)
      throw ProductError(where + ": a profile is (M, 3) metres");
    LaserProfile p;
    p.camera = camera;
    p.image_no = std::uint32_t(std::stoul(m[1].str()));
    p.laser = std::stoi(m[2].str());
    try {
      p.t_tai_ns = h5::read_attr_i64(d, "time_tai_ns");
    } catch (const ProductError& e) {
      throw ProductError(where + ": " + e.what());
    }
    p.points_B_m = h5::read_column<double>(d, H5T_NATIVE_DOUBLE);
    out.push_back(std::move(p));
  }
  std::sort(out.begin(), out.end(), [](const LaserProfile& a, const LaserProfile& b) {
    return std::tie(a.t_tai_ns, a.laser) < std::tie(b.t_tai_ns, b.laser);
  });
  return out;
}

std::vector<Rejection> read_rejections(const std::filesystem::path& path) {
  const Handle f = open_file(path);
  std::vector<Rejection> out;
  const std::string g = "/losses/rejections";
  if (!h5::link_exists(f, g + "/t_ert_ns")) return out;
  const std::string where = path.string() + ":" + g;
  const Handle c =
      h5::dataset_handle(H5Dopen2(f, (g + "/cause").c_str(), H5P_DEFAULT), where + "/cause");
  const Handle x =
      h5::dataset_handle(H5Dopen2(f, (g + "/context").c_str(), H5P_DEFAULT), where + "/context");
  const Handle t =
      h5::dataset_handle(H5Dopen2(f, (g + "/t_ert_ns").c_str(), H5P_DEFAULT), where + "/t_ert_ns");
  const auto causes = read_any_strings(c);
  const auto contexts = read_any_strings(x);
  const auto times = h5::read_column<std::int64_t>(t, H5T_NATIVE_INT64);
  if (causes.size() != times.size() || contexts.size() != times.size())
    throw ProductError(where + ": cause, context and t_ert_ns differ in length");
  for (std::size_t i = 0; i < times.size(); ++i) out.push_back({causes[i], contexts[i], times[i]});
  return out;
}

TextTable read_text_table(const std::filesystem::path& path, const std::string& group,
                          std::size_t max_rows) {
  const Handle f = open_file(path);
  TextTable t;
  t.group = group;
  if (!h5::link_exists(f, group) || !is_group(f, group)) return t;
  const Handle g = open_group(f, path.string(), group);
  std::vector<std::vector<std::string>> cols;
  bool first = true;
  for (const auto& name : h5::child_names(g)) {
    if (!is_dataset(g, name)) continue;
    const std::string where = path.string() + ":" + group + "/" + name;
    const Handle d = h5::dataset_handle(H5Dopen2(g, name.c_str(), H5P_DEFAULT), where);
    const int rank = rank_of(d);
    if (rank != 1 || (!is_string(d) && !is_number(d))) {
      t.skipped.push_back(name);
      continue;
    }
    const std::uint64_t rows = h5::row_count(d);
    if (first) {
      t.total_rows = rows;
      first = false;
    } else if (rows != t.total_rows) {
      t.skipped.push_back(name);
      continue;
    }
    std::vector<std::string> text;
    if (is_string(d)) {
      text = read_any_strings(d);
    } else if (is_int64(d)) {
      for (auto v : h5::read_column<std::int64_t>(d, H5T_NATIVE_INT64))
        text.push_back(std::to_string(v));
    } else {
      const double k = h5::has_attr(d, "scale_factor") ? h5::read_attr_f64(d, "scale_factor") : 1;
      for (double v : h5::read_column<double>(d, H5T_NATIVE_DOUBLE))
        text.push_back(number_text(v * k));
    }
    if (text.size() > max_rows) text.resize(max_rows);
    t.columns.push_back(name);
    cols.push_back(std::move(text));
  }
  const std::size_t n = std::min<std::uint64_t>(t.total_rows, max_rows);
  for (std::size_t i = 0; i < n; ++i) {
    std::vector<std::string> row;
    for (const auto& c : cols) row.push_back(i < c.size() ? c[i] : "");
    t.rows.push_back(std::move(row));
  }
  return t;
}

}  // namespace aosat::products
