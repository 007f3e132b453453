// SPDX-License-Identifier: MIT
#pragma once

#include <string>

#include "restyle/replay/curve_client.hpp"
#include "restyle/stream.pb.h"

namespace restyle::replay {

// One control round trip with `restyled` (docs/PROTOCOL.md section 5): sends
// `request` (its version set to the protocol's) on a REQ socket connected to
// `endpoint` (with CURVE when `curve` is enabled: apply_curve_client and its
// errors) and returns the reply. Throws std::runtime_error naming the
// endpoint when no reply comes within `timeout_s` or the reply does not
// decode. A reply with ok = false is returned, not thrown.
v1::ControlReply control_request(const std::string& endpoint, v1::ControlRequest request,
                                 double timeout_s = 2.0, const CurveClient& curve = {});

// The stats reply as "key value" lines, easy to read and to grep: frames_in,
// frames_out, frames_restyled, frames_passed_through, frames_dropped,
// passed_through (reason=count ...), dropped, capture_to_publish_us and
// processing_us (count= p50= p99= p999= max=), skeletons_in, eos_in,
// uptime_s, then one `subject NAME key=value ...` line per subject.
std::string format_stats(const v1::ControlReply& reply);

// The list reply: styles, actions, then one line per subject.
std::string format_list(const v1::ControlReply& reply);

}  // namespace restyle::replay
