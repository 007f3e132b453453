// SPDX-License-Identifier: MIT
#include "restyle/tools/cli.hpp"

int main(int argc, char** argv) { return restyle::tools::run_cli(argc, argv); }
