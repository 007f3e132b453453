// SPDX-License-Identifier: MIT
// restyled: the live style filter service (docs/PROTOCOL.md).
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdio>
#include <exception>
#include <string_view>

#include "restyle/daemon/daemon.hpp"
#include "restyle/daemon/heap_pages.hpp"
#include "restyle/io/command_line.hpp"
#include "restyle/io/curve_keys.hpp"

namespace {

volatile std::sig_atomic_t g_stop = 0;
volatile std::sig_atomic_t g_reload = 0;

extern "C" void on_stop(int) { g_stop = 1; }
extern "C" void on_hup(int) { g_reload = g_reload + 1; }

void install(int sig, void (*handler)(int)) {
  struct sigaction sa {};
  sa.sa_handler = handler;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;  // no SA_RESTART: a blocking call returns EINTR and the loop looks at the flag
  sigaction(sig, &sa, nullptr);
}

}  // namespace

int main(int argc, char** argv) {
  // `restyled --curve-keygen FILE`: a CURVE key pair, FILE (secret, 0600) and
  // FILE.pub; nothing else runs.
  if (argc == 3 && std::string_view(argv[1]) == "--curve-keygen") {
    try {
      restyle::io::write_key_pair(argv[2]);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "restyled: %s\n", e.what());
      return 1;
    }
    std::printf("wrote %s (secret, mode 0600) and %s.pub (public)\n", argv[2], argv[2]);
    return 0;
  }
  // First, before any thread: run again with the heap on huge pages (returns
  // when that is done, or cannot or should not be; heap_pages.hpp).
  const restyle::daemon::HeapPagesResult heap_pages = restyle::daemon::heap_on_huge_pages(argv);
  restyle::daemon::DaemonConfig config;
  std::string log_level = "info";
  CLI::App app{
      "restyled: the live motion-capture style filter.\n\n"
      "Subscribes to capture streams (ZeroMQ SUB, multipart [topic, protobuf]: topics\n"
      "frame/<subject>, skeleton/<subject>, eos/<subject>), restyles every subject's frames\n"
      "with the style model, and republishes them on the same topics (XPUB). Every frame in\n"
      "gives one frame out; frames it cannot restyle pass through unchanged and are counted.\n"
      "A REP control socket (loopback by default) sets style, weight and bypass per subject,\n"
      "lists styles and subjects, reloads the model and reports stats. See docs/PROTOCOL.md.\n\n"
      "Signals: SIGINT/SIGTERM finish the frames in hand and exit 0; SIGHUP reloads the model\n"
      "(a bad file keeps the old model).\n\n"
      "restyled --curve-keygen FILE writes a CURVE key pair: FILE (secret, mode 0600) and\n"
      "FILE.pub (public), for --control-curve-secret and --control-curve-clients.\n\n"
      "Memory: restyled is built with tcmalloc where the build finds it (Debian's\n"
      "libgoogle-perftools-dev): every frame allocates on one thread and frees on another,\n"
      "which glibc's heap does under a lock. Built with glibc's heap instead, where the\n"
      "kernel's transparent huge pages are in \"madvise\" mode, restyled runs itself again at\n"
      "start (same pid) with glibc.malloc.hugetlb=1 added to GLIBC_TUNABLES, which puts its\n"
      "heap on huge pages: fewer TLB misses on the subjects' filter state, a few MB more\n"
      "resident. RESTYLE_HEAP_HUGE_PAGES=0, glibc.malloc.hugetlb already in GLIBC_TUNABLES,\n"
      "or LD_PRELOAD set (valgrind, heaptrack) prevents it. The startup log says which heap\n"
      "restyled has. Under valgrind's memcheck, a restyled on tcmalloc needs\n"
      "--soname-synonyms=somalloc=*tcmalloc*; heaptrack does not see its operator new: for\n"
      "those, build with -DRESTYLE_TCMALLOC=OFF.",
      "restyled"};
  app.add_option("--model", config.model_path, "Style library file (.rslib) to serve")->required();
  app.add_option("--sub", config.sub_endpoints,
                 "Capture stream to connect to, e.g. tcp://127.0.0.1:5560 (repeatable)")
      ->required();
  app.add_option("--pub", config.pub_endpoint, "Endpoint to bind for the restyled stream")
      ->capture_default_str();
  app.add_option(
         "--control", config.control_endpoint,
         "Endpoint to bind for control requests (any other than loopback or ipc:// needs CURVE)")
      ->capture_default_str();
  app.add_option("--control-curve-secret", config.control_curve_secret,
                 "CURVE on the control socket: the daemon's secret key file (mode 0600; "
                 "see --curve-keygen). Required with --control-curve-clients when --control is "
                 "not loopback");
  app.add_option("--control-curve-clients", config.control_curve_clients,
                 "CURVE on the control socket: folder of the allowed clients' public key files "
                 "(not writable by group or others)");
  app.add_option("--output-curve-secret", config.output_curve_secret,
                 "CURVE on the output (optional): the daemon's secret key file for the XPUB");
  app.add_option("--output-curve-clients", config.output_curve_clients,
                 "CURVE on the output: folder of the subscribers' public key files");
  app.add_option("--input-curve-secret", config.input_curve_secret,
                 "CURVE on the inputs (optional): the daemon's secret key file as a client");
  app.add_option("--input-curve-server", config.input_curve_server,
                 "CURVE on the inputs: the sources' public key file");
  app.add_option("--style", config.style, "Initial style of every subject (default: none)");
  app.add_option("--weight", config.weight, "Initial style weight, 0..1")
      ->capture_default_str()
      ->check(restyle::io::finite_range(0, 1));
  app.add_option("--match-hz", config.match_hz,
                 "Pose matching about this often a subject, Hz (0 = on every frame): a faster\n"
                 "stream is matched on every 2nd, 3rd ... frame, its phase predicted between")
      ->capture_default_str()
      ->check(restyle::io::finite_range(0, 1000));
  app.add_option("--subject-timeout", config.subject_timeout_s,
                 "Seconds of silence after which a subject is forgotten")
      ->capture_default_str();
  app.add_option("--max-subjects", config.max_subjects,
                 "Subjects tracked at once; a new one evicts the longest idle")
      ->capture_default_str();
  app.add_option("--subjects", config.subject_prefixes,
                 "Serve only subjects whose names start with PREFIX (repeatable; default: all).\n"
                 "Daemons given prefix-free sets split the subjects of the same sources");
  app.add_option("--max-message-bytes", config.max_message_bytes,
                 "Receive size limit (ZMQ_MAXMSGSIZE) of the inputs")
      ->capture_default_str();
  app.add_option("--sub-hwm", config.sub_hwm, "Receive high-water mark, messages")
      ->capture_default_str();
  app.add_option("--pub-hwm", config.pub_hwm, "Send high-water mark per subscriber, messages")
      ->capture_default_str();
  app.set_config("--config", "",
                 "Read options from a TOML/INI file (keys as the long options; an unknown key "
                 "is an error)");
  // A misspelt key (weigth, stlye) was ignored, and the daemon served the
  // default without a word.
  app.allow_config_extras(false);
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error, critical or off")
      ->capture_default_str()
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "critical", "off"}));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ConfigError& e) {
    std::fprintf(stderr,
                 "restyled: --config: %s (a key must be one of the long options; see --help)\n",
                 e.what());
    return 2;
  } catch (const CLI::ParseError& e) {
    return restyle::io::usage_exit(app, e);  // bad usage is 2, as for restyle and restyle-replay
  }

  spdlog::set_level(spdlog::level::from_str(log_level));
  if (restyle::daemon::heap_pages_failed(heap_pages))
    spdlog::warn("{}", restyle::daemon::describe(heap_pages));
  else
    spdlog::info("{}", restyle::daemon::describe(heap_pages));
  install(SIGINT, on_stop);
  install(SIGTERM, on_stop);
  install(SIGHUP, on_hup);
  try {
    restyle::daemon::Daemon daemon(config);
    daemon.run(g_stop, &g_reload);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "restyled: %s\n", e.what());
    return 1;
  }
  return 0;
}
