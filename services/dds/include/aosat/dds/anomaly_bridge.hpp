// Anomalies of the automated checks (products::Anomaly, plain data) <-> the Anomaly topic, and
// the two small status topics of the archive path (AnomalyRun, ProductStatus): used by
// aosat-checkd (publishes anomalies) and aosat-archiverd (stores the final ones, announces the
// finished product). Strings longer than the IDL bound are truncated.
#pragma once

#include <string>

#include "aosat/dds/topics.hpp"
#include "aosat/products/anomalies.hpp"

namespace aosat::dds {

void to_dds(const products::Anomaly& a, std::uint32_t pass_id, const std::string& pass_name,
            const std::string& source, bool provisional, aosat_topics_Anomaly& out);
products::Anomaly from_dds(const aosat_topics_Anomaly& in);

}  // namespace aosat::dds
