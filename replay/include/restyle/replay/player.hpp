// SPDX-License-Identifier: MIT
#pragma once

#include <chrono>
#include <csignal>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace restyle::replay {

// A bad option (the CLI exits 2 on it); what() says which and why.
class UsageError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

inline constexpr double kMaxDrainS = 3600;  // PlayOptions::drain_s's bound

struct PlayOptions {
  // BVH files and native recordings (.rsrec, told apart by their magic), one
  // subject each; they play at once, each on its own timeline from one start.
  std::vector<std::string> files;
  // One name per file, or empty: a BVH file's subject is its file name
  // without the folder and the extension, a recording's is the subject it
  // recorded.
  std::vector<std::string> subjects;
  std::string pub_endpoint;  // bound (XPUB)
  // Frames per second a BVH clip is resampled to (core/resample.hpp); 0 =
  // native, the file's own frame time. Native recordings always play at their
  // recorded timing (every field as recorded), whatever the rate.
  double rate_hz = 20;
  // Clock scale: 0.5 = half speed; 0 = flat out, as fast as the slowest
  // subscriber takes (the socket blocks at its HWM, it never drops).
  double speed = 1;
  bool loop = false;  // start over at the end (no end-of-stream then)
  // Before the first frame, wait until every subject's frame/, skeleton/ and
  // eos/ topics are each covered by this many subscriptions; 0 = don't wait.
  int wait_subscribers = 1;
  double announce_every_s = 1.0;  // skeletons are re-sent this often
  int send_hwm = 1000;            // messages queued per subscriber before send blocks
  // After the last end of stream, how long the stream stays open for the
  // subscribers still connected to take what was sent; it closes as soon
  // as none is left. libzmq drops what a subscriber has not yet read from
  // the connection when the publisher closes while that subscriber's queue
  // is full (its stream engine; the mechanism of zeromq/libzmq#4660): the
  // last frames and the end of stream.
  // 0 = close at once; at most kMaxDrainS; after a stop, a second at most.
  double drain_s = 0;
  // CURVE on the stream, for a restyled started with --input-curve-*: this
  // player's key pair file (mode 0600; its public key is the daemon's
  // --input-curve-server FILE) and a folder of the client public keys let in
  // (the daemon's input key's FILE.pub). Both or neither; others get nothing.
  std::string curve_secret, curve_clients;
  // capture_time_us of frame 0 of a BVH clip; unset = the wall clock when
  // playing starts. Frame k is stamped start + llround(k · dt · 1e6) exactly,
  // whatever the speed (the clock scale paces sending, not the timeline).
  std::optional<std::int64_t> start_time_us;
};

// What has been played so far; passed to the progress callback after every frame.
struct PlayProgress {
  double elapsed_s = 0;
  std::uint64_t frames_sent = 0;
  std::uint64_t frames_total = 0;  // 0 when looping
  std::uint64_t late_frames = 0;
};

struct PlaySubjectSummary {
  std::string subject;
  std::string file;
  bool native = false;       // played from a native recording
  double frame_rate_hz = 0;  // as played (recordings: the median step a frame number)
  std::uint64_t frames_sent = 0;
  std::uint64_t frames_in_file = 0;  // a pass's frames (after resampling)
  std::uint64_t passes = 0;          // times the file was started (loops + 1)
  bool eos_sent = false;
  // Why it ended before its file did, when its file was truncated (or the
  // disk failed a read) while it played: the FileError's text; else empty.
  std::string lost;
};

struct PlaySummary {
  std::vector<PlaySubjectSummary> subjects;
  std::uint64_t frames_sent = 0;
  double elapsed_s = 0;  // from the first frame's slot to the last send
  bool paced = false;    // speed > 0
  double speed = 1;
  bool interrupted = false;               // stopped by the stop flag before the files ended
  bool never_started = false;             // stopped while waiting for subscribers
  std::uint64_t subscribers_refused = 0;  // CURVE handshakes refused (key not let in)
  // Lateness of each frame: how long after its slot (start + t / speed) it
  // left, in microseconds, in sending order (paced only; negative = early).
  std::vector<std::int64_t> lateness_us;
  // A frame is late when it leaves more than a tenth of its frame period
  // after its slot (5 ms at 20 Hz, speed 1).
  std::uint64_t late_frames = 0;
  std::int64_t start_time_us = 0;                     // capture time of BVH frame 0
  std::chrono::steady_clock::time_point start_clock;  // slot of the timeline's 0
};

// One line: subjects and frames, rate, speed, time, late frames and lateness
// percentiles (paced), how it ended.
std::string format_summary(const PlaySummary& summary);

// Plays files into a stream (docs/PROTOCOL.md): per subject a SkeletonUpdate
// before the first frame and every announce_every_s, the frames on an
// absolute schedule (frame k at start + k · dt / speed, so nothing drifts),
// and an EndOfStream when the file ends (unless looping) or playing stops.
class Player {
 public:
  // Loads and checks every file (io::FileError naming the file: missing,
  // unreadable, a BVH that does not parse, a recording that is truncated or
  // corrupt, an empty clip), resamples the BVH clips, checks the options and
  // subject names (UsageError) and binds the socket (std::runtime_error naming
  // the endpoint).
  explicit Player(PlayOptions options);
  ~Player();
  Player(const Player&) = delete;
  Player& operator=(const Player&) = delete;

  // The bound endpoint, the port resolved ("tcp://127.0.0.1:*" -> ...:41234).
  const std::string& endpoint() const;
  // Subject names in file order.
  std::vector<std::string> subjects() const;

  // Sends every subject's skeleton now (for a caller's own handshake).
  void announce();

  // Told, while run() waits for subscribers, which topics no subscriber
  // covers yet: after a second, then every 10 s.
  void set_status(std::function<void(const std::string&)> status);

  // Waits for subscribers (unless wait_subscribers is 0), plays, sends the
  // end-of-stream messages and returns what happened. Returns early, after
  // sending end-of-stream for every subject, when `stop` becomes non-zero
  // (checked at least every 100 ms). `progress` is called after every frame.
  // A recording truncated (or unreadable) under it while it plays ends that
  // subject alone, with its end of stream, and PlaySubjectSummary::lost says
  // why; nothing read as zeros from the lost part is sent (each record is
  // checked after its copy into the message, before its send).
  PlaySummary run(const volatile std::sig_atomic_t& stop,
                  const std::function<void(const PlayProgress&)>& progress = {});

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace restyle::replay
