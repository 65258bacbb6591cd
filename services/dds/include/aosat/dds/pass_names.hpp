// Per-pass names in the daemons' configs (docs/deploy.md "One pass after another"): "{pass_id}"
// in a pass name or a path stands for the DDS pass id of the pass a daemon is handling, so one
// set of configs gives every pass its own raw archive, product and anomaly ids. A daemon expands
// it once it knows the pass (ingestd when it starts one, the others from the first data they
// accept).
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

namespace aosat::dds {

inline constexpr std::string_view kPassIdPlaceholder = "{pass_id}";

inline bool names_pass(std::string_view s) {
  return s.find(kPassIdPlaceholder) != std::string_view::npos;
}

// s with every "{pass_id}" replaced by the decimal pass id.
inline std::string for_pass(std::string s, std::uint32_t pass_id) {
  const std::string id = std::to_string(pass_id);
  for (auto at = s.find(kPassIdPlaceholder); at != std::string::npos;
       at = s.find(kPassIdPlaceholder, at + id.size()))
    s.replace(at, kPassIdPlaceholder.size(), id);
  return s;
}

}  // namespace aosat::dds
