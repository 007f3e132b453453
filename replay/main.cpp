// SPDX-License-Identifier: MIT
#include "restyle/replay/cli.hpp"

int main(int argc, char** argv) { return restyle::replay::run_replay_cli(argc, argv); }
