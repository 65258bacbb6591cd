// Bed library catalogue in SQLite (bed_catalogue.hpp).
#include "aosat/products/bed_catalogue.hpp"

#include <sqlite3.h>

#include "aosat/products/pass_product.hpp"

namespace aosat::products {
namespace {

constexpr const char* kSchema = R"(
CREATE TABLE IF NOT EXISTS beds (
  key TEXT PRIMARY KEY,
  checkpoint_file TEXT NOT NULL,
  spin_rpm REAL NOT NULL,
  bed_top_z_B_m REAL NOT NULL,
  grains INTEGER NOT NULL,
  preset TEXT NOT NULL,
  region TEXT NOT NULL,
  materials_hash TEXT NOT NULL,
  created_utc TEXT NOT NULL,
  scene_text TEXT NOT NULL
);)";

class Statement {
 public:
  Statement(sqlite3* db, const char* sql, const std::string& where) : db_(db) {
    if (sqlite3_prepare_v2(db, sql, -1, &st_, nullptr) != SQLITE_OK)
      throw ProductError(where + ": " + sqlite3_errmsg(db));
  }
  ~Statement() { sqlite3_finalize(st_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  sqlite3_stmt* get() const { return st_; }
  void text(int i, const std::string& v) {
    sqlite3_bind_text(st_, i, v.c_str(), int(v.size()), SQLITE_TRANSIENT);
  }

 private:
  sqlite3* db_;
  sqlite3_stmt* st_ = nullptr;
};

std::string column_text(sqlite3_stmt* st, int i) {
  const auto* p = sqlite3_column_text(st, i);
  return p ? reinterpret_cast<const char*>(p) : "";
}

BedEntry row(sqlite3_stmt* st) {
  BedEntry e;
  e.key = column_text(st, 0);
  e.checkpoint_file = column_text(st, 1);
  e.spin_rpm = sqlite3_column_double(st, 2);
  e.bed_top_z_B_m = sqlite3_column_double(st, 3);
  e.grains = std::uint64_t(sqlite3_column_int64(st, 4));
  e.preset = column_text(st, 5);
  e.region = column_text(st, 6);
  e.materials_hash = column_text(st, 7);
  e.created_utc = column_text(st, 8);
  e.scene_text = column_text(st, 9);
  return e;
}

constexpr const char* kColumns =
    "key, checkpoint_file, spin_rpm, bed_top_z_B_m, grains, preset, region, materials_hash, "
    "created_utc, scene_text";

}  // namespace

BedCatalogue::BedCatalogue(const std::filesystem::path& library_dir)
    : path_(library_dir / "beds.sqlite") {
  std::error_code ec;
  std::filesystem::create_directories(library_dir, ec);
  if (ec)
    throw ProductError(library_dir.string() + ": cannot create the bed library: " + ec.message());
  if (sqlite3_open(path_.c_str(), &db_) != SQLITE_OK) {
    const std::string msg = db_ ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    db_ = nullptr;
    throw ProductError(path_.string() + ": cannot open the bed catalogue: " + msg);
  }
  sqlite3_busy_timeout(db_, 5000);  // two replays may share a library
  char* err = nullptr;
  if (sqlite3_exec(db_, kSchema, nullptr, nullptr, &err) != SQLITE_OK) {
    const std::string msg = err ? err : "?";
    sqlite3_free(err);
    sqlite3_close(db_);
    db_ = nullptr;
    throw ProductError(path_.string() + ": not a bed catalogue: " + msg);
  }
}

BedCatalogue::~BedCatalogue() {
  sqlite3_close(db_);
}

std::optional<BedEntry> BedCatalogue::find(const std::string& key) const {
  const std::string sql = std::string("SELECT ") + kColumns + " FROM beds WHERE key = ?1";
  Statement st(db_, sql.c_str(), path_.string());
  st.text(1, key);
  if (sqlite3_step(st.get()) == SQLITE_ROW) return row(st.get());
  return std::nullopt;
}

void BedCatalogue::add(const BedEntry& e) {
  const std::string sql = std::string("INSERT OR REPLACE INTO beds (") + kColumns +
                          ") VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)";
  Statement st(db_, sql.c_str(), path_.string());
  st.text(1, e.key);
  st.text(2, e.checkpoint_file);
  sqlite3_bind_double(st.get(), 3, e.spin_rpm);
  sqlite3_bind_double(st.get(), 4, e.bed_top_z_B_m);
  sqlite3_bind_int64(st.get(), 5, sqlite3_int64(e.grains));
  st.text(6, e.preset);
  st.text(7, e.region);
  st.text(8, e.materials_hash);
  st.text(9, e.created_utc);
  st.text(10, e.scene_text);
  if (sqlite3_step(st.get()) != SQLITE_DONE)
    throw ProductError(path_.string() + ": cannot record bed " + e.key + ": " +
                       sqlite3_errmsg(db_));
}

std::vector<BedEntry> BedCatalogue::list() const {
  const std::string sql = std::string("SELECT ") + kColumns + " FROM beds ORDER BY key";
  Statement st(db_, sql.c_str(), path_.string());
  std::vector<BedEntry> out;
  while (sqlite3_step(st.get()) == SQLITE_ROW) out.push_back(row(st.get()));
  return out;
}

}  // namespace aosat::products
