// SPDX-License-Identifier: MIT
#pragma once

#include <cerrno>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <zmq.hpp>

#include "restyle/core/skeleton.hpp"
#include "restyle/stream.pb.h"

namespace restyle::io {

// The stream protocol (docs/PROTOCOL.md): multipart ZeroMQ messages
// [topic, protobuf payload] on PUB/SUB, messages in proto/restyle/stream.proto.

// Written into every top-level message's `version` field. Readers accept
// version 0 (field absent: an older or minimal writer) up to this one.
inline constexpr std::uint32_t kStreamProtocolVersion = 1;

inline constexpr std::string_view kFrameTopic = "frame/";
inline constexpr std::string_view kSkeletonTopic = "skeleton/";
inline constexpr std::string_view kEosTopic = "eos/";

// Longest subject name accepted (bytes). Names are non-empty UTF-8 without '/'.
inline constexpr std::size_t kMaxSubjectBytes = 64;

// A skeleton or message that breaks a protocol rule; what() names the rule and
// where ("joint 3 (Spine): parent 5 is not an earlier joint").
class StreamError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// core -> proto, layout_id included. Allocates.
void skeleton_to_proto(const Skeleton& s, v1::Skeleton* out);
// proto -> core with validation: at least one joint, non-empty unique names,
// the first joint a root and every other parent an earlier joint (or -1),
// every channel a known value, at most one channel per axis and kind within a
// joint, up_axis 0..2, finite offsets, and a layout_id that (when non-zero)
// equals the one computed. Throws StreamError naming the first problem.
Skeleton skeleton_from_proto(const v1::Skeleton& p);

// "frame/<subject>" etc. Allocate.
std::string frame_topic(std::string_view subject);
std::string skeleton_topic(std::string_view subject);
std::string eos_topic(std::string_view subject);

enum class TopicKind : std::uint8_t { kFrame, kSkeleton, kEos, kUnknown };
struct Topic {
  TopicKind kind = TopicKind::kUnknown;
  std::string_view subject;  // points into the parsed text
};
// Splits an envelope; kUnknown for another prefix or an invalid subject name.
Topic parse_topic(std::string_view topic) noexcept;
bool valid_subject(std::string_view subject) noexcept;

// Why a ZeroMQ endpoint cannot be meant as written, or "" when it can: a
// tcp:// port past 65535 or not a number (libzmq reads it with atoi into 16
// bits, so :99999 bound :34463 and :55a :55 without a word). Other mistakes
// libzmq refuses itself.
std::string endpoint_problem(std::string_view endpoint);

// Serialises `m` into `buffer`, reusing its capacity (no allocation once the
// buffer has grown to the largest message). False if `m` cannot be encoded.
bool serialize_into(const google::protobuf::MessageLite& m, std::string& buffer) noexcept;

// Sends [topic, payload] without blocking. False when the socket would block
// (a PUB/XPUB never does: past its HWM it drops). zmq::error_t on a real error.
bool send_envelope(zmq::socket_t& socket, std::string_view topic, std::string_view payload);
// The same with messages already built: their contents are handed to libzmq
// without a copy (both are left empty once sent).
bool send_envelope(zmq::socket_t& socket, zmq::message_t& topic, zmq::message_t& payload);

// Receives one multipart message without blocking into `topic` and `payload`
// (their buffers are reused by libzmq). Returns the number of parts, 0 when
// nothing was waiting; parts beyond the second are read and discarded (but
// counted), so the socket is left at a message boundary. zmq::error_t on a
// real error (EINTR included: the caller re-checks its stop flag).
int recv_envelope(zmq::socket_t& socket, zmq::message_t& topic, zmq::message_t& payload);

// Receives the first part of a REP socket's next request without blocking;
// false when none is waiting, zmq::error_t on a real error (EINTR included,
// as recv_envelope). libzmq decides whether the reply will fit as it takes
// the request in, from the number of replies the connection has taken off,
// which the socket learns from a command every sndhwm/2 of them. It reads
// its commands when asked for its events (zmq::poll does), when it finds no
// request waiting, every 100th receive, and on a send at most once in 3
// million clock ticks (about 1 ms). A socket that answers request after
// request already waiting may read none, judge a free connection full and
// drop the reply without an error: a REQ client then waits for it forever
// (docs/RELIABILITY.md, entry 13). Asking for the events first reads them,
// so a connection's room is known up to the last command sent.
bool recv_request(zmq::socket_t& rep, zmq::message_t& part);

// Runs a libzmq bind, connect, disconnect, zmq_socket_monitor or
// non-blocking send (through `f`, which throws zmq::error_t) again when a
// signal interrupted it. libzmq
// looks at the socket's command queue before anything else and returns EINTR
// from there, before it has done anything, so a retry is the same call. A
// SIGHUP or Ctrl-C as a program starts, or libFuzzer's timer signal, would
// otherwise fail the start with "Interrupted system call".
template <typename F>
void retrying_eintr(F&& f) {
  for (;;) {
    try {
      f();
      return;
    } catch (const zmq::error_t& e) {
      if (e.num() != EINTR) throw;
    }
  }
}

}  // namespace restyle::io
