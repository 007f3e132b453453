// SPDX-License-Identifier: MIT
#pragma once

namespace restyle::tools {

// The `restyle` command line: train, apply, synth, eval, inspect. Returns the
// process exit code (0 ok, 1 a bad file or failed step, 2 bad usage); prints
// one clear line on stderr for every error.
int run_cli(int argc, char** argv);

}  // namespace restyle::tools
