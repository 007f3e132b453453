// SPDX-License-Identifier: MIT
#include "restyle/io/stream.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <new>
#include <unordered_set>

namespace restyle::io {
namespace {

void put(const Eigen::Vector3d& v, v1::Vec3* out) {
  out->set_x(v.x());
  out->set_y(v.y());
  out->set_z(v.z());
}

Eigen::Vector3d get(const v1::Vec3& v) { return {v.x(), v.y(), v.z()}; }

bool finite(const Eigen::Vector3d& v) {
  return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
}

std::string joint_label(int i, const std::string& name) {
  return "joint " + std::to_string(i) + " (" + (name.empty() ? "<no name>" : name) + ")";
}

}  // namespace

void skeleton_to_proto(const Skeleton& s, v1::Skeleton* out) {
  out->Clear();
  for (const Joint& j : s.joints) {
    v1::Joint* pj = out->add_joints();
    pj->set_name(j.name);
    pj->set_parent(j.parent);
    put(j.offset, pj->mutable_offset());
    // The proto enum is the core enum shifted by one: zero means "unset".
    for (Channel c : j.channels)
      pj->add_channels(static_cast<v1::Channel>(static_cast<int>(c) + 1));
    pj->set_has_end_site(j.has_end_site);
    if (j.has_end_site) put(j.end_site, pj->mutable_end_site_offset());
    for (const Eigen::Vector3d& e : j.extra_end_sites) put(e, pj->add_extra_end_sites());
  }
  out->set_length_unit(s.length_unit);
  out->set_up_axis(s.up_axis);
  out->set_layout_id(s.layout_id());
}

Skeleton skeleton_from_proto(const v1::Skeleton& p) {
  if (p.joints_size() == 0) throw StreamError("skeleton has no joints");
  if (p.up_axis() < 0 || p.up_axis() > 2)
    throw StreamError("skeleton up_axis is " + std::to_string(p.up_axis()) +
                      ", not 0 (X), 1 (Y) or 2 (Z)");
  Skeleton s;
  s.length_unit = p.length_unit().empty() ? "cm" : p.length_unit();
  s.up_axis = p.up_axis();
  std::unordered_set<std::string> names;
  int channel = 0;
  for (int i = 0; i < p.joints_size(); ++i) {
    const v1::Joint& pj = p.joints(i);
    const std::string at = joint_label(i, pj.name());
    if (pj.name().empty()) throw StreamError(at + ": empty name");
    if (!names.insert(pj.name()).second) throw StreamError(at + ": the name is used twice");
    if (i == 0 && pj.parent() != -1)
      throw StreamError(at + ": the first joint must be a root (parent -1), has parent " +
                        std::to_string(pj.parent()));
    if (pj.parent() < -1 || pj.parent() >= i)
      throw StreamError(at + ": parent " + std::to_string(pj.parent()) +
                        " is not an earlier joint (0.." + std::to_string(i - 1) + ") or -1");
    Joint j;
    j.name = pj.name();
    j.parent = pj.parent();
    j.offset = get(pj.offset());
    j.has_end_site = pj.has_end_site();
    j.end_site = get(pj.end_site_offset());
    for (const v1::Vec3& e : pj.extra_end_sites()) j.extra_end_sites.push_back(get(e));
    if (!finite(j.offset) || !finite(j.end_site))
      throw StreamError(at + ": an offset is not a finite number");
    unsigned seen = 0;  // one bit per core Channel value
    for (int code : pj.channels()) {
      // proto3 enums are open: any integer can arrive.
      if (code < v1::CHANNEL_X_POSITION || code > v1::CHANNEL_Z_ROTATION)
        throw StreamError(at + ": channel code " + std::to_string(code) +
                          " is not one of the six BVH channels (1..6)");
      const auto c = static_cast<Channel>(code - 1);
      const unsigned bit = 1u << static_cast<unsigned>(c);
      if (seen & bit) throw StreamError(at + ": channel " + channel_name(c) + " is listed twice");
      seen |= bit;
      j.channels.push_back(c);
    }
    j.first_channel = channel;
    channel += static_cast<int>(j.channels.size());
    s.joints.push_back(std::move(j));
  }
  if (channel == 0) throw StreamError("skeleton has no channels");
  if (p.layout_id() != 0 && p.layout_id() != s.layout_id())
    throw StreamError("skeleton layout_id " + std::to_string(p.layout_id()) +
                      " does not match its joints (computed " + std::to_string(s.layout_id()) +
                      ")");
  return s;
}

std::string frame_topic(std::string_view subject) {
  return std::string(kFrameTopic).append(subject);
}
std::string skeleton_topic(std::string_view subject) {
  return std::string(kSkeletonTopic).append(subject);
}
std::string eos_topic(std::string_view subject) { return std::string(kEosTopic).append(subject); }

namespace {
// True if a byte of `w` is 0 (exact for "any byte"; which one it flags may be wrong).
constexpr std::uint64_t has_zero_byte(std::uint64_t w) noexcept {
  constexpr std::uint64_t kOnes = 0x0101010101010101u;
  return (w - kOnes) & ~w & (kOnes << 7);
}
// True if one of the 8 bytes at `p` is '/' or NUL; ORs the word into `seen`.
bool word_has_separator(const char* p, std::uint64_t& seen) noexcept {
  std::uint64_t w;
  std::memcpy(&w, p, sizeof w);
  seen |= w;
  return (has_zero_byte(w) | has_zero_byte(w ^ 0x2f2f2f2f2f2f2f2fu)) != 0;
}
constexpr std::uint64_t kHighBits = 0x8080808080808080u;

// Well-formed UTF-8 (RFC 3629): no overlong form, no surrogate, nothing
// past U+10FFFF, no sequence cut short.
bool valid_utf8(const unsigned char* p, std::size_t n) noexcept {
  for (std::size_t i = 0; i < n;) {
    const unsigned char c = p[i];
    if (c < 0x80) {
      ++i;
      continue;
    }
    std::size_t len = 0;
    unsigned char lo = 0x80, hi = 0xbf;  // the range of the second byte
    if (c >= 0xc2 && c <= 0xdf) {
      len = 2;
    } else if (c >= 0xe0 && c <= 0xef) {
      len = 3;
      if (c == 0xe0) lo = 0xa0;  // overlong
      if (c == 0xed) hi = 0x9f;  // surrogates
    } else if (c >= 0xf0 && c <= 0xf4) {
      len = 4;
      if (c == 0xf0) lo = 0x90;  // overlong
      if (c == 0xf4) hi = 0x8f;  // past U+10FFFF
    } else {
      return false;  // a continuation byte first, 0xc0, 0xc1 or 0xf5 and up
    }
    if (n - i < len || p[i + 1] < lo || p[i + 1] > hi) return false;
    for (std::size_t k = 2; k < len; ++k)
      if ((p[i + k] & 0xc0) != 0x80) return false;
    i += len;
  }
  return true;
}
}  // namespace

std::string endpoint_problem(std::string_view endpoint) {
  if (endpoint.substr(0, 6) != "tcp://") return "";
  const std::size_t colon = endpoint.rfind(':');
  if (colon < 6) return "";  // no port: libzmq says so
  const std::string_view port = endpoint.substr(colon + 1);
  if (port == "*" || port.find(']') != port.npos) return "";  // any port; [::1] without one
  // libzmq reads the port with atoi into 16 bits: :-1 bound 65535, :55a 55.
  if (port.empty() || port.find_first_not_of("0123456789") != port.npos)
    return "port '" + std::string(port) + "' is not a number from 0 to 65535, or *";
  const std::size_t digits = port.find_first_not_of('0');
  if (digits != port.npos && (port.size() - digits > 5 || std::stoul(std::string(port)) > 65535))
    return "port " + std::string(port) + " is out of range (0 to 65535, or * for any free one)";
  return "";
}

bool valid_subject(std::string_view subject) noexcept {
  const std::size_t n = subject.size();
  if (n == 0 || n > kMaxSubjectBytes) return false;
  const char* const p = subject.data();
  // Every frame's topic is checked here. A loop comparing each byte with both
  // cost 142 instructions for a 14-byte name; this takes 8 bytes a step, the
  // last step overlapping the one before (docs/BENCHMARKS.md, stop 18).
  // A byte with its top bit set is looked at again as UTF-8 (PROTOCOL.md: a
  // subject is a protobuf string, which a consumer's parser refuses when it
  // is not UTF-8); an ASCII name costs an OR a word.
  std::uint64_t seen = 0;
  if (n < 8) {
    for (std::size_t i = 0; i < n; ++i) {
      if (p[i] == '/' || p[i] == '\0') return false;
      seen |= static_cast<unsigned char>(p[i]);
    }
  } else {
    for (std::size_t i = 0; i + 8 < n; i += 8)
      if (word_has_separator(p + i, seen)) return false;
    if (word_has_separator(p + n - 8, seen)) return false;
  }
  return (seen & kHighBits) == 0 || valid_utf8(reinterpret_cast<const unsigned char*>(p), n);
}

Topic parse_topic(std::string_view topic) noexcept {
  Topic t;
  const auto strip = [&](std::string_view prefix, TopicKind kind) {
    if (topic.substr(0, prefix.size()) != prefix) return false;
    const std::string_view subject = topic.substr(prefix.size());
    if (!valid_subject(subject)) return true;  // right prefix, bad name: kUnknown
    t.kind = kind;
    t.subject = subject;
    return true;
  };
  if (!strip(kFrameTopic, TopicKind::kFrame) && !strip(kSkeletonTopic, TopicKind::kSkeleton))
    strip(kEosTopic, TopicKind::kEos);
  return t;
}

bool serialize_into(const google::protobuf::MessageLite& m, std::string& buffer) noexcept {
  const std::size_t size = m.ByteSizeLong();
  if (size > static_cast<std::size_t>(INT32_MAX)) return false;
  // resize() within the capacity does not allocate; the buffer only grows, so
  // after the largest message has been seen nothing allocates here.
  try {
    if (size > buffer.capacity()) buffer.reserve(std::max(size, 2 * buffer.capacity()));
  } catch (const std::bad_alloc&) {
    return false;
  }
  buffer.resize(size);
  m.SerializeWithCachedSizesToArray(reinterpret_cast<std::uint8_t*>(buffer.data()));
  return true;
}

bool send_envelope(zmq::socket_t& socket, std::string_view topic, std::string_view payload) {
  if (!socket.send(zmq::const_buffer(topic.data(), topic.size()),
                   zmq::send_flags::sndmore | zmq::send_flags::dontwait))
    return false;
  // Once the first part is accepted the second is too (ZeroMQ queues whole
  // messages), so a would-block here cannot split an envelope.
  return socket.send(zmq::const_buffer(payload.data(), payload.size()), zmq::send_flags::dontwait)
      .has_value();
}

bool send_envelope(zmq::socket_t& socket, zmq::message_t& topic, zmq::message_t& payload) {
  if (!socket.send(topic, zmq::send_flags::sndmore | zmq::send_flags::dontwait)) return false;
  return socket.send(payload, zmq::send_flags::dontwait).has_value();  // as above
}

bool recv_request(zmq::socket_t& rep, zmq::message_t& part) {
  (void)rep.get(zmq::sockopt::events);  // takes the socket's commands in
  return rep.recv(part, zmq::recv_flags::dontwait).has_value();
}

int recv_envelope(zmq::socket_t& socket, zmq::message_t& topic, zmq::message_t& payload) {
  if (!socket.recv(topic, zmq::recv_flags::dontwait)) return 0;
  int parts = 1;
  if (!topic.more()) return parts;
  // The rest of a multipart message is already here (delivery is atomic).
  (void)socket.recv(payload, zmq::recv_flags::none);
  ++parts;
  while (payload.more()) {
    zmq::message_t extra;
    (void)socket.recv(extra, zmq::recv_flags::none);
    ++parts;
    if (!extra.more()) break;
  }
  return parts;
}

}  // namespace restyle::io
