// SPDX-License-Identifier: MIT
#include "restyle/replay/repair.hpp"

#include <cctype>
#include <cstdio>
#include <filesystem>

#include "restyle/io/bvh.hpp"
#include "restyle/io/errors.hpp"
#include "restyle/io/stream.hpp"
#include "restyle/replay/player.hpp"
#include "take.hpp"

namespace restyle::replay {
namespace {

constexpr std::size_t kDamageLines = 8;

bool is_bvh(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  return ext.size() == 4 && std::tolower(static_cast<unsigned char>(ext[1])) == 'b' &&
         std::tolower(static_cast<unsigned char>(ext[2])) == 'v' &&
         std::tolower(static_cast<unsigned char>(ext[3])) == 'h';
}

// Runs the salvaged messages through a Take as the recorder would, into
// `sum` and, when `out` is given, the messages a native file keeps.
void keep(const io::SalvagedRecording& s, bool bvh, Take& take, RepairSummary& sum,
          io::Recording* out) {
  v1::SkeletonUpdate update;
  v1::Frame frame;
  for (const io::RecordedMessage& m : s.recording.messages) {
    // Every payload parses: salvage_recording checked.
    if (m.kind == io::RecordKind::kSkeleton) {
      update.ParseFromString(m.payload);
      take.skeleton(update, m.payload);
      ++sum.other_records;
    } else if (m.kind == io::RecordKind::kFrame) {
      if (!take.has_skeleton) {
        ++sum.frames_without_skeleton;
        continue;
      }
      if (!take.open()) {  // after its end of stream (a BVH's only)
        ++take.sum.ignored;
        continue;
      }
      frame.ParseFromString(m.payload);
      // A BVH holds one layout and increasing frames; a native file all.
      if (!take.frame(frame)) continue;
    } else {
      // A native file keeps what follows an end of stream too.
      if (bvh) (void)take.end_of_stream();
      ++sum.other_records;
    }
    if (out) out->messages.push_back(m);
  }
  sum.frames = take.sum.frames;
  sum.first_frame_number = take.sum.first_frame_number;
  sum.last_frame_number = take.sum.last_frame_number;
  sum.gaps = take.sum.gaps;
  sum.missing = take.sum.missing;
  sum.not_in_bvh = take.sum.ignored;
}

}  // namespace

std::uint64_t repairable_frames(const io::SalvagedRecording& salvaged) {
  Take take(salvaged.recording.subject, RecordFormat::kNative, 0);
  RepairSummary sum;
  keep(salvaged, false, take, sum, nullptr);
  return sum.frames;
}

RepairSummary repair_recording(const std::string& input, const std::string& output,
                               bool overwrite) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (input == output || fs::equivalent(input, output, ec))
    throw UsageError("repair: -o must name another file than " + input +
                     " (the damaged original is kept)");
  // A repair runs after something went wrong: it must not cost another take.
  if (!overwrite && fs::exists(output, ec))
    throw io::FileError(output, 0, "exists and is kept; give another name, or --overwrite");
  io::SalvagedRecording s = io::salvage_recording(io::read_file(input), input);
  RepairSummary sum;
  sum.input = input;
  sum.output = output;
  sum.input_version = s.format_version;
  sum.ended = s.ended;
  sum.damage = s.damage;
  sum.bvh = is_bvh(output);
  // The frames go through what the recorder runs them through, so that a BVH
  // holds what the recorder would have written.
  Take take(s.recording.subject, sum.bvh ? RecordFormat::kBvh : RecordFormat::kNative, 0);
  take.bvh_path = output;
  io::Recording out;
  out.subject = s.recording.subject;
  out.protocol_version = s.recording.protocol_version;
  keep(s, sum.bvh, take, sum, sum.bvh ? nullptr : &out);
  if (sum.frames == 0) {
    std::string why = "no frame could be kept, so nothing was written";
    if (sum.frames_without_skeleton > 0)
      why += ": the skeleton record was lost and the " +
             std::to_string(sum.frames_without_skeleton) + " frames left cannot be read without it";
    else if (sum.not_in_bvh > 0)
      why += ": a BVH cannot hold any of its " + std::to_string(sum.not_in_bvh) + " frames";
    else if (!sum.damage.empty())
      why += " (" + sum.damage.front().why + ")";
    throw io::FileError(input, 0, why);
  }
  if (sum.bvh) {
    take.write_bvh(io::Existing::kReplace);
    sum.rows = take.rows();
    sum.held = take.sum.held;
    sum.frame_time_s = take.frame_time();
    return sum;
  }
  // The end record's time when it survived, else the last record's.
  out.closed_us = s.ended ? s.recording.closed_us : out.messages.back().received_us;
  io::write_recording(output, out);
  return sum;
}

std::string format_repair(const RepairSummary& s) {
  char b[512];
  if (s.bvh)
    std::snprintf(b, sizeof b, "%s -> %s: %llu frames (%llu..%llu) in %llu BVH rows at %.4g Hz",
                  s.input.c_str(), s.output.c_str(), static_cast<unsigned long long>(s.frames),
                  static_cast<unsigned long long>(s.first_frame_number),
                  static_cast<unsigned long long>(s.last_frame_number),
                  static_cast<unsigned long long>(s.rows),
                  s.frame_time_s > 0 ? 1.0 / s.frame_time_s : 0.0);
  else
    std::snprintf(b, sizeof b, "%s -> %s: %llu frames (%llu..%llu) and %llu other records written",
                  s.input.c_str(), s.output.c_str(), static_cast<unsigned long long>(s.frames),
                  static_cast<unsigned long long>(s.first_frame_number),
                  static_cast<unsigned long long>(s.last_frame_number),
                  static_cast<unsigned long long>(s.other_records));
  std::string out = b;
  if (s.gaps > 0) {
    out += "; " + std::to_string(s.gaps) + (s.gaps == 1 ? " gap, " : " gaps, ") +
           std::to_string(s.missing) + " frame numbers missing";
    if (s.bvh) out += " (" + std::to_string(s.held) + " rows filled by holding the frame before)";
  }
  if (s.not_in_bvh > 0)
    out += "; " + std::to_string(s.not_in_bvh) +
           " frames a BVH cannot hold (another layout, or not after the frame before)";
  if (s.damage.empty()) {
    out += s.bvh ? std::string("; the file was whole")
           : s.input_version < io::kRecordingFormatVersion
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
