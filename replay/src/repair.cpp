// SPDX-License-Identifier: MIT
#include "restyle/replay/repair.hpp"

#include <cstdio>
#include <filesystem>

#include "restyle/io/errors.hpp"
#include "restyle/io/stream.hpp"
#include "restyle/replay/player.hpp"

namespace restyle::replay {
namespace {

constexpr std::size_t kDamageLines = 8;

std::uint32_t version_of(const std::string& bytes) {
  std::uint32_t v = 0;
  for (int i = 0; i < 4 && 8 + static_cast<std::size_t>(i) < bytes.size(); ++i)
    v |= static_cast<std::uint32_t>(
             static_cast<unsigned char>(bytes[8 + static_cast<std::size_t>(i)]))
         << (8 * i);
  return v;
}

}  // namespace

RepairSummary repair_recording(const std::string& input, const std::string& output) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (input == output || fs::equivalent(input, output, ec))
    throw UsageError("repair: -o must name another file than " + input +
                     " (the damaged original is kept)");
  const std::string bytes = io::read_file(input);
  io::SalvagedRecording s = io::salvage_recording(bytes, input);
  RepairSummary sum;
  sum.input = input;
  sum.output = output;
  sum.input_version = version_of(bytes);
  sum.ended = s.ended;
  sum.damage = std::move(s.damage);
  io::Recording out;
  out.subject = s.recording.subject;
  out.protocol_version = s.recording.protocol_version;
  bool skeleton = false;
  v1::Frame frame;
  for (io::RecordedMessage& m : s.recording.messages) {
    if (m.kind == io::RecordKind::kSkeleton) skeleton = true;
    if (m.kind == io::RecordKind::kFrame) {
      if (!skeleton) {
        ++sum.frames_without_skeleton;
        continue;
      }
      frame.ParseFromString(m.payload);  // salvage checked that it parses
      const std::uint64_t number = frame.frame_number();
      if (sum.frames == 0) {
        sum.first_frame_number = number;
      } else if (number > sum.last_frame_number + 1) {
        ++sum.gaps;
        sum.missing += number - sum.last_frame_number - 1;
      }
      sum.last_frame_number = number;
      ++sum.frames;
    } else {
      ++sum.other_records;
    }
    out.messages.push_back(std::move(m));
  }
  if (sum.frames == 0) {
    std::string why = "no frame could be kept, so nothing was written";
    if (sum.frames_without_skeleton > 0)
      why += ": the skeleton record was lost and the " +
             std::to_string(sum.frames_without_skeleton) + " frames left cannot be read without it";
    else if (!sum.damage.empty())
      why += " (" + sum.damage.front().why + ")";
    throw io::FileError(input, 0, why);
  }
  // The end record's time when it survived, else the last record's.
  out.closed_us = s.ended ? s.recording.closed_us : out.messages.back().received_us;
  io::write_recording(output, out);
  return sum;
}

std::string format_repair(const RepairSummary& s) {
  char b[512];
  std::snprintf(b, sizeof b, "%s -> %s: %llu frames (%llu..%llu) and %llu other records written",
                s.input.c_str(), s.output.c_str(), static_cast<unsigned long long>(s.frames),
                static_cast<unsigned long long>(s.first_frame_number),
                static_cast<unsigned long long>(s.last_frame_number),
                static_cast<unsigned long long>(s.other_records));
  std::string out = b;
  if (s.gaps > 0)
    out += "; " + std::to_string(s.gaps) + (s.gaps == 1 ? " gap, " : " gaps, ") +
           std::to_string(s.missing) + " frame numbers missing";
  if (s.damage.empty()) {
    out += s.input_version < io::kRecordingFormatVersion
               ? "; the file was whole (format " + std::to_string(s.input_version) +
                     ", now written as format " + std::to_string(io::kRecordingFormatVersion) + ")"
               : "; the file was whole, nothing was lost";
  } else {
    out += "; " + std::to_string(s.damage.size()) +
           (s.damage.size() == 1 ? " damaged place" : " damaged places");
  }
  if (s.frames_without_skeleton > 0)
    out += "; " + std::to_string(s.frames_without_skeleton) +
           " frames before the first skeleton left were dropped";
  if (!s.ended) out += "; the end record was missing";
  out += "\n";
  for (std::size_t i = 0; i < s.damage.size() && i < kDamageLines; ++i) {
    const io::RecordingDamage& d = s.damage[i];
    out +=
        "  bytes " + std::to_string(d.offset) + ".." + std::to_string(d.end) + ": " + d.why + "\n";
  }
  if (s.damage.size() > kDamageLines)
    out += "  ... and " + std::to_string(s.damage.size() - kDamageLines) + " more\n";
  return out;
}

}  // namespace restyle::replay
