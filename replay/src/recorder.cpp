// SPDX-License-Identifier: MIT
#include "restyle/replay/recorder.hpp"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <zmq.hpp>

#include "restyle/io/bvh.hpp"
#include "restyle/io/errors.hpp"
#include "restyle/io/recording.hpp"
#include "restyle/io/stream.hpp"
#include "restyle/replay/player.hpp"

namespace restyle::replay {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
constexpr auto kPollTimeout = std::chrono::milliseconds(100);
// A jump in frame numbers larger than this is not filled in a BVH (it would
// be a new take numbered far away, not lost frames); it is still reported.
constexpr std::uint64_t kMaxHeldRows = 100000;
constexpr int kBatch = 1024;         // messages handled between two looks at the stop conditions
constexpr int kMaxStyleChanges = 8;  // listed in the summary; more are counted

std::int64_t wall_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// Proves that files can be created in `folder` (permissions, a read-only
// file system, a file where the folder should be) before anything is recorded.
void probe_writable(const std::string& folder) {
  std::string probe = folder + "/.restyle-replay-probe-XXXXXX";
  const int fd = mkstemp(probe.data());
  if (fd < 0)
    throw io::FileError(folder, 0,
                        std::string("cannot write into this folder: ") + std::strerror(errno));
  ::close(fd);
  ::unlink(probe.c_str());
}

struct Track {
  std::string name, path;
  bool has_skeleton = false;
  Skeleton skeleton;
  std::uint64_t layout = 0;
  std::string skeleton_bytes;  // the first v1::Skeleton, to notice changes
  std::string last_update;     // the last SkeletonUpdate payload recorded (native)
  double nominal_hz = 0;
  bool eos = false;
  bool full = false;
  std::uint64_t frames_before_changes = 0;
  // BVH rows, channels each.
  std::vector<float> values;
  std::uint64_t rows = 0;
  // (frame number, capture time) of every recorded frame: the frame time.
  std::vector<std::pair<std::uint64_t, std::int64_t>> times;
  // Native: the records before the first frame, then the file they go to as
  // they come (a take cut short by a crash keeps what reached the disk).
  std::vector<io::RecordedMessage> pending;
  std::unique_ptr<io::RecordingWriter> writer;
  std::exception_ptr write_error;  // the file failed; nothing more is recorded
  RecordSubjectSummary sum;
  std::string last_style;
  int style_changes = 0;
  bool any_style = false;
  std::string style_list;
};

double frame_time_of(const Track& t) {
  std::vector<double> steps;
  for (std::size_t i = 1; i < t.times.size(); ++i) {
    const auto& [n0, c0] = t.times[i - 1];
    const auto& [n1, c1] = t.times[i];
    if (n1 > n0 && c1 > c0)
      steps.push_back(static_cast<double>(c1 - c0) / static_cast<double>(n1 - n0) * 1e-6);
  }
  const double nominal = t.nominal_hz > 0 ? 1.0 / t.nominal_hz : 0;
  if (steps.empty()) return nominal > 0 ? nominal : 0.05;
  std::nth_element(steps.begin(), steps.begin() + static_cast<std::ptrdiff_t>(steps.size() / 2),
                   steps.end());
  const double measured = steps[steps.size() / 2];
  // The announced rate when the capture times agree with it (it is exact,
  // where the microsecond stamps round), else what the stamps say.
  if (nominal > 0 && std::fabs(nominal - measured) <= 0.01 * measured) return nominal;
  return measured;
}

}  // namespace

struct Recorder::Impl {
  explicit Impl(RecordOptions o);
  void on_message(const zmq::message_t& topic, const zmq::message_t& payload);
  Track* track_for(std::string_view subject);
  void on_skeleton(Track& t, const zmq::message_t& payload);
  void on_frame(Track& t, const zmq::message_t& payload);
  void on_eos(Track& t, const zmq::message_t& payload);
  void on_monitor();
  bool finished(std::string* why) const;
  void write(RecordSummary& sum);
  void open_writer(Track& t);
  void native_record(Track& t, io::RecordKind kind, std::string_view payload);
  void flush_files(bool sync);
  void failed(Track& t);

  RecordOptions options;
  bool folder_mode = false;
  std::string folder;
  bool created_folder = false;
  zmq::context_t context{1};
  zmq::socket_t sub{context, zmq::socket_type::sub};
  zmq::socket_t monitor{context, zmq::socket_type::pair};
  std::vector<std::unique_ptr<Track>> tracks;
  std::vector<std::string> not_recorded;
  // One file (-o names a file, no --subject): the subject whose frame came
  // first. Every subject is followed until then (its skeleton may come first).
  const Track* chosen = nullptr;
  std::atomic<int> ready{0};
  std::atomic<std::uint64_t> recorded{0};
  std::function<void(const std::string&)> status;
  // A disconnect is told only after a handshake succeeded. A refused CURVE
  // key stops recording: libzmq does not try that connection again.
  bool handshake_up = false, key_refused = false;
  Clock::time_point last_sync = Clock::now();
  v1::SkeletonUpdate update_msg;
  v1::Frame frame_msg;
  v1::EndOfStream eos_msg;
};

Recorder::Impl::Impl(RecordOptions o) : options(std::move(o)) {
  if (options.sub_endpoint.empty()) throw UsageError("no endpoint to record from (--sub)");
  if (options.output.empty()) throw UsageError("no output given (-o)");
  for (const std::string& s : options.subjects)
    if (!io::valid_subject(s))
      throw UsageError("--subject '" + s +
                       "' is not a subject name (1 to 64 bytes, no '/' or NUL)");
  if (!(std::isfinite(options.duration_s) && options.duration_s >= 0))
    throw UsageError("--duration must be a number of seconds >= 0");
  if (options.receive_hwm < 0) throw UsageError("the receive HWM must be >= 0");
  check_curve_client(options.curve);

  std::error_code ec;
  folder_mode = fs::is_directory(options.output, ec) || options.output.back() == '/' ||
                options.subjects.size() > 1;
  if (folder_mode) {
    folder = options.output;
    while (folder.size() > 1 && folder.back() == '/') folder.pop_back();
    if (!fs::exists(folder, ec)) {
      fs::create_directories(folder, ec);
      if (ec) throw io::FileError(folder, 0, "cannot create the output folder: " + ec.message());
      created_folder = true;
    } else if (!fs::is_directory(folder, ec)) {
      throw io::FileError(folder, 0, "exists and is not a folder");
    }
  } else {
    const fs::path parent = fs::path(options.output).parent_path();
    folder = parent.empty() ? "." : parent.string();
    if (!fs::is_directory(folder, ec))
      throw io::FileError(options.output, 0,
                          "cannot write: the folder " + folder + " does not exist");
  }
  try {
    probe_writable(folder);
  } catch (...) {
    if (created_folder) fs::remove(folder, ec);
    throw;
  }

  sub.set(zmq::sockopt::linger, 0);
  sub.set(zmq::sockopt::rcvhwm, options.receive_hwm);
  try {
    apply_curve_client(sub, options.curve);
  } catch (...) {
    if (created_folder) fs::remove(folder, ec);
    throw;
  }
  // End of stream first and skeletons last: when a skeleton arrives, the
  // other two subscriptions are already in place upstream.
  const auto subscribe = [&](std::string_view prefix) {
    if (options.subjects.empty()) {
      sub.set(zmq::sockopt::subscribe, prefix);
      return;
    }
    for (const std::string& s : options.subjects)
      sub.set(zmq::sockopt::subscribe, std::string(prefix) + s);
  };
  subscribe(io::kEosTopic);
  subscribe(io::kFrameTopic);
  subscribe(io::kSkeletonTopic);
  const std::string monitor_ep =
      "inproc://restyle-record-monitor-" + std::to_string(reinterpret_cast<std::uintptr_t>(this));
  // A signal (Ctrl-C as the recorder starts) can interrupt each of these:
  // they are made again, and the run loop then sees the stop.
  try {
    io::retrying_eintr([&] {
      if (zmq_socket_monitor(sub.handle(), monitor_ep.c_str(),
                             ZMQ_EVENT_HANDSHAKE_SUCCEEDED | ZMQ_EVENT_DISCONNECTED |
                                 ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL |
                                 ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL |
                                 ZMQ_EVENT_HANDSHAKE_FAILED_AUTH) != 0)
        throw zmq::error_t();
    });
    io::retrying_eintr([&] { monitor.connect(monitor_ep); });
  } catch (const zmq::error_t& e) {
    if (created_folder) fs::remove(folder, ec);
    throw std::runtime_error("cannot monitor the input socket: " + std::string(e.what()));
  }
  try {
    io::retrying_eintr([&] { sub.connect(options.sub_endpoint); });
  } catch (const zmq::error_t& e) {
    if (created_folder) fs::remove(folder, ec);
    throw std::runtime_error("cannot connect to " + options.sub_endpoint + ": " + e.what());
  }
}

Track* Recorder::Impl::track_for(std::string_view subject) {
  for (auto& t : tracks)
    if (t->name == subject) return t.get();
  if (!options.subjects.empty() && std::find(options.subjects.begin(), options.subjects.end(),
                                             subject) == options.subjects.end())
    return nullptr;  // a longer name sharing a subscribed prefix
  auto t = std::make_unique<Track>();
  t->name = std::string(subject);
  const char* ext = options.format == RecordFormat::kBvh ? ".bvh" : ".rsrec";
  t->path = folder_mode ? folder + "/" + t->name + ext : options.output;
  t->sum.subject = t->name;
  tracks.push_back(std::move(t));
  return tracks.back().get();
}

void Recorder::Impl::on_skeleton(Track& t, const zmq::message_t& payload) {
  if (!update_msg.ParseFromArray(payload.data(), static_cast<int>(payload.size()))) return;
  std::string bytes = update_msg.skeleton().SerializeAsString();
  if (t.has_skeleton && bytes == t.skeleton_bytes) {
    // A repeat (sources and the daemon re-announce every second).
  } else if (!t.has_skeleton) {
    try {
      t.skeleton = io::skeleton_from_proto(update_msg.skeleton());
    } catch (const io::StreamError& e) {
      t.sum.note = std::string("an invalid skeleton was ignored: ") + e.what();
      return;
    }
    t.has_skeleton = true;
    t.layout = t.skeleton.layout_id();
    t.skeleton_bytes = std::move(bytes);
    t.nominal_hz = update_msg.nominal_frame_rate_hz();
    ready.fetch_add(1);
  } else if (t.sum.note.empty()) {
    std::uint64_t layout = 0;
    try {
      layout = io::skeleton_from_proto(update_msg.skeleton()).layout_id();
    } catch (const io::StreamError&) {
    }
    t.sum.note = layout == t.layout
                     ? "the skeleton's offsets changed after frame " +
                           std::to_string(t.sum.frames) + "; the BVH keeps the first ones"
                     : "the skeleton's layout changed after frame " + std::to_string(t.sum.frames) +
                           "; the BVH holds the first layout's frames only";
  }
  if (options.format == RecordFormat::kNative && t.has_skeleton) {
    const std::string raw(static_cast<const char*>(payload.data()), payload.size());
    if (raw != t.last_update) {
      native_record(t, io::RecordKind::kSkeleton, raw);
      t.last_update = raw;
    }
  }
}

void Recorder::Impl::on_frame(Track& t, const zmq::message_t& payload) {
  RecordSubjectSummary& s = t.sum;
  if (!folder_mode && chosen && chosen != &t) {
    if (std::find(not_recorded.begin(), not_recorded.end(), t.name) == not_recorded.end())
      not_recorded.push_back(t.name);
    return;
  }
  if (t.eos || t.full || t.write_error || !t.has_skeleton ||
      !frame_msg.ParseFromArray(payload.data(), static_cast<int>(payload.size()))) {
    ++s.ignored;
    return;
  }
  const std::uint64_t number = frame_msg.frame_number();
  const bool bvh = options.format == RecordFormat::kBvh;
  if (bvh) {
    // A BVH holds one layout and increasing frames only.
    const bool layout_ok = (frame_msg.skeleton_id() == 0 || frame_msg.skeleton_id() == t.layout) &&
                           frame_msg.channels_size() == t.skeleton.channel_count();
    if (!layout_ok || (s.frames > 0 && number <= s.last_frame_number)) {
      ++s.ignored;
      return;
    }
  }
  if (s.frames > 0 && number > s.last_frame_number + 1) {
    const std::uint64_t missing = number - s.last_frame_number - 1;
    ++s.gaps;
    s.missing += missing;
    if (bvh && missing <= kMaxHeldRows) {
      const auto channels = static_cast<std::ptrdiff_t>(t.skeleton.channel_count());
      const std::vector<float> held(t.values.end() - channels, t.values.end());
      for (std::uint64_t i = 0; i < missing; ++i)
        t.values.insert(t.values.end(), held.begin(), held.end());
      s.held += missing;
      t.rows += missing;
    }
  }
  if (bvh) {
    t.values.insert(t.values.end(), frame_msg.channels().begin(), frame_msg.channels().end());
    ++t.rows;
  } else {
    if (!t.writer) open_writer(t);
    native_record(t, io::RecordKind::kFrame,
                  std::string_view(static_cast<const char*>(payload.data()), payload.size()));
    if (t.write_error) {
      ++s.ignored;
      return;
    }
  }
  t.times.emplace_back(number, frame_msg.capture_time_us());
  if (s.frames == 0) s.first_frame_number = number;
  s.last_frame_number = std::max(s.last_frame_number, number);
  // Which styles the daemon applied, from which frame on.
  if (!frame_msg.style().empty()) t.any_style = true;
  if (s.frames == 0 || frame_msg.style() != t.last_style) {
    if (t.style_changes < kMaxStyleChanges) {
      t.style_list += (t.style_list.empty() ? "" : ", ") +
                      (frame_msg.style().empty() ? std::string("no style") : frame_msg.style()) +
                      " from frame " + std::to_string(number);
    } else if (t.style_changes == kMaxStyleChanges) {
      t.style_list += ", ...";
    }
    ++t.style_changes;
    t.last_style = frame_msg.style();
  }
  ++s.frames;
  if (!folder_mode) chosen = &t;
  recorded.fetch_add(1, std::memory_order_relaxed);
  if (options.max_frames > 0 && s.frames >= options.max_frames) t.full = true;
}

void Recorder::Impl::on_eos(Track& t, const zmq::message_t& payload) {
  if (!eos_msg.ParseFromArray(payload.data(), static_cast<int>(payload.size()))) return;
  if (t.eos || t.full) return;
  if (!t.has_skeleton) return;  // the end of a take we never saw
  t.eos = true;
  t.sum.eos = true;
  if (options.format == RecordFormat::kNative && t.has_skeleton)
    native_record(t, io::RecordKind::kEndOfStream,
                  std::string_view(static_cast<const char*>(payload.data()), payload.size()));
}

void Recorder::Impl::on_message(const zmq::message_t& topic_msg, const zmq::message_t& payload) {
  const io::Topic topic = io::parse_topic(topic_msg.to_string_view());
  if (topic.kind == io::TopicKind::kUnknown) return;
  Track* t = track_for(topic.subject);
  if (!t) return;
  switch (topic.kind) {
    case io::TopicKind::kSkeleton:
      on_skeleton(*t, payload);
      break;
    case io::TopicKind::kFrame:
      on_frame(*t, payload);
      break;
    case io::TopicKind::kEos:
      on_eos(*t, payload);
      break;
    case io::TopicKind::kUnknown:
      break;
  }
}

void Recorder::Impl::on_monitor() {
  zmq::message_t event, address;
  while (monitor.recv(event, zmq::recv_flags::dontwait)) {
    if (!event.more()) continue;
    (void)monitor.recv(address, zmq::recv_flags::none);
    std::uint16_t id = 0;
    if (event.size() >= 2) std::memcpy(&id, event.data(), 2);
    std::string line;
    if (id == ZMQ_EVENT_HANDSHAKE_SUCCEEDED) {
      line = "connected to " + address.to_string();
      handshake_up = true;
    } else if (id == ZMQ_EVENT_DISCONNECTED) {
      if (handshake_up) line = address.to_string() + " went away; reconnecting";
      handshake_up = false;
    } else if (id == ZMQ_EVENT_HANDSHAKE_FAILED_AUTH) {
      line = address.to_string() + " refused this client's key, so recording stops. " +
             curve_client_hint(options.curve);
      key_refused = true;
    } else if (id == ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL ||
               id == ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL) {
      line = "the handshake with " + address.to_string() + " failed";
      if (options.curve.enabled()) line += ". " + curve_client_hint(options.curve);
    }
    if (status && !line.empty()) status(line);
  }
}

bool Recorder::Impl::finished(std::string* why) const {
  // The subjects that count: those named, or else every one that has sent a
  // frame (a daemon re-announces the skeletons of subjects that have ended, so
  // a skeleton alone does not make a subject one to wait for).
  bool any = false, any_eos = false, any_full = false, any_failed = false;
  for (const auto& t : tracks) {
    const bool named = std::find(options.subjects.begin(), options.subjects.end(), t->name) !=
                       options.subjects.end();
    if (!named && t->sum.frames == 0) continue;
    if (!folder_mode && chosen && chosen != t.get()) continue;
    if (!t->eos && !t->full && !t->write_error) return false;
    any = true;
    any_eos |= t->eos;
    any_full |= t->full;
    any_failed |= t->write_error && !t->eos && !t->full;
  }
  for (const std::string& s : options.subjects)
    if (std::none_of(tracks.begin(), tracks.end(), [&](const auto& t) { return t->name == s; }))
      return false;
  if (!any) return false;
  *why = any_eos && any_full ? "end of stream and --frames"
         : any_eos           ? "end of stream"
         : any_full          ? "--frames"
                             : "a file that could not be written";
  if (any_failed && (any_eos || any_full)) *why += " (and a file that could not be written)";
  return true;
}

void Recorder::Impl::open_writer(Track& t) {
  try {
    t.writer = std::make_unique<io::RecordingWriter>(t.path, t.name);
    for (const io::RecordedMessage& m : t.pending)
      t.writer->append(m.kind, m.received_us, m.payload);
    t.pending.clear();
    if (status)
      status("recording " + t.name + " into " + t.writer->partial_path() + " (named " + t.path +
             " when the recording closes)");
  } catch (const io::FileError&) {
    t.writer.reset();
    t.write_error = std::current_exception();
    failed(t);
  }
}

void Recorder::Impl::native_record(Track& t, io::RecordKind kind, std::string_view payload) {
  if (t.write_error) return;
  if (t.writer)
    t.writer->append(kind, wall_us(), payload);
  else
    t.pending.push_back({kind, wall_us(), std::string(payload)});
}

void Recorder::Impl::flush_files(bool sync) {
  for (auto& t : tracks) {
    if (!t->writer || t->write_error) continue;
    try {
      t->writer->flush(sync);
    } catch (const io::FileError&) {
      t->write_error = std::current_exception();
      failed(*t);
    }
  }
}

// A file that cannot be written: said at once, the other subjects go on.
void Recorder::Impl::failed(Track& t) {
  if (!status) return;
  try {
    std::rethrow_exception(t.write_error);
  } catch (const io::FileError& e) {
    status(std::string(e.what()) + "; recording " + t.name + " stops");
  }
}

void Recorder::Impl::write(RecordSummary& sum) {
  std::exception_ptr first_error;  // the first file that could not be written
  std::uint64_t written = 0;
  for (auto& tp : tracks) {
    Track& t = *tp;
    t.sum.styles = t.any_style ? t.style_list : "";
    if (t.sum.frames == 0) {
      // Named subjects are listed ("no frames"); others were only announced.
      if (std::find(options.subjects.begin(), options.subjects.end(), t.name) !=
          options.subjects.end())
        sum.subjects.push_back(t.sum);
      continue;
    }
    try {
      if (options.format == RecordFormat::kBvh) {
        Motion m;
        m.skeleton = t.skeleton;
        m.frame_time_s = frame_time_of(t);
        const int channels = t.skeleton.channel_count();
        m.values.resize(static_cast<Eigen::Index>(t.rows), channels);
        for (std::uint64_t r = 0; r < t.rows; ++r)
          for (int c = 0; c < channels; ++c)
            m.values(static_cast<Eigen::Index>(r), c) =
                t.values[r * static_cast<std::uint64_t>(channels) + static_cast<std::uint64_t>(c)];
        io::write_bvh(t.path, m);
        t.sum.rows = t.rows;
        t.sum.frame_time_s = m.frame_time_s;
      } else {
        if (t.write_error) std::rethrow_exception(t.write_error);
        t.writer->finish(wall_us());
        t.sum.frame_time_s = frame_time_of(t);
      }
      t.sum.path = t.path;
      ++written;
    } catch (const io::FileError&) {
      // The other subjects' files are still written; this one is reported.
      if (!first_error) first_error = std::current_exception();
    }
    sum.subjects.push_back(t.sum);
  }
  std::error_code ec;
  if (first_error) {
    if (created_folder && written == 0) fs::remove(folder, ec);
    std::rethrow_exception(first_error);
  }
  if (written == 0) {
    if (created_folder) fs::remove(folder, ec);
    std::string why = "nothing recorded: no frames arrived from " + options.sub_endpoint;
    if (!tracks.empty()) {
      bool skeletons = false;
      for (const auto& t : tracks) skeletons |= t->has_skeleton;
      why += skeletons ? " (skeletons did, frames did not)" : " (only frames without a skeleton)";
    }
    why += " before " + sum.stopped_by + " stopped recording";
    throw io::FileError(options.output, 0, why);
  }
}

Recorder::Recorder(RecordOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {}
Recorder::~Recorder() = default;

int Recorder::subjects_ready() const { return impl_->ready.load(); }
std::uint64_t Recorder::frames_recorded() const { return impl_->recorded.load(); }

void Recorder::set_status(std::function<void(const std::string&)> status) {
  impl_->status = std::move(status);
}

RecordSummary Recorder::run(const volatile std::sig_atomic_t& stop) {
  Impl& p = *impl_;
  RecordSummary sum;
  const Clock::time_point start = Clock::now();
  zmq::message_t topic, payload;
  std::array<zmq::pollitem_t, 2> items = {
      {{p.sub.handle(), 0, ZMQ_POLLIN, 0}, {p.monitor.handle(), 0, ZMQ_POLLIN, 0}}};
  while (true) {
    if (stop) {
      sum.stopped_by = "a signal";
      break;
    }
    if (p.key_refused) {
      sum.stopped_by = "the refusal of this client's CURVE key";
      break;
    }
    if (p.options.duration_s > 0 &&
        Clock::now() - start >= std::chrono::duration<double>(p.options.duration_s)) {
      sum.stopped_by = "--duration";
      break;
    }
    std::string why;
    if (p.finished(&why)) {
      sum.stopped_by = why;
      break;
    }
    // What arrived goes to disk every turn (at most kPollTimeout late), and
    // is made durable every second.
    const bool sync = Clock::now() - p.last_sync >= std::chrono::seconds(1);
    p.flush_files(sync);
    if (sync) p.last_sync = Clock::now();
    try {
      zmq::poll(items.data(), items.size(), kPollTimeout);
      if (items[1].revents & ZMQ_POLLIN) p.on_monitor();
      // What is waiting, in batches, then the stop conditions again: a source
      // flooding faster than we write must not keep a stop from being seen.
      for (int n = 0; n < kBatch && !stop; ++n) {
        if (io::recv_envelope(p.sub, topic, payload) <= 0) break;
        p.on_message(topic, payload);
        if (p.finished(&why)) break;
      }
    } catch (const zmq::error_t& e) {
      if (e.num() != EINTR) throw;
    }
  }
  sum.elapsed_s = std::chrono::duration<double>(Clock::now() - start).count();
  sum.not_recorded = p.not_recorded;
  p.write(sum);
  return sum;
}

std::string format_summary(const RecordSummary& sum) {
  std::string line = "recorded ";
  char b[256];
  bool first = true;
  for (const RecordSubjectSummary& s : sum.subjects) {
    line += first ? "" : ", ";
    first = false;
    if (s.path.empty()) {
      line += s.subject + " (no frames)";
      continue;
    }
    std::snprintf(b, sizeof b, "%s (%llu frames %llu..%llu at %.4g Hz -> %s", s.subject.c_str(),
                  static_cast<unsigned long long>(s.frames),
                  static_cast<unsigned long long>(s.first_frame_number),
                  static_cast<unsigned long long>(s.last_frame_number),
                  s.frame_time_s > 0 ? 1.0 / s.frame_time_s : 0.0, s.path.c_str());
    line += b;
    if (s.gaps == 0) {
      line += "; no gaps";
    } else {
      std::snprintf(b, sizeof b, "; %llu gap%s, %llu frame numbers missing",
                    static_cast<unsigned long long>(s.gaps), s.gaps == 1 ? "" : "s",
                    static_cast<unsigned long long>(s.missing));
      line += b;
      if (s.rows > 0) {
        std::snprintf(b, sizeof b, ", filled in the BVH by holding the previous frame (%llu rows)",
                      static_cast<unsigned long long>(s.held));
        line += b;
        if (s.held < s.missing) line += "; jumps over 100000 not filled";
      } else {
        line += ", kept as gaps in the recording";
      }
    }
    if (s.ignored) line += "; " + std::to_string(s.ignored) + " frames not recorded";
    if (!s.styles.empty()) line += "; styles: " + s.styles;
    if (!s.note.empty()) line += "; " + s.note;
    line += s.eos ? "; ended by end of stream)" : ")";
  }
  if (!sum.not_recorded.empty()) {
    line += "; not recorded (-o is one file):";
    for (const std::string& n : sum.not_recorded) line += " " + n;
  }
  std::snprintf(b, sizeof b, "; stopped by %s after %.1f s\n", sum.stopped_by.c_str(),
                sum.elapsed_s);
  return line + b;
}

}  // namespace restyle::replay
