// SPDX-License-Identifier: MIT
#pragma once

#include <gtest/gtest.h>

#include <chrono>
#include <zmq.hpp>

#include "restyle/stream.pb.h"

namespace restyle::test {

// A request sent on a REQ socket connected to restyled's control endpoint.
inline void send_control_request(zmq::socket_t& control, const v1::ControlRequest& req) {
  control.send(zmq::buffer(req.SerializeAsString()), zmq::send_flags::none);
}

// The reply that a poll has shown waiting on that socket; an undecodable one
// is a test failure.
inline v1::ControlReply read_control_reply(zmq::socket_t& control) {
  zmq::message_t m;
  (void)control.recv(m);
  v1::ControlReply reply;
  EXPECT_TRUE(reply.ParseFromArray(m.data(), static_cast<int>(m.size())));
  return reply;
}

// One request and its reply; a missing or undecodable reply is a test
// failure (the empty reply is returned then).
inline v1::ControlReply control_request(zmq::socket_t& control, const v1::ControlRequest& req,
                                        std::chrono::milliseconds timeout) {
  send_control_request(control, req);
  zmq::pollitem_t item{control.handle(), 0, ZMQ_POLLIN, 0};
  if (zmq::poll(&item, 1, timeout) <= 0) {
    ADD_FAILURE() << "no control reply";
    return v1::ControlReply{};
  }
  return read_control_reply(control);
}

}  // namespace restyle::test
