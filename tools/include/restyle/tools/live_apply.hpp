// SPDX-License-Identifier: MIT
#pragma once

#include <string>
#include <vector>

#include "restyle/core/live_filter.hpp"
#include "restyle/core/restyle.hpp"

namespace restyle::tools {

// Thrown when a feature is not in this build yet; the CLI exits 2 on it.
struct NotAvailable : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Runs the live filter over a clip frame by frame, exactly as the daemon
// does (zero lookahead). `action` empty: the filter recognises it.
Motion restyle_live(const StyleLibrary& library, const Motion& clip,
                    const std::vector<StyleWeight>& styles, const std::string& action,
                    const LiveOptions& options = {});

}  // namespace restyle::tools
