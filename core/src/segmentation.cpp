// SPDX-License-Identifier: MIT
#include "restyle/core/segmentation.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "restyle/core/angles.hpp"

namespace restyle {
namespace {

constexpr double kPi = 3.14159265358979323846;

// scipy.signal.filtfilt's default edge: 3 * max(len(a), len(b)) for a biquad.
constexpr int kFiltfiltPad = 9;

// One pass of scipy.signal.lfilter (direct form II transposed) starting from
// state `z`. The operations are ordered as in scipy's DOUBLE_filt so that the
// two agree to the last bit where the compiler does not contract them.
void lfilter_in_place(const Biquad& f, double z0, double z1, std::vector<double>& x) {
  for (double& xn : x) {
    const double y = z0 + f.b[0] * xn;
    z0 = z1 + xn * f.b[1] - y * f.a[1];
    z1 = xn * f.b[2] - y * f.a[2];
    xn = y;
  }
}

// numpy's pairwise_sum: up to 8 terms in turn; up to 128 in eight running
// sums joined as ((0+1)+(2+3))+((4+5)+(6+7)), then the rest in turn; more
// split in two at a multiple of 8 near the middle.
double pairwise(const double* a, Eigen::Index n, Eigen::Index stride) {
  if (n < 8) {
    double s = 0.;
    for (Eigen::Index i = 0; i < n; ++i) s += a[i * stride];
    return s;
  }
  if (n <= 128) {
    double r[8];
    for (int j = 0; j < 8; ++j) r[j] = a[j * stride];
    Eigen::Index i = 8;
    for (; i < n - (n % 8); i += 8)
      for (int j = 0; j < 8; ++j) r[j] += a[(i + j) * stride];
    double s = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < n; ++i) s += a[i * stride];
    return s;
  }
  Eigen::Index half = n / 2;
  half -= half % 8;
  return pairwise(a, half, stride) + pairwise(a + half * stride, n - half, stride);
}

}  // namespace

double pairwise_sum(const double* a, Eigen::Index n, Eigen::Index stride) {
  // numpy's reduction hands its loop 8,192 values at a time (its buffer) and
  // adds the blocks' pairwise sums in turn.
  constexpr Eigen::Index kBlock = 8192;
  double s = 0.;
  for (Eigen::Index i = 0; i < n; i += kBlock)
    s += pairwise(a + i * stride, std::min(kBlock, n - i), stride);
  return s;
}

ChannelStats channel_stats(const MotionMatrix& a) {
  const Eigen::Index n = a.rows();
  ChannelStats s;
  s.mean = Eigen::VectorXd::Zero(a.cols());
  s.std = Eigen::VectorXd::Zero(a.cols());
  if (n == 0) return s;
  // Two passes, as numpy's mean and std do (ddof 0): the one-pass formula
  // loses digits on channels with a large offset such as a root translation.
  // Summed in numpy's order over a column of the scorer's rotations (a
  // column-major array there), so that the two agree to the bit.
  std::vector<double> sq(static_cast<size_t>(n));
  for (Eigen::Index c = 0; c < a.cols(); ++c) {
    const double* col = a.data() + c;  // row major: a column is strided
    const double mean = pairwise_sum(col, n, a.cols()) / static_cast<double>(n);
    for (Eigen::Index t = 0; t < n; ++t) {
      const double d = a(t, c) - mean;
      sq[static_cast<size_t>(t)] = d * d;
    }
    s.mean[c] = mean;
    s.std[c] = std::sqrt(pairwise_sum(sq.data(), n, 1) / static_cast<double>(n));
  }
  return s;
}

std::vector<char> default_phi_channels(const Skeleton& s) {
  std::vector<char> out(static_cast<size_t>(s.channel_count()), 0);
  for (size_t j = 2; j < s.joints.size(); ++j) {
    const Joint& joint = s.joints[j];
    for (size_t k = 0; k < joint.channels.size(); ++k)
      if (is_rotation(joint.channels[k])) out[static_cast<size_t>(joint.first_channel) + k] = 1;
  }
  return out;
}

Eigen::VectorXd net_velocity(const MotionMatrix& a, double fps, const std::vector<char>& channels,
                             const ChannelStats& stats, const PhiOptions& options) {
  const Eigen::Index n = a.rows();
  Eigen::VectorXd v = Eigen::VectorXd::Zero(n);
  if (n < 2) return v;  // no difference exists; a still clip has Φ = 0
  std::vector<Eigen::Index> cols;
  for (Eigen::Index c = 0; c < a.cols(); ++c)
    if (channels[static_cast<size_t>(c)]) cols.push_back(c);
  // Eq. 4-7 on the normalised matrix. Each z is formed exactly as the scorer
  // forms it, (a - mean) / (std + 1e-6), before differencing; the 1e-6 keeps
  // a constant channel at z = 0 instead of dividing by zero.
  auto z = [&](Eigen::Index t, Eigen::Index c) {
    return (a(t, c) - stats.mean[c]) / (stats.std[c] + 1e-6);
  };
  for (Eigen::Index t = 1; t < n; ++t) {
    double sum = 0;
    for (Eigen::Index c : cols) {
      const double d = z(t, c) - z(t - 1, c);
      sum += options.signed_sum ? d : std::fabs(d);
    }
    v[t] = sum;
  }
  v[0] = v[1];
  return filtfilt(butter2_lowpass_scipy(options.smooth_hz, fps), v);
}

Biquad butter2_lowpass_scipy(double cutoff_hz, double fps) {
  // scipy.signal.butter(2, wn) step by step (buttap, lp2lp_zpk, bilinear_zpk,
  // zpk2tf at fs = 2): the analog poles -exp(+-i pi/4) scaled by the
  // pre-warped cutoff w, mapped to (4 + p) / (4 - p); the gain w^2 times
  // 1 / ((4 - p)(4 - conj p)). Complex products as numpy's vector loop forms
  // them on a machine with FMA (real: fma(ar, br, -ai bi), imag: fma(ar, bi,
  // ai br)); quotients as numpy's (Smith's rule).
  struct C {
    double r, i;
  };
  const auto mul = [](C a, C b) {
    return C{std::fma(a.r, b.r, -(a.i * b.i)), std::fma(a.r, b.i, a.i * b.r)};
  };
  const auto div = [](C a, C b) {
    if (std::fabs(b.r) >= std::fabs(b.i)) {
      const double rat = b.i / b.r, scl = 1.0 / (b.r + b.i * rat);
      return C{(a.r + a.i * rat) * scl, (a.i - a.r * rat) * scl};
    }
    const double rat = b.r / b.i, scl = 1.0 / (b.i + b.r * rat);
    return C{(a.r * rat + a.i) * scl, (a.i * rat - a.r) * scl};
  };
  const double wn = std::min(0.99, cutoff_hz / (fps / 2));
  const double w = 2 * 2.0 * std::tan(kPi * wn / 2.0);
  const double theta = kPi * 1 / 4;
  // The pole with positive imaginary part, and its conjugate.
  const C p0{-std::cos(theta) * w, std::sin(theta) * w}, p1{p0.r, -p0.i};
  const C z = div(C{4.0 + p0.r, p0.i}, C{4.0 - p0.r, -p0.i});
  const C q = mul(mul(C{1.0, 0.0}, C{4.0 - p0.r, -p0.i}), C{4.0 - p1.r, -p1.i});
  const double k = (w * w) * div(C{1.0, 0.0}, q).r;
  Biquad f;
  f.b[0] = k * 1.0;
  f.b[1] = k * 2.0;
  f.b[2] = k * 1.0;
  f.a[0] = 1.0;
  // poly of the conjugate pair (numpy.convolve's dot products, no FMA
  // there): 1, -(z + conj z), z conj z (real parts).
  f.a[1] = -z.r + -z.r;
  f.a[2] = (-z.r) * (-z.r) - (-z.i) * z.i;
  return f;
}

Biquad butter2_lowpass(double cutoff_hz, double fps) {
  // scipy designs the analog prototype pre-warped to fs = 2 and maps it with
  // the bilinear transform; for order 2 that reduces to the closed form below
  // with K = tan(pi * Wn / 2), Wn the cutoff as a fraction of Nyquist.
  const double wn = std::min(0.99, cutoff_hz / (fps / 2));
  const double k = std::tan(kPi * wn / 2);
  const double k2 = k * k;
  const double norm = 1.0 / (1.0 + std::sqrt(2.0) * k + k2);
  Biquad f;
  f.b[0] = k2 * norm;
  f.b[1] = 2.0 * f.b[0];
  f.b[2] = f.b[0];
  f.a[0] = 1.0;
  f.a[1] = 2.0 * (k2 - 1.0) * norm;
  f.a[2] = (1.0 - std::sqrt(2.0) * k + k2) * norm;
  return f;
}

Eigen::VectorXd filtfilt(const Biquad& f, const Eigen::VectorXd& x) {
  const int n = static_cast<int>(x.size());
  // scipy raises for len(x) <= padlen. A clip that short (under a third of a
  // second at 30 Hz) has no step to find anyway; it is returned unsmoothed so
  // that callers get a Φ of the right length instead of an exception.
  if (n <= kFiltfiltPad) return x;
  const int e = kFiltfiltPad;
  // padtype 'odd': point-reflect the first and last e samples about the ends.
  std::vector<double> ext(static_cast<size_t>(n + 2 * e));
  for (int i = 0; i < e; ++i) ext[static_cast<size_t>(i)] = 2 * x[0] - x[e - i];
  for (int i = 0; i < n; ++i) ext[static_cast<size_t>(e + i)] = x[i];
  for (int i = 0; i < e; ++i) ext[static_cast<size_t>(e + n + i)] = 2 * x[n - 1] - x[n - 2 - i];
  // lfilter_zi: the state of a filter that has seen a unit step forever,
  // solving (I - A^T) zi = b[1:] - a[1:] b[0] for the 2x2 companion matrix
  // as LAPACK's dgesv does (partial pivoting, the multiplier by the pivot's
  // reciprocal), so that the state is scipy's to the bit.
  double m00 = 1 + f.a[1], m01 = -1.0, m10 = f.a[2], m11 = 1.0;
  double c0 = f.b[1] - f.a[1] * f.b[0], c1 = f.b[2] - f.a[2] * f.b[0];
  if (std::fabs(m10) > std::fabs(m00)) {
    std::swap(m00, m10);
    std::swap(m01, m11);
    std::swap(c0, c1);
  }
  const double l =
      std::fabs(m00) >= std::numeric_limits<double>::min() ? m10 * (1.0 / m00) : m10 / m00;
  const double u11 = m11 + (-m01) * l;
  if (c0 != 0) c1 = c1 - c0 * l;
  if (c1 != 0) {
    c1 = c1 / u11;
    c0 = c0 - c1 * m01;
  }
  if (c0 != 0) c0 = c0 / m00;
  const double zi0 = c0, zi1 = c1;
  // Forward, then backward, each pass starting from the steady state of its
  // own first sample so that neither end rings.
  lfilter_in_place(f, zi0 * ext.front(), zi1 * ext.front(), ext);
  std::reverse(ext.begin(), ext.end());
  lfilter_in_place(f, zi0 * ext.front(), zi1 * ext.front(), ext);
  std::reverse(ext.begin(), ext.end());
  Eigen::VectorXd y(n);
  for (int i = 0; i < n; ++i) y[i] = ext[static_cast<size_t>(e + i)];
  return y;
}

int step_period_frames(const Eigen::VectorXd& phi, double fps) {
  const int n = static_cast<int>(phi.size());
  // int() truncation, as the scorer's int(0.2 * fps) and int(1.2 * fps).
  const int lo = static_cast<int>(0.2 * fps);
  const int hi = std::min(n - 1, static_cast<int>(1.2 * fps));
  // The scorer's argmax over an empty window raises; a clip that short has
  // no measurable period, and the shortest admissible step is returned.
  if (hi <= lo) return lo;
  // numpy's phi.mean(), summed in its order.
  const double mean =
      phi.size() > 0 ? pairwise_sum(phi.data(), phi.size(), 1) / static_cast<double>(phi.size())
                     : 0.0;
  // Autocorrelation of the mean-removed Φ (numpy.correlate 'full', the
  // non-negative lags), needed only up to lag hi.
  std::vector<double> ac(static_cast<size_t>(hi + 1), 0.0);
  for (int k = 0; k <= hi; ++k) {
    double s = 0;
    for (int i = 0; i + k < n; ++i) s += (phi[i + k] - mean) * (phi[i] - mean);
    ac[static_cast<size_t>(k)] = s;
  }
  auto at = [&ac](int t) { return ac[static_cast<size_t>(t)]; };
  // The first clear peak is one step; a later, often higher one is the cycle.
  for (int t = lo + 1; t < hi - 1; ++t)
    if (at(t) >= at(t - 1) && at(t) > at(t + 1) && at(t) > 0.2 * at(0)) return t;
  int best = lo;
  for (int t = lo + 1; t < hi; ++t)
    if (at(t) > at(best)) best = t;  // strict: the first maximum wins, as argmax
  return best;
}

std::vector<int> find_minima(const Eigen::VectorXd& phi, double min_gap_frames) {
  std::vector<int> idx;
  const int n = static_cast<int>(phi.size());
  for (int t = 1; t + 1 < n; ++t) {
    // A plateau's last frame counts as its minimum (<= before, < after).
    if (!(phi[t] <= phi[t - 1] && phi[t] < phi[t + 1])) continue;
    if (!idx.empty() && t - idx.back() < min_gap_frames) {
      // Too close to the last minimum: the lower one survives, and later
      // minima are measured from whichever survived.
      if (phi[t] < phi[idx.back()]) idx.back() = t;
      continue;
    }
    idx.push_back(t);
  }
  return idx;
}

ParityReference make_parity_reference(const MotionMatrix& a, const std::vector<int>& boundaries,
                                      const std::vector<char>& channels) {
  if (boundaries.size() < 4) throw std::runtime_error("too few steps for a reference");
  const Eigen::Index cols = a.cols();
  ParityReference ref;
  ref.mid = Eigen::VectorXd::Zero(cols);
  ref.dir = Eigen::VectorXd::Zero(cols);
  ref.channels = channels;
  // Circular mean of the even and of the odd boundary poses, each taken as
  // its first pose plus the mean wrapped deviation from it (so a channel
  // sitting on the +/-180 seam does not average to 0).
  auto parity_mean = [&](size_t first, Eigen::Index c) {
    const double p0 = a(boundaries[first], c);
    double sum = 0;
    int count = 0;
    for (size_t i = first; i < boundaries.size(); i += 2, ++count)
      sum += wrap_deg(a(boundaries[i], c) - p0);
    return p0 + sum / count;
  };
  for (Eigen::Index c = 0; c < cols; ++c) {
    if (!channels[static_cast<size_t>(c)]) continue;
    const double m0 = parity_mean(0, c);
    const double m1 = parity_mean(1, c);
    ref.mid[c] = m1 + wrap_deg(m0 - m1) / 2;
    ref.dir[c] = wrap_deg(m0 - m1);
  }
  return ref;
}

double parity_score(const ParityReference& ref, const double* pose) {
  // Projection of the pose, relative to the midpoint, on the line from the
  // parity-1 mean to the parity-0 mean.
  double s = 0;
  for (Eigen::Index c = 0; c < ref.mid.size(); ++c)
    if (ref.channels[static_cast<size_t>(c)]) s += wrap_deg(pose[c] - ref.mid[c]) * ref.dir[c];
  return s;
}

LabelledBoundaries label_boundaries(const MotionMatrix& a, const std::vector<int>& minima,
                                    const ParityReference& ref) {
  std::vector<double> s;
  s.reserve(minima.size());
  for (int t : minima) s.push_back(parity_score(ref, a.row(t).data()));
  std::vector<size_t> keep;
  for (size_t i = 0; i < s.size(); ++i) {
    if (!keep.empty() && (s[keep.back()] > 0) == (s[i] > 0)) {
      // Steps alternate; two same-sided neighbours mean one is a spurious
      // minimum, and the one less clearly on its side goes.
      if (std::fabs(s[i]) > std::fabs(s[keep.back()])) keep.back() = i;
      continue;
    }
    keep.push_back(i);
  }
  LabelledBoundaries out;
  for (size_t i : keep) {
    out.frames.push_back(minima[i]);
    out.parity.push_back(s[i] > 0 ? 0 : 1);
  }
  return out;
}

std::vector<Cycle> cycles_of(const LabelledBoundaries& b, int steps_per_cycle) {
  if (steps_per_cycle < 1) throw std::invalid_argument("steps_per_cycle must be at least 1");
  const size_t k = static_cast<size_t>(steps_per_cycle);
  std::vector<Cycle> out;
  for (size_t i = 0; i + k < b.frames.size(); ++i) {
    // K = 1 has no left and right: every step is a cycle. Otherwise a cycle
    // starts on parity 0, as the scorer's (bb[i], bb[i+1], bb[i+2]) for lab[i] == 0.
    if (k > 1 && b.parity[i] != 0) continue;
    Cycle c;
    c.bounds.assign(b.frames.begin() + static_cast<std::ptrdiff_t>(i),
                    b.frames.begin() + static_cast<std::ptrdiff_t>(i + k + 1));
    out.push_back(std::move(c));
  }
  return out;
}

Segmentation segment(const MotionMatrix& a, double fps, const std::vector<char>& channels,
                     const ParityReference* ref, double step_period_s, int steps_per_cycle,
                     const PhiOptions& options) {
  Segmentation s;
  s.phi = net_velocity(a, fps, channels, channel_stats(a), options);
  // The spacing is 0.6 of a step. A given period (the base reference's) is
  // kept as it is so that a restyle that breaks the rhythm scores worse
  // instead of being re-segmented at its own rhythm. Written as the scorer
  // writes it, period_s * fps, to round the same way.
  const double period_frames =
      step_period_s > 0 ? step_period_s * fps : static_cast<double>(step_period_frames(s.phi, fps));
  s.minima = find_minima(s.phi, 0.6 * period_frames);
  if (ref) {
    s.boundaries = label_boundaries(a, s.minima, *ref);
  } else {
    // Without a reference there is nothing to tell the sides apart with:
    // parities simply alternate from the first minimum.
    s.boundaries.frames = s.minima;
    for (size_t i = 0; i < s.minima.size(); ++i)
      s.boundaries.parity.push_back(static_cast<int>(i % 2));
  }
  s.cycles = cycles_of(s.boundaries, steps_per_cycle);
  return s;
}

}  // namespace restyle
