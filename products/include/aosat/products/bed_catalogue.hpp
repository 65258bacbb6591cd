// The twin's bed library catalogue: settled-bed checkpoints made by the twin on first use and
// reused by every later replay with the same key (spin rate, bed height, region, preset,
// materials). One SQLite file in the library folder beside the checkpoint files
// (docs/catalogue.md "Bed library"); the checkpoints themselves never go into git.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

struct sqlite3;

namespace aosat::products {

struct BedEntry {
  std::string key;              // what the bed was made for (bed_library_key)
  std::string checkpoint_file;  // file name inside the library folder
  double spin_rpm = 0.0;        // spin it settled at
  double bed_top_z_B_m = 0.0;   // measured bed height it was trimmed to (body frame z)
  std::uint64_t grains = 0;
  std::string preset;
  std::string region;  // box of the scene, "x0 y0 z0 x1 y1 z1" (m)
  std::string materials_hash;
  std::string created_utc;
  std::string scene_text;  // the settling scene
};

class BedCatalogue {
 public:
  // Opens (creating) library/beds.sqlite. Throws ProductError naming the file.
  explicit BedCatalogue(const std::filesystem::path& library_dir);
  ~BedCatalogue();
  BedCatalogue(const BedCatalogue&) = delete;
  BedCatalogue& operator=(const BedCatalogue&) = delete;

  std::optional<BedEntry> find(const std::string& key) const;
  void add(const BedEntry& entry);  // replaces an entry of the same key
  std::vector<BedEntry> list() const;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  ::sqlite3* db_ = nullptr;
};

}  // namespace aosat::products
