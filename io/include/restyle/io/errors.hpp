// SPDX-License-Identifier: MIT
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>

namespace restyle::io {

// A startup error about one file: what() is the one line a user sees,
// "PATH:LINE: WHAT" (or "PATH: WHAT" when line is 0).
class FileError : public std::runtime_error {
 public:
  FileError(std::string path, int line, const std::string& what);
  const std::string& path() const { return path_; }
  int line() const { return line_; }
  const std::string& reason() const { return reason_; }  // WHAT alone

 private:
  std::string path_;
  int line_;
  std::string reason_;
};

// What a write does when its file already exists.
enum class Existing : std::uint8_t {
  kReplace,  // the new file takes the name
  kKeep,     // the old file keeps it; the new one takes NAME-2.EXT (or -3, ...)
};

// The name `path` takes as the `n`th of its kind (n >= 2): "take.bvh" ->
// "take-2.bvh".
std::string numbered_path(const std::string& path, int n);

// Writes `content` to `path` through a temporary file in the same folder and
// a rename, so that a reader never sees a half-written file and a failure
// leaves nothing behind. Returns the path written: `path`, or with kKeep the
// first free numbered_path() when `path` exists (never an existing file,
// even when another writer takes a name at the same moment). Throws
// FileError naming the path and the reason.
std::string write_file_atomic(const std::string& path, std::string_view content,
                              Existing existing = Existing::kReplace);

// The whole file, or FileError ("cannot open", "is a directory", ...).
std::string read_file(const std::string& path);

}  // namespace restyle::io
