// The Debian package (deploy/CMakeLists.txt, docs/deploy.md): `cpack -G DEB` of this build tree
// into a TempDir, then what a station gets from it, read with dpkg-deb: every program, unit and
// station config, the console's front end, the declared dependencies, the conffiles, and a
// postinst that makes the aosat user and its state directories (run twice, in a private mount
// namespace over a copy of /etc, where the machine allows one). systemd-analyze verify checks the
// units against the unpacked tree when systemd-analyze is here.
#include <unistd.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "deb_package.hpp"
#include "temp_dir.hpp"

namespace fs = std::filesystem;
using aosat::testing::package;
using aosat::testing::Package;
using aosat::testing::read_text;
using aosat::testing::Result;
using aosat::testing::run;

namespace {

const std::vector<std::string> kDaemons = {"aosat-ingestd", "aosat-archiverd", "aosat-reconstructd",
                                           "aosat-checkd",  "aosat-twind",     "aosat-consoled"};
const std::vector<std::string> kConfigs = {"ingestd", "archiverd", "reconstructd",
                                           "checkd",  "twind",     "consoled"};

}  // namespace

TEST_CASE(
    "the .deb holds every program, unit, station config and the console, with its dependencies") {
  const Package& pkg = package();
  INFO(pkg.cpack_log);
  REQUIRE(!pkg.deb.empty());
  const std::string deb = pkg.deb.string();

  const Result fields = run("dpkg-deb -f '" + deb + "' Package Version Depends");
  REQUIRE(fields.rc == 0);
  INFO(fields.out);
  CHECK(fields.out.find("Package: aosat\n") != std::string::npos);
  CHECK(fields.out.find(std::string("Version: ") + AOSAT_VERSION) != std::string::npos);
  // dpkg-shlibdeps's share (the link lines) and the declared ones (dlopen, postinst).
  for (const char* dep : {"libhdf5-103", "libhdf5-hl", "libddsc0debian", "libopencv-core",
                          "libsqlite3-0", "libfec0", "libgomp1", "adduser", "openssl"})
    CHECK(fields.out.find(dep) != std::string::npos);

  const Result listing = run("dpkg-deb -c '" + deb + "'");
  REQUIRE(listing.rc == 0);
  std::set<std::string> paths;
  std::istringstream lines(listing.out);
  for (std::string line; std::getline(lines, line);) {
    const auto at = line.find(" ./");
    if (at != std::string::npos) paths.insert(line.substr(at + 1));
  }
  std::vector<std::string> expected = {"./opt/aosat/bin/aosat",
                                       "./etc/aosat/cyclonedds.xml",
                                       "./opt/aosat/share/aosat/web/index.html",
                                       "./opt/aosat/share/aosat/web/app.js",
                                       "./opt/aosat/share/aosat/configs/telemetry_dictionary.toml",
                                       "./opt/aosat/share/doc/aosat/deploy.md"};
  for (const auto& d : kDaemons) {
    expected.push_back("./opt/aosat/bin/" + d);
    expected.push_back("./lib/systemd/system/" + d + ".service");
  }
  for (const auto& c : kConfigs) expected.push_back("./etc/aosat/" + c + ".toml");
  for (const auto& e : expected) {
    INFO("in the package: " << e);
    CHECK(paths.count(e) == 1);
  }

  aosat::testing::TempDir work("deb-contents");
  REQUIRE(run("dpkg-deb -e '" + deb + "' '" + (work / "DEBIAN").string() + "'").rc == 0);
  const std::string conffiles = read_text(work / "DEBIAN" / "conffiles");
  for (const auto& c : kConfigs)
    CHECK(conffiles.find("/etc/aosat/" + c + ".toml\n") != std::string::npos);
  const std::string postinst = read_text(work / "DEBIAN" / "postinst");
  CHECK(postinst.find("adduser --system") != std::string::npos);
  CHECK(run("sh -n '" + (work / "DEBIAN" / "postinst").string() + "'").rc == 0);
  CHECK(run("sh -n '" + (work / "DEBIAN" / "prerm").string() + "'").rc == 0);

  // The unpacked tree: each unit starts its installed program on its installed config, as the
  // aosat user, and the configs name station paths only (none of the source tree's ../).
  const fs::path root = work / "root";
  REQUIRE(run("dpkg-deb -x '" + deb + "' '" + root.string() + "'").rc == 0);
  for (std::size_t i = 0; i < kDaemons.size(); ++i) {
    const std::string unit = read_text(root / "lib/systemd/system" / (kDaemons[i] + ".service"));
    INFO(kDaemons[i]);
    CHECK(unit.find("ExecStart=/opt/aosat/bin/" + kDaemons[i] + " /etc/aosat/" + kConfigs[i] +
                    ".toml") != std::string::npos);
    CHECK(unit.find("User=aosat\n") != std::string::npos);
    CHECK(fs::is_regular_file(root / "opt/aosat/bin" / kDaemons[i]));
    const std::string config = read_text(root / "etc/aosat" / (kConfigs[i] + ".toml"));
    CHECK(config.find("\"../") == std::string::npos);
    CHECK(config.find("cyclone_config = \"/etc/aosat/cyclonedds.xml\"") != std::string::npos);
  }
  // One product and raw archive per pass (docs/deploy.md "One pass after another").
  CHECK(read_text(root / "etc/aosat/archiverd.toml")
            .find("product = \"/var/lib/aosat/products/AOSAT-{pass_id}.h5\"") != std::string::npos);
  CHECK(read_text(root / "etc/aosat/ingestd.toml").find("pass_id = \"auto\"") != std::string::npos);
  CHECK(read_text(root / "etc/aosat/consoled.toml")
            .find("web_root = \"/opt/aosat/share/aosat/web\"") != std::string::npos);
  // The installed program runs (stripped, on this machine's libraries).
  const Result version = run("'" + (root / "opt/aosat/bin/aosat").string() + "' --version");
  CHECK(version.rc == 0);
  CHECK(version.out.find(AOSAT_VERSION) != std::string::npos);

  // systemd's own reading of the units, against the unpacked tree: ExecStart resolved in it, and
  // the targets they name from this machine's units (copied beside ours, never over them).
  if (run("command -v systemd-analyze").rc != 0 || !fs::is_directory("/lib/systemd/system")) {
    WARN("systemd-analyze or /lib/systemd/system not here: the units' systemd check is skipped");
  } else {
    REQUIRE(
        run("cp -an /lib/systemd/system/. '" + (root / "lib/systemd/system").string() + "/'").rc ==
        0);
    std::string units;
    for (const auto& d : kDaemons)
      units += " '" + (root / "lib/systemd/system" / (d + ".service")).string() + "'";
    const Result verify = run("SYSTEMD_LOG_LEVEL=warning systemd-analyze verify --man=no --root='" +
                              root.string() + "'" + units);
    INFO(verify.out);
    CHECK(verify.rc == 0);
    // Unknown keys and bad values are warnings (exit 0): any line about our units fails too.
    CHECK(verify.out.find("aosat-") == std::string::npos);
  }
}

TEST_CASE(
    "the postinst creates the aosat user and its state directories, and a second run changes "
    "nothing") {
  if (::geteuid() != 0 || run("unshare -m true").rc != 0) {
    WARN("no private mount namespace here (needs root and unshare -m): the postinst is not run");
    return;
  }
  const Package& pkg = package();
  REQUIRE(!pkg.deb.empty());
  aosat::testing::TempDir work("deb-postinst");
  REQUIRE(run("dpkg-deb -e '" + pkg.deb.string() + "' '" + (work / "DEBIAN").string() + "'").rc ==
          0);
  // In the namespace /etc and /var/lib are copies (bind mounts, gone with the namespace): the
  // postinst's adduser, addgroup and install -d act on them, never on this machine. Any step of
  // that set-up that fails stops the script with 77 before the postinst runs.
  const std::string w = work.path().string();
  const bool host_had_user = run("getent passwd aosat").rc == 0;
  std::ofstream(work / "inside.sh")
      << "set -e\n"
      << "cp -a /etc '" << w << "/etc' || exit 77\n"
      << "mkdir '" << w << "/varlib' || exit 77\n"
      << "mount --bind '" << w << "/etc' /etc || exit 77\n"
      << "mount --bind '" << w << "/varlib' /var/lib || exit 77\n"
      << "sh '" << w << "/DEBIAN/postinst' configure\n"
      << "first=$(getent passwd aosat; getent group aosat; "
         "stat -c '%U:%G:%a %n' /var/lib/aosat /var/lib/aosat/beds /etc/aosat/pki)\n"
      << "sh '" << w << "/DEBIAN/postinst' configure 0.0.9\n"
      << "second=$(getent passwd aosat; getent group aosat; "
         "stat -c '%U:%G:%a %n' /var/lib/aosat /var/lib/aosat/beds /etc/aosat/pki)\n"
      << "echo \"$first\"\n"
      << "[ \"$first\" = \"$second\" ] || { echo CHANGED; echo \"$second\"; exit 3; }\n";
  const Result r = run("unshare -m --propagation private sh '" + w + "/inside.sh'");
  INFO(r.out);
  if (r.rc == 77) {
    // A sandbox that allows the namespace may still refuse the bind mounts or the copy of /etc.
    WARN("the throwaway /etc and /var/lib could not be set up here: the postinst is not run\n"
         << r.out);
    return;
  }
  REQUIRE(r.rc == 0);
  CHECK(r.out.find("aosat:x:") != std::string::npos);
  CHECK(r.out.find(":/var/lib/aosat:/usr/sbin/nologin") != std::string::npos);
  CHECK(r.out.find("aosat:aosat:750 /var/lib/aosat\n") != std::string::npos);
  CHECK(r.out.find("aosat:aosat:750 /var/lib/aosat/beds\n") != std::string::npos);
  CHECK(r.out.find("root:aosat:750 /etc/aosat/pki") != std::string::npos);
  // This machine was not touched.
  CHECK((run("getent passwd aosat").rc == 0) == host_had_user);
}
