// SPDX-License-Identifier: MIT
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "restyle/io/errors.hpp"
#include "restyle/io/stream.hpp"

namespace restyle::io {

// The native recording format (`.rsrec`, docs/PROTOCOL.md section 9): one
// subject's stream as it travelled, every SkeletonUpdate, Frame and
// EndOfStream payload byte for byte, in order, each with the time it was
// received, behind a magic and a version and closed by an end record. Playing
// one back sends the same payloads, so every field of every frame (capture
// times, frame numbers, timecodes, the daemon's output fields) is reproduced.

inline constexpr std::string_view kRecordingMagic{"RSTYREC\n", 8};
// The newest format version this build writes and reads; newer files are
// rejected by name. Version 1 (no checksums) is still read.
inline constexpr std::uint32_t kRecordingFormatVersion = 2;
// Bytes of a record's header: kind (1), payload length (4), received_us (8)
// and, from version 2 on, the CRC-32 (4; io/checksum.hpp).
inline constexpr std::size_t kRecordHeaderBytes = 17;
inline constexpr std::size_t kRecordHeaderBytesV1 = 13;
// Payload bytes of the end record: frame count (8), record count (8).
inline constexpr std::size_t kEndRecordPayloadBytes = 16;

enum class RecordKind : std::uint8_t {
  kSkeleton = 1,     // a v1::SkeletonUpdate payload
  kFrame = 2,        // a v1::Frame payload
  kEndOfStream = 3,  // a v1::EndOfStream payload
  kEnd = 0xff,       // the end record (not part of Recording::messages)
};

struct RecordedMessage {
  RecordKind kind = RecordKind::kFrame;
  // The recorder's wall clock when the message arrived, microseconds since the
  // Unix epoch; 0 = unknown. Informative: play paces by capture_time_us.
  std::int64_t received_us = 0;
  std::string payload;  // the protobuf message exactly as it travelled
};

struct Recording {
  std::string subject;  // 1..64 bytes, no '/' or NUL (UTF-8 for a stream's, not checked here)
  // The stream protocol version of the payloads (kStreamProtocolVersion).
  std::uint32_t protocol_version = kStreamProtocolVersion;
  std::vector<RecordedMessage> messages;  // in stream order; never kEnd
  std::int64_t closed_us = 0;             // wall clock when the recording was closed

  std::size_t frame_count() const;
};

// The bytes of a recording file, in format `version` (the current one, or 1
// for a tool or a test that needs an old file). Every payload must decode as
// its kind's message, the subject must be valid and no message may be kEnd;
// otherwise throws FileError(path_for_errors, ...) naming the first bad
// message, so that a file that could not be read back is never written.
// Allocates the file.
std::string encode_recording(const Recording& recording, const std::string& path_for_errors,
                             std::uint32_t version = kRecordingFormatVersion);

// encode_recording, then write_file_atomic: on any failure throws FileError
// and leaves neither `path` nor a temporary file behind.
void write_recording(const std::string& path, const Recording& recording);

// Parses and checks a recording file held in memory: the magic, the format
// version (a newer one is rejected by name), the subject, every record's kind
// and length, its checksum (version 2: a bit flipped anywhere is found), that
// every payload decodes as its kind's message, and the end record (present,
// last, its counts equal to what the file holds). Throws
// FileError(path_for_errors, 0, WHY) where WHY says which frame (counting from
// 1) or record and at which byte offset the file is cut off or wrong, e.g.
// "truncated inside frame 57 (counting from 1): the record at byte offset 12345
// needs 1333 bytes, 200 remain". Never reads past `bytes`. Allocates.
Recording decode_recording(std::string_view bytes, const std::string& path_for_errors);

// A record as decode_records() and salvage_records() find it, its payload a
// view into the bytes read.
struct RecordView {
  RecordKind kind;
  std::int64_t received_us;
  std::string_view payload;
};

// decode_recording() without holding the records: each one goes to `each`
// as it is read, in order, and the result has the header's fields and
// closed_us but no messages. A file that does not check still throws, after
// `each` has seen the records before the problem: a caller keeps nothing of
// them then. For a file mapped rather than read (io::MappedFile).
Recording decode_records(std::string_view bytes, const std::string& path_for_errors,
                         const std::function<void(const RecordView&)>& each);

// A recording written as it is made, for a recorder that may be killed, lose
// power or fill its disk mid-take: records go to PATH.partial-XXXXXX (a new
// file, never one left by an earlier take) as they come, each checked by its
// CRC, so that what reached the disk can be kept with salvage_recording()
// (`restyle-replay repair`). finish() adds the end record, syncs and renames
// the file to PATH. A writer destroyed unfinished leaves the partial file.
// Payloads must decode as their kind's message (the caller parsed them).
// Errors are FileError naming PATH, the partial file and the reason.
class RecordingWriter {
 public:
  RecordingWriter(std::string path, const std::string& subject,
                  std::uint32_t protocol_version = kStreamProtocolVersion);
  ~RecordingWriter();
  RecordingWriter(const RecordingWriter&) = delete;
  RecordingWriter& operator=(const RecordingWriter&) = delete;

  // Buffered; written by flush() or finish(). Not after finish().
  void append(RecordKind kind, std::int64_t received_us, std::string_view payload);
  // Writes what is buffered; `sync` also makes it durable (fdatasync).
  void flush(bool sync = false);
  // The end record, then the file takes PATH (with Existing::kKeep, when
  // PATH exists, the first free numbered_path()); returns the name taken.
  std::string finish(std::int64_t closed_us, Existing existing = Existing::kReplace);
  // Closes and removes the partial file: the take is kept elsewhere.
  void discard() noexcept;
  // The partial file opened again (close-on-exec; the caller closes it), for
  // making it durable from another thread; -1 with errno set when there is
  // no descriptor to give. An open file description of its own where
  // /proc/self/fd allows (else a dup): an error of the writeback that one
  // reports to its fsync, the other's reports too (Linux 4.13 on).
  int duplicate_fd() const;
  // Makes what was written durable through `sync` (fdatasync's stand-in: 0
  // or an errno); throws as flush(true) does.
  void sync_with(const std::function<int(int fd)>& sync);
  // What flush(true) throws when its sync fails with `err`: for a sync made
  // through duplicate_fd().
  FileError sync_failed(int err);

  const std::string& path() const { return path_; }
  const std::string& partial_path() const { return partial_; }
  // The errno of the last write, sync or rename that failed; 0 if none.
  int error() const { return error_; }
  std::uint64_t frames() const { return frames_; }
  std::uint64_t frames_on_disk() const { return frames_written_; }

 private:
  std::string path_, partial_;
  int fd_ = -1;
  std::string buffer_;
  std::uint32_t crc_ = 0;
  std::uint64_t frames_ = 0, records_ = 0, frames_written_ = 0;
  int error_ = 0;
  std::vector<std::size_t> frame_ends_;  // where the buffered frame records end
};

// What salvage_recording() could not keep: the bytes from `offset` up to
// `end`, where the next good record starts (the file's size when none does),
// and why, in decode_recording()'s words.
struct RecordingDamage {
  std::size_t offset = 0;
  std::size_t end = 0;
  std::string why;
};

struct SalvagedRecording {
  Recording recording;                  // every record that checked, in order
  std::vector<RecordingDamage> damage;  // in file order; empty = the file is whole
  bool ended = false;                   // the end record was found (closed_us is its time)
  bool stopped = false;                 // salvage_records' `stop` ended it early
  std::uint32_t format_version = 0;     // the file's (1 has no checksums)
};

// The good records of a damaged or cut-off recording, for
// `restyle-replay repair`: what a recorder that was killed, a disk that
// filled or a flipped bit left. Reads as decode_recording() does and, where
// that would throw, notes the damage and goes on. In format 2 it goes on at
// the first record past the damage that continues the checksum chain; that
// loses the damaged record and, when the damage also covers its stored
// checksum (the next record's seed), the one after it. A record whose stored
// checksum alone was hit is kept: the next record's checksum continues from
// the computed one. Past damage, records over 1 MiB are not looked for (a
// stream's frame is under 1 KB). Records of format 1, which has
// no checksums, are kept up to the first damage only. Throws FileError when
// the header (magic, version, subject) is bad: then nothing can be trusted.
// A whole file gives the same records as decode_recording() and no damage.
// Never reads past `bytes`. Allocates.
SalvagedRecording salvage_recording(std::string_view bytes, const std::string& path_for_errors);

// The header of a recording: its subject and protocol version (the
// Recording has no messages). FileError as decode_recording()'s for a bad
// header.
Recording read_recording_header(std::string_view bytes, const std::string& path_for_errors);

// salvage_recording() without holding the records: each one kept goes to
// `keep` as it is found, in file order, and the result's recording has the
// header's fields and closed_us but no messages. For a file larger than
// memory would hold twice (a take of hours): `keep` may write each record
// out and forget it. When `stop` is given and says so, it returns what it
// found so far, as if the file ended there: asked before each record, and
// every 4 KiB of a search for the records past damage (a file that went
// away under its mapping reads as zeros, which are searched a byte at a
// time).
SalvagedRecording salvage_records(std::string_view bytes, const std::string& path_for_errors,
                                  const std::function<void(const RecordView&)>& keep,
                                  const std::function<bool()>& stop = {});

// read_file(path) then decode_recording; throws FileError.
Recording read_recording(const std::string& path);

// True when `head` (the first bytes of a file, at least 8 for a sure answer)
// starts with the recording magic.
bool is_recording(std::string_view head);

}  // namespace restyle::io
