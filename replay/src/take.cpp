// SPDX-License-Identifier: MIT
#include "take.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace restyle::replay {
namespace {

// A jump in frame numbers larger than this is not filled in a BVH (it would
// be a new take numbered far away, not lost frames); it is still reported.
constexpr std::uint64_t kMaxHeldRows = 100000;
constexpr int kMaxStyleChanges = 8;  // listed in the summary; more are counted

}  // namespace

Take::Take(std::string name_, RecordFormat format_, std::uint64_t max_frames_)
    : name(std::move(name_)), format(format_), max_frames(max_frames_) {
  sum.subject = name;
}

bool Take::skeleton(const v1::SkeletonUpdate& update, std::string_view raw) {
  std::string bytes = update.skeleton().SerializeAsString();
  if (has_skeleton && bytes == skeleton_bytes) {
    // A repeat (sources and the daemon re-announce every second).
  } else if (!has_skeleton) {
    try {
      skeleton_ = io::skeleton_from_proto(update.skeleton());
    } catch (const io::StreamError& e) {
      sum.note = std::string("an invalid skeleton was ignored: ") + e.what();
      return false;
    }
    has_skeleton = true;
    layout = skeleton_.layout_id();
    skeleton_bytes = std::move(bytes);
    nominal_hz = update.nominal_frame_rate_hz();
  } else if (sum.note.empty()) {
    std::uint64_t other = 0;
    try {
      other = io::skeleton_from_proto(update.skeleton()).layout_id();
    } catch (const io::StreamError&) {
    }
    const std::string when = sum.frames > 0 ? "after frame " + std::to_string(sum.last_frame_number)
                                            : "before the first frame";
    sum.note = other == layout
                   ? "the skeleton's offsets changed " + when + "; the BVH keeps the first ones"
                   : "the skeleton's layout changed " + when +
                         "; the BVH holds the first layout's frames only";
    skeleton_noted_at = sum.frames;
  }
  if (!has_skeleton || raw == last_update) return false;
  last_update = std::string(raw);
  return true;
}

bool Take::frame(const v1::Frame& f) {
  RecordSubjectSummary& s = sum;
  const std::uint64_t number = f.frame_number();
  const bool to_bvh = format == RecordFormat::kBvh;
  if (to_bvh) {
    // A BVH holds one layout, increasing frames and finite values only.
    const bool layout_ok = (f.skeleton_id() == 0 || f.skeleton_id() == layout) &&
                           f.channels_size() == skeleton_.channel_count();
    const auto finite = [](float v) { return std::isfinite(v); };
    if (!layout_ok) {
      leave_out(kOtherLayout);
      return false;
    }
    if (s.frames > 0 && number <= last_row) {
      leave_out(kOutOfOrder);
      return false;
    }
    if (!std::all_of(f.channels().begin(), f.channels().end(), finite)) {
      leave_out(kNotFinite);
      // Its row holds the frame before over, as a lost frame's does; it came,
      // so it is no gap in the numbers.
      if (s.frames > 0) {
        fill_gap_to(number);
        bvh->repeat(1);
        ++s.held_bad;
        last_row = number;
      }
      return false;
    }
    if (!bvh) bvh = std::make_unique<io::BvhWriter>(bvh_path, skeleton_);
  }
  fill_gap_to(number);
  if (to_bvh) {
    [[maybe_unused]] const bool added = bvh->add(f.channels().data());
    assert(added);  // its values were checked above
    last_row = number;
  }
  const std::int64_t capture_us = f.capture_time_us();
  if (s.frames > 0 && number > last_number && capture_us > last_capture_us)
    steps.add(FrameSteps::per_number_us(last_number, last_capture_us, number, capture_us) * 1e-6);
  last_number = number;
  last_capture_us = capture_us;
  if (s.frames == 0) s.first_frame_number = number;
  s.last_frame_number = std::max(s.last_frame_number, number);
  // Which styles the daemon applied, from which frame on.
  if (!f.style().empty()) any_style = true;
  if (s.frames == 0 || f.style() != last_style) {
    if (style_changes < kMaxStyleChanges) {
      style_list += (style_list.empty() ? "" : ", ") +
                    (f.style().empty() ? std::string("no style") : f.style()) + " from frame " +
                    std::to_string(number);
    } else if (style_changes == kMaxStyleChanges) {
      style_list += ", ...";
    }
    ++style_changes;
    last_style = f.style();
  }
  ++s.frames;
  if (max_frames > 0 && s.frames >= max_frames) full = true;
  return true;
}

void Take::fill_gap_to(std::uint64_t number) {
  RecordSubjectSummary& s = sum;
  const bool to_bvh = format == RecordFormat::kBvh;
  const std::uint64_t last = to_bvh ? last_row : s.last_frame_number;
  if (s.frames == 0 || number <= last + 1) return;
  const std::uint64_t missing = number - last - 1;
  ++s.gaps;
  s.missing += missing;
  if (to_bvh && missing <= kMaxHeldRows) {
    bvh->repeat(missing);
    s.held += missing;
  }
}

bool Take::restarts(const v1::Frame& f) const {
  return format == RecordFormat::kBvh && sum.frames > 0 &&
         f.frame_number() < sum.last_frame_number && f.capture_time_us() > last_capture_us;
}

bool Take::end_of_stream() {
  if (!open()) return false;  // the end of a take never seen, or one already over
  eos = true;
  sum.eos = true;
  return true;
}

double Take::frame_time() const {
  const double nominal = nominal_hz > 0 ? 1.0 / nominal_hz : 0;
  if (steps.count() == 0) return nominal > 0 ? nominal : 0.05;
  const double measured = steps.median();
  // The announced rate when the capture times agree with it (it is exact,
  // where the microsecond stamps round), else what the stamps say.
  if (nominal > 0 && std::fabs(nominal - measured) <= 0.01 * measured) return nominal;
  return measured;
}

std::string Take::write_bvh(io::Existing existing) {
  if (!bvh) throw io::FileError(bvh_path, 0, "cannot write: the BVH holds no frame");
  return bvh->finish(frame_time(), existing);
}

}  // namespace restyle::replay
