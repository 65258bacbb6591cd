// RawArchive: bytes appended exactly, sidecar round trip, clear errors.
#include "aosat/products/raw_archive.hpp"

#include <unistd.h>

#include <catch2/catch.hpp>
#include <fstream>
#include <iterator>
#include <vector>
#include "temp_dir.hpp"

using namespace aosat::products;

namespace {
std::filesystem::path temp_file(const std::string& name) {
  return aosat::testing::process_temp_root() /
         ("aosat-raw-" + std::to_string(::getpid()) + "-" + name);
}
}  // namespace

TEST_CASE("raw archive holds the bytes exactly as appended, in any chunking", "[raw_archive]") {
  const auto path = temp_file("a.cadu");
  std::vector<std::uint8_t> all;
  for (int i = 0; i < 100'000; ++i) all.push_back(static_cast<std::uint8_t>((i * 31) ^ (i >> 7)));
  RawArchiveMeta meta{123'456'789'000LL, 2.0e6, "lab", "P7", "tcp://127.0.0.1:1"};
  {
    RawArchive ar(path, meta, std::chrono::milliseconds(0));  // fsync on every append
    std::size_t off = 0;
    for (std::size_t chunk : {1u, 1278u, 1279u, 4096u, 7u}) {
      ar.append({all.data() + off, chunk});
      off += chunk;
    }
    ar.append({all.data() + off, all.size() - off});
    CHECK(ar.bytes_written() == all.size());
  }
  std::ifstream in(path, std::ios::binary);
  const std::vector<std::uint8_t> back{std::istreambuf_iterator<char>(in), {}};
  CHECK(back == all);
  const auto m = RawArchive::read_meta(path);
  REQUIRE(m);
  CHECK(m->t_start_tai_ns == 123'456'789'000LL);
  CHECK(m->bit_rate_bps == 2.0e6);
  CHECK(m->station == "lab");
  CHECK(m->pass_id == "P7");
}

TEST_CASE("raw archive errors name the file", "[raw_archive]") {
  CHECK_THROWS_WITH(RawArchive("/nonexistent-dir/x.cadu", {}),
                    Catch::Contains("/nonexistent-dir/x.cadu"));
  CHECK_FALSE(RawArchive::read_meta(temp_file("no-sidecar.cadu")));
  const auto bad = temp_file("bad.cadu");
  std::ofstream(RawArchive::meta_path(bad)) << "{\"t_start_tai_ns\": \"soon\"}";
  CHECK_THROWS_WITH(RawArchive::read_meta(bad), Catch::Contains("bad.cadu.json"));
}
