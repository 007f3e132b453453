// SPDX-License-Identifier: MIT
#include "restyle/replay/syncer.hpp"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <new>

namespace restyle::replay {

int Syncer::fdatasync_file(int fd) {
  while (::fdatasync(fd) != 0)
    if (errno != EINTR) return errno;
  return 0;
}

Syncer::Syncer(std::chrono::milliseconds every, SyncFn sync)
    : every_(every), sync_(std::move(sync)), thread_([this] { run(); }) {}

Syncer::~Syncer() {
  stop();
  for (const auto& f : files_)
    if (f->fd >= 0) ::close(f->fd);
}

void Syncer::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_one();
  if (thread_.joinable()) thread_.join();
}

int Syncer::add(int own_fd) {
  if (own_fd < 0) return -1;
  try {
    auto f = std::make_unique<File>();
    std::lock_guard<std::mutex> lock(mutex_);
    files_.push_back(std::move(f));
    files_.back()->fd = own_fd;
    return static_cast<int>(files_.size() - 1);
  } catch (const std::bad_alloc&) {
    ::close(own_fd);
    return -1;
  }
}

void Syncer::remove(int handle) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (handle < 0 || static_cast<std::size_t>(handle) >= files_.size()) return;
  files_[static_cast<std::size_t>(handle)]->removed = true;
}

std::chrono::steady_clock::duration Syncer::round_under_way() const {
  const std::int64_t began = round_began_;
  if (began == 0) return {};
  return std::chrono::steady_clock::now().time_since_epoch() -
         std::chrono::steady_clock::duration(began);
}

int Syncer::error(int handle) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (handle < 0 || static_cast<std::size_t>(handle) >= files_.size()) return 0;
  return files_[static_cast<std::size_t>(handle)]->error.load();
}

void Syncer::run() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    wake_.wait_for(lock, every_, [this] { return stop_.load(); });
    if (stop_) return;
    // Descriptors are closed only here, under the lock, between rounds: a
    // sync never runs on one that was closed (and perhaps reused).
    round_.clear();
    try {
      round_.reserve(files_.size());  // so that the loop below cannot throw
    } catch (const std::bad_alloc&) {
      continue;  // the next round tries again
    }
    for (const auto& f : files_) {
      if (f->removed && f->fd >= 0) {
        ::close(f->fd);
        f->fd = -1;
      }
      if (f->fd >= 0 && f->error == 0) round_.push_back(f.get());
    }
    lock.unlock();
    round_began_ =
        std::max<std::int64_t>(1, std::chrono::steady_clock::now().time_since_epoch().count());
    for (File* f : round_) {
      if (stop_) break;
      if (f->removed) continue;
      int err = EIO;
      try {
        err = sync_(f->fd);
      } catch (...) {
      }
      if (err != 0) f->error = err;
    }
    round_began_ = 0;
    rounds_.fetch_add(1);
    lock.lock();
  }
}

}  // namespace restyle::replay
