// SPDX-License-Identifier: MIT
#include "restyle/io/recording.hpp"

#include <limits>

#include "restyle/io/checksum.hpp"
#include "restyle/io/errors.hpp"

namespace restyle::io {
namespace {

// Bytes before the first record: magic (8), format version (4), protocol
// version (4), subject length (2); the subject follows.
constexpr std::size_t kFixedHeaderBytes = 18;

// Where a record's CRC-32 sits (version 2): after kind, length and received_us.
constexpr std::size_t kCrcOffset = 13;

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
std::string record_name(RecordKind kind, std::size_t frames_before) {
  if (kind == RecordKind::kFrame)
    return "frame " + std::to_string(frames_before + 1) + " (counting from 1)";
  const std::string what = kind == RecordKind::kSkeleton      ? "the skeleton record"
                           : kind == RecordKind::kEndOfStream ? "the end-of-stream record"
                                                              : "the end record";
  return frames_before == 0 ? what + " before the first frame"
                            : what + " after frame " + std::to_string(frames_before);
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
  if (!valid_subject(r.subject))
    throw FileError(
        path, 0,
        "cannot record subject '" + r.subject + "': a subject is 1 to 64 bytes without '/' or NUL");
  const bool checked = version >= 2;
  const std::size_t head = checked ? kRecordHeaderBytes : kRecordHeaderBytesV1;
  std::size_t size = kFixedHeaderBytes + r.subject.size() + head + kEndRecordPayloadBytes;
  for (const RecordedMessage& m : r.messages) size += head + m.payload.size();
  std::string out;
  out.reserve(size);
  out.append(kRecordingMagic);
  put_le(out, version, 4);
  put_le(out, r.protocol_version, 4);
  put_le(out, r.subject.size(), 2);
  out.append(r.subject);
  // Version 2: each record's CRC-32 continues the one before it, from the
  // header's, so that a record moved, dropped or damaged anywhere is found.
  std::uint32_t crc = crc32(0, out);
  const auto put_record = [&](RecordKind kind, std::int64_t received_us, std::string_view payload) {
    const std::size_t at = out.size();
    out.push_back(static_cast<char>(kind));
    put_le(out, payload.size(), 4);
    put_le(out, static_cast<std::uint64_t>(received_us), 8);
    if (checked) {
      crc = crc32(crc32(crc, std::string_view(out).substr(at, kCrcOffset)), payload);
      put_le(out, crc, 4);
    }
    out.append(payload);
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
  std::string counts;
  put_le(counts, frames, 8);
  put_le(counts, r.messages.size(), 8);
  put_record(RecordKind::kEnd, r.closed_us, counts);
  return out;
}

void write_recording(const std::string& path, const Recording& r) {
  write_file_atomic(path, encode_recording(r, path));
}

Recording decode_recording(std::string_view bytes, const std::string& path) {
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
  Recording r;
  const auto version = static_cast<std::uint32_t>(get_le(bytes, 8, 4));
  if (version == 0) fail("recording format version 0 is not a valid version");
  if (version > kRecordingFormatVersion)
    fail("recording format version " + std::to_string(version) +
         " is newer than this build reads (" + std::to_string(kRecordingFormatVersion) + ")");
  const bool checked = version >= 2;
  const std::size_t head = checked ? kRecordHeaderBytes : kRecordHeaderBytesV1;
  r.protocol_version = static_cast<std::uint32_t>(get_le(bytes, 12, 4));
  const auto subject_bytes = static_cast<std::size_t>(get_le(bytes, 16, 2));
  if (bytes.size() < kFixedHeaderBytes + subject_bytes)
    fail("truncated in the header: the subject needs " + std::to_string(subject_bytes) +
         " bytes at byte offset 18, " + std::to_string(bytes.size() - kFixedHeaderBytes) +
         " remain");
  r.subject = std::string(bytes.substr(kFixedHeaderBytes, subject_bytes));
  if (!valid_subject(r.subject))
    fail("the subject at byte offset 18 is not 1 to 64 bytes without '/' or NUL");

  std::size_t at = kFixedHeaderBytes + subject_bytes;
  std::uint32_t crc = crc32(0, bytes.substr(0, at));
  std::size_t frames = 0;
  while (true) {
    const std::size_t left = bytes.size() - at;
    if (left == 0)
      fail("truncated " +
           (frames == 0 ? std::string("before the first frame")
                        : "after frame " + std::to_string(frames) + " (counting from 1)") +
           " at byte offset " + std::to_string(at) + ": the end record is missing");
    const auto kind_byte = static_cast<std::uint8_t>(bytes[at]);
    if (!known_kind(kind_byte))
      fail("byte offset " + std::to_string(at) + ": unknown record kind " +
           std::to_string(kind_byte) + " (after frame " + std::to_string(frames) +
           "); the file is corrupt");
    const auto kind = static_cast<RecordKind>(kind_byte);
    if (left < head)
      fail("truncated inside " + record_name(kind, frames) + ": its header at byte offset " +
           std::to_string(at) + " needs " + std::to_string(head) + " bytes, " +
           std::to_string(left) + " remain");
    const std::uint64_t length = get_le(bytes, at + 1, 4);
    if (length > left - head)
      fail("truncated inside " + record_name(kind, frames) + ": the record at byte offset " +
           std::to_string(at) + " needs " + std::to_string(head + length) + " bytes, " +
           std::to_string(left) + " remain");
    const auto received_us = static_cast<std::int64_t>(get_le(bytes, at + 5, 8));
    const std::string_view payload = bytes.substr(at + head, length);
    if (checked) {
      crc = crc32(crc32(crc, bytes.substr(at, kCrcOffset)), payload);
      if (crc != get_le(bytes, at + kCrcOffset, 4))
        fail(record_name(kind, frames) + " at byte offset " + std::to_string(at) +
             ": checksum mismatch, the file is damaged in this record or before it");
    }
    if (kind == RecordKind::kEnd) {
      if (length != kEndRecordPayloadBytes)
        fail("the end record at byte offset " + std::to_string(at) + " has " +
             std::to_string(length) + " payload bytes, not " +
             std::to_string(kEndRecordPayloadBytes));
      const std::uint64_t said_frames = get_le(payload, 0, 8);
      const std::uint64_t said_messages = get_le(payload, 8, 8);
      if (said_frames != frames || said_messages != r.messages.size())
        fail("the end record at byte offset " + std::to_string(at) + " counts " +
             std::to_string(said_frames) + " frames in " + std::to_string(said_messages) +
             " records, the file holds " + std::to_string(frames) + " in " +
             std::to_string(r.messages.size()) + "; the file is corrupt");
      const std::size_t end = at + head + length;
      if (end != bytes.size())
        fail(std::to_string(bytes.size() - end) +
             " stray bytes after the end record (at byte offset " + std::to_string(end) + ")");
      r.closed_us = received_us;
      return r;
    }
    if (!payload_decodes(kind, payload))
      fail(record_name(kind, frames) + " at byte offset " + std::to_string(at) +
           " is not a valid " + kind_message(kind));
    r.messages.push_back({kind, received_us, std::string(payload)});
    frames += kind == RecordKind::kFrame;
    at += head + length;
  }
}

Recording read_recording(const std::string& path) {
  return decode_recording(read_file(path), path);
}

}  // namespace restyle::io
