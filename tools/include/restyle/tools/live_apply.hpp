// SPDX-License-Identifier: MIT
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

#include "restyle/core/live_filter.hpp"
#include "restyle/core/restyle.hpp"

namespace restyle::tools {

// Thrown when a feature is not in this build yet; the CLI exits 2 on it.
struct NotAvailable : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// A command line that asks for something its own options rule out (an
// option of the other mode, a mix in live mode, a missing -o): bad usage,
// on which the CLI exits 2, as on every error CLI11 finds; not a failed step (1).
struct UsageError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

// Runs the live filter over a clip frame by frame, exactly as the daemon
// does (zero lookahead). `action` empty: the filter recognises it.
Motion restyle_live(const StyleLibrary& library, const Motion& clip,
                    const std::vector<StyleWeight>& styles, const std::string& action,
                    const LiveOptions& options = {});

}  // namespace restyle::tools
