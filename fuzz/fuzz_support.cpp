// SPDX-License-Identifier: MIT
#include "fuzz_support.hpp"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <vector>

#include "restyle/core/synth.hpp"
#include "restyle/core/train.hpp"
#include "restyle/io/checksum.hpp"
#include "restyle/io/model_file.hpp"

namespace restyle::fuzz {

void fail(const char* what) {
  std::fprintf(stderr, "fuzz property violated: %s\n", what);
  std::abort();
}

const StyleLibrary& synth_library() {
  static const StyleLibrary lib = [] {
    SynthOptions base;
    base.duration_s = 8;
    base.noise_deg = 0.5;
    const Motion normal = synthesize_gait(base);
    StyleLibrary l;
    l.skeleton = normal.skeleton;
    TrainOptions options;
    options.samples_per_step = 8;  // a smaller model: faster executions, the same code
    std::vector<const Motion*> bp{&normal};
    l.actions.push_back(build_action_model("walk", "normal", bp, options));
    for (const char* style : {"elderly", "exhausted"}) {
      SynthOptions t = base;
      t.style = style_preset(style);
      t.seed = 2;
      const Motion target = synthesize_gait(t);
      std::vector<const Motion*> tp{&target};
      l.actions.back().offsets.push_back(train_offset(l.actions.back(), bp, tp, style, options));
    }
    return l;
  }();
  return lib;
}

const std::string& model_path() {
  static const std::string path = [] {
    if (const char* env = std::getenv("RESTYLE_FUZZ_MODEL"); env && *env) return std::string(env);
    static char dir[] = "/tmp/restyle-fuzz-XXXXXX";
    if (!mkdtemp(dir)) fail("cannot make a temporary folder");
    const std::string p = std::string(dir) + "/synth.rslib";
    io::save_library(p, synth_library());
    std::atexit([] {  // a fuzz run ends with exit(): leave nothing in /tmp
      std::remove((std::string(dir) + "/synth.rslib").c_str());
      ::rmdir(dir);
    });
    return p;
  }();
  return path;
}

std::unique_ptr<daemon::Daemon> make_daemon(int max_subjects) {
  spdlog::set_level(spdlog::level::off);
  daemon::DaemonConfig c;
  c.model_path = model_path();
  // Nothing is bound there: the input is fed through handle_input().
  c.sub_endpoints = {"inproc://restyle-fuzz-in"};
  c.pub_endpoint = "inproc://restyle-fuzz-out";
  c.control_endpoint = "inproc://restyle-fuzz-control";
  c.max_subjects = max_subjects;
  c.style = "elderly";
  return std::make_unique<daemon::Daemon>(c);
}

bool RecordReader::next(Record* r) {
  if (data_.size() < 4) return false;
  r->kind = static_cast<std::uint8_t>(data_[0]);
  r->subject = static_cast<std::uint8_t>(data_[1]);
  const std::size_t len = static_cast<unsigned char>(data_[2]) |
                          (static_cast<std::size_t>(static_cast<unsigned char>(data_[3])) << 8);
  data_.remove_prefix(4);
  r->bytes = data_.substr(0, len);
  data_.remove_prefix(r->bytes.size());
  return true;
}

std::string record(std::uint8_t kind, std::uint8_t subject, std::string_view bytes) {
  if (bytes.size() > 0xffff) throw std::length_error("record longer than 65535 bytes");
  std::string out;
  out.push_back(static_cast<char>(kind));
  out.push_back(static_cast<char>(subject));
  out.push_back(static_cast<char>(bytes.size() & 0xff));
  out.push_back(static_cast<char>(bytes.size() >> 8));
  out.append(bytes);
  return out;
}

std::string subject_name(std::uint8_t subject) {
  static const char* const kNames[] = {"alice", "bob", "carol"};
  const int s = subject % 8;
  return s < 3 ? kNames[s] : "s" + std::to_string(subject);
}

std::string frame_library_payload(std::string_view payload) {
  const std::uint32_t crc = io::crc32(0, payload);
  std::string out("RSTYLIB\n", 8);
  const auto put = [&](std::uint64_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xffu));
  };
  put(io::kLibraryFormatVersion, 4);
  put(payload.size(), 8);
  put(crc, 4);
  out.append(payload);
  return out;
}

}  // namespace restyle::fuzz
