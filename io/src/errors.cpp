// SPDX-License-Identifier: MIT
#include "restyle/io/errors.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "files.hpp"

namespace restyle::io {
namespace {
std::string format(const std::string& path, int line, const std::string& what) {
  return line > 0 ? path + ":" + std::to_string(line) + ": " + what : path + ": " + what;
}
}  // namespace

FileError::FileError(std::string path, int line, const std::string& what)
    : std::runtime_error(format(path, line, what)),
      path_(std::move(path)),
      line_(line),
      reason_(what) {}

namespace detail {

std::size_t write_all(int fd, std::string_view bytes, int* error) {
  std::size_t done = 0;
  *error = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      *error = errno;
      break;
    }
    done += static_cast<std::size_t>(n);
  }
  return done;
}

int sync(int fd, bool data_only) {
  while ((data_only ? ::fdatasync(fd) : ::fsync(fd)) != 0)
    if (errno != EINTR) return errno;
  return 0;
}

namespace {

// `tmp` renamed to `path` unless `path` exists: 0, EEXIST or the errno.
int rename_new(const std::string& tmp, const std::string& path) {
  if (::renameat2(AT_FDCWD, tmp.c_str(), AT_FDCWD, path.c_str(), RENAME_NOREPLACE) == 0) return 0;
  if (errno != EINVAL && errno != ENOSYS) return errno;
  // A file system without RENAME_NOREPLACE: a hard link is refused on an
  // existing name too.
  if (::link(tmp.c_str(), path.c_str()) == 0) {
    ::unlink(tmp.c_str());
    return 0;
  }
  if (errno != EPERM && errno != EOPNOTSUPP && errno != ENOSYS) return errno;
  // Nor hard links (FAT, some FUSE file systems): a look, then the rename.
  if (::access(path.c_str(), F_OK) == 0) return EEXIST;
  return std::rename(tmp.c_str(), path.c_str()) == 0 ? 0 : errno;
}

constexpr int kMaxNumbered = 10000;

// The folder `path` is named in made durable too: after a rename, the new
// name is only in the folder's entries, and a power cut before the kernel
// writes them back would leave the file under its temporary name, or none.
// Best effort: the file is at its name whatever this says, and a file system
// that cannot sync a folder (EINVAL) has nothing more to give.
void sync_folder(const std::string& path) {
  std::string folder = std::filesystem::path(path).parent_path().string();
  if (folder.empty()) folder = ".";
  const int fd = ::open(folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return;
  sync(fd, false);
  ::close(fd);
}

}  // namespace

mode_t new_file_mode() {
  // The umask, read without setting it (umask() would, for a moment, for
  // every thread): /proc/self/status has it since Linux 4.7.
  mode_t mask = 022;
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line))
    if (line.rfind("Umask:", 0) == 0) {
      mask = static_cast<mode_t>(std::strtoul(line.c_str() + 6, nullptr, 8)) & 0777;
      break;
    }
  return 0666 & ~mask;
}

int commit(int fd, const std::string& tmp, const std::string& path, Existing existing,
           std::string* written) {
  int err = ::fchmod(fd, new_file_mode()) == 0 ? sync(fd, false) : errno;
  if (::close(fd) != 0 && err == 0) err = errno;
  if (err != 0) return err;
  if (existing == Existing::kReplace) {
    *written = path;
    if (std::rename(tmp.c_str(), path.c_str()) != 0) return errno;
    sync_folder(path);
    return 0;
  }
  for (int n = 1; n <= kMaxNumbered; ++n) {
    *written = n == 1 ? path : numbered_path(path, n);
    err = rename_new(tmp, *written);
    if (err == 0) sync_folder(*written);
    if (err != EEXIST) return err;
  }
  return EEXIST;
}

}  // namespace detail

std::string numbered_path(const std::string& path, int n) {
  const std::filesystem::path p(path);
  return (p.parent_path() / (p.stem().string() + "-" + std::to_string(n) + p.extension().string()))
      .string();
}

std::string write_file_atomic(const std::string& path, std::string_view content,
                              Existing existing) {
  std::string tmp = path + ".tmp-XXXXXX";
  const int fd = mkstemp(tmp.data());
  if (fd < 0) throw FileError(path, 0, std::string("cannot write: ") + std::strerror(errno));
  int err = 0;
  detail::write_all(fd, content, &err);
  if (err != 0) ::close(fd);
  std::string written = path;
  if (err == 0) err = detail::commit(fd, tmp, path, existing, &written);
  if (err != 0) {
    ::unlink(tmp.c_str());
    throw FileError(path, 0, std::string("cannot write: ") + std::strerror(err));
  }
  return written;
}

namespace {

// What `st` says a reader cannot read as a file, or nullptr.
const char* not_a_file(const struct stat& st) {
  if (S_ISDIR(st.st_mode)) return "is a directory, expected a file";
  if (S_ISCHR(st.st_mode)) return "is a character device, expected a file";
  if (S_ISBLK(st.st_mode)) return "is a block device, expected a file";
  if (S_ISSOCK(st.st_mode)) return "is a socket, expected a file";
  return nullptr;
}

// Opens `path` for reading and says what it is: FileError for what cannot
// be read as a file. A device is refused before it is opened (opening one
// can wait for a carrier, or rewind a tape), and again after, should the
// name have changed in between.
int open_to_read(const std::string& path, struct stat* st, int flags = 0) {
  if (::stat(path.c_str(), st) != 0)
    throw FileError(path, 0, std::string("cannot open: ") + std::strerror(errno));
  if (const char* what = not_a_file(*st)) throw FileError(path, 0, what);
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY | flags);
  if (fd < 0) throw FileError(path, 0, std::string("cannot open: ") + std::strerror(errno));
  if (::fstat(fd, st) != 0) {
    const int e = errno;
    ::close(fd);
    throw FileError(path, 0, std::string("cannot stat: ") + std::strerror(e));
  }
  if (const char* what = not_a_file(*st)) {
    ::close(fd);
    throw FileError(path, 0, what);
  }
  return fd;
}

}  // namespace

std::string read_file(const std::string& path) {
  struct stat st {};
  const int fd = open_to_read(path, &st);
  std::string out;
  if (S_ISREG(st.st_mode) && st.st_size > 0) out.reserve(static_cast<std::size_t>(st.st_size));
  char chunk[1 << 16];
  while (true) {
    const ssize_t n = ::read(fd, chunk, sizeof chunk);
    if (n == 0) break;
    if (n < 0) {
      if (errno == EINTR) continue;
      const int e = errno;
      ::close(fd);
      throw FileError(path, 0, std::string("read error: ") + std::strerror(e));
    }
    out.append(chunk, static_cast<std::size_t>(n));
  }
  ::close(fd);
  return out;
}

MappedFile::MappedFile(const std::string& path) {
  struct stat st {};
  // Without waiting for a writer, should it be a pipe.
  const int fd = open_to_read(path, &st, O_NONBLOCK);
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    throw FileError(path, 0, "is not a regular file");
  }
  size_ = static_cast<std::size_t>(st.st_size);
  if (size_ > 0) {
    void* p = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE, fd, 0);
    if (p == MAP_FAILED) {
      // A file system that cannot map it: read onto the heap instead.
      ::close(fd);
      copy_ = read_file(path);
      data_ = copy_.data();
      size_ = copy_.size();
      return;
    }
    data_ = static_cast<const char*>(p);
    mapped_ = true;
    ::madvise(p, size_, MADV_SEQUENTIAL);
  }
  ::close(fd);  // the mapping stays
}

MappedFile::~MappedFile() {
  if (mapped_) ::munmap(const_cast<char*>(data_), size_);
}

void MappedFile::release_before(std::size_t offset) noexcept {
  // In steps of 8 MiB (a multiple of any page size): one call for many records.
  constexpr std::size_t kStep = std::size_t{8} << 20;
  if (!mapped_) return;
  if (offset < released_) released_ = 0;  // read again from the start (a loop)
  if (offset < released_ + kStep) return;
  offset = std::min(offset, size_) / kStep * kStep;
  ::madvise(const_cast<char*>(data_) + released_, offset - released_, MADV_DONTNEED);
  released_ = offset;
}

}  // namespace restyle::io
