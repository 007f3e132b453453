// SPDX-License-Identifier: MIT
// io/recording: the native recording format, byte level.
#include "restyle/io/recording.hpp"

#include <google/protobuf/stubs/logging.h>
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include "restyle/io/checksum.hpp"
#include "restyle/io/errors.hpp"
#include "restyle/io/stream.hpp"
#include "support/test_support.hpp"

namespace restyle::io {
namespace {

Skeleton two_joints() {
  Skeleton s;
  Joint a;
  a.name = "Hips";
  a.channels = {Channel::kXposition, Channel::kYposition, Channel::kZposition,
                Channel::kZrotation, Channel::kXrotation, Channel::kYrotation};
  Joint b;
  b.name = "Head";
  b.parent = 0;
  b.offset = {0, 20, 0};
  b.channels = {Channel::kZrotation, Channel::kYrotation, Channel::kXrotation};
  b.first_channel = 6;
  b.has_end_site = true;
  b.end_site = {0, 8, 0};
  s.joints = {a, b};
  return s;
}

// A frame with every field set, the daemon's output fields included.
v1::Frame full_frame(std::uint64_t n) {
  v1::Frame f;
  f.set_version(kStreamProtocolVersion);
  f.set_subject("alice");
  f.set_skeleton_id(two_joints().layout_id());
  f.set_frame_number(n);
  f.set_capture_time_us(1700000000000000 + static_cast<std::int64_t>(n) * 50000);
  f.set_timecode("10:02:13;07.1");
  f.set_timecode_rate(30);
  for (int c = 0; c < 9; ++c) f.add_channels(static_cast<float>(n) * 0.25f - 90.0f + c);
  f.set_style("elderly");
  f.set_weight(0.75f);
  f.set_action("walk");
  f.set_phase(0.125f);
  f.set_processing_latency_us(42);
  f.set_status(v1::FRAME_STATUS_RESTYLED);
  f.set_pass_reason(v1::PASS_REASON_NONE);
  return f;
}

Recording sample_recording(int frames = 5) {
  Recording r;
  r.subject = "alice";
  v1::SkeletonUpdate u;
  u.set_version(kStreamProtocolVersion);
  u.set_subject("alice");
  skeleton_to_proto(two_joints(), u.mutable_skeleton());
  u.set_nominal_frame_rate_hz(20);
  r.messages.push_back({RecordKind::kSkeleton, 1700000000000001, u.SerializeAsString()});
  for (int i = 0; i < frames; ++i)
    r.messages.push_back({RecordKind::kFrame, 1700000000000100 + i,
                          full_frame(static_cast<std::uint64_t>(i)).SerializeAsString()});
  v1::EndOfStream e;
  e.set_version(kStreamProtocolVersion);
  e.set_subject("alice");
  e.set_last_frame_number(static_cast<std::uint64_t>(frames - 1));
  r.messages.push_back({RecordKind::kEndOfStream, 1700000000009999, e.SerializeAsString()});
  r.closed_us = 1700000000010000;
  return r;
}

std::string error_of(std::string_view bytes) {
  try {
    decode_recording(bytes, "rec.rsrec");
  } catch (const FileError& e) {
    return e.what();
  }
  return "";
}

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

TEST(Recording, RoundTripKeepsEveryMessageByteForByte) {
  const Recording r = sample_recording();
  const std::string bytes = encode_recording(r, "rec.rsrec");
  EXPECT_TRUE(is_recording(bytes));
  const Recording back = decode_recording(bytes, "rec.rsrec");
  EXPECT_EQ(back.subject, "alice");
  EXPECT_EQ(back.protocol_version, kStreamProtocolVersion);
  EXPECT_EQ(back.closed_us, r.closed_us);
  ASSERT_EQ(back.messages.size(), r.messages.size());
  for (std::size_t i = 0; i < r.messages.size(); ++i) {
    EXPECT_EQ(back.messages[i].kind, r.messages[i].kind) << i;
    EXPECT_EQ(back.messages[i].received_us, r.messages[i].received_us) << i;
    EXPECT_EQ(back.messages[i].payload, r.messages[i].payload) << i;
  }
  EXPECT_EQ(back.frame_count(), 5u);
  // Field for field, through a decode of the payload.
  v1::Frame f;
  ASSERT_TRUE(f.ParseFromString(back.messages[3].payload));
  EXPECT_EQ(f.frame_number(), 2u);
  EXPECT_EQ(f.capture_time_us(), 1700000000100000);
  EXPECT_EQ(f.timecode(), "10:02:13;07.1");
  EXPECT_EQ(f.style(), "elderly");
  EXPECT_EQ(f.status(), v1::FRAME_STATUS_RESTYLED);
  EXPECT_EQ(f.processing_latency_us(), 42u);
}

Recording tiny_recording() {
  Recording r;
  r.subject = "bo";
  v1::EndOfStream e;
  e.set_last_frame_number(7);
  r.messages.push_back({RecordKind::kEndOfStream, 0x0102030405060708, e.SerializeAsString()});
  r.closed_us = 9;
  return r;
}

std::string le32(std::uint32_t v) {
  std::string out;
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xffu));
  return out;
}

// The published check value of CRC-32 (IEEE, zlib's), and continuing a CRC
// over a split, as the records chain it.
TEST(Recording, TheChecksumIsZlibsCrc32) {
  EXPECT_EQ(crc32(0, "123456789"), 0xCBF43926u);
  EXPECT_EQ(crc32(0, ""), 0u);
  EXPECT_EQ(crc32(crc32(0, "1234"), "56789"), 0xCBF43926u);
}

// The layout docs/PROTOCOL.md section 9 describes: format 2, each record's
// CRC-32 continuing the previous one from the header's.
TEST(Recording, HeaderAndRecordLayout) {
  const std::string b = encode_recording(tiny_recording(), "x");
  const std::string header = std::string("RSTYREC\n") + std::string("\x02\x00\x00\x00", 4) +
                             std::string("\x01\x00\x00\x00", 4) + std::string("\x02\x00", 2) + "bo";
  // record: kind 3, length 2, received_us, CRC, payload 18 07
  const std::string head1 =
      std::string("\x03\x02\x00\x00\x00", 5) + std::string("\x08\x07\x06\x05\x04\x03\x02\x01", 8);
  const std::string payload1("\x18\x07", 2);
  const std::uint32_t crc1 = crc32(0, header + head1 + payload1);
  // end record: kind ff, length 16, closed_us 9, CRC, 0 frames, 1 record
  const std::string head2 =
      std::string("\xff\x10\x00\x00\x00", 5) + std::string("\x09\x00\x00\x00\x00\x00\x00\x00", 8);
  const std::string payload2 =
      std::string(8, '\0') + std::string("\x01\x00\x00\x00\x00\x00\x00\x00", 8);
  const std::uint32_t crc2 = crc32(crc1, head2 + payload2);
  EXPECT_EQ(b, header + head1 + le32(crc1) + payload1 + head2 + le32(crc2) + payload2);
}

// Format 1, without checksums, is still written on request and read.
TEST(Recording, FormatOneIsStillRead) {
  const std::string b = encode_recording(tiny_recording(), "x", 1);
  const std::string expected =
      std::string("RSTYREC\n") + std::string("\x01\x00\x00\x00", 4) +
      std::string("\x01\x00\x00\x00", 4) + std::string("\x02\x00", 2) + "bo" +
      std::string("\x03\x02\x00\x00\x00", 5) + std::string("\x08\x07\x06\x05\x04\x03\x02\x01", 8) +
      std::string("\x18\x07", 2) + std::string("\xff\x10\x00\x00\x00", 5) +
      std::string("\x09\x00\x00\x00\x00\x00\x00\x00", 8) + std::string(8, '\0') +
      std::string("\x01\x00\x00\x00\x00\x00\x00\x00", 8);
  EXPECT_EQ(b, expected);
  const Recording back = decode_recording(b, "x");
  ASSERT_EQ(back.messages.size(), 1u);
  EXPECT_EQ(back.messages[0].received_us, 0x0102030405060708);
  EXPECT_EQ(back.closed_us, 9);
  const Recording sample = decode_recording(encode_recording(sample_recording(), "x", 1), "x");
  EXPECT_EQ(sample.frame_count(), 5u);
}

// Every single bit flipped anywhere in a format 2 file is an error; format 1
// lets some through (a channel's float decodes whatever its bits).
TEST(Recording, EveryFlippedBitIsFound) {
  const std::string good = encode_recording(sample_recording(), "rec.rsrec");
  for (std::size_t i = 0; i < good.size(); ++i)
    for (int bit = 0; bit < 8; ++bit) {
      std::string b = good;
      b[i] = static_cast<char>(b[i] ^ (1 << bit));
      EXPECT_FALSE(error_of(b).empty()) << "bit " << bit << " of byte " << i << " was not found";
    }
  const std::string old = encode_recording(sample_recording(), "rec.rsrec", 1);
  int accepted = 0;
  const google::protobuf::LogSilencer quiet;  // strings made invalid UTF-8 are logged
  for (std::size_t i = 0; i < old.size(); ++i) {
    std::string b = old;
    b[i] = static_cast<char>(b[i] ^ 1);
    accepted += error_of(b).empty();
  }
  EXPECT_GT(accepted, 0);
  // Where: the record, named, at its offset.
  const Recording r = sample_recording();
  const std::size_t frame2 = 18 + 5 + kRecordHeaderBytes + r.messages[0].payload.size() +
                             kRecordHeaderBytes + r.messages[1].payload.size();
  std::string b = good;
  b[frame2 + kRecordHeaderBytes + 30] ^= 0x10;
  const std::string e = error_of(b);
  EXPECT_TRUE(contains(e, "frame 2 (counting from 1) at byte offset " + std::to_string(frame2) +
                              ": checksum mismatch"))
      << e;
}

TEST(Recording, EveryTruncationIsAnErrorNamingWhere) {
  const std::string bytes = encode_recording(sample_recording(), "rec.rsrec");
  for (std::size_t cut = 0; cut < bytes.size(); ++cut) {
    const std::string e = error_of(bytes.substr(0, cut));
    EXPECT_FALSE(e.empty()) << "a file cut to " << cut << " bytes was accepted";
    EXPECT_TRUE(contains(e, "rec.rsrec: ")) << e;
    if (cut > 0) {
      EXPECT_TRUE(contains(e, "truncated")) << cut << ": " << e;
    }
  }
  // Inside the third frame: says which frame and where its record starts.
  const std::size_t header = 18 + 5;
  std::size_t at = header;
  const Recording r = sample_recording();
  for (int i = 0; i < 3; ++i)
    at += kRecordHeaderBytes + r.messages[static_cast<std::size_t>(i)].payload.size();
  const std::size_t third_frame = at;
  const std::string e = error_of(bytes.substr(0, third_frame + 20));
  EXPECT_TRUE(contains(e, "truncated inside frame 3 (counting from 1)")) << e;
  EXPECT_TRUE(contains(e, "byte offset " + std::to_string(third_frame))) << e;
  // Cut at a record boundary: the end record is what is missing.
  const std::string e2 = error_of(bytes.substr(0, third_frame));
  EXPECT_TRUE(contains(e2, "after frame 2")) << e2;
  EXPECT_TRUE(contains(e2, "the end record is missing")) << e2;
}

TEST(Recording, CorruptFilesAreRejectedByName) {
  const std::string good = encode_recording(sample_recording(), "rec.rsrec");
  EXPECT_TRUE(contains(error_of(""), "empty file"));
  EXPECT_TRUE(contains(error_of("HIERARCHY\nROOT Hips\n"), "not a restyle recording"));
  {
    std::string b = good;
    b[8] = 3;  // format version 3
    EXPECT_TRUE(contains(error_of(b), "format version 3 is newer than this build reads (2)"))
        << error_of(b);
  }
  {
    std::string b = good;
    b[23] = 7;  // the first record's kind
    EXPECT_TRUE(contains(error_of(b), "byte offset 23: unknown record kind 7")) << error_of(b);
  }
  {
    std::string b = good + "x";
    EXPECT_TRUE(contains(error_of(b), "1 stray bytes after the end record")) << error_of(b);
  }
  // Format 1 (no checksum to stop them first): the checks on what the records say.
  const std::string old = encode_recording(sample_recording(), "rec.rsrec", 1);
  {
    std::string b = old;
    b[b.size() - 16] = 9;  // the end record's frame count
    EXPECT_TRUE(contains(error_of(b), "counts 9 frames")) << error_of(b);
  }
  {
    Recording r = sample_recording();
    r.messages[2].payload = std::string("\xff\xff\xff", 3);
    // The writer refuses it too.
    EXPECT_THROW(encode_recording(r, "x"), FileError);
    // Built by hand: the record holds bytes that do not decode as a Frame.
    std::string b = old;
    const std::size_t at = 18 + 5 + kRecordHeaderBytesV1 + r.messages[0].payload.size() +
                           kRecordHeaderBytesV1 + r.messages[1].payload.size() +
                           kRecordHeaderBytesV1;
    b[at] = '\xff';  // a field header with a wire type that does not exist
    const std::string e = error_of(b);
    EXPECT_TRUE(contains(e, "frame 2 (counting from 1)")) << e;
    EXPECT_TRUE(contains(e, "is not a valid restyle.v1.Frame")) << e;
  }
  {
    Recording r = sample_recording();
    r.subject = "a/b";
    EXPECT_THROW(encode_recording(r, "x"), FileError);
  }
}

TEST(Recording, WriteIsAtomicAndReadBack) {
  const std::string dir = test::temp_dir("recording");
  write_recording(dir + "/a.rsrec", sample_recording());
  EXPECT_EQ(read_recording(dir + "/a.rsrec").frame_count(), 5u);
  Recording bad = sample_recording();
  bad.messages[1].payload = "\xff";
  EXPECT_THROW(write_recording(dir + "/b.rsrec", bad), FileError);
  EXPECT_THROW(read_recording(dir + "/b.rsrec"), FileError);  // never written
}

// A finished file, and a partial one, has the mode open(..., 0666) would
// give it under the user's umask, as any other program's: 0644 under 022, but group-writable
// in a studio that shares its takes with umask 002.
TEST(Recording, AFinishedFileTakesTheModeTheUmaskGives) {
  const std::string dir = test::temp_dir("recording-mode");
  const mode_t saved = ::umask(022);
  int n = 0;
  for (const auto& [mask, mode] :
       {std::pair<mode_t, mode_t>{022, 0644}, {027, 0640}, {002, 0664}}) {
    ::umask(mask);
    const std::string whole = dir + "/whole" + std::to_string(n) + ".rsrec";
    write_recording(whole, sample_recording());
    RecordingWriter w(dir + "/live" + std::to_string(n++) + ".rsrec", "jo");
    struct stat partial {};
    ASSERT_EQ(::stat(w.partial_path().c_str(), &partial), 0);
    EXPECT_EQ(partial.st_mode & 0777, mode)
        << "the partial file, under umask 0" << std::oct << mask;
    const std::string live = w.finish(0);
    for (const std::string& file : {whole, live}) {
      struct stat st {};
      ASSERT_EQ(::stat(file.c_str(), &st), 0) << file;
      EXPECT_EQ(st.st_mode & 0777, mode) << file << " under umask 0" << std::oct << mask;
    }
  }
  ::umask(saved);
}

std::vector<std::string> files_in(const std::string& dir) {
  std::vector<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

// Written as it comes, the file is byte for byte the one encode_recording
// makes of the same messages, and takes its name only when finished.
TEST(RecordingWriter, WritesWhatEncodeWritesAndNamesItWhenFinished) {
  const std::string dir = test::temp_dir("recording-writer");
  const Recording r = sample_recording();
  RecordingWriter w(dir + "/a.rsrec", r.subject);
  for (const RecordedMessage& m : r.messages) {
    w.append(m.kind, m.received_us, m.payload);
    w.flush(m.kind == RecordKind::kSkeleton);
  }
  EXPECT_EQ(w.frames(), 5u);
  EXPECT_EQ(w.frames_on_disk(), 5u);
  EXPECT_FALSE(std::filesystem::exists(dir + "/a.rsrec"));
  EXPECT_TRUE(std::filesystem::exists(w.partial_path()));
  w.finish(r.closed_us);
  EXPECT_EQ(read_file(dir + "/a.rsrec"), encode_recording(r, "x"));
  EXPECT_EQ(files_in(dir), std::vector<std::string>{"a.rsrec"});
  struct stat st {};
  ASSERT_EQ(::stat((dir + "/a.rsrec").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0644u);
  EXPECT_THROW(w.flush(), FileError);
}

// Unfinished (the recorder was killed): what was flushed stays in the
// partial file, and a second take of the same name never writes over it.
TEST(RecordingWriter, AnUnfinishedTakeStaysInItsOwnPartialFile) {
  const std::string dir = test::temp_dir("recording-writer");
  const Recording r = sample_recording();
  std::string first;
  {
    RecordingWriter w(dir + "/a.rsrec", r.subject);
    for (std::size_t i = 0; i < 4; ++i)
      w.append(r.messages[i].kind, r.messages[i].received_us, r.messages[i].payload);
    w.flush();
    first = w.partial_path();
    RecordingWriter again(dir + "/a.rsrec", r.subject);
    EXPECT_NE(again.partial_path(), first);
  }
  EXPECT_FALSE(std::filesystem::exists(dir + "/a.rsrec"));
  const SalvagedRecording s = salvage_recording(read_file(first), first);
  EXPECT_FALSE(s.ended);
  ASSERT_EQ(s.recording.messages.size(), 4u);
  EXPECT_EQ(s.recording.frame_count(), 3u);
  for (std::size_t i = 0; i < 4; ++i)
    EXPECT_EQ(s.recording.messages[i].payload, r.messages[i].payload) << i;
  EXPECT_THROW(RecordingWriter(dir + "/a.rsrec", "a/b"), FileError);
  EXPECT_THROW(RecordingWriter(dir + "/gone/a.rsrec", "a"), FileError);
}

// Where each record of an encoded recording starts, the end record's start
// and end last.
std::vector<std::size_t> record_offsets(const Recording& r, std::size_t head = kRecordHeaderBytes) {
  std::vector<std::size_t> at{18 + r.subject.size()};
  for (const RecordedMessage& m : r.messages) at.push_back(at.back() + head + m.payload.size());
  at.push_back(at.back() + head + kEndRecordPayloadBytes);
  return at;
}

// The payloads salvage kept, to compare with the written ones.
std::vector<std::string> payloads(const Recording& r) {
  std::vector<std::string> out;
  for (const RecordedMessage& m : r.messages) out.push_back(m.payload);
  return out;
}

std::vector<std::string> first(std::vector<std::string> v, std::size_t n) {
  v.resize(n);
  return v;
}

std::vector<std::string> without(std::vector<std::string> v, std::size_t i, std::size_t n = 1) {
  v.erase(v.begin() + static_cast<std::ptrdiff_t>(i),
          v.begin() + static_cast<std::ptrdiff_t>(i + n));
  return v;
}

TEST(Salvage, AWholeFileIsReadAsDecodeReadsIt) {
  const Recording r = sample_recording();
  const SalvagedRecording s = salvage_recording(encode_recording(r, "x"), "x");
  EXPECT_TRUE(s.damage.empty());
  EXPECT_TRUE(s.ended);
  EXPECT_EQ(s.recording.subject, "alice");
  EXPECT_EQ(s.recording.closed_us, r.closed_us);
  EXPECT_EQ(payloads(s.recording), payloads(r));
  for (std::size_t i = 0; i < r.messages.size(); ++i)
    EXPECT_EQ(s.recording.messages[i].received_us, r.messages[i].received_us);
  // Format 1 as well.
  const SalvagedRecording old = salvage_recording(encode_recording(r, "x", 1), "x");
  EXPECT_TRUE(old.damage.empty());
  EXPECT_EQ(payloads(old.recording), payloads(r));
}

// A recorder killed mid-write: every record wholly before the cut is kept.
TEST(Salvage, ACutOffFileKeepsEveryRecordBeforeTheCut) {
  const Recording r = sample_recording();
  const std::string bytes = encode_recording(r, "x");
  const std::vector<std::size_t> at = record_offsets(r);
  for (std::size_t cut = at.front(); cut < bytes.size(); ++cut) {
    const SalvagedRecording s = salvage_recording(bytes.substr(0, cut), "x");
    std::size_t whole = 0;
    while (whole + 1 < at.size() && at[whole + 1] <= cut) ++whole;
    EXPECT_EQ(s.recording.messages.size(), whole) << "cut at " << cut;
    EXPECT_EQ(payloads(s.recording), first(payloads(r), whole)) << "cut at " << cut;
    EXPECT_FALSE(s.ended);
    ASSERT_EQ(s.damage.size(), 1u) << "cut at " << cut;
    EXPECT_EQ(s.damage[0].offset, at[whole]);
    EXPECT_EQ(s.damage[0].end, cut);
    EXPECT_TRUE(contains(s.damage[0].why, "truncated")) << s.damage[0].why;
  }
  // The header is all a recording has to trust: cut inside it, nothing is kept.
  EXPECT_THROW(salvage_recording(bytes.substr(0, 20), "x"), FileError);
}

// Each bit flipped after the header loses at most the record it is in: none
// when it hit only that record's stored checksum, or the end record.
TEST(Salvage, AFlippedBitLosesOnlyTheRecordItIsIn) {
  const Recording r = sample_recording();
  const std::string good = encode_recording(r, "x");
  const std::vector<std::size_t> at = record_offsets(r);
  const google::protobuf::LogSilencer quiet;
  for (std::size_t i = at.front(); i < good.size(); ++i)
    for (int bit = 0; bit < 8; ++bit) {
      std::string b = good;
      b[i] = static_cast<char>(b[i] ^ (1 << bit));
      const SalvagedRecording s = salvage_recording(b, "x");
      const std::string where = "bit " + std::to_string(bit) + " of byte " + std::to_string(i);
      ASSERT_FALSE(s.damage.empty()) << where;
      std::size_t record = 0;
      while (at[record + 1] <= i) ++record;
      const bool in_crc = i >= at[record] + 13 && i < at[record] + kRecordHeaderBytes;
      if (record == r.messages.size()) {
        // The end record: every message is kept; it is the ending that is lost.
        EXPECT_EQ(payloads(s.recording), payloads(r)) << where;
      } else if (in_crc) {
        EXPECT_EQ(payloads(s.recording), payloads(r)) << where;
        EXPECT_TRUE(contains(s.damage[0].why, "only its stored checksum")) << where;
      } else {
        EXPECT_EQ(payloads(s.recording), without(payloads(r), record)) << where;
        EXPECT_EQ(s.damage[0].offset, at[record]) << where;
        EXPECT_TRUE(s.ended) << where;
      }
    }
}

// A kind or a length hit: the record after it continues the chain from the
// damaged record's stored checksum, and is found there.
TEST(Salvage, ADamagedLengthLosesOnlyItsRecord) {
  const Recording r = sample_recording();
  const std::string good = encode_recording(r, "x");
  const std::vector<std::size_t> at = record_offsets(r);
  for (const int add : {3, -3, 100, 0x7f000000}) {
    std::string b = good;
    const std::uint32_t length =
        static_cast<std::uint32_t>(r.messages[2].payload.size()) + static_cast<std::uint32_t>(add);
    b.replace(at[2] + 1, 4, le32(length));
    const SalvagedRecording s = salvage_recording(b, "x");
    EXPECT_EQ(payloads(s.recording), without(payloads(r), 2)) << add;
    ASSERT_EQ(s.damage.size(), 1u) << add;
    EXPECT_EQ(s.damage[0].offset, at[2]) << add;
    EXPECT_EQ(s.damage[0].end, at[3]) << add;
    EXPECT_TRUE(s.ended) << add;
  }
  // A burst over a record's whole header, its stored checksum too: the record
  // after it cannot be checked, and is lost with it.
  std::string b = good;
  for (std::size_t k = 0; k < kRecordHeaderBytes; ++k) b[at[2] + k] = '\x55';
  const SalvagedRecording s = salvage_recording(b, "x");
  EXPECT_EQ(payloads(s.recording), without(payloads(r), 2, 2));
  ASSERT_EQ(s.damage.size(), 1u);
  EXPECT_EQ(s.damage[0].end, at[4]);
}

// Bytes inserted between records (a bad copy): nothing written is lost.
TEST(Salvage, InsertedBytesLoseNothing) {
  const Recording r = sample_recording();
  const std::string good = encode_recording(r, "x");
  const std::vector<std::size_t> at = record_offsets(r);
  const std::string b = good.substr(0, at[3]) + std::string(200, '\x02') + good.substr(at[3]);
  const SalvagedRecording s = salvage_recording(b, "x");
  EXPECT_EQ(payloads(s.recording), payloads(r));
  ASSERT_EQ(s.damage.size(), 1u);
  EXPECT_EQ(s.damage[0].offset, at[3]);
  EXPECT_EQ(s.damage[0].end, at[3] + 200);
  // And after the end record: all kept, the stray bytes named.
  const SalvagedRecording t = salvage_recording(good + "xyz", "x");
  EXPECT_EQ(payloads(t.recording), payloads(r));
  ASSERT_EQ(t.damage.size(), 1u);
  EXPECT_TRUE(contains(t.damage[0].why, "3 stray bytes")) << t.damage[0].why;
}

// A stop (repair's, once its input went away under the mapping) ends the
// salvage as if the file ended there: asked before each record, and while
// it searches past damage, so 64 KiB of zeros (what a lost file reads as)
// are not searched to their end.
TEST(Salvage, AStopEndsItAsIfTheFileEndedThere) {
  const Recording r = sample_recording(10);
  const std::string good = encode_recording(r, "x");
  std::size_t kept = 0, asked = 0;
  const auto keep = [&](const RecordView&) { ++kept; };
  (void)salvage_records(good, "x", keep, [&] { return ++asked > 4; });
  EXPECT_EQ(kept, 4u);
  EXPECT_EQ(asked, 5u);

  const std::vector<std::size_t> at = record_offsets(r);
  const std::string zeros =
      good.substr(0, at[3]) + std::string(64 << 10, '\0') + good.substr(at[3]);
  kept = 0;
  EXPECT_EQ(salvage_records(zeros, "x", keep).recording.subject, "alice");
  EXPECT_EQ(kept, r.messages.size()) << "without a stop, the search finds every record";
  kept = 0;
  std::size_t asked_after_three = 0;
  const SalvagedRecording s =
      salvage_records(zeros, "x", keep, [&] { return kept == 3 && ++asked_after_three > 3; });
  EXPECT_EQ(kept, 3u);
  EXPECT_EQ(asked_after_three, 4u) << "once before record 4, then every 4 KiB of the search";
  EXPECT_FALSE(s.ended);
}

// Two damaged places far apart: each loses its own record.
TEST(Salvage, EachDamageLosesItsOwnRecord) {
  const Recording r = sample_recording(40);
  std::string b = encode_recording(r, "x");
  const std::vector<std::size_t> at = record_offsets(r);
  b[at[5] + kRecordHeaderBytes + 30] ^= 0x04;
  b[at[30] + kRecordHeaderBytes + 30] ^= 0x40;
  const SalvagedRecording s = salvage_recording(b, "x");
  EXPECT_EQ(payloads(s.recording), without(without(payloads(r), 30), 5));
  ASSERT_EQ(s.damage.size(), 2u);
  EXPECT_EQ(s.damage[0].offset, at[5]);
  EXPECT_EQ(s.damage[1].offset, at[30]);
  EXPECT_EQ(s.recording.frame_count(), 38u);
}

// Format 1 has no checksum to find the way back: what is before the damage.
TEST(Salvage, FormatOneKeepsWhatIsBeforeTheDamage) {
  const Recording r = sample_recording();
  std::string b = encode_recording(r, "x", 1);
  const std::vector<std::size_t> at = record_offsets(r, kRecordHeaderBytesV1);
  b[at[3]] = 9;  // an unknown kind
  const SalvagedRecording s = salvage_recording(b, "x");
  EXPECT_EQ(payloads(s.recording), first(payloads(r), 3));
  ASSERT_EQ(s.damage.size(), 1u);
  EXPECT_EQ(s.damage[0].end, b.size());
  EXPECT_FALSE(s.ended);
}

}  // namespace
}  // namespace restyle::io
