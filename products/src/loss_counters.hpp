// The receive-chain counters of ingest::DecodeStats by their /losses/link names, shared by the
// writer (pass_product.cpp) and the reader (pass_reader.cpp) so the two never disagree.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "aosat/ingest/decode_stats.hpp"

namespace aosat::products::losses {

inline const std::vector<std::pair<std::string, std::uint64_t ingest::DecodeStats::*>>&
link_fields() {
  using S = ingest::DecodeStats;
  static const std::vector<std::pair<std::string, std::uint64_t S::*>> fields = {
      {"bytes_in", &S::bytes_in},
      {"bytes_skipped", &S::bytes_skipped},
      {"cadus_synced", &S::cadus_synced},
      {"codeblocks_clean", &S::codeblocks_clean},
      {"codeblocks_corrected", &S::codeblocks_corrected},
      {"rs_symbols_corrected", &S::rs_symbols_corrected},
      {"frames_ok", &S::frames_ok},
      {"frames_idle", &S::frames_idle},
      {"frames_lost_in_gaps", &S::frames_lost_in_gaps},
      {"packets_ok", &S::packets_ok},
      {"packets_idle", &S::packets_idle},
      {"samples_out", &S::samples_out},
      {"images_out", &S::images_out},
  };
  return fields;
}

// Per-VC frame counters follow the fields above as frames_vc0 .. frames_vc7.
inline std::string frames_vc_name(int vc) {
  return "frames_vc" + std::to_string(vc);
}

}  // namespace aosat::products::losses
