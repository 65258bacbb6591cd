#include "aosat/dds/entity.hpp"

namespace aosat::dds {

DdsError::DdsError(const std::string& what, dds_return_t rc)
    : std::runtime_error(what + ": " + dds_strretcode(rc)), code_(rc) {}

dds_return_t check(dds_return_t rc, const std::string& what) {
  if (rc < 0) throw DdsError(what, rc);
  return rc;
}

Qos::Qos() : qos_(dds_create_qos()) {}
Qos::~Qos() {
  if (qos_ != nullptr) dds_delete_qos(qos_);
}
Qos::Qos(const Qos& other) : qos_(dds_create_qos()) {
  dds_copy_qos(qos_, other.qos_);
}
Qos& Qos::operator=(const Qos& other) {
  if (this != &other) {
    if (qos_ == nullptr) qos_ = dds_create_qos();
    dds_reset_qos(qos_);
    dds_copy_qos(qos_, other.qos_);
  }
  return *this;
}
Qos& Qos::operator=(Qos&& other) noexcept {
  if (this != &other) {
    if (qos_ != nullptr) dds_delete_qos(qos_);
    qos_ = std::exchange(other.qos_, nullptr);
  }
  return *this;
}
Qos& Qos::reliable(std::chrono::nanoseconds max_blocking) {
  dds_qset_reliability(qos_, DDS_RELIABILITY_RELIABLE, to_dds(max_blocking));
  return *this;
}
Qos& Qos::best_effort() {
  dds_qset_reliability(qos_, DDS_RELIABILITY_BEST_EFFORT, 0);
  return *this;
}
Qos& Qos::keep_last(std::int32_t depth) {
  dds_qset_history(qos_, DDS_HISTORY_KEEP_LAST, depth);
  return *this;
}
Qos& Qos::keep_all() {
  dds_qset_history(qos_, DDS_HISTORY_KEEP_ALL, DDS_LENGTH_UNLIMITED);
  return *this;
}
Qos& Qos::volatile_durability() {
  dds_qset_durability(qos_, DDS_DURABILITY_VOLATILE);
  return *this;
}
Qos& Qos::transient_local() {
  dds_qset_durability(qos_, DDS_DURABILITY_TRANSIENT_LOCAL);
  return *this;
}
Qos& Qos::durability_history(std::int32_t depth) {
  // Only the history part matters for transient-local in Cyclone; the resource limits of the
  // durability service stay unlimited (the writer's own resource limits bound its cache).
  if (depth <= 0) {
    dds_qset_durability_service(qos_, 0, DDS_HISTORY_KEEP_ALL, DDS_LENGTH_UNLIMITED,
                                DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);
  } else {
    dds_qset_durability_service(qos_, 0, DDS_HISTORY_KEEP_LAST, depth, DDS_LENGTH_UNLIMITED,
                                DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);
  }
  return *this;
}
Qos& Qos::resource_limits(std::int32_t max_samples, std::int32_t max_instances,
                          std::int32_t max_samples_per_instance) {
  dds_qset_resource_limits(qos_, max_samples, max_instances, max_samples_per_instance);
  return *this;
}
Qos& Qos::partition(const std::string& name) {
  dds_qset_partition1(qos_, name.c_str());
  return *this;
}
Qos& Qos::property(const std::string& name, const std::string& value) {
  dds_qset_prop(qos_, name.c_str(), value.c_str());
  return *this;
}

Entity::~Entity() {
  reset();
}
Entity& Entity::operator=(Entity&& other) noexcept {
  if (this != &other) {
    reset();
    handle_ = std::exchange(other.handle_, 0);
  }
  return *this;
}
void Entity::reset() {
  // Deleting a parent deletes its children: a child deleted after its parent returns
  // BAD_PARAMETER/ALREADY_DELETED, which is harmless here, so the result is ignored.
  if (handle_ > 0) dds_delete(handle_);
  handle_ = 0;
}

Domain::Domain(dds_domainid_t id, const std::string& config)
    : Entity(check(dds_create_domain(id, config.c_str()),
                   "dds_create_domain " + std::to_string(id) + " (config '" + config + "')")),
      id_(id) {}

Participant::Participant(dds_domainid_t domain, const Qos* qos)
    : Entity(check(dds_create_participant(domain, qos ? qos->get() : nullptr, nullptr),
                   "dds_create_participant on domain " + std::to_string(domain))) {}

WaitSet::WaitSet(const Participant& participant)
    : Entity(check(dds_create_waitset(participant.handle()), "dds_create_waitset")) {}

void WaitSet::attach_data(const Entity& reader, dds_attach_t tag) {
  Entity cond(check(dds_create_readcondition(reader.handle(), DDS_NOT_READ_SAMPLE_STATE),
                    "dds_create_readcondition"));
  check(dds_waitset_attach(handle(), cond.handle(), tag), "dds_waitset_attach");
  conditions_.push_back(std::move(cond));
}

std::vector<dds_attach_t> WaitSet::wait(std::chrono::nanoseconds timeout) {
  dds_attach_t triggered[16];
  const dds_return_t n =
      check(dds_waitset_wait(handle(), triggered, 16, to_dds(timeout)), "dds_waitset_wait");
  return {triggered, triggered + std::min<dds_return_t>(n, 16)};
}

}  // namespace aosat::dds
