// SPDX-License-Identifier: MIT
// getpid() answered from memory in restyled. libzmq asks the kernel for the
// process id on every mailbox check and every signal it sends (it compares
// it with the id it started with, to notice a fork). That is three or four
// system calls for every frame restyled passes on, and on the virtual
// machines measured here each costs about 0.9 us (docs/BENCHMARKS.md,
// stop 16). restyled's own definition takes the place of the C library's
// for the whole process: the executable exports it, and the shared
// libraries' calls bind to the first definition they find.
//
// The id is read once at start and again in the child of every fork()
// (pthread_atfork). It is stale where no fork handler runs: in a child of
// _Fork(), vfork(), posix_spawn() or a raw clone(), and inside a fork
// handler registered before this one. glibc stopped caching the id itself
// (2.25) for those cases; restyled starts none of them, and a child of
// vfork or posix_spawn only runs exec. Should the handler not register, the
// cache is left empty and every call goes to the kernel.
#include <pthread.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <atomic>

namespace {

std::atomic<pid_t> g_pid{0};  // 0: not cached, ask the kernel

void refresh_pid() noexcept {
  g_pid.store(static_cast<pid_t>(::syscall(SYS_getpid)), std::memory_order_relaxed);
}

[[maybe_unused]] const bool g_cached = [] {
  if (::pthread_atfork(nullptr, nullptr, refresh_pid) != 0) return false;
  refresh_pid();
  return true;
}();

}  // namespace

extern "C" pid_t getpid() noexcept {
  const pid_t pid = g_pid.load(std::memory_order_relaxed);
  return pid != 0 ? pid : static_cast<pid_t>(::syscall(SYS_getpid));
}
