// aosat-consoled CONFIG.toml: the web console daemon (console_daemon.hpp, docs/console.md).
// SIGTERM/SIGINT stop it cleanly; exit status 0 ok, 1 failure, 2 bad usage or configuration.
#include <csignal>
#include <cstdio>

#include "aosat/dds/health.hpp"
#include "console_daemon.hpp"

namespace {
std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) {
  g_stop.store(true);
}  // only an atomic store: signal-safe
}  // namespace

int main(int argc, char** argv) {
  if (argc != 2 || std::string(argv[1]) == "--help") {
    std::fprintf(stderr, "usage: aosat-consoled CONFIG.toml   (see configs/consoled.toml)\n");
    return 2;
  }
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);
  std::signal(SIGPIPE, SIG_IGN);
  aosat::consoled::Config cfg;
  try {
    cfg = aosat::consoled::Config::load(argv[1]);
  } catch (const std::exception& e) {
    aosat::dds::log_line("consoled", std::string("configuration: ") + e.what());
    return 2;
  }
  try {
    return aosat::consoled::run(cfg, g_stop);
  } catch (const std::exception& e) {
    aosat::dds::log_line("consoled", std::string("fatal: ") + e.what());
    return 1;
  }
}
