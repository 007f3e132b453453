// SPDX-License-Identifier: MIT
//
// Style library files.
//
// Layout (every integer little-endian, whatever the host):
//
//   offset  size  field
//        0     8  magic "RSTYLIB\n" (the newline catches text-mode mangling,
//                 as PNG's signature does)
//        8     4  uint32 format version (1)
//       12     8  uint64 payload length in bytes
//       20     4  uint32 CRC-32 of the payload (IEEE 802.3 / zlib polynomial)
//       24     n  payload: a restyle.v1.StyleLibraryFile protobuf message
//
// The file ends exactly after the payload. The version lives outside the
// payload so that a future format may change the payload entirely and still
// be recognised and rejected by name; the CRC exists because protobuf happily
// parses many corrupted byte strings into a valid-looking message.
#include "restyle/io/model_file.hpp"

#include <algorithm>
#include <array>
#include <climits>
#include <cmath>
#include <cstdio>
#include <set>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "restyle/io/checksum.hpp"
#include "restyle/io/errors.hpp"
#include "restyle/library.pb.h"

namespace restyle::io {
namespace {

constexpr std::string_view kMagic{"RSTYLIB\n", 8};
static_assert(kMagic.size() + 4 + 8 + 4 == kLibraryHeaderBytes);

void put_le(std::string& out, std::uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xFFu));
}

std::uint64_t get_le(std::string_view in, std::size_t at, int bytes) {
  std::uint64_t v = 0;
  for (int i = 0; i < bytes; ++i)
    v |= static_cast<std::uint64_t>(static_cast<unsigned char>(in[at + i])) << (8 * i);
  return v;
}

std::string hex(std::uint64_t v, int digits) {
  char buf[24];
  std::snprintf(buf, sizeof buf, "0x%0*llx", digits, static_cast<unsigned long long>(v));
  return buf;
}

std::string fixed(double v, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

// ---------------------------------------------------------------------------
// Validation. One set of rules for the in-memory model, applied before saving
// and after loading, so that what save accepts load accepts and vice versa.

class Validator {
 public:
  explicit Validator(std::string path) : path_(std::move(path)) {}

  [[noreturn]] void fail(const std::string& what) const {
    throw FileError(path_, 0, "invalid library: " + what);
  }

  void skeleton(const Skeleton& s) const {
    if (s.joints.empty()) fail("the skeleton has no joints");
    if (s.up_axis < 0 || s.up_axis > 2)
      fail("skeleton up axis is " + std::to_string(s.up_axis) + ", expected 0, 1 or 2 (X, Y, Z)");
    std::set<std::string> names;
    int channel = 0;
    for (std::size_t i = 0; i < s.joints.size(); ++i) {
      const Joint& j = s.joints[i];
      const std::string at = "joint " + std::to_string(i) + " '" + j.name + "'";
      if (j.name.empty()) fail("joint " + std::to_string(i) + " has no name");
      if (!names.insert(j.name).second) fail(at + ": the name is used by an earlier joint too");
      // Parents before children is what lets kinematics run in one pass.
      if (j.parent < -1 || j.parent >= static_cast<int>(i))
        fail(at + ": parent " + std::to_string(j.parent) + " is neither -1 nor an earlier joint");
      if (!j.offset.allFinite()) fail(at + ": offset is not finite");
      if (!j.end_site.allFinite()) fail(at + ": end site is not finite");
      for (const Eigen::Vector3d& e : j.extra_end_sites)
        if (!e.allFinite()) fail(at + ": an extra end site is not finite");
      unsigned seen = 0;
      for (Channel c : j.channels) {
        if (static_cast<unsigned>(c) > static_cast<unsigned>(Channel::kZrotation))
          fail(at + ": unknown channel " + std::to_string(static_cast<unsigned>(c)));
        const auto bit = 1u << static_cast<unsigned>(c);
        // A repeated axis would make the joint's Euler order meaningless.
        if (seen & bit) fail(at + ": channel " + channel_name(c) + " is listed twice");
        seen |= bit;
      }
      if (j.first_channel != channel)
        fail(at + ": first channel is " + std::to_string(j.first_channel) + ", expected " +
             std::to_string(channel) + " (the channels of the joints before it)");
      channel += static_cast<int>(j.channels.size());
    }
    if (channel == 0) fail("the skeleton has no channels");
  }

  void library(const StyleLibrary& lib) const {
    skeleton(lib.skeleton);
    if (lib.actions.empty()) fail("it holds no actions");
    std::set<std::string> names;
    for (const ActionModel& a : lib.actions) {
      if (a.name.empty()) fail("an action has no name");
      if (!names.insert(a.name).second) fail("action '" + a.name + "' appears twice");
      action(lib.skeleton, a);
    }
  }

 private:
  void action(const Skeleton& s, const ActionModel& a) const {
    const std::string at = "action '" + a.name + "'";
    const int channels = s.channel_count();
    if (a.base_style.empty()) fail(at + ": no base style");
    if (a.steps_per_cycle < 1)
      fail(at + ": steps_per_cycle (K) is " + std::to_string(a.steps_per_cycle) +
           ", expected at least 1");
    if (a.samples_per_step < 2)
      fail(at + ": samples_per_step (N) is " + std::to_string(a.samples_per_step) +
           ", expected at least 2");
    // In 64 bits: ActionModel::cycle_samples() multiplies in int, and must
    // not be called on values whose product overflows.
    const long long rows = static_cast<long long>(a.steps_per_cycle) * a.samples_per_step;
    if (rows > INT_MAX) fail(at + ": K*N overflows");
    shape(a.reference_cycle, rows, channels, at + ": reference cycle", "K*N x channels");
    finite(s, a.reference_cycle, at + ": reference cycle");
    shape(a.boundary_poses, a.steps_per_cycle, channels, at + ": boundary poses", "K x channels");
    finite(s, a.boundary_poses, at + ": boundary poses");
    vector_size(a.channel_mean.size(), channels, at + ": channel mean");
    vector_size(a.channel_std.size(), channels, at + ": channel std");
    for (int c = 0; c < channels; ++c) {
      if (!std::isfinite(a.channel_mean[c]))
        fail(at + ": channel mean of " + label(s, c) + " is not finite");
      // Φ divides by it (paper eq. 4).
      if (!std::isfinite(a.channel_std[c]) || !(a.channel_std[c] > 0))
        fail(at + ": channel std of " + label(s, c) + " is " + fixed(a.channel_std[c], 6) +
             ", expected a finite value > 0");
    }
    flags(s, a.phi_channels, channels, at + ": phi channels");
    if (std::count(a.phi_channels.begin(), a.phi_channels.end(), 1) == 0)
      fail(at + ": no channel is counted in the net velocity (phi channels are all 0)");
    positive(a.step_period_s, at + ": step period");
    positive(a.step_mean_s, at + ": mean step duration");
    if (!std::isfinite(a.step_std_s) || a.step_std_s < 0)
      fail(at + ": step duration std is " + fixed(a.step_std_s, 6) + ", expected finite >= 0");
    std::set<std::string> targets;
    for (const StyleOffset& o : a.offsets) {
      const std::string oat = at + " offset '" + o.from_style + "' -> '" + o.to_style + "'";
      if (o.from_style != a.base_style)
        fail(oat + ": starts from '" + o.from_style + "', but the action's base style is '" +
             a.base_style + "'");
      if (o.to_style.empty()) fail(oat + ": no target style");
      // find_offset returns the first match; a second one could never be used.
      if (!targets.insert(o.to_style).second) fail(oat + ": appears twice");
      offset(s, o, rows, channels, oat);
    }
  }

  void offset(const Skeleton& s, const StyleOffset& o, long long rows, int channels,
              const std::string& at) const {
    shape(o.gamma, rows, channels, at + ": gamma", "K*N x channels");
    finite(s, o.gamma, at + ": gamma");
    flags(s, o.mask, channels, at + ": mask");
    // The header promises zeros outside the mask and on translations; the
    // filter relies on it to keep the root path and unmasked joints untouched.
    for (int c = 0; c < channels; ++c) {
      const bool must_be_zero = !o.mask[c] || !is_rotation(s.channel_at(c));
      if (!must_be_zero) continue;
      for (Eigen::Index r = 0; r < o.gamma.rows(); ++r)
        if (o.gamma(r, c) != 0)
          fail(at + ": gamma is " + fixed(o.gamma(r, c), 6) + " at row " + std::to_string(r) +
               " on " + label(s, c) + ", which is " +
               (o.mask[c] ? "a translation channel" : "outside the mask") + " and must be 0");
    }
    if (!std::isfinite(o.cutoff_harmonics) || o.cutoff_harmonics < 0)
      fail(at + ": cutoff is " + fixed(o.cutoff_harmonics, 6) + " harmonics, expected finite >= 0");
    if (o.base_cycles < 1 || o.target_cycles < 1)
      fail(at + ": averaged " + std::to_string(o.base_cycles) + " base and " +
           std::to_string(o.target_cycles) + " target cycles, expected at least 1 of each");
    positive(o.target_step_s, at + ": target step duration");
  }

  static std::string label(const Skeleton& s, int c) {
    const Joint& j = s.joints[static_cast<std::size_t>(s.joint_of_channel(c))];
    return j.name + "." + channel_name(s.channel_at(c));
  }

  void shape(const MotionMatrix& m, long long rows, int cols, const std::string& at,
             const char* expected) const {
    if (m.rows() != rows || m.cols() != cols)
      fail(at + " is " + std::to_string(m.rows()) + "x" + std::to_string(m.cols()) + ", expected " +
           std::to_string(rows) + "x" + std::to_string(cols) + " (" + expected + ")");
  }

  void finite(const Skeleton& s, const MotionMatrix& m, const std::string& at) const {
    for (Eigen::Index r = 0; r < m.rows(); ++r)
      for (Eigen::Index c = 0; c < m.cols(); ++c)
        if (!std::isfinite(m(r, c)))
          fail(at + " holds " + fixed(m(r, c), 1) + " at row " + std::to_string(r) + " on " +
               label(s, static_cast<int>(c)));
  }

  void vector_size(Eigen::Index size, int channels, const std::string& at) const {
    if (size != channels)
      fail(at + " has " + std::to_string(size) + " entries, expected " + std::to_string(channels) +
           " (one per channel)");
  }

  void flags(const Skeleton& s, const std::vector<char>& f, int channels,
             const std::string& at) const {
    vector_size(static_cast<Eigen::Index>(f.size()), channels, at);
    for (int c = 0; c < channels; ++c)
      if (f[c] != 0 && f[c] != 1)
        fail(at + " is " + std::to_string(static_cast<int>(f[c])) + " on " + label(s, c) +
             ", expected 0 or 1");
  }

  void positive(double v, const std::string& at) const {
    if (!std::isfinite(v) || !(v > 0))
      fail(at + " is " + fixed(v, 6) + " s, expected a finite value > 0");
  }

  std::string path_;
};

// ---------------------------------------------------------------------------
// Core -> protobuf. Runs on a validated library only.

void to_proto(const Eigen::Vector3d& v, v1::Vec3* out) {
  out->set_x(v.x());
  out->set_y(v.y());
  out->set_z(v.z());
}

void to_proto(const MotionMatrix& m, v1::Matrix* out) {
  out->set_rows(static_cast<std::uint32_t>(m.rows()));
  out->set_cols(static_cast<std::uint32_t>(m.cols()));
  // Row major: data() is already in the file's element order.
  out->mutable_data()->Add(m.data(), m.data() + m.size());
}

void to_proto(const std::vector<char>& flags, google::protobuf::RepeatedField<bool>* out) {
  out->Reserve(static_cast<int>(flags.size()));
  for (char f : flags) out->Add(f != 0);
}

v1::Channel to_proto(Channel c) {
  return static_cast<v1::Channel>(static_cast<int>(c) + v1::CHANNEL_X_POSITION);
}

void to_proto(const Skeleton& s, v1::Skeleton* out) {
  for (const Joint& j : s.joints) {
    v1::Joint* pj = out->add_joints();
    pj->set_name(j.name);
    pj->set_parent(j.parent);
    to_proto(j.offset, pj->mutable_offset());
    for (Channel c : j.channels) pj->add_channels(to_proto(c));
    pj->set_has_end_site(j.has_end_site);
    to_proto(j.end_site, pj->mutable_end_site_offset());
    for (const Eigen::Vector3d& e : j.extra_end_sites) to_proto(e, pj->add_extra_end_sites());
  }
  out->set_length_unit(s.length_unit);
  out->set_up_axis(s.up_axis);
  out->set_layout_id(s.layout_id());
}

void to_proto(const StyleOffset& o, v1::StyleOffset* out) {
  out->set_from_style(o.from_style);
  out->set_to_style(o.to_style);
  to_proto(o.gamma, out->mutable_gamma());
  to_proto(o.mask, out->mutable_mask());
  out->set_cutoff_harmonics(o.cutoff_harmonics);
  out->set_base_cycles(o.base_cycles);
  out->set_target_cycles(o.target_cycles);
  out->set_target_step_s(o.target_step_s);
}

void to_proto(const ActionModel& a, v1::ActionModel* out) {
  out->set_name(a.name);
  out->set_base_style(a.base_style);
  out->set_steps_per_cycle(a.steps_per_cycle);
  out->set_samples_per_step(a.samples_per_step);
  to_proto(a.reference_cycle, out->mutable_reference_cycle());
  to_proto(a.boundary_poses, out->mutable_boundary_poses());
  out->mutable_channel_mean()->Add(a.channel_mean.data(),
                                   a.channel_mean.data() + a.channel_mean.size());
  out->mutable_channel_std()->Add(a.channel_std.data(),
                                  a.channel_std.data() + a.channel_std.size());
  to_proto(a.phi_channels, out->mutable_phi_channels());
  out->set_step_period_s(a.step_period_s);
  out->set_step_mean_s(a.step_mean_s);
  out->set_step_std_s(a.step_std_s);
  for (const StyleOffset& o : a.offsets) to_proto(o, out->add_offsets());
}

// ---------------------------------------------------------------------------
// Protobuf -> core. Checks only what must hold before the core types can be
// built at all (matrix sizes, enum ranges); the Validator does the rest.

class Reader {
 public:
  explicit Reader(const std::string& path) : v_(path) {}

  StyleLibrary library(const v1::StyleLibraryFile& f) const {
    StyleLibrary lib;
    lib.skeleton = skeleton(f.skeleton());
    for (const v1::ActionModel& a : f.actions()) lib.actions.push_back(action(a));
    v_.library(lib);
    // Checked after validation: a hash of a broken skeleton says nothing.
    if (f.skeleton().layout_id() != lib.skeleton.layout_id())
      v_.fail("the stored layout id " + hex(f.skeleton().layout_id(), 16) +
              " is not the skeleton's (" + hex(lib.skeleton.layout_id(), 16) + ")");
    return lib;
  }

 private:
  static Eigen::Vector3d vec(const v1::Vec3& v) { return {v.x(), v.y(), v.z()}; }

  Skeleton skeleton(const v1::Skeleton& ps) const {
    Skeleton s;
    s.length_unit = ps.length_unit();
    s.up_axis = ps.up_axis();
    int channel = 0;
    for (const v1::Joint& pj : ps.joints()) {
      Joint j;
      j.name = pj.name();
      j.parent = pj.parent();
      j.offset = vec(pj.offset());
      for (int c : pj.channels()) {
        // proto3 enums are open: any integer can arrive here.
        if (c < v1::CHANNEL_X_POSITION || c > v1::CHANNEL_Z_ROTATION)
          v_.fail("joint '" + pj.name() + "' has channel code " + std::to_string(c) +
                  ", not one of the six BVH channels");
        j.channels.push_back(static_cast<Channel>(c - v1::CHANNEL_X_POSITION));
      }
      j.first_channel = channel;
      channel += static_cast<int>(j.channels.size());
      j.has_end_site = pj.has_end_site();
      j.end_site = vec(pj.end_site_offset());
      for (const v1::Vec3& e : pj.extra_end_sites()) j.extra_end_sites.push_back(vec(e));
      s.joints.push_back(std::move(j));
    }
    return s;
  }

  MotionMatrix matrix(const v1::Matrix& pm, const std::string& what) const {
    const std::uint64_t n = static_cast<std::uint64_t>(pm.rows()) * pm.cols();
    if (n != static_cast<std::uint64_t>(pm.data_size()))
      v_.fail(what + " says " + std::to_string(pm.rows()) + "x" + std::to_string(pm.cols()) +
              " but holds " + std::to_string(pm.data_size()) + " values");
    MotionMatrix m(static_cast<Eigen::Index>(pm.rows()), static_cast<Eigen::Index>(pm.cols()));
    std::copy(pm.data().begin(), pm.data().end(), m.data());
    return m;
  }

  static std::vector<char> flags(const google::protobuf::RepeatedField<bool>& f) {
    return std::vector<char>(f.begin(), f.end());
  }

  static Eigen::VectorXd vector(const google::protobuf::RepeatedField<double>& f) {
    Eigen::VectorXd v(f.size());
    std::copy(f.begin(), f.end(), v.data());
    return v;
  }

  StyleOffset offset(const v1::StyleOffset& po, const std::string& at) const {
    StyleOffset o;
    o.from_style = po.from_style();
    o.to_style = po.to_style();
    o.gamma = matrix(po.gamma(),
                     at + " offset '" + po.from_style() + "' -> '" + po.to_style() + "': gamma");
    o.mask = flags(po.mask());
    o.cutoff_harmonics = po.cutoff_harmonics();
    o.base_cycles = po.base_cycles();
    o.target_cycles = po.target_cycles();
    o.target_step_s = po.target_step_s();
    return o;
  }

  ActionModel action(const v1::ActionModel& pa) const {
    const std::string at = "action '" + pa.name() + "'";
    ActionModel a;
    a.name = pa.name();
    a.base_style = pa.base_style();
    a.steps_per_cycle = pa.steps_per_cycle();
    a.samples_per_step = pa.samples_per_step();
    a.reference_cycle = matrix(pa.reference_cycle(), at + ": reference cycle");
    a.boundary_poses = matrix(pa.boundary_poses(), at + ": boundary poses");
    a.channel_mean = vector(pa.channel_mean());
    a.channel_std = vector(pa.channel_std());
    a.phi_channels = flags(pa.phi_channels());
    a.step_period_s = pa.step_period_s();
    a.step_mean_s = pa.step_mean_s();
    a.step_std_s = pa.step_std_s();
    for (const v1::StyleOffset& po : pa.offsets()) a.offsets.push_back(offset(po, at));
    return a;
  }

  Validator v_;
};

std::string joint_list(const Skeleton& s, std::size_t shown) {
  std::string out;
  for (std::size_t i = 0; i < s.joints.size() && i < shown; ++i)
    out += (i ? ", " : "") + s.joints[i].name;
  if (s.joints.size() > shown) out += ", ...";
  return out;
}

std::string channel_list(const Joint& j) {
  std::string out;
  for (Channel c : j.channels) out += std::string(out.empty() ? "" : " ") + channel_name(c);
  return out.empty() ? "(no channels)" : out;
}

const char* axis_name(int axis) { return axis == 0 ? "X" : axis == 1 ? "Y" : "Z"; }

}  // namespace

// ---------------------------------------------------------------------------

void validate_library(const StyleLibrary& lib, const std::string& path_for_errors) {
  Validator(path_for_errors).library(lib);
}

std::string encode_library(const StyleLibrary& lib, const std::string& path_for_errors) {
  validate_library(lib, path_for_errors);
  v1::StyleLibraryFile f;
  f.set_format_version(kLibraryFormatVersion);
  to_proto(lib.skeleton, f.mutable_skeleton());
  for (const ActionModel& a : lib.actions) to_proto(a, f.add_actions());
  std::string payload;
  if (!f.SerializeToString(&payload))
    throw FileError(path_for_errors, 0, "cannot encode the library (larger than 2 GB?)");
  std::string out;
  out.reserve(kLibraryHeaderBytes + payload.size());
  out.append(kMagic);
  put_le(out, kLibraryFormatVersion, 4);
  put_le(out, payload.size(), 8);
  put_le(out, crc32(0, payload), 4);
  out += payload;
  return out;
}

void save_library(const std::string& path, const StyleLibrary& lib) {
  write_file_atomic(path, encode_library(lib, path));
}

StyleLibrary decode_library(std::string_view bytes, const std::string& path_for_errors) {
  const auto fail = [&](const std::string& what) { throw FileError(path_for_errors, 0, what); };
  if (bytes.empty()) fail("is empty, expected a restyle style library");
  // A file shorter than the header is "truncated" only if what is there is
  // the start of our magic; anything else is simply some other file.
  const std::size_t probe = std::min(bytes.size(), kMagic.size());
  if (bytes.substr(0, probe) != kMagic.substr(0, probe))
    fail("not a restyle style library (the file does not start with the RSTYLIB magic)");
  if (bytes.size() < kLibraryHeaderBytes)
    fail("truncated: a library header is " + std::to_string(kLibraryHeaderBytes) +
         " bytes, the file has " + std::to_string(bytes.size()));
  const auto version = static_cast<std::uint32_t>(get_le(bytes, 8, 4));
  if (version > kLibraryFormatVersion)
    fail("written by a newer restyle: format version " + std::to_string(version) +
         ", this build reads up to " + std::to_string(kLibraryFormatVersion));
  if (version == 0) fail("corrupt: format version 0 does not exist");
  const std::uint64_t length = get_le(bytes, 12, 8);
  const std::uint64_t have = bytes.size() - kLibraryHeaderBytes;
  if (length > have)
    fail("truncated: the header says the payload is " + std::to_string(length) +
         " bytes, the file has " + std::to_string(have) + " after its " +
         std::to_string(kLibraryHeaderBytes) + "-byte header");
  if (length < have)
    fail("corrupt: " + std::to_string(have - length) + " unexpected bytes after the " +
         std::to_string(length) + "-byte payload");
  const std::string_view payload = bytes.substr(kLibraryHeaderBytes);
  const auto stored_crc = static_cast<std::uint32_t>(get_le(bytes, 20, 4));
  const std::uint32_t crc = crc32(0, payload);
  if (crc != stored_crc)
    fail("corrupt: the payload's CRC-32 is " + hex(crc, 8) + ", the header says " +
         hex(stored_crc, 8));
  if (payload.size() > static_cast<std::size_t>(INT_MAX))
    fail("the payload is larger than protobuf can parse (2 GB)");
  v1::StyleLibraryFile f;
  if (!f.ParseFromArray(payload.data(), static_cast<int>(payload.size())))
    fail("corrupt: the payload is not a valid restyle.v1.StyleLibraryFile message");
  if (f.format_version() != version)
    fail("corrupt: the payload says format version " + std::to_string(f.format_version()) +
         ", the header says " + std::to_string(version));
  return Reader(path_for_errors).library(f);
}

StyleLibrary load_library(const std::string& path) { return decode_library(read_file(path), path); }

void check_skeleton_matches(const StyleLibrary& lib, const Skeleton& s, const std::string& what) {
  const Skeleton& m = lib.skeleton;
  const auto fail = [](const std::string& msg) { throw std::runtime_error(msg); };
  if (m.joints.size() != s.joints.size())
    fail("model is for a " + std::to_string(m.joints.size()) + "-joint skeleton (" +
         joint_list(m, 3) + "), " + what + " has " + std::to_string(s.joints.size()) + " joints (" +
         joint_list(s, 3) + ")");
  for (std::size_t i = 0; i < m.joints.size(); ++i) {
    const Joint& a = m.joints[i];
    const Joint& b = s.joints[i];
    if (a.name != b.name)
      fail("joint " + std::to_string(i) + " is '" + a.name + "' in the model, '" + b.name +
           "' in " + what);
    if (a.parent != b.parent) {
      const auto parent = [](const Skeleton& sk, int p) {
        return p >= 0 && p < static_cast<int>(sk.joints.size()) ? "'" + sk.joints[p].name + "'"
                                                                : std::string("none (a root)");
      };
      fail("joint '" + a.name + "' has parent " + parent(m, a.parent) + " in the model, " +
           parent(s, b.parent) + " in " + what);
    }
    if (a.channels != b.channels)
      fail("joint '" + a.name + "' has channels " + channel_list(a) + " in the model, " +
           channel_list(b) + " in " + what);
  }
  // Heading is split off about the up axis before Γ is learnt and applied, so
  // a different up axis would apply the offset in the wrong frame.
  if (m.up_axis != s.up_axis)
    fail(std::string("model is for a ") + axis_name(m.up_axis) + "-up skeleton, " + what + " is " +
         axis_name(s.up_axis) + "-up");
}

std::string describe_library(const StyleLibrary& lib) {
  const Skeleton& s = lib.skeleton;
  std::ostringstream out;
  out << "skeleton: " << s.joints.size() << " joints, " << s.channel_count() << " channels, layout "
      << hex(s.layout_id(), 16) << ", unit " << s.length_unit << ", " << axis_name(s.up_axis)
      << " up\n";
  for (std::size_t i = 0; i < s.joints.size(); ++i) {
    const Joint& j = s.joints[i];
    out << "  " << i << " " << j.name << " (parent "
        << (j.parent >= 0 ? s.joints[j.parent].name : std::string("-")) << "): " << channel_list(j)
        << "\n";
  }
  out << lib.actions.size() << (lib.actions.size() == 1 ? " action\n" : " actions\n");
  for (const ActionModel& a : lib.actions) {
    const long long phi = std::count(a.phi_channels.begin(), a.phi_channels.end(), 1);
    out << "action " << a.name << ": base style " << a.base_style << ", K=" << a.steps_per_cycle
        << " steps per cycle, N=" << a.samples_per_step << " samples per step\n"
        << "  step period " << fixed(a.step_period_s, 3) << " s, step duration "
        << fixed(a.step_mean_s, 3) << " ± " << fixed(a.step_std_s, 3) << " s\n"
        << "  reference cycle " << a.reference_cycle.rows() << "x" << a.reference_cycle.cols()
        << " (K*N samples x channels), phi on " << phi << " of " << a.channel_std.size()
        << " channels\n";
    if (a.offsets.empty()) out << "  no style offsets\n";
    for (const StyleOffset& o : a.offsets) {
      const long long masked = std::count(o.mask.begin(), o.mask.end(), 1);
      // Translations are 0 in a valid Γ, but only rotations are in degrees,
      // so only they compete for the maximum.
      double max_deg = 0;
      int max_channel = -1;
      const int channels = std::min(static_cast<int>(o.gamma.cols()), s.channel_count());
      for (int c = 0; c < channels && o.gamma.rows() > 0; ++c) {
        if (!is_rotation(s.channel_at(c))) continue;
        const double v = o.gamma.col(c).cwiseAbs().maxCoeff();
        if (v > max_deg || max_channel < 0) {
          max_deg = v;
          max_channel = c;
        }
      }
      out << "  " << o.from_style << " -> " << o.to_style << ": max |gamma| " << fixed(max_deg, 2)
          << " deg";
      if (max_channel >= 0 && max_deg > 0) {
        const Joint& j = s.joints[static_cast<std::size_t>(s.joint_of_channel(max_channel))];
        out << " at " << j.name << " (" << channel_name(s.channel_at(max_channel)) << ")";
      }
      out << ", offset on " << masked << " of " << o.mask.size() << " channels\n"
          << "    " << o.base_cycles << " base and " << o.target_cycles
          << " target cycles averaged, cutoff " << fixed(o.cutoff_harmonics, 1)
          << " harmonics, target step " << fixed(o.target_step_s, 3) << " s\n";
    }
  }
  return out.str();
}

}  // namespace restyle::io
