// The bed library (bed_library.hpp).
#include "bed_library.hpp"

#include <chrono>
#include <cmath>
#include <ctime>
#include <functional>
#include <iomanip>
#include <optional>
#include <ostream>
#include <sstream>

#include "aosat/products/bed_catalogue.hpp"
#include "aosat/products/pass_product.hpp"
#include "aosat/twin/checkpoint.hpp"
#include "aosat/twin/grain_generator.hpp"
#include "aosat/twin/scene_config.hpp"
#include "toml_text.hpp"

namespace aosat::replay {
namespace {

std::string fixed(double v, int digits) {
  std::ostringstream os;
  os << std::fixed << std::setprecision(digits) << v;
  return os.str();
}

using toml_text::num;
using toml_text::vec3;

std::string region_text(const BedRequest& r) {
  return fixed(r.box_lo.x(), 4) + " " + fixed(r.box_lo.y(), 4) + " " + fixed(r.box_lo.z(), 4) +
         " " + fixed(r.box_hi.x(), 4) + " " + fixed(r.box_hi.y(), 4) + " " + fixed(r.box_hi.z(), 4);
}

std::string hex_hash(const std::string& text) {
  // FNV-1a 64: a key component, not security (std::hash is not stable across builds)
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ull;
  }
  std::ostringstream os;
  os << std::hex << std::setw(16) << std::setfill('0') << h;
  return os.str();
}

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

// Solid fraction of a settled polydisperse bed of rough grains (random loose packing, ~0.55-0.6
// for frictional spheres: Onoda & Liniger 1990); the pour is sized 15 % above it and trimmed.
constexpr double kSettledSolidFraction = 0.58;
constexpr double kPourMargin = 1.15;
// The random sequential insertion of the generator packs up to ~0.3 (grain_generator.hpp): the
// gas region is this many times the bed's depth.
constexpr double kGasDepthFactor = 2.6;
constexpr double kRelaxS = 2.0;  // after trimming
// A bed trimmed at a height and relaxed settles below it (the cut leaves the surface grains' tops
// straddling it, and they sink into the gaps: ~0.5 mm at 3 RPM), so the cut is raised by the
// deficit and the trim redone from the settled bed until the relaxed surface (bed_surface_z, what
// the replay compares with the laser) is within kTrimTolerance of the measured height.
constexpr double kTrimToleranceM = 1e-4;
constexpr int kTrimRounds = 3;
// Part of the key: beds made before the surface-matched trim are not reused.
constexpr const char* kTrimRule = "trim: relaxed surface matched";

}  // namespace

double bed_surface_z(const twin::Engine& e, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                     double cell_m) {
  const int nx = std::max(1, int((hi.x() - lo.x()) / cell_m));
  const int ny = std::max(1, int((hi.y() - lo.y()) / cell_m));
  std::vector<double> top(std::size_t(nx * ny), -1e300);
  const auto x = e.positions_B();
  const auto r = e.radii_m();
  for (std::size_t i = 0; i < x.size(); ++i) {
    const int cx = std::clamp(int((x[i].x() - lo.x()) / cell_m), 0, nx - 1);
    const int cy = std::clamp(int((x[i].y() - lo.y()) / cell_m), 0, ny - 1);
    double& t = top[std::size_t(cy * nx + cx)];
    t = std::max(t, x[i].z() + r[i]);
  }
  std::vector<double> filled;
  for (double t : top)
    if (t > -1e299) filled.push_back(t);
  if (filled.empty()) return std::nan("");
  std::nth_element(filled.begin(), filled.begin() + long(filled.size() / 2), filled.end());
  return filled[filled.size() / 2];
}

std::string bed_library_key(const BedRequest& r) {
  return "rpm" + fixed(r.spin_rpm, 2) + "_top" + fixed(r.bed_top_z_m * 1e3, 0) + "mm_" +
         r.preset.name + "_seed" + std::to_string(r.seed) + "_" +
         hex_hash(region_text(r) + r.common_scene + kTrimRule);
}

BedResult bed_for(const BedRequest& r, std::ostream* log) {
  products::BedCatalogue cat(r.library);
  BedResult out;
  out.key = bed_library_key(r);
  if (const auto hit = cat.find(out.key)) {
    out.checkpoint = r.library / hit->checkpoint_file;
    if (!std::filesystem::exists(out.checkpoint))
      throw ReplayError(cat.path().string() + ": bed " + out.key + " is catalogued but its file " +
                        out.checkpoint.string() + " is missing");
    if (hit->region != region_text(r))
      throw ReplayError(cat.path().string() + ": bed " + out.key + " was made for the region " +
                        hit->region + ", not " + region_text(r));
    out.grains = hit->grains;
    if (log) *log << "  bed: " << out.key << " from the library (" << hit->grains << " grains)\n";
    return out;
  }
  // The pour: a loose gas over the region, its mass sized from the measured bed depth.
  const double depth = r.bed_top_z_m - r.box_lo.z();
  const Eigen::Vector3d span = r.box_hi - r.box_lo;
  const double target_mass = 3000.0 * kSettledSolidFraction * span.x() * span.y() * depth;
  Eigen::Vector3d gas_hi = r.box_hi;
  gas_hi.z() = std::min(r.box_hi.z(), r.box_lo.z() + kGasDepthFactor * kPourMargin * depth);
  auto scene_text = [&](double physical_mass_kg) {
    std::ostringstream s;
    s << "[scene]\nname = \"bed_" << out.key << "\"\ndescription = \"settled bed for the replay "
      << "library\"\nduration_s = " << num(r.preset.settle_s) << "\n";
    if (r.threads > 0) s << "threads = " << r.threads << "\n";
    s << "\n"
      << r.common_scene << "keep_diameter_min_m = " << num(r.preset.keep_diameter_min_m)
      << "\n\n[spin]\nrpm = " << num(r.spin_rpm) << "\n\n[grains]\nsource = \"gas\"\n"
      << "material = \"regolith\"\nphysical_mass_kg = " << num(physical_mass_kg)
      << "\nvelocity_rms_m_s = 0.002\nseed = " << r.seed << "\nregion_min_m = " << vec3(r.box_lo)
      << "\nregion_max_m = " << vec3(gas_hi) << "\n";
    return s.str();
  };
  // the fidelity knobs drop the small grains' mass: size the physical mass on a first draw
  double physical = kPourMargin * target_mass;
  twin::Scene sc;
  twin::GrainSample grains;
  for (int pass = 0; pass < 2; ++pass) {
    sc = twin::parse_scene(scene_text(physical), "bed scene " + out.key);
    twin::GeneratorReport rep;
    grains = twin::build_grains(sc, &rep);
    if (rep.simulated_mass_kg <= 0)
      throw ReplayError("bed " + out.key + ": the pour holds no grain (region too small?)");
    physical *= kPourMargin * target_mass / rep.simulated_mass_kg;
  }
  const auto t0 = std::chrono::steady_clock::now();
  if (log)
    *log << "  bed: making " << out.key << ": " << grains.size() << " grains poured, settling "
         << "(at most " << r.preset.settle_s << " s) at " << r.spin_rpm << " rpm\n";
  twin::Engine engine = twin::build_engine(sc, grains);
  twin::SettleCriteria crit;
  crit.max_time_s = r.preset.settle_s;
  crit.hold_s = 2.0;
  crit.check_every_s = 0.5;
  crit.max_creep_factor = 1e-2;  // a stable packing is all a replay's bed needs
  const auto steps0 = std::chrono::steady_clock::now();
  const twin::SettleReport settle = twin::settle_bed(engine, r.box_lo, r.box_hi, crit);
  out.engine_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - steps0).count();
  if (log)
    *log << "  bed: " << (settle.settled ? "settled after " : "NOT settled within ")
         << (settle.settled ? settle.settled_at_s : r.preset.settle_s) << " s (mean speed "
         << settle.mean_speed_m_s << " m/s, packing " << settle.packing_fraction << "; "
         << std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()
         << " s wall)\n";
  // Trim to the measured height: grains whose centre lies above the cut leave (the tops of the
  // grains left at the surface then straddle it, as a laser sheet sees a surface); the rest relax,
  // and the cut moves by what the relaxed surface misses (kTrimToleranceM above).
  const twin::GrainSample settled = twin::grains_of(engine);
  double cut = r.bed_top_z_m, surface = std::nan("");
  twin::GrainSample kept;
  std::optional<twin::Engine> relaxed;
  for (int round = 0; round < kTrimRounds; ++round) {
    kept = twin::GrainSample();
    for (std::size_t i = 0; i < settled.size(); ++i) {
      if (settled.position_B_m[i].z() > cut) continue;
      kept.push(settled.id[i], settled.material[i], settled.radius_m[i], settled.density_kg_m3[i],
                settled.position_B_m[i], Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
    }
    if (kept.size() == 0) throw ReplayError("bed " + out.key + ": no grain below the bed height");
    relaxed.emplace(twin::build_engine(sc, kept));
    const auto relax0 = std::chrono::steady_clock::now();
    relaxed->step(std::uint64_t(std::ceil(kRelaxS / relaxed->dt_s())));
    out.engine_s +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - relax0).count();
    surface = bed_surface_z(*relaxed, r.box_lo, r.box_hi, r.surface_cell_m);
    if (log)
      *log << "  bed: cut at " << cut << " m, " << kept.size() << " grains: relaxed surface "
           << surface << " m\n";
    if (!std::isfinite(surface) || std::abs(surface - r.bed_top_z_m) <= kTrimToleranceM) break;
    cut += r.bed_top_z_m - surface;
  }
  const std::string file = out.key + ".ckpt";
  out.checkpoint = r.library / file;
  const std::string text = scene_text(physical);
  twin::save_checkpoint(out.checkpoint, *relaxed, text);
  products::BedEntry e;
  e.key = out.key;
  e.checkpoint_file = file;
  e.spin_rpm = r.spin_rpm;
  e.bed_top_z_B_m = r.bed_top_z_m;
  e.grains = kept.size();
  e.preset = r.preset.name;
  e.region = region_text(r);
  e.materials_hash = hex_hash(r.common_scene);
  e.created_utc = utc_now();
  e.scene_text = text;
  cat.add(e);
  out.made = true;
  out.grains = kept.size();
  if (log)
    *log << "  bed: " << kept.size() << " grains kept below " << r.bed_top_z_m << " m (of "
         << settled.size() << "), saved as " << out.checkpoint.string() << "\n";
  return out;
}

}  // namespace aosat::replay
