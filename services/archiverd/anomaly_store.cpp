#include "anomaly_store.hpp"

#include <algorithm>
#include <cstdlib>

#include "aosat/dds/anomaly_bridge.hpp"
#include "aosat/dds/health.hpp"
#include "aosat/products/pass_product.hpp"

namespace aosat::archiverd {

struct AnomalyStore::Impl {
  dds::Topic<aosat_topics_ProductStatus> status_topic;
  dds::Writer<aosat_topics_ProductStatus> status_writer;
  dds::Topic<aosat_topics_Anomaly> anomaly_topic;
  dds::Reader<aosat_topics_Anomaly> anomalies;
  dds::Topic<aosat_topics_AnomalyRun> run_topic;
  dds::Reader<aosat_topics_AnomalyRun> runs;
  // Per pass name: the final anomalies by id, and the run that closes them.
  std::map<std::string, std::map<std::string, products::Anomaly>> final;
  std::map<std::string, aosat_topics_AnomalyRun> run;

  explicit Impl(const dds::Node& n)
      : status_topic(n.topic<aosat_topics_ProductStatus>(dds::topic::kProductStatus)),
        status_writer(n.writer(status_topic)),
        anomaly_topic(n.topic<aosat_topics_Anomaly>(dds::topic::kAnomaly)),
        anomalies(n.reader(anomaly_topic)),
        run_topic(n.topic<aosat_topics_AnomalyRun>(dds::topic::kAnomalyRun)),
        runs(n.reader(run_topic)) {}
};

AnomalyStore::AnomalyStore(const dds::Node& node) : impl_(std::make_unique<Impl>(node)) {}
AnomalyStore::~AnomalyStore() = default;

void AnomalyStore::announce(std::uint32_t pass_id, const std::string& pass_name,
                            const std::filesystem::path& product_path,
                            const std::string& catalogue_path, bool complete, bool pending_writes) {
  aosat_topics_ProductStatus st{};
  st.pass_id = pass_id;
  dds::copy_bounded(st.pass_name, pass_name);
  dds::copy_bounded(st.product_path, std::filesystem::absolute(product_path).string());
  dds::copy_bounded(st.catalogue_path, catalogue_path);
  st.complete = complete;
  st.pending_writes = pending_writes;
  st.t_utc_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                    std::chrono::system_clock::now().time_since_epoch())
                    .count();
  impl_->status_writer.write(st);
}

void AnomalyStore::wait_for_acks(std::chrono::milliseconds timeout) {
  impl_->status_writer.wait_for_acks(timeout);
}

bool AnomalyStore::poll(const std::string& pass_name) {
  auto& m = *impl_;
  m.anomalies.take_each([&](const aosat_topics_Anomaly& a, const dds_sample_info_t&) {
    if (a.provisional) return;  // live early warnings: the final check raises them again
    m.final[a.pass_name][a.id] = dds::from_dds(a);
  });
  m.runs.take_each(
      [&](const aosat_topics_AnomalyRun& r, const dds_sample_info_t&) { m.run[r.pass_name] = r; });
  const auto r = m.run.find(pass_name);
  if (r == m.run.end()) return false;
  const auto f = m.final.find(pass_name);
  const std::size_t have = f == m.final.end() ? 0 : f->second.size();
  return have >= r->second.anomalies;
}

std::size_t AnomalyStore::store(const std::string& pass_name, const std::filesystem::path& product,
                                products::Catalogue* catalogue, std::int64_t tai_minus_utc_s) {
  auto& m = *impl_;
  std::vector<products::Anomaly> list;
  for (auto& [id, a] : m.final[pass_name]) list.push_back(a);
  // Stored in the order `aosat check` stores them: its ids "<pass>-<n>" number that order.
  const auto n_of = [](const std::string& id) {
    const auto dash = id.rfind('-');
    return dash == std::string::npos ? 0ull : std::strtoull(id.c_str() + dash + 1, nullptr, 10);
  };
  std::stable_sort(list.begin(), list.end(),
                   [&](const auto& a, const auto& b) { return n_of(a.id) < n_of(b.id); });
  const auto& run = m.run.at(pass_name);
  products::AnomalyRunInfo info;
  info.config = run.config;
  info.software_version = run.software_version;
  std::string skipped = run.skipped;
  for (std::size_t p = 0; !skipped.empty();) {
    const std::size_t nl = skipped.find('\n', p);
    info.skipped.push_back(skipped.substr(p, nl == std::string::npos ? nl : nl - p));
    if (nl == std::string::npos) break;
    p = nl + 1;
  }
  products::write_anomalies(product, list, info);
  if (catalogue) catalogue->record_anomalies(pass_name, list, tai_minus_utc_s);
  return list.size();
}

}  // namespace aosat::archiverd
