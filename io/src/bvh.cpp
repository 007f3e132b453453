// SPDX-License-Identifier: MIT
#include "restyle/io/bvh.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <unordered_map>
#include <utility>
#include <vector>

#include "files.hpp"
#include "restyle/io/errors.hpp"

namespace restyle::io {
namespace {

constexpr std::string_view kChannelList =
    "Xposition, Yposition, Zposition, Xrotation, Yrotation or Zrotation";

bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }
bool is_separator(char c) { return is_blank(c) || c == '\n'; }

std::string quoted(std::string_view s) {
  // Long garbage (a binary file, a run-on row) would drown the message.
  constexpr size_t kMax = 40;
  std::string out = "'";
  out.append(s.substr(0, kMax));
  if (s.size() > kMax) out += "...";
  out += "'";
  return out;
}

bool parse_channel(std::string_view s, Channel* out) {
  static constexpr std::pair<std::string_view, Channel> kNames[] = {
      {"Xposition", Channel::kXposition}, {"Yposition", Channel::kYposition},
      {"Zposition", Channel::kZposition}, {"Xrotation", Channel::kXrotation},
      {"Yrotation", Channel::kYrotation}, {"Zrotation", Channel::kZrotation},
  };
  for (const auto& [name, c] : kNames) {
    if (s == name) {
      *out = c;
      return true;
    }
  }
  return false;
}

// One open ROOT, JOINT or End Site block while the hierarchy is read. The
// stack of these replaces recursion so that a hostile file nesting thousands
// of joints cannot overflow the call stack.
struct OpenBlock {
  int joint = -1;  // index into the skeleton; the owner for an End Site
  bool end_site = false;
  bool brace_open = false;  // '{' seen
  int header_line = 0;
  bool has_offset = false;
  bool has_channels = false;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
};

class Parser {
 public:
  Parser(std::string_view text, const std::string& path) : text_(text), path_(path) {}

  Motion parse() {
    // A UTF-8 byte order mark is invisible in editors; skipping it costs nothing.
    if (text_.substr(0, 3) == "\xEF\xBB\xBF") pos_ = 3;
    if (!next_nonblank_line()) fail(1, "empty file, expected HIERARCHY");
    if (tokens_.size() != 1 || tokens_[0] != "HIERARCHY")
      fail("expected HIERARCHY, found " + quoted(line_text_));
    parse_hierarchy();
    parse_motion_header();
    parse_rows();
    return std::move(motion_);
  }

 private:
  [[noreturn]] void fail(int line, const std::string& what) const {
    throw FileError(path_, line, what);
  }
  [[noreturn]] void fail(const std::string& what) const {
    // A line without its newline at the end of the text is most often a cut
    // file; saying so spares the user hunting for a syntax error.
    fail(line_, pos_ > text_.size() ? what + " (the file ends on this line; truncated?)" : what);
  }

  // Advances to the next line, splitting it into tokens_. False at the end.
  bool next_line() {
    if (pos_ >= text_.size()) return false;
    ++line_;
    size_t end = text_.find('\n', pos_);
    if (end == std::string_view::npos) end = text_.size();
    line_text_ = text_.substr(pos_, end - pos_);
    pos_ = end + 1;
    // Trimmed here so that messages quote the line without its indentation.
    while (!line_text_.empty() && is_blank(line_text_.back())) line_text_.remove_suffix(1);
    while (!line_text_.empty() && is_blank(line_text_.front())) line_text_.remove_prefix(1);
    tokens_.clear();
    size_t i = 0;
    while (i < line_text_.size()) {
      while (i < line_text_.size() && is_blank(line_text_[i])) ++i;
      size_t start = i;
      while (i < line_text_.size() && !is_blank(line_text_[i])) ++i;
      if (i > start) tokens_.push_back(line_text_.substr(start, i - start));
    }
    return true;
  }

  bool next_nonblank_line() {
    while (next_line())
      if (!tokens_.empty()) return true;
    return false;
  }

  double parse_number(std::string_view token, const char* what) const {
    if (!token.empty() && token[0] == '+') token.remove_prefix(1);
    double v = 0.0;
    auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
    if (ec == std::errc::result_out_of_range)
      fail(std::string("expected ") + what + ", found " + quoted(token) + " (out of range)");
    if (ec != std::errc() || ptr != token.data() + token.size())
      fail(std::string("expected ") + what + ", found " + quoted(token));
    if (!std::isfinite(v))
      fail(std::string("expected ") + what + ", found " + quoted(token) + " (NaN or infinite)");
    return v;
  }

  std::int64_t parse_count(std::string_view token, const char* what) const {
    std::int64_t v = 0;
    auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
    if (ec != std::errc() || ptr != token.data() + token.size() || v < 0)
      fail(std::string("expected ") + what + " (a whole number >= 0), found " + quoted(token));
    return v;
  }

  // The name after ROOT or JOINT: the rest of the line, so that names with
  // spaces survive, without a '{' written on the same line.
  std::string_view header_name(bool* brace) {
    size_t last = tokens_.size();
    *brace = last > 1 && tokens_.back() == "{";
    if (*brace) --last;
    if (last < 2) fail("expected a joint name after " + std::string(tokens_[0]));
    const char* begin = tokens_[1].data();
    const char* end = tokens_[last - 1].data() + tokens_[last - 1].size();
    return std::string_view(begin, static_cast<size_t>(end - begin));
  }

  std::string joint_label(const OpenBlock& b) const {
    const std::string& name = motion_.skeleton.joints[b.joint].name;
    return b.end_site ? "the End Site of joint '" + name + "'" : "joint '" + name + "'";
  }

  void open_joint(std::string_view name, int parent, bool brace) {
    // What format_bvh cannot write back is refused here too (found by
    // fuzz/fuzz_bvh): a carriage return inside the name, or a brace.
    if (name.find_first_of("\r{}") != std::string_view::npos)
      fail("joint name " + quoted(name) +
           " holds a carriage return or a brace; a BVH joint name cannot");
    auto [it, fresh] = first_line_of_name_.emplace(std::string(name), line_);
    if (!fresh)
      fail("duplicate joint name " + quoted(name) + " (first on line " +
           std::to_string(it->second) + "); joint names must be unique");
    Joint j;
    j.name = std::string(name);
    j.parent = parent;
    motion_.skeleton.joints.push_back(std::move(j));
    OpenBlock b;
    b.joint = static_cast<int>(motion_.skeleton.joints.size()) - 1;
    b.brace_open = brace;
    b.header_line = line_;
    stack_.push_back(b);
  }

  void read_offset(OpenBlock& b) {
    if (b.has_offset) fail("a second OFFSET in " + joint_label(b) + ", expected one");
    if (tokens_.size() != 4)
      fail("OFFSET needs 3 numbers, found " + std::to_string(tokens_.size() - 1));
    for (int k = 0; k < 3; ++k) b.offset[k] = parse_number(tokens_[k + 1], "an OFFSET number");
    b.has_offset = true;
  }

  void read_channels(OpenBlock& b) {
    if (b.has_channels) fail("a second CHANNELS line in " + joint_label(b) + ", expected one");
    if (tokens_.size() < 2) fail("expected a channel count after CHANNELS");
    std::int64_t n = parse_count(tokens_[1], "a channel count");
    size_t listed = tokens_.size() - 2;
    if (static_cast<std::uint64_t>(n) != listed)
      fail("CHANNELS says " + std::to_string(n) + " but lists " + std::to_string(listed) +
           " channel names");
    Joint& j = motion_.skeleton.joints[b.joint];
    for (size_t k = 2; k < tokens_.size(); ++k) {
      Channel c;
      if (!parse_channel(tokens_[k], &c))
        fail("unknown channel name " + quoted(tokens_[k]) + ", expected " +
             std::string(kChannelList));
      for (Channel seen : j.channels)
        if (seen == c) fail(std::string("channel ") + channel_name(c) + " listed twice");
      j.channels.push_back(c);
    }
    b.has_channels = true;
  }

  void close_block() {
    OpenBlock b = stack_.back();
    stack_.pop_back();
    Joint& j = motion_.skeleton.joints[b.joint];
    if (!b.has_offset)
      fail("expected OFFSET in " + joint_label(b) + " (opened on line " +
           std::to_string(b.header_line) + ") before '}'");
    if (b.end_site) {
      if (!j.has_end_site) {
        j.has_end_site = true;
        j.end_site = b.offset;
      } else {
        j.extra_end_sites.push_back(b.offset);
      }
      return;
    }
    if (!b.has_channels)
      fail("expected CHANNELS in " + joint_label(b) + " (opened on line " +
           std::to_string(b.header_line) + ") before '}'");
    j.offset = b.offset;
  }

  void parse_hierarchy() {
    if (!next_nonblank_line()) fail("file ends after HIERARCHY, expected ROOT");
    if (tokens_[0] != "ROOT") fail("expected ROOT, found " + quoted(line_text_));
    bool brace = false;
    std::string_view root_name = header_name(&brace);  // sets `brace`: not in the same call
    open_joint(root_name, -1, brace);
    while (!stack_.empty()) {
      OpenBlock& b = stack_.back();
      if (!next_nonblank_line())
        fail("file ends inside HIERARCHY, expected '}' closing " + joint_label(b) +
             " (opened on line " + std::to_string(b.header_line) + ")");
      std::string_view key = tokens_[0];
      if (!b.brace_open) {
        if (key != "{" || tokens_.size() != 1)
          fail("expected '{' after the header of " + joint_label(b) + " on line " +
               std::to_string(b.header_line) + ", found " + quoted(line_text_));
        b.brace_open = true;
      } else if (key == "OFFSET") {
        read_offset(b);
      } else if (key == "}" && tokens_.size() == 1) {
        close_block();
      } else if (b.end_site) {
        fail("expected OFFSET or '}' in " + joint_label(b) + ", found " + quoted(line_text_));
      } else if (key == "CHANNELS") {
        read_channels(b);
      } else if (key == "JOINT") {
        bool child_brace = false;
        std::string_view name = header_name(&child_brace);
        open_joint(name, b.joint, child_brace);
      } else if (key == "End" && tokens_.size() >= 2 && tokens_[1] == "Site" &&
                 (tokens_.size() == 2 || (tokens_.size() == 3 && tokens_[2] == "{"))) {
        OpenBlock site;
        site.joint = b.joint;
        site.end_site = true;
        site.brace_open = tokens_.size() == 3;
        site.header_line = line_;
        stack_.push_back(site);
      } else if (key == "MOTION") {
        fail("expected '}' closing " + joint_label(b) + " (opened on line " +
             std::to_string(b.header_line) + ") before MOTION");
      } else if (key == "ROOT") {
        fail("a second ROOT inside " + joint_label(b) + "; restyle reads one skeleton per file");
      } else {
        fail("expected OFFSET, CHANNELS, JOINT, End Site or '}' in " + joint_label(b) +
             " (opened on line " + std::to_string(b.header_line) + "), found " +
             quoted(line_text_));
      }
    }
    // Frame order is joint order in the file, whatever order the CHANNELS
    // lines came in relative to child joints.
    int first = 0;
    for (Joint& j : motion_.skeleton.joints) {
      j.first_channel = first;
      first += static_cast<int>(j.channels.size());
    }
    channel_count_ = first;
  }

  void parse_motion_header() {
    if (!next_nonblank_line()) fail("file ends after the HIERARCHY, expected MOTION");
    if (tokens_[0] == "ROOT") {
      bool brace = false;
      fail("a second ROOT " + quoted(header_name(&brace)) + " after ROOT '" +
           motion_.skeleton.joints[0].name + "' closed; restyle reads one skeleton per file");
    }
    if (tokens_[0] == "}")
      fail("an extra '}' after ROOT '" + motion_.skeleton.joints[0].name +
           "' closed, expected MOTION");
    if (tokens_.size() != 1 || tokens_[0] != "MOTION")
      fail("expected MOTION after the hierarchy, found " + quoted(line_text_));
    if (channel_count_ == 0) fail("MOTION follows a hierarchy without any channels");

    if (!next_nonblank_line()) fail("file ends after MOTION, expected 'Frames: N'");
    if (tokens_[0] != "Frames:" || tokens_.size() != 2)
      fail("expected 'Frames: N', found " + quoted(line_text_));
    frames_ = parse_count(tokens_[1], "a frame count");
    frames_line_ = line_;

    if (!next_nonblank_line()) fail("file ends after Frames:, expected 'Frame Time: SECONDS'");
    if (tokens_.size() != 3 || tokens_[0] != "Frame" || tokens_[1] != "Time:")
      fail("expected 'Frame Time: SECONDS', found " + quoted(line_text_));
    double t = parse_number(tokens_[2], "a frame time in seconds");
    if (!(t > 0.0)) fail("expected a positive frame time in seconds, found " + quoted(tokens_[2]));
    motion_.frame_time_s = t;
  }

  // The hot loop: one pass over the rows with std::from_chars straight into
  // the matrix, no per-line tokenising or allocation.
  void parse_rows() {
    const char* p = text_.data() + std::min(pos_, text_.size());
    const char* const end = text_.data() + text_.size();
    const std::int64_t cols = channel_count_;
    // Every value takes at least two bytes (a digit and a separator), which
    // bounds the rows the text can hold; a huge Frames: value then cannot
    // make us allocate more than the file could fill.
    const std::int64_t bytes = end - p;
    const std::int64_t max_rows = (bytes + 1) / (2 * cols) + 1;
    const std::int64_t alloc_rows = std::min(frames_, max_rows);
    motion_.values.resize(static_cast<Eigen::Index>(alloc_rows), static_cast<Eigen::Index>(cols));
    double* const data = motion_.values.data();

    std::int64_t row = 0;
    int line = line_;
    while (p < end) {
      ++line;
      std::int64_t found = 0;
      double* out = data + row * cols;
      for (;;) {
        while (p < end && is_blank(*p)) ++p;
        if (p == end || *p == '\n') break;
        if (found == 0 && row >= frames_)
          fail(line, "more rows than 'Frames: " + std::to_string(frames_) + "' on line " +
                         std::to_string(frames_line_) + " declares; expected the end of the file");
        const char* start = *p == '+' ? p + 1 : p;
        double v = 0.0;
        auto [ptr, ec] = std::from_chars(start, end, v);
        if (ec != std::errc() || (ptr != end && !is_separator(*ptr)) || !std::isfinite(v)) {
          const char* stop = p;
          while (stop < end && !is_separator(*stop)) ++stop;
          std::string_view token(p, static_cast<size_t>(stop - p));
          // A number that parsed and ended cleanly can only have failed for being NaN or Inf.
          const char* why = ec == std::errc::result_out_of_range ? " (out of range)"
                            : ec == std::errc() && (ptr == end || is_separator(*ptr))
                                ? " (NaN or infinite)"
                                : "";
          fail(line, "expected a number (frame " + std::to_string(row + 1) + ", value " +
                         std::to_string(found + 1) + "), found " + quoted(token) + why);
        }
        if (found < cols) out[found] = v;
        ++found;
        p = ptr;
      }
      const bool ends_in_row = p == end;
      if (p < end) ++p;
      if (found == 0) continue;
      if (found != cols)
        fail(line, "frame " + std::to_string(row + 1) + " has " + std::to_string(found) +
                       " values, expected " + std::to_string(cols) + " (one per channel)" +
                       (ends_in_row && found < cols ? "; the file ends inside this row" : ""));
      ++row;
    }
    if (row != frames_)
      fail(line, "file ends after " + std::to_string(row) +
                     " frames, but 'Frames: " + std::to_string(frames_) + "' on line " +
                     std::to_string(frames_line_) + " declares " + std::to_string(frames_));
  }

  std::string_view text_;
  const std::string& path_;
  size_t pos_ = 0;
  int line_ = 0;
  std::string_view line_text_;
  std::vector<std::string_view> tokens_;
  std::vector<OpenBlock> stack_;
  std::unordered_map<std::string, int> first_line_of_name_;
  int channel_count_ = 0;
  std::int64_t frames_ = 0;
  int frames_line_ = 0;
  Motion motion_;
};

// ---- writing

void append_shortest(std::string& out, double v) {
  char buf[64];
  auto [ptr, ec] = std::to_chars(buf, buf + sizeof(buf), v);
  (void)ec;  // 64 bytes always hold the shortest form of a double
  out.append(buf, ptr);
}

// Six decimals are a micro-degree or a hundredth of a micrometre: far below
// capture noise, and what the source data sets carry, so a file read and
// written again keeps its digits.
void append_fixed6(std::string& out, double v) {
  char buf[400];  // fixed notation of 1e308 has 309 integer digits
  auto [ptr, ec] = std::to_chars(buf, buf + sizeof(buf), v, std::chars_format::fixed, 6);
  (void)ec;
  char* e = ptr;
  while (e[-1] == '0') --e;
  if (e[-1] == '.') --e;
  if (e - buf == 2 && buf[0] == '-' && buf[1] == '0') {
    out += '0';  // -0.0000001 rounds to "-0", which reads back as 0 anyway
    return;
  }
  out.append(buf, e);
}

// What format_bvh cannot write back, on the skeleton: `columns` is the
// number of motion columns it must describe.
void validate_skeleton(const Skeleton& skeleton, int columns) {
  const std::vector<Joint>& joints = skeleton.joints;
  if (joints.empty()) throw std::invalid_argument("cannot write BVH: the skeleton has no joints");
  std::unordered_map<std::string_view, int> names;
  std::vector<bool> column_used(static_cast<size_t>(std::max(columns, 0)), false);
  for (size_t i = 0; i < joints.size(); ++i) {
    const Joint& j = joints[i];
    if (j.name.empty() || j.name.find_first_of("\r\n{}") != std::string::npos ||
        is_blank(j.name.front()) || is_blank(j.name.back()))
      throw std::invalid_argument("cannot write BVH: joint " + std::to_string(i) +
                                  " has a name that BVH cannot hold: '" + j.name + "'");
    if (!names.emplace(j.name, static_cast<int>(i)).second)
      throw std::invalid_argument("cannot write BVH: duplicate joint name '" + j.name + "'");
    if (j.parent < 0) {
      if (i != 0)
        throw std::invalid_argument("cannot write BVH: joint '" + j.name +
                                    "' is a second root; BVH here holds one skeleton");
    } else if (j.parent >= static_cast<int>(i)) {
      throw std::invalid_argument(
          "cannot write BVH: joint '" + j.name +
          "' comes before its parent; joints must be root first, parents before children");
    }
    const int n = static_cast<int>(j.channels.size());
    if (j.first_channel < 0 || j.first_channel + n > columns)
      throw std::invalid_argument("cannot write BVH: channels of joint '" + j.name +
                                  "' lie outside the motion's " + std::to_string(columns) +
                                  " columns");
    for (int k = 0; k < n; ++k) {
      if (column_used[j.first_channel + k])
        throw std::invalid_argument("cannot write BVH: joint '" + j.name +
                                    "' shares motion columns with another joint");
      column_used[j.first_channel + k] = true;
    }
    if (!j.offset.allFinite() || !j.end_site.allFinite())
      throw std::invalid_argument("cannot write BVH: joint '" + j.name +
                                  "' has a non-finite offset");
    for (const Eigen::Vector3d& e : j.extra_end_sites)
      if (!e.allFinite())
        throw std::invalid_argument("cannot write BVH: joint '" + j.name +
                                    "' has a non-finite End Site");
  }
  if (skeleton.channel_count() != columns)
    throw std::invalid_argument(
        "cannot write BVH: the skeleton has " + std::to_string(skeleton.channel_count()) +
        " channels but the motion has " + std::to_string(columns) + " columns");
}

void validate_frame_time(double frame_time_s) {
  if (!(frame_time_s > 0.0) || !std::isfinite(frame_time_s))
    throw std::invalid_argument("cannot write BVH: frame time must be positive and finite, is " +
                                std::to_string(frame_time_s));
}

void validate(const Motion& m) {
  if (m.skeleton.joints.empty())
    throw std::invalid_argument("cannot write BVH: the skeleton has no joints");
  validate_frame_time(m.frame_time_s);
  validate_skeleton(m.skeleton, m.channel_count());
  if (!m.values.allFinite())
    throw std::invalid_argument("cannot write BVH: the motion holds NaN or infinite values");
}

void append_offset(std::string& out, const Eigen::Vector3d& v) {
  out += "OFFSET";
  for (int k = 0; k < 3; ++k) {
    out += ' ';
    append_shortest(out, v[k]);
  }
  out += '\n';
}

// The HIERARCHY block of a valid skeleton: depth-first from the root, tab
// indentation, End Sites after a joint's child joints. Returns the motion
// columns in the order a row lists them (the joints' order in the file).
std::vector<int> append_hierarchy(std::string& out, const Skeleton& skeleton) {
  const std::vector<Joint>& joints = skeleton.joints;
  std::vector<std::vector<int>> children(joints.size());
  for (size_t i = 1; i < joints.size(); ++i)
    children[joints[i].parent].push_back(static_cast<int>(i));
  out += "HIERARCHY\n";
  std::vector<int> columns;
  columns.reserve(static_cast<size_t>(skeleton.channel_count()));
  struct Frame {
    int joint;
    size_t next_child;
  };
  std::vector<Frame> stack = {{0, 0}};
  auto indent = [&out](size_t depth) { out.append(depth, '\t'); };
  auto open = [&](int j) {
    const Joint& joint = joints[j];
    size_t depth = stack.size() - 1;
    indent(depth);
    out += depth == 0 ? "ROOT " : "JOINT ";
    out += joint.name;
    out += '\n';
    indent(depth);
    out += "{\n";
    indent(depth + 1);
    append_offset(out, joint.offset);
    indent(depth + 1);
    out += "CHANNELS ";
    out += std::to_string(joint.channels.size());
    for (Channel c : joint.channels) {
      out += ' ';
      out += channel_name(c);
    }
    out += '\n';
    for (size_t k = 0; k < joint.channels.size(); ++k)
      columns.push_back(joint.first_channel + static_cast<int>(k));
  };
  open(0);
  while (!stack.empty()) {
    Frame& f = stack.back();
    const size_t depth = stack.size() - 1;
    if (f.next_child < children[f.joint].size()) {
      int child = children[f.joint][f.next_child++];
      stack.push_back({child, 0});
      open(child);
      continue;
    }
    const Joint& joint = joints[f.joint];
    auto end_site = [&](const Eigen::Vector3d& offset) {
      indent(depth + 1);
      out += "End Site\n";
      indent(depth + 1);
      out += "{\n";
      indent(depth + 2);
      append_offset(out, offset);
      indent(depth + 1);
      out += "}\n";
    };
    if (joint.has_end_site) end_site(joint.end_site);
    for (const Eigen::Vector3d& e : joint.extra_end_sites) end_site(e);
    indent(depth);
    out += "}\n";
    stack.pop_back();
  }
  return columns;
}

void append_motion_header(std::string& out, std::uint64_t frames, double frame_time_s) {
  out += "MOTION\nFrames:\t";
  out += std::to_string(frames);
  out += "\nFrame Time:\t";
  append_shortest(out, frame_time_s);
  out += '\n';
}

// One MOTION row: the values of `row` in the order of `columns`.
template <typename T>
void append_row(std::string& out, const std::vector<int>& columns, const T* row) {
  bool first = true;
  for (int c : columns) {
    if (!first) out += ' ';
    first = false;
    append_fixed6(out, static_cast<double>(row[c]));
  }
  out += '\n';
}

}  // namespace

Motion parse_bvh(std::string_view text, const std::string& path_for_errors) {
  return Parser(text, path_for_errors).parse();
}

Motion read_bvh(const std::string& path) { return parse_bvh(read_file(path), path); }

std::string format_bvh(const Motion& m) {
  validate(m);
  std::string out;
  out.reserve(m.skeleton.joints.size() * 120 + static_cast<size_t>(m.values.size()) * 11 + 64);
  const std::vector<int> columns = append_hierarchy(out, m.skeleton);
  append_motion_header(out, static_cast<std::uint64_t>(m.frame_count()), m.frame_time_s);
  for (Eigen::Index r = 0; r < m.values.rows(); ++r)
    append_row(out, columns, m.values.data() + r * m.values.cols());
  return out;
}

std::string write_bvh(const std::string& path, const Motion& motion, Existing existing) {
  std::string text;
  try {
    text = format_bvh(motion);
  } catch (const std::invalid_argument& e) {
    throw FileError(path, 0, e.what());
  }
  return write_file_atomic(path, text, existing);
}

namespace {

// Rows are written 64 KB at a time: a recorder of 1,000 subjects holds 64 MB.
constexpr std::size_t kSpoolChunk = 1 << 16;

// An unnamed file in `folder`, gone when it is closed: O_TMPFILE, or where
// the file system lacks it, a named one unlinked at once. -1 and errno.
int open_spool(const std::string& folder) {
  int fd = ::open(folder.c_str(), O_TMPFILE | O_RDWR | O_CLOEXEC, 0600);
  if (fd >= 0 || (errno != EOPNOTSUPP && errno != EISDIR && errno != EINVAL && errno != ENOENT))
    return fd;
  std::string name = folder + "/.restyle-bvh-rows-XXXXXX";
  fd = mkostemp(name.data(), O_CLOEXEC);
  if (fd >= 0) ::unlink(name.c_str());
  return fd;
}

std::string folder_of(const std::string& path) {
  const std::string parent = std::filesystem::path(path).parent_path().string();
  return parent.empty() ? "." : parent;
}

// Copies `bytes` bytes of `from` (from its start) to the end of `to`, in
// the kernel where it can, else through a buffer, a chunk at a time; each
// chunk copied is freed in `from` (a hole punched), so that closing a take
// on a nearly full disk needs room for one chunk more than the BVH, not a
// second BVH. 0 or the errno.
constexpr std::uint64_t kCopyChunk = std::uint64_t{16} << 20;
int copy_spool(int from, int to, std::uint64_t bytes) {
  std::vector<char> buf;  // only if the kernel cannot copy
  loff_t in = 0;
  while (bytes > 0) {
    const loff_t start = in;
    std::uint64_t left = std::min(bytes, kCopyChunk);
    while (left > 0 && buf.empty()) {
      const ssize_t n = ::copy_file_range(from, &in, to, nullptr, left, 0);
      if (n > 0) {
        left -= static_cast<std::uint64_t>(n);
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && errno != EXDEV && errno != ENOSYS && errno != EOPNOTSUPP && errno != EINVAL)
        return errno;
      buf.resize(std::size_t{1} << 20);  // by hand from here on
    }
    while (left > 0) {
      const ssize_t n = ::pread(from, buf.data(), std::min<std::uint64_t>(left, buf.size()), in);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) return errno;
      if (n == 0) return EIO;  // the spool is shorter than what was written to it
      int err = 0;
      detail::write_all(to, std::string_view(buf.data(), static_cast<std::size_t>(n)), &err);
      if (err != 0) return err;
      in += n;
      left -= static_cast<std::uint64_t>(n);
    }
    // Where holes cannot be punched, the spool keeps its room until it closes.
    (void)::fallocate(from, FALLOC_FL_PUNCH_HOLE | FALLOC_FL_KEEP_SIZE, start, in - start);
    bytes -= static_cast<std::uint64_t>(in - start);
  }
  return 0;
}

}  // namespace

BvhWriter::BvhWriter(std::string path, const Skeleton& skeleton) : path_(std::move(path)) {
  check_output_file(path_);
  try {
    validate_skeleton(skeleton, skeleton.channel_count());
  } catch (const std::invalid_argument& e) {
    throw FileError(path_, 0, e.what());
  }
  columns_ = append_hierarchy(hierarchy_, skeleton);
  // No spool (no room, no descriptor left): the rows are held in memory.
  spool_fd_ = open_spool(folder_of(path_));
  if (spool_fd_ < 0) spool_error_ = errno;
}

BvhWriter::~BvhWriter() {
  if (spool_fd_ >= 0) ::close(spool_fd_);
}

bool BvhWriter::add(const float* values) {
  for (int c : columns_)
    if (!std::isfinite(values[c])) return false;
  const std::size_t start = buffer_.size();
  append_row(buffer_, columns_, values);
  last_row_.assign(buffer_, start, std::string::npos);
  ++rows_;
  if (buffer_.size() >= kSpoolChunk) spool();
  return true;
}

void BvhWriter::repeat(std::uint64_t times) {
  for (std::uint64_t i = 0; i < times; ++i) {
    buffer_ += last_row_;
    ++rows_;
    if (buffer_.size() >= kSpoolChunk) spool();
  }
}

void BvhWriter::spool() {
  if (spool_error_ != 0 || spool_fd_ < 0) return;  // held in memory from now on
  int err = 0;
  const std::size_t done = detail::write_all(spool_fd_, buffer_, &err);
  spooled_ += done;
  buffer_.erase(0, done);
  spool_error_ = err;
}

std::string BvhWriter::finish(double frame_time_s, Existing existing) {
  if (finished_) throw FileError(path_, 0, "cannot write: the BVH is already finished");
  try {
    validate_frame_time(frame_time_s);  // before anything is given up: the caller can try again
  } catch (const std::invalid_argument& e) {
    throw FileError(path_, 0, e.what());
  }
  finished_ = true;
  struct Closer {
    int& fd;
    ~Closer() {
      if (fd >= 0) ::close(fd);
      fd = -1;
    }
  } closer{spool_fd_};
  std::string head = hierarchy_;
  append_motion_header(head, rows_, frame_time_s);
  std::string tmp = path_ + ".tmp-XXXXXX";
  const int fd = mkostemp(tmp.data(), O_CLOEXEC);
  if (fd < 0) throw FileError(path_, 0, std::string("cannot write: ") + std::strerror(errno));
  int err = 0;
  detail::write_all(fd, head, &err);
  if (err == 0 && spooled_ > 0) err = copy_spool(spool_fd_, fd, spooled_);
  if (err == 0) detail::write_all(fd, buffer_, &err);
  std::string written = path_;
  if (err != 0)
    ::close(fd);
  else
    err = detail::commit(fd, tmp, path_, existing, &written);
  if (err != 0) {
    ::unlink(tmp.c_str());
    throw FileError(path_, 0, std::string("cannot write: ") + std::strerror(err));
  }
  buffer_.clear();
  buffer_.shrink_to_fit();
  return written;
}

}  // namespace restyle::io
