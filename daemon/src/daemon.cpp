// SPDX-License-Identifier: MIT
#include "restyle/daemon/daemon.hpp"

#include <google/protobuf/stubs/logging.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <exception>
#include <mutex>
#include <zmq.hpp>

#include "restyle/core/live_filter.hpp"
#include "restyle/core/prefetch.hpp"
#include "restyle/daemon/name_index.hpp"
#include "restyle/daemon/send_buffers.hpp"
#include "restyle/daemon/slab.hpp"
#include "restyle/io/curve_keys.hpp"
#include "restyle/io/errors.hpp"
#include "restyle/io/frame_wire.hpp"
#include "restyle/io/model_file.hpp"
#include "restyle/io/stream.hpp"
#include "restyle/io/zap.hpp"

namespace restyle::daemon {
namespace {

using Clock = std::chrono::steady_clock;
constexpr auto kPollTimeout = std::chrono::milliseconds(100);
// How long after an input's disconnect libzmq has to say it reconnects
// before the disconnect is taken for a protocol error, which libzmq does not
// reconnect. Its CONNECT_RETRIED event follows the DISCONNECTED one as soon
// as its I/O thread has started the new connection's timer (microseconds
// when it is not busy); one later than this costs only a reconnect of ours.
constexpr auto kProtocolErrorWait = std::chrono::milliseconds(100);
// While frames keep coming, the control, monitor and ZAP sockets are polled
// once every this long (Daemon::Impl::run()).
constexpr auto kSideSocketsEvery = std::chrono::milliseconds(5);
// Control requests and ZAP requests handled in one turn of those sockets.
constexpr int kSideBatch = 32;
// Input messages handled in one turn (on_input()).
constexpr int kInputBatch = 256;

std::int64_t wall_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// Log-linear latency histogram in microseconds: exact below 64 us, then 32
// buckets per octave (each within ~3 %). Recording is a few integer
// operations and never allocates; percentiles are computed on request.
class Histogram {
 public:
  void record(std::uint64_t us) noexcept {
    ++counts_[index(us)];
    ++count_;
    max_ = std::max(max_, us);
  }
  void fill(v1::LatencyStats* out) const {
    out->set_count(count_);
    out->set_p50_us(percentile(0.5));
    out->set_p99_us(percentile(0.99));
    out->set_p999_us(percentile(0.999));
    out->set_max_us(static_cast<double>(max_));
  }

 private:
  static constexpr int kLinear = 64;
  static constexpr int kSub = 32;
  static constexpr int kOctaves = 40;
  static std::size_t index(std::uint64_t v) noexcept {
    if (v < kLinear) return static_cast<std::size_t>(v);
    const int e = 63 - __builtin_clzll(v);  // the top bit; e >= 6 (a loop was ~50 steps a frame)
    if (e - 6 >= kOctaves) return kLinear + kOctaves * kSub - 1;
    const std::uint64_t sub = (v >> (e - 5)) & (kSub - 1);
    return static_cast<std::size_t>(kLinear + (e - 6) * kSub) + static_cast<std::size_t>(sub);
  }
  static double middle(std::size_t i) {
    if (i < kLinear) return static_cast<double>(i);
    const std::size_t k = i - kLinear;
    const int e = static_cast<int>(k / kSub) + 6;
    const double width = std::ldexp(1.0, e - 5);
    return std::ldexp(1.0, e) + static_cast<double>(k % kSub) * width + width / 2;
  }
  double percentile(double q) const {
    if (count_ == 0) return 0;
    const auto rank = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(count_)));
    std::uint64_t seen = 0;
    for (std::size_t i = 0; i < counts_.size(); ++i) {
      seen += counts_[i];
      if (seen >= std::max<std::uint64_t>(rank, 1))
        return std::min(middle(i), static_cast<double>(max_));
    }
    return static_cast<double>(max_);
  }
  std::array<std::uint64_t, kLinear + kOctaves * kSub> counts_{};
  std::uint64_t count_ = 0;
  std::uint64_t max_ = 0;
};

// Why an input message was dropped (not republished).
enum class Drop : std::uint8_t {
  kUndecodableFrame,
  kUndecodableSkeleton,
  kUndecodableEos,
  kBadEnvelope,  // not two parts, or an invalid subject name in the topic
  kOversized,    // libzmq dropped an input connection (ZMQ_MAXMSGSIZE exceeded)
  kCount
};
constexpr std::array<const char*, static_cast<std::size_t>(Drop::kCount)> kDropNames = {
    "undecodable_frame", "undecodable_skeleton", "undecodable_eos", "bad_envelope", "oversized"};

// Every pass-through reason, the filter's and the daemon's, in the order of
// the wire enum v1::PassReason.
constexpr int kPassReasons = v1::PassReason_ARRAYSIZE;

const char* pass_name(int wire_reason) {
  switch (wire_reason) {
    case v1::PASS_REASON_NONE:
      return "none";
    case v1::PASS_REASON_BYPASS:
      return "bypass";
    case v1::PASS_REASON_NOT_CONFIDENT:
      return "not_confident";
    case v1::PASS_REASON_BAD_VALUES:
      return "bad_values";
    case v1::PASS_REASON_TIME_BACKWARDS:
      return "time_backwards";
    case v1::PASS_REASON_NO_STYLE:
      return "no_style";
    case v1::PASS_REASON_UNKNOWN_SKELETON:
      return "unknown_skeleton";
    case v1::PASS_REASON_SKELETON_MISMATCH:
      return "skeleton_mismatch";
    case v1::PASS_REASON_CHANNEL_COUNT:
      return "channel_count";
    case v1::PASS_REASON_FRAME_NUMBER:
      return "frame_number";
    default:
      return "?";
  }
}

v1::PassReason to_wire(PassReason r) {
  switch (r) {
    case PassReason::kNone:
      return v1::PASS_REASON_NONE;
    case PassReason::kBypass:
      return v1::PASS_REASON_BYPASS;
    case PassReason::kNotConfident:
      return v1::PASS_REASON_NOT_CONFIDENT;
    case PassReason::kBadValues:
      return v1::PASS_REASON_BAD_VALUES;
    case PassReason::kTimeBackwards:
      return v1::PASS_REASON_TIME_BACKWARDS;
    case PassReason::kNoStyle:
      return v1::PASS_REASON_NO_STYLE;
  }
  return v1::PASS_REASON_NONE;
}

// At most one line per `period` per kind, with the number suppressed since.
class RateLimit {
 public:
  bool allow(Clock::time_point now, std::uint64_t* suppressed) {
    if (last_ != Clock::time_point{} && now - last_ < std::chrono::seconds(5)) {
      ++suppressed_;
      return false;
    }
    last_ = now;
    *suppressed = suppressed_;
    suppressed_ = 0;
    return true;
  }

 private:
  Clock::time_point last_{};
  std::uint64_t suppressed_ = 0;
};

struct Model {
  std::string path;
  StyleLibrary library;
  LiveModel live;
  std::vector<std::string> styles;
};

// protobuf writes a line to stderr for every string field with invalid UTF-8
// it is asked to parse, so a hostile source could flood the log with them.
// The daemon counts such messages (undecodable_*) and reports them
// rate-limited itself; protobuf's own lines go to the debug level.
void protobuf_log(google::protobuf::LogLevel level, const char* file, int line,
                  const std::string& message) {
  if (level >= google::protobuf::LOGLEVEL_FATAL)
    spdlog::critical("protobuf: {} ({}:{})", message, file, line);
  else
    spdlog::debug("protobuf: {} ({}:{})", message, file, line);
}

std::unique_ptr<Model> load_model(const std::string& path, float match_hz) {
  // A control client names the file to reload: a device or a FIFO
  // (/dev/zero, /dev/stdin) would be read forever, so only regular files.
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode) && !S_ISDIR(st.st_mode))
    throw io::FileError(path, 0, "is not a regular file");
  auto m = std::make_unique<Model>();
  m->path = path;
  m->library = io::load_library(path);
  LiveOptions options;
  options.match_hz = match_hz;
  m->live = LiveModel::compile(m->library, options);
  m->styles = m->live.style_names();
  return m;
}

struct Subject {
  // What every frame reads and writes, together at the front (read ahead by
  // prefetch_subject and prefetch_state; the cold fields after the filter
  // state are not).
  std::string name;
  bool has_skeleton = false;
  bool matches = false;
  int channels = 0;
  std::uint64_t skeleton_id = 0;
  // Input order checks.
  bool has_frame = false;
  bool has_time = false;
  std::uint64_t last_frame_number = 0;
  std::int64_t last_capture_time_us = 0;
  Clock::time_point last_heard;
  std::uint64_t frames_in = 0;
  std::uint64_t frames_restyled = 0;
  FrameResult last;
  // The filter.
  SubjectState state;
  // Cold: the announced skeleton and what is republished of it.
  std::string skeleton_topic;
  Skeleton skeleton;
  std::string skeleton_bytes;  // the announced v1::Skeleton, to detect changes
  std::string mismatch;
  std::string announce;  // the SkeletonUpdate we republish
};

std::string host_of(std::string_view endpoint) {
  std::string_view rest = endpoint.substr(6);  // after "tcp://"
  if (!rest.empty() && rest.front() == '[') {
    const std::size_t close = rest.find(']');
    return std::string(rest.substr(1, close == std::string_view::npos ? rest.size() : close - 1));
  }
  const std::size_t colon = rest.rfind(':');
  std::string host(rest.substr(0, colon));
  // A "source;destination" form names the interface after the ';'.
  const std::size_t semi = host.find(';');
  if (semi != std::string::npos) host = host.substr(semi + 1);
  return host;
}

// What on_monitor() matches an input's events by: "tcp:" and the port (its
// leading zeros dropped) for TCP, the whole endpoint otherwise.
std::string input_key(std::string_view endpoint) {
  if (endpoint.substr(0, 6) != "tcp://") return std::string(endpoint);
  std::string_view port = endpoint.substr(endpoint.rfind(':') + 1);
  while (port.size() > 1 && port.front() == '0') port.remove_prefix(1);
  return "tcp:" + std::string(port);
}

}  // namespace

bool is_loopback_endpoint(std::string_view endpoint) {
  if (endpoint.substr(0, 6) == "ipc://" || endpoint.substr(0, 9) == "inproc://") return true;
  if (endpoint.substr(0, 6) != "tcp://") return false;
  const std::string host = host_of(endpoint);
  if (host == "localhost" || host == "::1") return true;
  return host.rfind("127.", 0) == 0 && host.find_first_not_of("0123456789.") == std::string::npos;
}

struct Daemon::Impl {
  explicit Impl(DaemonConfig c);
  void run(const volatile std::sig_atomic_t& stop, const volatile std::sig_atomic_t* reload_gen);

  // Input.
  // One input message where on_input() keeps it. Its parts' bytes are looked
  // up once (each look is a call into libzmq) and stay valid until the
  // slot's next receive: messages are never moved between slots. The
  // read-ahead parses a message's topic and hashes a frame's subject, and
  // on_message() uses both instead of doing them again.
  struct Input {
    zmq::message_t topic, payload;
    std::string_view topic_bytes, payload_bytes;
    int parts = 0;
    bool parsed = false;  // parsed_topic = parse_topic(topic_bytes); `hash`: a frame's subject's
    io::Topic parsed_topic;
    std::uint64_t hash = 0;
    void received(int n) noexcept {
      parts = n;
      parsed = false;
      topic_bytes = n > 0 ? topic.to_string_view() : std::string_view();
      payload_bytes = n > 1 ? payload.to_string_view() : std::string_view();
    }
  };
  void on_input();
  void on_message(Input& m);
  // `subject` is the name in m's topic, a frame's. True when it read the
  // clock after the filter and left that reading in `turn_clock`.
  bool on_frame(std::string_view subject, const Input& m, Clock::time_point t0);
  // One clock reading a frame: a message's time starts at `turn_clock`, the
  // reading the frame before it took once filtered (or the turn's start, or
  // the end of whatever else came before it). A frame's processing time is
  // so its decode, lookup and filter plus the previous frame's encode and
  // queueing and the read-ahead's receive and prefetches of the message two
  // places on, a few hundred nanoseconds on the microsecond scale it is
  // written in. A second reading a frame cost about 25 ns, 1 % of the bare
  // forwarder's whole frame (docs/BENCHMARKS.md, stop 27).
  Clock::time_point turn_clock{};
  // A decoded input frame: the fields the daemon reads, its channels in an
  // aligned buffer that process() restyles in place.
  struct FrameIn {
    bool plain = false;  // read by io::scan_frame (else parsed into `in`)
    std::uint64_t skeleton_id = 0;
    std::uint64_t frame_number = 0;
    std::int64_t capture_time_us = 0;
    float* channels = nullptr;
    int channel_count = 0;
  };
  bool decode_frame(std::string_view payload, FrameIn& f);
  v1::PassReason check_frame(Subject& s, const FrameIn& f) noexcept;
  void on_skeleton(std::string_view subject, const zmq::message_t& payload);
  void on_eos(std::string_view subject, const zmq::message_t& payload);
  void on_monitor();
  // Inputs disconnected that libzmq has not said it reconnects: after a
  // protocol error (a message over the size limit) it does not, after the
  // source went away it does at once (ZMQ_EVENT_CONNECT_RETRIED follows).
  // One still here kProtocolErrorWait later is counted oversized and
  // reconnected by reconnect_dropped().
  // Events name an input as it was given at the first connection and by
  // its resolved address after libzmq reconnected (tcp://localhost:5560,
  // then tcp://127.0.0.1:5560): they are matched by transport and port.
  struct Disconnect {
    std::string key, endpoint;
    Clock::time_point at;
  };
  std::vector<Disconnect> disconnects;
  void reconnect_dropped(Clock::time_point now);
  // The read-ahead (on_input()), in two stages a message apart: a message's
  // payload and its subject's first lines, then the filter state they point to.
  void prefetch_subject(Input& a) noexcept;
  void prefetch_state_of(const Input& a) noexcept;
  // The poll while frames flow (poll_busy()). input_drained: libzmq took in
  // the input's commands and found nothing to read (on_input()'s last
  // receive, or zmq::poll); a connect to the input clears it. pub_checked,
  // frames_at_pub_check: when the output's events were last asked.
  void poll_busy(zmq::pollitem_t* items, std::chrono::milliseconds timeout, Clock::time_point now);
  bool input_drained = false;
  Clock::time_point pub_checked{};
  std::uint64_t frames_at_pub_check = 0;
  int sub_fd = -1, pub_fd = -1;  // the sockets' ZMQ_FD
  void drop(Drop why, std::string_view subject);
  Subject* find(std::string_view name);
  Subject& subject(std::string_view name, Clock::time_point now);
  // Output.
  void on_subscription();
  void publish(const std::string& topic, std::string_view payload);
  // The queue's next slot for a frame's payload, empty or holding what a
  // failed frame left (the batch is sent first when it is full); then the
  // frame queued with its topic. Both are made in their slots (see
  // SendBuffers::wrap).
  zmq::message_t& payload_slot();
  void queue_frame(std::string_view topic, std::int64_t capture_time_us);
  // Closes what a frame that failed left in the next slot.
  void clear_unqueued() noexcept;
  void send_queued() noexcept;
  void announce_due(Clock::time_point now);
  // Control.
  void on_control();
  void on_zap();    // ZAP requests: is this CURVE client's key allowed?
  bool zap_once();  // one of them; false when none was waiting
  std::string answer(const zmq::message_t& request);  // the serialised reply
  void handle(const v1::ControlRequest& req, v1::ControlReply* reply);
  // "" when `path` is loaded, else why not (the old model still serves).
  // Without `force`, a model that does not fit a subject the current one
  // restyles is refused. `notes` (may be null) gets what changed for subjects.
  std::string reload(const std::string& path, bool force = false,
                     std::vector<std::string>* notes = nullptr);
  void fill_subject(const Subject& s, v1::SubjectStatus* status) const;
  // Housekeeping.
  void forget_idle(Clock::time_point now);

  DaemonConfig config;
  std::unique_ptr<Model> model;
  // The restyled frames' buffers (send_buffers.hpp). Declared before the
  // context: libzmq gives them back until the context is gone.
  SendBuffers send_buffers;
  zmq::context_t context{1};
  zmq::socket_t sub{context, zmq::socket_type::sub};
  zmq::socket_t pub{context, zmq::socket_type::xpub};
  zmq::socket_t control{context, zmq::socket_type::rep};
  zmq::socket_t monitor{context, zmq::socket_type::pair};
  // The ZAP handler (RFC 27) of this context, bound when the control socket
  // uses CURVE: libzmq asks it about every CURVE handshake.
  zmq::socket_t zap{context, zmq::socket_type::rep};
  std::vector<std::string> allowed_clients;      // 32-byte public keys
  std::vector<std::string> allowed_subscribers;  // of the output, when it uses CURVE
  std::uint64_t subscribers_refused = 0;
  RateLimit zap_log;
  std::uint64_t control_clients_refused = 0;
  std::string pub_endpoint, control_endpoint;

  // Packed side by side (daemon/include/restyle/daemon/slab.hpp): with a
  // thousand subjects, each one's own page cost the read-ahead a page walk.
  // Declared before `subjects`, which it must outlive.
  Slab<Subject> subject_slab;
  using SubjectPtr = std::unique_ptr<Subject, Slab<Subject>::Delete>;
  std::vector<SubjectPtr> subjects;
  NameIndex<Subject> by_name;        // keys view Subject::name
  Clock::time_point oldest_heard{};  // see forget_idle()
  bool has_oldest_heard = false;
  std::string default_style;
  float default_weight = 1.0f;
  bool default_bypass = false;

  // Reused per message: the realtime path allocates nothing once warm.
  // The message handled and the two read ahead, in turn (on_input()).
  std::array<Input, 3> inputs;
  zmq::message_t subscription_msg;  // see on_subscription()
  // A frame is decoded straight into the output message and restyled in
  // place (process() allows in == out): no copy of the input per frame.
  v1::Frame out;
  v1::Frame& in = out;
  v1::SkeletonUpdate skeleton_msg;
  v1::EndOfStream eos_msg;
  std::string out_buffer;
  // The plain-encoding path (io/frame_wire.hpp): the input as scanned, its
  // channels copied out aligned, and the encoded output.
  io::FrameView view;
  std::vector<float> channel_buffer;
  // Restyled frames wait here until the input batch they came in is done (or
  // kSendBatch wait), then go to libzmq back to back. Sent one at a time, a
  // few microseconds apart, each one woke libzmq's I/O thread and became a
  // TCP write of its own; sent together they share one wake-up and one write,
  // which is most of the throughput the daemon had lost against the bare
  // forwarder (docs/BENCHMARKS.md, stop 10). Anything else published (a
  // skeleton, an end of stream) sends the queue first, so every subject's
  // messages keep their order.
  static constexpr int kSendBatch = 32;
  std::array<zmq::message_t, kSendBatch> queued_topic, queued_payload;
  std::array<std::int64_t, kSendBatch> queued_capture_us{};
  int queued = 0;

  // Counters (read by the control `stats` request on the same thread).
  Clock::time_point started = Clock::now();
  // The periodic repeat of every skeleton (announce_due()).
  Clock::time_point last_announce{};
  double announce_credit = 0;     // subjects due, fractional
  std::size_t announce_next = 0;  // where in `subjects` the repeat goes on
  std::uint64_t frames_in = 0, frames_out = 0, frames_restyled = 0, frames_passed = 0;
  std::array<std::uint64_t, kPassReasons> passed_by{};
  std::array<std::uint64_t, static_cast<std::size_t>(Drop::kCount)> dropped_by{};
  std::array<RateLimit, kPassReasons> pass_log{};
  std::array<RateLimit, static_cast<std::size_t>(Drop::kCount)> drop_log{};
  Histogram capture_to_publish, processing;
  std::uint64_t skeletons_in = 0, skeletons_rejected = 0, eos_in = 0;
  std::uint64_t subjects_forgotten = 0, subjects_evicted = 0;
  std::uint64_t control_requests = 0, control_errors = 0, reloads = 0, reload_failures = 0;
};

Daemon::Impl::Impl(DaemonConfig c) : config(std::move(c)) {
  if (config.model_path.empty()) throw ConfigError("no model file given (--model)");
  if (config.sub_endpoints.empty()) throw ConfigError("no input endpoint given (--sub)");
  std::vector<const std::string*> endpoints = {&config.pub_endpoint, &config.control_endpoint};
  for (const std::string& ep : config.sub_endpoints) endpoints.push_back(&ep);
  for (const std::string* ep : endpoints)
    if (const std::string p = io::endpoint_problem(*ep); !p.empty())
      throw ConfigError("endpoint " + *ep + ": " + p);
  if (!(config.weight >= 0.0f && config.weight <= 1.0f))
    throw ConfigError("weight " + std::to_string(config.weight) + " is outside 0..1");
  if (!(config.subject_timeout_s > 0)) throw ConfigError("subject timeout must be > 0 s");
  if (config.max_subjects < 1) throw ConfigError("max subjects must be at least 1");
  if (config.max_message_bytes < 1024)
    throw ConfigError("receive size limit must be at least 1024 bytes");
  if (config.sub_hwm < 1 || config.pub_hwm < 1) throw ConfigError("HWMs must be at least 1");
  if (!(config.skeleton_repeat_s > 0)) throw ConfigError("skeleton repeat must be > 0 s");
  if (!(config.match_hz >= 0.0f && config.match_hz <= 1000.0f))
    throw ConfigError("match_hz must be between 0 (every frame) and 1000 Hz, not " +
                      std::to_string(config.match_hz));
  const bool curve = !config.control_curve_secret.empty() || !config.control_curve_clients.empty();
  if (control_needs_curve(config.control_endpoint) && !curve)
    throw ConfigError("control endpoint " + config.control_endpoint +
                      " is not a loopback or ipc:// address, so it needs CURVE: give "
                      "--control-curve-secret FILE and --control-curve-clients DIR");
  if (curve && (config.control_curve_secret.empty() || config.control_curve_clients.empty()))
    throw ConfigError(
        "CURVE on the control socket needs both --control-curve-secret FILE and "
        "--control-curve-clients DIR");
  const bool output_curve =
      !config.output_curve_secret.empty() || !config.output_curve_clients.empty();
  const bool input_curve = !config.input_curve_secret.empty() || !config.input_curve_server.empty();
  if (output_curve && (config.output_curve_secret.empty() || config.output_curve_clients.empty()))
    throw ConfigError(
        "CURVE on the output needs both --output-curve-secret FILE and --output-curve-clients DIR");
  if (input_curve && (config.input_curve_secret.empty() || config.input_curve_server.empty()))
    throw ConfigError(
        "CURVE on the inputs needs both --input-curve-secret FILE and --input-curve-server FILE");
  if ((curve || output_curve || input_curve) && !io::curve_available())
    throw ConfigError(io::kNoCurve);
  io::CurveKeyPair server_keys, output_keys, input_keys;
  std::string input_server_key;
  try {  // a bad key file is a bad setting of the daemon's
    if (curve) {
      server_keys = io::read_secret_key_file(config.control_curve_secret);
      allowed_clients = io::read_client_keys(config.control_curve_clients);
    }
    if (output_curve) {
      output_keys = io::read_secret_key_file(config.output_curve_secret);
      allowed_subscribers = io::read_client_keys(config.output_curve_clients);
    }
    if (input_curve) {
      input_keys = io::read_secret_key_file(config.input_curve_secret);
      input_server_key = io::read_public_key_file(config.input_curve_server);
    }
  } catch (const io::KeyFileError& e) {
    throw ConfigError(e.what());
  }

  static std::once_flag protobuf_log_once;
  std::call_once(protobuf_log_once, [] { google::protobuf::SetLogHandler(&protobuf_log); });
  model = load_model(config.model_path, config.match_hz);  // io::FileError names the file
  default_weight = config.weight;
  if (!config.style.empty() &&
      std::find(model->styles.begin(), model->styles.end(), config.style) == model->styles.end()) {
    throw ConfigError(
        "style '" + config.style + "' is not in " + config.model_path +
        it_has(model->styles, [](const std::string& s) -> const std::string& { return s; }));
  }
  default_style = config.style;

  const auto attempt = [](const char* what, const std::string& ep, auto&& f) {
    try {
      io::retrying_eintr(f);
    } catch (const zmq::error_t& e) {
      throw ConfigError(std::string("cannot ") + what + " " + ep + ": " + e.what());
    }
  };
  sub.set(zmq::sockopt::linger, 0);
  sub.set(zmq::sockopt::rcvhwm, config.sub_hwm);
  sub.set(zmq::sockopt::maxmsgsize, static_cast<std::int64_t>(config.max_message_bytes));
  // One subscription per kind and subject prefix: ZeroMQ's filtering (at the
  // publisher, over TCP) is what splits subjects between daemons.
  for (const std::string& p : config.subject_prefixes)
    if (!io::valid_subject(p))
      throw ConfigError("subject prefix '" + p + "' is not a valid start of a subject name");
  const std::vector<std::string> prefixes =
      config.subject_prefixes.empty() ? std::vector<std::string>{""} : config.subject_prefixes;
  for (const std::string& p : prefixes)
    for (std::string_view kind : {io::kFrameTopic, io::kSkeletonTopic, io::kEosTopic})
      sub.set(zmq::sockopt::subscribe, std::string(kind) + p);
  // libzmq does not reconnect after a protocol error (an oversized message),
  // so the monitor tells us, and on_monitor() reconnects.
  const std::string monitor_ep =
      "inproc://restyled-monitor-" + std::to_string(reinterpret_cast<std::uintptr_t>(this));
  // Its bind of the monitor's endpoint can be interrupted as well (it cleans up first).
  attempt("monitor the input socket at", monitor_ep, [&] {
    if (zmq_socket_monitor(sub.handle(), monitor_ep.c_str(),
                           ZMQ_EVENT_DISCONNECTED | ZMQ_EVENT_CONNECT_RETRIED) != 0)
      throw zmq::error_t();
  });
  attempt("connect to the input's monitor", monitor_ep, [&] { monitor.connect(monitor_ep); });
  if (input_curve) {
    sub.set(zmq::sockopt::curve_serverkey, input_server_key);
    sub.set(zmq::sockopt::curve_publickey, input_keys.public_z85);
    sub.set(zmq::sockopt::curve_secretkey, input_keys.secret_z85);
    std::fill(input_keys.secret_z85.begin(), input_keys.secret_z85.end(), '\0');
  }
  for (const std::string& ep : config.sub_endpoints)
    attempt("connect to input", ep, [&] { sub.connect(ep); });

  pub.set(zmq::sockopt::linger, 0);
  pub.set(zmq::sockopt::sndhwm, config.pub_hwm);
  pub.set(zmq::sockopt::xpub_verbose, 1);  // see every subscription, to answer it
  if (curve || output_curve) {
    zap.set(zmq::sockopt::linger, 0);
    attempt("bind the ZAP handler", "inproc://zeromq.zap.01",
            [&] { zap.bind("inproc://zeromq.zap.01"); });
  }
  if (output_curve) {
    pub.set(zmq::sockopt::curve_server, 1);
    pub.set(zmq::sockopt::curve_secretkey, output_keys.secret_z85);
    pub.set(zmq::sockopt::zap_domain, "restyled-output");
    std::fill(output_keys.secret_z85.begin(), output_keys.secret_z85.end(), '\0');
  }
  attempt("bind output", config.pub_endpoint, [&] { pub.bind(config.pub_endpoint); });
  pub_endpoint = pub.get(zmq::sockopt::last_endpoint);

  control.set(zmq::sockopt::linger, 0);
  control.set(zmq::sockopt::rcvhwm, 16);
  control.set(zmq::sockopt::sndhwm, 16);
  control.set(zmq::sockopt::maxmsgsize, std::int64_t{64 * 1024});
  if (curve) {
    control.set(zmq::sockopt::curve_server, 1);
    control.set(zmq::sockopt::curve_secretkey, server_keys.secret_z85);
    control.set(zmq::sockopt::zap_domain, "restyled-control");
    std::fill(server_keys.secret_z85.begin(), server_keys.secret_z85.end(), '\0');
  }
  attempt("bind control", config.control_endpoint, [&] { control.bind(config.control_endpoint); });
  if (curve)
    spdlog::info("control socket: CURVE, {} allowed client key(s) from {}", allowed_clients.size(),
                 config.control_curve_clients);
  control_endpoint = control.get(zmq::sockopt::last_endpoint);

  subjects.reserve(static_cast<std::size_t>(config.max_subjects));
  out_buffer.reserve(64 * 1024);
  channel_buffer.resize(1024);
  spdlog::info("restyled: model {} ({} actions, {} styles), output {}, control {}", model->path,
               model->live.actions.size(), model->styles.size(), pub_endpoint, control_endpoint);
}

Subject* Daemon::Impl::find(std::string_view name) {
  // By name (the key views the Subject's own name): a frame of any of a
  // thousand subjects finds its state without a scan (docs/BENCHMARKS.md).
  return by_name.find(name);
}

Subject& Daemon::Impl::subject(std::string_view name, Clock::time_point now) {
  if (Subject* s = find(name)) return *s;
  if (subjects.size() >= static_cast<std::size_t>(config.max_subjects)) {
    auto oldest = std::min_element(subjects.begin(), subjects.end(),
                                   [](auto& a, auto& b) { return a->last_heard < b->last_heard; });
    spdlog::warn("subject limit ({}) reached: evicting '{}', the longest idle, for '{}'",
                 config.max_subjects, (*oldest)->name, name);
    by_name.erase((*oldest)->name);
    subjects.erase(oldest);
    ++subjects_evicted;
  }
  SubjectPtr s(subject_slab.make(), Slab<Subject>::Delete(&subject_slab));
  s->name = std::string(name);
  s->skeleton_topic = io::skeleton_topic(name);
  s->state = make_subject_state(model->live);
  set_style(model->live, s->state, default_style, default_weight, 0.0f);
  s->state.bypass = default_bypass;
  s->last_heard = now;
  spdlog::info("subject '{}' appeared", name);
  // Listed before it is indexed: were the index's growth to fail, the index
  // would not be left holding a record that is gone.
  subjects.push_back(std::move(s));
  Subject& added = *subjects.back();
  try {
    by_name.insert(added.name, &added);
  } catch (...) {
    subjects.pop_back();
    throw;
  }
  return added;
}

void Daemon::Impl::drop(Drop why, std::string_view subject) {
  const auto i = static_cast<std::size_t>(why);
  ++dropped_by[i];
  std::uint64_t suppressed = 0;
  if (drop_log[i].allow(Clock::now(), &suppressed))
    spdlog::warn("dropped an input message ({}) for subject '{}' ({} more since the last report)",
                 kDropNames[i], subject, suppressed);
}

void Daemon::Impl::on_input() {
  // Bounded: at most this many messages before the control socket and the
  // housekeeping get a turn. Two messages are read ahead. While the current
  // one is handled, the next one's filter state is on its way into the cache,
  // found through its subject's first lines, which were sent for while the
  // message before was handled. With a thousand subjects each frame's state
  // is otherwise a string of cache misses, one waiting for the other: the
  // subject, the state's lanes behind its pointers (docs/BENCHMARKS.md).
  // The held frames go out however this returns (an EINTR or another
  // zmq::error_t out of a receive included).
  struct SendOnExit {
    Impl& d;
    ~SendOnExit() { d.send_queued(); }
  } send_on_exit{*this};
  input_drained = false;
  Input& first = inputs[0];
  first.received(0);  // empty, should the receive throw
  first.received(io::recv_envelope(sub, first.topic, first.payload));
  if (first.parts == 0) {
    input_drained = true;
    return;
  }
  int read = 1;
  // A receive that fails after messages are held waits until they are handled.
  std::exception_ptr failed;
  const auto read_ahead = [&](Input& a) noexcept {
    int parts = 0;
    if (read < kInputBatch && !failed) {
      try {
        parts = io::recv_envelope(sub, a.topic, a.payload);
        input_drained = parts == 0;
      } catch (...) {
        failed = std::current_exception();
      }
    }
    a.received(parts);
    if (parts != 0) ++read;
    if (parts == 2) prefetch_subject(a);
  };
  // inputs[at] is handled while the next two are read ahead; the slot of the
  // one handled before takes the one after next.
  std::size_t at = 0;
  read_ahead(inputs[1]);
  turn_clock = Clock::now();  // the first message's start
  for (;;) {
    Input& next = inputs[(at + 1) % 3];
    if (next.parts != 0) read_ahead(inputs[(at + 2) % 3]);
    if (next.parts == 2) prefetch_state_of(next);
    try {
      on_message(inputs[at]);
    } catch (const std::bad_alloc&) {
      // Out of memory for this message only; the ones read ahead are still
      // handled (run() would have dropped them with this one).
      spdlog::error("out of memory handling an input message; it is lost");
      turn_clock = Clock::now();
    }
    if (next.parts == 0) break;
    at = (at + 1) % 3;
  }
  if (failed) std::rethrow_exception(failed);
}

void Daemon::Impl::prefetch_subject(Input& a) noexcept {
  prefetch_lines<0>(a.payload_bytes.data(), std::min<std::size_t>(a.payload_bytes.size(), 4096));
  a.parsed_topic = io::parse_topic(a.topic_bytes);
  a.parsed = true;
  if (a.parsed_topic.kind != io::TopicKind::kFrame) return;
  a.hash = NameIndex<Subject>::hash(a.parsed_topic.subject);
  // A guess from the hash alone: comparing the name would wait for it to
  // come from memory, the very miss this is meant to hide.
  const Subject* s = by_name.guess(a.hash);
  if (!s) return;
  // The subject's hot fields and the head of its filter state, which holds
  // the pointers prefetch_state_of() follows a message later, the style's
  // among them (a string's pointer and length are its first 16 bytes in
  // libstdc++; were they not, a miss is all it would cost).
  const char* const base = reinterpret_cast<const char*>(s);
  const char* const state_head = std::max(reinterpret_cast<const char*>(&s->state) + 64,
                                          reinterpret_cast<const char*>(&s->state.style) + 16);
  prefetch_lines<1>(base, static_cast<std::size_t>(state_head - base));
}

void Daemon::Impl::prefetch_state_of(const Input& a) noexcept {
  if (!a.parsed || a.parsed_topic.kind != io::TopicKind::kFrame) return;
  // Guessed again: the message handled since may have added or removed a
  // subject. The index's line is still in the cache from the first stage.
  const Subject* s = by_name.guess(a.hash);
  if (!s) return;
  prefetch_state(model->live, s->state);
  // The style's name, which the output frame carries: the filter keeps it on
  // the heap (reserved, so a change of style never allocates), and copying
  // it into the frame was 6 % of this thread, nearly all of it waiting for
  // that line (docs/BENCHMARKS.md, stop 14).
  prefetch_lines<0>(s->state.style.data(), s->state.style.size());
}

void Daemon::Impl::on_message(Input& m) {
  const Clock::time_point t0 = turn_clock;
  const io::Topic topic = m.parsed ? m.parsed_topic : io::parse_topic(m.topic_bytes);
  bool timed = false;
  if (m.parts != 2 || topic.kind == io::TopicKind::kUnknown) {
    drop(Drop::kBadEnvelope, topic.subject);
  } else if (topic.kind == io::TopicKind::kFrame) {
    timed = on_frame(topic.subject, m, t0);
  } else if (topic.kind == io::TopicKind::kSkeleton) {
    on_skeleton(topic.subject, m.payload);
  } else {
    on_eos(topic.subject, m.payload);
  }
  // Anything but a filtered frame (a drop's log line, a skeleton's matching)
  // is not counted into the next frame's time.
  if (!timed) turn_clock = Clock::now();
}

// Decides whether the filter may see this frame; runs the filter when it may,
// in place on f.channels.
v1::PassReason Daemon::Impl::check_frame(Subject& s, const FrameIn& f) noexcept {
  const int n = f.channel_count;
  if (!s.has_skeleton || (f.skeleton_id != 0 && f.skeleton_id != s.skeleton_id))
    return v1::PASS_REASON_UNKNOWN_SKELETON;
  if (n != s.channels) return v1::PASS_REASON_CHANNEL_COUNT;
  // A source that restarted (a new process) counts from 0 again; after a gap
  // in capture time the filter takes for a new take anyway (max_gap_s), the
  // numbers may restart too (found by tests/daemon/fault_test.cpp).
  if (s.has_frame && f.frame_number <= s.last_frame_number &&
      !(s.has_time && f.capture_time_us - s.last_capture_time_us >
                          static_cast<std::int64_t>(model->live.options.max_gap_s * 1e6)))
    return v1::PASS_REASON_FRAME_NUMBER;
  s.has_frame = true;
  s.last_frame_number = f.frame_number;
  if (!s.matches) return v1::PASS_REASON_SKELETON_MISMATCH;
  // The filter passes a frame with a NaN or Inf, or one not after the last
  // good one, through untouched and says so (its own check is the only one:
  // a second pass over the channels here cost 3 % of the frame path).
  const FrameResult r = process(model->live, s.state, f.capture_time_us, f.channels, f.channels);
  // Such a frame leaves the last good frame's action and phase in place, as
  // it leaves the filter's state.
  if (r.reason == PassReason::kBadValues || r.reason == PassReason::kTimeBackwards)
    return to_wire(r.reason);
  s.last = r;
  s.has_time = true;
  s.last_capture_time_us = f.capture_time_us;
  if (s.last.status == FrameStatus::kRestyled) return v1::PASS_REASON_NONE;
  return to_wire(s.last.reason);
}

bool Daemon::Impl::decode_frame(std::string_view bytes, FrameIn& f) {
  // The plain encoding every protobuf writer produces is read in place
  // (io/frame_wire.hpp); anything else goes through protobuf's own parser,
  // which decides whether it is a Frame at all.
  f.plain = io::scan_frame(bytes, view);
  if (f.plain) {
    const auto n = static_cast<std::size_t>(view.channel_count);
    if (n > channel_buffer.size()) {
      // Grows only for a frame larger than every one before (bounded by the
      // input's message size limit); never once a subject is warm.
      try {
        channel_buffer.resize(n);
      } catch (const std::bad_alloc&) {
        return false;
      }
    }
    if (n > 0) std::memcpy(channel_buffer.data(), view.channels, n * sizeof(float));
    f.skeleton_id = view.skeleton_id;
    f.frame_number = view.frame_number;
    f.capture_time_us = view.capture_time_us;
    f.channels = channel_buffer.data();
    f.channel_count = view.channel_count;
    return true;
  }
  if (!in.ParseFromArray(bytes.data(), static_cast<int>(bytes.size()))) return false;
  f.skeleton_id = in.skeleton_id();
  f.frame_number = in.frame_number();
  f.capture_time_us = in.capture_time_us();
  f.channels = in.mutable_channels()->mutable_data();
  f.channel_count = in.channels_size();
  return true;
}

bool Daemon::Impl::on_frame(std::string_view name, const Input& m, Clock::time_point t0) {
  ++frames_in;
  FrameIn f;
  if (!decode_frame(m.payload_bytes, f)) {
    drop(Drop::kUndecodableFrame, name);
    return false;
  }
  Subject* known = m.parsed ? by_name.find(name, m.hash) : find(name);
  Subject& s = known ? *known : subject(name, t0);
  s.last_heard = t0;
  ++s.frames_in;

  const v1::PassReason reason = check_frame(s, f);
  const bool restyled = reason == v1::PASS_REASON_NONE;
  const bool ran = restyled || reason <= v1::PASS_REASON_NO_STYLE;
  const int action = ran ? s.last.action : -1;
  const bool has_action = action >= 0 && action < static_cast<int>(model->live.actions.size());
  if (restyled) {
    ++frames_restyled;
    ++s.frames_restyled;
  } else {
    ++frames_passed;
    ++passed_by[static_cast<std::size_t>(reason)];
    // The filter's own reasons are the normal course of things; the daemon's
    // mean bad input and are worth a (rate-limited) line.
    std::uint64_t suppressed = 0;
    if (reason > v1::PASS_REASON_NO_STYLE || reason == v1::PASS_REASON_BAD_VALUES ||
        reason == v1::PASS_REASON_TIME_BACKWARDS)
      if (pass_log[static_cast<std::size_t>(reason)].allow(t0, &suppressed))
        spdlog::warn("subject '{}' frame {} passed through unchanged: {} ({} more since)", name,
                     f.frame_number, pass_name(reason), suppressed);
  }
  turn_clock = Clock::now();  // the next message's start (see turn_clock)
  const auto processing_us = static_cast<std::uint32_t>(
      std::chrono::duration_cast<std::chrono::microseconds>(turn_clock - t0).count());

  // What the daemon writes over the input, for both encoders.
  io::FrameOut o;
  o.version = io::kStreamProtocolVersion;
  o.subject = name;
  o.style = s.state.style;
  o.weight = ran && restyled ? s.last.weight : 0.0f;
  if (has_action) o.action = model->live.actions[static_cast<std::size_t>(action)].name;
  o.phase = ran ? s.last.phase : 0.0f;
  o.processing_latency_us = processing_us;
  o.status = restyled ? v1::FRAME_STATUS_RESTYLED : v1::FRAME_STATUS_PASS_THROUGH;
  o.pass_reason = reason;

  // The two parts libzmq will send are made in the next queue slot, and the
  // frame is queued (counted in `queued`) only once both are whole: a failure
  // (libzmq's ENOMEM, or protobuf's bad_alloc) loses this frame alone,
  // counted, and what it left in the slot is closed (its send buffer given
  // back) with it.
  try {
    if (f.plain) {
      // The output written directly, straight into the message: the same
      // bytes protobuf would write for these fields
      // (tests/io/frame_wire_test.cpp), without its machinery.
      o.skeleton_id = f.skeleton_id;
      o.frame_number = f.frame_number;
      o.capture_time_us = f.capture_time_us;
      o.timecode = view.timecode;
      o.channels = f.channels;
      o.channel_count = f.channel_count;
      o.timecode_rate = view.timecode_rate;
      // Into a buffer, sized by a bound where the bound fits one: the exact
      // size is counted only otherwise (166 instructions a frame, measured;
      // docs/BENCHMARKS.md, stop 26).
      zmq::message_t& payload_part = payload_slot();
      const std::size_t bound = io::encoded_frame_bound(o);
      const bool fits = bound <= SendBuffers::kBufferBytes;
      const auto write = [&o](unsigned char* dst) noexcept {
        return static_cast<std::size_t>(io::encode_frame(o, dst) - dst);
      };
      if (!fits || !send_buffers.take_written(payload_part, bound, write)) {
        const std::size_t bytes = io::encoded_frame_size(o);
        if (fits || !send_buffers.take(payload_part, bytes)) {
          zmq::message_t own(bytes);
          payload_part.swap(own);
        }
        io::encode_frame(o, static_cast<unsigned char*>(payload_part.data()));
      }
      queue_frame(m.topic_bytes, f.capture_time_us);
    } else {
      // `out` is `in`, decoded in place and restyled in place (its unknown
      // fields, if any, go out again as protobuf keeps them).
      out.set_version(o.version);
      out.set_subject(o.subject.data(), o.subject.size());
      out.set_status(static_cast<v1::FrameStatus>(o.status));
      out.set_pass_reason(static_cast<v1::PassReason>(o.pass_reason));
      out.set_style(o.style.data(), o.style.size());
      out.set_weight(o.weight);
      out.set_action(o.action.data(), o.action.size());  // "" = none, as clear_action()
      out.set_phase(o.phase);
      out.set_processing_latency_us(o.processing_latency_us);
      if (!io::serialize_into(out, out_buffer)) {
        // Cannot happen for a message that parsed; counted rather than assumed.
        drop(Drop::kUndecodableFrame, name);
        return false;
      }
      zmq::message_t& payload_part = payload_slot();
      if (send_buffers.take(payload_part, out_buffer.size())) {
        std::memcpy(payload_part.data(), out_buffer.data(), out_buffer.size());
      } else {
        zmq::message_t own(out_buffer.data(), out_buffer.size());
        payload_part.swap(own);
      }
      queue_frame(m.topic_bytes, f.capture_time_us);
    }
  } catch (const zmq::error_t&) {
    clear_unqueued();
    drop(Drop::kUndecodableFrame, name);
    return false;
  } catch (const std::bad_alloc&) {
    clear_unqueued();
    drop(Drop::kUndecodableFrame, name);
    return false;
  }
  processing.record(processing_us);  // the same reading the frame carries
  return true;
}

zmq::message_t& Daemon::Impl::payload_slot() {
  if (queued == kSendBatch) {
    send_queued();
    turn_clock = Clock::now();  // the sends are no frame's processing time
  }
  return queued_payload[static_cast<std::size_t>(queued)];
}

void Daemon::Impl::clear_unqueued() noexcept {
  if (queued == kSendBatch) return;  // failed before payload_slot(): nothing made
  queued_payload[static_cast<std::size_t>(queued)] = zmq::message_t();
}

void Daemon::Impl::queue_frame(std::string_view topic, std::int64_t capture_time_us) {
  // The output's topic is the input's ("frame/" + subject), its bytes copied
  // (inline in the message up to 33 bytes). Not copy(): every message libzmq
  // receives carries its connection's metadata, and copy() takes a
  // reference to it, an atomic count that libzmq's I/O thread adds to for
  // every message it decodes: 2.6 % of this thread in perf, on that one
  // instruction (docs/BENCHMARKS.md, stop 17). A topic past 33 bytes would
  // also keep a reference into the connection's receive buffer until sent.
  const auto k = static_cast<std::size_t>(queued);
  zmq_msg_t* const t = queued_topic[k].handle();
  (void)zmq_msg_close(t);  // sent (empty), or left by a failed send
  if (zmq_msg_init_size(t, topic.size()) != 0) {
    // A topic past 33 bytes, and no memory for it: the frame is lost.
    const int error = zmq_errno();
    (void)zmq_msg_init(t);
    throw zmq::error_t(error);
  }
  if (!topic.empty()) std::memcpy(zmq_msg_data(t), topic.data(), topic.size());
  queued_capture_us[k] = capture_time_us;
  ++queued;
}

void Daemon::Impl::send_queued() noexcept {
  if (queued == 0) return;
  const int n = queued;
  queued = 0;
  const std::int64_t now_us = wall_us();  // one clock reading for the whole batch
  for (int i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    try {
      // XPUB never blocks: past the HWM of a slow subscriber libzmq drops for it.
      (void)io::send_envelope(pub, queued_topic[k], queued_payload[k]);
    } catch (const zmq::error_t& e) {
      // Only a terminating context gets here (ETERM); the rest are lost with it.
      spdlog::warn("output: {} restyled frame(s) not sent: {}", n - i, e.what());
      return;
    }
    ++frames_out;
    const std::int64_t age_us = now_us - queued_capture_us[k];
    if (age_us >= 0 && age_us < std::int64_t{3600} * 1000000)
      capture_to_publish.record(static_cast<std::uint64_t>(age_us));
  }
}

void Daemon::Impl::on_skeleton(std::string_view name, const zmq::message_t& payload) {
  ++skeletons_in;
  if (!skeleton_msg.ParseFromArray(payload.data(), static_cast<int>(payload.size()))) {
    drop(Drop::kUndecodableSkeleton, name);
    return;
  }
  const Clock::time_point now = Clock::now();
  Subject& s = subject(name, now);
  s.last_heard = now;
  std::string bytes = skeleton_msg.skeleton().SerializeAsString();
  if (s.has_skeleton && bytes == s.skeleton_bytes) return;  // a repeat: nothing new
  Skeleton sk;
  try {
    sk = io::skeleton_from_proto(skeleton_msg.skeleton());
  } catch (const io::StreamError& e) {
    ++skeletons_rejected;
    if (s.mismatch != e.what())
      spdlog::error("subject '{}': invalid skeleton, its frames pass through unchanged: {}", name,
                    e.what());
    s.has_skeleton = false;
    s.matches = false;
    s.mismatch = e.what();
    s.skeleton_bytes.clear();
    return;
  }
  s.has_skeleton = true;
  s.skeleton = std::move(sk);
  s.skeleton_bytes = std::move(bytes);
  s.skeleton_id = s.skeleton.layout_id();
  s.channels = s.skeleton.channel_count();
  std::string mismatch;
  try {
    io::check_skeleton_matches(model->library, s.skeleton, "subject " + std::string(name));
  } catch (const std::runtime_error& e) {
    mismatch = e.what();
  }
  if (!mismatch.empty() && mismatch != s.mismatch)
    spdlog::error(
        "subject '{}': skeleton does not fit the model, frames pass through unchanged: {}", name,
        mismatch);
  s.matches = mismatch.empty();
  s.mismatch = std::move(mismatch);
  reset_motion(s.state);
  s.has_frame = false;
  s.has_time = false;
  spdlog::info("subject '{}': skeleton {:016x}, {} joints, {} channels{}", name, s.skeleton_id,
               s.skeleton.joints.size(), s.channels, s.matches ? "" : " (mismatch)");

  v1::SkeletonUpdate announce;
  announce.set_version(io::kStreamProtocolVersion);
  announce.set_subject(std::string(name));
  io::skeleton_to_proto(s.skeleton, announce.mutable_skeleton());
  announce.set_nominal_frame_rate_hz(skeleton_msg.nominal_frame_rate_hz());
  s.announce = announce.SerializeAsString();
  publish(s.skeleton_topic, s.announce);
}

void Daemon::Impl::on_eos(std::string_view name, const zmq::message_t& payload) {
  if (!eos_msg.ParseFromArray(payload.data(), static_cast<int>(payload.size()))) {
    drop(Drop::kUndecodableEos, name);
    return;
  }
  ++eos_in;
  eos_msg.set_version(io::kStreamProtocolVersion);
  eos_msg.set_subject(name.data(), name.size());
  if (Subject* s = find(name)) {
    // The next frames start a new take: forget the motion, keep the settings.
    reset_motion(s->state);
    s->has_frame = false;
    s->has_time = false;
    s->last_heard = Clock::now();
  }
  spdlog::info("subject '{}': end of stream after frame {}", name, eos_msg.last_frame_number());
  std::string bytes = eos_msg.SerializeAsString();
  publish(io::eos_topic(name), bytes);
}

void Daemon::Impl::on_monitor() {
  zmq::message_t event, address;
  while (monitor.recv(event, zmq::recv_flags::dontwait)) {
    if (!event.more()) continue;
    (void)monitor.recv(address, zmq::recv_flags::none);
    std::uint16_t id = 0;
    if (event.size() >= 2) std::memcpy(&id, event.data(), 2);
    std::string ep = address.to_string();
    std::string key = input_key(ep);
    const auto same = [&](const Disconnect& d) { return d.key == key; };
    if (id == ZMQ_EVENT_DISCONNECTED) {
      if (std::none_of(disconnects.begin(), disconnects.end(), same))
        disconnects.push_back({std::move(key), std::move(ep), Clock::now()});
    } else if (id == ZMQ_EVENT_CONNECT_RETRIED) {
      // libzmq reconnects by itself: the source went away (a player that
      // ended, a restart), which drops nothing; before, every such
      // disconnect was counted as an oversized message.
      const auto it = std::find_if(disconnects.begin(), disconnects.end(), same);
      if (it != disconnects.end()) {
        spdlog::info("input {} disconnected (the source went away); libzmq reconnects", ep);
        disconnects.erase(it);
      }
    }
  }
  reconnect_dropped(Clock::now());
}

void Daemon::Impl::reconnect_dropped(Clock::time_point now) {
  for (std::size_t i = 0; i < disconnects.size();) {
    if (now - disconnects[i].at < kProtocolErrorWait) {
      ++i;
      continue;
    }
    const Disconnect d = std::move(disconnects[i]);
    disconnects.erase(disconnects.begin() + static_cast<std::ptrdiff_t>(i));
    ++dropped_by[static_cast<std::size_t>(Drop::kOversized)];
    const auto given = std::find_if(config.sub_endpoints.begin(), config.sub_endpoints.end(),
                                    [&](const std::string& e) { return input_key(e) == d.key; });
    spdlog::warn(
        "input {} dropped by libzmq, which does not reconnect it (a message over the {}-byte "
        "limit, or a peer that broke the protocol); {}",
        d.endpoint, config.max_message_bytes,
        given == config.sub_endpoints.end() ? "not one of --sub" : "reconnecting");
    if (given == config.sub_endpoints.end()) continue;
    const std::string& ep = *given;
    // Both calls take in the input's commands: its events are asked again.
    input_drained = false;
    try {
      io::retrying_eintr([&] { sub.disconnect(ep); });
    } catch (const zmq::error_t&) {
      // Already gone: libzmq terminated the session after the protocol error.
    }
    // Not left disconnected by a signal (run() goes on after an EINTR).
    io::retrying_eintr([&] { sub.connect(ep); });
  }
}

void Daemon::Impl::publish(const std::string& topic, std::string_view payload) {
  send_queued();  // the frames before this message go out before it
  // XPUB never blocks: past the HWM of a slow subscriber libzmq drops for it.
  (void)io::send_envelope(pub, topic, payload);
}

void Daemon::Impl::announce_due(Clock::time_point now) {
  // Every skeleton again once per skeleton_repeat_s, spread evenly over the
  // period rather than all at once: with a thousand subjects "all at once"
  // was about a megabyte in one burst every second, in front of the frames
  // that came in behind it (docs/BENCHMARKS.md, stop 10).
  const double n = static_cast<double>(subjects.size());
  const double elapsed = std::chrono::duration<double>(now - last_announce).count();
  last_announce = now;
  announce_credit = std::min(n, announce_credit + n * elapsed / config.skeleton_repeat_s);
  for (; announce_credit >= 1; announce_credit -= 1) {
    if (announce_next >= subjects.size()) announce_next = 0;
    const Subject& s = *subjects[announce_next++];
    if (s.has_skeleton) publish(s.skeleton_topic, s.announce);
  }
}

void Daemon::Impl::on_subscription() {
  zmq::message_t& msg = subscription_msg;  // reused: a look with nothing to read frees nothing
  while (pub.recv(msg, zmq::recv_flags::dontwait)) {
    const std::string_view m = msg.to_string_view();
    if (m.empty() || m[0] != 1) continue;  // 1 = subscribe, 0 = unsubscribe
    const std::string_view prefix = m.substr(1);
    // The last-value answer: every skeleton the new subscription covers.
    for (auto& s : subjects)
      if (s->has_skeleton && s->skeleton_topic.compare(0, prefix.size(), prefix) == 0)
        publish(s->skeleton_topic, s->announce);
  }
}

void Daemon::Impl::fill_subject(const Subject& s, v1::SubjectStatus* status) const {
  status->set_subject(s.name);
  status->set_skeleton_id(s.has_skeleton ? s.skeleton_id : 0);
  status->set_skeleton_matches(s.has_skeleton && s.matches);
  status->set_mismatch(s.mismatch);
  status->set_style(s.state.style);
  status->set_target_weight(s.state.target_weight);
  status->set_weight(s.last.status == FrameStatus::kRestyled ? s.last.weight : 0.0f);
  status->set_bypass(s.state.bypass);
  if (s.last.action >= 0 && s.last.action < static_cast<int>(model->live.actions.size()))
    status->set_action(model->live.actions[static_cast<std::size_t>(s.last.action)].name);
  status->set_phase(s.last.phase);
  status->set_frames_in(s.frames_in);
  status->set_frames_restyled(s.frames_restyled);
  status->set_last_frame_number(s.last_frame_number);
  status->set_last_capture_time_us(s.last_capture_time_us);
}

std::string Daemon::Impl::reload(const std::string& path, bool force,
                                 std::vector<std::string>* notes) {
  const auto failed = [&](const std::string& why) {
    ++reload_failures;
    spdlog::error("reload failed, still serving {}: {}", model->path, why);
    return "reload failed, still serving " + model->path + ": " + why;
  };
  std::unique_ptr<Model> fresh;
  try {
    fresh = load_model(path, config.match_hz);
  } catch (const std::exception& e) {
    return failed(e.what());
  }
  // A model for another skeleton (the wrong file, mid-show) would stop
  // restyling everyone on stage: refused unless asked for. The subjects that
  // count are those streaming (a frame since their last end of stream) whose
  // skeleton the current model fits.
  std::vector<std::string> misfits;  // why, for each of them
  for (auto& s : subjects) {
    if (!s->has_skeleton || !s->matches || !s->has_frame) continue;
    try {
      io::check_skeleton_matches(fresh->library, s->skeleton, "subject " + s->name);
    } catch (const std::runtime_error& e) {
      misfits.push_back(e.what());
    }
  }
  if (!misfits.empty() && !force) {
    std::string why = path + " does not fit " + std::to_string(misfits.size()) +
                      (misfits.size() == 1 ? " subject" : " subjects") +
                      " the current model restyles: " + misfits.front();
    if (misfits.size() > 1) why += " (and " + std::to_string(misfits.size() - 1) + " more)";
    return failed(why +
                  "; a reload with force (restyle-replay control reload --force) loads it anyway "
                  "and passes them through");
  }
  const auto note = [&](const std::string& line) {
    spdlog::warn("{}", line);
    if (notes) notes->push_back(line);
  };
  ++reloads;
  for (auto& s : subjects) {
    SubjectState next = make_subject_state(fresh->live);
    if (!set_style(fresh->live, next, s->state.style, s->state.target_weight, 0.0f)) {
      note("subject '" + s->name + "': style '" + s->state.style +
           "' is not in the new model; no style selected");
      set_style(fresh->live, next, "", s->state.target_weight, 0.0f);
    }
    next.bypass = s->state.bypass;
    s->state = std::move(next);
    s->last = FrameResult{};
    s->has_time = false;
    if (s->has_skeleton) {
      const bool matched = s->matches;
      s->mismatch.clear();
      try {
        io::check_skeleton_matches(fresh->library, s->skeleton, "subject " + s->name);
      } catch (const std::runtime_error& e) {
        s->mismatch = e.what();
        note("subject '" + s->name +
             "' is passed through: its skeleton does not fit the new model: " + s->mismatch);
      }
      s->matches = s->mismatch.empty();
      if (s->matches && !matched)
        note("subject '" + s->name + "' is restyled again: its skeleton fits the new model");
    }
  }
  if (std::find(fresh->styles.begin(), fresh->styles.end(), default_style) == fresh->styles.end())
    default_style.clear();
  model = std::move(fresh);
  spdlog::info("reloaded {}: {} actions, {} styles", model->path, model->live.actions.size(),
               model->styles.size());
  return "";
}

void Daemon::Impl::handle(const v1::ControlRequest& req, v1::ControlReply* reply) {
  reply->set_version(io::kStreamProtocolVersion);
  reply->set_model_path(model->path);
  const auto fail = [&](const std::string& why) {
    reply->set_ok(false);
    reply->set_error(why);
  };
  const auto subject_list = [&] {
    std::string names;
    for (auto& s : subjects) names += (names.empty() ? "" : ", ") + s->name;
    return names.empty() ? std::string("none") : names;
  };
  if (req.version() > io::kStreamProtocolVersion)
    return fail("protocol version " + std::to_string(req.version()) +
                " is newer than this daemon's " + std::to_string(io::kStreamProtocolVersion));
  reply->set_ok(true);
  switch (req.request_case()) {
    case v1::ControlRequest::kSetStyle: {
      const v1::SetStyle& r = req.set_style();
      const float weight = r.has_weight() ? r.weight() : 1.0f;
      if (!(weight >= 0.0f && weight <= 1.0f))
        return fail("weight " + std::to_string(weight) + " is outside 0..1");
      if (!(r.ramp_s() >= 0.0f && std::isfinite(r.ramp_s())))
        return fail("ramp_s must be a finite number >= 0");
      if (!r.style().empty() &&
          std::find(model->styles.begin(), model->styles.end(), r.style()) == model->styles.end()) {
        std::string offered;
        for (const auto& st : model->styles) offered += (offered.empty() ? "" : ", ") + st;
        return fail("unknown style '" + r.style() + "' (the model offers: " + offered + ")");
      }
      if (r.all_subjects()) {
        default_style = r.style();
        default_weight = weight;
        for (auto& s : subjects) set_style(model->live, s->state, r.style(), weight, r.ramp_s());
        return;
      }
      Subject* s = find(r.subject());
      if (!s)
        return fail("unknown subject '" + r.subject() + "' (tracked: " + subject_list() + ")");
      if (!set_style(model->live, s->state, r.style(), weight, r.ramp_s()))
        return fail("unknown style '" + r.style() + "'");
      return;
    }
    case v1::ControlRequest::kSetBypass: {
      const v1::SetBypass& r = req.set_bypass();
      if (!(r.ramp_s() >= 0.0f && std::isfinite(r.ramp_s())))
        return fail("ramp_s must be a finite number >= 0");
      const auto apply = [&](Subject& s) {
        s.state.ramp_s = r.ramp_s();
        s.state.bypass = r.on();
      };
      if (r.all_subjects()) {
        default_bypass = r.on();
        for (auto& s : subjects) apply(*s);
        return;
      }
      Subject* s = find(r.subject());
      if (!s)
        return fail("unknown subject '" + r.subject() + "' (tracked: " + subject_list() + ")");
      apply(*s);
      return;
    }
    case v1::ControlRequest::kList:
      for (const auto& st : model->styles) reply->add_styles(st);
      for (const auto& a : model->live.actions) reply->add_actions(a.name);
      for (auto& s : subjects) fill_subject(*s, reply->add_subjects());
      return;
    case v1::ControlRequest::kReload: {
      const std::string path = req.reload().path().empty() ? model->path : req.reload().path();
      std::vector<std::string> notes;
      const std::string error = reload(path, req.reload().force(), &notes);
      if (!error.empty()) return fail(error);
      reply->set_model_path(model->path);
      for (const std::string& n : notes) reply->add_notes(n);
      return;
    }
    case v1::ControlRequest::kStats: {
      v1::Stats* st = reply->mutable_stats();
      st->set_frames_in(frames_in);
      st->set_frames_out(frames_out);
      st->set_frames_restyled(frames_restyled);
      st->set_frames_passed_through(frames_passed);
      st->set_frames_dropped(dropped_by[static_cast<std::size_t>(Drop::kUndecodableFrame)]);
      for (int r = 1; r < kPassReasons; ++r) {
        if (!passed_by[static_cast<std::size_t>(r)]) continue;
        v1::ReasonCount* rc = st->add_passed_through();
        rc->set_reason(pass_name(r));
        rc->set_count(passed_by[static_cast<std::size_t>(r)]);
      }
      for (std::size_t d = 0; d < dropped_by.size(); ++d) {
        if (!dropped_by[d]) continue;
        v1::ReasonCount* rc = st->add_dropped();
        rc->set_reason(kDropNames[d]);
        rc->set_count(dropped_by[d]);
      }
      capture_to_publish.fill(st->mutable_capture_to_publish());
      processing.fill(st->mutable_processing());
      st->set_skeletons_in(skeletons_in);
      st->set_skeletons_rejected(skeletons_rejected);
      st->set_eos_in(eos_in);
      st->set_subjects_forgotten(subjects_forgotten);
      st->set_subjects_evicted(subjects_evicted);
      st->set_control_requests(control_requests);
      st->set_control_errors(control_errors);
      st->set_reloads(reloads);
      st->set_reload_failures(reload_failures);
      st->set_uptime_s(std::chrono::duration<double>(Clock::now() - started).count());
      st->set_control_clients_refused(control_clients_refused);
      st->set_subscribers_refused(subscribers_refused);
      st->set_frames_sent_from_buffers(send_buffers.taken());
      st->set_frames_sent_own_message(send_buffers.declined());
      st->set_send_buffers_held(send_buffers.held());
      for (auto& s : subjects) fill_subject(*s, reply->add_subjects());
      return;
    }
    case v1::ControlRequest::REQUEST_NOT_SET:
      return fail("empty request: set one of set_style, set_bypass, list, reload, stats");
  }
}

void Daemon::Impl::on_control() {
  // Several a turn: while frames flow, this socket gets one only every
  // kSideSocketsEvery (run()).
  zmq::message_t msg;
  for (int i = 0; i < kSideBatch; ++i) {
    if (!io::recv_request(control, msg)) return;  // its replies' room known first
    // REP delivers whole messages; extra parts of a multipart request are
    // read so that the reply goes out in step.
    while (msg.more()) (void)control.recv(msg, zmq::recv_flags::none);
    const std::string bytes = answer(msg);
    (void)control.send(zmq::buffer(bytes), zmq::send_flags::dontwait);
  }
}

std::string Daemon::Impl::answer(const zmq::message_t& msg) {
  ++control_requests;
  v1::ControlRequest req;
  v1::ControlReply reply;
  if (!req.ParseFromArray(msg.data(), static_cast<int>(msg.size()))) {
    reply.set_version(io::kStreamProtocolVersion);
    reply.set_ok(false);
    reply.set_error("not a restyle.v1.ControlRequest message");
  } else {
    handle(req, &reply);
  }
  if (!reply.ok()) {
    ++control_errors;
    spdlog::warn("control request refused: {}", reply.error());
  }
  return reply.SerializeAsString();
}

void Daemon::Impl::on_zap() {
  // Several a turn, as on_control(): a reconnecting crowd of CURVE clients
  // waits in its handshakes for these answers.
  for (int i = 0; i < kSideBatch && zap_once(); ++i) {
  }
}

bool Daemon::Impl::zap_once() {
  io::ZapRequest r;
  if (!io::read_zap_request(zap, r)) return false;
  // The domain says which socket asks: the control socket or the output.
  const bool output = r.domain == "restyled-output";
  const bool allowed = (output || r.domain == "restyled-control") &&
                       io::zap_key_allowed(r, output ? allowed_subscribers : allowed_clients);
  if (!allowed) {
    ++(output ? subscribers_refused : control_clients_refused);
    std::uint64_t suppressed = 0;
    if (zap_log.allow(Clock::now(), &suppressed))
      spdlog::warn(
          "{}: refused a {} client from {}: its key is not in {} ({} more refused since the "
          "last report)",
          output ? "output" : "control", r.mechanism.empty() ? "?" : r.mechanism,
          r.address.empty() ? "?" : r.address,
          output ? config.output_curve_clients : config.control_curve_clients, suppressed);
  }
  io::send_zap_reply(zap, r, allowed);
  return true;
}

void Daemon::Impl::forget_idle(Clock::time_point now) {
  const auto timeout = std::chrono::duration<double>(config.subject_timeout_s);
  // last_heard only moves forward and a new subject starts at its arrival,
  // so no subject can time out before the oldest one seen by the last scan:
  // until then the scan (every loop turn, over every subject) is skipped.
  if (has_oldest_heard && now - oldest_heard <= timeout) return;
  has_oldest_heard = false;
  for (auto it = subjects.begin(); it != subjects.end();) {
    if (now - (*it)->last_heard > timeout) {
      spdlog::info("subject '{}' forgotten after {} s without a message", (*it)->name,
                   config.subject_timeout_s);
      by_name.erase((*it)->name);
      it = subjects.erase(it);
      ++subjects_forgotten;
    } else {
      if (!has_oldest_heard || (*it)->last_heard < oldest_heard) oldest_heard = (*it)->last_heard;
      has_oldest_heard = true;
      ++it;
    }
  }
}

void Daemon::Impl::poll_busy(zmq::pollitem_t* items, std::chrono::milliseconds timeout,
                             Clock::time_point now) {
  // zmq::poll of the input and the output asks libzmq for both sockets'
  // events before it sleeps and again after it wakes: ten system calls a
  // wake-up (six with restyled's getpid(), daemon/pid_cache.cpp), about 1 us
  // each on the machines measured (docs/BENCHMARKS.md, stop 16). Here the
  // sleep is one poll() of the two sockets' descriptors. libzmq signals a
  // socket's descriptor when a command reaches it after the socket last
  // took its commands in and found none left; a message coming into an
  // input pipe that was found empty is such a command. So the descriptor
  // alone is enough once the socket has been read, or asked for its events,
  // down to nothing; the events are asked only where that may not be so.
  items[0].revents = 0;
  items[1].revents = 0;
  const auto ask_output = [&] {
    pub_checked = now;
    frames_at_pub_check = frames_out;
    if (pub.get(zmq::sockopt::events) & ZMQ_POLLIN) items[1].revents = ZMQ_POLLIN;
  };
  // The output: a frame's send takes in the socket's commands now and then
  // (libzmq throttles it to once every 3 million clock ticks, about 1 ms), a
  // new subscriber's among them, whose notice then waits with the
  // descriptor quiet. Asked after a turn that filled its batch, once a batch
  // of frames has gone out, and at least once a millisecond before a sleep:
  // a subscriber taken in so gets its skeleton after at most one batch of
  // frames, or a millisecond's (docs/RELIABILITY.md).
  if (!input_drained || frames_out - frames_at_pub_check >= kInputBatch ||
      now - pub_checked >= std::chrono::milliseconds(1))
    ask_output();
  // The input: on_input() stopped at a full batch, with more to read.
  if (!input_drained) items[0].revents = ZMQ_POLLIN;
  if (items[0].revents != 0 || items[1].revents != 0) return;
  // The input's last receive found it empty and took in its commands, so its
  // descriptor wakes this poll for the next message.
  std::array<pollfd, 2> fds = {{{sub_fd, POLLIN, 0}, {pub_fd, POLLIN, 0}}};
  if (::poll(fds.data(), fds.size(), static_cast<int>(timeout.count())) <= 0)
    return;  // timed out, or a signal: run() looks at `stop`
  // A signal on the input is taken for a message: on_input()'s first receive
  // takes in the commands and finds out (nothing to read costs that call).
  if (fds[0].revents != 0) items[0].revents = ZMQ_POLLIN;
  if (fds[1].revents != 0) ask_output();
}

void Daemon::Impl::run(const volatile std::sig_atomic_t& stop,
                       const volatile std::sig_atomic_t* reload_gen) {
  std::sig_atomic_t seen_gen = reload_gen ? *reload_gen : 0;
  std::array<zmq::pollitem_t, 5> items = {{{sub.handle(), 0, ZMQ_POLLIN, 0},
                                           {pub.handle(), 0, ZMQ_POLLIN, 0},
                                           {control.handle(), 0, ZMQ_POLLIN, 0},
                                           {monitor.handle(), 0, ZMQ_POLLIN, 0},
                                           {zap.handle(), 0, ZMQ_POLLIN, 0}}};
  // While frames keep coming, the poll waits on the input and the output
  // only, and the control, monitor and ZAP sockets get their turn once every
  // kSideSocketsEvery. zmq::poll asks every socket it is given for its
  // events before it sleeps and again after it wakes, two system calls each
  // (libzmq's mailbox check and its fork check; one with restyled's
  // getpid(), daemon/pid_cache.cpp), and the bare forwarder made
  // to poll three silent sockets more took about 35 us longer at p50 at
  // 20 Hz (docs/BENCHMARKS.md, stop 15); the two-socket wait is poll_busy(),
  // which needs fewer still. A poll that finds no input, or one that is due,
  // takes all five with zmq::poll and the usual timeout: an idle daemon
  // answers control at once, a busy one within kSideSocketsEvery and the
  // rest of one turn (a batch of up to 256 input messages).
  Clock::time_point now = Clock::now();
  Clock::time_point side_polled = now;
  bool input_flowing = false;
  sub_fd = sub.get(zmq::sockopt::fd);
  pub_fd = pub.get(zmq::sockopt::fd);
  while (!stop) {
    try {
      const auto since_side = now - side_polled;
      if (!input_flowing || since_side >= kSideSocketsEvery) {
        zmq::poll(items.data(), items.size(), kPollTimeout);
        side_polled = Clock::now();  // after a wait of up to kPollTimeout
        // Its events were asked: nothing to read, or what is there is taken
        // in (and the descriptor's signal with it) and on_input() reads it.
        input_drained = !(items[0].revents & ZMQ_POLLIN);
      } else {
        for (std::size_t i = 2; i < items.size(); ++i) items[i].revents = 0;  // not polled
        poll_busy(items.data(),
                  std::chrono::ceil<std::chrono::milliseconds>(kSideSocketsEvery - since_side),
                  now);
      }
      input_flowing = (items[0].revents & ZMQ_POLLIN) != 0;
      // Subscriptions before input. The poll has just let libzmq take in any
      // new subscriber whose notice woke it (its subscription is already
      // applied): answered first, it has its skeleton before the next frame
      // goes out (docs/RELIABILITY.md, consumer reconnect).
      if (items[1].revents & ZMQ_POLLIN) on_subscription();
      if (items[0].revents & ZMQ_POLLIN) on_input();
      if (items[2].revents & ZMQ_POLLIN) on_control();
      if (items[3].revents & ZMQ_POLLIN) on_monitor();
      if (items[4].revents & ZMQ_POLLIN) on_zap();
    } catch (const zmq::error_t& e) {
      if (e.num() == EINTR) continue;  // a signal: the loop re-checks `stop`
      if (e.num() == ETERM) return;
      spdlog::error("socket error: {}", e.what());
    }
    now = Clock::now();
    announce_due(now);
    forget_idle(now);
    if (!disconnects.empty()) reconnect_dropped(now);
    if (reload_gen && *reload_gen != seen_gen) {
      seen_gen = *reload_gen;
      spdlog::info("SIGHUP: reloading {}", model->path);
      reload(model->path);
    }
  }
  // Finish the frames already in hand (bounded), then leave. Frames that
  // reached the input connections but that libzmq's I/O thread has not
  // queued yet count too: the queue can be empty for a moment between two
  // reads of the connection, so draining goes on until the inputs have been
  // quiet for 150 ms (tests/daemon/integration_test.cpp, SIGTERM). A burst
  // that filled the TCP window while restyled was stopped can stall for about
  // 50 ms halfway (seen in 2 of 40 runs; a 20 ms wait lost half the burst in
  // 3-4 runs of 100), then comes in whole.
  try {
    using std::chrono::milliseconds;
    const auto deadline = Clock::now() + milliseconds(700);
    zmq::pollitem_t input{sub.handle(), 0, ZMQ_POLLIN, 0};
    for (auto left = milliseconds(700); left > milliseconds(0);
         left = std::chrono::duration_cast<milliseconds>(deadline - Clock::now())) {
      int ready = 0;
      try {
        ready = zmq::poll(&input, 1, std::min(left, milliseconds(150)));
      } catch (const zmq::error_t& e) {
        if (e.num() == EINTR) continue;  // another signal: keep draining
        throw;
      }
      if (ready <= 0) break;
      on_input();
    }
  } catch (const zmq::error_t& e) {
    spdlog::warn("while draining the inputs: {}", e.what());
  }
  spdlog::info("restyled: stopping after {} frames in, {} out", frames_in, frames_out);
}

Daemon::Daemon(DaemonConfig config) : impl_(std::make_unique<Impl>(std::move(config))) {}
Daemon::~Daemon() = default;
void Daemon::run(const volatile std::sig_atomic_t& stop,
                 const volatile std::sig_atomic_t* reload_generation) {
  impl_->run(stop, reload_generation);
}
const std::string& Daemon::pub_endpoint() const { return impl_->pub_endpoint; }
const std::string& Daemon::control_endpoint() const { return impl_->control_endpoint; }

void Daemon::handle_input(std::string_view topic, std::string_view payload) {
  Impl::Input& m = impl_->inputs[0];
  m.topic.rebuild(topic.data(), topic.size());
  m.payload.rebuild(payload.data(), payload.size());
  m.received(2);
  impl_->turn_clock = Clock::now();
  impl_->on_message(m);
  impl_->send_queued();  // a call publishes its output, as before
}

std::string Daemon::handle_control(std::string_view request) {
  const zmq::message_t msg(request.data(), request.size());
  return impl_->answer(msg);
}

}  // namespace restyle::daemon
