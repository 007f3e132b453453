// SPDX-License-Identifier: MIT
#pragma once

#include <atomic>
#include <csignal>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "restyle/replay/curve_client.hpp"

namespace restyle::replay {

enum class RecordFormat : std::uint8_t {
  kBvh,     // the skeleton from the stream, the stream's frame time, one row per frame
  kNative,  // every message byte for byte (io/recording.hpp)
};

struct RecordOptions {
  std::string sub_endpoint;  // connected (SUB)
  CurveClient curve;         // for a restyled started with --output-curve-*
  // A file when one subject is recorded; a folder (created when missing, one
  // SUBJECT.bvh or SUBJECT.rsrec per subject) when it is an existing folder,
  // ends in '/', or several --subject names are given. A file records the one
  // subject named, or the first to appear; others are reported, not recorded.
  std::string output;
  std::vector<std::string> subjects;  // empty: every subject that appears
  RecordFormat format = RecordFormat::kBvh;
  std::uint64_t max_frames = 0;  // per subject, 0 = no limit
  double duration_s = 0;         // from the start of run(), 0 = no limit
  // Messages libzmq may queue for us before it drops (a lossy sender such as
  // restyled) or blocks (restyle-replay play): a cushion for the file writes.
  int receive_hwm = 100000;
  // A take is never written over another: when its file exists, it takes
  // NAME-2.EXT (or -3, ...), said when the subject appears and in the
  // summary. True: it replaces the file.
  bool overwrite = false;
  // An end of stream does not stop recording: a subject's frames after it
  // (its source started again) are its next take, NAME-take2. Recording
  // stops at --frames, --duration or a signal.
  bool through_end = false;
  // How a file being recorded is made durable, once a second, on a thread of
  // the recorder's own (replay/syncer.hpp): 0 or the errno of the failure.
  // Empty: fdatasync. Tests stand in a slow or failing disk.
  std::function<int(int fd)> sync_file;
};

// Why a frame was not recorded: an index into RecordSubjectSummary::left_out.
enum NotRecorded : int {
  kBeforeSkeleton,  // no skeleton known yet
  kUnreadable,      // its bytes are not a Frame
  kOutOfOrder,      // a BVH: its number not after the last recorded frame's
  kOtherLayout,     // a BVH: a skeleton id or channel count not the take's
  kNotFinite,       // a BVH: a NaN or infinite value
  kAfterEnd,        // after the subject's end of stream
  kAfterLimit,      // after its --frames limit
  kFileFailed,      // its file could not be written
  kNotRecordedReasons
};
// "5 before the skeleton, 2 out of order": the reasons with a count, or "".
std::string not_recorded_reasons(const std::uint64_t (&left_out)[kNotRecordedReasons]);

struct RecordSubjectSummary {
  std::string subject;
  std::string path;          // written file, "" when nothing was written
  std::uint64_t frames = 0;  // frames received and recorded
  std::uint64_t rows = 0;    // BVH rows written (frames + held frames)
  double frame_time_s = 0;   // BVH frame time written
  std::uint64_t first_frame_number = 0, last_frame_number = 0;
  std::uint64_t gaps = 0;      // jumps in frame_number
  std::uint64_t missing = 0;   // frame numbers missing in those jumps
  std::uint64_t held = 0;      // BVH rows filled by holding the previous frame, for gaps
  std::uint64_t held_bad = 0;  // ... for frames that came but a BVH cannot hold (a NaN)
  std::uint64_t ignored = 0;   // frames not recorded, the sum of `left_out`
  // Why, one count a reason (NotRecorded): ignored is their sum.
  std::uint64_t left_out[kNotRecordedReasons] = {};
  bool eos = false;
  std::string styles;  // "elderly from frame 0, active from frame 121" (daemon output)
  std::string note;    // anything else worth a word (a skeleton change)
};

struct RecordSummary {
  std::vector<RecordSubjectSummary> subjects;
  std::vector<std::string> not_recorded;  // subjects seen but not recorded (-o is one file)
  // "end of stream", "--frames", "--duration", "a signal", "the refusal of
  // this client's CURVE key" (libzmq does not try a refused key again)
  std::string stopped_by;
  double elapsed_s = 0;
};

// One line per subject plus how it ended; ends in '\n'.
std::string format_summary(const RecordSummary& summary);

// Records a stream (docs/PROTOCOL.md) into one file per subject. Frames count
// once the subject's skeleton is known; a gap in frame numbers is reported,
// and in a BVH filled by repeating the last frame received (a BVH has no
// gaps). A file takes its name only when recording stops, complete. Until
// then each subject's stream goes to disk as it comes, as a native recording
// in NAME.partial-XXXXXX (--format native: NAME.rsrec's; a BVH's journal:
// NAME.bvh.rsrec's, removed once the BVH is written), flushed every turn of
// the loop and synced every second from a thread of its own, so that a slow
// disk holds up no frame: a recorder that is killed, loses power
// or fills its disk leaves it, and `restyle-replay repair` makes the
// recording or the BVH from it. Its path is told through set_status().
class Recorder {
 public:
  // Checks the options (UsageError), makes the output folder and proves it
  // can be written (io::FileError naming it), connects the socket.
  explicit Recorder(RecordOptions options);
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  // Records until every recorded subject has ended its stream (the subjects
  // named, or every one seen), each has max_frames, duration_s has passed,
  // the daemon refuses this client's CURVE key, or `stop` becomes non-zero
  // (checked every 100 ms); then writes the files.
  // Throws io::FileError when a file cannot be written (the other subjects'
  // files are written; a partial file holding frames stays, named in the
  // error) or nothing was recorded (nothing is left behind then).
  RecordSummary run(const volatile std::sig_atomic_t& stop);

  // After run() threw because a file could not be written while others
  // were: the summary of what was (its failed takes without a path); empty
  // otherwise.
  const RecordSummary& written_summary() const;

  // Subjects whose skeleton has arrived; readable from any thread (a test's
  // slow-joiner handshake).
  int subjects_ready() const;
  // Frames recorded so far, every subject; readable from any thread.
  std::uint64_t frames_recorded() const;

  // Called from run()'s thread with a line worth telling a user: "connected
  // to tcp://127.0.0.1:5570" when the connection is up, a reconnect.
  void set_status(std::function<void(const std::string&)> status);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace restyle::replay
