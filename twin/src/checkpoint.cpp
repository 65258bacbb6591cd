#include "aosat/twin/checkpoint.hpp"

#include <algorithm>
#include <array>
#include <cstring>
#include <fstream>
#include <numbers>

namespace aosat::twin {
namespace {

constexpr char kMagic[8] = {'A', 'O', 'S', 'A', 'T', 'C', 'K', 'P'};
constexpr std::uint32_t kVersion = 1;

// Table-driven CRC-32 (reflected polynomial 0xEDB88320, as in zlib / IEEE 802.3).
const std::array<std::uint32_t, 256>& crc_table() {
  static const auto table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  return table;
}

class Writer {
 public:
  template <class T>
  void put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    const auto* p = reinterpret_cast<const std::uint8_t*>(&v);
    bytes.insert(bytes.end(), p, p + sizeof(T));
  }
  template <class T>
  void put_vector(const std::vector<T>& v) {
    put<std::uint64_t>(v.size());
    const auto* p = reinterpret_cast<const std::uint8_t*>(v.data());
    bytes.insert(bytes.end(), p, p + v.size() * sizeof(T));
  }
  std::vector<std::uint8_t> bytes;
};

class Reader {
 public:
  Reader(const std::uint8_t* p, std::size_t n, std::string where)
      : p_(p), n_(n), where_(std::move(where)) {}
  template <class T>
  T get() {
    need(sizeof(T));
    T v;
    std::memcpy(&v, p_ + off_, sizeof(T));
    off_ += sizeof(T);
    return v;
  }
  template <class T>
  std::vector<T> get_vector(std::uint64_t expected_count) {
    const auto count = get<std::uint64_t>();
    if (count != expected_count)
      throw CheckpointError(where_ + ": array of " + std::to_string(count) + " entries, expected " +
                            std::to_string(expected_count));
    need(count * sizeof(T));
    std::vector<T> v(count);
    if (count) std::memcpy(static_cast<void*>(v.data()), p_ + off_, count * sizeof(T));
    off_ += count * sizeof(T);
    return v;
  }
  void need(std::uint64_t k) const {
    if (k > n_ - off_) throw CheckpointError(where_ + ": truncated");
  }
  void skip(std::uint64_t k) {
    need(k);
    off_ += k;
  }
  bool done() const { return off_ == n_; }

 private:
  const std::uint8_t* p_;
  std::size_t n_;
  std::size_t off_ = 0;
  std::string where_;
};

std::vector<std::uint8_t> encode_grains(const GrainSample& g) {
  Writer w;
  w.put<std::uint64_t>(g.size());
  w.put_vector(g.id);
  w.put_vector(g.material);
  w.put_vector(g.radius_m);
  w.put_vector(g.density_kg_m3);
  w.put_vector(g.position_B_m);
  w.put_vector(g.velocity_B_m_s);
  w.put_vector(g.omega_B_rad_s);
  return w.bytes;
}

GrainSample decode_grains(const std::vector<std::uint8_t>& b, const std::string& where) {
  Reader r(b.data(), b.size(), where);
  const auto n = r.get<std::uint64_t>();
  if (n > b.size())
    throw CheckpointError(where + ": grain count " + std::to_string(n) + " too large");
  GrainSample g;
  g.id = r.get_vector<std::int64_t>(n);
  g.material = r.get_vector<int>(n);
  g.radius_m = r.get_vector<double>(n);
  g.density_kg_m3 = r.get_vector<double>(n);
  g.position_B_m = r.get_vector<Eigen::Vector3d>(n);
  g.velocity_B_m_s = r.get_vector<Eigen::Vector3d>(n);
  g.omega_B_rad_s = r.get_vector<Eigen::Vector3d>(n);
  if (!r.done()) throw CheckpointError(where + ": trailing bytes");
  for (std::size_t i = 0; i < n; ++i)
    if (!(g.radius_m[i] > 0) || !(g.density_kg_m3[i] > 0) || g.material[i] < 0)
      throw CheckpointError(where + ": grain " + std::to_string(i) +
                            " has a non-positive radius or density or a negative material");
  return g;
}

}  // namespace

std::uint32_t crc32(const std::uint8_t* data, std::size_t n) {
  const auto& t = crc_table();
  std::uint32_t c = 0xFFFFFFFFu;
  for (std::size_t i = 0; i < n; ++i) c = t[(c ^ data[i]) & 0xFF] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

std::vector<GrainDef> grain_defs_of(const GrainSample& g) {
  std::vector<GrainDef> defs(g.size());
  for (std::size_t i = 0; i < g.size(); ++i) {
    defs[i].position_B = g.position_B_m[i];
    defs[i].velocity_B = g.velocity_B_m_s[i];
    defs[i].omega_B = g.omega_B_rad_s[i];
    defs[i].radius_m = g.radius_m[i];
    defs[i].material = static_cast<MaterialId>(g.material[i]);
    defs[i].density_kg_m3 = g.density_kg_m3[i];
  }
  return defs;
}

GrainSample grains_of(const Engine& e, const std::vector<std::int64_t>& ids) {
  GrainSample g;
  const std::size_t n = e.grain_count();
  g.reserve(n);
  const auto& r = e.positions_B();
  const auto& v = e.velocities_B();
  const auto& w = e.angular_velocities_B();
  const auto& rad = e.radii_m();
  const auto& m = e.masses_kg();
  const auto& mat = e.materials();
  for (std::size_t i = 0; i < n; ++i) {
    const double vol = 4.0 / 3.0 * std::numbers::pi * rad[i] * rad[i] * rad[i];
    g.push(ids.size() == n ? ids[i] : static_cast<std::int64_t>(i + 1), mat[i], rad[i], m[i] / vol,
           r[i], v[i], w[i]);
  }
  return g;
}

void save_checkpoint(const std::filesystem::path& file, const Engine& engine,
                     const std::string& scene_text, const std::vector<std::int64_t>& ids) {
  struct Section {
    const char* tag;
    std::vector<std::uint8_t> payload;
  };
  std::vector<Section> sections;
  sections.push_back({"scene", std::vector<std::uint8_t>(scene_text.begin(), scene_text.end())});
  sections.push_back({"grains", encode_grains(grains_of(engine, ids))});
  sections.push_back({"engine", engine.serialize()});
  Writer meta;
  meta.put(engine.time_s());
  meta.put(static_cast<std::uint64_t>(engine.step_count()));
  sections.push_back({"meta", meta.bytes});

  // Write to a temporary name and rename, so a crash never leaves a half-written checkpoint.
  const auto tmp = std::filesystem::path(file.string() + ".partial");
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw CheckpointError(file.string() + ": cannot create checkpoint file");
    Writer h;
    for (char c : kMagic) h.put(c);
    h.put(kVersion);
    h.put(static_cast<std::uint32_t>(sections.size()));
    out.write(reinterpret_cast<const char*>(h.bytes.data()), std::streamsize(h.bytes.size()));
    for (const auto& s : sections) {
      Writer sh;
      char tag[8] = {};
      std::memcpy(tag, s.tag, std::min(sizeof tag, std::strlen(s.tag)));
      for (char c : tag) sh.put(c);
      sh.put(static_cast<std::uint64_t>(s.payload.size()));
      sh.put(crc32(s.payload.data(), s.payload.size()));
      out.write(reinterpret_cast<const char*>(sh.bytes.data()), std::streamsize(sh.bytes.size()));
      out.write(reinterpret_cast<const char*>(s.payload.data()), std::streamsize(s.payload.size()));
    }
    if (!out.flush()) throw CheckpointError(file.string() + ": write failed");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, file, ec);
  if (ec) throw CheckpointError(file.string() + ": cannot rename checkpoint: " + ec.message());
}

Checkpoint load_checkpoint(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw CheckpointError(file.string() + ": cannot open checkpoint file");
  std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                                  std::istreambuf_iterator<char>());
  const std::string name = file.string();
  Reader r(bytes.data(), bytes.size(), name);
  char magic[8];
  try {
    for (char& c : magic) c = r.get<char>();
  } catch (const CheckpointError&) {
    throw CheckpointError(name + ": not a twin checkpoint (too short)");
  }
  if (std::memcmp(magic, kMagic, 8) != 0)
    throw CheckpointError(name + ": not a twin checkpoint (bad magic)");
  const auto version = r.get<std::uint32_t>();
  if (version != kVersion)
    throw CheckpointError(name + ": checkpoint format version " + std::to_string(version) +
                          ", this build reads " + std::to_string(kVersion));
  const auto count = r.get<std::uint32_t>();
  Checkpoint ck;
  bool have_grains = false, have_engine = false;
  std::size_t offset = 8 + 4 + 4;
  for (std::uint32_t k = 0; k < count; ++k) {
    char tag_raw[8];
    for (char& c : tag_raw) c = r.get<char>();
    const std::string tag(tag_raw, strnlen(tag_raw, 8));
    const std::string where = name + ": section '" + tag + "'";
    const auto len = r.get<std::uint64_t>();
    const auto crc = r.get<std::uint32_t>();
    offset += 8 + 8 + 4;
    if (len > bytes.size() - offset) throw CheckpointError(where + ": truncated");
    const std::uint8_t* payload = bytes.data() + offset;
    if (crc32(payload, len) != crc) throw CheckpointError(where + ": CRC mismatch (corrupt file)");
    std::vector<std::uint8_t> data(payload, payload + len);
    r.skip(len);
    offset += len;
    if (tag == "scene") {
      ck.scene_text.assign(data.begin(), data.end());
    } else if (tag == "grains") {
      ck.grains = decode_grains(data, where);
      have_grains = true;
    } else if (tag == "engine") {
      ck.engine_state = std::move(data);
      have_engine = true;
    } else if (tag == "meta") {
      Reader m(data.data(), data.size(), where);
      ck.time_s = m.get<double>();
      ck.step = m.get<std::uint64_t>();
    }  // unknown sections are skipped: newer writers may add some
  }
  if (!r.done()) throw CheckpointError(name + ": trailing bytes after the last section");
  if (!have_grains || !have_engine)
    throw CheckpointError(name + ": missing the '" +
                          std::string(have_grains ? "engine" : "grains") + "' section");
  return ck;
}

void restore(Engine& engine, const Checkpoint& ck) {
  try {
    engine.deserialize(ck.engine_state);
  } catch (const std::exception& e) {
    throw CheckpointError(std::string("checkpoint does not fit this scene's engine: ") + e.what());
  }
}

}  // namespace aosat::twin
