// SPDX-License-Identifier: MIT
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "restyle/core/style_model.hpp"

namespace restyle {

// The live filter (DESIGN.md §The live filter): one frame in, one frame out,
// zero lookahead. An immutable LiveModel is shared by every subject; each
// subject owns a SubjectState sized once from the model. process() is
// noexcept and allocates nothing.

enum class FrameStatus : std::uint8_t {
  kRestyled,     // an offset was added (possibly while fading in or out)
  kPassThrough,  // the output equals the input
};

// Why a frame passed through unchanged.
enum class PassReason : std::uint8_t {
  kNone,
  kBypass,         // bypass is on (or the weight is 0)
  kNotConfident,   // no cycle recognised yet, or the performer stopped cycling
  kBadValues,      // a NaN or Inf in the input: passed through, state untouched
  kTimeBackwards,  // capture time not after the previous frame's: passed through, state untouched
  kNoStyle,        // no style is selected for the recognised action
};
const char* pass_reason_name(PassReason r);

// A StyleLibrary compiled for the live path: float matrices, every action's
// styles indexed. Building it allocates; using it does not.
struct LiveAction {
  std::string name;
  int steps_per_cycle = 2;
  int samples_per_step = 32;
  float step_mean_s = 0.5f;
  float step_period_s = 0.5f;
  float phi_mean = 1;             // mean Φ of the reference cycle, per second
  std::vector<float> reference;   // cycle_samples x channels, row major
  std::vector<float> parity_mid;  // K = 2: boundary parity reference
  std::vector<float> parity_dir;
  std::vector<float> boundary;  // steps_per_cycle x channels
  std::vector<std::string> styles;
  // Per style: cycle_samples x LiveModel::offset_index.size(), row major: Γ
  // on the channels some style moves only (the others are 0 in every style).
  std::vector<std::vector<float>> gamma;
  // The reference on the Φ channels only, channel-major for pose matching:
  // Φ channel i (LiveModel::phi_index[i]) holds phi_stride values, value j
  // being reference row j mod cycle_samples (the cycle twice and a bit, so
  // any window of rows is contiguous). Filled by LiveModel::compile.
  std::vector<float> phi_reference;
  int phi_stride = 0;
  // Per Φ channel: the middle of the reference's range and how far a pose
  // may be from it (179 degrees less half the range) for its difference to
  // every reference row to be inside a half turn, so that pose matching can
  // skip the wrap there (it would subtract 0 turns). Filled by LiveModel::compile.
  std::vector<float> phi_middle;
  std::vector<float> phi_near;
};

struct LiveOptions {
  float offset_cutoff_hz = 6.0f;  // causal low-pass on the applied offset (docs/QUALITY.md)
  float fade_s = 0.3f;            // crossfade time of every change
  float phi_smooth_hz = 6.0f;     // causal smoothing of the net velocity Φ
  float fade_in_s = 0.15f;        // how fast the offset comes in once a cycle is recognised
  float max_gap_s = 0.5f;         // a longer gap between frames restarts tracking
  float match_limit = 1.6f;       // rms z-distance above which the action is unknown
  float still_fraction = 0.25f;   // Φ below this share of the action's mean: not cycling
  float still_after_s = 0.5f;     // ... for this long: fade to pass-through
  // Pose matching runs about this often a subject (0 = on every frame): on
  // the frame nearest 1 / match_hz after the last match, so from 2/3 to 3/2
  // of it. An evenly stamped stream at up to 67.5 Hz is matched on every
  // frame, a 120 Hz one on every 3rd, a 240 Hz one on every 5th; in between,
  // the phase runs on at its tracked rate. Matching more often measured no
  // better (docs/QUALITY.md, "Capture rate"), and it is the larger part of a
  // frame's cost.
  float match_hz = 45.0f;
};

struct LiveModel {
  int channels = 0;
  std::vector<char> phi_channels;  // counted in Φ and in pose matching
  std::vector<int> phi_index;      // the same channels as indices, ascending
  std::vector<char> angle_channels;
  std::vector<float> inv_std;  // 1 / std of each channel (Φ normalisation)
  // The filter's state and arithmetic cover two subsets of the channels only
  // (docs/BENCHMARKS.md, stop 11): the Φ channels (phi_index), whose online
  // unwrap feeds Φ, pose matching and parity, and the channels some style's
  // Γ moves (offset_index), which carry the offset low-pass. Every other
  // channel is copied from input to output.
  std::vector<int> offset_index;  // ascending
  // Both subsets cut into chunks of up to four consecutive channels (a
  // joint's rotations are one), so that gathering them from a frame and
  // adding the offset back are a 16-byte copy a chunk rather than a load a
  // channel.
  struct LaneChunk {
    int channel = 0;    // first channel
    int lane = 0;       // its place in the subset
    int count = 0;      // 1..4 channels
    bool wide = false;  // the frame has 4 values from `channel` on
  };
  std::vector<LaneChunk> phi_chunks, offset_chunks;
  std::vector<float> phi_inv_std;             // inv_std on the Φ channels, in phi_index order
  std::vector<std::int32_t> phi_angle_lanes;  // -1 where that Φ channel is an angle, else 0
  std::vector<LiveAction> actions;
  LiveOptions options;
  // The two low-passes' coefficients (Φ then offset, b0 b1 b2 a1 a2 each)
  // designed once for frame intervals from 2^kCoefMinOctave s up to 1 s, in
  // kCoefCellsPerOctave cells an octave, each designed at its middle (within
  // 0.4 % of any interval in it): a frame finds its filters without a tan()
  // however irregular its intervals. Intervals outside are designed per
  // subject.
  static constexpr int kCoefMinOctave = -10;  // about 1 ms
  static constexpr int kCoefCellsPerOctave = 128;
  static constexpr int kCoefPerCell = 10;
  std::vector<double> coef_table;
  // The table's cell for an interval, -1 outside it.
  static int coef_cell(double dt) noexcept;
  // 1 / options.match_hz (0 when matching on every frame), worked out once.
  double match_interval_s = 0;

  // `options` are fixed here: the coefficient table and every array are
  // built from them, so change them only by compiling again.
  static LiveModel compile(const StyleLibrary& library, const LiveOptions& options = {});
  int find_action(const std::string& name) const;  // -1 when absent
  // Every style any action offers, without repeats.
  std::vector<std::string> style_names() const;
};

// What the filter did with one frame.
struct FrameResult {
  FrameStatus status = FrameStatus::kPassThrough;
  PassReason reason = PassReason::kNotConfident;
  int action = -1;   // index into LiveModel::actions, -1 when unknown
  float phase = 0;   // cycle phase in [0, 1)
  float weight = 0;  // the weight actually applied (after ramps and fades)
};

// Phase tracking of one action for one subject (internal to the filter).
struct ActionTrack {
  double phase = 0;    // canonical samples, [0, cycle_samples)
  double rate = 0;     // samples per second
  double match = 1e9;  // smoothed rms z-distance of the pose to the reference
  double pending = 0;  // phase correction still to be spread over frames
  float blend = 0;     // share of this action in the applied offset, 0..1
  int style = -1;      // the selected style's index in the action, -1 none (a setting)
  // The mix a style change crossfades out: up to kFromStyles styles (share
  // of the mix, index; -1: an empty slot, and what the shares leave of 1 is
  // no style). One style after a single change; a change in the middle of
  // another's crossfade starts from both. Two, to keep a track within 64
  // bytes (three made it 72: 1-3 % more time a frame, measured).
  static constexpr int kFromStyles = 2;
  float from_share[kFromStyles] = {0, 0};
  int from_style[kFromStyles] = {-1, -1};
  bool locked = false;
};
static_assert(sizeof(ActionTrack) <= 64,
              "a track is read on every frame: at most 64 bytes (1-3 % slower at 72)");

// Per-subject state, preallocated by make_subject_state().
struct SubjectState {
  // Filter internals; opaque to callers. Where the per-frame arrays are comes
  // first: the state's first 64 bytes tell prefetch_state every address it
  // needs.
  // `memory` is one block (P Φ channels, G offset channels): the offset
  // low-pass state z0 (G) and z1 (G), then a ring of the last 4 unwrapped
  // poses on the Φ channels (4 x P). The newest pose is where the next
  // frame's online unwrap starts from; the older ones serve boundary parity.
  std::vector<float> memory;
  std::vector<ActionTrack> tracks;  // one per action
  int phi_count = 0;                // P and G of the model the state was made for
  int offset_count = 0;
  int pose_head = 0;  // ring slot of the newest pose (0..3)

  // Settings (written by the control path between frames).
  std::string style;  // selected style name ("" = none)
  float target_weight = 1.0f;
  float ramp_s = 0.0f;  // how long the next weight change takes
  bool bypass = false;

  // More filter internals.
  std::vector<float> scratch;  // above 512 channels only: the frame's scratch
  float style_blend = 1;       // 0 -> 1 while a style change crossfades
  float style_ramp_s = 0;      // how long it takes (0: LiveOptions::fade_s)
  float bypass_gain = 1;       // 1 -> 0 while a bypass fades in
  std::int64_t last_time_us = 0;
  std::int64_t frames = 0;
  std::int64_t tracked = 0;  // frames since the last reset_motion (a gap, an end of stream, a new
                             // skeleton), this one counted
  bool has_prev = false;
  int action = -1;             // recognised action, -1 none
  float weight = 0;            // current ramped user weight
  float weight_from = 0;       // start of the running weight ramp
  float weight_ramp_t = 1;     // 0 -> 1 over the ramp
  float confidence = 0;        // 0..1 fade of the whole offset
  float phi_x[2] = {0, 0};     // Φ low-pass input history
  float phi_y[2] = {0, 0};     // Φ low-pass output history
  float phi_hist[2] = {0, 0};  // smoothed Φ at t-2, t-1
  double still_s = 0;          // how long Φ has stayed low
  double since_boundary_s = 1e9;
  int last_parity = -1;
  int boundaries = 0;  // boundaries confirmed since the last reset
  // The two low-passes' coefficients (b0 b1 b2 a1 a2) for an interval
  // outside LiveModel::coef_table, coef_dt, recomputed only when the
  // interval moves by more than 1 %.
  double coef_dt = 0;
  double phi_coef[5] = {0, 0, 0, 0, 0};
  double offset_coef[5] = {0, 0, 0, 0, 0};
  std::int64_t match_count = 0;  // frames pose matching was due on (LiveOptions::match_hz)
  double since_match_s = 0;      // capture time since the last of them
};

SubjectState make_subject_state(const LiveModel& model);
// Forgets the motion (as after a gap or a restart); keeps the settings.
void reset_motion(SubjectState& state) noexcept;
// Selects a style for the subject, ramped over `ramp_s`; false (and nothing
// changed) when no action of the model offers the style. Allocation-free
// for style names of up to 63 characters.
bool set_style(const LiveModel& model, SubjectState& state, const std::string& style, float weight,
               float ramp_s);

// True when none of `count` values is NaN or Inf (vectorised; what process() checks first).
bool all_finite(const float* values, int count) noexcept;

// A hint, with no effect on any result: asks the CPU to start bringing the
// parts of `state` the next process() reads and writes into the cache. A
// daemon serving a thousand subjects calls it for the next queued frame's
// subject while it restyles the current one (docs/BENCHMARKS.md).
void prefetch_state(const LiveModel& model, const SubjectState& state) noexcept;

// Restyles one frame. `in` and `out` hold model.channels values (may alias).
// Never throws, never allocates, never writes NaN. A state that was not made
// for `model` (make_subject_state of another) is not touched and the frame
// passes through (kPassThrough, kNotConfident).
FrameResult process(const LiveModel& model, SubjectState& state, std::int64_t capture_time_us,
                    const float* in, float* out) noexcept;

}  // namespace restyle
