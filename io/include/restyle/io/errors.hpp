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

// Throws FileError when `path` exists and is not a regular file (nor a
// symbolic link, which a write replaces, leaving what it points to): the
// rename that finishes a write would put a file in place of a device, a
// pipe or a socket (as root, `-o /dev/null --overwrite` replaced /dev/null).
// Every writer here checks before it starts, and once more at its rename.
void check_output_file(const std::string& path);

// Writes `content` to `path` through a temporary file in the same folder and
// a rename, so that a reader never sees a half-written file and a failure
// leaves nothing behind. Returns the path written: `path`, or with kKeep the
// first free numbered_path() when `path` exists (never an existing file,
// even when another writer takes a name at the same moment). Throws
// FileError naming the path and the reason.
std::string write_file_atomic(const std::string& path, std::string_view content,
                              Existing existing = Existing::kReplace);

// The whole file, or FileError ("cannot open", "is a directory", "is a
// character device", ...). A pipe is read to its end; a device or a socket
// is refused (/dev/zero would be read until memory ran out).
std::string read_file(const std::string& path);

// A regular file mapped read-only: its bytes without a copy on the heap, for
// a file larger than memory would hold twice (restyle-replay repair of a
// take of hours). FileError as read_file's, and "is not a regular file" for
// a pipe. Where the file system cannot map it, the file is read onto the
// heap instead.
//
// A file truncated under the mapping, or a read error of the disk, would be
// a SIGBUS on the next read of a page it took away. A MappedFile catches
// that signal for its own bytes: from the page that failed to the end, its
// bytes read as zeros, and lost_from() says from where they are not
// trusted. A reader checks readable() (or lost_from()) before it trusts
// what it read, and reports lost_error().
// A SIGBUS anywhere else goes where it went before (the handler installed
// before, or the default, which ends the process). At most 256 files are
// guarded at once; one more is read onto the heap.
class MappedFile {
 public:
  explicit MappedFile(const std::string& path);
  ~MappedFile();
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;

  std::string_view bytes() const { return {data_, size_}; }
  // The offset (a page's start) from which the bytes are not trusted, or
  // npos while every byte read came from the file. Set by a fault: from the
  // page before the one that faulted, which a truncation inside it left with
  // zeros at its end.
  std::size_t lost_from() const noexcept;
  // Reads `part` (a view into bytes()), the page after it too, and says
  // whether all of it came from the file: false for a part the file lost, or
  // a part a truncation cut. True for a view that is not into bytes().
  bool readable(std::string_view part) const noexcept;
  // Whether anything read may not be the file's: lost_from() is set, or the
  // file is now shorter than it was mapped (one fstat; a cut inside the last
  // page faults nowhere). For a reader at its end, before it trusts the whole.
  bool lost() const noexcept;
  // "PATH: changed while it was read: ...", naming lost_from().
  FileError lost_error() const;
  // Gives the pages before `offset` back to the kernel: a reader that goes
  // through the file keeps its memory flat. Bytes there stay readable (read
  // from the file again when touched); an offset before what was given back
  // so far starts again from the start (a reader that loops).
  void release_before(std::size_t offset) noexcept;

 private:
  std::string path_;
  const char* data_ = nullptr;
  std::size_t size_ = 0;
  std::size_t released_ = 0;
  int guard_ = -1;    // the slot of the SIGBUS guard, or -1 (not mapped)
  int fd_ = -1;       // the mapped file's
  std::string copy_;  // where the file could not be mapped
};

}  // namespace restyle::io
