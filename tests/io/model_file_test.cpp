// SPDX-License-Identifier: MIT
#include "restyle/io/model_file.hpp"

#include <google/protobuf/stubs/logging.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "restyle/io/errors.hpp"
#include "restyle/library.pb.h"
#include "support/test_support.hpp"

namespace restyle::io {
namespace {

// ---------------------------------------------------------------------------
// A small synthetic library: three joints with different rotation orders, one
// action with two offsets, matrices filled from a fixed seed.

Skeleton make_skeleton() {
  Skeleton s;
  s.length_unit = "cm";
  s.up_axis = 1;
  Joint hips;
  hips.name = "Hips";
  hips.parent = -1;
  hips.offset = {0.5, 91.25, -3.0};
  hips.channels = {Channel::kXposition, Channel::kYposition, Channel::kZposition,
                   Channel::kZrotation, Channel::kXrotation, Channel::kYrotation};
  hips.first_channel = 0;
  Joint spine;
  spine.name = "Spine";
  spine.parent = 0;
  spine.offset = {0, 10.1, 0.2};
  spine.channels = {Channel::kZrotation, Channel::kXrotation, Channel::kYrotation};
  spine.first_channel = 6;
  Joint head;
  head.name = "Head";
  head.parent = 1;
  head.offset = {0, 20.3, 1.7};
  head.channels = {Channel::kXrotation, Channel::kYrotation, Channel::kZrotation};
  head.first_channel = 9;
  head.has_end_site = true;
  head.end_site = {0, 8.5, 0.25};
  head.extra_end_sites = {{1, 2, 3}, {-4, 5.5, 1e-9}};
  s.joints = {hips, spine, head};
  return s;
}

MotionMatrix random_matrix(std::mt19937& rng, int rows, int cols, double lo, double hi) {
  std::uniform_real_distribution<double> d(lo, hi);
  MotionMatrix m(rows, cols);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) m(r, c) = d(rng);
  return m;
}

StyleOffset make_offset(std::mt19937& rng, const Skeleton& s, int rows, const std::string& to) {
  StyleOffset o;
  o.from_style = "normal";
  o.to_style = to;
  const int channels = s.channel_count();
  o.mask.assign(static_cast<std::size_t>(channels), 0);
  // Spine and Head rotations; Hips (root) and every translation stay unmasked.
  for (int c = 6; c < channels; ++c) o.mask[static_cast<std::size_t>(c)] = 1;
  o.gamma = random_matrix(rng, rows, channels, -20, 20);
  for (int c = 0; c < channels; ++c)
    if (!o.mask[static_cast<std::size_t>(c)]) o.gamma.col(c).setZero();
  o.cutoff_harmonics = 6.5;
  o.base_cycles = 14;
  o.target_cycles = 11;
  o.target_step_s = 0.6125;
  return o;
}

StyleLibrary make_library() {
  std::mt19937 rng(20240611);
  StyleLibrary lib;
  lib.skeleton = make_skeleton();
  const int channels = lib.skeleton.channel_count();
  ActionModel a;
  a.name = "walk";
  a.base_style = "normal";
  a.steps_per_cycle = 2;
  a.samples_per_step = 4;
  const int rows = a.cycle_samples();
  a.reference_cycle = random_matrix(rng, rows, channels, -180, 180);
  a.boundary_poses = random_matrix(rng, a.steps_per_cycle, channels, -180, 180);
  a.channel_mean = Eigen::VectorXd::Zero(channels);
  a.channel_std = Eigen::VectorXd::Zero(channels);
  std::uniform_real_distribution<double> d(0.01, 50);
  for (int c = 0; c < channels; ++c) {
    a.channel_mean[c] = d(rng) - 25;
    a.channel_std[c] = d(rng);
  }
  // Values a float or a text round trip would change.
  a.channel_mean[0] = 1e-310;
  a.channel_mean[1] = -1.2345678901234567e300;
  a.channel_mean[2] = 0.1 + 0.2;
  a.phi_channels = {0, 0, 0, 1, 1, 1, 1, 1, 1, 0, 0, 0};
  a.step_period_s = 0.5321;
  a.step_mean_s = 0.5402;
  a.step_std_s = 0.0417;
  a.offsets.push_back(make_offset(rng, lib.skeleton, rows, "elderly"));
  a.offsets.push_back(make_offset(rng, lib.skeleton, rows, "feminine"));
  lib.actions.push_back(a);
  return lib;
}

void expect_same(const Skeleton& a, const Skeleton& b) {
  EXPECT_EQ(a.length_unit, b.length_unit);
  EXPECT_EQ(a.up_axis, b.up_axis);
  ASSERT_EQ(a.joints.size(), b.joints.size());
  for (std::size_t i = 0; i < a.joints.size(); ++i) {
    SCOPED_TRACE("joint " + a.joints[i].name);
    const Joint& x = a.joints[i];
    const Joint& y = b.joints[i];
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.parent, y.parent);
    EXPECT_EQ(x.offset, y.offset);
    EXPECT_EQ(x.channels, y.channels);
    EXPECT_EQ(x.first_channel, y.first_channel);
    EXPECT_EQ(x.has_end_site, y.has_end_site);
    EXPECT_EQ(x.end_site, y.end_site);
    EXPECT_EQ(x.extra_end_sites, y.extra_end_sites);
  }
  EXPECT_EQ(a.layout_id(), b.layout_id());
}

// Exact, not approximate: the file must hold doubles bit for bit.
void expect_same(const MotionMatrix& a, const MotionMatrix& b) {
  ASSERT_EQ(a.rows(), b.rows());
  ASSERT_EQ(a.cols(), b.cols());
  EXPECT_TRUE(a == b);
}

void expect_same(const StyleLibrary& a, const StyleLibrary& b) {
  expect_same(a.skeleton, b.skeleton);
  ASSERT_EQ(a.actions.size(), b.actions.size());
  for (std::size_t i = 0; i < a.actions.size(); ++i) {
    const ActionModel& x = a.actions[i];
    const ActionModel& y = b.actions[i];
    SCOPED_TRACE("action " + x.name);
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.base_style, y.base_style);
    EXPECT_EQ(x.steps_per_cycle, y.steps_per_cycle);
    EXPECT_EQ(x.samples_per_step, y.samples_per_step);
    expect_same(x.reference_cycle, y.reference_cycle);
    expect_same(x.boundary_poses, y.boundary_poses);
    EXPECT_TRUE(x.channel_mean == y.channel_mean);
    EXPECT_TRUE(x.channel_std == y.channel_std);
    EXPECT_EQ(x.phi_channels, y.phi_channels);
    EXPECT_EQ(x.step_period_s, y.step_period_s);
    EXPECT_EQ(x.step_mean_s, y.step_mean_s);
    EXPECT_EQ(x.step_std_s, y.step_std_s);
    ASSERT_EQ(x.offsets.size(), y.offsets.size());
    for (std::size_t k = 0; k < x.offsets.size(); ++k) {
      const StyleOffset& p = x.offsets[k];
      const StyleOffset& q = y.offsets[k];
      SCOPED_TRACE("offset to " + p.to_style);
      EXPECT_EQ(p.from_style, q.from_style);
      EXPECT_EQ(p.to_style, q.to_style);
      expect_same(p.gamma, q.gamma);
      EXPECT_EQ(p.mask, q.mask);
      EXPECT_EQ(p.cutoff_harmonics, q.cutoff_harmonics);
      EXPECT_EQ(p.base_cycles, q.base_cycles);
      EXPECT_EQ(p.target_cycles, q.target_cycles);
      EXPECT_EQ(p.target_step_s, q.target_step_s);
    }
  }
}

// ---------------------------------------------------------------------------
// Crafting files by hand, independently of the code under test.

// Bitwise CRC-32 (IEEE, reflected), written differently from the library's
// table version so that the two check each other.
std::uint32_t reference_crc32(const std::string& bytes) {
  std::uint32_t c = 0xFFFFFFFFu;
  for (unsigned char b : bytes) {
    c ^= b;
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
  }
  return ~c;
}

void append_le(std::string& s, std::uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) s.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
}

std::uint64_t read_le(const std::string& s, std::size_t at, int bytes) {
  std::uint64_t v = 0;
  for (int i = 0; i < bytes; ++i)
    v |= static_cast<std::uint64_t>(static_cast<unsigned char>(s[at + i])) << (8 * i);
  return v;
}

std::string frame(const std::string& payload, std::uint32_t version = 1) {
  std::string out = std::string("RSTYLIB\n", 8);
  append_le(out, version, 4);
  append_le(out, payload.size(), 8);
  append_le(out, reference_crc32(payload), 4);
  return out + payload;
}

v1::StyleLibraryFile payload_of(const StyleLibrary& lib) {
  const std::string bytes = encode_library(lib, "lib");
  v1::StyleLibraryFile f;
  EXPECT_TRUE(f.ParseFromString(bytes.substr(kLibraryHeaderBytes)));
  return f;
}

std::string frame(const v1::StyleLibraryFile& f) { return frame(f.SerializeAsString()); }

// The message of the FileError decoding `bytes` throws ("" when none is thrown).
std::string decode_error(const std::string& bytes) {
  try {
    decode_library(bytes, "lib.rslib");
  } catch (const FileError& e) {
    EXPECT_EQ(e.path(), "lib.rslib");
    return e.what();
  }
  return "";
}

#define EXPECT_DECODE_ERROR(bytes, fragment)                                                    \
  do {                                                                                          \
    const std::string message_ = decode_error(bytes);                                           \
    EXPECT_NE(message_.find(fragment), std::string::npos)                                       \
        << "expected an error containing \"" << (fragment) << "\", got \"" << message_ << "\""; \
  } while (0)

class ModelFile : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = test::temp_dir("model-file"); }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::string path(const std::string& name) const { return dir_ + "/" + name; }
  void write(const std::string& name, const std::string& bytes) const {
    std::ofstream(path(name), std::ios::binary) << bytes;
  }
  std::vector<std::string> entries(const std::string& folder) const {
    std::vector<std::string> out;
    for (const auto& e : std::filesystem::directory_iterator(folder))
      out.push_back(e.path().filename().string());
    return out;
  }

  std::string dir_;
};

// ---------------------------------------------------------------------------

TEST(Crc32, MatchesTheStandardCheckValue) { EXPECT_EQ(reference_crc32("123456789"), 0xCBF43926u); }

TEST_F(ModelFile, RoundTripsEveryFieldExactly) {
  const StyleLibrary lib = make_library();
  save_library(path("lib.rslib"), lib);
  const StyleLibrary back = load_library(path("lib.rslib"));
  expect_same(lib, back);
  // And the loaded library saves to the same bytes.
  EXPECT_EQ(encode_library(back, "x"), encode_library(lib, "x"));
}

TEST_F(ModelFile, WritesTheDocumentedHeader) {
  const std::string bytes = encode_library(make_library(), "lib");
  ASSERT_GT(bytes.size(), kLibraryHeaderBytes);
  EXPECT_EQ(bytes.substr(0, 8), std::string("RSTYLIB\n", 8));
  EXPECT_EQ(read_le(bytes, 8, 4), 1u);
  EXPECT_EQ(read_le(bytes, 12, 8), bytes.size() - kLibraryHeaderBytes);
  EXPECT_EQ(read_le(bytes, 20, 4), reference_crc32(bytes.substr(kLibraryHeaderBytes)));
  v1::StyleLibraryFile f;
  ASSERT_TRUE(f.ParseFromString(bytes.substr(kLibraryHeaderBytes)));
  EXPECT_EQ(f.format_version(), 1u);
  EXPECT_EQ(f.skeleton().layout_id(), make_skeleton().layout_id());
}

TEST_F(ModelFile, MissingFileIsNamed) {
  try {
    load_library(path("nope.rslib"));
    FAIL() << "no error";
  } catch (const FileError& e) {
    EXPECT_EQ(e.path(), path("nope.rslib"));
    EXPECT_NE(std::string(e.what()).find("No such file"), std::string::npos) << e.what();
  }
}

TEST_F(ModelFile, EmptyFileIsNamed) {
  write("empty.rslib", "");
  try {
    load_library(path("empty.rslib"));
    FAIL() << "no error";
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find("is empty"), std::string::npos) << e.what();
  }
}

TEST(ModelFileDecode, RejectsOtherFiles) {
  EXPECT_DECODE_ERROR(std::string("HIERARCHY\nROOT Hips\n"), "not a restyle style library");
  EXPECT_DECODE_ERROR(std::string("PK\x03\x04", 4), "not a restyle style library");
  EXPECT_DECODE_ERROR(std::string("X"), "not a restyle style library");
}

TEST(ModelFileDecode, RejectsNewerVersionsByName) {
  const std::string payload = encode_library(make_library(), "lib").substr(kLibraryHeaderBytes);
  EXPECT_DECODE_ERROR(frame(payload, 2),
                      "written by a newer restyle: format version 2, this build reads up to 1");
  EXPECT_DECODE_ERROR(frame(payload, 0), "format version 0");
}

TEST(ModelFileDecode, RejectsTruncationAtEveryStage) {
  const std::string bytes = encode_library(make_library(), "lib");
  const std::size_t payload = bytes.size() - kLibraryHeaderBytes;
  for (std::size_t cut : {std::size_t{3}, std::size_t{8}, std::size_t{12}, std::size_t{23}}) {
    SCOPED_TRACE(cut);
    EXPECT_DECODE_ERROR(
        bytes.substr(0, cut),
        "truncated: a library header is 24 bytes, the file has " + std::to_string(cut));
  }
  for (std::size_t cut :
       {kLibraryHeaderBytes, kLibraryHeaderBytes + 1, bytes.size() / 2, bytes.size() - 1}) {
    SCOPED_TRACE(cut);
    EXPECT_DECODE_ERROR(bytes.substr(0, cut),
                        "truncated: the header says the payload is " + std::to_string(payload) +
                            " bytes, the file has " + std::to_string(cut - kLibraryHeaderBytes));
  }
  EXPECT_DECODE_ERROR(bytes + "x", "1 unexpected bytes after the");
}

TEST(ModelFileDecode, RejectsAFlippedPayloadByte) {
  std::string bytes = encode_library(make_library(), "lib");
  bytes[bytes.size() / 2] = static_cast<char>(bytes[bytes.size() / 2] ^ 0x10);
  EXPECT_DECODE_ERROR(bytes, "corrupt: the payload's CRC-32 is");
  // A flipped CRC byte is the same error, seen from the other side.
  bytes = encode_library(make_library(), "lib");
  bytes[21] = static_cast<char>(bytes[21] ^ 0x01);
  EXPECT_DECODE_ERROR(bytes, "corrupt: the payload's CRC-32 is");
}

TEST(ModelFileDecode, RejectsGarbageWithAValidCrc) {
  // A varint that never ends, and a length-delimited field longer than the rest.
  EXPECT_DECODE_ERROR(frame(std::string(12, '\xff')),
                      "not a valid restyle.v1.StyleLibraryFile message");
  EXPECT_DECODE_ERROR(frame(std::string("\x12\x7f\x0a\x01", 4)),
                      "not a valid restyle.v1.StyleLibraryFile message");
}

TEST(ModelFileDecode, RejectsAPayloadVersionThatDisagreesWithTheHeader) {
  v1::StyleLibraryFile f = payload_of(make_library());
  f.set_format_version(7);
  EXPECT_DECODE_ERROR(frame(f), "the payload says format version 7, the header says 1");
}

TEST(ModelFileDecode, RejectsNonFiniteNumbers) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  {
    v1::StyleLibraryFile f = payload_of(make_library());
    // Row 1, channel 7 = Spine.Xrotation (12 channels per row).
    f.mutable_actions(0)->mutable_offsets(0)->mutable_gamma()->set_data(12 + 7, nan);
    EXPECT_DECODE_ERROR(frame(f),
                        "action 'walk' offset 'normal' -> 'elderly': gamma holds nan at row 1 on "
                        "Spine.Xrotation");
  }
  {
    v1::StyleLibraryFile f = payload_of(make_library());
    f.mutable_actions(0)->mutable_reference_cycle()->set_data(0, -inf);
    EXPECT_DECODE_ERROR(frame(f), "reference cycle holds -inf at row 0 on Hips.Xposition");
  }
  {
    v1::StyleLibraryFile f = payload_of(make_library());
    f.mutable_actions(0)->set_channel_mean(4, nan);
    EXPECT_DECODE_ERROR(frame(f), "channel mean of Hips.Xrotation is not finite");
  }
  {
    v1::StyleLibraryFile f = payload_of(make_library());
    f.mutable_skeleton()->mutable_joints(2)->mutable_offset()->set_y(inf);
    EXPECT_DECODE_ERROR(frame(f), "joint 2 'Head': offset is not finite");
  }
  {
    v1::StyleLibraryFile f = payload_of(make_library());
    f.mutable_actions(0)->set_step_mean_s(nan);
    EXPECT_DECODE_ERROR(frame(f), "mean step duration is nan s");
  }
}

TEST(ModelFileDecode, RejectsWrongShapes) {
  {
    v1::StyleLibraryFile f = payload_of(make_library());
    v1::Matrix* g = f.mutable_actions(0)->mutable_offsets(1)->mutable_gamma();
    g->set_rows(7);
    g->mutable_data()->Truncate(7 * 12);
    EXPECT_DECODE_ERROR(frame(f), "'feminine': gamma is 7x12, expected 8x12 (K*N x channels)");
  }
  {
    v1::StyleLibraryFile f = payload_of(make_library());
    f.mutable_actions(0)->mutable_offsets(0)->mutable_gamma()->mutable_data()->RemoveLast();
    EXPECT_DECODE_ERROR(frame(f), "gamma says 8x12 but holds 95 values");
  }
  {
    v1::StyleLibraryFile f = payload_of(make_library());
    f.mutable_actions(0)->mutable_offsets(0)->mutable_mask()->RemoveLast();
    EXPECT_DECODE_ERROR(frame(f), "mask has 11 entries, expected 12 (one per channel)");
  }
  {
    v1::StyleLibraryFile f = payload_of(make_library());
    f.mutable_actions(0)->mutable_phi_channels()->Add(true);
    EXPECT_DECODE_ERROR(frame(f), "phi channels has 13 entries, expected 12");
  }
  {
    v1::StyleLibraryFile f = payload_of(make_library());
    f.mutable_actions(0)->mutable_channel_std()->RemoveLast();
    EXPECT_DECODE_ERROR(frame(f), "channel std has 11 entries, expected 12");
  }
  {
    v1::StyleLibraryFile f = payload_of(make_library());
    v1::Matrix* b = f.mutable_actions(0)->mutable_boundary_poses();
    b->set_rows(3);
    for (int i = 0; i < 12; ++i) b->add_data(0);
    EXPECT_DECODE_ERROR(frame(f), "boundary poses is 3x12, expected 2x12 (K x channels)");
  }
  {
    // K changed without the matrices: every shape disagrees, the first is named.
    v1::StyleLibraryFile f = payload_of(make_library());
    f.mutable_actions(0)->set_samples_per_step(5);
    EXPECT_DECODE_ERROR(frame(f), "reference cycle is 8x12, expected 10x12");
  }
}

TEST(ModelFileDecode, RejectsBadSkeletons) {
  {
    v1::StyleLibraryFile f = payload_of(make_library());
    f.mutable_skeleton()->mutable_joints(1)->set_parent(2);
    EXPECT_DECODE_ERROR(frame(f), "joint 1 'Spine': parent 2 is neither -1 nor an earlier joint");
  }
  {
    v1::StyleLibraryFile f = payload_of(make_library());
    f.mutable_skeleton()->mutable_joints(2)->set_parent(-5);
    EXPECT_DECODE_ERROR(frame(f), "parent -5 is neither -1 nor an earlier joint");
  }
  {
    v1::StyleLibraryFile f = payload_of(make_library());
    f.mutable_skeleton()->mutable_joints(1)->set_channels(0, static_cast<v1::Channel>(42));
    EXPECT_DECODE_ERROR(frame(f), "joint 'Spine' has channel code 42");
  }
  {
    v1::StyleLibraryFile f = payload_of(make_library());
    f.mutable_skeleton()->mutable_joints(1)->set_channels(0, v1::CHANNEL_UNSPECIFIED);
    EXPECT_DECODE_ERROR(frame(f), "joint 'Spine' has channel code 0");
  }
  {
    v1::StyleLibraryFile f = payload_of(make_library());
    f.mutable_skeleton()->mutable_joints(1)->set_channels(0, v1::CHANNEL_X_ROTATION);
    EXPECT_DECODE_ERROR(frame(f), "joint 1 'Spine': channel Xrotation is listed twice");
  }
  {
    v1::StyleLibraryFile f = payload_of(make_library());
    f.mutable_skeleton()->mutable_joints(2)->set_name("Spine");
    EXPECT_DECODE_ERROR(frame(f), "the name is used by an earlier joint too");
  }
  {
    v1::StyleLibraryFile f = payload_of(make_library());
    f.mutable_skeleton()->set_up_axis(3);
    EXPECT_DECODE_ERROR(frame(f), "up axis is 3");
  }
  {
    v1::StyleLibraryFile f = payload_of(make_library());
    f.mutable_skeleton()->set_layout_id(f.skeleton().layout_id() ^ 1);
    EXPECT_DECODE_ERROR(frame(f), "the stored layout id");
  }
  {
    v1::StyleLibraryFile f = payload_of(make_library());
    f.clear_skeleton();
    EXPECT_DECODE_ERROR(frame(f), "the skeleton has no joints");
  }
}

TEST(ModelFileDecode, RejectsBadActionParameters) {
  const auto with = [](auto edit) {
    v1::StyleLibraryFile f = payload_of(make_library());
    edit(f.mutable_actions(0));
    return frame(f);
  };
  EXPECT_DECODE_ERROR(with([](v1::ActionModel* a) { a->set_steps_per_cycle(0); }),
                      "steps_per_cycle (K) is 0, expected at least 1");
  EXPECT_DECODE_ERROR(with([](v1::ActionModel* a) { a->set_samples_per_step(1); }),
                      "samples_per_step (N) is 1, expected at least 2");
  EXPECT_DECODE_ERROR(with([](v1::ActionModel* a) { a->set_samples_per_step(-4); }),
                      "samples_per_step (N) is -4");
  EXPECT_DECODE_ERROR(with([](v1::ActionModel* a) {
                        a->set_steps_per_cycle(1 << 20);
                        a->set_samples_per_step(1 << 20);
                      }),
                      "K*N overflows");
  EXPECT_DECODE_ERROR(with([](v1::ActionModel* a) { a->set_channel_std(5, 0); }),
                      "channel std of Hips.Yrotation is 0.000000, expected a finite value > 0");
  EXPECT_DECODE_ERROR(with([](v1::ActionModel* a) { a->set_channel_std(6, -1); }),
                      "channel std of Spine.Zrotation is -1.000000");
  EXPECT_DECODE_ERROR(with([](v1::ActionModel* a) { a->set_step_period_s(0); }),
                      "step period is 0.000000 s, expected a finite value > 0");
  EXPECT_DECODE_ERROR(with([](v1::ActionModel* a) { a->set_step_std_s(-0.1); }),
                      "step duration std is -0.100000");
  EXPECT_DECODE_ERROR(with([](v1::ActionModel* a) {
                        for (int c = 0; c < a->phi_channels_size(); ++c)
                          a->set_phi_channels(c, false);
                      }),
                      "no channel is counted in the net velocity");
  EXPECT_DECODE_ERROR(with([](v1::ActionModel* a) { a->set_base_style(""); }), "no base style");
  EXPECT_DECODE_ERROR(
      with([](v1::ActionModel* a) { a->mutable_offsets(1)->set_to_style("elderly"); }),
      "'normal' -> 'elderly': appears twice");
  EXPECT_DECODE_ERROR(
      with([](v1::ActionModel* a) { a->mutable_offsets(0)->set_from_style("sad"); }),
      "starts from 'sad', but the action's base style is 'normal'");
  EXPECT_DECODE_ERROR(with([](v1::ActionModel* a) { a->mutable_offsets(0)->set_base_cycles(0); }),
                      "averaged 0 base and 11 target cycles");
  EXPECT_DECODE_ERROR(
      with([](v1::ActionModel* a) { a->mutable_offsets(0)->set_target_step_s(-1); }),
      "target step duration is -1.000000 s");
  EXPECT_DECODE_ERROR(
      with([](v1::ActionModel* a) { a->mutable_offsets(0)->set_cutoff_harmonics(-2); }),
      "cutoff is -2.000000 harmonics");
  // Γ must leave the root path and unmasked joints alone.
  EXPECT_DECODE_ERROR(
      with([](v1::ActionModel* a) { a->mutable_offsets(0)->mutable_gamma()->set_data(2, 1.5); }),
      "gamma is 1.500000 at row 0 on Hips.Zposition, which is outside the mask and must be 0");
  EXPECT_DECODE_ERROR(with([](v1::ActionModel* a) {
                        a->mutable_offsets(0)->set_mask(1, true);
                        a->mutable_offsets(0)->mutable_gamma()->set_data(12 + 1, 2.5);
                      }),
                      "gamma is 2.500000 at row 1 on Hips.Yposition, which is a translation "
                      "channel and must be 0");
}

TEST(ModelFileDecode, RejectsDuplicateAndMissingActions) {
  {
    v1::StyleLibraryFile f = payload_of(make_library());
    *f.add_actions() = f.actions(0);
    EXPECT_DECODE_ERROR(frame(f), "action 'walk' appears twice");
  }
  {
    v1::StyleLibraryFile f = payload_of(make_library());
    f.clear_actions();
    EXPECT_DECODE_ERROR(frame(f), "it holds no actions");
  }
}

// A miniature fuzz run: every single-byte change of the payload, re-framed
// with a valid CRC, either fails with a FileError or yields a library that
// passes validation (and so is safe to hand to the filter).
TEST(ModelFileDecode, EveryCorruptPayloadIsRejectedOrValid) {
  const std::string payload = encode_library(make_library(), "lib").substr(kLibraryHeaderBytes);
  // Protobuf logs every invalid UTF-8 string it meets; thousands of lines of
  // that would bury the test's own output.
  const google::protobuf::LogSilencer quiet;
  int rejected = 0;
  for (std::size_t i = 0; i < payload.size(); ++i) {
    const unsigned char masks[] = {0x01, 0x80, 0xff};
    for (unsigned char mask : masks) {
      std::string p = payload;
      p[i] = static_cast<char>(static_cast<unsigned char>(p[i]) ^ mask);
      try {
        const StyleLibrary lib = decode_library(frame(p), "fuzz");
        EXPECT_NO_THROW(validate_library(lib, "fuzz")) << "byte " << i;
      } catch (const FileError&) {
        ++rejected;
      }
    }
  }
  EXPECT_GT(rejected, 0);
}

TEST_F(ModelFile, SaveRejectsAnInvalidLibraryAndLeavesTheOldFile) {
  const StyleLibrary good = make_library();
  save_library(path("lib.rslib"), good);
  StyleLibrary bad = good;
  bad.actions[0].offsets[0].gamma(3, 8) = std::numeric_limits<double>::quiet_NaN();
  try {
    save_library(path("lib.rslib"), bad);
    FAIL() << "no error";
  } catch (const FileError& e) {
    EXPECT_EQ(e.path(), path("lib.rslib"));
    EXPECT_NE(std::string(e.what()).find("gamma holds nan at row 3 on Spine.Yrotation"),
              std::string::npos)
        << e.what();
  }
  expect_same(good, load_library(path("lib.rslib")));
  EXPECT_EQ(entries(dir_), std::vector<std::string>{"lib.rslib"});

  bad = good;
  bad.skeleton.joints[2].first_channel = 8;
  EXPECT_THROW(save_library(path("lib.rslib"), bad), FileError);
  bad = good;
  bad.actions[0].phi_channels[3] = 2;
  EXPECT_THROW(save_library(path("lib.rslib"), bad), FileError);
  bad = good;
  bad.skeleton.joints[1].channels.push_back(static_cast<Channel>(9));
  EXPECT_THROW(save_library(path("lib.rslib"), bad), FileError);
}

TEST_F(ModelFile, FailedSaveIntoAMissingFolderLeavesNothing) {
  const std::string target = path("missing/lib.rslib");
  EXPECT_THROW(save_library(target, make_library()), FileError);
  EXPECT_FALSE(std::filesystem::exists(path("missing")));
  EXPECT_TRUE(entries(dir_).empty());
}

TEST(CheckSkeletonMatches, AcceptsTheSameLayout) {
  const StyleLibrary lib = make_library();
  EXPECT_NO_THROW(check_skeleton_matches(lib, make_skeleton(), "clip"));
  // Offsets are calibration, not layout.
  Skeleton recalibrated = make_skeleton();
  recalibrated.joints[1].offset *= 1.1;
  recalibrated.joints[2].has_end_site = false;
  EXPECT_NO_THROW(check_skeleton_matches(lib, recalibrated, "clip"));
}

std::string mismatch(const Skeleton& s) {
  try {
    check_skeleton_matches(make_library(), s, "clip");
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(CheckSkeletonMatches, NamesTheFirstMismatch) {
  Skeleton s = make_skeleton();
  Joint extra = s.joints[2];
  extra.name = "HeadTop";
  extra.parent = 2;
  extra.first_channel = 12;
  s.joints.push_back(extra);
  EXPECT_EQ(mismatch(s),
            "model is for a 3-joint skeleton (Hips, Spine, Head), clip has 4 joints (Hips, "
            "Spine, Head, ...)");

  s = make_skeleton();
  s.joints[1].name = "Chest";
  EXPECT_EQ(mismatch(s), "joint 1 is 'Spine' in the model, 'Chest' in clip");

  s = make_skeleton();
  s.joints[2].parent = 0;
  EXPECT_EQ(mismatch(s), "joint 'Head' has parent 'Spine' in the model, 'Hips' in clip");

  s = make_skeleton();
  s.joints[2].channels = {Channel::kZrotation, Channel::kXrotation, Channel::kYrotation};
  EXPECT_EQ(mismatch(s),
            "joint 'Head' has channels Xrotation Yrotation Zrotation in the model, Zrotation "
            "Xrotation Yrotation in clip");

  s = make_skeleton();
  s.up_axis = 2;
  EXPECT_EQ(mismatch(s), "model is for a Y-up skeleton, clip is Z-up");
}

TEST(DescribeLibrary, MentionsEveryActionStyleAndTheLargestOffset) {
  StyleLibrary lib = make_library();
  lib.actions[0].offsets[1].gamma(5, 10) = -77.25;  // Head.Yrotation, larger than any random one
  ActionModel jump = lib.actions[0];
  jump.name = "jump";
  jump.base_style = "normal";
  jump.steps_per_cycle = 1;
  jump.samples_per_step = 8;
  jump.boundary_poses.conservativeResize(1, Eigen::NoChange);
  jump.offsets.resize(1);
  jump.offsets[0].to_style = "tired";
  lib.actions.push_back(jump);
  validate_library(lib, "lib");

  const std::string text = describe_library(lib);
  for (const char* word : {"3 joints",
                           "12 channels",
                           "walk",
                           "jump",
                           "normal",
                           "elderly",
                           "feminine",
                           "tired",
                           "K=2",
                           "N=4",
                           "K=1",
                           "N=8",
                           "0.540 ± 0.042 s",
                           "step period 0.532 s",
                           "reference cycle 8x12",
                           "normal -> feminine",
                           "14 base and 11 target cycles",
                           "cutoff 6.5 harmonics",
                           "offset on 6 of 12 channels",
                           "max |gamma| 77.25 deg at Head (Yrotation)"}) {
    EXPECT_NE(text.find(word), std::string::npos) << "no \"" << word << "\" in:\n" << text;
  }
  char layout[32];
  std::snprintf(layout, sizeof layout, "0x%016llx",
                static_cast<unsigned long long>(lib.skeleton.layout_id()));
  EXPECT_NE(text.find(layout), std::string::npos) << text;
}

}  // namespace
}  // namespace restyle::io
