#include "aosat/dds/qos_config.hpp"

#include <fstream>
#include <sstream>

namespace aosat::embedded {
extern const char* const qos_toml;
}

namespace aosat::dds {

namespace {

std::int32_t limit(const config::Table& t, std::string_view key) {
  const std::int64_t v = t.integer_or(key, -1);
  if (v < -1 || v == 0 || v > 0x7fffffff) t.fail(key, "must be -1 (unlimited) or 1..2147483647");
  return v < 0 ? DDS_LENGTH_UNLIMITED : static_cast<std::int32_t>(v);
}

QosClass parse_class(const std::string& name, const config::Table& t) {
  t.allow_only({"reliability", "max_blocking_ms", "history", "depth", "durability",
                "durability_depth", "max_samples", "max_instances", "max_samples_per_instance"});
  QosClass c;
  c.name = name;
  const std::string rel = t.string_or("reliability", "reliable");
  if (rel != "reliable" && rel != "best_effort") {
    t.fail("reliability", "expected \"reliable\" or \"best_effort\", got \"" + rel + "\"");
  }
  c.reliable = rel == "reliable";
  c.max_blocking = std::chrono::milliseconds(
      static_cast<std::int64_t>(t.number_in_or("max_blocking_ms", 0.0, 3.6e6, 1000.0)));
  const std::string hist = t.string_or("history", "keep_all");
  if (hist != "keep_all" && hist != "keep_last") {
    t.fail("history", "expected \"keep_all\" or \"keep_last\", got \"" + hist + "\"");
  }
  c.keep_all = hist == "keep_all";
  const std::int64_t depth = t.integer_or("depth", 1);
  if (depth < 1 || depth > 0x7fffffff) t.fail("depth", "must be 1..2147483647");
  c.depth = static_cast<std::int32_t>(depth);
  const std::string dur = t.string_or("durability", "volatile");
  if (dur != "volatile" && dur != "transient_local") {
    t.fail("durability", "expected \"volatile\" or \"transient_local\", got \"" + dur + "\"");
  }
  c.transient_local = dur == "transient_local";
  const std::int64_t dd = t.integer_or("durability_depth", 0);
  if (dd < 0 || dd > 0x7fffffff) t.fail("durability_depth", "must be 0 (all) or 1..2147483647");
  c.durability_depth = static_cast<std::int32_t>(dd);
  c.max_samples = limit(t, "max_samples");
  c.max_instances = limit(t, "max_instances");
  c.max_samples_per_instance = limit(t, "max_samples_per_instance");
  if (c.max_samples != DDS_LENGTH_UNLIMITED && c.max_samples_per_instance != DDS_LENGTH_UNLIMITED &&
      c.max_samples_per_instance > c.max_samples) {
    // DDS 1.4 2.2.3.19: max_samples >= max_samples_per_instance, else the QoS is inconsistent.
    t.fail("max_samples_per_instance", "must not exceed max_samples");
  }
  if (!c.keep_all && c.max_samples_per_instance != DDS_LENGTH_UNLIMITED &&
      c.depth > c.max_samples_per_instance) {
    t.fail("depth", "keep_last depth must not exceed max_samples_per_instance");
  }
  return c;
}

}  // namespace

Qos QosClass::writer_qos() const {
  Qos q;
  if (reliable) {
    q.reliable(max_blocking);
  } else {
    q.best_effort();
  }
  if (keep_all) {
    q.keep_all();
  } else {
    q.keep_last(depth);
  }
  if (transient_local) {
    q.transient_local().durability_history(durability_depth);
  } else {
    q.volatile_durability();
  }
  q.resource_limits(max_samples, max_instances, max_samples_per_instance);
  return q;
}

Qos QosClass::reader_qos() const {
  // Same policies: a transient-local reader asks for the writer's history, a keep-all reader
  // keeps what it has not taken yet (bounded by the same resource limits).
  return writer_qos();
}

QosConfig QosConfig::parse(const std::string& toml_text, const std::string& source_name) {
  const toml::table root = config::parse(toml_text, source_name);
  const config::Table t(root, source_name);
  t.allow_only({"default_class", "class", "topics"});
  QosConfig c;
  c.source_ = source_name;
  const config::Table classes = t.sub("class");
  for (const auto& [k, v] : classes.raw()) {
    const std::string name(k.str());
    c.classes_.emplace(name, parse_class(name, classes.sub(name)));
  }
  c.default_class_ = t.string("default_class");
  if (!c.classes_.count(c.default_class_)) {
    t.fail("default_class", "no [class." + c.default_class_ + "] defined");
  }
  if (auto topics = t.sub_if("topics")) {
    for (const auto& [k, v] : topics->raw()) {
      const std::string topic(k.str());
      const std::string cls = topics->string(topic);
      if (!c.classes_.count(cls)) topics->fail(topic, "no [class." + cls + "] defined");
      c.topic_class_.emplace(topic, cls);
    }
  }
  return c;
}

QosConfig QosConfig::load(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw config::ConfigError(file.string() + ": cannot open QoS configuration file");
  std::ostringstream text;
  text << in.rdbuf();
  return parse(text.str(), file.string());
}

QosConfig QosConfig::embedded_default() {
  return parse(aosat::embedded::qos_toml, "configs/qos.toml (embedded)");
}

const QosClass& QosConfig::for_topic(const std::string& topic_name) const {
  const auto it = topic_class_.find(topic_name);
  return classes_.at(it == topic_class_.end() ? default_class_ : it->second);
}

const QosClass& QosConfig::by_name(const std::string& class_name) const {
  const auto it = classes_.find(class_name);
  if (it == classes_.end()) {
    throw config::ConfigError(source_ + ": no QoS class \"" + class_name + "\"");
  }
  return it->second;
}

void SecurityConfig::apply(Qos& q) const {
  if (!enabled) return;
  // Property names and plugin entry points: DDS-Security 1.1 9.3.1 / 9.4.1 and Cyclone's
  // dds_security_api_defs.h. "file:" prefixes are the URI form both require.
  const std::string dir = plugin_dir.empty() ? std::string() : plugin_dir + "/";
  q.property("dds.sec.auth.library.path", dir + "libdds_security_auth.so")
      .property("dds.sec.auth.library.init", "init_authentication")
      .property("dds.sec.auth.library.finalize", "finalize_authentication")
      .property("dds.sec.crypto.library.path", dir + "libdds_security_crypto.so")
      .property("dds.sec.crypto.library.init", "init_crypto")
      .property("dds.sec.crypto.library.finalize", "finalize_crypto")
      .property("dds.sec.access.library.path", dir + "libdds_security_ac.so")
      .property("dds.sec.access.library.init", "init_access_control")
      .property("dds.sec.access.library.finalize", "finalize_access_control")
      .property("dds.sec.auth.identity_ca", "file:" + identity_ca)
      .property("dds.sec.auth.identity_certificate", "file:" + identity_certificate)
      .property("dds.sec.auth.private_key", "file:" + private_key)
      .property("dds.sec.access.permissions_ca", "file:" + permissions_ca)
      .property("dds.sec.access.governance", "file:" + governance)
      .property("dds.sec.access.permissions", "file:" + permissions);
}

NodeConfig NodeConfig::from_table(const config::Table& t, const std::filesystem::path& base_dir) {
  t.allow_only({"domain_id", "cyclone_config", "qos_file", "security"});
  const auto resolve = [&](const std::string& name) -> std::string {
    if (name.empty()) return name;
    const std::filesystem::path p(name);
    return p.is_absolute() ? p.string() : (base_dir / p).lexically_normal().string();
  };
  NodeConfig c;
  const std::int64_t domain = t.integer_or("domain_id", 0);
  // Cyclone accepts domain ids 0..230 (DDSI-RTPS 2.3 9.6.1.1: port = 7400 + 250 x domain + ...,
  // which must stay below 65536).
  if (domain < 0 || domain > 230) t.fail("domain_id", "must be 0..230");
  c.domain_id = static_cast<std::uint32_t>(domain);
  c.cyclone_config = resolve(t.string_or("cyclone_config", ""));
  if (!c.cyclone_config.empty() && !std::filesystem::exists(c.cyclone_config)) {
    t.fail("cyclone_config", "file not found: " + c.cyclone_config);
  }
  c.qos_file = resolve(t.string_or("qos_file", ""));
  if (auto s = t.sub_if("security")) {
    s->allow_only({"enabled", "plugin_dir", "identity_ca", "identity_certificate", "private_key",
                   "permissions_ca", "governance", "permissions"});
    SecurityConfig& sec = c.security;
    sec.enabled = s->boolean_or("enabled", false);
    sec.plugin_dir = s->string_or("plugin_dir", "/usr/lib/x86_64-linux-gnu/libddsc0debian");
    if (sec.enabled) {
      for (auto [key, field] :
           {std::pair{"identity_ca", &sec.identity_ca},
            std::pair{"identity_certificate", &sec.identity_certificate},
            std::pair{"private_key", &sec.private_key},
            std::pair{"permissions_ca", &sec.permissions_ca},
            std::pair{"governance", &sec.governance}, std::pair{"permissions", &sec.permissions}}) {
        *field = resolve(s->string(key));
        if (!std::filesystem::exists(*field)) s->fail(key, "file not found: " + *field);
      }
    }
  }
  return c;
}

namespace {
Domain make_domain(const NodeConfig& c) {
  // Empty config: leave the domain to Cyclone's implicit creation, which reads CYCLONEDDS_URI.
  if (c.cyclone_config.empty()) return Domain();
  return Domain(c.domain_id, "file://" + c.cyclone_config);
}
Participant make_participant(const NodeConfig& c) {
  Qos q;
  c.security.apply(q);
  return Participant(c.domain_id, &q);
}
QosConfig make_qos(const NodeConfig& c) {
  return c.qos_file.empty() ? QosConfig::embedded_default() : QosConfig::load(c.qos_file);
}
}  // namespace

Node::Node(const NodeConfig& config)
    : domain_(make_domain(config)),
      participant_(make_participant(config)),
      qos_(make_qos(config)) {}

}  // namespace aosat::dds
