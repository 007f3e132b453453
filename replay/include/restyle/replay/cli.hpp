// SPDX-License-Identifier: MIT
#pragma once

namespace restyle::replay {

// The `restyle-replay` command line: play, record, control. Returns the
// process exit code (0 ok, 1 a bad file or a failed step, 2 bad usage) and
// prints one line on stderr for every error. Installs SIGINT and SIGTERM
// handlers that stop play and record cleanly (end of stream sent, files
// written).
int run_replay_cli(int argc, char** argv);

}  // namespace restyle::replay
