// SPDX-License-Identifier: MIT
#pragma once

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

// Writes `content` to `path` through a temporary file in the same folder and
// a rename, so that a reader never sees a half-written file and a failure
// leaves nothing behind. Throws FileError naming the path and the reason.
void write_file_atomic(const std::string& path, std::string_view content);

// The whole file, or FileError ("cannot open", "is a directory", ...).
std::string read_file(const std::string& path);

}  // namespace restyle::io
