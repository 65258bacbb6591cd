// The Debian package installed and run (docs/deploy.md "The install test"): this build's .deb
// (cpack, deb_package.hpp) installed with `dpkg -i` in a throwaway root, and two passes run there
// with the installed programs and the installed /etc/aosat configs, as the aosat user the
// postinst made: ingestd, archiverd, reconstructd and checkd, fed by the installed `aosat
// emulate` on the station port ingestd.toml names. install_and_run_passes.sh does the root (an
// overlay over / with a tmpfs upper layer, chroot) in private mount, network and PID namespaces,
// so nothing reaches this machine and every process it starts dies with it; it leaves the station's
// products, raw archives and logs in this test's TempDir. Where the machine cannot make such a
// root (not root, no namespaces, no overlay mount, the package's Depends not installed here) the
// test says why and passes.
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <ctime>
#include <filesystem>
#include <iostream>
#include <map>
#include <regex>
#include <set>
#include <string>
#include <vector>

#include "aosat/products/catalogue.hpp"
#include "aosat/products/pass_product.hpp"
#include "deb_package.hpp"
#include "temp_dir.hpp"

namespace fs = std::filesystem;
using aosat::testing::read_text;
using aosat::testing::Result;
using aosat::testing::run;
namespace products = aosat::products;

namespace {

std::map<std::string, std::size_t> samples_by_stream(const products::ProductSummary& s) {
  std::map<std::string, std::size_t> m;
  for (const auto& st : s.streams) m[st.name] = st.samples;
  return m;
}

}  // namespace

TEST_CASE(
    "the .deb installed in a fresh root runs two passes with its own configs and user: one "
    "product per pass, each equal to aosat ingest of its raw archive") {
  if (::geteuid() != 0 || run("unshare -m -n -p -f --propagation private true").rc != 0) {
    WARN(
        "no private mount, network and PID namespaces here (needs root and unshare): the "
        ".deb is not installed and run");
    return;
  }
  const bool host_had_user = run("getent passwd aosat").rc == 0;
  const bool host_had_opt = fs::exists("/opt/aosat");
  const auto& pkg = aosat::testing::package();
  if (pkg.deb.empty()) std::cerr << "cpack:\n" << pkg.cpack_log;
  REQUIRE(!pkg.deb.empty());

  aosat::testing::TempDir work("deb-install");
  const fs::path out = work / "out";
  const Result r = run("unshare -m -n -p -f --propagation private sh '" AOSAT_DEPLOY_TEST_DIR
                       "/install_and_run_passes.sh' '" +
                       pkg.deb.string() + "' '" + work.path().string() + "' 2");
  if (r.rc == 77) {
    WARN(r.out);
    return;
  }
  INFO(r.out);
  if (r.rc != 0) {
    // The script names the pass and daemon; their logs tell what went wrong.
    for (const auto& e : fs::directory_iterator(out))
      if (e.path().extension() == ".log" || e.path().extension() == ".exit")
        std::cerr << "---- " << e.path().filename().string() << ":\n" << read_text(e.path());
  }
  REQUIRE(r.rc == 0);

  // The postinst's user and state directories.
  CHECK(read_text(out / "passwd.txt").find(":/var/lib/aosat:/usr/sbin/nologin") !=
        std::string::npos);
  CHECK(read_text(out / "dirs.txt").find("aosat:aosat:750 /var/lib/aosat\n") != std::string::npos);
  // Every daemon finished its pass with status 0 (ingestd stopped by SIGTERM, as systemd does).
  for (const char* pass : {"pass1", "pass2"}) {
    const std::string exits = read_text(out / (std::string(pass) + ".exit"));
    INFO(pass << " exits:\n" << exits);
    for (const char* d : {"archiverd 0\n", "reconstructd 0\n", "checkd 0\n", "ingestd 0\n"})
      CHECK(exits.find(d) != std::string::npos);
  }

  // Two passes, two ids (ingestd's pass_id = "auto": the UTC second each began), each with its
  // own raw archive and product named as the installed configs say, nothing edited between.
  std::vector<std::string> ids;
  const std::regex raw_name(R"(AOSAT-([0-9]+)\.cadu)");
  for (const auto& e : fs::directory_iterator(out / "raw")) {
    std::smatch m;
    const std::string name = e.path().filename().string();
    if (std::regex_match(name, m, raw_name)) ids.push_back(m[1]);
  }
  std::sort(ids.begin(), ids.end());
  REQUIRE(ids.size() == 2);
  CHECK(ids[0] != ids[1]);
  const long long now_s = static_cast<long long>(::time(nullptr));
  for (const auto& id : ids) {
    INFO("pass id " << id);
    CHECK(std::stoll(id) > now_s - 3600);  // a UTC second of this run
    CHECK(std::stoll(id) <= now_s);
  }
  // The last pass ended: ingestd's next start is a new pass, not a resume.
  CHECK(read_text(out / "ingestd.pass") == ids[1] + " ended\n");
  // The second archiver, started while the first pass's ingestd still served that pass, left
  // the finished pass alone.
  CHECK(
      read_text(out / "pass2.archiverd.log").find("DDS pass " + ids[0] + " is archived already") !=
      std::string::npos);

  const products::Catalogue catalogue(out / "catalogue.sqlite",
                                      products::CatalogueAccess::kReadOnly);
  std::map<std::string, products::PassRecord> catalogued;
  for (const auto& p : catalogue.passes()) catalogued[p.pass_id] = p;
  REQUIRE(catalogued.size() == 2);
  for (std::size_t i = 0; i < ids.size(); ++i) {
    const std::string name = "AOSAT-" + ids[i];
    INFO(name);
    const fs::path station_product = out / "products" / (name + ".h5");
    const fs::path cli_product = out / "cli" / (name + ".h5");
    INFO(
        "aosat ingest: " << aosat::testing::without_tabs(read_text(out / "cli" / (name + ".log"))));
    REQUIRE(fs::is_regular_file(station_product));
    REQUIRE(fs::is_regular_file(cli_product));
    const auto a = products::read_summary(cli_product);
    const auto b = products::read_summary(station_product);
    CHECK(a.complete);
    CHECK(b.complete);
    CHECK(b.pass_id == name);
    CHECK(a.pass_id == name);
    // Every sample and image the raw archive holds, once: the same counts per stream.
    CHECK(b.samples_total() > 1000);
    CHECK(b.images > 0);
    CHECK(samples_by_stream(b) == samples_by_stream(a));
    CHECK(b.images == a.images);
    // And the same data, by h5diff, group by group (the station's has /reconstruct and
    // /anomalies too; the root's attributes name the writer).
    if (run("command -v h5diff").rc == 0) {
      for (const char* g :
           {"/telemetry", "/images", "/events", "/losses", "/time_correlation", "/experiments"}) {
        const Result d = run("h5diff '" + station_product.string() + "' '" + cli_product.string() +
                             "' " + g + " " + g);
        INFO(g << ": " << d.out);
        CHECK(d.rc == 0);
      }
    }
    // reconstructd's result and checkd's verdict, written in by the archiver (a station runs
    // every daemon: reconstruct_wait_s and anomalies_wait_s are set in the installed config).
    const Result groups = run("h5ls '" + station_product.string() + "'");
    CHECK(groups.out.find("reconstruct") != std::string::npos);
    CHECK(groups.out.find("anomalies") != std::string::npos);
    REQUIRE(catalogued.count(name) == 1);
    CHECK(catalogued[name].status == "complete");
    CHECK(catalogued[name].product_path == "/var/lib/aosat/products/" + name + ".h5");
  }
  // This machine was not touched.
  CHECK((run("getent passwd aosat").rc == 0) == host_had_user);
  CHECK(fs::exists("/opt/aosat") == host_had_opt);
}
