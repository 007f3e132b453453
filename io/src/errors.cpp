// SPDX-License-Identifier: MIT
#include "restyle/io/errors.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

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

void write_file_atomic(const std::string& path, std::string_view content) {
  std::string tmp = path + ".tmp-XXXXXX";
  int fd = mkstemp(tmp.data());
  if (fd < 0) throw FileError(path, 0, std::string("cannot write: ") + std::strerror(errno));
  const char* p = content.data();
  size_t left = content.size();
  while (left > 0) {
    ssize_t n = ::write(fd, p, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      int e = errno;
      ::close(fd);
      ::unlink(tmp.c_str());
      throw FileError(path, 0, std::string("cannot write: ") + std::strerror(e));
    }
    p += n;
    left -= static_cast<size_t>(n);
  }
  // Files are made 0644 like any other output, not mkstemp's 0600.
  const bool synced = ::fchmod(fd, 0644) == 0 && ::fsync(fd) == 0;
  int err = errno;
  const bool closed = ::close(fd) == 0;  // closed in every case: no descriptor leaks
  if (!closed && synced) err = errno;
  if (!synced || !closed) {
    ::unlink(tmp.c_str());
    throw FileError(path, 0, std::string("cannot write: ") + std::strerror(err));
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    int e = errno;
    ::unlink(tmp.c_str());
    throw FileError(path, 0, std::string("cannot write: ") + std::strerror(e));
  }
}

std::string read_file(const std::string& path) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0)
    throw FileError(path, 0, std::string("cannot open: ") + std::strerror(errno));
  if (S_ISDIR(st.st_mode)) throw FileError(path, 0, "is a directory, expected a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FileError(path, 0, std::string("cannot open: ") + std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw FileError(path, 0, "read error");
  return ss.str();
}

}  // namespace restyle::io
