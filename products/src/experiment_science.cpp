// /reconstruct/experiments/<id>/ of the pass product (docs/reconstruct.md section 5).
#include "aosat/products/experiment_science.hpp"

#include <hdf5.h>
#include <hdf5_hl.h>

#include <algorithm>
#include <set>

#include "aosat/products/pass_product.hpp"
#include "h5util.hpp"

namespace aosat::products {

namespace {

constexpr const char* kGroup = "/reconstruct/experiments";

void describe(hid_t obj, const std::string& units, const std::string& description) {
  h5::write_attr_string(obj, "units", units);
  h5::write_attr_string(obj, "long_name", description);
}

void write_one(hid_t parent, const ExperimentScience& e, const std::string& where) {
  const std::string name = std::to_string(e.experiment_id);
  h5::Handle g =
      h5::group_handle(H5Gcreate2(parent, name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                       "cannot create " + where);
  h5::write_attr_u64(g, "experiment_id", e.experiment_id);
  h5::write_attr_i64(g, "kind", e.kind);
  h5::write_attr_string(g, "kind_name", e.kind_name);
  h5::write_attr_i64(g, "start_tai_ns", e.start_tai_ns);
  h5::write_attr_i64(g, "stop_tai_ns", e.stop_tai_ns);
  h5::write_attr_string(g, "analysis", e.analysis);
  h5::write_attr_string(g, "status", e.status);
  h5::write_attr_string(g, "summary", e.summary);
  h5::write_attr_string(g, "method", e.method);
  std::set<std::string> names;
  for (const auto& s : e.scalars) {
    if (!names.insert(s.name).second)
      throw ProductError(where + ": scalar '" + s.name + "' given twice");
    h5::write_attr_f64(g, s.name, s.value);
  }
  h5::Handle time_ds;
  if (!e.time_tai_ns.empty()) {
    h5::write_fixed(g, "time_tai_ns", H5T_NATIVE_INT64, e.time_tai_ns.data(), e.time_tai_ns.size());
    time_ds = h5::dataset_handle(H5Dopen2(g, "time_tai_ns", H5P_DEFAULT), where + "/time_tai_ns");
    describe(time_ds, "ns", "TAI ns since 2000-01-01T12:00:00 TAI");
    h5::check_status(H5DSset_scale(time_ds, "time_tai_ns"), where + ": cannot make a time scale");
  }
  for (const auto& s : e.series) {
    const std::string path = where + "/" + s.name;
    if (s.name == "time_tai_ns" || !names.insert(s.name).second)
      throw ProductError(path + ": name given twice");
    const std::size_t cols = std::max<std::size_t>(s.columns, 1);
    if (s.values.size() % cols != 0)
      throw ProductError(path + ": " + std::to_string(s.values.size()) +
                         " values do not fill rows of " + std::to_string(cols));
    const std::size_t rows = s.values.size() / cols;
    const bool timed = s.on_time_scale && !e.time_tai_ns.empty();
    if (timed && rows != e.time_tai_ns.size())
      throw ProductError(path + ": " + std::to_string(rows) + " rows for " +
                         std::to_string(e.time_tai_ns.size()) + " times");
    h5::write_fixed(g, s.name, H5T_NATIVE_DOUBLE, s.values.data(), rows, cols > 1 ? cols : 0);
    h5::Handle ds = h5::dataset_handle(H5Dopen2(g, s.name.c_str(), H5P_DEFAULT), path);
    describe(ds, s.units, s.description);
    if (timed && rows > 0)
      h5::check_status(H5DSattach_scale(ds, time_ds, 0), path + ": cannot attach the time scale");
  }
}

}  // namespace

void write_experiment_science(const std::filesystem::path& pass_h5,
                              const std::vector<ExperimentScience>& science) {
  const std::string file = pass_h5.string();
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  h5::Handle f = h5::file_handle(H5Fopen(file.c_str(), H5F_ACC_RDWR, H5P_DEFAULT),
                                 "cannot open product '" + file + "' for writing");
  if (h5::link_exists(f, kGroup))
    h5::check_status(H5Ldelete(f, kGroup, H5P_DEFAULT), file + ": cannot replace " + kGroup);
  h5::Handle lcpl = h5::plist_handle(H5Pcreate(H5P_LINK_CREATE), "link property list");
  H5Pset_create_intermediate_group(lcpl, 1);
  h5::Handle g = h5::group_handle(H5Gcreate2(f, kGroup, lcpl, H5P_DEFAULT, H5P_DEFAULT),
                                  file + ": cannot create " + kGroup);
  h5::write_attr_string(g, "description",
                        "science products per experiment (docs/reconstruct.md section 5)");
  std::set<std::uint32_t> ids;
  for (const auto& e : science) {
    const std::string where = file + ": " + kGroup + "/" + std::to_string(e.experiment_id);
    if (!ids.insert(e.experiment_id).second) throw ProductError(where + ": experiment given twice");
    write_one(g, e, std::string(kGroup) + "/" + std::to_string(e.experiment_id));
  }
  h5::check_status(H5Fflush(f, H5F_SCOPE_GLOBAL), file + ": cannot flush");
}

std::vector<ExperimentScienceSummary> read_experiment_science(
    const std::filesystem::path& pass_h5) {
  const std::string file = pass_h5.string();
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  h5::Handle f = h5::file_handle(H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT),
                                 "cannot open product '" + file + "'");
  std::vector<ExperimentScienceSummary> out;
  if (!h5::link_exists(f, kGroup)) return out;
  h5::Handle g = h5::group_handle(H5Gopen2(f, kGroup, H5P_DEFAULT), file + ": " + kGroup);
  for (const auto& name : h5::child_names(g)) {
    h5::Handle e =
        h5::group_handle(H5Gopen2(g, name.c_str(), H5P_DEFAULT), file + ": " + kGroup + "/" + name);
    ExperimentScienceSummary s;
    s.experiment_id = static_cast<std::uint32_t>(h5::read_attr_i64(e, "experiment_id"));
    s.analysis = h5::read_attr_string(e, "analysis");
    s.status = h5::read_attr_string(e, "status");
    s.summary = h5::read_attr_string(e, "summary");
    out.push_back(std::move(s));
  }
  std::sort(out.begin(), out.end(),
            [](const auto& a, const auto& b) { return a.experiment_id < b.experiment_id; });
  return out;
}

}  // namespace aosat::products
