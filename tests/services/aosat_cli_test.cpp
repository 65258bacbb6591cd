// The `aosat` command line: --help on each subcommand, exit 2 on bad usage, exit 1 with a
// one-line message naming the file on unreadable input; a noisy stream is not an error.
#include <catch2/catch.hpp>
#include <string>

#include "run_process.hpp"

using aosat::testing::run;
using aosat::testing::scratch_dir;

namespace {
const std::string kAosat = AOSAT_EXE;
}

TEST_CASE("every subcommand prints its usage with --help and exits 0", "[cli]") {
  const auto dir = scratch_dir("help");
  for (const std::string cmd : {"emulate", "ingest", "info", "experiments"}) {
    const auto r = run({kAosat, cmd, "--help"}, dir);
    CHECK(r.exit_code == 0);
    CHECK(r.out.rfind("usage: aosat " + cmd, 0) == 0);
  }
  const auto top = run({kAosat, "--help"}, dir);
  CHECK(top.exit_code == 0);
  CHECK(top.out.find("ingest") != std::string::npos);
}

TEST_CASE("bad usage exits 2 with a message naming the problem", "[cli]") {
  const auto dir = scratch_dir("usage");
  auto r = run({kAosat, "ingest", "x.cadu", "--out", "y.h5", "--frobnicate"}, dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("aosat ingest: unknown option '--frobnicate'") != std::string::npos);
  r = run({kAosat, "ingest", "x.cadu"}, dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("--out") != std::string::npos);
  r = run({kAosat, "emulate", "--duration", "-3", "--out", (dir / "e.cadu").string()}, dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("--duration") != std::string::npos);
  r = run({kAosat, "emulate"}, dir);
  CHECK(r.exit_code == 2);
  r = run({kAosat, "info"}, dir);
  CHECK(r.exit_code == 2);
  r = run({kAosat, "warp-drive"}, dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("unknown command 'warp-drive'") != std::string::npos);
  r = run({kAosat, "ingest", "tcp://localhost:notaport", "--out", "y.h5"}, dir);
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("port 'notaport'") != std::string::npos);
}

TEST_CASE("unreadable input exits 1 with one line naming the file", "[cli]") {
  const auto dir = scratch_dir("missing");
  const std::string missing = (dir / "x.cadu").string();
  auto r = run({kAosat, "ingest", missing, "--out", (dir / "y.h5").string()}, dir);
  CHECK(r.exit_code == 1);
  CHECK(r.err == "aosat ingest: cannot open '" + missing + "': No such file or directory\n");
  r = run({kAosat, "info", (dir / "nope.h5").string()}, dir);
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("nope.h5") != std::string::npos);
  // A closed port: connection refused, named.
  r = run({kAosat, "ingest", "tcp://127.0.0.1:1", "--out", (dir / "y.h5").string(),
           "--connect-timeout", "0.2"},
          dir);
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("tcp://127.0.0.1:1") != std::string::npos);
  // An output that cannot be created.
  const std::string cadu = (dir / "ok.cadu").string();
  REQUIRE(run({kAosat, "emulate", "--out", cadu, "--duration", "2", "--quiet"}, dir).exit_code ==
          0);
  r = run({kAosat, "ingest", cadu, "--out", "/nonexistent-dir/y.h5"}, dir);
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("/nonexistent-dir/y.h5") != std::string::npos);
}

TEST_CASE("a noisy stream is not an error: losses are counted in the product", "[cli]") {
  const auto dir = scratch_dir("noisy");
  const std::string cadu = (dir / "noisy.cadu").string();
  const std::string h5 = (dir / "noisy.h5").string();
  REQUIRE(
      run({kAosat, "emulate", "--out", cadu, "--duration", "5", "--ber", "2e-3", "--quiet"}, dir)
          .exit_code == 0);
  const auto r = run({kAosat, "ingest", cadu, "--out", h5, "--quiet"}, dir);
  CHECK(r.exit_code == 0);
  const auto info = run({kAosat, "info", h5}, dir);
  CHECK(info.exit_code == 0);
  CHECK(info.out.find("status    complete") != std::string::npos);
  // At BER 2e-3 a 1279-byte CADU has about 20 bit errors: RS corrects most of them.
  CHECK(info.out.find("codeblocks_corrected") != std::string::npos);
}
