// Subcommands of the `aosat` tool. Each lives in its own cmd_NAME.cpp, parses its own options,
// prints --help, and returns the process exit code (0 ok, 2 bad usage, 1 failure).
#pragma once

namespace aosat::cli {

int cmd_emulate(int argc, char** argv);
int cmd_ingest(int argc, char** argv);
int cmd_info(int argc, char** argv);
int cmd_experiments(int argc, char** argv);
int cmd_plot(int argc, char** argv);
// `aosat report` (cmd_report.cpp): the static HTML report of a pass product.
int cmd_report(int argc, char** argv);
// `aosat fit` (cmd_fit.cpp): material-parameter fit of the twin to passes (docs/fit.md).
int cmd_fit(int argc, char** argv, const char* version);
int cmd_twin(int argc, char** argv);
// `aosat twin --pass ...` (cmd_twin_replay.cpp): the synchronised twin on a pass product.
int cmd_twin_replay(int argc, char** argv, const char* version);
int cmd_reconstruct(int argc, char** argv);
// `aosat check` / `aosat anomalies` (cmd_check.cpp, cmd_anomalies.cpp): the anomaly checks.
int cmd_check(int argc, char** argv, const char* version);
int cmd_anomalies(int argc, char** argv);
// `aosat replay` (cmd_replay.cpp): a stored pass republished on DDS (services/playback).
int cmd_replay(int argc, char** argv);

}  // namespace aosat::cli
