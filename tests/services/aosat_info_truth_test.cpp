// End to end through the executable: emulate -> ingest -> info --json, whose counts per APID and
// stream must equal the emulator's ground truth; and decoding the raw archive again gives the
// same product as the first decode.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>
#include <string>

#include "run_process.hpp"

using aosat::testing::run;
using aosat::testing::scratch_dir;
using aosat::testing::slurp;
using nlohmann::json;

namespace {
const std::string kAosat = AOSAT_EXE;
}

TEST_CASE("aosat info --json counts equal the emulator's truth per APID and stream",
          "[cli][truth]") {
  const auto dir = scratch_dir("truth");
  const std::string cadu = (dir / "pass.cadu").string();
  const std::string raw = (dir / "raw.cadu").string();
  const std::string h5 = (dir / "pass.h5").string();
  const std::string cat = (dir / "cat.sqlite").string();
  const std::string truth_file = (dir / "truth.json").string();
  REQUIRE(run({kAosat, "emulate", "--out", cadu, "--duration", "30", "--seed", "5", "--truth",
               truth_file, "--quiet"},
              dir)
              .exit_code == 0);
  const auto ing =
      run({kAosat, "ingest", cadu, "--out", h5, "--raw", raw, "--catalogue", cat, "--quiet"}, dir);
  REQUIRE(ing.exit_code == 0);
  const auto info = run({kAosat, "info", h5, "--json"}, dir);
  REQUIRE(info.exit_code == 0);
  const json p = json::parse(info.out);
  const json t = json::parse(slurp(truth_file));
  CHECK(p["complete"] == true);

  // Samples per stream: everything sent, less the copies a receiver drops as duplicates.
  REQUIRE(t["streams"].size() >= 10);
  std::map<std::string, std::uint64_t> product_samples;
  for (const auto& s : p["streams"]) product_samples[s["name"]] = s["samples"];
  for (const auto& [name, s] : t["streams"].items()) {
    INFO("stream " << name);
    const std::uint64_t expect =
        s["samples"].get<std::uint64_t>() - s["samples_redump"].get<std::uint64_t>();
    CHECK(product_samples[name] == expect);
  }
  // Packets per APID (image segments are not kept apart; images are counted instead).
  for (const auto& [apid, a] : t["apids"].items()) {
    INFO("APID " << apid);
    REQUIRE(p["apids"].contains(apid));
    if (apid == "0x060") continue;
    CHECK(p["apids"][apid]["packets"].get<std::uint64_t>() ==
          a["packets"].get<std::uint64_t>() - a["packets_redump"].get<std::uint64_t>());
  }
  CHECK(p["images"]["total"] == t["images"]["total"]);
  CHECK(p["images"]["by_camera"] == t["images"]["by_camera"]);
  CHECK(p["rejected_by_cause"]["crc"] == 0);
  CHECK(p["rejected_by_cause"]["rs_uncorrectable"] == 0);

  // The raw archive is the stream byte for byte; decoding it again gives the same product.
  CHECK(slurp(raw) == slurp(cadu));
  const std::string h5_again = (dir / "again.h5").string();
  REQUIRE(run({kAosat, "ingest", raw, "--out", h5_again, "--quiet"}, dir).exit_code == 0);
  json again = json::parse(run({kAosat, "info", h5_again, "--json"}, dir).out);
  json first = p;
  first.erase("path");
  again.erase("path");
  CHECK(again == first);
}
