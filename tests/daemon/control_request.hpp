// SPDX-License-Identifier: MIT
#pragma once

#include <gtest/gtest.h>

#include <chrono>
#include <zmq.hpp>

#include "restyle/stream.pb.h"

namespace restyle::test {

// One request on a REQ socket connected to restyled's control endpoint and its
// reply; a missing or undecodable reply is a test failure (the empty reply is
// returned then).
inline v1::ControlReply control_request(zmq::socket_t& control, const v1::ControlRequest& req,
                                        std::chrono::milliseconds timeout) {
  control.send(zmq::buffer(req.SerializeAsString()), zmq::send_flags::none);
  zmq::pollitem_t item{control.handle(), 0, ZMQ_POLLIN, 0};
  v1::ControlReply reply;
  if (zmq::poll(&item, 1, timeout) <= 0) {
    ADD_FAILURE() << "no control reply";
    return reply;
  }
  zmq::message_t m;
  (void)control.recv(m);
  EXPECT_TRUE(reply.ParseFromArray(m.data(), static_cast<int>(m.size())));
  return reply;
}

}  // namespace restyle::test
