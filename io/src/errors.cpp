// SPDX-License-Identifier: MIT
#include "restyle/io/errors.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdint>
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
    // A device or a pipe made under the name since the writer's check is
    // not replaced either (check_output_file).
    struct stat st {};
    if (::lstat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode) && !S_ISLNK(st.st_mode))
      return EEXIST;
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

void check_output_file(const std::string& path) {
  struct stat st {};
  if (::lstat(path.c_str(), &st) != 0 || S_ISREG(st.st_mode) || S_ISLNK(st.st_mode)) return;
  const char* what = S_ISDIR(st.st_mode)    ? "a directory"
                     : S_ISCHR(st.st_mode)  ? "a character device"
                     : S_ISBLK(st.st_mode)  ? "a block device"
                     : S_ISFIFO(st.st_mode) ? "a pipe"
                     : S_ISSOCK(st.st_mode) ? "a socket"
                                            : "not a regular file";
  throw FileError(path, 0,
                  std::string("is ") + what + ", not a file an output can be written to (its " +
                      "place would be taken); give a file name");
}

std::string write_file_atomic(const std::string& path, std::string_view content,
                              Existing existing) {
  check_output_file(path);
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

namespace {
// The SIGBUS guard of the mapped files. The handler may run on any thread at
// any moment, so what it reads is a fixed table of atomics, and what it calls
// is system calls alone (mmap, sigaction, raise).
constexpr std::size_t kLostNone = static_cast<std::size_t>(-1);
constexpr int kGuardSlots = 256;
struct GuardSlot {
  std::atomic<bool> taken{false};        // owned by a MappedFile
  std::atomic<std::uintptr_t> begin{0};  // 0 while the slot is not armed
  std::atomic<std::uintptr_t> end{0};
  std::atomic<std::size_t> lost_from{kLostNone};
};
GuardSlot g_guard[kGuardSlots];
struct sigaction g_before_guard {};
std::uintptr_t g_page_size = 4096;

void on_sigbus(int sig, siginfo_t* info, void* context) {
  const int saved_errno = errno;
  // si_code > 0: raised by the kernel for an address, not sent by a process.
  if (info != nullptr && info->si_code > 0) {
    const auto at = reinterpret_cast<std::uintptr_t>(info->si_addr);
    for (GuardSlot& slot : g_guard) {
      const std::uintptr_t begin = slot.begin.load(std::memory_order_acquire);
      const std::uintptr_t end = slot.end.load(std::memory_order_acquire);
      if (begin == 0 || at < begin || at >= end) continue;
      // Zeros from the page that failed to the mapping's end, in its place:
      // the read that faulted is done again and goes on, and what comes
      // after a truncation is not asked of the disk page by page.
      const std::uintptr_t page = at & ~(g_page_size - 1);
      if (::mmap(reinterpret_cast<void*>(page), end - page, PROT_READ,
                 MAP_PRIVATE | MAP_ANONYMOUS | MAP_FIXED, -1, 0) == MAP_FAILED)
        break;
      // A truncation inside the page before left zeros at its end, with no
      // fault: that page is not trusted either.
      std::size_t lost = slot.lost_from.load(std::memory_order_relaxed);
      const std::size_t offset = page - begin >= g_page_size ? page - begin - g_page_size : 0;
      while (offset < lost && !slot.lost_from.compare_exchange_weak(lost, offset)) {
      }
      errno = saved_errno;
      return;
    }
  }
  // Not one of ours: where it went before the guard. (sa_handler and
  // sa_sigaction share their storage: SIG_DFL and SIG_IGN are told apart
  // first, whatever the flags.)
  const bool was_default = g_before_guard.sa_handler == SIG_DFL;
  const bool was_ignored = g_before_guard.sa_handler == SIG_IGN;
  if (!was_default && !was_ignored) {
    if ((g_before_guard.sa_flags & SA_SIGINFO) != 0)
      g_before_guard.sa_sigaction(sig, info, context);
    else
      g_before_guard.sa_handler(sig);
  } else {
    // A fault that repeats on return: ignored, it would repeat forever, and
    // the kernel ends the process for it whatever the disposition. Sent by a
    // process, or a machine check that is not consumed here: ignored stays
    // ignored.
    const bool repeats = info != nullptr && info->si_code > 0 && info->si_code != BUS_MCEERR_AO;
    if (was_default || repeats) {
      // The default, once this handler returns (the signal is blocked until
      // then): the process ends by SIGBUS, with its core, as without us.
      struct sigaction dfl {};
      dfl.sa_handler = SIG_DFL;
      ::sigemptyset(&dfl.sa_mask);
      ::sigaction(SIGBUS, &dfl, nullptr);
      ::raise(SIGBUS);
    }
  }
  errno = saved_errno;
}

// A slot for [begin, begin + size), or -1 when all are taken.
int arm_guard(const void* begin, std::size_t size) {
  static const bool installed = [] {
    g_page_size = static_cast<std::uintptr_t>(::sysconf(_SC_PAGESIZE));
    struct sigaction sa {};
    sa.sa_sigaction = on_sigbus;
    sa.sa_flags = SA_SIGINFO | SA_RESTART | SA_ONSTACK;
    ::sigemptyset(&sa.sa_mask);
    // The action before is read first: from the moment the guard is in, a
    // SIGBUS not of ours goes to it.
    return ::sigaction(SIGBUS, nullptr, &g_before_guard) == 0 &&
           ::sigaction(SIGBUS, &sa, nullptr) == 0;
  }();
  if (!installed) return -1;
  for (int i = 0; i < kGuardSlots; ++i) {
    bool free = false;
    if (!g_guard[i].taken.compare_exchange_strong(free, true)) continue;
    const auto b = reinterpret_cast<std::uintptr_t>(begin);
    g_guard[i].lost_from.store(kLostNone, std::memory_order_relaxed);
    g_guard[i].end.store(b + size, std::memory_order_release);
    g_guard[i].begin.store(b, std::memory_order_release);
    return i;
  }
  return -1;
}

void disarm_guard(int i) {
  g_guard[i].begin.store(0, std::memory_order_release);
  g_guard[i].end.store(0, std::memory_order_release);
  g_guard[i].taken.store(false, std::memory_order_release);
}
}  // namespace

MappedFile::MappedFile(const std::string& path) : path_(path) {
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
    const int slot = p == MAP_FAILED ? -1 : arm_guard(p, size_);
    if (slot < 0) {
      // A file system that cannot map it, or no guard left for one more:
      // read onto the heap instead.
      if (p != MAP_FAILED) ::munmap(p, size_);
      ::close(fd);
      copy_ = read_file(path);
      data_ = copy_.data();
      size_ = copy_.size();
      return;
    }
    data_ = static_cast<const char*>(p);
    guard_ = slot;
    fd_ = fd;  // kept, for readable() to ask for the size at the last page
    ::madvise(p, size_, MADV_SEQUENTIAL);
    return;
  }
  ::close(fd);
}

MappedFile::~MappedFile() {
  if (guard_ < 0) return;
  disarm_guard(guard_);
  ::munmap(const_cast<char*>(data_), size_);
  ::close(fd_);
}

namespace {
// Lowers slot's lost offset to `offset` (the lowest one stays).
void lower_lost(GuardSlot& slot, std::size_t offset) {
  std::size_t lost = slot.lost_from.load(std::memory_order_relaxed);
  while (offset < lost && !slot.lost_from.compare_exchange_weak(lost, offset)) {
  }
}

// When the file `fd` is now shorter than `end` bytes, marks slot's bytes lost
// from the page its new end falls in.
void lose_past_size(int fd, GuardSlot& slot, std::size_t end) {
  struct stat st {};
  if (::fstat(fd, &st) == 0 && static_cast<std::size_t>(st.st_size) < end)
    lower_lost(slot, static_cast<std::size_t>(st.st_size) / g_page_size * g_page_size);
}
}  // namespace

std::size_t MappedFile::lost_from() const noexcept {
  if (guard_ < 0) return std::string_view::npos;
  // The handler ran on this thread, between the reads before and this load.
  std::atomic_signal_fence(std::memory_order_seq_cst);
  const std::size_t lost = g_guard[guard_].lost_from.load(std::memory_order_acquire);
  return lost == kLostNone ? std::string_view::npos : lost;
}

bool MappedFile::readable(std::string_view part) const noexcept {
  if (guard_ < 0 || part.empty()) return true;
  const auto at = reinterpret_cast<std::uintptr_t>(part.data());
  const auto base = reinterpret_cast<std::uintptr_t>(data_);
  if (at < base || at >= base + size_) return true;
  // One byte of each page it spans, and of the page after (a page that is
  // gone faults there; a truncation inside the part's last page leaves zeros
  // at its end without a fault, and the page after is gone then).
  const std::size_t first = at - base;
  const std::size_t last = std::min(first + part.size(), size_) - 1;
  const auto touch = [this](std::size_t i) { (void)*static_cast<const volatile char*>(data_ + i); };
  for (std::size_t i = first; i <= last; i += g_page_size) touch(i);
  touch(last);
  const std::size_t next_page = (last / g_page_size + 1) * g_page_size;
  if (next_page < size_) {
    touch(next_page);
  } else {
    // The mapping's last page has no page after it: the file's size says.
    lose_past_size(fd_, g_guard[guard_], last + 1);
  }
  return lost_from() > last;
}

bool MappedFile::lost() const noexcept {
  if (guard_ < 0) return false;
  lose_past_size(fd_, g_guard[guard_], size_);
  return lost_from() != std::string_view::npos;
}

FileError MappedFile::lost_error() const {
  return FileError(path_, 0,
                   "changed while it was read: from byte " + std::to_string(lost_from()) +
                       " on it could no longer be read (the file was truncated, or the disk "
                       "failed a read); nothing from there is trusted");
}

void MappedFile::release_before(std::size_t offset) noexcept {
  // In steps of 8 MiB (a multiple of any page size): one call for many records.
  constexpr std::size_t kStep = std::size_t{8} << 20;
  if (guard_ < 0) return;
  if (offset < released_) released_ = 0;  // read again from the start (a loop)
  if (offset < released_ + kStep) return;
  offset = std::min(offset, size_) / kStep * kStep;
  ::madvise(const_cast<char*>(data_) + released_, offset - released_, MADV_DONTNEED);
  released_ = offset;
}

}  // namespace restyle::io
