// SPDX-License-Identifier: MIT
#include "restyle/core/live_filter.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <iterator>

#include "restyle/core/angles.hpp"
#include "restyle/core/prefetch.hpp"
#include "restyle/core/segmentation.hpp"

namespace restyle {
namespace {

constexpr int kStackChannels = 512;  // see make_subject_state
constexpr int kRunSpare = 4;         // lanes past a subset that gather_chunks and add_chunks touch

constexpr double kPi = 3.14159265358979323846;

// The frame unchanged (in and out may alias).
inline void pass_through(const float* in, float* out, int channels) {
  if (in != out) std::memmove(out, in, sizeof(float) * static_cast<size_t>(channels));
}

// Floats of SubjectState::memory and (above kStackChannels channels) of
// SubjectState::scratch for P Φ channels and G offset channels.
size_t memory_floats(size_t p, size_t g) { return 4 * p + 2 * g; }
size_t scratch_floats(size_t p, size_t g) { return p + 2 * g + 2 * kRunSpare; }

// fmod(x, total) for total > 0, without the call within a turn or two: fmod
// is exact, so it is x itself for |x| < total, and x -/+ total one turn
// further out, where that subtraction is exact too (Sterbenz).
inline double fmod_turn(double x, double total) {
  if (x > -total && x < total) return x;
  if (x >= total && x < 2 * total) return x - total;
  if (x < -total && x > -2 * total) return x + total;
  return std::fmod(x, total);  // far out, exactly -total (-0), or NaN
}
double wrap_phase(double p, double total) {
  double r = fmod_turn(p, total);
  return r < 0 ? r + total : r;
}
// Signed difference a - b of two phases on a cycle of `total` samples.
double phase_diff(double a, double b, double total) {
  double d = fmod_turn(a - b, total);
  if (d >= total / 2) d -= total;
  if (d < -total / 2) d += total;
  return d;
}

// b0 b1 b2 a1 a2 of a biquad.
void fill_coef(const Biquad& f, double* coef) {
  coef[0] = f.b[0];
  coef[1] = f.b[1];
  coef[2] = f.b[2];
  coef[3] = f.a[1];
  coef[4] = f.a[2];
}

}  // namespace

const char* pass_reason_name(PassReason r) {
  switch (r) {
    case PassReason::kNone:
      return "none";
    case PassReason::kBypass:
      return "bypass";
    case PassReason::kNotConfident:
      return "not_confident";
    case PassReason::kBadValues:
      return "bad_values";
    case PassReason::kTimeBackwards:
      return "time_backwards";
    case PassReason::kNoStyle:
      return "no_style";
  }
  return "?";
}

LiveModel LiveModel::compile(const StyleLibrary& lib, const LiveOptions& options) {
  LiveModel m;
  m.options = options;
  // Options that would make the filter divide by zero fall back to defaults.
  const LiveOptions defaults;
  LiveOptions& opt = m.options;
  if (!(opt.offset_cutoff_hz > 0)) opt.offset_cutoff_hz = defaults.offset_cutoff_hz;
  if (!(opt.phi_smooth_hz > 0)) opt.phi_smooth_hz = defaults.phi_smooth_hz;
  if (!(opt.fade_s > 0)) opt.fade_s = defaults.fade_s;
  if (!(opt.fade_in_s > 0)) opt.fade_in_s = defaults.fade_in_s;
  if (!(opt.max_gap_s > 0)) opt.max_gap_s = defaults.max_gap_s;
  if (!(opt.match_hz >= 0) || !std::isfinite(opt.match_hz)) opt.match_hz = defaults.match_hz;
  // A hair (1e-4) under the interval: a stream at exactly 1.5 x match_hz
  // (67.5 Hz at 45) stamped in whole microseconds has steps rounded down
  // (14,814 of 14,814.8 us), which would miss the due time by 0.8 us on
  // every other frame and leave those frames unmatched.
  m.match_interval_s = opt.match_hz > 0 ? (1.0 - 1e-4) / opt.match_hz : 0.0;
  m.channels = lib.skeleton.channel_count();
  m.angle_channels.assign(static_cast<size_t>(m.channels), 0);
  for (int c : rotation_columns(lib.skeleton)) m.angle_channels[static_cast<size_t>(c)] = 1;
  m.inv_std.assign(static_cast<size_t>(m.channels), 1.0f);
  for (const ActionModel& a : lib.actions) {
    if (m.phi_channels.empty()) {
      // One Φ for every action (the first action's normalisation), so that
      // boundaries mean the same whichever action is being tracked.
      m.phi_channels = a.phi_channels;
      for (int c = 0; c < m.channels; ++c)
        m.inv_std[static_cast<size_t>(c)] = static_cast<float>(1.0 / a.channel_std[c]);
    }
    LiveAction la;
    la.name = a.name;
    la.steps_per_cycle = a.steps_per_cycle;
    la.samples_per_step = a.samples_per_step;
    la.step_mean_s = static_cast<float>(a.step_mean_s > 0 ? a.step_mean_s : a.step_period_s);
    la.step_period_s = static_cast<float>(a.step_period_s);
    la.reference.assign(a.reference_cycle.data(),
                        a.reference_cycle.data() + a.reference_cycle.size());
    la.boundary.assign(a.boundary_poses.data(), a.boundary_poses.data() + a.boundary_poses.size());
    la.parity_mid.assign(static_cast<size_t>(m.channels), 0.0f);
    la.parity_dir.assign(static_cast<size_t>(m.channels), 0.0f);
    if (a.steps_per_cycle == 2 && a.boundary_poses.rows() >= 2) {
      for (int c = 0; c < m.channels; ++c) {
        const double d = wrap_deg(a.boundary_poses(0, c) - a.boundary_poses(1, c));
        la.parity_dir[static_cast<size_t>(c)] = static_cast<float>(d);
        la.parity_mid[static_cast<size_t>(c)] = static_cast<float>(a.boundary_poses(1, c) + d / 2);
      }
    }
    // Mean Φ of the reference cycle in the live units (per second).
    const int rows = a.cycle_samples();
    double sum = 0;
    for (int r = 0; r < rows; ++r) {
      const int q = (r + 1) % rows;
      for (int c = 0; c < m.channels; ++c)
        if (m.phi_channels[static_cast<size_t>(c)])
          sum += std::fabs(wrap_deg(a.reference_cycle(q, c) - a.reference_cycle(r, c))) *
                 m.inv_std[static_cast<size_t>(c)];
    }
    const double cycle_s = la.step_mean_s * a.steps_per_cycle;
    la.phi_mean = static_cast<float>(cycle_s > 0 ? sum / cycle_s : 1.0);
    for (const StyleOffset& o : a.offsets) {
      la.styles.push_back(o.to_style);
      la.gamma.emplace_back(o.gamma.data(), o.gamma.data() + o.gamma.size());
    }
    m.actions.push_back(std::move(la));
  }
  if (m.phi_channels.empty()) m.phi_channels.assign(static_cast<size_t>(m.channels), 0);
  for (int c = 0; c < m.channels && c < static_cast<int>(m.phi_channels.size()); ++c)
    if (m.phi_channels[static_cast<size_t>(c)]) m.phi_index.push_back(c);
  for (int c : m.phi_index) {
    m.phi_inv_std.push_back(m.inv_std[static_cast<size_t>(c)]);
    m.phi_angle_lanes.push_back(m.angle_channels[static_cast<size_t>(c)] ? -1 : 0);
  }
  // The channels some style moves; Γ kept on those alone.
  const size_t C = static_cast<size_t>(m.channels);
  std::vector<char> moved(C, 0);
  for (const LiveAction& la : m.actions)
    for (const std::vector<float>& g : la.gamma)
      for (size_t i = 0; i < g.size() && C > 0; ++i)
        if (g[i] != 0) moved[i % C] = 1;
  for (size_t c = 0; c < C; ++c)
    if (moved[c]) m.offset_index.push_back(static_cast<int>(c));
  const auto chunks_of = [&m](const std::vector<int>& index) {
    std::vector<LaneChunk> chunks;
    for (size_t i = 0; i < index.size(); ++i) {
      LaneChunk* last = chunks.empty() ? nullptr : &chunks.back();
      if (!last || last->count == 4 || index[i] != last->channel + last->count) {
        chunks.push_back({index[i], static_cast<int>(i), 0, index[i] + 4 <= m.channels});
        last = &chunks.back();
      }
      ++last->count;
    }
    return chunks;
  };
  m.phi_chunks = chunks_of(m.phi_index);
  m.offset_chunks = chunks_of(m.offset_index);
  for (LiveAction& la : m.actions)
    for (std::vector<float>& g : la.gamma) {
      const size_t rows = C > 0 ? g.size() / C : 0;
      std::vector<float> compact;
      compact.reserve(rows * m.offset_index.size());
      for (size_t r = 0; r < rows; ++r)
        for (int c : m.offset_index) compact.push_back(g[r * C + static_cast<size_t>(c)]);
      g.swap(compact);
    }
  const int cells = -kCoefMinOctave * kCoefCellsPerOctave;
  m.coef_table.resize(static_cast<size_t>(cells) * kCoefPerCell);
  for (int k = 0; k < cells; ++k) {
    const int octave = kCoefMinOctave + k / kCoefCellsPerOctave;
    const double mid =
        std::ldexp(1.0 + (k % kCoefCellsPerOctave + 0.5) / kCoefCellsPerOctave, octave);
    double* row = m.coef_table.data() + static_cast<size_t>(k) * kCoefPerCell;
    fill_coef(butter2_lowpass(opt.phi_smooth_hz, 1.0 / mid), row);
    fill_coef(butter2_lowpass(opt.offset_cutoff_hz, 1.0 / mid), row + 5);
  }
  for (LiveAction& la : m.actions) {
    const int rows = la.steps_per_cycle * la.samples_per_step;
    la.phi_stride = 2 * rows + 16;
    la.phi_reference.assign(m.phi_index.size() * static_cast<size_t>(la.phi_stride), 0.0f);
    for (size_t i = 0; i < m.phi_index.size(); ++i)
      for (int j = 0; j < la.phi_stride && rows > 0; ++j)
        la.phi_reference[i * static_cast<size_t>(la.phi_stride) + static_cast<size_t>(j)] =
            la.reference[static_cast<size_t>(j % rows) * static_cast<size_t>(m.channels) +
                         static_cast<size_t>(m.phi_index[i])];
    // A pose within phi_near of phi_middle is within 179 degrees of every
    // value of the channel (and of every value a block of rows loads): the
    // degree to spare covers the rounding of the middle and of both
    // differences while the values are below 2^22 degrees (a float's step
    // there is 0.5); a channel with larger values is always wrapped.
    la.phi_middle.assign(m.phi_index.size(), 0.0f);
    la.phi_near.assign(m.phi_index.size(), -1.0f);
    for (size_t i = 0; i < m.phi_index.size() && rows > 0; ++i) {
      const float* v = la.phi_reference.data() + i * static_cast<size_t>(la.phi_stride);
      const auto [lo, hi] = std::minmax_element(v, v + la.phi_stride);
      const double half = 0.5 * (static_cast<double>(*hi) - *lo);
      const double largest =
          std::max(std::fabs(static_cast<double>(*lo)), std::fabs(static_cast<double>(*hi)));
      if (!std::isfinite(half) || half >= 179.0 || !(largest < 4194304.0))
        continue;  // never near: always wrapped
      la.phi_middle[i] = static_cast<float>(0.5 * (static_cast<double>(*hi) + *lo));
      la.phi_near[i] = static_cast<float>(179.0 - half);
    }
  }
  return m;
}

int LiveModel::coef_cell(double dt) noexcept {
  if (!(dt > 0)) return -1;
  std::uint64_t bits;
  std::memcpy(&bits, &dt, sizeof bits);
  const int octave =
      static_cast<int>((bits >> 52) & 0x7ff) - 1023;  // dt in [2^octave, 2^(octave+1))
  if (octave < kCoefMinOctave || octave >= 0) return -1;
  const int step = static_cast<int>((bits >> 45) & 127);  // the mantissa's top 7 bits
  static_assert(kCoefCellsPerOctave == 128, "the cell is the mantissa's top 7 bits");
  return (octave - kCoefMinOctave) * kCoefCellsPerOctave + step;
}

int LiveModel::find_action(const std::string& name) const {
  for (size_t i = 0; i < actions.size(); ++i)
    if (actions[i].name == name) return static_cast<int>(i);
  return -1;
}

std::vector<std::string> LiveModel::style_names() const {
  std::vector<std::string> out;
  for (const LiveAction& a : actions)
    for (const std::string& s : a.styles)
      if (std::find(out.begin(), out.end(), s) == out.end()) out.push_back(s);
  return out;
}

SubjectState make_subject_state(const LiveModel& model) {
  SubjectState s;
  const size_t p = model.phi_index.size(), g = model.offset_index.size();
  s.style.reserve(64);
  s.memory.assign(memory_floats(p, g), 0.0f);
  s.phi_count = static_cast<int>(p);
  s.offset_count = static_cast<int>(g);
  // Up to kStackChannels channels the per-frame scratch (the gathered Φ
  // input, the target offset, the offset) lives on process()'s stack: less
  // of each subject's state to bring into the cache every frame when a
  // daemon serves a thousand (docs/BENCHMARKS.md).
  if (model.channels > kStackChannels) s.scratch.assign(scratch_floats(p, g), 0.0f);
  s.tracks.assign(model.actions.size(), ActionTrack{});
  return s;
}

namespace {

// The parts of SubjectState::memory.
struct StateLanes {
  float* z0;    // G
  float* z1;    // G
  float* ring;  // 4 x P
};
StateLanes lanes_of(const SubjectState& s) noexcept {
  float* b = const_cast<float*>(s.memory.data());  // writable through a non-const state only
  const size_t g = static_cast<size_t>(s.offset_count);
  return {b, b + g, b + 2 * g};
}
// Ring slot `slot` (0..3) of P floats.
float* ring_slot(const StateLanes& l, int slot, int phi_count) noexcept {
  return l.ring + static_cast<size_t>(slot & 3) * static_cast<size_t>(phi_count);
}
void clear_lowpass(SubjectState& s) noexcept {
  const StateLanes l = lanes_of(s);
  std::fill(l.z0, l.z0 + 2 * s.offset_count, 0.0f);
}

}  // namespace

void reset_motion(SubjectState& s) noexcept {
  s.has_prev = false;
  s.action = -1;
  s.confidence = 0;
  s.still_s = 0;
  s.since_boundary_s = 1e9;
  s.last_parity = -1;
  s.boundaries = 0;
  s.since_match_s = 0;
  // The speed's low-pass and its last values start again as a new
  // subject's: carried over the gap, the reset frame's speed of 0 read as
  // a step boundary on the frame after it.
  s.tracked = 0;
  s.match_count = 0;
  std::fill(std::begin(s.phi_x), std::end(s.phi_x), 0.0f);
  std::fill(std::begin(s.phi_y), std::end(s.phi_y), 0.0f);
  std::fill(std::begin(s.phi_hist), std::end(s.phi_hist), 0.0f);
  // The offset comes back the way it does for a new subject: crossfaded in
  // from nothing (no style to fade out of).
  for (ActionTrack& t : s.tracks) {
    const int style = t.style;
    t = ActionTrack{};
    t.style = style;
  }
  s.style_blend = 0;
  s.style_ramp_s = 0;  // over fade_s, as for a new subject
  clear_lowpass(s);
}

namespace {

// The mix on screen, (1 - blend) x the mix crossfaded out + blend x the
// current style, becomes the mix to crossfade out; its largest
// kFromStyles shares are kept (a third style in a row of quick changes
// loses its share, the smallest, at once).
void start_crossfade(ActionTrack& t, float blend) noexcept {
  constexpr int kMax = ActionTrack::kFromStyles;
  int style[kMax + 1];
  float share[kMax + 1];
  int n = 0;
  const auto add = [&](int st, float sh) {
    if (st < 0 || !(sh > 0)) return;
    for (int k = 0; k < n; ++k)
      if (style[k] == st) {
        share[k] += sh;
        return;
      }
    style[n] = st;
    share[n] = sh;
    ++n;
  };
  add(t.style, blend);
  for (int k = 0; k < kMax; ++k) add(t.from_style[k], (1 - blend) * t.from_share[k]);
  for (int k = 0; k < kMax; ++k) {
    int big = -1;
    for (int j = 0; j < n; ++j)
      if (style[j] >= 0 && (big < 0 || share[j] > share[big])) big = j;
    t.from_style[k] = big < 0 ? -1 : style[big];
    t.from_share[k] = big < 0 ? 0.0f : share[big];
    if (big >= 0) style[big] = -1;
  }
}

}  // namespace

bool set_style(const LiveModel& model, SubjectState& s, const std::string& style, float weight,
               float ramp_s) {
  bool known = style.empty();
  for (const LiveAction& a : model.actions)
    known = known || std::find(a.styles.begin(), a.styles.end(), style) != a.styles.end();
  if (!known || !std::isfinite(weight) || !std::isfinite(ramp_s)) return false;
  if (style != s.style) {
    // Crossfade from the mix applied now to the new style: the old style
    // alone, or in the middle of another crossfade both of its styles at
    // their shares of the moment, so that nothing jumps.
    for (size_t i = 0; i < model.actions.size(); ++i) {
      const auto& st = model.actions[i].styles;
      const auto it = std::find(st.begin(), st.end(), style);
      ActionTrack& t = s.tracks[i];
      start_crossfade(t, s.style_blend);
      t.style = it == st.end() ? -1 : static_cast<int>(it - st.begin());
    }
    s.style_blend = 0;
    s.style_ramp_s = std::max(0.0f, ramp_s);
    s.style.assign(style);
  }
  s.weight_from = s.weight;
  s.target_weight = weight;
  s.ramp_s = std::max(0.0f, ramp_s);
  s.weight_ramp_t = 0;
  return true;
}

namespace {

int wrap_row(int k, int rows) {
  const int r = k % rows;
  return r < 0 ? r + rows : r;
}

typedef float F8 __attribute__((vector_size(32)));
typedef float F4 __attribute__((vector_size(16)));
typedef int I8 __attribute__((vector_size(32)));
typedef double D4 __attribute__((vector_size(32)));

// Unaligned loads and stores (by reference: no vector passed by value, no ABI question).
#define RESTYLE_LOAD8(v, p) std::memcpy(&(v), (p), sizeof(v))
#define RESTYLE_STORE8(p, v) std::memcpy((p), &(v), sizeof(v))

// One term of a pose distance: the angle difference x wrapped to a half turn
// (x - 360 round(x / 360), the rounding by the 1.5 * 2^23 trick, exact to the
// last bit for |x| up to thousands of degrees), in z units, squared. The same
// float operations in the lanes below and in the scalar remainder, except
// that the blocks' x86-64-v3 clone fuses multiply-adds (GCC's default
// contraction): on a host with FMA a row's distance from a block can differ
// in its last bits from the same row's from the scalar remainder. Only the
// nearest row and its neighbours' distances are used: the phase they give
// moves by a rounding error, unless two rows tie to the last bit.
constexpr float kRound = 12582912.0f;  // 1.5 * 2^23
constexpr float kInvTurn = 1.0f / 360.0f;
inline float wrapped_sq(float x, float sc) {
  const float k = (x * kInvTurn + kRound) - kRound;
  const float e = (x - k * 360.0f) * sc;
  return e * e;
}

// Squared z-distances of `pose` (the Φ channels) to 8 * B consecutive rows of the channel-major
// reference from row `start` on, over the Φ channels, summed in float, lane j
// of block b being row start + 8 b + j. Compiled for AVX2 too, picked at run time.
#define RESTYLE_POSE_TERM(acc, row)                  \
  do {                                               \
    F8 r_;                                           \
    RESTYLE_LOAD8(r_, row);                          \
    const F8 x_ = p - r_;                            \
    const F8 k_ = (x_ * kInvTurn + kRound) - kRound; \
    const F8 e_ = (x_ - k_ * 360.0f) * sc;           \
    acc += e_ * e_;                                  \
  } while (0)
// The same term for a channel whose pose is near the reference's range
// (LiveAction::phi_near): every difference is inside a half turn, where the
// wrap above rounds to 0 turns and subtracts 0, so leaving it out gives the
// same bits.
#define RESTYLE_POSE_TERM_NEAR(acc, row) \
  do {                                   \
    F8 r_;                               \
    RESTYLE_LOAD8(r_, row);              \
    const F8 e_ = (p - r_) * sc;         \
    acc += e_ * e_;                      \
  } while (0)

// 8 * B rows a block of lanes each (B = 1 or 3), each accumulator in its own
// register; each channel's term without the wrap when its pose is near the
// reference's range, which is the same value (a walk's joints always are).
#define RESTYLE_POSE_ROW(TERM, row) \
  do {                              \
    TERM(acc0, row);                \
    if constexpr (kBlocks == 3) {   \
      TERM(acc1, row + 8);          \
      TERM(acc2, row + 16);         \
    }                               \
  } while (0)
template <int kBlocks>
__attribute__((always_inline)) inline void pose_blocks(const LiveModel& m, const LiveAction& a,
                                                       const float* pose, int start, float* out) {
  const int n = static_cast<int>(m.phi_index.size());
  const float* w = m.phi_inv_std.data();
  const float* ref = a.phi_reference.data() + start;
  const size_t stride = static_cast<size_t>(a.phi_stride);
  const float* middle = a.phi_middle.data();
  const float* near = a.phi_near.data();
  F8 acc0 = {}, acc1 = {}, acc2 = {};
  for (int i = 0; i < n; ++i) {
    const float p = pose[i], sc = w[i];
    const float* row = ref + static_cast<size_t>(i) * stride;
    if (std::fabs(p - middle[i]) <= near[i])
      RESTYLE_POSE_ROW(RESTYLE_POSE_TERM_NEAR, row);
    else
      RESTYLE_POSE_ROW(RESTYLE_POSE_TERM, row);
  }
  RESTYLE_STORE8(out, acc0);
  if constexpr (kBlocks == 3) {
    RESTYLE_STORE8(out + 8, acc1);
    RESTYLE_STORE8(out + 16, acc2);
  }
}
#undef RESTYLE_POSE_ROW

__attribute__((target_clones("arch=x86-64-v3", "default"))) void pose_distances24(
    const LiveModel& m, const LiveAction& a, const float* pose, int start, float* out) {
  pose_blocks<3>(m, a, pose, start, out);
}
__attribute__((target_clones("arch=x86-64-v3", "default"))) void pose_distances8(
    const LiveModel& m, const LiveAction& a, const float* pose, int start, float* out) {
  pose_blocks<1>(m, a, pose, start, out);
}

// Squared z-distances of `pose` (on the Φ channels, in phi_index order) to
// `count` consecutive rows of an action's reference cycle from row `first` on
// (wrapped around the cycle), with wrapped angle differences: 24 or 8 rows at a time from the
// channel-major copy while the window stays inside it (it always does:
// start < rows, count <= rows + 2), the rest row by row. `out` has room for
// count + 23 values (the blocks write whole).
void pose_distances(const LiveModel& m, const LiveAction& a, const float* pose, int first,
                    int count, int rows, float* out) {
  const size_t C = static_cast<size_t>(m.channels);
  const int* idx = m.phi_index.data();
  const int n = static_cast<int>(m.phi_index.size());
  const float* w = m.phi_inv_std.data();
  int k = 0;
  if (a.phi_stride >= 2 * rows + 16) {
    const int start = wrap_row(first, rows);
    while (k < count) {
      if (count - k > 8 && start + k + 24 <= a.phi_stride) {
        pose_distances24(m, a, pose, start + k, out + k);
        k += 24;
      } else if (start + k + 8 <= a.phi_stride) {
        pose_distances8(m, a, pose, start + k, out + k);
        k += 8;
      } else {
        break;
      }
    }
    if (k > count) k = count;
  }
  for (; k < count; ++k) {
    const float* r0 = a.reference.data() + static_cast<size_t>(wrap_row(first + k, rows)) * C;
    float d = 0;
    for (int i = 0; i < n; ++i) d += wrapped_sq(pose[i] - r0[idx[i]], w[i]);
    out[k] = d;
  }
}

// Distance of `pose` to every sample of an action's reference cycle (rms of
// wrapped differences in z units over the Φ channels); the best sample with
// a parabolic refinement. Searches all samples, or +-window around `around`.
double match_phase(const LiveModel& m, const LiveAction& a, const float* pose, double around,
                   int window, double& best_dist) {
  const int rows = a.steps_per_cycle * a.samples_per_step;
  int lo = 0, hi = rows - 1;
  if (window > 0 && window * 2 + 1 < rows) {
    lo = static_cast<int>(std::lround(around)) - window;
    hi = lo + 2 * window;
  }
  // Samples lo - 1 .. hi + 1: the range and a neighbour on each side for the
  // parabolic refinement; computed a chunk at a time into a buffer on the stack.
  constexpr int kChunk = 96;
  float dist[kChunk + 24];
  double best = 1e300, d_prev = 0, d_next = 0;
  int best_k = 0;
  double d_before = 0;  // distance at the sample before the current one
  bool next_pending = false;
  const int count = hi - lo + 3;
  if (count <= kChunk) {
    // The common case, one chunk: the first minimum over lo..hi, its neighbours.
    pose_distances(m, a, pose, lo - 1, count, rows, dist);
    int bj = -1;
    float bf = HUGE_VALF;  // as 1e300: no finite distance is missed, inf and NaN never win
    for (int j = 1; j < count - 1; ++j)
      if (dist[j] < bf) {
        bf = dist[j];
        bj = j;
      }
    if (bj >= 0) {
      best = bf;
      best_k = lo - 1 + bj;
      d_prev = dist[bj - 1];
      d_next = dist[bj + 1];
    }
  }
  for (int base = 0; base < count && count > kChunk; base += kChunk) {
    const int n = std::min(kChunk, count - base);
    pose_distances(m, a, pose, lo - 1 + base, n, rows, dist);
    for (int j = 0; j < n; ++j) {
      const int k = lo - 1 + base + j;
      const double d = dist[j];
      if (next_pending) {  // the neighbour after the best sample so far
        d_next = d;
        next_pending = false;
      }
      if (k >= lo && k <= hi && d < best) {
        best = d;
        best_k = k;
        d_prev = d_before;
        next_pending = true;
      }
      d_before = d;
    }
  }
  double frac = 0;
  const double den = d_prev - 2 * best + d_next;
  if (den > 1e-12) frac = std::clamp(0.5 * (d_prev - d_next) / den, -0.5, 0.5);
  const int n = static_cast<int>(m.phi_index.size());
  best_dist = std::sqrt(best / std::max(1, n));
  return wrap_phase(best_k + frac, rows);
}

// The per-channel passes of process(), eight (or four, in double) channels
// at a time. Every lane does exactly the operations the scalar code did on
// its channel, in the same order (no fused multiply-add in either clone), so
// the output is the same bit for bit; sums and maxima across channels are
// left in channel order (the Φ sum) or are exact whatever the order (max).

// True when no value is NaN or Inf: no exponent field is all ones.
__attribute__((target_clones("avx2", "default"))) bool finite8(const float* v, int n) {
  const I8 expo = I8{} + 0x7f800000;
  I8 bad = {};
  int c = 0;
  for (; c + 8 <= n; c += 8) {
    I8 x;
    RESTYLE_LOAD8(x, v + c);
    bad |= (x & expo) == expo;
  }
  int any = 0;
  for (int j = 0; j < 8; ++j) any |= bad[j];
  for (; c < n; ++c) any |= !std::isfinite(v[c]);
  return any == 0;
}

// The online unwrap, on the Φ channels (gathered, in phi_index order): on
// angle channels (`angle`: -1 there) the step from the last unwrapped pose
// `last` to the input, wrapped to a half turn (x - 360 round(x / 360), as in
// pose matching: exact for steps within a half turn, where wrap_deg's
// (x + 180) - 180 rounds), is added to it; elsewhere the pose is the input.
// Measured from the unwrapped pose rather than the last input, the rounding
// of each step cannot add up over a long take. Returns the raw Φ: the sum of
// |step| / std over the angle channels, in float lanes.
inline float wrap_step(float x) {
  const float k = (x * kInvTurn + kRound) - kRound;
  return x - k * 360.0f;
}
__attribute__((target_clones("avx2", "default"))) double unwrap_frame(const std::int32_t* angle,
                                                                      const float* inv_std,
                                                                      const float* in,
                                                                      const float* last,
                                                                      float* pose, int n) {
  const I8 abs_mask = I8{} + 0x7fffffff;
  F8 phi_sum = {};
  int c = 0;
  for (; c + 8 <= n; c += 8) {
    F8 x, u, sc;
    I8 am;
    RESTYLE_LOAD8(x, in + c);
    RESTYLE_LOAD8(u, last + c);
    RESTYLE_LOAD8(sc, inv_std + c);
    RESTYLE_LOAD8(am, angle + c);
    const F8 step = x - u;
    const F8 k = (step * kInvTurn + kRound) - kRound;
    const F8 wrapped = step - k * 360.0f;
    I8 wi;
    std::memcpy(&wi, &wrapped, sizeof wi);
    wi &= abs_mask;
    F8 aw;
    std::memcpy(&aw, &wi, sizeof aw);
    const F8 zero = {};
    phi_sum += am != 0 ? aw * sc : zero;
    const F8 nu = am != 0 ? u + wrapped : x;
    RESTYLE_STORE8(pose + c, nu);
  }
  double phi_raw = 0;
  for (int j = 0; j < 8; ++j) phi_raw += phi_sum[j];
  for (; c < n; ++c) {
    if (angle[c]) {
      const float dk = wrap_step(in[c] - last[c]);
      pose[c] = last[c] + dk;
      phi_raw += std::fabs(dk) * inv_std[c];
    } else {
      pose[c] = in[c];
    }
  }
  return phi_raw;
}

// Row `phase` of a periodic cycle (rows x cols, row major), linear between
// neighbouring samples, added with weight `w` into `out`.
__attribute__((target_clones("avx2", "default"))) void add_cycle(const float* cycle, int rows,
                                                                 int cols, double phase, float w,
                                                                 float* out) {
  if (!std::isfinite(phase) || !std::isfinite(w)) return;
  const double p = wrap_phase(phase, rows);
  int i0 = static_cast<int>(p);
  if (i0 >= rows) i0 = rows - 1;
  const int i1 = (i0 + 1) % rows;
  const float u = static_cast<float>(p - i0);
  const float v = 1 - u;
  const float* r0 = cycle + static_cast<size_t>(i0) * static_cast<size_t>(cols);
  const float* r1 = cycle + static_cast<size_t>(i1) * static_cast<size_t>(cols);
  int c = 0;
  for (; c + 8 <= cols; c += 8) {
    F8 a0, a1, o;
    RESTYLE_LOAD8(a0, r0 + c);
    RESTYLE_LOAD8(a1, r1 + c);
    RESTYLE_LOAD8(o, out + c);
    o += w * (v * a0 + u * a1);
    RESTYLE_STORE8(out + c, o);
  }
  for (; c < cols; ++c) out[c] += w * (v * r0[c] + u * r1[c]);
}

// The chunks of a subset (LiveModel::LaneChunk) between a frame and the
// subset's compact lanes. A wide chunk moves four values whatever its count:
// gather_chunks may write up to 3 lanes past the subset (its buffer has
// kRunSpare more), add_chunks reads as many past the offset and writes the
// frame's own value back to the bit on the channels outside the chunk.
typedef std::int32_t I4 __attribute__((vector_size(16)));

void gather_chunks(const std::vector<LiveModel::LaneChunk>& chunks, const float* in,
                   float* lanes) noexcept {
  for (const LiveModel::LaneChunk& k : chunks) {
    if (k.wide) {
      std::memcpy(lanes + k.lane, in + k.channel, 4 * sizeof(float));
    } else {
      for (int j = 0; j < k.count; ++j) lanes[k.lane + j] = in[k.channel + j];
    }
  }
}

void add_chunks(const std::vector<LiveModel::LaneChunk>& chunks, const float* offset,
                float* out) noexcept {
  const I4 lane_of = {0, 1, 2, 3};
  for (const LiveModel::LaneChunk& k : chunks) {
    if (k.wide) {
      F4 x, o;
      std::memcpy(&x, out + k.channel, sizeof x);
      std::memcpy(&o, offset + k.lane, sizeof o);
      const F4 y = lane_of < k.count ? x + o : x;
      std::memcpy(out + k.channel, &y, sizeof y);
    } else {
      for (int j = 0; j < k.count; ++j) out[k.channel + j] += offset[k.lane + j];
    }
  }
}

// The offset low-pass (transposed direct form II in float, z0 of the G
// offset channels then z1), with the peaks of |target| and |offset| and whether every
// offset is finite. Eight channels at a time.
__attribute__((target_clones("avx2", "default"))) bool offset_lowpass(
    const double* coef, const float* target, float* z0, float* z1, float* offset, int n,
    float& target_peak, float& offset_peak) {
  const float b0 = static_cast<float>(coef[0]), b1 = static_cast<float>(coef[1]),
              b2 = static_cast<float>(coef[2]), a1 = static_cast<float>(coef[3]),
              a2 = static_cast<float>(coef[4]);
  const I8 abs_mask = I8{} + 0x7fffffff, expo = I8{} + 0x7f800000;
  F8 tp = {}, op = {};
  I8 bad = {};
  int c = 0;
  for (; c + 8 <= n; c += 8) {
    F8 x, za, zb;
    RESTYLE_LOAD8(x, target + c);
    RESTYLE_LOAD8(za, z0 + c);
    RESTYLE_LOAD8(zb, z1 + c);
    const F8 y = b0 * x + za;
    const F8 nz0 = b1 * x - a1 * y + zb;
    const F8 nz1 = b2 * x - a2 * y;
    RESTYLE_STORE8(z0 + c, nz0);
    RESTYLE_STORE8(z1 + c, nz1);
    RESTYLE_STORE8(offset + c, y);
    I8 xi, yi;
    std::memcpy(&xi, &x, sizeof xi);
    std::memcpy(&yi, &y, sizeof yi);
    xi &= abs_mask;
    yi &= abs_mask;
    F8 xa, ya;
    std::memcpy(&xa, &xi, sizeof xa);
    std::memcpy(&ya, &yi, sizeof ya);
    tp = tp < xa ? xa : tp;  // std::max(peak, |v|), lane by lane
    op = op < ya ? ya : op;
    bad |= (yi & expo) == expo;
  }
  float t = 0, o = 0;
  int any = 0;
  for (int j = 0; j < 8; ++j) {
    t = std::max(t, tp[j]);
    o = std::max(o, op[j]);
    any |= bad[j];
  }
  for (; c < n; ++c) {
    const float x = target[c];
    const float y = b0 * x + z0[c];
    z0[c] = b1 * x - a1 * y + z1[c];
    z1[c] = b2 * x - a2 * y;
    offset[c] = y;
    t = std::max(t, std::fabs(x));
    o = std::max(o, std::fabs(y));
    any |= !std::isfinite(y);
  }
  target_peak = t;
  offset_peak = o;
  return any == 0;
}

// Γ of the styles a crossfade takes out, at their shares of `gain`. Out of
// line: process() runs it only while a style change crossfades.
__attribute__((noinline)) void add_crossfaded_out(const LiveAction& a, const ActionTrack& t,
                                                  int rows, int G, double phase, float gain,
                                                  float* target) noexcept {
  for (int k = 0; k < ActionTrack::kFromStyles; ++k)
    if (const int style = t.from_style[k]; style >= 0)
      add_cycle(a.gamma[static_cast<size_t>(style)].data(), rows, G, phase, gain * t.from_share[k],
                target);
}

}  // namespace

bool all_finite(const float* values, int count) noexcept { return finite8(values, count); }

void prefetch_state(const LiveModel&, const SubjectState& s) noexcept {
  prefetch_lines<1>(&s, sizeof(SubjectState));
  // The low-pass state, then the two ring slots the next frame reads and overwrites.
  const size_t p = static_cast<size_t>(s.phi_count), g = static_cast<size_t>(s.offset_count);
  if (s.memory.size() >= memory_floats(p, g)) {
    const StateLanes l = lanes_of(s);
    prefetch_lines<1>(l.z0, 2 * g * sizeof(float));
    prefetch_lines<0>(ring_slot(l, s.pose_head, s.phi_count), p * sizeof(float));
    prefetch_lines<1>(ring_slot(l, s.pose_head + 3, s.phi_count), p * sizeof(float));
  }
  prefetch_lines<1>(s.tracks.data(), s.tracks.size() * sizeof(ActionTrack));
}

FrameResult process(const LiveModel& m, SubjectState& s, std::int64_t capture_time_us,
                    const float* in, float* out) noexcept {
  FrameResult r;
  const int C = m.channels;
  if (!finite8(in, C)) {
    // Pass through untouched; the state is not fed the bad frame.
    pass_through(in, out, C);
    r.reason = PassReason::kBadValues;
    return r;
  }
  if (s.has_prev && capture_time_us <= s.last_time_us) {
    pass_through(in, out, C);
    r.reason = PassReason::kTimeBackwards;
    return r;
  }
  const int P = static_cast<int>(m.phi_index.size()), G = static_cast<int>(m.offset_index.size());
  const size_t phi_n = static_cast<size_t>(P), offset_n = static_cast<size_t>(G);
  if (s.phi_count != P || s.offset_count != G ||
      s.memory.size() != memory_floats(phi_n, offset_n) || s.tracks.size() != m.actions.size() ||
      (C > kStackChannels && s.scratch.size() != scratch_floats(phi_n, offset_n))) {
    // A state made for another model (a caller's bug): never touched.
    pass_through(in, out, C);
    return r;
  }
  const LiveOptions& o = m.options;
  double dt = s.has_prev ? (capture_time_us - s.last_time_us) * 1e-6 : 0.0;
  if (dt > o.max_gap_s) {
    reset_motion(s);
    dt = 0;
  }
  ++s.frames;
  ++s.tracked;
  s.last_time_us = capture_time_us;

  // Online unwrap and the net velocity Φ (eq. 4-7, magnitudes, per second),
  // on the Φ channels gathered from the frame. Scratch for this frame: on
  // the stack for up to kStackChannels channels.
  float stack_phi[kStackChannels + kRunSpare], stack_target[kStackChannels];
  float stack_offset[kStackChannels + kRunSpare];
  float* const scratch = s.scratch.data();
  float* const phi_in = C <= kStackChannels ? stack_phi : scratch;
  float* const target = C <= kStackChannels ? stack_target : scratch + P + kRunSpare;
  float* const offset = C <= kStackChannels ? stack_offset : scratch + P + kRunSpare + G;
  const StateLanes lanes = lanes_of(s);
  const int* const phi_index = m.phi_index.data();
  gather_chunks(m.phi_chunks, in, phi_in);
  // The ring of the last 4 unwrapped poses: slot (pose_head + k) & 3 is k
  // frames back. This frame's pose goes into the oldest slot.
  const float* const last = ring_slot(lanes, s.pose_head, P);
  s.pose_head = (s.pose_head + 3) & 3;
  float* const pose = ring_slot(lanes, s.pose_head, P);
  double phi_raw = 0;
  if (s.has_prev) {
    phi_raw = unwrap_frame(m.phi_angle_lanes.data(), m.phi_inv_std.data(), phi_in, last, pose, P);
  } else {
    if (P > 0) std::memcpy(pose, phi_in, sizeof(float) * phi_n);
  }

  // The low-passes for this interval: from the model's table, or (outside
  // it) designed again only when the interval has moved by more than 1 %.
  const double* phi_coef = s.phi_coef;
  const double* offset_coef = s.offset_coef;
  const int cell = LiveModel::coef_cell(dt);
  if (cell >= 0 && m.coef_table.size() >= static_cast<size_t>(cell + 1) * LiveModel::kCoefPerCell) {
    phi_coef = m.coef_table.data() + static_cast<size_t>(cell) * LiveModel::kCoefPerCell;
    offset_coef = phi_coef + 5;
  } else if (dt > 0 && std::abs(dt - s.coef_dt) > 0.01 * dt) {
    fill_coef(butter2_lowpass(o.phi_smooth_hz, 1.0 / dt), s.phi_coef);
    fill_coef(butter2_lowpass(o.offset_cutoff_hz, 1.0 / dt), s.offset_coef);
    s.coef_dt = dt;
  }
  double phi_s = 0;
  if (dt > 0) {
    phi_raw /= dt;
    const double* c = phi_coef;
    phi_s = c[0] * phi_raw + c[1] * s.phi_x[0] + c[2] * s.phi_x[1] - c[3] * s.phi_y[0] -
            c[4] * s.phi_y[1];
    s.phi_x[1] = s.phi_x[0];
    s.phi_x[0] = static_cast<float>(phi_raw);
    s.phi_y[1] = s.phi_y[0];
    s.phi_y[0] = static_cast<float>(phi_s);
  }
  const bool first = !s.has_prev;
  s.has_prev = true;

  // Phase of every action from the pose: the nearest sample of its base
  // reference cycle, tracked by an alpha-beta filter so that the phase
  // advances smoothly and at the performer's own rate. Matching is due at
  // about match_hz (on this frame when it is nearer the due time than the
  // next one would be); in between, every phase runs on at its rate.
  s.since_match_s += dt;
  const bool due = first || s.since_match_s + 0.5 * dt >= m.match_interval_s;
  // The time since the last due frame: what a recognised action's
  // correction spans (another action's, matched on every other due frame,
  // spans two, still divided by one as it was by dt before).
  const double match_dt = s.since_match_s;
  if (due) {
    s.since_match_s = 0;
    ++s.match_count;
  }
  int best_action = -1;
  double best_match = 1e300;
  for (size_t ai = 0; ai < m.actions.size(); ++ai) {
    const LiveAction& a = m.actions[ai];
    ActionTrack& t = s.tracks[ai];
    const int rows = a.steps_per_cycle * a.samples_per_step;
    const double nominal_rate = a.samples_per_step / std::max(1e-3f, a.step_mean_s);
    if (t.rate <= 0) t.rate = nominal_rate;
    const double predicted = wrap_phase(t.phase + t.rate * dt, rows);
    // An action other than the recognised one is matched on every other
    // due frame only, its phase running on at its rate in between: half the
    // matching cost for two actions (docs/BENCHMARKS.md). Its match level
    // then takes two matches' smoothing at once (1 - 0.8^2), so a switch is
    // recognised as soon as before.
    const bool other = s.action >= 0 && static_cast<int>(ai) != s.action;
    if (t.locked && !first &&
        (!due || (other && ((s.match_count + static_cast<std::int64_t>(ai)) & 1) != 0))) {
      t.phase = predicted;
    } else {
      double dist = 0;
      const double measured =
          match_phase(m, a, pose, predicted, t.locked ? a.samples_per_step / 3 : 0, dist);
      if (!t.locked || first) {
        t.phase = measured;
        t.locked = true;
        t.match = dist;
      } else {
        const double e = phase_diff(measured, predicted, rows);
        // Gains of a critically damped tracker with a time constant of about
        // a quarter step: the phase follows the pose without its jitter.
        const double alpha = 0.35, beta = 0.04;
        t.phase = wrap_phase(predicted + alpha * e, rows);
        if (match_dt > 0)
          t.rate = std::clamp(t.rate + beta * e / match_dt, 0.5 * nominal_rate, 2.0 * nominal_rate);
        t.match += (other ? 0.36 : 0.2) * (dist - t.match);
      }
    }
    if (t.match < best_match) {
      best_match = t.match;
      best_action = static_cast<int>(ai);
    }
  }

  // Boundaries: minima of the smoothed Φ, confirmed one frame late and
  // known to lag by the smoothing filter's group delay; at a confirmed
  // boundary the phase of the current action is pulled towards the step
  // start its parity says.
  s.since_boundary_s += dt;
  if (dt > 0 && s.tracked > 3 && s.action >= 0) {
    const LiveAction& a = m.actions[static_cast<size_t>(s.action)];
    ActionTrack& t = s.tracks[static_cast<size_t>(s.action)];
    const bool minimum = s.phi_hist[0] <= s.phi_hist[1] && s.phi_hist[0] < phi_s;
    const double delay = dt + std::sqrt(2.0) / (2 * kPi * o.phi_smooth_hz);
    if (minimum && s.since_boundary_s - delay > 0.6 * a.step_period_s) {
      int parity = 0;
      if (a.steps_per_cycle == 2) {
        // The pose nearest the boundary in time: ~delay/dt frames back.
        const int back = std::clamp(static_cast<int>(std::lround(delay / dt)), 0, 3);
        const float* then = ring_slot(lanes, s.pose_head + back, P);
        double score = 0;
        for (int i = 0; i < P; ++i) {
          const size_t c = static_cast<size_t>(phi_index[i]);
          score += wrap_deg(then[i] - a.parity_mid[c]) * a.parity_dir[c];
        }
        parity = score > 0 ? 0 : 1;
      }
      const int rows = a.steps_per_cycle * a.samples_per_step;
      const double at_boundary = t.phase - t.rate * delay;
      const double e = phase_diff(parity * a.samples_per_step, at_boundary, rows);
      // Only small corrections are trusted: a large one means a spurious
      // minimum (extra shallow minima inside elderly steps). Trusting large
      // ones during the first boundaries was measured and made runs worse.
      if (std::fabs(e) < 0.35 * a.samples_per_step) t.pending += 0.5 * e;
      ++s.boundaries;
      s.since_boundary_s = delay;
      s.last_parity = parity;
    }
  }
  s.phi_hist[1] = s.phi_hist[0];
  s.phi_hist[0] = static_cast<float>(phi_s);
  for (size_t ai = 0; ai < m.actions.size(); ++ai) {
    ActionTrack& t = s.tracks[ai];
    const LiveAction& a = m.actions[ai];
    const int rows = a.steps_per_cycle * a.samples_per_step;
    const double take = t.pending * 0.3;  // spread the correction over a few frames
    t.phase = wrap_phase(t.phase + take, rows);
    t.pending -= take;
  }

  // Action recognition with hysteresis: switch only when another action
  // matches clearly better.
  if (s.action < 0 || (best_action >= 0 && best_action != s.action &&
                       best_match < 0.8 * s.tracks[static_cast<size_t>(s.action)].match))
    s.action = best_action;

  // Confidence: the pose is near a reference cycle and the body moves.
  bool cycling = s.action >= 0 && best_match < o.match_limit;
  if (s.action >= 0) {
    const LiveAction& a = m.actions[static_cast<size_t>(s.action)];
    if (dt > 0 && phi_s < o.still_fraction * a.phi_mean)
      s.still_s += dt;
    else if (dt > 0)
      s.still_s = 0;
    if (s.still_s > o.still_after_s) cycling = false;
  }
  const double fade_rate = dt / std::max(1e-3f, o.fade_s);
  const float conf_target = cycling ? 1.0f : 0.0f;
  // Either way it stops at its target: at full confidence the offset is
  // applied whole on every frame.
  if (conf_target > s.confidence)
    s.confidence =
        std::min(1.0f, s.confidence + static_cast<float>(dt / std::max(1e-3f, o.fade_in_s)));
  else
    s.confidence = std::max(conf_target, s.confidence - static_cast<float>(fade_rate));
  // The very first frame of a subject starts a third of the way in, so short
  // clips are styled from their first step; after a reset (a gap) the
  // offset fades in from zero like every other change. Either way the style
  // itself crossfades in from none, over fade_s or set_style's ramp_s:
  // starting it whole was tried and let the first, wrong phase guesses of
  // a run through (docs/QUALITY.md).
  if (first && cycling && s.frames == 1) s.confidence = 1.0f / 3;

  // Ramps of the user weight and the style crossfade.
  if (s.weight_ramp_t < 1) {
    s.weight_ramp_t =
        s.ramp_s > 0 ? std::min(1.0f, s.weight_ramp_t + static_cast<float>(dt / s.ramp_s)) : 1.0f;
    const float u = 0.5f - 0.5f * std::cos(static_cast<float>(kPi) * s.weight_ramp_t);
    s.weight = s.weight_from + (s.target_weight - s.weight_from) * u;
  } else {
    s.weight = s.target_weight;
  }
  // A style change crossfades over the requested ramp (over the fade time
  // when no ramp was asked for: a change is never a step); bypass fades too.
  const double style_rate = s.style_ramp_s > 0 ? dt / s.style_ramp_s : fade_rate;
  s.style_blend = std::min(1.0f, s.style_blend + static_cast<float>(style_rate));
  const float bypass_goal = s.bypass ? 0.0f : 1.0f;
  s.bypass_gain += std::clamp(bypass_goal - s.bypass_gain, static_cast<float>(-fade_rate),
                              static_cast<float>(fade_rate));
  const float bypass_gain = s.bypass_gain;
  for (size_t ai = 0; ai < m.actions.size(); ++ai) {
    ActionTrack& t = s.tracks[ai];
    const float goal = static_cast<int>(ai) == s.action ? 1.0f : 0.0f;
    t.blend +=
        std::clamp(goal - t.blend, static_cast<float>(-fade_rate), static_cast<float>(fade_rate));
    if (first) t.blend = goal;
  }

  // Γ at the tracked phase, led by the offset low-pass's group delay so the
  // filtered offset is not late; weighted by action blend, style crossfade,
  // confidence and the user's weight (eq. 13).
  std::fill(target, target + G, 0.0f);
  const double lp_delay = std::sqrt(2.0) / (2 * kPi * o.offset_cutoff_hz);
  float applied = 0;
  for (size_t ai = 0; ai < m.actions.size(); ++ai) {
    const ActionTrack& t = s.tracks[ai];
    if (t.blend <= 0) continue;
    const LiveAction& a = m.actions[ai];
    const int rows = a.steps_per_cycle * a.samples_per_step;
    const double ph = t.phase + t.rate * lp_delay;
    const float g = t.blend * s.confidence * s.weight * bypass_gain;
    const int now = t.style;
    if (now >= 0)
      add_cycle(a.gamma[static_cast<size_t>(now)].data(), rows, G, ph, g * s.style_blend, target);
    if (s.style_blend < 1) add_crossfaded_out(a, t, rows, G, ph, g * (1 - s.style_blend), target);
    if (static_cast<int>(ai) == s.action) {
      applied = g;
      r.phase = static_cast<float>(t.phase / rows);
    }
  }
  // Causal low-pass on the offset, not on the motion.
  float* const z0 = lanes.z0;
  float* const z1 = lanes.z1;
  float target_peak = 0, offset_peak = 0;
  bool finite = true;
  if (dt > 0) {
    finite = offset_lowpass(offset_coef, target, z0, z1, offset, G, target_peak, offset_peak);
  } else {
    // First frame: start the filter at rest on the current target.
    const Biquad f = butter2_lowpass(o.offset_cutoff_hz, 30.0);
    const double* b = f.b;
    const double* a = f.a;
    for (int c = 0; c < G; ++c) {
      const float x = target[c];
      offset[c] = x;
      // Steady state of the transposed direct form for a constant input x.
      z1[c] = static_cast<float>((b[2] - a[2]) * x);
      z0[c] = static_cast<float>((b[1] - a[1]) * x + z1[c]);
      target_peak = std::max(target_peak, std::fabs(x));
      offset_peak = std::max(offset_peak, std::fabs(x));
      finite = finite && std::isfinite(x);
    }
  }
  // Once nothing is asked for, the low-pass tail is cut below a thousandth
  // of a degree, so the output is the input again and says so.
  float peak = offset_peak;
  if ((target_peak == 0 && offset_peak < 1e-3f) || !finite) {
    // (When not finite: never publish NaN; drop the offset state and pass the frame through.)
    std::fill(offset, offset + G, 0.0f);
    clear_lowpass(s);
    peak = 0;
  }
  // out = in + offset on the offset channels, the input elsewhere (and
  // everywhere, to the bit, when there is no offset).
  pass_through(in, out, C);
  if (peak > 0) {
    std::fill(offset + G, offset + G + kRunSpare, 0.0f);  // read by add_chunks, never added
    add_chunks(m.offset_chunks, offset, out);
  }
  r.action = s.action;
  r.weight = applied;
  if (peak > 0) {
    r.status = FrameStatus::kRestyled;
    r.reason = PassReason::kNone;
  } else {
    r.status = FrameStatus::kPassThrough;
    r.reason = s.bypass ? PassReason::kBypass
               : s.action >= 0 && s.tracks[static_cast<size_t>(s.action)].style < 0
                   ? PassReason::kNoStyle
                   : PassReason::kNotConfident;
  }
  return r;
}

}  // namespace restyle
