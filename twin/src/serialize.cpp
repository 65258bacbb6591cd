// Exact serialisation of the engine state for bit-identical restart (engine.hpp). The layout is
// private to this file (little-endian host order, doubles as raw IEEE-754 bytes); checkpoint
// files that carry it (twin-io) add their own framing. Written by hand because the state is a
// handful of flat arrays: a serialisation library would add a dependency for no gain.
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#include "engine_impl.hpp"

namespace aosat::twin {
namespace {

constexpr char kMagic[8] = {'A', 'O', 'S', 'D', 'E', 'M', '0', '1'};
// 2: the tangential history is the spring's force (N), not its displacement (issue 14).
constexpr std::uint32_t kVersion = 2;

class Writer {
 public:
  std::vector<std::uint8_t> bytes;
  template <class T>
  void put(const T& v) {
    const auto* p = reinterpret_cast<const std::uint8_t*>(&v);
    bytes.insert(bytes.end(), p, p + sizeof(T));
  }
  void vec(const Vec3& v) {
    put(v.x());
    put(v.y());
    put(v.z());
  }
};

class Reader {
 public:
  explicit Reader(std::span<const std::uint8_t> b) : b_(b) {}
  template <class T>
  T get(const char* what) {
    if (pos_ + sizeof(T) > b_.size()) {
      throw std::runtime_error("twin state: truncated at byte " + std::to_string(pos_) + " of " +
                               std::to_string(b_.size()) + " while reading " + what);
    }
    T v;
    std::memcpy(&v, b_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  Vec3 vec(const char* what) {
    const double a = get<double>(what), b = get<double>(what), c = get<double>(what);
    return Vec3(a, b, c);
  }
  std::size_t pos() const { return pos_; }
  std::size_t size() const { return b_.size(); }

 private:
  std::span<const std::uint8_t> b_;
  std::size_t pos_ = 0;
};

void put_grain(Writer& w, const GrainDef& g) {
  w.vec(g.position_B);
  w.vec(g.velocity_B);
  w.vec(g.omega_B);
  w.put(g.radius_m);
  w.put(g.material);
  w.put(g.density_kg_m3);
}

GrainDef get_grain(Reader& r) {
  GrainDef g;
  g.position_B = r.vec("scheduled grain");
  g.velocity_B = r.vec("scheduled grain");
  g.omega_B = r.vec("scheduled grain");
  g.radius_m = r.get<double>("scheduled grain");
  g.material = r.get<MaterialId>("scheduled grain");
  g.density_kg_m3 = r.get<double>("scheduled grain");
  return g;
}

}  // namespace

std::uint64_t Engine::Impl::def_fingerprint() const {
  std::uint64_t h = 1469598103934665603ull;
  auto mix = [&h](double v) {
    unsigned char b[sizeof(double)];
    std::memcpy(b, &v, sizeof v);
    for (unsigned char c : b) {
      h ^= c;
      h *= 1099511628211ull;
    }
  };
  mix(double(def.materials.size()));
  for (const auto& m : def.materials) {
    for (double v : {m.density_kg_m3, m.e_n, m.e_t, m.mu_s, m.mu_r, m.mu_t, m.beta,
                     m.surface_energy_j_m2, m.k_n_n_per_m, m.youngs_modulus_pa, m.poisson_ratio})
      mix(v);
  }
  const auto& c = def.contact;
  for (double v :
       {double(c.law), c.k_n_n_per_m, c.k_t_over_k_n, c.stiffness_scale, c.dt_factor, c.dt_s,
        c.hertz_reference_speed_m_s, double(c.tangential), double(c.rolling), double(c.twisting),
        double(c.cohesion), double(c.hertz_tangential), c.hertz_tangential_damping_ratio})
    mix(v);
  for (int a = 0; a < 3; ++a) mix(def.uniform_acceleration_B_m_s2[a]);
  mix(double(def.planes.size()));
  mix(double(def.vibrators.size()));
  mix(double(def.taxels.size()));
  mix(double(def.plate.enabled));
  mix(double(def.pair_overrides.size()));
  // Doors and beads only where a scene has them, so the states of scenes without stay readable.
  for (const auto& w : def.planes)
    if (std::isfinite(w.open_at_s)) mix(w.open_at_s);
  if (!def.beads.empty()) mix(double(def.beads.size()));
  // Sleeping only where it is on (the states of scenes without stay readable); its state is
  // written then (serialize).
  if (def.sleep.enabled)
    for (double v :
         {def.sleep.speed_m_s, def.sleep.acceleration_m_s2, def.sleep.wake_acceleration_m_s2,
          def.sleep.after_s, def.sleep.field_change_m_s2})
      mix(v);
  return h;
}

std::vector<std::uint8_t> Engine::serialize() const {
  const Impl& s = *impl_;
  Writer w;
  for (char c : kMagic) w.put(c);
  w.put(kVersion);
  w.put(s.def_fingerprint());
  w.put(std::uint8_t(s.dt_fixed));
  w.put(s.dt);
  w.put(s.t_c);
  w.put(s.t);
  w.put(s.steps);
  w.put(std::uint8_t(s.forces_valid));
  w.put(std::uint8_t(s.list_valid));
  const std::uint64_t n = s.x.size();
  w.put(n);
  for (std::size_t i = 0; i < n; ++i) {
    w.vec(s.x[i]);
    w.vec(s.v[i]);
    w.vec(s.w[i]);
    w.vec(s.f[i]);
    w.vec(s.tau[i]);
    w.vec(s.x_ref[i]);
    w.put(s.r[i]);
    w.put(s.m[i]);
    w.put(s.mat[i]);
    w.put(std::uint8_t(s.state[i]));
  }
  // Live grain-grain histories, in list order (sorted by i, then j).
  std::uint64_t live = 0;
  for (std::size_t k = 0; k < s.list.size(); ++k) live += s.list.touching[k] == 1 ? 1 : 0;
  w.put(live);
  for (std::size_t i = 0; i + 1 < s.list.start.size(); ++i) {
    for (std::uint32_t k = s.list.start[i]; k < s.list.start[i + 1]; ++k) {
      if (s.list.touching[k] != 1) continue;
      w.put(std::uint32_t(i));
      w.put(s.list.j[k]);
      w.vec(s.list.s[k]);
      w.vec(s.list.theta_r[k]);
      w.put(s.list.theta_t[k]);
    }
  }
  // kWallSlots per grain (grains without a block write empty slots: the format does not depend
  // on which grains were near a wall).
  for (std::size_t i = 0; i < s.x.size(); ++i) {
    for (int q = 0; q < kWallSlots; ++q) {
      const WallSlot* slots = s.slots_of(i);
      if (!slots) {
        w.put(std::int32_t(-1));
        continue;
      }
      const WallSlot& sl = slots[q];
      w.put(sl.wall);
      if (sl.wall < 0) continue;
      w.vec(sl.s);
      w.vec(sl.theta_r);
      w.put(sl.theta_t);
      w.vec(sl.force_B);
      w.vec(sl.point_B);
      w.put(sl.overlap_m);
    }
  }
  w.put(std::uint64_t(s.scheduled.size()));
  for (const auto& [ts, g] : s.scheduled) {
    w.put(ts);
    put_grain(w, g);
  }
  for (const Vec3& pf : s.plane_force) w.vec(pf);
  w.vec(s.plate_force);
  for (const TaxelForce& tf : s.taxel_force) {
    w.put(tf.fn_n);
    w.put(tf.fs1_n);
    w.put(tf.fs2_n);
  }
  w.put(std::uint64_t(s.touching_count));
  w.put(std::uint64_t(s.wall_contacts));
  if (s.sleep_on()) {
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      w.vec(s.still_f[i]);
      w.vec(s.still_tau[i]);
      w.vec(s.sleep_field[i]);
      w.put(s.sleep_timer[i]);
    }
  }
  return std::move(w.bytes);
}

void Engine::deserialize(std::span<const std::uint8_t> bytes) {
  Reader rd(bytes);
  for (char c : kMagic) {
    if (rd.get<char>("magic") != c)
      throw std::runtime_error("twin state: bad magic (not an AOSAT DEM state)");
  }
  const auto version = rd.get<std::uint32_t>("version");
  if (version != kVersion) {
    throw std::runtime_error("twin state: version " + std::to_string(version) +
                             " not supported (expected " + std::to_string(kVersion) + ")");
  }
  Impl& s = *impl_;
  if (rd.get<std::uint64_t>("fingerprint") != s.def_fingerprint()) {
    throw std::runtime_error(
        "twin state: written by an engine with a different EngineDef (materials, contact "
        "model or walls differ)");
  }
  // Read everything into a fresh Impl first, so a failure leaves this engine untouched.
  auto fresh = std::make_unique<Impl>();
  Impl& d = *fresh;
  d.def = s.def;
  d.n_materials = s.n_materials;
  d.pairs = s.pairs;
  d.threads = s.threads;
  d.taxels_of_plane = s.taxels_of_plane;
  d.vibrators_of_plane = s.vibrators_of_plane;
  d.dt_fixed = rd.get<std::uint8_t>("dt_fixed") != 0;
  d.dt = rd.get<double>("dt");
  d.t_c = rd.get<double>("t_c");
  d.t = rd.get<double>("time");
  d.steps = rd.get<std::uint64_t>("steps");
  d.forces_valid = rd.get<std::uint8_t>("forces_valid") != 0;
  const bool list_valid = rd.get<std::uint8_t>("list_valid") != 0;
  const auto n = rd.get<std::uint64_t>("grain count");
  // Each grain takes 18 doubles + 2 doubles + material + state: refuse counts the bytes cannot
  // hold.
  if (n > (rd.size() - rd.pos()) / (20 * sizeof(double))) {
    throw std::runtime_error("twin state: grain count " + std::to_string(n) + " does not fit in " +
                             std::to_string(rd.size()) + " bytes");
  }
  d.lightest_m.assign(d.n_materials, std::numeric_limits<double>::infinity());
  d.lightest_r.assign(d.n_materials, 0.0);
  for (std::uint64_t i = 0; i < n; ++i) {
    d.x.push_back(rd.vec("grain"));
    d.v.push_back(rd.vec("grain"));
    d.w.push_back(rd.vec("grain"));
    d.vp.push_back(d.v.back());
    d.wp.push_back(d.w.back());
    d.f.push_back(rd.vec("grain"));
    d.tau.push_back(rd.vec("grain"));
    d.x_ref.push_back(rd.vec("grain"));
    const double ri = rd.get<double>("grain radius");
    const double mi = rd.get<double>("grain mass");
    const auto mat = rd.get<MaterialId>("grain material");
    const auto st = rd.get<std::uint8_t>("grain state");
    if (!(ri > 0.0) || !(mi > 0.0) || mat >= d.n_materials || st > 3) {
      throw std::runtime_error("twin state: grain " + std::to_string(i) +
                               " has a bad radius, mass, material or state");
    }
    d.r.push_back(ri);
    d.m.push_back(mi);
    d.inv_m.push_back(1.0 / mi);
    d.inv_i.push_back(1.0 / (0.4 * mi * ri * ri));
    d.mat.push_back(mat);
    d.state.push_back(GrainState(st));
    if (mi < d.lightest_m[mat]) {
      d.lightest_m[mat] = mi;
      d.lightest_r[mat] = ri;
    }
  }
  const auto live = rd.get<std::uint64_t>("history count");
  if (live > (rd.size() - rd.pos()) / (8 + 7 * sizeof(double)))
    throw std::runtime_error("twin state: history count too large");
  PairList old;
  old.start.assign(n + 1, 0);
  old.resize_pairs(live);
  std::uint32_t prev_i = 0, prev_j = 0;
  for (std::uint64_t k = 0; k < live; ++k) {
    const auto i = rd.get<std::uint32_t>("history pair");
    const auto j = rd.get<std::uint32_t>("history pair");
    if (i >= n || j >= n || j <= i || (k > 0 && (i < prev_i || (i == prev_i && j <= prev_j)))) {
      throw std::runtime_error("twin state: history pair " + std::to_string(k) + " (" +
                               std::to_string(i) + ", " + std::to_string(j) +
                               ") is out of range or out of order");
    }
    prev_i = i;
    prev_j = j;
    old.j[k] = j;
    old.s[k] = rd.vec("history");
    old.theta_r[k] = rd.vec("history");
    old.theta_t[k] = rd.get<double>("history");
    old.touching[k] = 1;
    ++old.start[i + 1];
  }
  for (std::size_t i = 0; i < n; ++i) old.start[i + 1] += old.start[i];
  // Grains with a live wall slot get a block (and are near a wall until the next rebuild).
  d.wall_block.assign(n, -1);
  d.wall_near.clear();
  d.wall_slots.clear();
  const auto n_walls = std::int32_t(d.def.planes.size() + (d.def.plate.enabled ? 1 : 0));
  WallSlot grain_slots[kWallSlots];
  for (std::size_t i = 0; i < n; ++i) {
    bool any = false;
    for (WallSlot& sl : grain_slots) {
      sl = WallSlot{};
      sl.wall = rd.get<std::int32_t>("wall slot");
      if (sl.wall < 0) {
        sl.wall = -1;
        continue;
      }
      any = true;
      if (sl.wall >= n_walls)
        throw std::runtime_error("twin state: wall slot names wall " + std::to_string(sl.wall));
      sl.s = rd.vec("wall slot");
      sl.theta_r = rd.vec("wall slot");
      sl.theta_t = rd.get<double>("wall slot");
      sl.force_B = rd.vec("wall slot");
      sl.point_B = rd.vec("wall slot");
      sl.overlap_m = rd.get<double>("wall slot");
    }
    if (!any) continue;
    d.wall_block[i] = std::int32_t(d.wall_near.size());
    d.wall_near.push_back(std::uint32_t(i));
    d.wall_slots.insert(d.wall_slots.end(), std::begin(grain_slots), std::end(grain_slots));
  }
  const auto n_sched = rd.get<std::uint64_t>("scheduled count");
  if (n_sched > rd.size() - rd.pos())
    throw std::runtime_error("twin state: scheduled count too large");
  for (std::uint64_t k = 0; k < n_sched; ++k) {
    const double ts = rd.get<double>("scheduled time");
    GrainDef g = get_grain(rd);
    if (g.material >= d.n_materials)
      throw std::runtime_error("twin state: scheduled grain has a bad material");
    d.scheduled.emplace_back(ts, g);
  }
  d.plane_force.resize(d.def.planes.size());
  for (Vec3& pf : d.plane_force) pf = rd.vec("plane force");
  d.plate_force = rd.vec("plate force");
  d.taxel_force.resize(d.def.taxels.size());
  for (TaxelForce& tf : d.taxel_force) {
    tf.fn_n = rd.get<double>("taxel force");
    tf.fs1_n = rd.get<double>("taxel force");
    tf.fs2_n = rd.get<double>("taxel force");
  }
  d.touching_count = rd.get<std::uint64_t>("touching count");
  d.wall_contacts = rd.get<std::uint64_t>("wall contact count");
  if (d.dt_fixed) d.fix_sleep_thresholds();
  if (d.sleep_on()) {
    for (std::uint64_t i = 0; i < n; ++i) {
      d.still_f.push_back(rd.vec("sleep state"));
      d.still_tau.push_back(rd.vec("sleep state"));
      d.sleep_field.push_back(rd.vec("sleep state"));
      d.sleep_timer.push_back(rd.get<std::uint32_t>("sleep state"));
    }
  } else {
    for (const GrainState st : d.state)
      if (st == GrainState::sleeping)
        throw std::runtime_error("twin state: a sleeping grain, but EngineDef::sleep is off");
  }
  d.wake_request.assign(d.sleep_on() ? n : 0, 0);
  d.count_active();
  if (rd.pos() != rd.size()) {
    throw std::runtime_error("twin state: " + std::to_string(rd.size() - rd.pos()) +
                             " trailing bytes");
  }
  d.list.start.assign(n + 1, 0);
  if (list_valid) {
    // Rebuild from the positions of the original build: the same candidate list, so the rebuild
    // cadence (and everything after) matches the run that wrote this state.
    const std::vector<Vec3> ref = d.x_ref;
    d.build_neighbour_list(ref, &old);
  } else {
    d.list = std::move(old);
    d.list_valid = false;
  }
  d.rebuilds = s.rebuilds;
  d.update_vp_speed();
  // The held wall forces of sleeping grains (their torques are not saved).
  if (d.sleep_on())
    for (std::size_t i = 0; i < n; ++i)
      if (d.state[i] == GrainState::sleeping) d.rest_wall_slots(std::uint32_t(i));
  impl_ = std::move(fresh);
}

}  // namespace aosat::twin
