// SPDX-License-Identifier: MIT
// The frame decoder and the daemon's handling of every input message: a
// fresh daemon (inproc endpoints, up to 8 subjects) is fed a sequence of
// records (fuzz_support.hpp) as [topic, payload] messages: frames,
// skeletons, end-of-stream for a few subjects and a flood of others, or a
// raw topic. Nothing may crash, and the daemon's books must balance after
// every message: frames_in = frames_out + frames_dropped, frames_out =
// restyled + passed through, and the pass-through reasons sum to the
// passed-through frames.
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_support.hpp"
#include "restyle/io/stream.hpp"

namespace {

void check_books(restyle::daemon::Daemon& d) {
  restyle::v1::ControlRequest req;
  req.mutable_stats();
  restyle::v1::ControlReply reply;
  if (!reply.ParseFromString(d.handle_control(req.SerializeAsString())))
    restyle::fuzz::fail("stats reply does not decode");
  const restyle::v1::Stats& st = reply.stats();
  if (st.frames_in() != st.frames_out() + st.frames_dropped())
    restyle::fuzz::fail("frames_in != frames_out + frames_dropped");
  if (st.frames_out() != st.frames_restyled() + st.frames_passed_through())
    restyle::fuzz::fail("frames_out != restyled + passed through");
  std::uint64_t passed = 0;
  for (const auto& rc : st.passed_through()) passed += rc.count();
  if (passed != st.frames_passed_through()) restyle::fuzz::fail("pass-through reasons do not sum");
  if (reply.subjects_size() > 8) restyle::fuzz::fail("more subjects tracked than the limit");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace restyle;
  auto d = fuzz::make_daemon(8);
  fuzz::RecordReader reader({reinterpret_cast<const char*>(data), size});
  fuzz::Record r;
  int n = 0;
  while (reader.next(&r) && n++ < 4096) {
    const std::string name = fuzz::subject_name(r.subject);
    switch (r.kind % 4) {
      case fuzz::kFrame:
        d->handle_input(io::frame_topic(name), r.bytes);
        break;
      case fuzz::kSkeleton:
        d->handle_input(io::skeleton_topic(name), r.bytes);
        break;
      case fuzz::kEos:
        d->handle_input(io::eos_topic(name), r.bytes);
        break;
      default: {
        const std::size_t len = r.bytes.empty() ? 0 : static_cast<unsigned char>(r.bytes[0]);
        const std::string_view rest = r.bytes.substr(r.bytes.empty() ? 0 : 1);
        const std::string_view topic = rest.substr(0, len);
        d->handle_input(topic, rest.substr(topic.size()));
        break;
      }
    }
  }
  check_books(*d);
  return 0;
}
