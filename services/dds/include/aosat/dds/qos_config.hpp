// QoS by topic class, read from configs/qos.toml (embedded default), and the participant setup a
// daemon reads from the [dds] table of its own config: domain, Cyclone XML, interface and peers,
// DDS Security. Rationale for every class is in configs/qos.toml and docs/dds.md.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "aosat/common/toml_config.hpp"
#include "aosat/dds/entity.hpp"

namespace aosat::dds {

// One topic class (science, image, status, live, ...): the QoS both writers and readers of a
// topic in that class use. Readers and writers share it so requested/offered always match.
struct QosClass {
  std::string name;
  bool reliable = true;
  std::chrono::milliseconds max_blocking{1000};  // reliable writers: block this long when full
  bool keep_all = true;
  std::int32_t depth = 1;  // keep-last depth (ignored for keep-all)
  bool transient_local = false;
  std::int32_t durability_depth = 0;  // late-joiner history per instance; 0 = all
  std::int32_t max_samples = -1;      // resource limits; -1 = unlimited (DDS_LENGTH_UNLIMITED)
  std::int32_t max_instances = -1;
  std::int32_t max_samples_per_instance = -1;

  Qos writer_qos() const;
  Qos reader_qos() const;
};

class QosConfig {
 public:
  static QosConfig parse(const std::string& toml_text, const std::string& source_name);
  static QosConfig load(const std::filesystem::path& file);
  static QosConfig embedded_default();  // configs/qos.toml compiled in

  // Class of a topic: its entry in [topics], or default_class. Never fails.
  const QosClass& for_topic(const std::string& topic_name) const;
  // A class by name; throws ConfigError naming it when there is none.
  const QosClass& by_name(const std::string& class_name) const;
  const std::map<std::string, QosClass>& classes() const { return classes_; }

 private:
  std::map<std::string, QosClass> classes_;
  std::map<std::string, std::string> topic_class_;
  std::string default_class_;
  std::string source_;
};

// DDS Security (OMG DDS-Security 1.1 section 9 builtin plugins, as Cyclone ships them): file names
// of the identity and permission material made by deploy/security/make_test_pki.sh.
struct SecurityConfig {
  bool enabled = false;
  std::string plugin_dir;            // where libdds_security_{auth,ac,crypto}.so live
  std::string identity_ca;           // PEM
  std::string identity_certificate;  // PEM
  std::string private_key;           // PEM
  std::string permissions_ca;        // PEM
  std::string governance;            // S/MIME-signed XML (.p7s)
  std::string permissions;           // S/MIME-signed XML (.p7s)
  // The participant QoS properties (dds.sec.*) that turn the plugins on.
  void apply(Qos& participant_qos) const;
};

// The [dds] table of a daemon config.
struct NodeConfig {
  std::uint32_t domain_id = 0;
  // Cyclone XML file (deploy/cyclonedds-loopback.xml, or one per host naming its interface and
  // peers); "" = Cyclone's own default (CYCLONEDDS_URI from the environment).
  std::string cyclone_config;
  std::string qos_file;  // "" = embedded configs/qos.toml
  SecurityConfig security;

  // Reads [dds]; relative file names are resolved against base_dir (the config file's folder).
  static NodeConfig from_table(const config::Table& dds, const std::filesystem::path& base_dir);
};

// What every daemon or tool needs to speak DDS: an explicitly configured domain, a participant
// (with security when configured) and the QoS classes.
class Node {
 public:
  explicit Node(const NodeConfig& config);
  const Participant& participant() const { return participant_; }
  const QosConfig& qos() const { return qos_; }

  template <class T>
  Topic<T> topic(const std::string& name) const {
    return Topic<T>(participant_, name);
  }
  template <class T>
  Writer<T> writer(const Topic<T>& topic) const {
    const Qos q = qos_.for_topic(topic.name()).writer_qos();
    return Writer<T>(participant_, topic, &q);
  }
  template <class T>
  Reader<T> reader(const Topic<T>& topic) const {
    const Qos q = qos_.for_topic(topic.name()).reader_qos();
    return Reader<T>(participant_, topic, &q);
  }
  // A reader with the QoS of another class (e.g. "live" for a display on a science topic).
  template <class T>
  Reader<T> reader(const Topic<T>& topic, const std::string& class_name) const {
    const Qos q = qos_.by_name(class_name).reader_qos();
    return Reader<T>(participant_, topic, &q);
  }

 private:
  Domain domain_;
  Participant participant_;
  QosConfig qos_;
};

}  // namespace aosat::dds
