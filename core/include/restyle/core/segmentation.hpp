// SPDX-License-Identifier: MIT
#pragma once

#include <Eigen/Core>
#include <vector>

#include "restyle/core/motion.hpp"

namespace restyle {

// Per-channel statistics for normalising Φ (paper eq. 4: A is normalised).
struct ChannelStats {
  Eigen::VectorXd mean;
  Eigen::VectorXd std;  // population standard deviation (ddof 0)
};
ChannelStats channel_stats(const MotionMatrix& unwrapped);

// The sum of n values `stride` apart, added in numpy's order (numpy.sum over
// one axis): pairwise within blocks of 8,192 values, the blocks in turn.
double pairwise_sum(const double* a, Eigen::Index n, Eigen::Index stride);

// The channels Φ counts by default: every rotation channel except those of the
// root joint and of the first joint below it (global heading lives there).
// This is the channel set `eval/stylescore.py` scores on, so cycles found here
// are the cycles the scorer finds.
std::vector<char> default_phi_channels(const Skeleton& s);

struct PhiOptions {
  bool signed_sum = false;  // the paper's eq. 7 sums signed differences; they cancel
  double smooth_hz = 6.0;   // 2nd-order Butterworth, applied forwards and backwards
};

// Net velocity Φ of every frame (eq. 4-7), from unwrapped angles:
// z = (a - mean) / (std + 1e-6) on the chosen channels, v_t = sum |z_t - z_{t-1}|,
// v_0 = v_1, then zero-phase low-pass at `smooth_hz` (scipy.signal.filtfilt
// with its default odd padding). Clips too short to pad are left unsmoothed.
// Clips of 0 or 1 frame give Φ = 0 (the scorer raises on both). Allocates Φ.
Eigen::VectorXd net_velocity(const MotionMatrix& unwrapped, double fps,
                             const std::vector<char>& channels, const ChannelStats& stats,
                             const PhiOptions& options = {});

// 2nd-order Butterworth low-pass at `cutoff_hz` for a signal sampled at `fps`
// (scipy.signal.butter(2, cutoff / (fps / 2)), clipped at 0.99 of Nyquist).
struct Biquad {
  double b[3];
  double a[3];  // a[0] == 1
};
Biquad butter2_lowpass(double cutoff_hz, double fps);
// The same filter as scipy.signal.butter designs it, step by step through
// its zeros and poles (the closed form above can differ in the last bit):
// what Φ is smoothed with, so that minima of Φ that tie to the last bit fall
// where eval/stylescore.py finds them. To the bit where numpy's tan is
// glibc's and its complex products use FMA: on this machine kind (AVX-512)
// numpy's tan is SVML's, and with a 6 Hz cutoff 12, 15, 24, 60 and 144 fps
// still differ in the last bit (10, 20, 30, 120 fps agree; tested).
Biquad butter2_lowpass_scipy(double cutoff_hz, double fps);
// scipy.signal.filtfilt(b, a, x) with padtype 'odd', padlen 9, lfilter_zi.
// scipy raises for x.size() <= 9; here such a signal is returned unchanged
// (no smoothing), so a short clip still segments (into nothing) without throwing.
Eigen::VectorXd filtfilt(const Biquad& f, const Eigen::VectorXd& x);

// Step period in frames: the first clear autocorrelation peak of Φ between
// 0.2 s and 1.2 s (a later, often higher peak is the whole cycle). Exactly
// stylescore's step_period(): lags lo = int(0.2 fps) .. hi = min(n - 1,
// int(1.2 fps)); a peak is ac[t] >= ac[t-1], ac[t] > ac[t+1], ac[t] > 0.2 ac[0]
// for lo < t < hi - 1; without one, the first maximum of ac over [lo, hi).
// When hi <= lo (a clip shorter than the window; the scorer raises) lo is
// returned.
int step_period_frames(const Eigen::VectorXd& phi, double fps);

// Local minima of Φ at least `min_gap_frames` apart; of two minima closer
// than that, the lower one is kept.
std::vector<int> find_minima(const Eigen::VectorXd& phi, double min_gap_frames);

// Tells left steps from right ones (K = 2) by where a boundary pose falls on
// the line between the two mean boundary poses of a base-style reference.
struct ParityReference {
  Eigen::VectorXd mid;  // degrees, every channel (unused channels 0)
  Eigen::VectorXd dir;
  std::vector<char> channels;
};
// From the boundaries of a reference clip (at least 4, else throws
// std::runtime_error("too few steps for a reference")); the even-indexed
// boundaries define parity 0. Each parity's mean pose is circular (its first
// pose plus the mean wrapped deviation from it); mid = m1 + wrap(m0 - m1) / 2,
// dir = wrap(m0 - m1).
ParityReference make_parity_reference(const MotionMatrix& unwrapped,
                                      const std::vector<int>& boundaries,
                                      const std::vector<char>& channels);
// Signed score of one pose: > 0 is parity 0, <= 0 parity 1.
double parity_score(const ParityReference& ref, const double* pose);

// Boundaries with alternating parity: of two neighbours with the same parity,
// the weaker (smaller |score|) is taken for a spurious minimum and dropped.
struct LabelledBoundaries {
  std::vector<int> frames;
  std::vector<int> parity;  // 0 or 1, alternating
};
LabelledBoundaries label_boundaries(const MotionMatrix& unwrapped, const std::vector<int>& minima,
                                    const ParityReference& ref);

// A cycle of K steps: K + 1 boundary frames, the first of parity 0.
struct Cycle {
  std::vector<int> bounds;
};
// Every run of K + 1 consecutive labelled boundaries starting at parity 0
// (K = 1: every pair of neighbours, parity ignored). For K = 2 this is
// stylescore's (bb[i], bb[i+1], bb[i+2]) for lab[i] == 0. Throws
// std::invalid_argument for K < 1.
std::vector<Cycle> cycles_of(const LabelledBoundaries& b, int steps_per_cycle);

// One clip cut into cycles the way the scorer does it: Φ with the clip's own
// statistics, minima at least 0.6 step apart (the step from `step_period_s`,
// or the clip's own when <= 0), parity from `ref`. Without a reference
// (ref == nullptr) the minima are kept as they are and parities alternate
// from 0, e.g. to find a reference clip's own boundaries.
struct Segmentation {
  Eigen::VectorXd phi;
  std::vector<int> minima;
  LabelledBoundaries boundaries;
  std::vector<Cycle> cycles;
};
Segmentation segment(const MotionMatrix& unwrapped, double fps, const std::vector<char>& channels,
                     const ParityReference* ref, double step_period_s, int steps_per_cycle,
                     const PhiOptions& options = {});

}  // namespace restyle
