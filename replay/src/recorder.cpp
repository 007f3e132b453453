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
#include <optional>
#include <unordered_map>
#include <zmq.hpp>

#include "restyle/io/bvh.hpp"
#include "restyle/io/errors.hpp"
#include "restyle/io/recording.hpp"
#include "restyle/io/stream.hpp"
#include "restyle/replay/player.hpp"
#include "restyle/replay/syncer.hpp"
#include "take.hpp"

namespace restyle::replay {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
constexpr auto kPollTimeout = std::chrono::milliseconds(100);
constexpr int kBatch = 1024;  // messages handled between two looks at the stop conditions
// A round of syncs that has run this long is said (check_syncs()).
constexpr auto kSlowSync = std::chrono::seconds(2);
// Takes a subject's restarts may make (each is written when the next one
// begins, so only the last holds files open); past it a restart's frames are
// left out, as before.
constexpr int kMaxTakes = 100;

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
  explicit Track(Take t) : take(std::move(t)) {}
  Take take;
  std::string path;
  std::string name_to_take;  // `path`, or the free name it takes when `path` exists
  // The native file (--format native), or the journal of a BVH take: the
  // stream as a native recording, removed once the BVH is written, kept for
  // `repair` if the recorder dies first. Written as the records come from
  // the first frame on (the records before it wait in `pending`), so a take
  // cut short by a crash keeps what reached the disk.
  std::vector<io::RecordedMessage> pending;
  std::unique_ptr<io::RecordingWriter> writer;
  std::exception_ptr write_error;  // the file failed; nothing more goes into it
  // The BVH itself cannot be made (a skeleton it cannot hold): the subject
  // stops.
  std::exception_ptr bvh_error;
  bool told_spool = false;  // the rows' spool failed and that was said
  // Takes of this subject before this one (its source restarted: a BVH
  // starts a new take, NAME-take2.bvh and on); `superseded` once a later
  // take has begun, which is the subject's from then on.
  int take_number = 1;
  // The name the subject's first take is written as: later takes are named
  // from it (one-2.bvh, then one-2-take2.bvh).
  std::string first_name;
  bool superseded = false;
  // A superseded take is written at once (it gets no more frames), its
  // journal and descriptors let go: `closed`, and why it failed if it did.
  bool closed = false;
  std::exception_ptr close_error;
  // The writer's file in `syncer`; -1 when it is synced on the receive
  // thread (no descriptor could be made for the syncer).
  int sync_handle = -1;
};

}  // namespace

struct Recorder::Impl {
  explicit Impl(RecordOptions o);
  void on_message(const zmq::message_t& topic, const zmq::message_t& payload);
  Track* track_for(std::string_view subject);
  Track* next_take(Track& t, const v1::Frame& f);
  bool path_taken(const std::string& path) const;
  bool name_track(Track& t, std::string wanted) const;
  void finish_bvh(Track& t, io::Existing existing);
  void on_skeleton(Track& t, const zmq::message_t& payload);
  void on_frame(Track& t, const zmq::message_t& payload);
  void on_eos(Track& t, const zmq::message_t& payload);
  void on_monitor();
  bool finished(std::string* why) const;
  void write(RecordSummary& sum);
  void open_writer(Track& t);
  void native_record(Track& t, io::RecordKind kind, std::string_view payload);
  void flush_files(bool sync);
  void check_syncs();
  void stop_syncing();
  void failed(Track& t, const std::exception_ptr& error);
  bool stopped(const Track& t) const;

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
  // Makes the writers' files durable once a second, off this thread.
  Syncer::SyncFn sync_file;
  std::unique_ptr<Syncer> syncer;
  std::optional<Clock::time_point> told_slow_sync;  // when a slow sync was last said
  // The summary of a recording whose write failed for some file but not all.
  RecordSummary written_summary;
  v1::SkeletonUpdate update_msg;
  v1::Frame frame_msg;
  v1::EndOfStream eos_msg;
};

Recorder::Impl::Impl(RecordOptions o) : options(std::move(o)) {
  if (options.sub_endpoint.empty()) throw UsageError("no endpoint to record from (--sub)");
  if (const std::string p = io::endpoint_problem(options.sub_endpoint); !p.empty())
    throw UsageError("--sub " + options.sub_endpoint + ": " + p);
  if (options.output.empty()) throw UsageError("no output given (-o)");
  for (const std::string& s : options.subjects)
    if (!io::valid_subject(s))
      throw UsageError("--subject '" + s +
                       "' is not a subject name (1 to 64 bytes of UTF-8, no '/' or NUL)");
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
    io::check_output_file(options.output);  // before the take, not at its end
  }
  try {
    probe_writable(folder);
  } catch (...) {
    if (created_folder) fs::remove(folder, ec);
    throw;
  }

  sync_file = options.sync_file ? options.sync_file : Syncer::fdatasync_file;
  syncer = std::make_unique<Syncer>(std::chrono::seconds(1), sync_file);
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
    if (t->take.name == subject && !t->superseded) return t.get();
  if (!options.subjects.empty() && std::find(options.subjects.begin(), options.subjects.end(),
                                             subject) == options.subjects.end())
    return nullptr;  // a longer name sharing a subscribed prefix
  auto t = std::make_unique<Track>(Take(std::string(subject), options.format, options.max_frames));
  const char* ext = options.format == RecordFormat::kBvh ? ".bvh" : ".rsrec";
  // In a folder, another subject's later take may have this name already
  // ("ivy-take2.bvh" for a subject ivy-take2).
  if (name_track(*t, folder_mode ? folder + "/" + t->take.name + ext : options.output) && status)
    status(t->path + " exists and is kept: " + t->take.name + "'s take will be written as " +
           t->name_to_take + "; --overwrite replaces it");
  tracks.push_back(std::move(t));
  return tracks.back().get();
}

// The subject's source restarted (Take::restarts): its take so far is kept as
// it is, and the frames from `f` on go into a new one beside it, NAME-take2
// (and on), with the skeleton last announced. nullptr past kMaxTakes.
Track* Recorder::Impl::next_take(Track& old, const v1::Frame& f) {
  const Take& was = old.take;
  if (old.take_number >= kMaxTakes) {
    if (old.take_number == kMaxTakes && status)
      status(was.name + "'s source restarted again: after " + std::to_string(kMaxTakes) +
             " takes its frames are no longer recorded when it restarts");
    old.take_number = kMaxTakes + 1;  // said once
    return nullptr;
  }
  // --frames counts the subject's frames, whatever its takes.
  const std::uint64_t left = was.max_frames > 0 ? was.max_frames - was.sum.frames : 0;
  auto t = std::make_unique<Track>(Take(was.name, options.format, left));
  t->take_number = old.take_number + 1;
  t->first_name = old.first_name.empty() ? old.name_to_take : old.first_name;
  const std::string& first = t->first_name;
  const std::string suffix = "-take" + std::to_string(t->take_number);
  const size_t dot = first.rfind('.');
  const size_t slash = first.rfind('/');
  t->path = dot != std::string::npos && (slash == std::string::npos || dot > slash)
                ? first.substr(0, dot) + suffix + first.substr(dot)
                : first + suffix;
  // A subject may be named so too ("ivy-take2"): each take a path of its own.
  const std::string wanted = t->path;
  const bool exists = name_track(*t, wanted);
  v1::SkeletonUpdate update;
  if (update.ParseFromString(was.last_update) && t->take.skeleton(update, was.last_update))
    native_record(*t, io::RecordKind::kSkeleton, was.last_update);
  if (was.skeleton_noted_at == was.sum.frames) {
    // The skeleton changed with the restart, after the old take's last frame:
    // it is the new take's, which holds it, not a change within the old one.
    old.take.sum.note.clear();
    t->take.sum.note = "its skeleton is not the take before's";
  }
  const std::string last = std::to_string(was.sum.last_frame_number);
  const std::string next = std::to_string(f.frame_number());
  old.take.sum.note += std::string(old.take.sum.note.empty() ? "" : "; ") +
                       (was.eos ? "its stream ended after frame " + last + " and began again"
                                : "its source restarted after frame " + last) +
                       ": the frames from " + next + " on are the next take";
  if (status)
    status(was.name +
           (was.eos ? "'s stream began again after its end of stream (frame " + next + ")"
                    : "'s source restarted (frame " + next + " came after frame " + last +
                          ", later in time)") +
           ": its take so far is kept, and a new take begins in " + t->name_to_take +
           (exists              ? " (" + t->path + " exists and is kept)"
            : t->path != wanted ? " (" + wanted + " is another subject's)"
                                : ""));
  old.superseded = true;
  if (chosen == &old) chosen = t.get();
  tracks.push_back(std::move(t));
  // The old take gets no more frames: its BVH is written now, so that it is
  // whole on disk at once and a source that keeps restarting does not hold
  // a journal, its sync and a spool open for every take.
  if (old.sync_handle >= 0 && syncer) {
    syncer->remove(old.sync_handle);
    old.sync_handle = -1;
  }
  old.take.sum.styles = old.take.any_style ? old.take.style_list : "";
  try {
    const io::Existing existing = options.overwrite ? io::Existing::kReplace : io::Existing::kKeep;
    if (options.format == RecordFormat::kBvh) {
      finish_bvh(old, existing);
    } else {
      if (old.write_error) std::rethrow_exception(old.write_error);
      if (!old.writer) throw io::FileError(old.path, 0, "cannot write: the take holds no frame");
      old.take.sum.path = old.writer->finish(wall_us(), existing);
      old.writer.reset();  // nothing more to flush or sync
      old.take.sum.frame_time_s = old.take.frame_time();
    }
    if (status) status(was.name + "'s take so far is written: " + old.take.sum.path);
  } catch (const io::FileError& e) {
    old.close_error = std::current_exception();
    if (status) status(e.what());
  }
  old.closed = true;
  return tracks.back().get();
}

// Whether another take (of any subject) writes `path`.
bool Recorder::Impl::path_taken(const std::string& path) const {
  for (const auto& t : tracks)
    if (t->path == path || t->name_to_take == path) return true;
  return false;
}

// Gives `t` the path `wanted`, or its first numbered name no other take has,
// and the name it will most likely be written as (another writer may take it
// first): true when that differs because a file has its name.
bool Recorder::Impl::name_track(Track& t, std::string wanted) const {
  t.path = wanted;
  // One file (-o FILE) is every subject's path until one is chosen.
  for (int n = 2; folder_mode && path_taken(t.path); ++n) t.path = io::numbered_path(wanted, n);
  t.name_to_take = t.path;
  t.take.bvh_path = t.path;
  std::error_code ec;
  if (options.overwrite || !fs::exists(t.path, ec)) return false;
  for (int n = 2; fs::exists(t.name_to_take, ec); ++n)
    t.name_to_take = io::numbered_path(t.path, n);
  return true;
}

void Recorder::Impl::on_skeleton(Track& t, const zmq::message_t& payload) {
  if (!update_msg.ParseFromArray(payload.data(), static_cast<int>(payload.size()))) return;
  const std::string_view raw(static_cast<const char*>(payload.data()), payload.size());
  const bool had = t.take.has_skeleton;
  const bool record = t.take.skeleton(update_msg, raw);
  if (!had && t.take.has_skeleton) ready.fetch_add(1);
  if (record) native_record(t, io::RecordKind::kSkeleton, raw);
}

void Recorder::Impl::on_frame(Track& subject, const zmq::message_t& payload) {
  if (!folder_mode && chosen && chosen != &subject) {
    if (std::find(not_recorded.begin(), not_recorded.end(), subject.take.name) ==
        not_recorded.end())
      not_recorded.push_back(subject.take.name);
    return;
  }
  const bool parsed = frame_msg.ParseFromArray(payload.data(), static_cast<int>(payload.size()));
  // After its end of stream too: a source stopped and started again.
  if (parsed && options.through_end && subject.take.eos && subject.take.sum.frames == 0) {
    // An end of stream before any frame (a skeleton and an end): the take
    // it ended is still to come.
    subject.take.eos = false;
    subject.take.sum.eos = false;
  }
  Track* next = nullptr;
  if (parsed && subject.take.has_skeleton && !subject.take.full && !stopped(subject) &&
      subject.take.sum.frames > 0 &&
      (subject.take.restarts(frame_msg) || (options.through_end && subject.take.eos)))
    next = next_take(subject, frame_msg);
  Track& t = next ? *next : subject;
  if (!t.take.open() || !parsed) {
    t.take.leave_out(!t.take.has_skeleton ? kBeforeSkeleton
                     : !parsed            ? kUnreadable
                     : t.take.full        ? kAfterLimit
                                          : kAfterEnd);
    return;
  }
  // A native file must open before its frame counts; a BVH's journal opens
  // for the first frame the BVH holds, and failing costs only the journal.
  const bool native = options.format == RecordFormat::kNative;
  if (native && !t.writer && !t.write_error) open_writer(t);
  if (stopped(t)) {
    t.take.leave_out(kFileFailed);
    if (!folder_mode) chosen = &t;  // the one file failed: recording stops
    return;
  }
  try {
    if (!t.take.frame(frame_msg)) return;
  } catch (const io::FileError&) {
    t.bvh_error = std::current_exception();
    failed(t, t.bvh_error);
    t.take.leave_out(kFileFailed);
    if (!folder_mode) chosen = &t;
    return;
  }
  if (!native && !t.writer && !t.write_error) open_writer(t);
  if (!native && !t.told_spool && t.take.bvh->spool_error() != 0) {
    t.told_spool = true;
    if (status)
      status("cannot write " + t.take.name + "'s BVH rows into " + folder +
             " as they come: " + std::strerror(t.take.bvh->spool_error()) +
             "; they are held in memory until recording stops");
  }
  native_record(t, io::RecordKind::kFrame,
                std::string_view(static_cast<const char*>(payload.data()), payload.size()));
  if (!folder_mode) chosen = &t;
  recorded.fetch_add(1, std::memory_order_relaxed);
}

void Recorder::Impl::on_eos(Track& t, const zmq::message_t& payload) {
  if (!eos_msg.ParseFromArray(payload.data(), static_cast<int>(payload.size()))) return;
  if (t.take.end_of_stream())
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
    if (t->superseded) continue;  // the subject's later take is the one that counts
    const Take& k = t->take;
    const bool named = std::find(options.subjects.begin(), options.subjects.end(), k.name) !=
                       options.subjects.end();
    if (!named && k.sum.frames == 0 && !stopped(*t)) continue;
    if (!folder_mode && chosen && chosen != t.get()) continue;
    if (!(k.eos && !options.through_end) && !k.full && !stopped(*t)) return false;
    any = true;
    any_eos |= k.eos;
    any_full |= k.full;
    any_failed |= stopped(*t) && !k.eos && !k.full;
  }
  for (const std::string& s : options.subjects)
    if (std::none_of(tracks.begin(), tracks.end(),
                     [&](const auto& t) { return t->take.name == s; }))
      return false;
  if (!any) return false;
  *why = any_eos && any_full ? "end of stream and --frames"
         : any_eos           ? "end of stream"
         : any_full          ? "--frames"
                             : "a file that could not be written";
  if (any_failed && (any_eos || any_full)) *why += " (and a file that could not be written)";
  return true;
}

bool Recorder::Impl::stopped(const Track& t) const {
  // A BVH's rows are spooled apart from its journal: the journal failing
  // costs the crash safety only.
  return options.format == RecordFormat::kNative ? t.write_error != nullptr
                                                 : t.bvh_error != nullptr;
}

void Recorder::Impl::open_writer(Track& t) {
  const bool bvh = options.format == RecordFormat::kBvh;
  try {
    t.writer = std::make_unique<io::RecordingWriter>(bvh ? t.path + ".rsrec" : t.path, t.take.name);
    for (const io::RecordedMessage& m : t.pending)
      t.writer->append(m.kind, m.received_us, m.payload);
    t.pending.clear();
    if (syncer) t.sync_handle = syncer->add(t.writer->duplicate_fd());
    const std::string& partial = t.writer->partial_path();
    if (status)
      status(bvh ? "recording " + t.take.name + " into " + t.name_to_take +
                       " when the recording closes; until then its frames are in " + partial +
                       " (after a crash: restyle-replay repair " + partial + " -o " +
                       t.name_to_take + ")"
                 : "recording " + t.take.name + " into " + partial + " (named " + t.name_to_take +
                       " when the recording closes)");
  } catch (const io::FileError&) {
    t.writer.reset();
    t.write_error = std::current_exception();
    failed(t, t.write_error);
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
      t->writer->flush(false);
      // A file the syncer could not take is synced here, the same way.
      if (sync && t->sync_handle < 0) t->writer->sync_with(sync_file);
    } catch (const io::FileError&) {
      t->write_error = std::current_exception();
      failed(*t, t->write_error);
      if (syncer) syncer->remove(t->sync_handle);
    }
  }
  check_syncs();
}

// A sync that failed on the syncer's thread is this thread's to tell, as a
// failed write is.
void Recorder::Impl::check_syncs() {
  if (!syncer) return;
  // A disk that takes seconds to sync, or a share that stalls, is said (once
  // every 10 s while it lasts): the frames are still taken, but a power cut
  // would now lose more than the last second.
  const auto waited = syncer->round_under_way();
  if (waited >= kSlowSync && status) {
    const Clock::time_point now = Clock::now();
    if (!told_slow_sync || now - *told_slow_sync >= std::chrono::seconds(10)) {
      told_slow_sync = now;
      char line[256];
      std::snprintf(line, sizeof line,
                    "the disk has taken %.1f s so far to make the takes durable (a sync of each "
                    "file once a second): it is slow or stalled; frames are still recorded, and "
                    "reach it later",
                    std::chrono::duration<double>(waited).count());
      status(line);
    }
  }
  for (auto& t : tracks) {
    if (t->sync_handle < 0 || !t->writer || t->write_error) continue;
    if (const int err = syncer->error(t->sync_handle)) {
      syncer->remove(t->sync_handle);
      t->write_error = std::make_exception_ptr(t->writer->sync_failed(err));
      failed(*t, t->write_error);
    }
  }
}

// Before the files are finished here: the syncer stopped (after the sync
// under way), every failure it saw told, and its descriptors closed.
void Recorder::Impl::stop_syncing() {
  if (!syncer) return;
  syncer->stop();
  check_syncs();
  syncer.reset();
  for (auto& t : tracks) t->sync_handle = -1;
}

// A file that cannot be written: said at once, the other subjects go on.
void Recorder::Impl::failed(Track& t, const std::exception_ptr& error) {
  if (!status) return;
  try {
    std::rethrow_exception(error);
  } catch (const io::FileError& e) {
    status(std::string(e.what()) +
           (stopped(t) ? "; recording " + t.take.name + " stops"
                       : "; the BVH of " + t.take.name +
                             " is still written when recording stops, but a crash before "
                             "then would lose it"));
  }
}

// A BVH take's file, written, and its journal let go; throws io::FileError
// (the journal kept, and named, when it holds the take).
void Recorder::Impl::finish_bvh(Track& t, io::Existing existing) {
  Take& k = t.take;
  if (t.bvh_error) std::rethrow_exception(t.bvh_error);
  try {
    k.sum.path = k.write_bvh(existing);
  } catch (const io::FileError& e) {
    // The journal keeps the take for repair, once what it holds is on
    // disk; without one the BVH's error is all there is to say.
    if (!t.writer || t.write_error) throw;
    try {
      t.writer->flush(true);
    } catch (const io::FileError&) {
      throw e;
    }
    throw io::FileError(t.path, 0,
                        e.reason() + "; its frames are in " + t.writer->partial_path() +
                            " (restyle-replay repair " + t.writer->partial_path() + " -o " +
                            t.name_to_take + " writes the BVH)");
  }
  if (t.writer) {
    t.writer->discard();
    t.writer.reset();  // nothing more to flush or sync
  }
  k.sum.rows = k.rows();
  k.sum.frame_time_s = k.frame_time();
}

void Recorder::Impl::write(RecordSummary& sum) {
  stop_syncing();
  const io::Existing existing = options.overwrite ? io::Existing::kReplace : io::Existing::kKeep;
  std::exception_ptr first_error;  // the first file that could not be written
  std::uint64_t written = 0;
  for (auto& tp : tracks) {
    Track& t = *tp;
    Take& k = t.take;
    k.sum.styles = k.any_style ? k.style_list : "";
    if (k.sum.frames == 0 && stopped(t)) {
      // Its file could not be made: that is what is reported.
      if (!first_error) first_error = t.bvh_error ? t.bvh_error : t.write_error;
      sum.subjects.push_back(k.sum);
      continue;
    }
    if (k.sum.frames == 0) {
      // Named subjects are listed ("no frames"); others were only announced.
      if (std::find(options.subjects.begin(), options.subjects.end(), k.name) !=
          options.subjects.end())
        sum.subjects.push_back(k.sum);
      continue;
    }
    try {
      if (options.format == RecordFormat::kBvh) {
        if (t.closed) {
          // Written when a later take began (next_take).
          if (t.close_error) std::rethrow_exception(t.close_error);
        } else {
          finish_bvh(t, existing);
        }
      } else if (t.closed) {
        if (t.close_error) std::rethrow_exception(t.close_error);
      } else {
        if (t.write_error) std::rethrow_exception(t.write_error);
        k.sum.path = t.writer->finish(wall_us(), existing);
        k.sum.frame_time_s = k.frame_time();
      }
      ++written;
    } catch (const io::FileError&) {
      // The other subjects' files are still written; this one is reported.
      if (!first_error) first_error = std::current_exception();
    }
    sum.subjects.push_back(k.sum);
  }
  // A subject's takes together, in the order the subjects appeared (a
  // later take is made after other subjects' tracks).
  std::unordered_map<std::string, std::size_t> appeared;
  for (const auto& t : tracks) appeared.emplace(t->take.name, appeared.size());
  std::stable_sort(sum.subjects.begin(), sum.subjects.end(),
                   [&](const RecordSubjectSummary& x, const RecordSubjectSummary& y) {
                     return appeared.at(x.subject) < appeared.at(y.subject);
                   });
  std::error_code ec;
  if (first_error) {
    if (created_folder && written == 0) fs::remove(folder, ec);
    if (written > 0) written_summary = sum;  // what was written is still told
    std::rethrow_exception(first_error);
  }
  if (written == 0) {
    if (created_folder) fs::remove(folder, ec);
    std::string why = "nothing recorded: no frames arrived from " + options.sub_endpoint;
    if (!tracks.empty()) {
      bool skeletons = false;
      for (const auto& t : tracks) skeletons |= t->take.has_skeleton;
      why += skeletons ? " (skeletons did, frames did not)" : " (only frames without a skeleton)";
    }
    why += " before " + sum.stopped_by + " stopped recording";
    throw io::FileError(options.output, 0, why);
  }
}

Recorder::Recorder(RecordOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {}
Recorder::~Recorder() = default;

int Recorder::subjects_ready() const { return impl_->ready.load(); }
const RecordSummary& Recorder::written_summary() const { return impl_->written_summary; }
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
    // What the last turn handled goes to disk before the next wait, and is
    // made durable every second.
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

std::string not_recorded_reasons(const std::uint64_t (&left_out)[kNotRecordedReasons]) {
  static const char* const kWhy[kNotRecordedReasons] = {
      "before its skeleton",    "unreadable",
      "out of order",           "of another layout",
      "with a NaN or infinity", "after its end of stream",
      "after --frames",         "after its file failed"};
  std::string out;
  for (int i = 0; i < kNotRecordedReasons; ++i)
    if (left_out[i] > 0)
      out += (out.empty() ? "" : ", ") + std::to_string(left_out[i]) + " " + kWhy[i];
  return out;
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
    if (s.ignored)
      line += "; " + std::to_string(s.ignored) + (s.ignored == 1 ? " frame" : " frames") +
              " not recorded (" + not_recorded_reasons(s.left_out) + ")";
    if (s.held_bad)
      line += "; " + std::to_string(s.held_bad) + " BVH row" + (s.held_bad == 1 ? "" : "s") +
              " hold the frame before over for frames with a NaN or infinity";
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
