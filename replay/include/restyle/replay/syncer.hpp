// SPDX-License-Identifier: MIT
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

namespace restyle::replay {

// Makes the recorder's open files durable from a thread of its own, once a
// period. fdatasync waits for the disk: a millisecond or more on an SSD
// that honours flushes, tens on a network share or a spinning disk. Done on
// the thread that reads the stream, once a second for every subject, it
// held the reading up for as long; a hundred performers on a slow share
// could take longer than the second, and the stream's queue would then
// grow until libzmq dropped frames. Here a slow disk makes the files
// durable later, and costs no frame.
//
// Each file is synced through a descriptor of its own, so the writer may
// finish, rename or close its file while a sync is under way. add(),
// remove() and error() never wait for a sync.
class Syncer {
 public:
  // fdatasync's stand-in: 0, or the errno of the failure. One that throws
  // counts as EIO.
  using SyncFn = std::function<int(int fd)>;
  // fdatasync, again after EINTR.
  static int fdatasync_file(int fd);

  explicit Syncer(std::chrono::milliseconds every, SyncFn sync = fdatasync_file);
  // stop(), then closes every descriptor.
  ~Syncer();
  Syncer(const Syncer&) = delete;
  Syncer& operator=(const Syncer&) = delete;

  // Syncs the file of `own_fd` from the next round on; the syncer owns that
  // descriptor (RecordingWriter::duplicate_fd()) and closes it. A handle, or
  // -1 when `own_fd` is -1 (no descriptor could be made, EMFILE) or it
  // cannot be taken (out of memory; it is closed): the caller syncs that
  // file itself.
  int add(int own_fd);
  // No more syncs of `handle`'s file; its descriptor is closed after the
  // round under way.
  void remove(int handle);
  // The errno of the first failed sync of `handle`'s file, or 0. A file
  // whose sync failed is not synced again.
  int error(int handle) const;
  // Stops the thread, after the sync under way (if any); error() still
  // answers, with what that last sync said. No round runs after.
  void stop();
  // Rounds finished: every file synced once each.
  std::uint64_t rounds() const { return rounds_.load(); }
  // How long the round under way has run (zero between rounds): a disk
  // that takes seconds, or a share that stalls, shows here.
  std::chrono::steady_clock::duration round_under_way() const;

 private:
  struct File {
    int fd = -1;                // the syncer's own; closed under mutex_
    std::atomic<int> error{0};  // set by the thread, read by error()
    std::atomic<bool> removed{false};
  };
  void run();

  const std::chrono::milliseconds every_;
  const SyncFn sync_;
  mutable std::mutex mutex_;  // guards files_; never held during a sync
  std::condition_variable wake_;
  std::vector<std::unique_ptr<File>> files_;  // a handle is an index
  std::vector<File*> round_;                  // the thread's copy of what to sync
  // Set under mutex_ (so the wait sees it), read without it by the round
  // under way.
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> rounds_{0};
  std::atomic<std::int64_t> round_began_{0};  // steady_clock ticks; 0 between rounds
  std::thread thread_;                        // last: started once the rest is made
};

}  // namespace restyle::replay
