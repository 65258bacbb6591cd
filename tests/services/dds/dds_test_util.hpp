// Shared by the DDS tests: a loopback-only node on a domain id private to this test process, so
// test binaries run in parallel (ctest -j) and by other engineers never see each other's samples.
#pragma once

#include <unistd.h>

#include <string>

#include "aosat/dds/qos_config.hpp"

namespace aosat::dds::test {

inline std::uint32_t private_domain_id() {
  // 1..200: ports 7400 + 250 x domain stay below 65536 (DDSI-RTPS 2.3 9.6.1.1).
  return 1 + static_cast<std::uint32_t>(getpid()) % 200;
}

inline NodeConfig loopback_config(std::uint32_t domain = private_domain_id()) {
  NodeConfig c;
  c.domain_id = domain;
  c.cyclone_config = std::string(AOSAT_SOURCE_DIR) + "/deploy/cyclonedds-loopback.xml";
  return c;
}

}  // namespace aosat::dds::test
