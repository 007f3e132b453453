// SPDX-License-Identifier: MIT
// restyled's getpid() (daemon/pid_cache.cpp), linked into this test as it is
// into restyled: the id it answers from memory is the kernel's, in the
// process and in the child of a fork, and it is the definition the shared
// libraries (libzmq) bind to.
#include <dlfcn.h>
#include <gtest/gtest.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <zmq.hpp>

namespace {

pid_t kernel_pid() { return static_cast<pid_t>(::syscall(SYS_getpid)); }

TEST(PidCache, AnswersTheKernelsId) { EXPECT_EQ(::getpid(), kernel_pid()); }

TEST(PidCache, IsTheDefinitionLibrariesFind) {
  // What libzmq's call to getpid() resolves to: the first definition in the
  // global scope, this executable's if it exports one.
  void* const found = ::dlsym(RTLD_DEFAULT, "getpid");
  ASSERT_NE(found, nullptr);
  EXPECT_EQ(found, reinterpret_cast<void*>(&::getpid))
      << "getpid() is the C library's: the executable does not export its own";
  void* const libc = ::dlsym(RTLD_NEXT, "getpid");
  EXPECT_NE(libc, found) << "no C library definition behind this one";
}

TEST(PidCache, AChildOfForkAnswersItsOwnId) {
  const pid_t parent = ::getpid();
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    // 0: right; 1: the parent's id, stale; 2: some other wrong id.
    const pid_t own = ::getpid();
    ::_exit(own == kernel_pid() ? 0 : own == parent ? 1 : 2);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_NE(WEXITSTATUS(status), 1) << "the child of a fork got its parent's id";
  EXPECT_EQ(WEXITSTATUS(status), 0);
  EXPECT_EQ(::getpid(), parent);
}

TEST(PidCache, AnswersFromMemory) {
  // A child of a raw clone() runs no fork handler: the id it is answered
  // with can only come from memory (the parent's), while the kernel gives
  // the child's own. A getpid() that asked the kernel every time would
  // answer the child's.
  const pid_t parent = ::getpid();
  const auto child = static_cast<pid_t>(::syscall(SYS_clone, SIGCHLD, 0, 0, 0, 0));
  ASSERT_GE(child, 0);
  if (child == 0) ::_exit(::getpid() == parent && kernel_pid() != parent ? 0 : 1);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "getpid() asked the kernel: nothing is cached";
}

TEST(PidCache, LibzmqStillSeesAFork) {
  // libzmq compares the id with the one its sockets started with, to refuse
  // work in a forked child; a stale id would hide the fork from it. In the
  // child, a socket of the parent's context must fail with EINTR (libzmq's
  // answer to "this process forked") rather than work on as if it were the
  // parent.
  zmq::context_t ctx(1);
  zmq::socket_t pull(ctx, zmq::socket_type::pull);
  pull.bind("inproc://pid-cache");
  zmq::message_t msg;
  EXPECT_FALSE(pull.recv(msg, zmq::recv_flags::dontwait));  // the parent: nothing, EAGAIN
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    const int rc = zmq_recv(pull.handle(), nullptr, 0, ZMQ_DONTWAIT);
    ::_exit(rc == -1 && zmq_errno() == EINTR ? 0 : 1);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "libzmq in the child did not notice the fork";
}

}  // namespace
