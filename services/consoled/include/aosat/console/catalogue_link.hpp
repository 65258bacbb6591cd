// The console's only link to stored files: the anomalies of the SQLite catalogue (products/
// catalogue API, docs/catalogue.md), listed read-only and acknowledged through
// Catalogue::acknowledge_anomaly. A missing catalogue is never created and a corrupt one is
// never touched: both are a clear message for the operator.
#pragma once

#include <string>

#include "aosat/console/model.hpp"
#include "aosat/console/server.hpp"

namespace aosat::console {

class CatalogueLink {
 public:
  explicit CatalogueLink(std::string path) : path_(std::move(path)) {}
  // Puts the anomalies of `pass` ("" = every pass) in the model, or the reason it cannot.
  void load(ConsoleModel& model, const std::string& pass) const;
  // 200 acknowledged; 404 unknown id; 409 no catalogue configured; 503 missing or unreadable.
  ActionResult acknowledge(const std::string& id, const std::string& by,
                           const std::string& utc_iso) const;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

}  // namespace aosat::console
