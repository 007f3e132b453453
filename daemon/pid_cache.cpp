// SPDX-License-Identifier: MIT
// getpid() answered from memory in restyled. libzmq asks the kernel for the
// process id on every mailbox check and every signal it sends (it compares
// it with the id it started with, to notice a fork). That is three or four
// system calls for every frame restyled passes on, and on the virtual
// machines measured here each costs about 0.9 us (docs/BENCHMARKS.md).
// restyled's own definition takes the place of the C library's for the
// whole process. The id is read once at start and again in the child of
// every fork() (pthread_atfork), so it is never stale for a process that
// forks through the C library; restyled itself never forks.
#include <pthread.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <atomic>

namespace {

std::atomic<pid_t> g_pid{0};

void refresh_pid() noexcept {
  g_pid.store(static_cast<pid_t>(::syscall(SYS_getpid)), std::memory_order_relaxed);
}

[[maybe_unused]] const bool g_registered = [] {
  refresh_pid();
  return ::pthread_atfork(nullptr, nullptr, refresh_pid) == 0;
}();

}  // namespace

extern "C" pid_t getpid() noexcept {
  const pid_t pid = g_pid.load(std::memory_order_relaxed);
  // 0 only before this file's initialiser ran (another one asking early).
  return pid != 0 ? pid : static_cast<pid_t>(::syscall(SYS_getpid));
}
