// SPDX-License-Identifier: MIT
// The control-request handler, interleaved with frames: a fresh daemon with
// subject "alice" announced is fed records (fuzz_support.hpp); an even kind
// is one ControlRequest (the bytes as they would arrive on the socket), an
// odd kind one frame payload of subject alice or bob. Every request must get
// a reply that decodes, says ok with no error or not ok with one, and the
// books must balance at the end. A reload naming another file is skipped:
// the file system is not the target (the daemon refuses non-regular files,
// tested in the normal suite), so reloads are of the served file.
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_support.hpp"
#include "restyle/io/stream.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace restyle;
  static const std::string announce = [] {
    v1::SkeletonUpdate u;
    u.set_version(io::kStreamProtocolVersion);
    u.set_subject("alice");
    io::skeleton_to_proto(fuzz::synth_library().skeleton, u.mutable_skeleton());
    return u.SerializeAsString();
  }();
  auto d = fuzz::make_daemon(4);
  d->handle_input(io::skeleton_topic("alice"), announce);
  fuzz::RecordReader reader({reinterpret_cast<const char*>(data), size});
  fuzz::Record r;
  int n = 0;
  while (reader.next(&r) && n++ < 1024) {
    if (r.kind & 1) {
      d->handle_input(io::frame_topic(r.subject & 1 ? "bob" : "alice"), r.bytes);
      continue;
    }
    v1::ControlRequest peek;
    if (peek.ParseFromArray(r.bytes.data(), static_cast<int>(r.bytes.size())) &&
        peek.has_reload() && !peek.reload().path().empty() &&
        peek.reload().path() != fuzz::model_path())
      continue;
    v1::ControlReply reply;
    if (!reply.ParseFromString(d->handle_control(r.bytes))) fuzz::fail("reply does not decode");
    if (reply.ok() != reply.error().empty()) fuzz::fail("ok and error disagree");
    if (reply.version() != io::kStreamProtocolVersion) fuzz::fail("reply without a version");
  }
  v1::ControlRequest req;
  req.mutable_stats();
  v1::ControlReply reply;
  if (!reply.ParseFromString(d->handle_control(req.SerializeAsString())))
    fuzz::fail("stats reply does not decode");
  const v1::Stats& st = reply.stats();
  if (st.frames_in() != st.frames_out() + st.frames_dropped()) fuzz::fail("books do not balance");
  return 0;
}
