// A small RAII layer over the Cyclone DDS C API (Debian ships no C++ binding, ../shared/STACK.md).
// Every class owns one dds_entity_t and deletes it (and, as DDS does, its children) when it goes;
// Writer<T>/Reader<T> are typed by the idlc-generated C struct T through TopicTraits<T>
// (aosat/dds/topics.hpp). Errors from the C API become DdsError naming the call and the entity.
#pragma once

#include <dds/dds.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <functional>
#include <span>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace aosat::dds {

class DdsError : public std::runtime_error {
 public:
  DdsError(const std::string& what, dds_return_t rc);
  dds_return_t code() const { return code_; }

 private:
  dds_return_t code_;
};

// Throws DdsError("what: <Cyclone's text>") when rc is negative; returns rc otherwise.
dds_return_t check(dds_return_t rc, const std::string& what);

inline dds_duration_t to_dds(std::chrono::nanoseconds d) {
  return static_cast<dds_duration_t>(d.count());
}

// Owned QoS object (dds_create_qos / dds_delete_qos), with chainable setters for what we use.
class Qos {
 public:
  Qos();
  ~Qos();
  Qos(const Qos& other);
  Qos& operator=(const Qos& other);
  Qos(Qos&& other) noexcept : qos_(std::exchange(other.qos_, nullptr)) {}
  Qos& operator=(Qos&& other) noexcept;

  Qos& reliable(std::chrono::nanoseconds max_blocking);
  Qos& best_effort();
  Qos& keep_last(std::int32_t depth);
  Qos& keep_all();
  Qos& volatile_durability();
  Qos& transient_local();
  // Late-joiner history kept by a transient-local writer (Cyclone reads durability_service for
  // it); depth 0 = keep all.
  Qos& durability_history(std::int32_t depth);
  Qos& resource_limits(std::int32_t max_samples, std::int32_t max_instances,
                       std::int32_t max_samples_per_instance);
  Qos& partition(const std::string& name);
  Qos& property(const std::string& name, const std::string& value);

  const dds_qos_t* get() const { return qos_; }
  dds_qos_t* get() { return qos_; }

 private:
  dds_qos_t* qos_;
};

// Base of every owned entity: move-only, dds_delete on destruction.
class Entity {
 public:
  Entity() = default;
  explicit Entity(dds_entity_t handle) : handle_(handle) {}
  ~Entity();
  Entity(const Entity&) = delete;
  Entity& operator=(const Entity&) = delete;
  Entity(Entity&& other) noexcept : handle_(std::exchange(other.handle_, 0)) {}
  Entity& operator=(Entity&& other) noexcept;

  dds_entity_t handle() const { return handle_; }
  explicit operator bool() const { return handle_ > 0; }
  void reset();

 private:
  dds_entity_t handle_ = 0;
};

// A domain created from an explicit configuration (a Cyclone XML file name or XML fragments, the
// same syntax as CYCLONEDDS_URI), so a daemon's network setup comes from its own config file and
// not from the environment. Participants on this domain id then use it.
class Domain : public Entity {
 public:
  Domain() = default;  // none: Cyclone creates the domain implicitly from CYCLONEDDS_URI
  Domain(dds_domainid_t id, const std::string& config);
  dds_domainid_t id() const { return id_; }

 private:
  dds_domainid_t id_ = 0;
};

class Participant : public Entity {
 public:
  explicit Participant(dds_domainid_t domain, const Qos* qos = nullptr);
};

template <class T>
struct TopicTraits;  // specialised per IDL type in aosat/dds/topics.hpp

template <class T>
class Topic : public Entity {
 public:
  Topic(const Participant& participant, const std::string& name, const Qos* qos = nullptr)
      : Entity(check(dds_create_topic(participant.handle(), TopicTraits<T>::descriptor(),
                                      name.c_str(), qos ? qos->get() : nullptr, nullptr),
                     "dds_create_topic " + name)),
        name_(name) {}
  const std::string& name() const { return name_; }

 private:
  std::string name_;
};

enum class WriteResult { kOk, kTimeout };

template <class T>
class Writer : public Entity {
 public:
  Writer(const Participant& participant, const Topic<T>& topic, const Qos* qos = nullptr)
      : Entity(check(dds_create_writer(participant.handle(), topic.handle(),
                                       qos ? qos->get() : nullptr, nullptr),
                     "dds_create_writer " + topic.name())),
        topic_(topic.name()) {}

  // Reliable keep-all writers block up to max_blocking_time when a reader is slow; a write that
  // still cannot proceed is kTimeout (the caller counts it), any other failure throws.
  WriteResult write(const T& sample) {
    const dds_return_t rc = dds_write(handle(), &sample);
    if (rc == DDS_RETCODE_TIMEOUT) return WriteResult::kTimeout;
    check(rc, "dds_write " + topic_);
    return WriteResult::kOk;
  }
  // Ends this writer's instance of sample's key (OMG DDS 1.4 2.2.2.4.2.7 unregister_instance).
  // Cyclone drops the instance's transient-local history with it (its writer history cache
  // deletes the instance's index entry on an unregister), so a writer that reuses keys can
  // bound what it keeps for late joiners; readers see the instance not alive until the next
  // write. An instance this writer never wrote is not an error.
  void unregister_instance(const T& sample) {
    const dds_return_t rc = dds_unregister_instance(handle(), &sample);
    if (rc == DDS_RETCODE_PRECONDITION_NOT_MET || rc == DDS_RETCODE_BAD_PARAMETER) return;
    check(rc, "dds_unregister_instance " + topic_);
  }
  std::uint32_t matched_readers() const {
    dds_publication_matched_status_t st{};
    check(dds_get_publication_matched_status(handle(), &st), "publication_matched " + topic_);
    return st.current_count;
  }
  // Waits until every sample written so far is acknowledged by the matched reliable readers.
  bool wait_for_acks(std::chrono::nanoseconds timeout) const {
    const dds_return_t rc = dds_wait_for_acks(handle(), to_dds(timeout));
    if (rc == DDS_RETCODE_TIMEOUT) return false;
    check(rc, "dds_wait_for_acks " + topic_);
    return true;
  }
  const std::string& topic_name() const { return topic_; }

 private:
  std::string topic_;
};

template <class T>
class Reader : public Entity {
 public:
  Reader(const Participant& participant, const Topic<T>& topic, const Qos* qos = nullptr)
      : Entity(check(dds_create_reader(participant.handle(), topic.handle(),
                                       qos ? qos->get() : nullptr, nullptr),
                     "dds_create_reader " + topic.name())),
        topic_(topic.name()) {}

  // Takes up to max_samples from the reader cache, calling fn(sample, info) for each valid one
  // on Cyclone's loaned buffers (no copy; the loan is returned before take_each returns).
  // Returns the number of valid samples taken.
  template <class Fn>
  std::size_t take_each(Fn&& fn, std::size_t max_samples = 256) {
    std::size_t valid = 0;
    constexpr std::size_t kBatch = 64;
    void* buffers[kBatch];
    dds_sample_info_t infos[kBatch];
    while (valid < max_samples) {
      const std::size_t want = std::min(kBatch, max_samples - valid);
      buffers[0] = nullptr;  // ask Cyclone to loan its own buffers
      const dds_return_t n =
          check(dds_take(handle(), buffers, infos, want, static_cast<uint32_t>(want)),
                "dds_take " + topic_);
      if (n == 0) break;
      struct LoanGuard {
        dds_entity_t reader;
        void** buffers;
        dds_return_t n;
        ~LoanGuard() { dds_return_loan(reader, buffers, n); }
      } guard{handle(), buffers, n};
      for (dds_return_t i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        fn(*static_cast<const T*>(buffers[i]), infos[i]);
        ++valid;
      }
      if (static_cast<std::size_t>(n) < want) break;
    }
    return valid;
  }
  std::uint32_t matched_writers() const {
    dds_subscription_matched_status_t st{};
    check(dds_get_subscription_matched_status(handle(), &st), "subscription_matched " + topic_);
    return st.current_count;
  }
  // Samples this reader lost (best-effort gaps or a full history), as Cyclone counts them.
  std::uint32_t samples_lost() const {
    dds_sample_lost_status_t st{};
    check(dds_get_sample_lost_status(handle(), &st), "sample_lost " + topic_);
    return st.total_count;
  }
  const std::string& topic_name() const { return topic_; }

 private:
  std::string topic_;
};

// Blocks on data arrival of any attached reader (a read condition on unread samples), with a
// timeout so callers can poll a shutdown flag set from a signal handler (DDS calls are not
// async-signal-safe, so the handler must not touch the waitset itself).
class WaitSet : public Entity {
 public:
  explicit WaitSet(const Participant& participant);
  // Attaches a condition that triggers while the reader holds samples it has not read yet.
  void attach_data(const Entity& reader, dds_attach_t tag);
  // Returns the tags of the triggered conditions (empty on timeout).
  std::vector<dds_attach_t> wait(std::chrono::nanoseconds timeout);

 private:
  std::vector<Entity> conditions_;
};

}  // namespace aosat::dds
