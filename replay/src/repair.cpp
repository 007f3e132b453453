// SPDX-License-Identifier: MIT
#include "restyle/replay/repair.hpp"

#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>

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

// Runs salvaged records through a Take as the recorder would, into `sum`:
// true for a record a native file keeps.
class Keeper {
 public:
  Keeper(Take& take, bool bvh, RepairSummary& sum) : take_(take), bvh_(bvh), sum_(sum) {}

  bool operator()(const io::RecordView& m) {
    // Every payload parses: salvage_records checked.
    const auto size = static_cast<int>(m.payload.size());
    if (m.kind == io::RecordKind::kSkeleton) {
      update_.ParseFromArray(m.payload.data(), size);
      take_.skeleton(update_, m.payload);
      ++sum_.other_records;
      return true;
    }
    if (m.kind == io::RecordKind::kFrame) {
      if (!take_.has_skeleton) {
        ++sum_.frames_without_skeleton;
        return false;
      }
      if (!take_.open()) {  // after its end of stream (a BVH's only)
        take_.leave_out(kAfterEnd);
        return false;
      }
      frame_.ParseFromArray(m.payload.data(), size);
      // A BVH holds one layout and increasing frames; a native file all.
      return take_.frame(frame_);
    }
    // A native file keeps what follows an end of stream too.
    if (bvh_) (void)take_.end_of_stream();
    ++sum_.other_records;
    return true;
  }

  // The take's counts into the summary, once every record went through.
  void count() const {
    sum_.frames = take_.sum.frames;
    sum_.first_frame_number = take_.sum.first_frame_number;
    sum_.last_frame_number = take_.sum.last_frame_number;
    sum_.gaps = take_.sum.gaps;
    sum_.missing = take_.sum.missing;
    sum_.not_in_bvh = take_.sum.ignored;
    sum_.not_in_bvh_why = not_recorded_reasons(take_.sum.left_out);
    sum_.held_bad = take_.sum.held_bad;
  }

 private:
  Take& take_;
  bool bvh_;
  RepairSummary& sum_;
  v1::SkeletonUpdate update_;
  v1::Frame frame_;
};

// Records written into the output between two writes of its buffer.
constexpr std::uint64_t kFlushEvery = 4096;

}  // namespace

std::uint64_t repairable_frames(std::string_view bytes, const std::string& path,
                                const std::function<bool()>& stop) {
  const io::Recording header = io::read_recording_header(bytes, path);
  Take take(header.subject, RecordFormat::kNative, 0);
  RepairSummary sum;
  Keeper keep(take, false, sum);
  io::salvage_records(
      bytes, path, [&](const io::RecordView& m) { keep(m); }, stop);
  keep.count();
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
  io::check_output_file(output);
  // A take of hours is gone through once, a record at a time: the input is
  // mapped, not read onto the heap, and each record kept is written out as
  // it is found, so memory does not grow with the file.
  io::MappedFile file(input);
  const std::string_view bytes = file.bytes();
  // The input truncated (or unreadable) under the repair: what it read is
  // not what the file holds now, so nothing is written; what is left of the
  // file can be repaired again.
  const auto lost = [&] {
    return io::FileError(
        input, 0,
        file.lost_error().reason() + "; nothing was written (repair what is left of it again)");
  };
  const io::Recording header = [&] {
    try {
      return io::read_recording_header(bytes, input);
    } catch (const io::FileError&) {
      if (file.lost()) throw lost();  // zeros where the header was
      throw;
    }
  }();
  RepairSummary sum;
  sum.input = input;
  sum.output = output;
  sum.bvh = is_bvh(output);
  // The frames go through what the recorder runs them through, so that a BVH
  // holds what the recorder would have written.
  Take take(header.subject, sum.bvh ? RecordFormat::kBvh : RecordFormat::kNative, 0);
  take.bvh_path = output;
  std::unique_ptr<io::RecordingWriter> out;
  if (!sum.bvh)
    out = std::make_unique<io::RecordingWriter>(output, header.subject, header.protocol_version);
  // However the repair ends short of its output, it leaves no partial one.
  struct DiscardUnlessFinished {
    std::unique_ptr<io::RecordingWriter>& out;
    bool finished = false;
    ~DiscardUnlessFinished() {
      if (out && !finished) out->discard();
    }
  } guard{out};
  Keeper keep(take, sum.bvh, sum);
  std::int64_t last_kept_us = 0;
  std::uint64_t written = 0;
  // A write that fails (a full disk) leaves nothing (the guard removes the
  // partial output), and the error is the output's alone: the writer's own
  // would offer its partial file to a repair.
  const auto failed_write = [&]() -> io::FileError {
    const int err = out->error();
    return io::FileError(output, 0,
                         std::string("cannot write: ") + std::strerror(err != 0 ? err : EIO) +
                             "; nothing was written");
  };
  io::SalvagedRecording s;
  try {
    s = io::salvage_records(
        bytes, input,
        [&](const io::RecordView& m) {
          // A record that read as zeros where the file went away under the
          // mapping is not written out; nor is anything after it.
          if (!file.readable(m.payload)) throw lost();
          if (keep(m) && out) {
            out->append(m.kind, m.received_us, m.payload);
            last_kept_us = m.received_us;
            if (++written % kFlushEvery == 0) out->flush();
          }
          file.release_before(static_cast<std::size_t>(m.payload.data() - bytes.data()));
        },
        [&] { return file.lost_from() != std::string_view::npos; });
  } catch (const io::FileError& e) {
    if (out && e.path() == output) throw failed_write();
    if (file.lost_from() != std::string_view::npos) throw lost();
    throw;
  }
  // The rest of the file read as zeros (damage, to salvage) once it went
  // away; a cut inside its last page faults nowhere, and the size says.
  if (file.lost() || s.stopped) throw lost();
  keep.count();
  sum.input_version = s.format_version;
  sum.ended = s.ended;
  sum.damage = s.damage;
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
  // Without --overwrite, a name another program took since the start is
  // kept too: the output takes the next free number, and says so.
  const io::Existing existing = overwrite ? io::Existing::kReplace : io::Existing::kKeep;
  if (sum.bvh) {
    try {
      sum.output = take.write_bvh(existing);
    } catch (const io::FileError& e) {
      // The BVH is written through a temporary file: nothing is left.
      throw io::FileError(output, 0, e.reason() + "; nothing was written");
    }
    sum.rows = take.rows();
    sum.held = take.sum.held;
    sum.frame_time_s = take.frame_time();
    return sum;
  }
  // The end record's time when it survived, else the last record's.
  try {
    sum.output = out->finish(s.ended ? s.recording.closed_us : last_kept_us, existing);
    guard.finished = true;
  } catch (const io::FileError&) {
    throw failed_write();
  }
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
    out += "; " + std::to_string(s.not_in_bvh) + " frames a BVH cannot hold (" + s.not_in_bvh_why +
           ")";
  if (s.held_bad > 0)
    out += "; " + std::to_string(s.held_bad) +
           " BVH rows hold the frame before over for frames with a NaN or infinity";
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
