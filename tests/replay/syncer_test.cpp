// SPDX-License-Identifier: MIT
// replay/syncer: the recorder's files made durable off its receiving thread.
#include "restyle/replay/syncer.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <functional>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "support/test_support.hpp"

namespace restyle::replay {
namespace {

using namespace std::chrono_literals;

ino_t inode_of(int fd) {
  struct stat st {};
  return ::fstat(fd, &st) == 0 ? st.st_ino : 0;
}

bool eventually(const std::function<bool()>& done) {
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  while (!done() && std::chrono::steady_clock::now() < deadline) std::this_thread::sleep_for(1ms);
  return done();
}

std::size_t open_descriptors() {
  std::size_t n = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator("/proc/self/fd")) ++n;
  return n;
}

// Three files, and what the stand-in sync saw of each (by inode): how often,
// on which threads. `behave` decides what a sync of file i returns.
struct Disk {
  explicit Disk(const std::string& dir) {
    for (int i = 0; i < 3; ++i) {
      fds.push_back(
          ::open((dir + "/f" + std::to_string(i)).c_str(), O_CREAT | O_WRONLY | O_CLOEXEC, 0644));
      inodes.push_back(inode_of(fds.back()));
    }
  }
  ~Disk() {
    for (int fd : fds) ::close(fd);
  }
  Syncer::SyncFn fn() {
    return [this](int fd) {
      const ino_t ino = inode_of(fd);
      int i = 0;
      while (i < 3 && inodes[static_cast<std::size_t>(i)] != ino) ++i;
      std::unique_lock<std::mutex> lock(mutex);
      threads.insert(std::this_thread::get_id());
      ++syncs[i];
      return behave ? behave(i, lock) : 0;
    };
  }
  int count(int i) {
    std::lock_guard<std::mutex> lock(mutex);
    return syncs[i];
  }
  std::vector<int> fds;
  std::vector<ino_t> inodes;
  std::mutex mutex;
  std::map<int, int> syncs;  // 3: a descriptor of none of the files
  std::set<std::thread::id> threads;
  std::function<int(int, std::unique_lock<std::mutex>&)> behave;

  // File 0's syncs wait until release(), then return `then`.
  void hang_first(int then) {
    behave = [this, then](int i, std::unique_lock<std::mutex>& lock) {
      if (i != 0) return 0;
      hung = true;
      released_cv.wait(lock, [this] { return released; });
      hung = false;
      return then;
    };
  }
  // True once a sync of file 0 waits.
  bool wait_hung() {
    return eventually([&] {
      std::lock_guard<std::mutex> lock(mutex);
      return hung;
    });
  }
  void release() {
    {
      std::lock_guard<std::mutex> lock(mutex);
      released = true;
    }
    released_cv.notify_all();
  }
  std::condition_variable released_cv;
  bool released = false, hung = false;
  struct ReleaseOnExit {
    Disk& disk;
    ~ReleaseOnExit() { disk.release(); }
  };
};

TEST(Syncer, SyncsEveryFileEachRoundOnItsOwnThread) {
  Disk disk(test::temp_dir("syncer-rounds"));
  Syncer syncer(5ms, disk.fn());
  for (int fd : disk.fds) ASSERT_GE(syncer.add(::fcntl(fd, F_DUPFD_CLOEXEC, 0)), 0);
  const std::uint64_t added = syncer.rounds();  // rounds before the last add may miss a file
  ASSERT_TRUE(eventually([&] { return syncer.rounds() >= added + 3; }));
  for (int i = 0; i < 3; ++i) EXPECT_GE(disk.count(i), 2) << "file " << i;
  EXPECT_EQ(disk.count(3), 0);
  std::lock_guard<std::mutex> lock(disk.mutex);
  EXPECT_EQ(disk.threads.size(), 1u);
  EXPECT_EQ(disk.threads.count(std::this_thread::get_id()), 0u);
}

TEST(Syncer, AFailedSyncIsToldAndNotTriedAgain) {
  Disk disk(test::temp_dir("syncer-fails"));
  disk.behave = [](int i, std::unique_lock<std::mutex>&) { return i == 1 ? EIO : 0; };
  Syncer syncer(5ms, disk.fn());
  std::vector<int> handles;
  for (int fd : disk.fds) handles.push_back(syncer.add(::fcntl(fd, F_DUPFD_CLOEXEC, 0)));
  ASSERT_TRUE(eventually([&] { return syncer.error(handles[1]) != 0; }));
  EXPECT_EQ(syncer.error(handles[1]), EIO);
  const std::uint64_t seen = syncer.rounds();
  ASSERT_TRUE(eventually([&] { return syncer.rounds() >= seen + 3; }));
  EXPECT_EQ(disk.count(1), 1);
  EXPECT_GE(disk.count(0), 3);
  EXPECT_EQ(syncer.error(handles[0]), 0);
  EXPECT_EQ(syncer.error(handles[2]), 0);
  EXPECT_EQ(syncer.add(-1), -1);  // no descriptor: the caller syncs that file
  EXPECT_EQ(syncer.error(-1), 0);
  EXPECT_EQ(syncer.error(99), 0);
}

// While one sync does not return, the recorder's calls do: add, error and
// remove take the lock that a sync is never made under.
TEST(Syncer, ASyncThatHangsHoldsUpNoCaller) {
  Disk disk(test::temp_dir("syncer-hangs"));
  disk.hang_first(0);
  Syncer syncer(5ms, disk.fn());
  const Disk::ReleaseOnExit release_on_exit{disk};  // before the syncer's join, however it ends
  const int first = syncer.add(::fcntl(disk.fds[0], F_DUPFD_CLOEXEC, 0));
  const int second = syncer.add(::fcntl(disk.fds[1], F_DUPFD_CLOEXEC, 0));
  ASSERT_TRUE(disk.wait_hung());
  const std::uint64_t rounds = syncer.rounds();
  const auto waited = syncer.round_under_way();
  std::this_thread::sleep_for(5ms);
  EXPECT_GE(syncer.round_under_way(), waited + 5ms) << "the round under way is not timed";
  const int third = syncer.add(::fcntl(disk.fds[2], F_DUPFD_CLOEXEC, 0));
  EXPECT_GE(third, 0);
  EXPECT_EQ(syncer.error(first), 0);
  syncer.remove(second);  // taken out while the round that holds it waits: not synced
  EXPECT_EQ(syncer.rounds(), rounds);
  EXPECT_EQ(disk.count(1), 0);
  disk.release();
  ASSERT_TRUE(eventually([&] { return disk.count(2) >= 2; }));
  EXPECT_EQ(disk.count(1), 0);
  EXPECT_GE(disk.count(0), 2);
}

// A sync under way when the syncer is stopped is waited for, and what it
// says is still told: the recorder stops the syncer, then asks, then
// finishes its files (a failure seen only here would be lost to the
// file's own fsync).
TEST(Syncer, StoppingWaitsForTheSyncUnderWayAndKeepsWhatItSaid) {
  Disk disk(test::temp_dir("syncer-stop"));
  disk.hang_first(EIO);
  Syncer syncer(5ms, disk.fn());
  const Disk::ReleaseOnExit release_on_exit{disk};  // before the syncer's join, however it ends
  const int first = syncer.add(::fcntl(disk.fds[0], F_DUPFD_CLOEXEC, 0));
  const int second = syncer.add(::fcntl(disk.fds[1], F_DUPFD_CLOEXEC, 0));
  ASSERT_TRUE(disk.wait_hung());
  std::atomic<bool> stopped{false};
  std::thread stopper([&] {
    syncer.stop();
    stopped = true;
  });
  std::this_thread::sleep_for(20ms);
  EXPECT_FALSE(stopped) << "stop() did not wait for the sync under way";
  disk.release();
  stopper.join();
  EXPECT_EQ(syncer.round_under_way(), std::chrono::steady_clock::duration::zero());
  EXPECT_EQ(syncer.error(first), EIO);
  // The round was cut short at the stop: the file after it was not synced.
  EXPECT_EQ(disk.count(1), 0);
  EXPECT_EQ(syncer.error(second), 0);
}

// Every descriptor given is closed: one removed, after the round under way;
// the rest when the syncer goes.
TEST(Syncer, ClosesEveryDescriptorItIsGiven) {
  Disk disk(test::temp_dir("syncer-closes"));
  const std::size_t before = open_descriptors();
  {
    Syncer syncer(5ms, disk.fn());
    std::vector<int> handles;
    for (int fd : disk.fds) handles.push_back(syncer.add(::fcntl(fd, F_DUPFD_CLOEXEC, 0)));
    EXPECT_EQ(open_descriptors(), before + 3);
    syncer.remove(handles[0]);
    ASSERT_TRUE(eventually([&] { return open_descriptors() == before + 2; }));
    ASSERT_TRUE(eventually([&] { return syncer.rounds() >= 2; }));
  }
  EXPECT_EQ(open_descriptors(), before);
}

}  // namespace
}  // namespace restyle::replay
