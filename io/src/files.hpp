// SPDX-License-Identifier: MIT
#pragma once

#include <sys/types.h>

#include <cstddef>
#include <string>
#include <string_view>

#include "restyle/io/errors.hpp"

// The system calls behind io's file writes (write_file_atomic, the recording
// writer), each again after EINTR: a recorder's Ctrl-C must not fail a write.
namespace restyle::io::detail {

// Writes `bytes` to `fd`; returns how many were written. `*error` is 0 when
// all were, else the errno that stopped it.
std::size_t write_all(int fd, std::string_view bytes, int* error);

// fdatasync (`data_only`) or fsync; 0 or the errno.
int sync(int fd, bool data_only);

// The mode a file made with open(..., 0666) would have: 0666 less the
// process's umask (0644 under the usual 022).
mode_t new_file_mode();

// Gives `tmp`, open as `fd`, its final name: new_file_mode() (not mkstemp's
// 0600), fsync, close (in every case), rename to `path` or, with
// Existing::kKeep when `path` exists, to the first free numbered_path(),
// then fsync of the folder. 0 or the errno of the step that failed; `tmp` is
// left where it is then. `*written` is the name taken.
int commit(int fd, const std::string& tmp, const std::string& path, Existing existing,
           std::string* written);

}  // namespace restyle::io::detail
