// SPDX-License-Identifier: MIT
#include "restyle/io/recording.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <limits>

#include "files.hpp"
#include "restyle/io/checksum.hpp"
#include "restyle/io/errors.hpp"

namespace restyle::io {
namespace {

// A recording's subject: 1 to 64 bytes without '/' or NUL. The byte rule of
// the files written before subjects had to be UTF-8, kept for reading and
// writing alike, so that such a take is still read, repaired and written
// back (fuzz_recording: a salvaged recording must encode). A stream's
// subjects are UTF-8 already (valid_subject, where they are received).
bool recordable_subject(std::string_view s) noexcept {
  return !s.empty() && s.size() <= kMaxSubjectBytes &&
         s.find_first_of(std::string_view("/\0", 2)) == std::string_view::npos;
}

// Bytes before the first record: magic (8), format version (4), protocol
// version (4), subject length (2); the subject follows.
constexpr std::size_t kFixedHeaderBytes = 18;

// Where a record's CRC-32 sits (version 2): after kind, length and received_us.
constexpr std::size_t kCrcOffset = 13;

// The longest record salvage_recording() looks for past damage: a frame of
// the stream is well under 1 KB, a skeleton a few.
constexpr std::uint64_t kMaxResyncRecord = 1 << 20;

void put_le(std::string& out, std::uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xffu));
}

std::uint64_t get_le(std::string_view bytes, std::size_t at, int n) {
  std::uint64_t v = 0;
  for (int i = 0; i < n; ++i)
    v |= static_cast<std::uint64_t>(
             static_cast<unsigned char>(bytes[at + static_cast<std::size_t>(i)]))
         << (8 * i);
  return v;
}

const char* kind_message(RecordKind kind) {
  switch (kind) {
    case RecordKind::kSkeleton:
      return "restyle.v1.SkeletonUpdate";
    case RecordKind::kFrame:
      return "restyle.v1.Frame";
    case RecordKind::kEndOfStream:
      return "restyle.v1.EndOfStream";
    case RecordKind::kEnd:
      break;
  }
  return "end record";
}

bool known_kind(std::uint8_t k) {
  return k == static_cast<std::uint8_t>(RecordKind::kSkeleton) ||
         k == static_cast<std::uint8_t>(RecordKind::kFrame) ||
         k == static_cast<std::uint8_t>(RecordKind::kEndOfStream) ||
         k == static_cast<std::uint8_t>(RecordKind::kEnd);
}

bool payload_decodes(RecordKind kind, std::string_view payload) {
  const auto size = static_cast<int>(payload.size());
  switch (kind) {
    case RecordKind::kSkeleton: {
      v1::SkeletonUpdate m;
      return m.ParseFromArray(payload.data(), size);
    }
    case RecordKind::kFrame: {
      v1::Frame m;
      return m.ParseFromArray(payload.data(), size);
    }
    case RecordKind::kEndOfStream: {
      v1::EndOfStream m;
      return m.ParseFromArray(payload.data(), size);
    }
    case RecordKind::kEnd:
      break;
  }
  return false;
}

// "frame 57 (counting from 1)", "the skeleton record after frame 3", ... : a
// record named the way a user can find it.
// How frames are counted in a name: after a loss (salvage_recording) the
// lost frames are not, and the name says so.
const char* counting(bool after_loss) {
  return after_loss ? " (counting the frames kept)" : " (counting from 1)";
}

std::string record_name(RecordKind kind, std::size_t frames_before, bool after_loss = false) {
  if (kind == RecordKind::kFrame)
    return "frame " + std::to_string(frames_before + 1) + counting(after_loss);
  const std::string what = kind == RecordKind::kSkeleton      ? "the skeleton record"
                           : kind == RecordKind::kEndOfStream ? "the end-of-stream record"
                                                              : "the end record";
  return frames_before == 0 ? what + " before the first frame"
                            : what + " after frame " + std::to_string(frames_before);
}

// The header of a recording in format `version`; returns the CRC chain's start.
std::uint32_t append_header(std::string& out, std::uint32_t version, std::uint32_t protocol,
                            std::string_view subject) {
  const std::size_t at = out.size();
  out.append(kRecordingMagic);
  put_le(out, version, 4);
  put_le(out, protocol, 4);
  put_le(out, subject.size(), 2);
  out.append(subject);
  return crc32(0, std::string_view(out).substr(at));
}

// One record; in version 2 (`checked`) its CRC-32 continues `crc`, the one
// before it, from the header's, so that a record moved, dropped or damaged
// anywhere is found.
void append_record(std::string& out, std::uint32_t& crc, bool checked, RecordKind kind,
                   std::int64_t received_us, std::string_view payload) {
  const std::size_t at = out.size();
  out.push_back(static_cast<char>(kind));
  put_le(out, payload.size(), 4);
  put_le(out, static_cast<std::uint64_t>(received_us), 8);
  if (checked) {
    crc = crc32(crc32(crc, std::string_view(out).substr(at, kCrcOffset)), payload);
    put_le(out, crc, 4);
  }
  out.append(payload);
}

std::string end_payload(std::uint64_t frames, std::uint64_t records) {
  std::string counts;
  put_le(counts, frames, 8);
  put_le(counts, records, 8);
  return counts;
}

}  // namespace

std::size_t Recording::frame_count() const {
  std::size_t n = 0;
  for (const RecordedMessage& m : messages) n += m.kind == RecordKind::kFrame;
  return n;
}

bool is_recording(std::string_view head) {
  return head.substr(0, kRecordingMagic.size()) == kRecordingMagic;
}

std::string encode_recording(const Recording& r, const std::string& path, std::uint32_t version) {
  if (version != 1 && version != kRecordingFormatVersion)
    throw FileError(path, 0, "cannot write recording format version " + std::to_string(version));
  if (!recordable_subject(r.subject))
    throw FileError(
        path, 0,
        "cannot record subject '" + r.subject + "': a subject is 1 to 64 bytes without '/' or NUL");
  const bool checked = version >= 2;
  const std::size_t head = checked ? kRecordHeaderBytes : kRecordHeaderBytesV1;
  std::size_t size = kFixedHeaderBytes + r.subject.size() + head + kEndRecordPayloadBytes;
  for (const RecordedMessage& m : r.messages) size += head + m.payload.size();
  std::string out;
  out.reserve(size);
  std::uint32_t crc = append_header(out, version, r.protocol_version, r.subject);
  const auto put_record = [&](RecordKind kind, std::int64_t received_us, std::string_view payload) {
    append_record(out, crc, checked, kind, received_us, payload);
  };
  std::size_t frames = 0;
  for (std::size_t i = 0; i < r.messages.size(); ++i) {
    const RecordedMessage& m = r.messages[i];
    if (m.kind == RecordKind::kEnd || !known_kind(static_cast<std::uint8_t>(m.kind)))
      throw FileError(path, 0, "message " + std::to_string(i + 1) + " has no recordable kind");
    if (m.payload.size() > std::numeric_limits<std::uint32_t>::max() ||
        !payload_decodes(m.kind, m.payload))
      throw FileError(path, 0,
                      record_name(m.kind, frames) + " is not a valid " + kind_message(m.kind));
    put_record(m.kind, m.received_us, m.payload);
    frames += m.kind == RecordKind::kFrame;
  }
  put_record(RecordKind::kEnd, r.closed_us, end_payload(frames, r.messages.size()));
  return out;
}

void write_recording(const std::string& path, const Recording& r) {
  write_file_atomic(path, encode_recording(r, path));
}

namespace {

// The header, into `r`: the offset of the first record. Throws FileError; a
// recording whose header is bad has nothing that can be trusted.
std::size_t read_header(std::string_view bytes, const std::string& path, Recording& r,
                        std::uint32_t& version) {
  const auto fail = [&](const std::string& why) { throw FileError(path, 0, why); };
  if (bytes.empty()) fail("empty file, expected a restyle recording");
  if (!is_recording(bytes)) {
    if (kRecordingMagic.substr(0, bytes.size()) == bytes)
      fail("truncated in the header: " + std::to_string(bytes.size()) + " bytes");
    fail("not a restyle recording (it does not start with \"RSTYREC\\n\")");
  }
  if (bytes.size() < kFixedHeaderBytes)
    fail("truncated in the header: " + std::to_string(bytes.size()) + " bytes, the header needs " +
         std::to_string(kFixedHeaderBytes) + " before the subject");
  version = static_cast<std::uint32_t>(get_le(bytes, 8, 4));
  if (version == 0) fail("recording format version 0 is not a valid version");
  if (version > kRecordingFormatVersion)
    fail("recording format version " + std::to_string(version) +
         " is newer than this build reads (" + std::to_string(kRecordingFormatVersion) + ")");
  r.protocol_version = static_cast<std::uint32_t>(get_le(bytes, 12, 4));
  const auto subject_bytes = static_cast<std::size_t>(get_le(bytes, 16, 2));
  if (bytes.size() < kFixedHeaderBytes + subject_bytes)
    fail("truncated in the header: the subject needs " + std::to_string(subject_bytes) +
         " bytes at byte offset 18, " + std::to_string(bytes.size() - kFixedHeaderBytes) +
         " remain");
  r.subject = std::string(bytes.substr(kFixedHeaderBytes, subject_bytes));
  // A take recorded before subjects had to be UTF-8 is still read (and
  // repaired); playing it needs --subject (player.cpp).
  if (!recordable_subject(r.subject))
    fail("the subject at byte offset 18 is not 1 to 64 bytes without '/' or NUL");
  return kFixedHeaderBytes + subject_bytes;
}

// One record of a file, read at `at` with the checksum chain at `crc`.
struct Record {
  enum class Status { kMessage, kEnd, kBad };
  Status status = Status::kBad;
  RecordKind kind = RecordKind::kEnd;
  std::int64_t received_us = 0;
  std::string_view payload;
  std::size_t next = 0;       // the offset after it
  std::uint32_t crc = 0;      // the chain through it, as computed
  bool bad_checksum = false;  // whole, but its stored CRC is not the computed one
};

// Reads the record at `at`. A bad one says why into `why` when that is not
// null (the resynchronising search in salvage_recording() asks at every byte,
// and wants no strings). `frames`: the frames before it, to name it.
Record read_record(std::string_view bytes, std::size_t at, std::uint32_t crc, bool checked,
                   std::size_t frames, std::string* why, bool after_loss = false) {
  Record rec;
  const std::size_t head = checked ? kRecordHeaderBytes : kRecordHeaderBytesV1;
  const auto bad = [&](const auto& say) {
    if (why) *why = say();
    return rec;
  };
  const std::size_t left = bytes.size() - at;
  if (left == 0)
    return bad([&] {
      return "truncated " +
             (frames == 0 ? std::string("before the first frame")
                          : "after frame " + std::to_string(frames) + counting(after_loss)) +
             " at byte offset " + std::to_string(at) + ": the end record is missing";
    });
  const auto kind_byte = static_cast<std::uint8_t>(bytes[at]);
  if (!known_kind(kind_byte))
    return bad([&] {
      return "byte offset " + std::to_string(at) + ": unknown record kind " +
             std::to_string(kind_byte) + " (after frame " + std::to_string(frames) +
             "); the file is corrupt";
    });
  rec.kind = static_cast<RecordKind>(kind_byte);
  if (left < head)
    return bad([&] {
      return "truncated inside " + record_name(rec.kind, frames, after_loss) +
             ": its header at byte offset " + std::to_string(at) + " needs " +
             std::to_string(head) + " bytes, " + std::to_string(left) + " remain";
    });
  const std::uint64_t length = get_le(bytes, at + 1, 4);
  if (length > left - head)
    return bad([&] {
      return "truncated inside " + record_name(rec.kind, frames, after_loss) +
             ": the record at byte offset " + std::to_string(at) + " needs " +
             std::to_string(head + length) + " bytes, " + std::to_string(left) + " remain";
    });
  rec.received_us = static_cast<std::int64_t>(get_le(bytes, at + 5, 8));
  rec.payload = bytes.substr(at + head, length);
  rec.next = at + head + length;
  if (checked) {
    rec.crc = crc32(crc32(crc, bytes.substr(at, kCrcOffset)), rec.payload);
    if (rec.crc != get_le(bytes, at + kCrcOffset, 4)) {
      rec.bad_checksum = true;
      return bad([&] {
        return record_name(rec.kind, frames, after_loss) + " at byte offset " + std::to_string(at) +
               ": checksum mismatch, the file is damaged in this record or before it";
      });
    }
  }
  if (rec.kind == RecordKind::kEnd) {
    if (length != kEndRecordPayloadBytes)
      return bad([&] {
        return "the end record at byte offset " + std::to_string(at) + " has " +
               std::to_string(length) + " payload bytes, not " +
               std::to_string(kEndRecordPayloadBytes);
      });
    rec.status = Record::Status::kEnd;
    return rec;
  }
  if (!payload_decodes(rec.kind, rec.payload))
    return bad([&] {
      return record_name(rec.kind, frames, after_loss) + " at byte offset " + std::to_string(at) +
             " is not a valid " + kind_message(rec.kind);
    });
  rec.status = Record::Status::kMessage;
  return rec;
}

// The end record's counts against what was read, or "" when they agree.
std::string end_counts_differ(const Record& end, std::size_t at, std::size_t frames,
                              std::size_t records) {
  const std::uint64_t said_frames = get_le(end.payload, 0, 8);
  const std::uint64_t said_messages = get_le(end.payload, 8, 8);
  if (said_frames == frames && said_messages == records) return "";
  return "the end record at byte offset " + std::to_string(at) + " counts " +
         std::to_string(said_frames) + " frames in " + std::to_string(said_messages) +
         " records, the file holds " + std::to_string(frames) + " in " + std::to_string(records) +
         "; the file is corrupt";
}

std::string stray_bytes(std::size_t end, std::size_t size) {
  return std::to_string(size - end) + " stray bytes after the end record (at byte offset " +
         std::to_string(end) + ")";
}

std::uint32_t stored_crc(std::string_view bytes, std::size_t at) {
  return static_cast<std::uint32_t>(get_le(bytes, at + kCrcOffset, 4));
}

}  // namespace

Recording decode_recording(std::string_view bytes, const std::string& path) {
  std::vector<RecordedMessage> messages;
  Recording r = decode_records(bytes, path, [&](const RecordView& v) {
    messages.push_back({v.kind, v.received_us, std::string(v.payload)});
  });
  r.messages = std::move(messages);
  return r;
}

Recording decode_records(std::string_view bytes, const std::string& path,
                         const std::function<void(const RecordView&)>& each) {
  Recording r;
  std::uint32_t version = 0;
  std::size_t at = read_header(bytes, path, r, version);
  const bool checked = version >= 2;
  std::uint32_t crc = crc32(0, bytes.substr(0, at));
  std::size_t frames = 0, records = 0;
  std::string why;
  while (true) {
    const Record rec = read_record(bytes, at, crc, checked, frames, &why);
    if (rec.status == Record::Status::kBad) throw FileError(path, 0, why);
    if (rec.status == Record::Status::kEnd) {
      why = end_counts_differ(rec, at, frames, records);
      if (!why.empty()) throw FileError(path, 0, why);
      if (rec.next != bytes.size()) throw FileError(path, 0, stray_bytes(rec.next, bytes.size()));
      r.closed_us = rec.received_us;
      return r;
    }
    each(RecordView{rec.kind, rec.received_us, rec.payload});
    ++records;
    frames += rec.kind == RecordKind::kFrame;
    at = rec.next;
    crc = rec.crc;
  }
}

Recording read_recording_header(std::string_view bytes, const std::string& path) {
  Recording r;
  std::uint32_t version = 0;
  read_header(bytes, path, r, version);
  return r;
}

SalvagedRecording salvage_recording(std::string_view bytes, const std::string& path) {
  std::vector<RecordedMessage> kept;
  SalvagedRecording out = salvage_records(bytes, path, [&](const RecordView& v) {
    kept.push_back({v.kind, v.received_us, std::string(v.payload)});
  });
  out.recording.messages = std::move(kept);
  return out;
}

SalvagedRecording salvage_records(std::string_view bytes, const std::string& path,
                                  const std::function<void(const RecordView&)>& keep,
                                  const std::function<bool()>& stop) {
  SalvagedRecording out;
  Recording& r = out.recording;
  std::size_t records = 0;
  std::size_t at = read_header(bytes, path, r, out.format_version);
  const bool checked = out.format_version >= 2;
  std::uint32_t crc = crc32(0, bytes.substr(0, at));
  std::size_t frames = 0;
  const std::size_t head = checked ? kRecordHeaderBytes : kRecordHeaderBytesV1;
  // Whether a record that continues the chain from `seed` starts at `at`.
  // Past damage, records longer than kMaxResyncRecord are not looked for:
  // each offset would cost a CRC of that length.
  const auto verifies = [&](std::size_t at_, std::uint32_t seed) {
    return at_ + kCrcOffset <= bytes.size() && get_le(bytes, at_ + 1, 4) <= kMaxResyncRecord &&
           read_record(bytes, at_, seed, true, 0, nullptr).status != Record::Status::kBad;
  };
  while (true) {
    if (stop && stop()) {
      out.stopped = true;
      return out;
    }
    std::string why;
    const Record rec = read_record(bytes, at, crc, checked, frames, &why, !out.damage.empty());
    if (rec.status == Record::Status::kMessage ||
        // Its stored checksum alone is damaged when the next record continues
        // the chain from the computed one: every byte it covers is the writer's.
        // (Checked first: a damaged payload is not parsed, nor logged.)
        (rec.bad_checksum && rec.kind != RecordKind::kEnd && verifies(rec.next, rec.crc) &&
         payload_decodes(rec.kind, rec.payload))) {
      if (rec.status != Record::Status::kMessage)
        out.damage.push_back({at + kCrcOffset, at + head,
                              why + "; only its stored checksum was damaged, the record is kept"});
      keep(RecordView{rec.kind, rec.received_us, rec.payload});
      ++records;
      frames += rec.kind == RecordKind::kFrame;
      at = rec.next;
      crc = rec.crc;
      continue;
    }
    if (rec.status == Record::Status::kEnd) {
      out.ended = true;
      r.closed_us = rec.received_us;
      // After a loss the counts differ by it, which is already said.
      const std::string counts = end_counts_differ(rec, at, frames, records);
      if (out.damage.empty() && !counts.empty()) out.damage.push_back({at, rec.next, counts});
      if (rec.next != bytes.size())
        out.damage.push_back({rec.next, bytes.size(), stray_bytes(rec.next, bytes.size())});
      return out;
    }
    RecordingDamage d{at, bytes.size(), why};
    // Format 2 only: the first offset past the damage where a record
    // continues the chain from one of the checksums known there. In turn:
    // from the last good record (bytes were inserted); from the damaged
    // record's stored checksum (its kind or length was hit, the record after
    // it is whole); from the stored checksum of the record just before it
    // (that one cannot be checked, so it is lost too). A false match needs
    // 32 bits to agree by chance.
    std::size_t resume = bytes.size();
    if (checked && at + head <= bytes.size()) {
      const std::uint32_t damaged_crc = stored_crc(bytes, at);
      for (std::size_t q = at; q + head <= bytes.size() && resume == bytes.size(); ++q) {
        if (stop && (q - at) % 4096 == 4095 && stop()) {
          out.stopped = true;
          return out;
        }
        std::uint32_t seed = 0;
        std::size_t from = q;
        if (q > at && verifies(q, crc)) {
          seed = crc;
        } else if (q > at && verifies(q, damaged_crc)) {
          seed = damaged_crc;
        } else {
          const std::uint64_t length = get_le(bytes, q + 1, 4);
          if (length > bytes.size() - q - head || length > kMaxResyncRecord) continue;
          from = q + head + static_cast<std::size_t>(length);
          seed = stored_crc(bytes, q);
          if (!verifies(from, seed)) continue;
        }
        resume = from;
        crc = seed;
      }
    }
    d.end = resume;
    out.damage.push_back(std::move(d));
    if (resume == bytes.size()) return out;
    at = resume;
  }
}

RecordingWriter::RecordingWriter(std::string path, const std::string& subject,
                                 std::uint32_t protocol_version)
    : path_(std::move(path)), partial_(path_ + ".partial-XXXXXX") {
  check_output_file(path_);
  if (!recordable_subject(subject))
    throw FileError(
        path_, 0,
        "cannot record subject '" + subject + "': a subject is 1 to 64 bytes without '/' or NUL");
  fd_ = mkostemp(partial_.data(), O_CLOEXEC);
  if (fd_ < 0) throw FileError(path_, 0, std::string("cannot write: ") + std::strerror(errno));
  // Readable as the finished file will be (mkstemp's 0600 otherwise): what a
  // crash leaves is for whoever would have read the take.
  (void)::fchmod(fd_, detail::new_file_mode());
  crc_ = append_header(buffer_, kRecordingFormatVersion, protocol_version, subject);
}

RecordingWriter::~RecordingWriter() {
  if (fd_ < 0) return;
  try {
    flush();
  } catch (const FileError&) {
    // What reached the disk stays in the partial file.
  }
  ::close(fd_);
}

void RecordingWriter::append(RecordKind kind, std::int64_t received_us, std::string_view payload) {
  append_record(buffer_, crc_, true, kind, received_us, payload);
  ++records_;
  if (kind == RecordKind::kFrame) {
    ++frames_;
    frame_ends_.push_back(buffer_.size());
  }
}

void RecordingWriter::flush(bool sync) {
  if (fd_ < 0) throw FileError(path_, 0, "cannot write: the recording is closed");
  int err = 0;
  const std::size_t done = detail::write_all(fd_, buffer_, &err);
  // The frames whose records reached the disk whole; a half-written record at
  // the end is what salvage_recording() calls a cut-off.
  const auto whole = std::upper_bound(frame_ends_.begin(), frame_ends_.end(), done);
  frames_written_ += static_cast<std::uint64_t>(whole - frame_ends_.begin());
  frame_ends_.erase(frame_ends_.begin(), whole);
  for (std::size_t& end : frame_ends_) end -= done;
  buffer_.erase(0, done);
  if (err == 0 && sync) err = detail::sync(fd_, true);
  if (err != 0) throw sync_failed(err);
}

int RecordingWriter::duplicate_fd() const {
  if (fd_ < 0) {
    errno = EBADF;
    return -1;
  }
  const int fd = ::open(("/proc/self/fd/" + std::to_string(fd_)).c_str(), O_WRONLY | O_CLOEXEC);
  return fd >= 0 ? fd : ::fcntl(fd_, F_DUPFD_CLOEXEC, 0);
}

void RecordingWriter::sync_with(const std::function<int(int fd)>& sync) {
  if (fd_ < 0) throw FileError(path_, 0, "cannot write: the recording is closed");
  if (const int err = sync(fd_)) throw sync_failed(err);
}

FileError RecordingWriter::sync_failed(int err) {
  error_ = err;
  return FileError(path_, 0,
                   std::string("cannot write: ") + std::strerror(err) + "; the " +
                       std::to_string(frames_written_) + " frames written before are in " +
                       partial_ + " (restyle-replay repair keeps them)");
}

std::string RecordingWriter::finish(std::int64_t closed_us, Existing existing) {
  append_record(buffer_, crc_, true, RecordKind::kEnd, closed_us, end_payload(frames_, records_));
  flush();
  std::string written;
  const int err = detail::commit(fd_, partial_, path_, existing, &written);
  fd_ = -1;
  if (err != 0) error_ = err;
  // Said only while it is there: a folder removed under the recorder took it.
  if (err != 0)
    throw FileError(path_, 0,
                    std::string("cannot write: ") + std::strerror(err) +
                        (::access(partial_.c_str(), F_OK) == 0 ? "; the recording is in " + partial_
                                                               : std::string()));
  return written;
}

void RecordingWriter::discard() noexcept {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  buffer_.clear();
  // Once: a second call must not remove a file another writer named since.
  if (!partial_.empty()) ::unlink(partial_.c_str());
  partial_.clear();
}

Recording read_recording(const std::string& path) {
  return decode_recording(read_file(path), path);
}

}  // namespace restyle::io
