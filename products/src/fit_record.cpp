// The fit's evaluation record (SQLite) and its report in the pass product, /fits/<name>
// (fit_record.hpp, docs/fit.md "Product layout").
#include "aosat/products/fit_record.hpp"

#include <hdf5.h>
#include <sqlite3.h>

#include <cstring>

#include "aosat/products/pass_product.hpp"
#include "h5util.hpp"

namespace aosat::products {

using h5::Handle;

namespace {

constexpr const char* kSchema = R"(
CREATE TABLE IF NOT EXISTS fit (
  name TEXT PRIMARY KEY,
  fingerprint TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS evaluations (
  idx INTEGER PRIMARY KEY,
  x_key BLOB NOT NULL UNIQUE,
  x_text TEXT NOT NULL,
  chi2 REAL NOT NULL,
  points INTEGER NOT NULL,
  stage TEXT NOT NULL,
  wall_time_s REAL NOT NULL,
  payload BLOB NOT NULL
);
CREATE TABLE IF NOT EXISTS fits (
  name TEXT NOT NULL,
  created_utc TEXT NOT NULL,
  passes TEXT NOT NULL,
  experiments TEXT NOT NULL,
  parameters TEXT NOT NULL,
  preset TEXT NOT NULL,
  ensemble INTEGER NOT NULL,
  chi2 REAL NOT NULL,
  points INTEGER NOT NULL,
  evaluations INTEGER NOT NULL,
  result TEXT NOT NULL
);)";

class Statement {
 public:
  Statement(sqlite3* db, const char* sql, const std::string& where) {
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
  void blob(int i, const std::vector<double>& v) {
    // a zero-length blob is bound as an empty (not NULL) value
    static const char kEmpty = 0;
    const void* p = v.empty() ? static_cast<const void*>(&kEmpty) : v.data();
    sqlite3_bind_blob(st_, i, p, int(v.size() * sizeof(double)), SQLITE_TRANSIENT);
  }

 private:
  sqlite3_stmt* st_ = nullptr;
};

std::string column_text(sqlite3_stmt* st, int i) {
  const auto* p = sqlite3_column_text(st, i);
  return p ? reinterpret_cast<const char*>(p) : "";
}
std::vector<double> column_doubles(sqlite3_stmt* st, int i) {
  const int bytes = sqlite3_column_bytes(st, i);
  std::vector<double> v(std::size_t(bytes) / sizeof(double));
  if (!v.empty()) std::memcpy(v.data(), sqlite3_column_blob(st, i), v.size() * sizeof(double));
  return v;
}
std::string x_text(const std::vector<double>& x) {
  std::string s;
  char buf[40];
  for (double v : x) {
    std::snprintf(buf, sizeof buf, "%.17g", v);
    s += (s.empty() ? "" : ",") + std::string(buf);
  }
  return s;
}

}  // namespace

FitRecord::FitRecord(const std::filesystem::path& file, const std::string& fit_name,
                     const std::string& fingerprint)
    : path_(file) {
  if (sqlite3_open(path_.c_str(), &db_) != SQLITE_OK) {
    const std::string msg = db_ ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close_v2(db_);
    db_ = nullptr;
    throw ProductError(path_.string() + ": cannot open the fit record: " + msg);
  }
  sqlite3_busy_timeout(db_, 5000);
  char* err = nullptr;
  if (sqlite3_exec(db_, kSchema, nullptr, nullptr, &err) != SQLITE_OK) {
    const std::string msg = err ? err : "?";
    sqlite3_free(err);
    sqlite3_close_v2(db_);
    db_ = nullptr;
    throw ProductError(path_.string() + ": not a fit record: " + msg);
  }
  const std::string where = path_.string();
  Statement q(db_, "SELECT fingerprint FROM fit WHERE name = ?", where);
  q.text(1, fit_name);
  if (sqlite3_step(q.get()) == SQLITE_ROW) {
    const std::string stored = column_text(q.get(), 0);
    if (stored != fingerprint) {
      sqlite3_close_v2(db_);
      db_ = nullptr;
      throw ProductError(where + ": the record of fit '" + fit_name +
                         "' is of another fit (recorded: " + stored + "; now: " + fingerprint +
                         "): give another --name or remove the record");
    }
  } else {
    Statement ins(db_, "INSERT INTO fit (name, fingerprint) VALUES (?, ?)", where);
    ins.text(1, fit_name);
    ins.text(2, fingerprint);
    if (sqlite3_step(ins.get()) != SQLITE_DONE) {
      const std::string msg = sqlite3_errmsg(db_);
      sqlite3_close_v2(db_);
      db_ = nullptr;
      throw ProductError(where + ": cannot write the fit record: " + msg);
    }
  }
}

// sqlite3_close_v2 throughout: a refusal closes the handle while a Statement of its scope is still
// alive; close_v2 frees it once that statement is finalized (sqlite.org/c3ref/close.html), where
// sqlite3_close would fail with SQLITE_BUSY and leak the connection.
FitRecord::~FitRecord() {
  sqlite3_close_v2(db_);
}

std::optional<RecordedEvaluation> FitRecord::find(const std::vector<double>& x) const {
  Statement q(db_,
              "SELECT idx, chi2, points, stage, wall_time_s, payload FROM evaluations WHERE "
              "x_key = ?",
              path_.string());
  q.blob(1, x);
  if (sqlite3_step(q.get()) != SQLITE_ROW) return std::nullopt;
  RecordedEvaluation e;
  e.index = sqlite3_column_int64(q.get(), 0);
  e.x = x;
  e.chi2 = sqlite3_column_double(q.get(), 1);
  e.points = std::uint64_t(sqlite3_column_int64(q.get(), 2));
  e.stage = column_text(q.get(), 3);
  e.wall_time_s = sqlite3_column_double(q.get(), 4);
  e.payload = column_doubles(q.get(), 5);
  return e;
}

void FitRecord::add(const RecordedEvaluation& e) {
  Statement q(db_,
              "INSERT OR REPLACE INTO evaluations (idx, x_key, x_text, chi2, points, stage, "
              "wall_time_s, payload) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
              path_.string());
  sqlite3_bind_int64(q.get(), 1, e.index);
  q.blob(2, e.x);
  q.text(3, x_text(e.x));
  sqlite3_bind_double(q.get(), 4, e.chi2);
  sqlite3_bind_int64(q.get(), 5, sqlite3_int64(e.points));
  q.text(6, e.stage);
  sqlite3_bind_double(q.get(), 7, e.wall_time_s);
  q.blob(8, e.payload);
  // autocommit: the row is durable (rollback journal, synchronous FULL) when step returns
  if (sqlite3_step(q.get()) != SQLITE_DONE)
    throw ProductError(path_.string() + ": cannot record evaluation " + std::to_string(e.index) +
                       ": " + sqlite3_errmsg(db_));
}

std::vector<RecordedEvaluation> FitRecord::all() const {
  Statement q(db_,
              "SELECT idx, x_key, chi2, points, stage, wall_time_s, payload FROM evaluations "
              "ORDER BY idx",
              path_.string());
  std::vector<RecordedEvaluation> out;
  while (sqlite3_step(q.get()) == SQLITE_ROW) {
    RecordedEvaluation e;
    e.index = sqlite3_column_int64(q.get(), 0);
    e.x = column_doubles(q.get(), 1);
    e.chi2 = sqlite3_column_double(q.get(), 2);
    e.points = std::uint64_t(sqlite3_column_int64(q.get(), 3));
    e.stage = column_text(q.get(), 4);
    e.wall_time_s = sqlite3_column_double(q.get(), 5);
    e.payload = column_doubles(q.get(), 6);
    out.push_back(std::move(e));
  }
  return out;
}

std::uint64_t FitRecord::count() const {
  Statement q(db_, "SELECT COUNT(*) FROM evaluations", path_.string());
  return sqlite3_step(q.get()) == SQLITE_ROW ? std::uint64_t(sqlite3_column_int64(q.get(), 0)) : 0;
}

void FitRecord::add_summary(const FitSummaryRow& r) {
  Statement q(db_,
              "INSERT INTO fits (name, created_utc, passes, experiments, parameters, preset, "
              "ensemble, chi2, points, evaluations, result) VALUES (?,?,?,?,?,?,?,?,?,?,?)",
              path_.string());
  q.text(1, r.name);
  q.text(2, r.created_utc);
  q.text(3, r.passes);
  q.text(4, r.experiments);
  q.text(5, r.parameters);
  q.text(6, r.preset);
  sqlite3_bind_int(q.get(), 7, r.ensemble);
  sqlite3_bind_double(q.get(), 8, r.chi2);
  sqlite3_bind_int64(q.get(), 9, sqlite3_int64(r.points));
  sqlite3_bind_int64(q.get(), 10, sqlite3_int64(r.evaluations));
  q.text(11, r.result_text);
  if (sqlite3_step(q.get()) != SQLITE_DONE)
    throw ProductError(path_.string() + ": cannot write the fits table: " + sqlite3_errmsg(db_));
}

std::vector<FitSummaryRow> FitRecord::summaries() const {
  Statement q(db_,
              "SELECT name, created_utc, passes, experiments, parameters, preset, ensemble, chi2, "
              "points, evaluations, result FROM fits ORDER BY rowid",
              path_.string());
  std::vector<FitSummaryRow> out;
  while (sqlite3_step(q.get()) == SQLITE_ROW) {
    FitSummaryRow r;
    r.name = column_text(q.get(), 0);
    r.created_utc = column_text(q.get(), 1);
    r.passes = column_text(q.get(), 2);
    r.experiments = column_text(q.get(), 3);
    r.parameters = column_text(q.get(), 4);
    r.preset = column_text(q.get(), 5);
    r.ensemble = sqlite3_column_int(q.get(), 6);
    r.chi2 = sqlite3_column_double(q.get(), 7);
    r.points = std::uint64_t(sqlite3_column_int64(q.get(), 8));
    r.evaluations = std::uint64_t(sqlite3_column_int64(q.get(), 9));
    r.result_text = column_text(q.get(), 10);
    out.push_back(std::move(r));
  }
  return out;
}

// ---- /fits/<name> ---------------------------------------------------------------------------

namespace {

Handle open_product(const std::filesystem::path& path, unsigned flags) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  if (!std::filesystem::exists(path)) throw ProductError(path.string() + ": no such file");
  const hid_t id = H5Fopen(path.c_str(), flags, H5P_DEFAULT);
  if (id < 0) throw ProductError(path.string() + ": not a readable finished pass product");
  return Handle(id, H5Fclose);
}

void numbers(hid_t g, const char* name, const std::vector<double>& v, hsize_t columns,
             const char* units, const char* long_name) {
  h5::write_fixed(g, name, H5T_NATIVE_DOUBLE, v.data(), columns ? v.size() / columns : v.size(),
                  columns);
  Handle ds = h5::dataset_handle(H5Dopen2(g, name, H5P_DEFAULT), name);
  h5::write_attr_string(ds, "units", units);
  h5::write_attr_string(ds, "long_name", long_name);
}

void strings(hid_t g, const char* name, const std::vector<std::string>& v) {
  std::size_t width = 1;
  for (const auto& s : v) width = std::max(width, s.size() + 1);
  std::vector<char> buf(width * std::max<std::size_t>(v.size(), 1), '\0');
  for (std::size_t i = 0; i < v.size(); ++i) std::memcpy(&buf[i * width], v[i].data(), v[i].size());
  Handle t = h5::string_type(width);
  h5::write_fixed(g, name, t, buf.data(), v.size());
}

std::vector<double> read_numbers(hid_t g, const std::string& name) {
  Handle ds = h5::dataset_handle(H5Dopen2(g, name.c_str(), H5P_DEFAULT), name);
  return h5::read_column<double>(ds, H5T_NATIVE_DOUBLE);
}

}  // namespace

void write_fit_report(const std::filesystem::path& pass_h5, const FitReport& r) {
  const std::size_t p = r.parameter_names.size();
  if (r.name.empty() || r.name.find('/') != std::string::npos)
    throw ProductError(pass_h5.string() + ": fit name '" + r.name + "' is empty or has a '/'");
  try {
    Handle f = open_product(pass_h5, H5F_ACC_RDWR);
    if (!h5::link_exists(f, "/fits"))
      Handle(h5::group_handle(H5Gcreate2(f, "/fits", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                              "cannot create /fits"));
    const std::string at = "/fits/" + r.name;
    if (h5::link_exists(f, at))
      h5::check_status(H5Ldelete(f, at.c_str(), H5P_DEFAULT), "cannot replace " + at);
    Handle g = h5::group_handle(H5Gcreate2(f, at.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                                "cannot create " + at);
    h5::write_attr_string(g, "method", r.method);
    h5::write_attr_string(g, "preset", r.preset);
    h5::write_attr_string(g, "passes", r.passes);
    h5::write_attr_string(g, "experiments", r.experiments);
    h5::write_attr_string(g, "stop_reason", r.stop_reason);
    h5::write_attr_string(g, "record_file", r.record_file);
    h5::write_attr_string(g, "fitted_run", r.fitted_run);
    h5::write_attr_string(g, "software_version", r.software_version);
    h5::write_attr_f64(g, "chi2", r.chi2);
    h5::write_attr_u64(g, "points", r.points);
    h5::write_attr_f64(g, "chi2_per_dof", r.points ? r.chi2 / double(r.points) : 0.0);
    h5::write_attr_f64(g, "expected_chi2_per_dof", r.expected_chi2_per_dof);
    h5::write_attr_i64(g, "ensemble", r.ensemble);
    h5::write_attr_i64(g, "ranks", r.ranks);
    h5::write_attr_f64(g, "wall_time_s", r.wall_time_s);
    h5::write_attr_u64(g, "evaluations", r.evaluation_chi2.size());
    strings(g, "parameter", r.parameter_names);
    numbers(g, "best", r.best, 0, "parameter unit", "best-fit value (lowest chi2 evaluated)");
    numbers(g, "sigma", r.sigma, 0, "parameter unit",
            "1-sigma from the local quadratic (NaN: not constrained)");
    numbers(g, "lower_bound", r.lower_bound, 0, "parameter unit", "search bound");
    numbers(g, "upper_bound", r.upper_bound, 0, "parameter unit", "search bound");
    numbers(g, "lower_1sigma", r.lower_1sigma, 0, "parameter unit", "1-sigma interval");
    numbers(g, "upper_1sigma", r.upper_1sigma, 0, "parameter unit", "1-sigma interval");
    numbers(g, "lower_2sigma", r.lower_2sigma, 0, "parameter unit", "2-sigma interval");
    numbers(g, "upper_2sigma", r.upper_2sigma, 0, "parameter unit", "2-sigma interval");
    h5::write_fixed(g, "constrained", H5T_NATIVE_UINT8, r.constrained.data(), p);
    strings(g, "note", r.notes);
    numbers(g, "covariance", r.covariance, p, "parameter units", "covariance (NaN: unconstrained)");
    numbers(g, "correlation", r.correlation, p, "1", "correlation (NaN: unconstrained)");
    numbers(g, "evaluation_x", r.evaluation_x, p, "parameter unit",
            "every evaluation's parameters, in order");
    numbers(g, "evaluation_chi2", r.evaluation_chi2, 0, "1", "every evaluation's chi2");
    strings(g, "evaluation_stage", r.evaluation_stage);
    strings(g, "series", r.series_names);
    numbers(g, "series_chi2", r.series_chi2, 0, "1", "chi2 of the best run per series");
    h5::write_fixed(g, "series_points", H5T_NATIVE_UINT64, r.series_points.data(),
                    r.series_points.size());
    h5::write_fixed(g, "bed_seeds", H5T_NATIVE_UINT64, r.bed_seeds.data(), r.bed_seeds.size());
    if (!r.residual_png.empty()) {
      h5::write_fixed(g, "residuals_png", H5T_NATIVE_UINT8, r.residual_png.data(),
                      r.residual_png.size());
      Handle ds = h5::dataset_handle(H5Dopen2(g, "residuals_png", H5P_DEFAULT), "residuals_png");
      h5::write_attr_string(ds, "mime_type", "image/png");
    }
    h5::check_status(H5Fflush(f, H5F_SCOPE_GLOBAL), "cannot flush");
  } catch (const ProductError& e) {
    throw ProductError(pass_h5.string() + ": " + e.what());
  }
}

std::vector<std::string> list_fits(const std::filesystem::path& pass_h5) {
  Handle f = open_product(pass_h5, H5F_ACC_RDONLY);
  if (!h5::link_exists(f, "/fits")) return {};
  Handle g = h5::group_handle(H5Gopen2(f, "/fits", H5P_DEFAULT), "/fits");
  return h5::child_names(g);
}

FitReport read_fit_report(const std::filesystem::path& pass_h5, const std::string& name) {
  Handle f = open_product(pass_h5, H5F_ACC_RDONLY);
  const std::string at = "/fits/" + name;
  if (!h5::link_exists(f, "/fits") || !h5::link_exists(f, at))
    throw ProductError(pass_h5.string() + ": no " + at);
  Handle g = h5::group_handle(H5Gopen2(f, at.c_str(), H5P_DEFAULT), at);
  FitReport r;
  r.name = name;
  r.method = h5::read_attr_string(g, "method");
  r.preset = h5::read_attr_string(g, "preset");
  r.passes = h5::read_attr_string(g, "passes");
  r.experiments = h5::read_attr_string(g, "experiments");
  r.stop_reason = h5::read_attr_string(g, "stop_reason");
  r.fitted_run = h5::read_attr_string(g, "fitted_run");
  r.chi2 = h5::read_attr_f64(g, "chi2");
  r.expected_chi2_per_dof = h5::read_attr_f64(g, "expected_chi2_per_dof");
  r.ensemble = int(h5::read_attr_i64(g, "ensemble"));
  r.ranks = int(h5::read_attr_i64(g, "ranks"));
  {
    Handle ds = h5::dataset_handle(H5Dopen2(g, "parameter", H5P_DEFAULT), "parameter");
    r.parameter_names = h5::read_strings(ds);
  }
  {
    Handle ds = h5::dataset_handle(H5Dopen2(g, "note", H5P_DEFAULT), "note");
    r.notes = h5::read_strings(ds);
  }
  r.best = read_numbers(g, "best");
  r.sigma = read_numbers(g, "sigma");
  r.lower_bound = read_numbers(g, "lower_bound");
  r.upper_bound = read_numbers(g, "upper_bound");
  r.lower_1sigma = read_numbers(g, "lower_1sigma");
  r.upper_1sigma = read_numbers(g, "upper_1sigma");
  r.lower_2sigma = read_numbers(g, "lower_2sigma");
  r.upper_2sigma = read_numbers(g, "upper_2sigma");
  r.correlation = read_numbers(g, "correlation");
  r.evaluation_chi2 = read_numbers(g, "evaluation_chi2");
  r.evaluation_x = read_numbers(g, "evaluation_x");
  {
    Handle ds = h5::dataset_handle(H5Dopen2(g, "constrained", H5P_DEFAULT), "constrained");
    r.constrained = h5::read_column<std::uint8_t>(ds, H5T_NATIVE_UINT8);
  }
  if (h5::link_exists(g, "residuals_png")) {
    Handle ds = h5::dataset_handle(H5Dopen2(g, "residuals_png", H5P_DEFAULT), "residuals_png");
    r.residual_png = h5::read_column<std::uint8_t>(ds, H5T_NATIVE_UINT8);
  }
  return r;
}

}  // namespace aosat::products
