// aosat-twind CONFIG.toml: the twin daemon (twin_daemon.hpp). SIGTERM/SIGINT stop it
// cleanly; exit status 0 ok, 1 failure, 2 bad usage or configuration.
#include <csignal>
#include <cstdio>

#include "aosat/dds/health.hpp"
#include "twin_daemon.hpp"

namespace {
std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) {
  g_stop.store(true);
}  // only an atomic store: signal-safe
}  // namespace

int main(int argc, char** argv) {
  const bool enqueue = argc == 4 && std::string(argv[2]) == "--enqueue";
  if ((argc != 2 && !enqueue) || std::string(argv[1]) == "--help") {
    std::fprintf(stderr,
                 "usage: aosat-twind CONFIG.toml [--enqueue PASS.h5]   (see configs/twind.toml)\n");
    return 2;
  }
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);
  std::signal(SIGPIPE, SIG_IGN);
  aosat::twind::Config cfg;
  try {
    cfg = aosat::twind::Config::load(argv[1]);
    if (enqueue) cfg.enqueue = argv[3];
  } catch (const std::exception& e) {
    aosat::dds::log_line("twind", std::string("configuration: ") + e.what());
    return 2;
  }
  try {
    return aosat::twind::run(cfg, g_stop);
  } catch (const std::exception& e) {
    aosat::dds::log_line("twind", std::string("fatal: ") + e.what());
    return 1;
  }
}
