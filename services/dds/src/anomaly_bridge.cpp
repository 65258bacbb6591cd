#include "aosat/dds/anomaly_bridge.hpp"

#include "aosat/dds/health.hpp"

namespace aosat::dds {

void to_dds(const products::Anomaly& a, std::uint32_t pass_id, const std::string& pass_name,
            const std::string& source, bool provisional, aosat_topics_Anomaly& out) {
  out = aosat_topics_Anomaly{};
  copy_bounded(out.id, a.id);
  out.pass_id = pass_id;
  out.t_tai_ns = a.start_tai_ns;
  out.stop_tai_ns = a.stop_tai_ns;
  out.severity = a.severity == "critical"  ? aosat_topics_ALARM
                 : a.severity == "warning" ? aosat_topics_WARNING
                                           : aosat_topics_INFO;
  copy_bounded(out.source, source);
  copy_bounded(out.text, a.message);
  copy_bounded(out.pass_name, pass_name);
  copy_bounded(out.rule, a.rule);
  copy_bounded(out.kind, a.kind);
  copy_bounded(out.stream, a.stream);
  copy_bounded(out.field, a.field);
  out.samples = a.samples;
  out.value = a.value;
  out.limit = a.limit;
  copy_bounded(out.unit, a.unit);
  out.provisional = provisional;
}

products::Anomaly from_dds(const aosat_topics_Anomaly& in) {
  products::Anomaly a;
  a.id = in.id;
  a.rule = in.rule;
  a.kind = in.kind;
  a.severity = in.severity == aosat_topics_ALARM     ? "critical"
               : in.severity == aosat_topics_WARNING ? "warning"
                                                     : "info";
  a.stream = in.stream;
  a.field = in.field;
  a.start_tai_ns = in.t_tai_ns;
  a.stop_tai_ns = in.stop_tai_ns;
  a.samples = in.samples;
  a.value = in.value;
  a.limit = in.limit;
  a.unit = in.unit;
  a.message = in.text;
  return a;
}

}  // namespace aosat::dds
