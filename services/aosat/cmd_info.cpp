// `aosat info PRODUCT.h5 [--json]`: what a pass product holds: samples and packets per APID and
// stream, images, rejections by cause, time coverage, and whether the product is complete (a
// killed ingest leaves an incomplete one, opened here through a SWMR read).
#include <cstdio>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "aosat/products/pass_product.hpp"
#include "aosat/products/time_format.hpp"
#include "cli_util.hpp"
#include "commands.hpp"

namespace aosat::cli {
namespace {

constexpr const char* kCmd = "info";

const char* kUsage = R"(usage: aosat info PRODUCT.h5 [--json]

Summarizes a pass product (docs/products.md): per APID and stream the packets and samples, the
images per camera, the rejections by cause, the receive-chain counters, the time coverage, and
whether the product is complete.

options:
  --json            machine-readable output (one JSON object on stdout)
  --tai-minus-utc S TAI - UTC in seconds for printed UTC times (default: the product's attribute)
  -h, --help        this text

exit status: 0 ok (also for an incomplete product), 1 unreadable product, 2 bad usage
)";

std::string hex_apid(std::uint16_t apid) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "0x%03X", apid);
  return buf;
}

nlohmann::json to_json(const products::ProductSummary& s, std::int64_t tai_minus_utc_s) {
  using nlohmann::json;
  json j;
  j["path"] = s.path;
  j["complete"] = s.complete;
  j["opened_swmr"] = s.opened_swmr;
  j["pass_id"] = s.pass_id;
  j["station"] = s.station;
  j["software_version"] = s.software_version;
  j["dictionary"] = s.dictionary;
  json cov;
  cov["start_tai_ns"] = s.start_tai_ns;
  cov["stop_tai_ns"] = s.stop_tai_ns;
  cov["start_utc"] = products::tai_ns_to_utc_iso(s.start_tai_ns, tai_minus_utc_s);
  cov["stop_utc"] = products::tai_ns_to_utc_iso(s.stop_tai_ns, tai_minus_utc_s);
  cov["duration_s"] = double(s.stop_tai_ns - s.start_tai_ns) * 1e-9;
  j["coverage"] = cov;
  json streams = json::array();
  std::map<std::uint16_t, json> apids;
  for (const auto& st : s.streams) {
    streams.push_back({{"name", st.name},
                       {"group", st.group},
                       {"apid", st.apid},
                       {"packets", st.packets},
                       {"samples", st.samples},
                       {"first_tai_ns", st.first_tai_ns},
                       {"last_tai_ns", st.last_tai_ns}});
    auto& a = apids[st.apid];
    if (a.is_null()) a = {{"packets", 0}, {"samples", 0}, {"streams", json::array()}};
    a["packets"] = a["packets"].get<std::uint64_t>() + st.packets;
    a["samples"] = a["samples"].get<std::uint64_t>() + st.samples;
    a["streams"].push_back(st.name);
  }
  if (s.images > 0) {
    auto& a = apids[s.image_apid];
    if (a.is_null()) a = {{"streams", json::array()}};
    a["images"] = s.images;
    a["streams"].push_back("IMAGE");
  }
  j["streams"] = streams;
  json by_apid = json::object();
  for (auto& [apid, a] : apids) by_apid[hex_apid(apid)] = a;
  j["apids"] = by_apid;
  json cams = json::object();
  for (const auto& [cam, n] : s.images_by_camera) cams["cam" + std::to_string(cam)] = n;
  j["images"] = {{"total", s.images}, {"by_camera", cams}};
  j["samples_total"] = s.samples_total();
  j["rejected_by_cause"] = s.rejected_by_cause;
  j["link_counters"] = s.link_counters;
  j["rejections_logged"] = s.rejections_logged;
  j["time_correlation_segments"] = s.time_correlation_segments;
  return j;
}

void print_text(const products::ProductSummary& s, std::int64_t tai_minus_utc_s) {
  std::printf("product   %s\n", s.path.c_str());
  std::printf("status    %s\n",
              s.complete ? "complete"
                         : (s.opened_swmr ? "INCOMPLETE (the writer did not finish; read via SWMR)"
                                          : "INCOMPLETE (the writer did not finish)"));
  std::printf("pass      %s at %s (%s, dictionary %s)\n", s.pass_id.c_str(), s.station.c_str(),
              s.software_version.c_str(), s.dictionary.c_str());
  std::printf("coverage  %s .. %s (%.1f s)\n",
              products::tai_ns_to_utc_iso(s.start_tai_ns, tai_minus_utc_s).c_str(),
              products::tai_ns_to_utc_iso(s.stop_tai_ns, tai_minus_utc_s).c_str(),
              double(s.stop_tai_ns - s.start_tai_ns) * 1e-9);
  std::printf("\n%-6s %-22s %10s %10s\n", "APID", "stream", "packets", "samples");
  for (const auto& st : s.streams)
    std::printf("%-6s %-22s %10llu %10llu\n", hex_apid(st.apid).c_str(), st.name.c_str(),
                static_cast<unsigned long long>(st.packets),
                static_cast<unsigned long long>(st.samples));
  std::printf("%-6s %-22s %10s %10llu\n", hex_apid(s.image_apid).c_str(), "IMAGE (images)", "",
              static_cast<unsigned long long>(s.images));
  std::printf("total samples %llu, images %llu (",
              static_cast<unsigned long long>(s.samples_total()),
              static_cast<unsigned long long>(s.images));
  bool first = true;
  for (const auto& [cam, n] : s.images_by_camera) {
    std::printf("%scam%d %llu", first ? "" : ", ", cam, static_cast<unsigned long long>(n));
    first = false;
  }
  std::printf(")\n\nrejections by cause:\n");
  for (const auto& [cause, n] : s.rejected_by_cause)
    std::printf("  %-20s %10llu\n", cause.c_str(), static_cast<unsigned long long>(n));
  std::printf("receive chain:\n");
  for (const auto& [name, v] : s.link_counters)
    std::printf("  %-20s %10llu\n", name.c_str(), static_cast<unsigned long long>(v));
  std::printf("time correlation segments %llu, rejection log rows %llu\n",
              static_cast<unsigned long long>(s.time_correlation_segments),
              static_cast<unsigned long long>(s.rejections_logged));
}

}  // namespace

int cmd_info(int argc, char** argv) {
  Args args(argc, argv);
  std::string path;
  bool json = false;
  std::optional<std::int64_t> tai_minus_utc;
  while (args.more()) {
    const std::string a = args.next();
    if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      return kExitOk;
    } else if (a == "--json") {
      json = true;
    } else if (a == "--tai-minus-utc") {
      const auto v = args.value();
      tai_minus_utc = v ? parse_int(*v) : std::nullopt;
      if (!tai_minus_utc) return usage_error(kCmd, "--tai-minus-utc needs whole seconds");
    } else if (a.size() > 1 && a[0] == '-') {
      return usage_error(kCmd, "unknown option '" + a + "'");
    } else if (path.empty()) {
      path = a;
    } else {
      return usage_error(kCmd, "more than one product given ('" + path + "', '" + a + "')");
    }
  }
  if (path.empty()) return usage_error(kCmd, "no product given");
  try {
    const auto s = products::read_summary(path);
    const std::int64_t offset = tai_minus_utc.value_or(s.tai_minus_utc_s);
    if (json)
      std::cout << to_json(s, offset).dump(2) << "\n";
    else
      print_text(s, offset);
    return kExitOk;
  } catch (const std::exception& e) {
    return failure(kCmd, e.what());
  }
}

}  // namespace aosat::cli
