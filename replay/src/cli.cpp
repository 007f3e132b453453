// SPDX-License-Identifier: MIT
#include "restyle/replay/cli.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cctype>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "restyle/io/command_line.hpp"
#include "restyle/io/errors.hpp"
#include "restyle/replay/control_client.hpp"
#include "restyle/replay/player.hpp"
#include "restyle/replay/recorder.hpp"
#include "restyle/replay/repair.hpp"

namespace restyle::replay {
namespace {

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_stop(int) { g_stop = 1; }

void install_stop_handlers() {
  g_stop = 0;
  struct sigaction sa {};
  sa.sa_handler = on_stop;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;  // no SA_RESTART: a blocking call returns and the loop sees the flag
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

// A whole-string number, or a UsageError naming the option.
double parse_number(const std::string& text, const std::string& option, const std::string& want) {
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size())
    throw UsageError(option + " must be " + want + ", found '" + text + "'");
  return v;
}

// The progress bar on a terminal: elapsed, frames, rate, late frames.
class ProgressBar {
 public:
  void update(const PlayProgress& p) {
    const auto now = std::chrono::steady_clock::now();
    if (now - last_ < std::chrono::milliseconds(100) && p.frames_sent != p.frames_total) return;
    last_ = now;
    char b[200];
    const double rate = p.elapsed_s > 0.05 ? static_cast<double>(p.frames_sent) / p.elapsed_s : 0;
    std::string bar;
    if (p.frames_total > 0) {
      const int width = 30;
      const auto done = static_cast<int>(width * p.frames_sent / p.frames_total);
      bar = "[" + std::string(static_cast<std::size_t>(done), '=') +
            std::string(static_cast<std::size_t>(width - done), ' ') + "] ";
      std::snprintf(b, sizeof b, "\r%s%3d%%  %6.1f s  %llu/%llu frames  %6.1f frames/s  %llu late ",
                    bar.c_str(), static_cast<int>(100 * p.frames_sent / p.frames_total),
                    p.elapsed_s, static_cast<unsigned long long>(p.frames_sent),
                    static_cast<unsigned long long>(p.frames_total), rate,
                    static_cast<unsigned long long>(p.late_frames));
    } else {
      std::snprintf(b, sizeof b, "\r(looping)  %6.1f s  %llu frames  %6.1f frames/s  %llu late ",
                    p.elapsed_s, static_cast<unsigned long long>(p.frames_sent), rate,
                    static_cast<unsigned long long>(p.late_frames));
    }
    std::fputs(b, stderr);
    drawn_ = true;
  }
  void clear() {
    if (drawn_) std::fputs("\r\033[K", stderr);
  }

 private:
  std::chrono::steady_clock::time_point last_{};
  bool drawn_ = false;
};

struct PlayArgs {
  std::string curve_secret, curve_clients;
  std::vector<std::string> files, subjects;
  std::string pub, rate = "20", speed = "1";
  bool loop = false, no_wait = false;
  int wait = 1;
  double drain = 1;
};

int do_play(const PlayArgs& a) {
  PlayOptions o;
  o.files = a.files;
  o.subjects = a.subjects;
  o.pub_endpoint = a.pub;
  o.curve_secret = a.curve_secret;
  o.curve_clients = a.curve_clients;
  o.rate_hz =
      a.rate == "native" ? 0.0 : parse_number(a.rate, "--rate", "'native' or a frame rate in Hz");
  if (a.rate != "native" && !(o.rate_hz > 0))
    throw UsageError("--rate must be 'native' or a frame rate in Hz > 0, found '" + a.rate + "'");
  o.speed =
      a.speed == "max" ? 0.0 : parse_number(a.speed, "--speed", "'max' or a clock scale (0 = max)");
  o.loop = a.loop;
  o.wait_subscribers = a.no_wait ? 0 : a.wait;
  o.drain_s = a.drain;
  Player player(o);
  const bool tty = isatty(STDERR_FILENO) == 1;
  if (tty)
    std::fprintf(
        stderr, "restyle-replay: playing on %s%s\n", player.endpoint().c_str(),
        o.wait_subscribers > 0
            ? ("; waiting for " + std::to_string(o.wait_subscribers) + " subscriber(s)").c_str()
            : "");
  ProgressBar bar;
  std::function<void(const PlayProgress&)> progress;
  if (tty) progress = [&](const PlayProgress& p) { bar.update(p); };
  player.set_status([&](const std::string& line) {
    bar.clear();
    std::fprintf(stderr, "restyle-replay play: %s\n", line.c_str());
  });
  const PlaySummary sum = player.run(g_stop, progress);
  bar.clear();
  std::printf("%s\n", format_summary(sum).c_str());
  // Stopped before it could start: nothing was played, which a script must
  // not take for a take played.
  int status = sum.never_started ? 1 : 0;
  // A file that went away while it played ended its subject early: an error.
  for (const PlaySubjectSummary& s : sum.subjects)
    if (!s.lost.empty()) {
      std::fprintf(stderr, "restyle-replay: %s\n", s.lost.c_str());
      status = 1;
    }
  return status;
}

// --curve-server and --curve-key on a client command: CLI11 checks that both
// or neither are given (bad usage, exit 2); a missing or bad file is a key
// file error (exit 1, as in restyled).
void add_curve_client_options(CLI::App* command, CurveClient& curve, const std::string& side) {
  CLI::Option* server =
      command->add_option("--curve-server", curve.server_key_file,
                          "CURVE: restyled's public key file (the FILE.pub of `restyled "
                          "--curve-keygen FILE`), when its " +
                              side + " uses CURVE");
  CLI::Option* key = command->add_option("--curve-key", curve.key_file,
                                         "CURVE: this client's key pair file (mode 0600); restyled "
                                         "must hold its public key in its allowed folder");
  server->needs(key);
  key->needs(server);
}

struct RecordArgs {
  CurveClient curve;
  std::string sub, out, format = "bvh";
  bool format_given = false;
  std::vector<std::string> subjects;
  std::uint64_t frames = 0;
  double duration = 0;
  bool overwrite = false, through_end = false;
};

// A recorder keeps two files open a subject while a take goes (a BVH's
// journal and its rows' spool; a native file), so the soft limit on open
// files (often 1,024) would stop it near 500 subjects: it takes the hard one.
// An unlimited hard limit is capped by the kernel's fs.nr_open.
void raise_open_file_limit() {
  struct rlimit r {};
  if (getrlimit(RLIMIT_NOFILE, &r) != 0 || r.rlim_cur >= r.rlim_max) return;
  r.rlim_cur = r.rlim_max;
  if (setrlimit(RLIMIT_NOFILE, &r) == 0) return;
  unsigned long long nr_open = 0;
  if (std::FILE* f = std::fopen("/proc/sys/fs/nr_open", "r")) {
    if (std::fscanf(f, "%llu", &nr_open) != 1) nr_open = 0;
    std::fclose(f);
  }
  if (nr_open == 0 || nr_open <= r.rlim_cur) return;
  r.rlim_cur = static_cast<rlim_t>(nr_open);
  (void)setrlimit(RLIMIT_NOFILE, &r);
}

int do_record(const RecordArgs& a) {
  raise_open_file_limit();
  RecordOptions o;
  o.sub_endpoint = a.sub;
  o.curve = a.curve;
  o.output = a.out;
  o.subjects = a.subjects;
  o.format = a.format == "native" ? RecordFormat::kNative : RecordFormat::kBvh;
  // One file: its extension and the format agree. -o take.rsrec held a BVH
  // (the default format), and the crash hint's repair of it then wrote a
  // native recording, repair taking the format from the name.
  std::error_code ec;
  const bool one_file = !a.out.empty() && a.out.back() != '/' &&
                        !std::filesystem::is_directory(a.out, ec) && a.subjects.size() <= 1;
  std::string ext = one_file ? std::filesystem::path(a.out).extension().string() : "";
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".rsrec" || ext == ".bvh") {
    const RecordFormat named = ext == ".rsrec" ? RecordFormat::kNative : RecordFormat::kBvh;
    if (!a.format_given)
      o.format = named;
    else if (named != o.format)
      throw UsageError("-o " + a.out + " names a " +
                       (named == RecordFormat::kNative ? "native recording" : "BVH") +
                       " but --format is " + a.format + "; give a ." +
                       (o.format == RecordFormat::kNative ? "rsrec" : "bvh") +
                       " name or leave --format out");
  }
  o.max_frames = a.frames;
  o.duration_s = a.duration;
  o.overwrite = a.overwrite;
  o.through_end = a.through_end;
  Recorder recorder(o);
  recorder.set_status([](const std::string& line) {
    std::fprintf(stderr, "restyle-replay record: %s\n", line.c_str());
  });
  RecordSummary sum;
  try {
    sum = recorder.run(g_stop);
  } catch (const io::FileError&) {
    // One take could not be written: the others were, and are told.
    if (!recorder.written_summary().subjects.empty())
      std::fputs(format_summary(recorder.written_summary()).c_str(), stdout);
    throw;
  }
  std::fputs(format_summary(sum).c_str(), stdout);
  return 0;
}

struct ControlArgs {
  CurveClient curve;
  std::string endpoint = "tcp://127.0.0.1:5571";
  double timeout_s = 2;
  std::string subject, style, reload_path;
  bool all = false, on = false, off = false, force = false;
  float weight = 1;
  float ramp_s = 0;
};

int do_control(const ControlArgs& a, const std::string& command) {
  v1::ControlRequest req;
  const auto target = [&](auto* msg) {
    if (a.all == !a.subject.empty())
      throw UsageError("control " + command + ": give --subject NAME or --all");
    if (a.all)
      msg->set_all_subjects(true);
    else
      msg->set_subject(a.subject);
  };
  if (command == "list") {
    req.mutable_list();
  } else if (command == "stats") {
    req.mutable_stats();
  } else if (command == "set-style") {
    v1::SetStyle* s = req.mutable_set_style();
    target(s);
    s->set_style(a.style);
    s->set_weight(a.weight);
    s->set_ramp_s(a.ramp_s);
  } else if (command == "bypass") {
    if (a.on && a.off) throw UsageError("control bypass: give --on or --off, not both");
    if (!a.on && !a.off) throw UsageError("control bypass: give --on or --off");
    v1::SetBypass* b = req.mutable_set_bypass();
    target(b);
    b->set_on(a.on);
    b->set_ramp_s(a.ramp_s);
  } else {
    req.mutable_reload()->set_path(a.reload_path);
    req.mutable_reload()->set_force(a.force);
  }
  const v1::ControlReply reply = control_request(a.endpoint, req, a.timeout_s, a.curve);
  if (!reply.ok()) {
    std::fprintf(stderr, "restyle-replay: control %s: %s\n", command.c_str(),
                 reply.error().c_str());
    return 1;
  }
  if (command == "list") {
    std::fputs(format_list(reply).c_str(), stdout);
  } else if (command == "stats") {
    std::fputs(format_stats(reply).c_str(), stdout);
  } else if (command == "set-style") {
    std::printf("set-style %s: %s (weight %g, ramp %g s): ok\n",
                a.all ? "all subjects" : a.subject.c_str(),
                a.style.empty() ? "no style" : a.style.c_str(), a.weight, a.ramp_s);
  } else if (command == "bypass") {
    std::printf("bypass %s: %s (ramp %g s): ok\n", a.all ? "all subjects" : a.subject.c_str(),
                a.on ? "on" : "off", a.ramp_s);
  } else {
    std::printf("reload: serving %s\n", reply.model_path().c_str());
    for (const std::string& n : reply.notes()) std::printf("reload: %s\n", n.c_str());
  }
  return 0;
}

}  // namespace

int run_replay_cli(int argc, char** argv) {
  CLI::App app{
      "restyle-replay: play motion files into a restyle stream, record streams to files, repair\n"
      "damaged recordings, and talk to restyled's control socket. The stream is docs/PROTOCOL.md: "
      "ZeroMQ multipart\n"
      "[topic, protobuf] on frame/<subject>, skeleton/<subject>, eos/<subject>.",
      "restyle-replay"};
  app.require_subcommand(1);

  PlayArgs pa;
  CLI::App* play = app.add_subcommand(
      "play",
      "play BVH files and native recordings into a stream (XPUB, bound), one subject per file,\n"
      "all at once. Each skeleton is announced before the first frame and every second; frame k\n"
      "leaves at start + k*dt/speed on an absolute schedule (late frames are counted) and carries\n"
      "capture_time_us = start + k*dt; each subject ends with an end-of-stream message. A\n"
      "progress bar on a terminal, one summary line otherwise. SIGINT/SIGTERM stop it (end of\n"
      "stream sent); stopped before it could start, it exits 1.");
  play->add_option("files", pa.files, "BVH files and native recordings (.rsrec)")->required();
  play->add_option("--pub", pa.pub, "endpoint to bind, e.g. tcp://127.0.0.1:5560")->required();
  play->add_option("--rate", pa.rate,
                   "'native' (the file's frame time) or Hz: BVH clips are resampled, angles on the "
                   "short arc; recordings always play as recorded")
      ->capture_default_str();
  play->add_option("--speed", pa.speed,
                   "clock scale (0.5 = half speed); 0 or 'max' = as fast as the slowest subscriber "
                   "takes (frames are never dropped)")
      ->capture_default_str();
  play->add_flag("--loop", pa.loop, "start over at the end of each file (no end of stream)");
  // One name each time it is given: `--subject a --subject b f1 f2` took the
  // files as names too.
  play->add_option("--subject", pa.subjects,
                   "subject name per file, in order, once per name: --subject a --subject b "
                   "(default: the file name, or the recorded subject of a recording)")
      ->allow_extra_args(false);
  CLI::Option* wait =
      play->add_option("--wait-subscribers", pa.wait,
                       "before the first frame, wait until N subscriptions cover every subject's "
                       "frame/, skeleton/ and eos/ topics (the topics not covered yet are said "
                       "after a second, then every 10 s)")
          ->capture_default_str()
          ->check(io::kNonNegative);
  play->add_flag("--no-wait", pa.no_wait, "start at once, subscribed or not")->excludes(wait);
  play->add_option("--drain", pa.drain,
                   "after the end of stream, keep the stream open up to SECONDS while subscribers "
                   "are connected, for them to take what was sent (one still behind its queue "
                   "loses the rest when the player closes); 0 = close at once; after a stop, "
                   "1 s at most")
      ->capture_default_str()
      ->check(io::finite_range(0, kMaxDrainS));
  CLI::Option* secret = play->add_option(
      "--curve-secret", pa.curve_secret,
      "CURVE server: this player's key pair file (mode 0600, from `restyled --curve-keygen`); "
      "its FILE.pub is restyled's --input-curve-server");
  CLI::Option* clients = play->add_option(
      "--curve-clients", pa.curve_clients,
      "CURVE server: folder of the public keys let in (restyled's --input-curve-secret FILE.pub)");
  secret->needs(clients);
  clients->needs(secret);

  RecordArgs ra;
  CLI::App* record = app.add_subcommand(
      "record",
      "record a stream (SUB, connected) into one file per subject, with the stream's skeleton\n"
      "and frame time. Stops at the end of stream of every recorded subject (not with\n"
      "--through-end), at --frames or --duration, or on SIGINT/SIGTERM. Each file takes its\n"
      "name complete when recording stops; until then the stream goes to disk as it comes,\n"
      "into NAME.partial-XXXXXX (a BVH's as NAME.bvh.rsrec.partial-XXXXXX), which `repair`\n"
      "turns into the file after a crash.\n"
      "Gaps in frame numbers are reported (a BVH holds the previous frame). A source that\n"
      "restarts (its frame numbers from the start again) begins a new take, NAME-take2, and\n"
      "the take before is written then.");
  record->add_option("--sub", ra.sub, "endpoint to connect to, e.g. tcp://127.0.0.1:5570")
      ->required();
  record
      ->add_option("-o,--output", ra.out,
                   "a file for one subject; a folder (SUBJECT.bvh or SUBJECT.rsrec inside) when it "
                   "is a folder, ends in '/', or several --subject are given")
      ->required();
  record
      ->add_option("--subject", ra.subjects,
                   "record this subject (once per name: --subject a --subject b; default: all)")
      ->allow_extra_args(false);
  record
      ->add_option("--format", ra.format,
                   "bvh or native (every field of every message); default: native for an -o "
                   "FILE.rsrec, else bvh")
      ->check(CLI::IsMember({"bvh", "native"}));
  record->add_option("--frames", ra.frames, "stop once every subject has N frames (0 = no limit)")
      ->capture_default_str()
      // CLI11 reads an unsigned number with strtoull, which takes -5 for
      // 2^64 - 5: no limit.
      ->check(io::kNonNegative);
  record->add_option("--duration", ra.duration, "stop after S seconds (0 = no limit)")
      ->capture_default_str()
      ->check(io::kNonNegative);
  record->add_flag("--through-end", ra.through_end,
                   "do not stop at an end of stream: a subject whose stream ends and begins again "
                   "(a source played again) gets its next take, NAME-take2; stop with --frames, "
                   "--duration or SIGINT");
  record->add_flag("--overwrite", ra.overwrite,
                   "replace an existing file; without it a take whose file exists is written as "
                   "NAME-2.bvh (or the next free number): a take is never lost to a reused name");
  add_curve_client_options(record, ra.curve, "output (--output-curve-secret)");

  std::string repair_in, repair_out;
  bool repair_overwrite = false;
  CLI::App* repair = app.add_subcommand(
      "repair",
      "write the good records of a damaged or cut-off native recording (.rsrec) into a new one,\n"
      "or into the BVH record would have written: what a recorder that was killed, a full disk\n"
      "or a bad copy left (record names its partial file, NAME.partial-XXXXXX, as it starts).\n"
      "Every record kept is checked by its CRC-32; a damaged record is lost, the records after\n"
      "it are found again. Reports each damaged place by byte offset. Also upgrades a format-1\n"
      "file to format 2.");
  repair->add_option("file", repair_in, "the damaged recording, or a recorder's partial file")
      ->required();
  repair
      ->add_option("-o,--output", repair_out,
                   "the file to write (not FILE itself): a native recording, or a BVH when it "
                   "ends in .bvh")
      ->required();
  repair->add_flag("--overwrite", repair_overwrite, "replace OUT when it exists (kept by default)");

  ControlArgs ca;
  CLI::App* control = app.add_subcommand(
      "control", "one request to restyled's control socket (REQ/REP, docs/PROTOCOL.md section 5)");
  control->require_subcommand(1);
  control->fallthrough();
  control->add_option("--control", ca.endpoint, "restyled's control endpoint")
      ->capture_default_str();
  control->add_option("--timeout", ca.timeout_s, "seconds to wait for the reply")
      ->capture_default_str()
      ->check(io::kPositive);
  add_curve_client_options(control, ca.curve, "control socket (--control-curve-secret)");
  CLI::App* c_list = control->add_subcommand("list", "styles, actions and subjects");
  CLI::App* c_stats =
      control->add_subcommand("stats", "frame counts, pass-through reasons, latency percentiles");
  CLI::App* c_style = control->add_subcommand("set-style", "select a style for a subject or all");
  c_style->add_option("--style", ca.style, "style name; \"\" = none")->required();
  c_style->add_option("--subject", ca.subject, "the subject");
  c_style->add_flag("--all", ca.all, "every subject, and the default for new ones");
  c_style->add_option("--weight", ca.weight, "weight 0..1")
      ->capture_default_str()
      ->check(io::finite_range(0, 1));
  c_style->add_option("--ramp", ca.ramp_s, "crossfade seconds")
      ->capture_default_str()
      ->check(io::kNonNegative);
  CLI::App* c_bypass = control->add_subcommand("bypass", "bypass on or off");
  c_bypass->add_option("--subject", ca.subject, "the subject");
  c_bypass->add_flag("--all", ca.all, "every subject");
  c_bypass->add_flag("--on", ca.on, "output = input");
  c_bypass->add_flag("--off", ca.off, "restyle again");
  c_bypass->add_option("--ramp", ca.ramp_s, "crossfade seconds")
      ->capture_default_str()
      ->check(io::kNonNegative);
  CLI::App* c_reload = control->add_subcommand("reload", "load the model file again, or PATH");
  c_reload->add_option("path", ca.reload_path, "another model file");
  c_reload->add_flag("--force", ca.force,
                     "load it even when it does not fit the skeleton of a subject the current "
                     "model restyles (such subjects are then passed through); without it, "
                     "that reload is refused and the current model keeps serving");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return io::usage_exit(app, e);
  }
  try {
    if (*play || *record) install_stop_handlers();
    if (*play) return do_play(pa);
    if (*record) {
      ra.format_given = record->get_option("--format")->count() > 0;
      return do_record(ra);
    }
    if (*repair) {
      std::fputs(format_repair(repair_recording(repair_in, repair_out, repair_overwrite)).c_str(),
                 stdout);
      return 0;
    }
    if (*control) {
      for (CLI::App* c : {c_list, c_stats, c_style, c_bypass, c_reload})
        if (*c) return do_control(ca, c->get_name());
    }
  } catch (const UsageError& e) {
    std::fprintf(stderr, "restyle-replay: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "restyle-replay: %s\n", e.what());
    return 1;
  }
  return 2;
}

}  // namespace restyle::replay
