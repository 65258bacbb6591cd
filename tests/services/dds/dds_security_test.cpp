// DDS Security as deployed by deploy/security/make_test_pki.sh (OMG DDS-Security 1.1 builtin
// plugins, loaded through the [dds.security] table): between processes on loopback, participants
// with identities of our CA exchange telemetry; a participant without security, and one whose
// identity and policy documents come from another CA, receive none of it and none of their
// writes is accepted by the genuine reader. The same holds for every topic of the later stages
// (anomalies, product and twin statuses, twin observables, the rejection log, reconstruction
// results, grain tracks), each with its own IDL type (aosat-dds-probe).
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <regex>

#include "aosat/dds/topics.hpp"
#include "dds_test_util.hpp"
#include "process_util.hpp"
#include "temp_dir.hpp"

namespace fs = std::filesystem;
using namespace aosat::dds::test;
using namespace std::chrono_literals;

namespace {

const std::string kProbe = std::string(AOSAT_BINARY_DIR) + "/services/dds/aosat-dds-probe";
const std::string kPki = std::string(AOSAT_SOURCE_DIR) + "/deploy/security/make_test_pki.sh";

void write_config(const fs::path& file, std::uint32_t domain, const fs::path& pki,
                  const std::string& identity) {
  std::ofstream f(file);
  f << "[dds]\ndomain_id = " << domain << "\ncyclone_config = \"" << AOSAT_SOURCE_DIR
    << "/deploy/cyclonedds-loopback.xml\"\n";
  if (!identity.empty()) {
    f << "[dds.security]\nenabled = true\n"
      << "identity_ca = \"" << (pki / "ca_cert.pem").string() << "\"\n"
      << "identity_certificate = \"" << (pki / (identity + "_cert.pem")).string() << "\"\n"
      << "private_key = \"" << (pki / (identity + "_key.pem")).string() << "\"\n"
      << "permissions_ca = \"" << (pki / "ca_cert.pem").string() << "\"\n"
      << "governance = \"" << (pki / "governance.p7s").string() << "\"\n"
      << "permissions = \"" << (pki / "permissions.p7s").string() << "\"\n";
  }
}

long received(const Child& c) {
  std::smatch m;
  const std::string out = c.out();
  if (!std::regex_search(out, m, std::regex("received (\\d+)"))) return -1;
  return std::stol(m[1]);
}

// What a probe's "TOPIC received K" line says for one topic (-1: no such line).
long received_on(const Child& c, const std::string& topic) {
  std::smatch m;
  const std::string out = c.out();
  if (!std::regex_search(out, m, std::regex("(^|\n)" + topic + " received (\\d+)"))) return -1;
  return std::stol(m[2]);
}

}  // namespace

TEST_CASE("with security on, participants without a valid identity neither read nor inject",
          "[dds][security][multiprocess]") {
  const fs::path dir =
      aosat::testing::process_temp_root() / ("aosat_dds_security_" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::uint32_t domain = private_domain_id();
  REQUIRE(shell("bash " + kPki + " " + (dir / "pki").string() +
                " ingestd archiverd > /dev/null 2>&1") == 0);
  // An intruder with a well-formed identity and policies, all signed by a CA we do not trust.
  REQUIRE(shell("bash " + kPki + " " + (dir / "rogue").string() + " intruder > /dev/null 2>&1") ==
          0);
  write_config(dir / "ingestd.toml", domain, dir / "pki", "ingestd");
  write_config(dir / "archiverd.toml", domain, dir / "pki", "archiverd");
  write_config(dir / "plain.toml", domain, dir / "pki", "");
  write_config(dir / "intruder.toml", domain, dir / "rogue", "intruder");

  const std::string topic = "aosat_tm_PEN";
  const auto sub = [&](const std::string& who) {
    return Child({kProbe, (dir / (who + ".toml")).string(), "sub", topic, "100000", "6"},
                 (dir / (who + "_sub.out")).string(), (dir / (who + "_sub.err")).string());
  };
  const auto pub = [&](const std::string& who, int count) {
    return Child(
        {kProbe, (dir / (who + ".toml")).string(), "pub", topic, std::to_string(count), "2"},
        (dir / (who + "_pub.out")).string(), (dir / (who + "_pub.err")).string());
  };
  Child genuine_sub = sub("archiverd");
  Child plain_sub = sub("plain");
  Child intruder_sub = sub("intruder");
  std::this_thread::sleep_for(500ms);
  Child genuine_pub = pub("ingestd", 200);
  Child plain_pub = pub("plain", 30);
  Child intruder_pub = pub("intruder", 40);
  for (Child* c : {&genuine_pub, &plain_pub, &intruder_pub}) REQUIRE(c->wait(20s) == 0);
  for (Child* c : {&genuine_sub, &plain_sub, &intruder_sub}) REQUIRE(c->wait(20s) == 0);
  INFO("genuine sub stderr: " << genuine_sub.err());
  INFO("plain sub stderr: " << plain_sub.err());
  INFO("intruder sub stderr: " << intruder_sub.err());

  // The authenticated reader got exactly the authenticated writer's 200: none of the 70 samples
  // written by the two unauthenticated writers was accepted.
  CHECK(received(genuine_sub) == 200);
  // The unauthenticated readers saw only their own kind's writes, never the telemetry.
  CHECK(received(plain_sub) == 30);
  CHECK(received(intruder_sub) == 40);
  fs::remove_all(dir);
}

TEST_CASE("with security on, the later stages' topics reach only authenticated participants",
          "[dds][security][multiprocess]") {
  aosat::testing::TempDir tmp("dds-security-topics");
  const fs::path dir = tmp.path();
  const std::uint32_t domain = private_domain_id();
  REQUIRE(shell("bash " + kPki + " " + (dir / "pki").string() +
                " checkd consoled > /dev/null 2>&1") == 0);
  REQUIRE(shell("bash " + kPki + " " + (dir / "rogue").string() + " intruder > /dev/null 2>&1") ==
          0);
  write_config(dir / "checkd.toml", domain, dir / "pki", "checkd");
  write_config(dir / "consoled.toml", domain, dir / "pki", "consoled");
  write_config(dir / "plain.toml", domain, dir / "pki", "");
  write_config(dir / "intruder.toml", domain, dir / "rogue", "intruder");

  namespace t = aosat::dds::topic;
  const std::vector<std::string> topics = {
      t::kAnomaly,        t::kAnomalyRun, t::kProductStatus,      t::kTwinRunStatus,
      t::kTwinObservable, t::kRejection,  t::kPassReconstruction, t::kGrainTrack};
  std::string list;
  for (const auto& n : topics) list += (list.empty() ? "" : ",") + n;
  const auto sub = [&](const std::string& who, long expect) {
    return Child(
        {kProbe, (dir / (who + ".toml")).string(), "sub", list, std::to_string(expect), "8"},
        (dir / (who + "_sub.out")).string(), (dir / (who + "_sub.err")).string());
  };
  const auto pub = [&](const std::string& who, int count) {
    return Child(
        {kProbe, (dir / (who + ".toml")).string(), "pub", list, std::to_string(count), "3"},
        (dir / (who + "_pub.out")).string(), (dir / (who + "_pub.err")).string());
  };
  // Each reader waits for more than it may get, so that anything extra would be counted.
  Child genuine_sub = sub("consoled", 51);
  Child plain_sub = sub("plain", 31);
  Child intruder_sub = sub("intruder", 41);
  std::this_thread::sleep_for(500ms);
  Child genuine_pub = pub("checkd", 50);
  Child plain_pub = pub("plain", 30);
  Child intruder_pub = pub("intruder", 40);
  for (Child* c : {&genuine_pub, &plain_pub, &intruder_pub}) REQUIRE(c->wait(30s) == 0);
  for (Child* c : {&genuine_sub, &plain_sub, &intruder_sub}) REQUIRE(c->wait(30s) == 0);
  INFO("genuine sub: " << genuine_sub.out() << genuine_sub.err());
  INFO("genuine pub: " << genuine_pub.out() << genuine_pub.err());
  INFO("plain sub: " << plain_sub.out() << plain_sub.err());
  INFO("intruder sub: " << intruder_sub.out() << intruder_sub.err());
  for (const auto& topic : topics) {
    INFO(topic);
    // The authenticated reader: exactly the authenticated writer's 50 of each topic.
    CHECK(received_on(genuine_sub, topic) == 50);
    // The unauthenticated ones: only their own kind's writes, never the genuine samples.
    CHECK(received_on(plain_sub, topic) == 30);
    CHECK(received_on(intruder_sub, topic) == 40);
  }
}
