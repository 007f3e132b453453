// SPDX-License-Identifier: MIT
#include "restyle/replay/player.hpp"

#include <sys/prctl.h>
#include <time.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <map>
#include <memory>
#include <zmq.hpp>

#include "restyle/core/resample.hpp"
#include "restyle/io/bvh.hpp"
#include "restyle/io/curve_keys.hpp"
#include "restyle/io/errors.hpp"
#include "restyle/io/recording.hpp"
#include "restyle/io/stream.hpp"
#include "restyle/io/zap.hpp"
#include "restyle/replay/frame_steps.hpp"
#include "restyle/replay/repair.hpp"

namespace restyle::replay {
namespace {

using Clock = std::chrono::steady_clock;
constexpr auto kMaxWait = std::chrono::milliseconds(100);  // the stop flag is seen this often
constexpr std::size_t kMaxLatenessSamples = std::size_t{1} << 22;

std::int64_t wall_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// One message of a native recording, with what pacing needs from a frame.
// The payload is a view into the mapped file, or, for a recording played
// under another subject's name, into the source's re-encoded payloads.
struct NativeItem {
  io::RecordKind kind;
  std::string_view payload;
  std::int64_t capture_us = 0;     // frames only
  std::uint64_t frame_number = 0;  // frames only
};

struct Source {
  std::string file, name;
  std::string frame_topic, skeleton_topic, eos_topic;
  bool native = false;
  std::string skeleton_payload;  // the SkeletonUpdate announced (the latest one, for a recording)
  double rate_hz = 0;            // as played

  // A BVH clip, resampled.
  Motion clip;
  std::uint64_t skeleton_id = 0;
  v1::Frame frame;  // reused for every frame

  // A native recording: the file, mapped (a take of hours is not copied onto
  // the heap), or read when it is a pipe; the payloads re-encoded for
  // another subject's name (a deque: a view into one stays valid as more
  // come).
  std::unique_ptr<io::MappedFile> map;
  std::string piped;
  std::deque<std::string> renamed;
  std::vector<NativeItem> items;
  std::size_t frames_per_pass = 0;
  std::int64_t first_capture_us = 0;
  std::int64_t pass_period_us = 0;  // capture-time shift per loop pass
  std::uint64_t pass_frames = 0;    // frame-number shift per loop pass
  std::string last_eos;             // the recording's last EndOfStream, if it ends with one

  // Progress.
  std::size_t next_item = 0;  // native: index into items
  std::uint64_t sent = 0;     // frames sent, all passes
  std::uint64_t pass = 0;
  std::uint64_t last_frame_number = 0;
  bool done = false;
  bool eos_sent = false;
  std::string lost;  // why the file went away under the mapping, if it did

  // Whether `payload`, when it is a view into the mapped file, still reads
  // from it (false once the file was truncated under it, or the disk failed).
  bool intact(std::string_view payload) const { return !map || map->readable(payload); }
  // `payload` copied into `msg`, and whether every byte copied came from the
  // file: checked after the copy, so a cut at any moment before it (a send
  // may wait long on a full queue) sends nothing read as zeros.
  bool copy_intact(std::string_view payload, zmq::message_t& msg) const {
    msg.rebuild(payload.data(), payload.size());
    return intact(payload);
  }

  std::uint64_t frames_in_file() const {
    return native ? frames_per_pass : static_cast<std::uint64_t>(clip.frame_count());
  }
  // Seconds on the subject's timeline (from its first frame) of the next frame.
  double next_due_s() const {
    if (!native) return static_cast<double>(sent) * clip.frame_time_s;
    std::size_t i = next_item;
    while (i < items.size() && items[i].kind != io::RecordKind::kFrame) ++i;
    if (i == items.size()) return static_cast<double>(pass + 1) * pass_period_us * 1e-6;
    return (items[i].capture_us - first_capture_us +
            static_cast<std::int64_t>(pass) * pass_period_us) *
           1e-6;
  }
  double frame_period_s() const { return rate_hz > 0 ? 1.0 / rate_hz : 0.05; }
  // The pages of the mapped file up to `payload` (when it is one of its own,
  // not a re-encoded one) go back: a take of hours keeps its memory flat.
  void played(std::string_view payload) {
    if (!map) return;
    const auto at = reinterpret_cast<std::uintptr_t>(payload.data());
    const auto base = reinterpret_cast<std::uintptr_t>(map->bytes().data());
    if (at < base || at >= base + map->bytes().size()) return;
    map->release_before(at - base);
  }
};

bool looks_native(std::string_view bytes) {
  if (bytes.empty()) return false;
  if (bytes.size() < io::kRecordingMagic.size())
    return io::kRecordingMagic.substr(0, bytes.size()) == bytes;
  return io::is_recording(bytes);
}

std::string skeleton_update(const std::string& subject, const Skeleton& s, double rate_hz) {
  v1::SkeletonUpdate u;
  u.set_version(io::kStreamProtocolVersion);
  u.set_subject(subject);
  io::skeleton_to_proto(s, u.mutable_skeleton());
  u.set_nominal_frame_rate_hz(rate_hz);
  return u.SerializeAsString();
}

// A recording that checks but that play cannot play.
struct NotPlayable : io::FileError {
  using io::FileError::FileError;
};

// The file went away under its mapping (truncated, or a read error) while it
// was loaded: what was read is not the file, whatever else it looked like.
void throw_if_lost(const Source& s) {
  if (s.map && s.map->lost()) throw s.map->lost_error();
}

// Loads a native recording, the file's `bytes` (which `s` holds), into `s`,
// renaming it to `subject` when that differs from the recorded one.
void load_native(Source& s, std::string_view bytes, const std::string& rename) {
  const io::Recording header = [&] {
    try {
      return io::read_recording_header(bytes, s.file);
    } catch (const io::FileError&) {
      throw_if_lost(s);  // zeros where the header was
      throw;
    }
  }();
  s.name = rename.empty() ? header.subject : rename;
  const bool renamed = s.name != header.subject;
  bool have_skeleton = false;
  std::int64_t last_capture = 0;
  std::uint64_t first_number = 0, last_number = 0;
  // The microseconds a frame number between frames in a row whose number and
  // capture time both went forward: frames lost before the recording leave
  // their numbers out, and the rate is the source's, not frames / span.
  FrameSteps steps;
  const auto add = [&](const io::RecordView& m) {
    NativeItem item{m.kind, m.payload};
    const auto reencode = [&](auto& msg) {
      // decode_records checked that it parses
      msg.ParseFromArray(m.payload.data(), static_cast<int>(m.payload.size()));
      if (renamed) {
        msg.set_subject(s.name);
        s.renamed.push_back(msg.SerializeAsString());
        item.payload = s.renamed.back();
      }
    };
    if (item.kind == io::RecordKind::kFrame) {
      if (!have_skeleton)
        throw NotPlayable(s.file, 0,
                          "frame " + std::to_string(s.frames_per_pass + 1) +
                              " comes before any skeleton; a recording starts with its skeleton");
      v1::Frame f;
      reencode(f);
      item.capture_us = f.capture_time_us();
      item.frame_number = f.frame_number();
      if (s.frames_per_pass == 0) {
        s.first_capture_us = item.capture_us;
        first_number = item.frame_number;
      } else if (item.frame_number > last_number && item.capture_us > last_capture) {
        steps.add(FrameSteps::per_number_us(last_number, last_capture, item.frame_number,
                                            item.capture_us));
      }
      last_capture = item.capture_us;
      last_number = item.frame_number;
      ++s.frames_per_pass;
    } else if (item.kind == io::RecordKind::kSkeleton) {
      v1::SkeletonUpdate u;
      reencode(u);
      if (!have_skeleton) s.skeleton_payload = item.payload;
      have_skeleton = true;
    } else {
      v1::EndOfStream e;
      reencode(e);
    }
    s.items.push_back(item);
    s.played(m.payload);  // checked: its pages go back until it is played
  };
  try {
    io::decode_records(bytes, s.file, add);
  } catch (const NotPlayable&) {
    throw_if_lost(s);
    throw;  // a file that checks, but cannot be played: repair would not help
  } catch (const io::FileError& e) {
    throw_if_lost(s);  // truncated while it was checked: not damage to repair
    s.items.clear();
    s.renamed.clear();
    // A damaged file is not played (its frames would stop at the damage); when
    // good frames can be kept, say how.
    std::size_t frames = 0;
    try {
      frames = repairable_frames(
          bytes, s.file, [&] { return s.map && s.map->lost_from() != std::string_view::npos; });
    } catch (const io::FileError&) {
    }
    throw_if_lost(s);
    if (frames == 0) throw;
    throw io::FileError(s.file, 0,
                        e.reason() + "; `restyle-replay repair " + s.file +
                            " -o NEW.rsrec` keeps its " + std::to_string(frames) + " good frames");
  }
  // Copied before the check below, which then covers it too.
  if (!s.items.empty() && s.items.back().kind == io::RecordKind::kEndOfStream)
    s.last_eos = std::string(s.items.back().payload);
  throw_if_lost(s);
  if (s.frames_per_pass == 0) throw io::FileError(s.file, 0, "the recording holds no frames");
  // A loop pass starts one mean frame period after the last frame, so the
  // timeline and the frame numbers keep increasing.
  const std::int64_t span = last_capture - s.first_capture_us;
  const std::int64_t period =
      steps.count() > 0       ? static_cast<std::int64_t>(std::llround(steps.median()))
      : s.frames_per_pass > 1 ? span / static_cast<std::int64_t>(s.frames_per_pass - 1)
                              : 50000;
  s.pass_period_us = std::max<std::int64_t>(span + std::max<std::int64_t>(period, 1), 1);
  s.pass_frames = last_number >= first_number ? last_number - first_number + 1 : s.frames_per_pass;
  s.rate_hz = period > 0 ? 1e6 / static_cast<double>(period) : 0;
}

// `s` seconds on the steady clock (a bounded option: drain_s <= kMaxDrainS).
Clock::duration seconds_of(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

void check_options(const PlayOptions& o) {
  if (o.files.empty()) throw UsageError("no file to play");
  if (!o.subjects.empty() && o.subjects.size() != o.files.size())
    throw UsageError(std::to_string(o.files.size()) + (o.files.size() == 1 ? " file" : " files") +
                     " but " + std::to_string(o.subjects.size()) +
                     " --subject names; give one name per file, or none");
  if (!(std::isfinite(o.rate_hz) && o.rate_hz >= 0 && o.rate_hz <= 10000))
    throw UsageError("--rate must be 'native' or a frame rate in Hz, > 0 and <= 10000");
  if (!(std::isfinite(o.speed) && o.speed >= 0 && o.speed <= 1000))
    throw UsageError("--speed must be 0 or 'max' (flat out) or a clock scale > 0 and <= 1000");
  if (o.wait_subscribers < 0) throw UsageError("--wait-subscribers must be >= 0");
  if (!(o.announce_every_s > 0)) throw UsageError("the skeleton repeat must be > 0 s");
  if (!(o.drain_s >= 0 && o.drain_s <= kMaxDrainS))
    throw UsageError("--drain must be from 0 to " + std::to_string(static_cast<int>(kMaxDrainS)) +
                     " seconds");
  if (o.send_hwm < 1) throw UsageError("the send HWM must be at least 1");
  if (o.pub_endpoint.empty()) throw UsageError("no endpoint to publish on (--pub)");
  if (const std::string p = io::endpoint_problem(o.pub_endpoint); !p.empty())
    throw UsageError("--pub " + o.pub_endpoint + ": " + p);
  if (o.curve_secret.empty() != o.curve_clients.empty())
    throw UsageError(
        "CURVE needs both --curve-secret FILE (this player's key pair) and --curve-clients DIR "
        "(the public keys let in)");
}

void sleep_until(Clock::time_point t) {
  const auto ns =
      std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(ns / 1000000000);
  ts.tv_nsec = static_cast<long>(ns % 1000000000);
  // libstdc++'s steady_clock is CLOCK_MONOTONIC. An absolute deadline: a
  // signal (EINTR) or an early wake-up cannot shift the schedule.
  (void)clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
}

}  // namespace

struct Player::Impl {
  explicit Impl(PlayOptions o);

  void drain_subscriptions();
  bool subscribers_ready() const;
  // What subscribers_ready() waits for: the topics with fewer than
  // wait_subscribers subscriptions, and the subscriptions there are.
  std::string waiting_for() const;
  // Sends [topic, payload], blocking while a subscriber's queue is full;
  // false when `stop` (or the deadline) came first.
  bool send(const std::string& topic, std::string_view payload,
            const volatile std::sig_atomic_t& stop,
            Clock::time_point deadline = Clock::time_point::max());
  // The same, for a payload already in a message (taken by a send that works).
  bool send(const std::string& topic, zmq::message_t& payload,
            const volatile std::sig_atomic_t& stop,
            Clock::time_point deadline = Clock::time_point::max());
  void announce_all(const volatile std::sig_atomic_t& stop);
  bool send_frame(Source& s, std::int64_t start_us, const volatile std::sig_atomic_t& stop);
  // A subject's end of stream: sent up to the drain's time (a full queue
  // makes room only as its reader takes half of it), a second at most once
  // `stop` is set, and even then: downstream recorders wait for it.
  void send_eos(Source& s, const volatile std::sig_atomic_t& stop);
  // Ends `s`, whose file went away under its mapping: its end of stream goes
  // out, the other subjects play on. True, for send_frame to return.
  bool lose(Source& s, const volatile std::sig_atomic_t& stop);
  // Keeps the stream open up to `seconds` while a subscription is left; a
  // second at most once `stop` is set (it may be already).
  void drain(double seconds, const volatile std::sig_atomic_t& stop);
  // Every subject's line of the summary, as it stands.
  void summarise(PlaySummary& sum) const;

  PlayOptions options;
  std::vector<std::unique_ptr<Source>> sources;
  zmq::context_t context{1};
  std::unique_ptr<io::ZapHandler> zap;  // with CURVE: answers pub's handshakes
  zmq::socket_t pub{context, zmq::socket_type::xpub};
  std::string endpoint;
  std::map<std::string, int> subscriptions;  // prefix -> live subscriptions
  std::function<void(const std::string&)> status;
  std::string buffer;
  Clock::time_point last_announce{};
};

Player::Impl::Impl(PlayOptions o) : options(std::move(o)) {
  check_options(options);
  for (std::size_t i = 0; i < options.files.size(); ++i) {
    auto s = std::make_unique<Source>();
    s->file = options.files[i];
    const std::string name = options.subjects.empty() ? "" : options.subjects[i];
    if (!name.empty() && !io::valid_subject(name))
      throw UsageError("--subject '" + name +
                       "' is not a subject name (1 to 64 bytes of UTF-8, no '/' or NUL)");
    // Mapped when it is a file (a recording of hours is played from the page
    // cache, not copied), read when it is a pipe.
    std::string_view bytes;
    std::error_code ec;
    if (std::filesystem::is_regular_file(s->file, ec)) {
      s->map = std::make_unique<io::MappedFile>(s->file);
      bytes = s->map->bytes();
    } else {
      s->piped = io::read_file(s->file);
      bytes = s->piped;
    }
    if (looks_native(bytes)) {
      s->native = true;
      load_native(*s, bytes, name);
    } else {
      Motion m;
      try {
        m = io::parse_bvh(bytes, s->file);
      } catch (const io::FileError&) {
        throw_if_lost(*s);
        throw;
      }
      throw_if_lost(*s);
      if (m.frame_count() == 0) throw io::FileError(s->file, 0, "the clip has no frames");
      s->name = name.empty() ? std::filesystem::path(s->file).stem().string() : name;
      if (!io::valid_subject(s->name))
        throw UsageError(s->file + ": the file name does not make a subject name ('" + s->name +
                         "': 1 to 64 bytes of UTF-8, no '/'); give one with --subject");
      s->clip = options.rate_hz > 0 ? resample(m, 1.0 / options.rate_hz) : std::move(m);
      s->rate_hz = 1.0 / s->clip.frame_time_s;
      s->skeleton_id = s->clip.skeleton.layout_id();
      s->skeleton_payload = skeleton_update(s->name, s->clip.skeleton, s->rate_hz);
      Source& src = *s;
      src.frame.set_version(io::kStreamProtocolVersion);
      src.frame.set_subject(src.name);
      src.frame.set_skeleton_id(src.skeleton_id);
      src.frame.mutable_channels()->Resize(src.clip.channel_count(), 0.0f);
      src.map.reset();  // the clip is parsed: its text is not needed
      std::string().swap(src.piped);
    }
    for (const auto& other : sources)
      if (other->name == s->name)
        throw UsageError("two files play as subject '" + s->name + "' (" + other->file + " and " +
                         s->file + "); name them with --subject");
    s->frame_topic = io::frame_topic(s->name);
    s->skeleton_topic = io::skeleton_topic(s->name);
    s->eos_topic = io::eos_topic(s->name);
    sources.push_back(std::move(s));
  }

  // Linger: frames still queued when playing ends (the end-of-stream
  // messages above all) are delivered before the process exits.
  pub.set(zmq::sockopt::linger, 2000);
  pub.set(zmq::sockopt::sndhwm, options.send_hwm);
  pub.set(zmq::sockopt::sndtimeo, static_cast<int>(kMaxWait.count()));
  // Never drop: past the HWM a send waits (bounded by sndtimeo, then retried).
  pub.set(zmq::sockopt::xpub_nodrop, 1);
  // Every subscription and unsubscription reaches us, duplicates included, so
  // that subscribers can be counted.
  pub.set(zmq::sockopt::xpub_verboser, 1);
  if (!options.curve_secret.empty()) {
    if (!io::curve_available()) throw std::runtime_error(io::kNoCurve);
    const io::CurveKeyPair keys = io::read_secret_key_file(options.curve_secret);
    // The handler is bound before pub: a handshake without one would be let in.
    try {
      zap = std::make_unique<io::ZapHandler>(context, io::read_client_keys(options.curve_clients));
    } catch (const zmq::error_t& e) {
      throw std::runtime_error(std::string("cannot start the CURVE key check: ") + e.what());
    }
    pub.set(zmq::sockopt::curve_server, 1);
    pub.set(zmq::sockopt::curve_secretkey, keys.secret_z85);
    pub.set(zmq::sockopt::zap_domain, "restyle-replay");
  }
  try {
    io::retrying_eintr([&] { pub.bind(options.pub_endpoint); });
  } catch (const zmq::error_t& e) {
    throw std::runtime_error("cannot bind " + options.pub_endpoint + ": " + e.what());
  }
  endpoint = pub.get(zmq::sockopt::last_endpoint);
  buffer.reserve(64 * 1024);
}

void Player::Impl::drain_subscriptions() {
  zmq::message_t msg;
  try {
    while (pub.recv(msg, zmq::recv_flags::dontwait)) {
      const std::string_view m = msg.to_string_view();
      if (m.empty() || (m[0] != 0 && m[0] != 1)) continue;
      int& n = subscriptions[std::string(m.substr(1))];
      n += m[0] == 1 ? 1 : -1;
    }
  } catch (const zmq::error_t& e) {
    // A signal (Ctrl-C) interrupted the look at libzmq's command queue: the
    // rest is read on the next call, after the caller has seen its stop flag.
    if (e.num() != EINTR) throw;
  }
}

namespace {
int covering(const std::map<std::string, int>& subscriptions, const std::string& topic) {
  int n = 0;
  for (const auto& [prefix, count] : subscriptions)
    if (topic.compare(0, prefix.size(), prefix) == 0) n += count;
  return n;
}
}  // namespace

bool Player::Impl::subscribers_ready() const {
  for (const auto& s : sources)
    for (const std::string* t : {&s->frame_topic, &s->skeleton_topic, &s->eos_topic})
      if (covering(subscriptions, *t) < options.wait_subscribers) return false;
  return true;
}

std::string Player::Impl::waiting_for() const {
  constexpr int kListed = 6;  // topics named; the rest are counted
  std::string topics, subscribed;
  int uncovered = 0, all = 0;
  for (const auto& s : sources)
    for (const std::string* t : {&s->frame_topic, &s->skeleton_topic, &s->eos_topic}) {
      ++all;
      if (covering(subscriptions, *t) >= options.wait_subscribers) continue;
      if (uncovered++ < kListed) topics += (topics.empty() ? "" : ", ") + *t;
    }
  if (uncovered > kListed) topics += " and " + std::to_string(uncovered - kListed) + " more";
  int prefixes = 0;
  for (const auto& [prefix, count] : subscriptions) {
    if (count <= 0) continue;
    if (prefixes++ < kListed)
      subscribed += (subscribed.empty() ? "" : ", ") +
                    (prefix.empty() ? std::string("everything") : "'" + prefix + "'") +
                    (count > 1 ? " x" + std::to_string(count) : "");
  }
  if (prefixes > kListed) subscribed += " and " + std::to_string(prefixes - kListed) + " more";
  return "still waiting for " + std::to_string(options.wait_subscribers) +
         " subscriber(s) on every topic: " + std::to_string(uncovered) + " of " +
         std::to_string(all) +
         (options.wait_subscribers > 1
              ? " topics with fewer than " + std::to_string(options.wait_subscribers) +
                    " subscribers ("
              : " topics not covered (") +
         topics +
         "); subscribed: " + (subscribed.empty() ? std::string("nothing yet") : subscribed) +
         " (--no-wait plays at once)";
}

bool Player::Impl::send(const std::string& topic, std::string_view payload,
                        const volatile std::sig_atomic_t& stop, Clock::time_point deadline) {
  zmq::message_t msg(payload.data(), payload.size());
  return send(topic, msg, stop, deadline);
}

bool Player::Impl::send(const std::string& topic, zmq::message_t& payload,
                        const volatile std::sig_atomic_t& stop, Clock::time_point deadline) {
  while (true) {
    try {
      // Blocks up to sndtimeo while a subscriber's queue is full (xpub_nodrop).
      if (pub.send(zmq::buffer(topic), zmq::send_flags::sndmore)) {
        // The first part was accepted, so is the second: a queue holds whole messages.
        while (true) {
          try {
            (void)pub.send(payload, zmq::send_flags::none);
            return true;
          } catch (const zmq::error_t& e) {
            if (e.num() != EINTR) throw;
          }
        }
      }
    } catch (const zmq::error_t& e) {
      if (e.num() != EINTR) throw;
    }
    drain_subscriptions();
    if (stop || Clock::now() >= deadline) return false;
  }
}

void Player::Impl::announce_all(const volatile std::sig_atomic_t& stop) {
  // (skeleton_payload is a copy, taken once its record was checked.)
  for (auto& s : sources)
    if (!s->eos_sent) send(s->skeleton_topic, s->skeleton_payload, stop);
  last_announce = Clock::now();
}

bool Player::Impl::send_frame(Source& s, std::int64_t start_us,
                              const volatile std::sig_atomic_t& stop) {
  if (!s.native) {
    const int n = s.clip.frame_count();
    const auto row = static_cast<Eigen::Index>(s.sent % static_cast<std::uint64_t>(n));
    s.frame.set_frame_number(s.sent);
    // The timeline, exactly: frame k at start + k·dt whatever the speed.
    s.frame.set_capture_time_us(
        start_us + std::llround(static_cast<double>(s.sent) * s.clip.frame_time_s * 1e6));
    float* out = s.frame.mutable_channels()->mutable_data();
    for (int c = 0; c < s.clip.channel_count(); ++c)
      out[c] = static_cast<float>(s.clip.values(row, c));
    if (!io::serialize_into(s.frame, buffer)) throw std::runtime_error("cannot encode a frame");
    if (!send(s.frame_topic, buffer, stop)) return false;
    s.last_frame_number = s.sent;
    ++s.sent;
    if (s.sent % static_cast<std::uint64_t>(n) == 0) {
      ++s.pass;
      if (!options.loop) s.done = true;
    }
    return true;
  }
  // A recording: what precedes the next frame goes first, in order.
  while (s.next_item < s.items.size() && s.items[s.next_item].kind != io::RecordKind::kFrame) {
    const NativeItem& item = s.items[s.next_item];
    zmq::message_t msg;
    if (!s.copy_intact(item.payload, msg)) return lose(s, stop);
    if (item.kind == io::RecordKind::kSkeleton) {
      s.skeleton_payload.assign(msg.data<char>(), msg.size());
      if (!send(s.skeleton_topic, msg, stop)) return false;
    } else if (!options.loop) {
      // A recorded end of stream in the middle (a take ended there) is passed
      // on; the last one is sent by send_eos.
      if (s.next_item + 1 < s.items.size() && !send(s.eos_topic, msg, stop)) return false;
    }
    ++s.next_item;
  }
  const NativeItem& item = s.items[s.next_item];
  zmq::message_t msg;
  if (s.pass > 0) {
    // Later passes move on in time and frame number, so the stream keeps
    // increasing; the first pass is the recording byte for byte.
    v1::Frame f;
    f.ParseFromArray(item.payload.data(), static_cast<int>(item.payload.size()));
    if (!s.intact(item.payload)) return lose(s, stop);  // what was parsed came from the file
    f.set_capture_time_us(item.capture_us + static_cast<std::int64_t>(s.pass) * s.pass_period_us);
    f.set_frame_number(item.frame_number + s.pass * s.pass_frames);
    if (!io::serialize_into(f, buffer)) throw std::runtime_error("cannot encode a frame");
    msg.rebuild(buffer.data(), buffer.size());
  } else if (!s.copy_intact(item.payload, msg)) {
    return lose(s, stop);
  }
  if (!send(s.frame_topic, msg, stop)) return false;
  s.last_frame_number = item.frame_number + s.pass * s.pass_frames;
  ++s.sent;
  ++s.next_item;
  s.played(item.payload);
  // Skip to the next frame, or to the end of the pass.
  std::size_t i = s.next_item;
  while (i < s.items.size() && s.items[i].kind != io::RecordKind::kFrame) ++i;
  if (i == s.items.size()) {
    // Send the trailing skeleton records (not the final end of stream) now.
    while (s.next_item < s.items.size()) {
      const NativeItem& t = s.items[s.next_item];
      zmq::message_t tail;
      if (!s.copy_intact(t.payload, tail)) {
        ++s.pass;  // its frames were all sent
        return lose(s, stop);
      }
      if (t.kind == io::RecordKind::kSkeleton) {
        s.skeleton_payload.assign(tail.data<char>(), tail.size());
        (void)send(s.skeleton_topic, tail, stop);
      } else if (!options.loop && s.next_item + 1 < s.items.size()) {
        (void)send(s.eos_topic, tail, stop);
      }
      ++s.next_item;
    }
    s.next_item = 0;
    ++s.pass;
    if (!options.loop) s.done = true;
  }
  return true;
}

void Player::Impl::drain(double seconds, const volatile std::sig_atomic_t& stop) {
  if (!(seconds > 0)) return;
  auto deadline = Clock::now() + seconds_of(seconds);
  bool stopped = false;
  while (true) {
    if (stop && !stopped) {
      stopped = true;
      deadline = std::min(deadline, Clock::now() + std::chrono::seconds(1));
    }
    drain_subscriptions();
    bool left = false;
    for (const auto& [prefix, count] : subscriptions) left = left || count > 0;
    const auto now = Clock::now();
    if (!left || now >= deadline) return;
    zmq::pollitem_t item{pub.handle(), 0, ZMQ_POLLIN, 0};
    const auto wait = std::min<Clock::duration>(deadline - now, kMaxWait);
    try {
      zmq::poll(&item, 1,
                std::chrono::duration_cast<std::chrono::milliseconds>(wait) +
                    std::chrono::milliseconds(1));
    } catch (const zmq::error_t& e) {
      if (e.num() != EINTR) throw;
    }
  }
}

bool Player::Impl::lose(Source& s, const volatile std::sig_atomic_t& stop) {
  s.lost = s.map->lost_error().what();
  s.done = true;
  send_eos(s, stop);
  return true;
}

void Player::Impl::send_eos(Source& s, const volatile std::sig_atomic_t& stop) {
  if (s.eos_sent) return;
  s.eos_sent = true;
  std::string payload;
  if (s.native && s.done && s.lost.empty() && !s.last_eos.empty() &&
      s.sent % s.frames_per_pass == 0) {
    payload = s.last_eos;
  } else {
    v1::EndOfStream e;
    e.set_version(io::kStreamProtocolVersion);
    e.set_subject(s.name);
    e.set_last_frame_number(s.last_frame_number);
    payload = e.SerializeAsString();
  }
  const auto until = Clock::now() + std::max<Clock::duration>(std::chrono::seconds(1),
                                                              seconds_of(options.drain_s));
  zmq::message_t msg(payload.data(), payload.size());
  if (send(s.eos_topic, msg, stop, until) || !stop) return;
  const volatile std::sig_atomic_t never = 0;
  (void)send(s.eos_topic, msg, never, std::min(until, Clock::now() + std::chrono::seconds(1)));
}

Player::Player(PlayOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {}
Player::~Player() = default;

const std::string& Player::endpoint() const { return impl_->endpoint; }

std::vector<std::string> Player::subjects() const {
  std::vector<std::string> names;
  for (const auto& s : impl_->sources) names.push_back(s->name);
  return names;
}

void Player::set_status(std::function<void(const std::string&)> status) {
  impl_->status = std::move(status);
}

void Player::announce() {
  const volatile std::sig_atomic_t never = 0;
  for (auto& s : impl_->sources)
    (void)impl_->send(s->skeleton_topic, s->skeleton_payload, never,
                      Clock::now() + std::chrono::seconds(1));
  impl_->drain_subscriptions();
}

PlaySummary Player::run(const volatile std::sig_atomic_t& stop,
                        const std::function<void(const PlayProgress&)>& progress) {
  Impl& p = *impl_;
  PlaySummary sum;
  sum.paced = p.options.speed > 0;
  sum.speed = p.options.speed;
  // Timer slack of 1 ns: the kernel wakes us at the deadline, not up to 50 us
  // later (the default), which is most of the lateness otherwise.
  (void)prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);

  if (p.options.wait_subscribers > 0) {
    p.drain_subscriptions();
    Clock::time_point next_told = Clock::now() + std::chrono::seconds(1);
    while (!p.subscribers_ready()) {
      if (p.status && Clock::now() >= next_told) {
        p.status(p.waiting_for());
        next_told += std::chrono::seconds(10);
      }
      if (stop) {
        sum.never_started = true;
        sum.interrupted = true;
        // The subscribers there are wait for frames that will not come: the
        // end of stream tells them, as after any stop, after the skeleton a
        // recorder needs to take it for a subject's.
        const volatile std::sig_atomic_t never = 0;
        for (auto& s : p.sources) {
          (void)p.send(s->skeleton_topic, s->skeleton_payload, never,
                       Clock::now() + std::chrono::seconds(1));
          p.send_eos(*s, stop);
        }
        if (p.zap) sum.subscribers_refused = p.zap->refused();
        p.summarise(sum);
        return sum;
      }
      zmq::pollitem_t item{p.pub.handle(), 0, ZMQ_POLLIN, 0};
      try {
        zmq::poll(&item, 1, kMaxWait);
      } catch (const zmq::error_t& e) {
        if (e.num() != EINTR) throw;
      }
      p.drain_subscriptions();
    }
  }

  std::uint64_t total = 0;
  for (auto& s : p.sources) total += s->frames_in_file();
  if (!p.options.loop && total < kMaxLatenessSamples) sum.lateness_us.reserve(total);
  p.announce_all(stop);
  sum.start_clock = Clock::now();
  sum.start_time_us = p.options.start_time_us ? *p.options.start_time_us : wall_us();
  Clock::time_point last_send = sum.start_clock;

  while (!stop) {
    Source* next = nullptr;
    double due_s = 0;
    for (auto& s : p.sources) {
      if (s->done) continue;
      const double d = s->next_due_s();
      if (!next || d < due_s) {
        next = s.get();
        due_s = d;
      }
    }
    if (!next) break;
    Clock::time_point slot = sum.start_clock;
    if (sum.paced) {
      slot += std::chrono::duration_cast<Clock::duration>(
          std::chrono::duration<double>(due_s / p.options.speed));
      // Sleep towards the slot in steps of at most 100 ms, keeping up the
      // announcements and the subscription bookkeeping on the way.
      while (!stop) {
        const Clock::time_point now = Clock::now();
        if (now >= slot) break;
        const auto announce_at =
            p.last_announce + std::chrono::duration_cast<Clock::duration>(
                                  std::chrono::duration<double>(p.options.announce_every_s));
        sleep_until(std::min({slot, now + kMaxWait, std::max(announce_at, now)}));
        p.drain_subscriptions();
        if (Clock::now() >= announce_at) p.announce_all(stop);
      }
      if (stop) break;
    }
    if (Clock::now() - p.last_announce >= std::chrono::duration<double>(p.options.announce_every_s))
      p.announce_all(stop);
    const std::uint64_t sent_before = next->sent;
    if (!p.send_frame(*next, sum.start_time_us, stop)) break;
    if (next->sent == sent_before) continue;  // its file went away: it ended
    last_send = Clock::now();
    ++sum.frames_sent;
    if (sum.paced) {
      const std::int64_t late =
          std::chrono::duration_cast<std::chrono::microseconds>(last_send - slot).count();
      if (sum.lateness_us.size() < kMaxLatenessSamples) sum.lateness_us.push_back(late);
      if (static_cast<double>(late) > 0.1e6 * next->frame_period_s() / p.options.speed)
        ++sum.late_frames;
    }
    if (next->done) p.send_eos(*next, stop);
    if (progress) {
      PlayProgress pr;
      pr.elapsed_s = std::chrono::duration<double>(last_send - sum.start_clock).count();
      pr.frames_sent = sum.frames_sent;
      pr.frames_total = p.options.loop ? 0 : total;
      pr.late_frames = sum.late_frames;
      progress(pr);
    }
  }
  for (auto& s : p.sources) {
    if (!s->done) sum.interrupted = true;
    p.send_eos(*s, stop);
  }
  // After a stop (Ctrl-C; a --loop ends no other way) the end of stream is
  // as much awaited downstream: drained too, for at most a second.
  p.drain(p.options.drain_s, stop);
  sum.elapsed_s = std::chrono::duration<double>(last_send - sum.start_clock).count();
  if (p.zap) sum.subscribers_refused = p.zap->refused();
  p.summarise(sum);
  return sum;
}

void Player::Impl::summarise(PlaySummary& sum) const {
  for (const auto& s : sources) {
    PlaySubjectSummary ss;
    ss.subject = s->name;
    ss.file = s->file;
    ss.native = s->native;
    ss.frame_rate_hz = s->rate_hz;
    ss.frames_sent = s->sent;
    ss.frames_in_file = s->frames_in_file();
    ss.passes = s->pass + (s->sent % std::max<std::uint64_t>(s->frames_in_file(), 1) ? 1 : 0);
    ss.eos_sent = s->eos_sent;
    ss.lost = s->lost;
    sum.subjects.push_back(ss);
  }
}

std::string format_summary(const PlaySummary& sum) {
  char b[256];
  std::string line = "played ";
  for (std::size_t i = 0; i < sum.subjects.size(); ++i) {
    const PlaySubjectSummary& s = sum.subjects[i];
    // A take cut short says of how many: "41 of 176 frames".
    const std::string of = s.frames_sent < s.frames_in_file
                               ? " of " + std::to_string(s.frames_in_file)
                               : std::string();
    std::snprintf(b, sizeof b, "%s%s (%llu%s frames at %.4g Hz%s%s)", i ? ", " : "",
                  s.subject.c_str(), static_cast<unsigned long long>(s.frames_sent), of.c_str(),
                  s.frame_rate_hz, s.native ? ", recorded" : "",
                  s.passes > 1 ? (", " + std::to_string(s.passes) + " passes").c_str() : "");
    line += b;
  }
  const std::string refused = sum.subscribers_refused == 0
                                  ? ""
                                  : "; " + std::to_string(sum.subscribers_refused) +
                                        " CURVE handshake(s) refused (key not in --curve-clients)";
  if (sum.never_started)
    return line + ": stopped while waiting for subscribers, nothing sent" + refused;
  std::snprintf(b, sizeof b, ": %llu frames in %.2f s",
                static_cast<unsigned long long>(sum.frames_sent), sum.elapsed_s);
  line += b;
  if (!sum.paced) {
    line += ", flat out (speed max)";
  } else {
    if (sum.speed != 1) {
      std::snprintf(b, sizeof b, ", speed %.3g", sum.speed);
      line += b;
    }
    std::vector<std::int64_t> l = sum.lateness_us;
    if (!l.empty()) {
      std::sort(l.begin(), l.end());
      const auto at = [&](double q) {
        const auto i = static_cast<std::size_t>(std::ceil(q * static_cast<double>(l.size()))) - 1;
        return static_cast<double>(l[std::min(i, l.size() - 1)]) / 1000.0;
      };
      std::snprintf(b, sizeof b,
                    ", %llu late (> 0.1 frame); lateness median %.3f ms, p99 %.3f ms, max %.3f ms",
                    static_cast<unsigned long long>(sum.late_frames), at(0.5), at(0.99),
                    static_cast<double>(l.back()) / 1000.0);
      line += b;
    }
  }
  line += sum.interrupted ? "; stopped early, end of stream sent" : "; end of stream sent";
  for (const PlaySubjectSummary& s : sum.subjects)
    if (!s.lost.empty())
      line +=
          "; " + s.subject + " ended after " + std::to_string(s.frames_sent) + " frames: " + s.lost;
  return line + refused;
}

}  // namespace restyle::replay
