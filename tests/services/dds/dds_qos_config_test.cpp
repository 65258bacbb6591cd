// QoS classes from configs/qos.toml (services/dds/src/qos_config.cpp): the shipped classes say
// what docs/dds.md promises, they reach Cyclone unchanged, and bad configs name file, line, key.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include "aosat/dds/qos_config.hpp"
#include "aosat/dds/topics.hpp"
#include "temp_dir.hpp"

using namespace aosat::dds;

TEST_CASE("shipped QoS: science and images reliable keep-all transient-local, live best effort",
          "[dds][qos]") {
  const QosConfig q = QosConfig::embedded_default();
  const QosClass& imu = q.for_topic(topic::kImu);
  CHECK(imu.name == "science");
  CHECK(imu.reliable);
  CHECK(imu.keep_all);
  CHECK(imu.transient_local);
  CHECK(imu.durability_depth == 0);
  CHECK(q.for_topic(topic::kImage).name == "image");
  CHECK(q.for_topic(topic::kImage).keep_all);
  CHECK(q.for_topic(topic::kHealth).name == "status");
  CHECK(q.for_topic("aosat_tm_SOMETHING_NEW").name == "science");  // default_class
  const QosClass& live = q.by_name("live");
  CHECK_FALSE(live.reliable);
  CHECK_FALSE(live.keep_all);
  CHECK_FALSE(live.transient_local);
}

TEST_CASE("a class's policies reach the Cyclone QoS object unchanged", "[dds][qos]") {
  const QosConfig q = QosConfig::embedded_default();
  const Qos w = q.by_name("science").writer_qos();
  dds_reliability_kind_t rel{};
  dds_duration_t blocking = 0;
  REQUIRE(dds_qget_reliability(w.get(), &rel, &blocking));
  CHECK(rel == DDS_RELIABILITY_RELIABLE);
  CHECK(blocking == 5'000'000'000);
  dds_history_kind_t hist{};
  int32_t depth = 0;
  REQUIRE(dds_qget_history(w.get(), &hist, &depth));
  CHECK(hist == DDS_HISTORY_KEEP_ALL);
  dds_durability_kind_t dur{};
  REQUIRE(dds_qget_durability(w.get(), &dur));
  CHECK(dur == DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_duration_t cleanup = 0;
  dds_history_kind_t dhist{};
  int32_t ddepth = 0, ms = 0, mi = 0, mspi = 0;
  REQUIRE(dds_qget_durability_service(w.get(), &cleanup, &dhist, &ddepth, &ms, &mi, &mspi));
  CHECK(dhist == DDS_HISTORY_KEEP_ALL);
  int32_t max_samples = 0, max_instances = 0, per_instance = 0;
  REQUIRE(dds_qget_resource_limits(w.get(), &max_samples, &max_instances, &per_instance));
  CHECK(max_samples == 8'000'000);
  CHECK(max_instances == 16);

  const Qos live = q.by_name("live").reader_qos();
  REQUIRE(dds_qget_reliability(live.get(), &rel, &blocking));
  CHECK(rel == DDS_RELIABILITY_BEST_EFFORT);
  REQUIRE(dds_qget_history(live.get(), &hist, &depth));
  CHECK(hist == DDS_HISTORY_KEEP_LAST);
  CHECK(depth == 8);
  REQUIRE(dds_qget_resource_limits(live.get(), &max_samples, &max_instances, &per_instance));
  CHECK(max_samples == DDS_LENGTH_UNLIMITED);
}

TEST_CASE("bad QoS configs are rejected naming file, line and key", "[dds][qos]") {
  const std::string base = "default_class = \"a\"\n[class.a]\n";
  CHECK_THROWS_WITH(
      QosConfig::parse(base + "reliability = \"sometimes\"\n", "q.toml"),
      Catch::Contains("q.toml:3: class.a.reliability") && Catch::Contains("sometimes"));
  CHECK_THROWS_WITH(QosConfig::parse(base + "histroy = \"keep_all\"\n", "q.toml"),
                    Catch::Contains("q.toml:3: class.a.histroy: unknown key"));
  CHECK_THROWS_WITH(QosConfig::parse(base + "history = \"keep_last\"\ndepth = 0\n", "q.toml"),
                    Catch::Contains("class.a.depth"));
  CHECK_THROWS_WITH(
      QosConfig::parse(base + "max_samples = 10\nmax_samples_per_instance = 20\n", "q.toml"),
      Catch::Contains("q.toml:4: class.a.max_samples_per_instance: must not exceed max_samples"));
  CHECK_THROWS_WITH(QosConfig::parse(base + "[topics]\nx = \"nope\"\n", "q.toml"),
                    Catch::Contains("q.toml:4: topics.x: no [class.nope] defined"));
  CHECK_THROWS_WITH(QosConfig::parse("default_class = \"zz\"\n[class.a]\n", "q.toml"),
                    Catch::Contains("q.toml:1: default_class: no [class.zz] defined"));
  CHECK_THROWS_WITH(QosConfig::parse(base + "depth = [\n", "q.toml"),
                    Catch::Contains("q.toml:") && Catch::Contains("TOML syntax error"));
  CHECK_THROWS_WITH(QosConfig::load("/nonexistent/qos.toml"),
                    Catch::Contains("/nonexistent/qos.toml: cannot open"));
  CHECK_THROWS_WITH(QosConfig::embedded_default().by_name("fast"),
                    Catch::Contains("no QoS class \"fast\""));
}

TEST_CASE("[dds] table: relative files resolve against the config's folder, missing ones named",
          "[dds][qos]") {
  const auto dir = aosat::testing::process_temp_root() / "aosat_dds_qos_config_test";
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "cyclone.xml") << "<CycloneDDS/>";
  {
    const toml::table root =
        aosat::config::parse("domain_id = 12\ncyclone_config = \"cyclone.xml\"\n", "d.toml");
    const NodeConfig c = NodeConfig::from_table(aosat::config::Table(root, "d.toml"), dir);
    CHECK(c.domain_id == 12);
    CHECK(c.cyclone_config == (dir / "cyclone.xml").string());
    CHECK_FALSE(c.security.enabled);
  }
  {
    const toml::table root = aosat::config::parse("domain_id = 300\n", "d.toml");
    CHECK_THROWS_WITH(NodeConfig::from_table(aosat::config::Table(root, "d.toml"), dir),
                      Catch::Contains("d.toml:1: domain_id: must be 0..230"));
  }
  {
    const toml::table root =
        aosat::config::parse("[security]\nenabled = true\nidentity_ca = \"ca.pem\"\n", "d.toml");
    CHECK_THROWS_WITH(NodeConfig::from_table(aosat::config::Table(root, "d.toml"), dir),
                      Catch::Contains("d.toml:3: security.identity_ca: file not found"));
  }
  std::filesystem::remove_all(dir);
}
