// Typed table reads of a pass product (pass_tables.hpp).
#include "aosat/products/pass_tables.hpp"

#include <hdf5.h>

#include <algorithm>
#include <set>

#include "aosat/products/pass_product.hpp"
#include "h5util.hpp"

namespace aosat::products {

using h5::Handle;

const TableColumn& Table::column(const std::string& name) const {
  const auto it = columns.find(name);
  if (it == columns.end()) throw ProductError(group + ": no column " + name);
  return it->second;
}

namespace {

Handle open_product(const std::filesystem::path& path) {
  if (!std::filesystem::exists(path)) throw ProductError(path.string() + ": no such file");
  const hid_t fid = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (fid < 0)
    throw ProductError(path.string() +
                       ": not a readable HDF5 pass product (or left open by a killed writer: "
                       "h5clear -s it)");
  return Handle(fid, H5Fclose);
}

}  // namespace

bool has_group(const std::filesystem::path& path, const std::string& group) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // our exceptions carry the message
  const Handle f = open_product(path);
  return h5::link_exists(f, group);
}

std::vector<std::string> dataset_names(const std::filesystem::path& path,
                                       const std::string& group) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const Handle f = open_product(path);
  std::vector<std::string> out;
  if (!h5::link_exists(f, group)) return out;
  const Handle g =
      h5::group_handle(H5Gopen2(f, group.c_str(), H5P_DEFAULT), path.string() + ":" + group);
  for (const auto& name : h5::child_names(g)) {
    H5O_info_t info;
    if (H5Oget_info_by_name(g, name.c_str(), &info, H5P_DEFAULT) >= 0 &&
        info.type == H5O_TYPE_DATASET)
      out.push_back(name);
  }
  std::sort(out.begin(), out.end());
  return out;
}

Table read_table(const std::filesystem::path& path, const std::string& group,
                 const std::vector<std::string>& fields, const std::string& time_field,
                 bool missing_ok) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // our exceptions carry the message
  const Handle f = open_product(path);
  Table t;
  t.group = group;
  const std::string where = path.string() + ":" + group;
  if (!h5::link_exists(f, group)) {
    if (missing_ok) return t;
    throw ProductError(where + ": no such group");
  }
  auto open = [&](const std::string& name) {
    const std::string p = group + "/" + name;
    if (!h5::link_exists(f, p)) throw ProductError(where + ": no dataset " + name);
    return h5::dataset_handle(H5Dopen2(f, p.c_str(), H5P_DEFAULT), where + "/" + name);
  };
  {
    const Handle d = open(time_field);
    t.t_tai_ns = h5::read_column<std::int64_t>(d, H5T_NATIVE_INT64);
  }
  for (const auto& name : fields) {
    const Handle d = open(name);
    TableColumn c;
    c.width = h5::column_count(d);
    c.values = h5::read_column<double>(d, H5T_NATIVE_DOUBLE);
    if (h5::row_count(d) != t.t_tai_ns.size())
      throw ProductError(where + "/" + name + ": " + std::to_string(h5::row_count(d)) +
                         " rows against " + std::to_string(t.t_tai_ns.size()) + " times");
    if (h5::has_attr(d, "scale_factor")) {
      const double k = h5::read_attr_f64(d, "scale_factor");
      for (double& v : c.values) v *= k;
    }
    if (h5::has_attr(d, "units")) c.units = h5::read_attr_string(d, "units");
    const double k = h5::has_attr(d, "scale_factor") ? h5::read_attr_f64(d, "scale_factor") : 1.0;
    if (h5::has_attr(d, "dictionary_min"))
      c.dictionary_min = h5::read_attr_f64(d, "dictionary_min") * k;
    if (h5::has_attr(d, "dictionary_max"))
      c.dictionary_max = h5::read_attr_f64(d, "dictionary_max") * k;
    if (c.dictionary_min && c.dictionary_max && *c.dictionary_min > *c.dictionary_max)
      std::swap(c.dictionary_min, c.dictionary_max);  // a negative scale_factor
    t.columns.emplace(name, std::move(c));
  }
  return t;
}

bool is_provenance_column(const std::string& name) {
  static const std::set<std::string> names = {"time_tai_ns", "sclk_ticks",  "sclk_residual_ns",
                                              "t_ert_ns",    "vc",          "sequence_count",
                                              "playback",    "out_of_range"};
  return names.count(name) != 0;
}

}  // namespace aosat::products
