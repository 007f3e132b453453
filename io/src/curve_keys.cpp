// SPDX-License-Identifier: MIT
#include "restyle/io/curve_keys.hpp"

#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zmq.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string_view>

#include "restyle/io/errors.hpp"

namespace restyle::io {
namespace {

constexpr std::size_t kZ85Chars = 40;

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw KeyFileError("key file " + path + ": " + what);
}

std::string mode_text(mode_t mode) {
  char b[8];
  std::snprintf(b, sizeof b, "%04o", static_cast<unsigned>(mode & 07777));
  return b;
}

bool z85_key(std::string_view s) {
  if (s.size() != kZ85Chars) return false;
  std::uint8_t bin[32];
  const std::string copy(s);
  return zmq_z85_decode(bin, copy.c_str()) != nullptr;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}

struct KeyFile {
  std::string public_z85, secret_z85, bare_z85;
};

// Reads at most 64 KiB: a key file is a few lines.
KeyFile parse_key_file(const std::string& path, int fd) {
  std::string text;
  char buf[4096];
  for (;;) {
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n < 0) {
      if (errno == EINTR) continue;
      fail(path, std::string("cannot read: ") + std::strerror(errno));
    }
    if (n == 0) break;
    text.append(buf, static_cast<std::size_t>(n));
    if (text.size() > 65536) fail(path, "longer than 64 KiB; a key file is a few lines");
  }
  KeyFile k;
  std::size_t at = 0;
  int line_no = 0;
  while (at <= text.size()) {
    std::size_t end = text.find('\n', at);
    if (end == std::string::npos) end = text.size();
    std::string_view line = trim(std::string_view(text).substr(at, end - at));
    at = end + 1;
    ++line_no;
    if (line.empty() || line.front() == '#') continue;
    // Z85 has '=' in its alphabet: a bare key is recognised before "name = value".
    if (z85_key(line)) {
      if (!k.bare_z85.empty()) fail(path, "holds more than one bare key line");
      k.bare_z85 = std::string(line);
      continue;
    }
    const std::size_t eq = line.find('=');
    if (eq == std::string_view::npos)
      fail(path, "line " + std::to_string(line_no) + " is neither a 40-character Z85 key nor " +
                     "'public-key = \"...\"' / 'secret-key = \"...\"'");
    const std::string_view name = trim(line.substr(0, eq));
    std::string_view value = trim(line.substr(eq + 1));
    if (name != "public-key" && name != "secret-key") continue;
    if (value.size() >= 2 && value.front() == '"' && value.back() == '"')
      value = value.substr(1, value.size() - 2);
    if (!z85_key(value))
      fail(path, "the " + std::string(name) + " on line " + std::to_string(line_no) +
                     " is not 40 Z85 characters");
    std::string& slot = name == "public-key" ? k.public_z85 : k.secret_z85;
    if (!slot.empty()) fail(path, "holds two " + std::string(name) + " lines");
    slot = std::string(value);
  }
  return k;
}

struct Fd {
  int fd = -1;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

// Opens without following a symlink's target's permissions blindly: the
// checks are made on the opened file itself (fstat), not on the name.
int open_checked(const std::string& path, mode_t forbidden, const char* forbidden_what,
                 struct stat* st) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY | O_NONBLOCK);
  if (fd < 0) fail(path, std::string("cannot open: ") + std::strerror(errno));
  if (::fstat(fd, st) != 0) {
    const int e = errno;
    ::close(fd);
    fail(path, std::string("cannot stat: ") + std::strerror(e));
  }
  if (!S_ISREG(st->st_mode)) {
    ::close(fd);
    fail(path, "is not a regular file");
  }
  if (st->st_mode & forbidden) {
    ::close(fd);
    fail(path, std::string("has mode ") + mode_text(st->st_mode) + ", " + forbidden_what +
                   "; refused (chmod " + (forbidden == 0077 ? "600" : "644") + " it)");
  }
  return fd;
}

// The one public key of a file that must hold only that (a public-key line
// or a bare key line); `secret_hint` says what to give instead of a secret.
std::string the_public_key(const std::string& path, const KeyFile& k, const char* secret_hint) {
  if (!k.secret_z85.empty()) fail(path, std::string("holds a secret key; ") + secret_hint);
  if (!k.public_z85.empty() && !k.bare_z85.empty()) fail(path, "holds two public keys");
  const std::string z85 = !k.public_z85.empty() ? k.public_z85 : k.bare_z85;
  if (z85.empty()) fail(path, "holds no public key");
  return z85;
}

}  // namespace

bool curve_available() { return zmq_has("curve") == 1; }

CurveKeyPair read_secret_key_file(const std::string& path) {
  struct stat st {};
  Fd f{open_checked(path, 0077, "so group or others may read or change the secret key", &st)};
  const KeyFile k = parse_key_file(path, f.fd);
  const std::string secret = !k.secret_z85.empty() ? k.secret_z85 : k.bare_z85;
  if (secret.empty()) fail(path, "holds no secret key");
  if (!k.secret_z85.empty() && !k.bare_z85.empty())
    fail(path, "holds a bare key line and a secret-key line");
  char pub[kZ85Chars + 1];
  if (zmq_curve_public(pub, secret.c_str()) != 0)
    fail(path, std::string("cannot derive the public key: ") + zmq_strerror(zmq_errno()));
  if (!k.public_z85.empty() && k.public_z85 != pub)
    fail(path, "its public-key line does not belong to its secret key");
  return CurveKeyPair{pub, secret};
}

std::vector<std::string> read_client_keys(const std::string& dir) {
  struct stat st {};
  if (::stat(dir.c_str(), &st) != 0)
    throw KeyFileError("client key folder " + dir + ": " + std::strerror(errno));
  if (!S_ISDIR(st.st_mode)) throw KeyFileError("client key folder " + dir + ": is not a folder");
  if (st.st_mode & 0022)
    throw KeyFileError("client key folder " + dir + ": has mode " + mode_text(st.st_mode) +
                       ", so group or others may add a key; refused (chmod 755 it)");
  std::unique_ptr<DIR, int (*)(DIR*)> d(::opendir(dir.c_str()), &::closedir);
  if (!d) throw KeyFileError("client key folder " + dir + ": " + std::strerror(errno));
  std::vector<std::string> names;
  while (const dirent* e = ::readdir(d.get()))
    if (e->d_name[0] != '.') names.emplace_back(e->d_name);
  std::sort(names.begin(), names.end());
  std::vector<std::string> keys;
  for (const std::string& name : names) {
    const std::string path = dir + "/" + name;
    struct stat fst {};
    Fd f{open_checked(path, 0022, "so group or others may change who is allowed in", &fst)};
    const std::string z85 = the_public_key(path, parse_key_file(path, f.fd),
                                           "the client folder takes public keys only");
    std::string bin(32, '\0');
    zmq_z85_decode(reinterpret_cast<std::uint8_t*>(bin.data()), z85.c_str());
    keys.push_back(std::move(bin));
  }
  if (keys.empty())
    throw KeyFileError("client key folder " + dir + ": holds no key, so no client could connect");
  return keys;
}

std::string read_public_key_file(const std::string& path) {
  struct stat st {};
  Fd f{open_checked(path, 0022, "so group or others may change which server is trusted", &st)};
  return the_public_key(path, parse_key_file(path, f.fd), "give the other side's public key only");
}

CurveKeyPair write_key_pair(const std::string& path) {
  CurveKeyPair k;
  char pub[kZ85Chars + 1], sec[kZ85Chars + 1];
  if (zmq_curve_keypair(pub, sec) != 0)
    throw KeyFileError(std::string("cannot make a CURVE key pair: ") + zmq_strerror(zmq_errno()));
  k.public_z85 = pub;
  k.secret_z85 = sec;
  // Neither name may be a device or a pipe: the rename would replace it
  // (restyled --curve-keygen /dev/null, as root).
  for (const std::string& file : {path, path + ".pub"}) {
    try {
      check_output_file(file);
    } catch (const FileError& e) {
      fail(file, e.reason());
    }
  }
  const auto write = [](const std::string& file, const std::string& text, mode_t mode) {
    const std::string tmp = file + ".tmp" + std::to_string(::getpid());
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, mode);
    if (fd < 0) fail(file, std::string("cannot create: ") + std::strerror(errno));
    bool ok = ::fchmod(fd, mode) == 0 &&
              ::write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size()) &&
              ::fsync(fd) == 0;
    ok = (::close(fd) == 0) && ok;
    if (!ok || std::rename(tmp.c_str(), file.c_str()) != 0) {
      const int e = errno;
      ::unlink(tmp.c_str());
      fail(file, std::string("cannot write: ") + std::strerror(e));
    }
  };
  write(path,
        "# restyled CURVE key pair: keep this file private (mode 0600).\n"
        "public-key = \"" +
            k.public_z85 + "\"\nsecret-key = \"" + k.secret_z85 + "\"\n",
        0600);
  write(path + ".pub",
        "# restyled CURVE public key: give it to the other side.\npublic-key = \"" + k.public_z85 +
            "\"\n",
        0644);
  return k;
}

}  // namespace restyle::io
