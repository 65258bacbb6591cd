#include "aosat/console/catalogue_link.hpp"

#include <filesystem>

#include "aosat/products/catalogue.hpp"

namespace aosat::console {

void CatalogueLink::load(ConsoleModel& model, const std::string& pass) const {
  if (path_.empty()) return;
  if (!std::filesystem::exists(path_)) {
    model.set_catalogue_anomalies({}, "catalogue " + path_ + " does not exist (yet)");
    return;
  }
  try {
    products::Catalogue cat(path_, products::CatalogueAccess::kReadOnly);
    std::vector<AnomalyView> rows;
    for (auto& r : cat.anomalies(pass))
      rows.push_back({r.anomaly, r.acknowledged, r.acknowledged_by, "catalogue"});
    model.set_catalogue_anomalies(rows, "");
  } catch (const std::exception& e) {
    model.set_catalogue_anomalies({}, "catalogue " + path_ + ": " + e.what());
  }
}

ActionResult CatalogueLink::acknowledge(const std::string& id, const std::string& by,
                                        const std::string& utc_iso) const {
  if (path_.empty()) return {409, "no catalogue configured ([console] catalogue)"};
  if (!std::filesystem::exists(path_)) return {503, "catalogue " + path_ + " does not exist"};
  try {
    // Read-only first: a file that is not a catalogue is refused before it is opened for writing
    // (a read-write open would create or upgrade the schema).
    {
      products::Catalogue probe(path_, products::CatalogueAccess::kReadOnly);
      bool known = false;
      for (const auto& r : probe.anomalies())
        if (r.anomaly.id == id) known = true;
      if (!known) return {404, path_ + ": no anomaly '" + id + "'"};
    }
    products::Catalogue cat(path_);
    if (!cat.acknowledge_anomaly(id, by, utc_iso))
      return {404, path_ + ": no anomaly '" + id + "'"};
  } catch (const std::exception& e) {
    return {503, "catalogue " + path_ + ": " + e.what()};
  }
  return {200, "acknowledged in " + path_};
}

}  // namespace aosat::console
