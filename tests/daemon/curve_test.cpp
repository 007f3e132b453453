// SPDX-License-Identifier: MIT
// The CURVE-authenticated control socket (issue 6): key files and their
// permissions, a client whose key is allowed gets answers, one whose key is
// not (or who speaks no CURVE at all) gets no answer and changes nothing, and
// no key material reaches the log or an error message. restyle-replay's
// control and record speak CURVE with the same key files.
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>
#include <zmq.h>

#include <atomic>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>
#include <thread>

#include "live_fixture.hpp"
#include "restyle/io/bvh.hpp"
#include "restyle/io/curve_keys.hpp"
#include "restyle/io/recording.hpp"
#include "restyle/replay/control_client.hpp"
#include "restyle/replay/player.hpp"
#include "restyle/replay/recorder.hpp"

namespace restyle {
namespace {

using namespace live_test;

struct Keys {
  std::string dir;
  std::string server_file;  // secret key file of the daemon
  io::CurveKeyPair server, client, stranger;
  std::string clients;  // folder of allowed public keys
};

Keys make_keys(const std::string& tag) {
  Keys k;
  k.dir = test::temp_dir(tag);
  k.server_file = k.dir + "/restyled.key";
  k.server = io::write_key_pair(k.server_file);
  k.clients = k.dir + "/clients";
  ::mkdir(k.clients.c_str(), 0755);
  k.client = io::write_key_pair(k.dir + "/console.key");
  std::rename((k.dir + "/console.key.pub").c_str(), (k.clients + "/console.pub").c_str());
  k.stranger = io::write_key_pair(k.dir + "/stranger.key");
  return k;
}

// `s` becomes a CURVE client of the server whose public key is `server_z85`,
// with the key pair `own`.
void set_curve_client(zmq::socket_t& s, const std::string& server_z85,
                      const io::CurveKeyPair& own) {
  s.set(zmq::sockopt::curve_serverkey, server_z85);
  s.set(zmq::sockopt::curve_publickey, own.public_z85);
  s.set(zmq::sockopt::curve_secretkey, own.secret_z85);
}

void write_text(const std::string& path, const std::string& text, mode_t mode) {
  std::ofstream(path) << text;
  ::chmod(path.c_str(), mode);
}

// f throws Error (and nothing else) with `fragment` in what() and no key in it.
template <class Error>
void expect_error(const std::function<void()>& f, const std::string& fragment, const Keys& k) {
  try {
    f();
    ADD_FAILURE() << "accepted; expected an error containing: " << fragment;
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(fragment), std::string::npos) << what;
    for (const std::string& key :
         {k.server.secret_z85, k.server.public_z85, k.client.public_z85, k.client.secret_z85})
      EXPECT_EQ(what.find(key), std::string::npos) << "key material in: " << what;
  }
}
void expect_key_error(const std::function<void()>& f, const std::string& fragment, const Keys& k) {
  expect_error<io::KeyFileError>(f, fragment, k);
}
void expect_config_error(const std::function<void()>& f, const std::string& fragment,
                         const Keys& k) {
  expect_error<daemon::ConfigError>(f, fragment, k);
}

TEST(CurveKeys, KeyPairFilesHaveTightModesAndReadBack) {
  const Keys k = make_keys("curve-keys");
  struct stat st {};
  ASSERT_EQ(::stat(k.server_file.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  ASSERT_EQ(::stat((k.server_file + ".pub").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0644u);
  const io::CurveKeyPair back = io::read_secret_key_file(k.server_file);
  EXPECT_EQ(back.public_z85, k.server.public_z85);
  EXPECT_EQ(back.secret_z85, k.server.secret_z85);
  const std::vector<std::string> allowed = io::read_client_keys(k.clients);
  ASSERT_EQ(allowed.size(), 1u);
  std::string bin(32, '\0');
  zmq_z85_decode(reinterpret_cast<std::uint8_t*>(bin.data()), k.client.public_z85.c_str());
  EXPECT_EQ(allowed[0], bin);
  // A bare key line is accepted too.
  write_text(k.dir + "/bare.key", "# a bare secret key\n" + k.server.secret_z85 + "\n", 0600);
  EXPECT_EQ(io::read_secret_key_file(k.dir + "/bare.key").public_z85, k.server.public_z85);
}

TEST(CurveKeys, LooseOrWrongKeyFilesAreRefusedWithoutShowingTheKey) {
  const Keys k = make_keys("curve-loose");
  ::chmod(k.server_file.c_str(), 0640);
  expect_key_error([&] { io::read_secret_key_file(k.server_file); }, "has mode 0640", k);
  ::chmod(k.server_file.c_str(), 0604);
  expect_key_error([&] { io::read_secret_key_file(k.server_file); }, "chmod 600", k);
  ::chmod(k.server_file.c_str(), 0600);

  ::chmod(k.clients.c_str(), 0777);
  expect_key_error([&] { io::read_client_keys(k.clients); }, "may add a key", k);
  ::chmod(k.clients.c_str(), 0755);
  ::chmod((k.clients + "/console.pub").c_str(), 0666);
  expect_key_error([&] { io::read_client_keys(k.clients); }, "has mode 0666", k);
  ::chmod((k.clients + "/console.pub").c_str(), 0644);

  write_text(k.clients + "/oops.key",
             "public-key = \"" + k.client.public_z85 + "\"\nsecret-key = \"" + k.client.secret_z85 +
                 "\"\n",
             0600);
  expect_key_error([&] { io::read_client_keys(k.clients); }, "holds a secret key", k);
  ::unlink((k.clients + "/oops.key").c_str());
  write_text(k.clients + "/typo.pub", "public-key = \"tooshort\"\n", 0644);
  expect_key_error([&] { io::read_client_keys(k.clients); }, "not 40 Z85 characters", k);
  ::unlink((k.clients + "/typo.pub").c_str());

  const std::string empty = k.dir + "/empty";
  ::mkdir(empty.c_str(), 0755);
  expect_key_error([&] { io::read_client_keys(empty); }, "holds no key", k);
  expect_key_error([&] { io::read_secret_key_file(k.dir + "/missing.key"); }, "cannot open", k);
  write_text(k.dir + "/mismatch.key",
             "public-key = \"" + k.client.public_z85 + "\"\nsecret-key = \"" + k.server.secret_z85 +
                 "\"\n",
             0600);
  expect_key_error([&] { io::read_secret_key_file(k.dir + "/mismatch.key"); }, "does not belong",
                   k);
}

TEST(CurveStartup, NonLoopbackControlNeedsCurveAndBothFiles) {
  EXPECT_TRUE(io::curve_available()) << "this libzmq has no CURVE";
  EXPECT_TRUE(daemon::control_needs_curve("tcp://*:5571"));
  EXPECT_TRUE(daemon::control_needs_curve("tcp://0.0.0.0:5571"));
  EXPECT_TRUE(daemon::control_needs_curve("tcp://10.1.2.3:5571"));
  EXPECT_FALSE(daemon::control_needs_curve("tcp://127.0.0.1:5571"));
  EXPECT_FALSE(daemon::control_needs_curve("ipc:///run/restyled.ctl"));
  const Keys k = make_keys("curve-startup");
  daemon::DaemonConfig c =
      loopback_config(write_walk_library("curve-startup"), {"tcp://127.0.0.1:1"});
  c.control_endpoint = "tcp://*:0";
  expect_config_error([&] { daemon::Daemon d(c); }, "--control-curve-secret FILE", k);
  c.control_endpoint = "tcp://127.0.0.1:*";
  c.control_curve_secret = k.server_file;
  expect_config_error([&] { daemon::Daemon d(c); }, "needs both", k);
  c.control_curve_clients = k.clients;
  ::chmod(k.server_file.c_str(), 0644);
  expect_config_error([&] { daemon::Daemon d(c); }, "has mode 0644", k);
}

class CurveControl : public ::testing::Test {
 protected:
  void SetUp() override {
    keys_ = make_keys("curve-control");
    log_ = std::make_shared<std::ostringstream>();
    previous_ = spdlog::default_logger();
    spdlog::set_default_logger(std::make_shared<spdlog::logger>(
        "curve-test", std::make_shared<spdlog::sinks::ostream_sink_mt>(*log_)));
    source_.set(zmq::sockopt::linger, 0);
    source_.bind("tcp://127.0.0.1:*");
    daemon::DaemonConfig c = loopback_config(write_walk_library("curve-control"),
                                             {source_.get(zmq::sockopt::last_endpoint)});
    c.control_curve_secret = keys_.server_file;
    c.control_curve_clients = keys_.clients;
    daemon_ = std::make_unique<RunningDaemon>(c);
    sink_.set(zmq::sockopt::linger, 0);
    sink_.set(zmq::sockopt::subscribe, "skeleton/");
    sink_.connect((*daemon_)->pub_endpoint());
    // alice is tracked, with the default style.
    const std::string payload = skeleton_payload("alice", walk_library().skeleton);
    const auto deadline = Clock::now() + 5s;
    bool back = false;
    while (!back && Clock::now() < deadline) {
      ASSERT_TRUE(io::send_envelope(source_, io::skeleton_topic("alice"), payload));
      auto m = receive(sink_, 100ms);
      back = m && m->topic == "skeleton/alice";
    }
    ASSERT_TRUE(back);
  }
  void TearDown() override {
    daemon_.reset();
    spdlog::set_default_logger(previous_);
    const std::string log = log_->str();
    for (const std::string& key :
         {keys_.server.secret_z85, keys_.server.public_z85, keys_.client.public_z85,
          keys_.client.secret_z85, keys_.stranger.public_z85, keys_.stranger.secret_z85})
      EXPECT_EQ(log.find(key), std::string::npos) << "key material in the log:\n" << log;
  }

  // A REQ socket to the control endpoint with the given client keys (none:
  // no CURVE at all).
  zmq::socket_t client(const io::CurveKeyPair* keys) {
    zmq::socket_t s(context_, zmq::socket_type::req);
    s.set(zmq::sockopt::linger, 0);
    if (keys) set_curve_client(s, keys_.server.public_z85, *keys);
    s.connect((*daemon_)->control_endpoint());
    return s;
  }

  static v1::ControlRequest set_style(const std::string& style, float weight) {
    v1::ControlRequest r;
    r.set_version(io::kStreamProtocolVersion);
    r.mutable_set_style()->set_subject("alice");
    r.mutable_set_style()->set_style(style);
    r.mutable_set_style()->set_weight(weight);
    return r;
  }

  v1::SubjectStatus alice(zmq::socket_t& s) {
    v1::ControlRequest list;
    list.mutable_list();
    const auto reply = request(s, list);
    EXPECT_TRUE(reply.has_value());
    if (reply)
      for (const auto& st : reply->subjects())
        if (st.subject() == "alice") return st;
    ADD_FAILURE() << "alice is not tracked";
    return {};
  }

  Keys keys_;
  std::shared_ptr<std::ostringstream> log_;
  std::shared_ptr<spdlog::logger> previous_;
  zmq::context_t context_{1};
  zmq::socket_t source_{context_, zmq::socket_type::pub};
  zmq::socket_t sink_{context_, zmq::socket_type::sub};
  std::unique_ptr<RunningDaemon> daemon_;
};

TEST_F(CurveControl, AnAllowedKeyIsAnsweredAStrangerIsNotAndChangesNothing) {
  zmq::socket_t console = client(&keys_.client);
  const auto ok = request(console, set_style("elderly", 0.75f));
  ASSERT_TRUE(ok.has_value()) << "the allowed client got no answer";
  EXPECT_TRUE(ok->ok()) << ok->error();
  EXPECT_FLOAT_EQ(alice(console).target_weight(), 0.75f);
  const std::uint64_t requests_before =
      request(console, stats_request())->stats().control_requests();

  // A CURVE client with a key not in the folder, and one without CURVE.
  zmq::socket_t stranger = client(&keys_.stranger);
  EXPECT_FALSE(request(stranger, set_style("", 0.0f), 1500ms).has_value())
      << "a client whose key is not allowed got an answer";
  zmq::socket_t plain = client(nullptr);
  EXPECT_FALSE(request(plain, set_style("", 0.0f), 500ms).has_value())
      << "a client without CURVE got an answer";

  const v1::SubjectStatus after = alice(console);
  EXPECT_EQ(after.style(), "elderly");
  EXPECT_FLOAT_EQ(after.target_weight(), 0.75f);
  const v1::Stats st = request(console, stats_request())->stats();
  // Only the console's own list and stats requests arrived.
  EXPECT_EQ(st.control_requests(), requests_before + 2);
  EXPECT_GE(st.control_clients_refused(), 1u);
  EXPECT_NE(log_->str().find("refused a CURVE client"), std::string::npos) << log_->str();
}

// restyle-replay control with --curve-server and --curve-key: the allowed
// key pair is answered; a stranger's, none, half the options or a key file
// others may read are refused with an error that says what to check.
TEST_F(CurveControl, ReplayControlSpeaksCurveWithTheKeyFiles) {
  const std::string endpoint = (*daemon_)->control_endpoint();
  const replay::CurveClient console{keys_.server_file + ".pub", keys_.dir + "/console.key"};
  const v1::ControlReply ok =
      replay::control_request(endpoint, set_style("elderly", 0.5f), 2.0, console);
  EXPECT_TRUE(ok.ok()) << ok.error();
  zmq::socket_t check = client(&keys_.client);
  EXPECT_FLOAT_EQ(alice(check).target_weight(), 0.5f);

  const auto refused = [&](const replay::CurveClient& curve, double timeout_s) {
    try {
      (void)replay::control_request(endpoint, set_style("", 0.0f), timeout_s, curve);
      ADD_FAILURE() << "answered";
      return std::string();
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
  };
  const std::string stranger =
      refused({keys_.server_file + ".pub", keys_.dir + "/stranger.key"}, 1.0);
  EXPECT_NE(stranger.find("no reply from " + endpoint), std::string::npos) << stranger;
  EXPECT_NE(stranger.find("allowed folder"), std::string::npos) << stranger;
  const std::string plain = refused({}, 0.5);
  EXPECT_NE(plain.find("--curve-server FILE and --curve-key FILE"), std::string::npos) << plain;
  EXPECT_THROW((void)replay::control_request(endpoint, set_style("", 0.0f), 0.5,
                                             {keys_.server_file + ".pub", ""}),
               replay::UsageError);
  const std::string loose = keys_.dir + "/loose.key";
  std::filesystem::copy_file(keys_.dir + "/console.key", loose);
  ::chmod(loose.c_str(), 0644);
  expect_key_error(
      [&] {
        (void)replay::control_request(endpoint, set_style("", 0.0f), 0.5,
                                      {keys_.server_file + ".pub", loose});
      },
      "has mode 0644", keys_);
  for (const std::string& what : {stranger, plain})
    for (const std::string& key : {keys_.client.secret_z85, keys_.stranger.secret_z85,
                                   keys_.client.public_z85, keys_.server.public_z85})
      EXPECT_EQ(what.find(key), std::string::npos) << "key material in: " << what;

  const v1::SubjectStatus after = alice(check);
  EXPECT_EQ(after.style(), "elderly");
  EXPECT_FLOAT_EQ(after.target_weight(), 0.5f);
}

// Optional CURVE on the stream: the source is a CURVE server the daemon
// connects to with its input key pair; the output lets in only subscribers
// whose key is allowed.
TEST(CurveStream, InputsSpeakCurveAndTheOutputLetsInOnlyAllowedSubscribers) {
  const Keys k = make_keys("curve-stream");  // server = output key, client = allowed subscriber
  const io::CurveKeyPair source = io::write_key_pair(k.dir + "/source.key");
  const io::CurveKeyPair input = io::write_key_pair(k.dir + "/input.key");
  zmq::context_t ctx(1);
  zmq::socket_t pub(ctx, zmq::socket_type::pub);
  pub.set(zmq::sockopt::linger, 0);
  pub.set(zmq::sockopt::curve_server, 1);
  pub.set(zmq::sockopt::curve_secretkey, source.secret_z85);
  pub.bind("tcp://127.0.0.1:*");
  daemon::DaemonConfig c =
      loopback_config(write_walk_library("curve-stream"), {pub.get(zmq::sockopt::last_endpoint)});
  c.output_curve_secret = k.server_file;
  c.output_curve_clients = k.clients;
  c.input_curve_secret = k.dir + "/input.key";
  c.input_curve_server = k.dir + "/source.key.pub";
  RunningDaemon d(c);
  const auto sink = [&](const io::CurveKeyPair* keys) {
    zmq::socket_t s(ctx, zmq::socket_type::sub);
    s.set(zmq::sockopt::linger, 0);
    if (keys) set_curve_client(s, k.server.public_z85, *keys);
    s.set(zmq::sockopt::subscribe, "");
    s.connect(d->pub_endpoint());
    return s;
  };
  zmq::socket_t allowed = sink(&k.client), stranger = sink(&k.stranger), plain = sink(nullptr);
  const Motion m = walk(2, 0, 1.0, 11);
  const std::string sk = skeleton_payload("alice", m.skeleton);
  bool back = false;
  for (const auto deadline = Clock::now() + 5s; !back && Clock::now() < deadline;) {
    ASSERT_TRUE(io::send_envelope(pub, "skeleton/alice", sk));
    auto msg = receive(allowed, 100ms);
    back = msg && msg->topic == "skeleton/alice";
  }
  ASSERT_TRUE(back) << "nothing came through the CURVE input and output";
  int frames = 0;
  for (int i = 0; i < 20; ++i) {
    ASSERT_TRUE(io::send_envelope(pub, "frame/alice",
                                  frame_of(m, i, 1 + i, kEpochUs + i * 33333).SerializeAsString()));
    // A skeleton sent twice while the first was on its way (the daemon's
    // first subject maps its slab) comes back twice: skip such repeats.
    for (const auto until = Clock::now() + 2s; Clock::now() < until;) {
      auto msg = receive(allowed, 2s);
      if (!msg) break;
      if (msg->topic == "frame/alice") {
        ++frames;
        break;
      }
    }
  }
  EXPECT_EQ(frames, 20);
  EXPECT_FALSE(receive(stranger, 300ms).has_value()) << "a subscriber with another key got data";
  EXPECT_FALSE(receive(plain, 300ms).has_value()) << "a subscriber without CURVE got data";
  zmq::socket_t control(ctx, zmq::socket_type::req);
  control.set(zmq::sockopt::linger, 0);
  control.connect(d->control_endpoint());
  const auto st = request(control, stats_request());
  ASSERT_TRUE(st.has_value());
  EXPECT_GE(st->stats().subscribers_refused(), 1u);
  EXPECT_EQ(st->stats().control_clients_refused(), 0u);
}

// restyle-replay record with --curve-server and --curve-key records a CURVE
// output; a recorder with a stranger's key says once that the daemon refused
// its key and stops by itself (libzmq does not try a refused key again),
// having recorded nothing.
TEST(CurveStream, ReplayRecordsACurveOutputWithAnAllowedKeyOnly) {
  const Keys k = make_keys("curve-record");
  zmq::context_t ctx(1);
  zmq::socket_t pub(ctx, zmq::socket_type::pub);
  pub.set(zmq::sockopt::linger, 0);
  pub.bind("tcp://127.0.0.1:*");
  daemon::DaemonConfig c =
      loopback_config(write_walk_library("curve-record"), {pub.get(zmq::sockopt::last_endpoint)});
  c.output_curve_secret = k.server_file;
  c.output_curve_clients = k.clients;
  RunningDaemon d(c);

  struct Run {
    replay::RecordSummary summary;
    std::vector<std::string> status;
    std::mutex mutex;
    std::string error;
  };
  volatile std::sig_atomic_t stop = 0;
  const auto start = [&](Run& run, const std::string& key, const std::string& out) {
    replay::RecordOptions o;
    o.sub_endpoint = d->pub_endpoint();
    o.curve = {k.server_file + ".pub", key};
    o.output = out;
    o.subjects = {"alice"};
    o.format = replay::RecordFormat::kNative;
    o.max_frames = 20;
    return std::thread([&run, &stop, o] {
      try {
        replay::Recorder recorder(o);
        recorder.set_status([&run](const std::string& line) {
          const std::lock_guard<std::mutex> lock(run.mutex);
          run.status.push_back(line);
        });
        replay::RecordSummary summary = recorder.run(stop);
        const std::lock_guard<std::mutex> lock(run.mutex);
        run.summary = std::move(summary);
      } catch (const std::exception& e) {
        const std::lock_guard<std::mutex> lock(run.mutex);
        run.error = e.what();
      }
    });
  };
  Run allowed, stranger;
  std::thread a = start(allowed, k.dir + "/console.key", k.dir + "/allowed.rsrec");
  std::thread b = start(stranger, k.dir + "/stranger.key", k.dir + "/stranger.rsrec");
  const auto refusals = [&] {
    const std::lock_guard<std::mutex> lock(stranger.mutex);
    int n = 0;
    for (const std::string& line : stranger.status)
      n += line.find("refused this client's key") != std::string::npos;
    return n;
  };
  // The daemon forwards what arrives once its subscriptions reach the source:
  // the skeleton and then frames, again until the allowed recorder has 20
  // and the stranger's has heard that its key was refused.
  const Motion m = walk(2, 0, 1.0, 11);
  const std::string sk = skeleton_payload("alice", m.skeleton);
  bool sent = true;
  for (int i = 0; sent; ++i) {
    bool done;
    {
      const std::lock_guard<std::mutex> lock(allowed.mutex);
      done = !allowed.summary.stopped_by.empty() || !allowed.error.empty();
    }
    if ((done && refusals() > 0) || i == 1000) break;  // 10 s at most
    if (i % 10 == 0) sent = io::send_envelope(pub, "skeleton/alice", sk);
    sent = sent &&
           io::send_envelope(
               pub, "frame/alice",
               frame_of(m, i % m.frame_count(), 1 + i, kEpochUs + i * 33333LL).SerializeAsString());
    std::this_thread::sleep_for(10ms);
  }
  // The stranger's recorder ends by itself (5 s at most here; `stop` would
  // end it by "a signal", which the checks below tell apart).
  const auto ended = [](Run& run) {
    const std::lock_guard<std::mutex> lock(run.mutex);
    return !run.summary.stopped_by.empty() || !run.error.empty();
  };
  for (int i = 0; i < 500 && !ended(stranger); ++i) std::this_thread::sleep_for(10ms);
  stop = 1;
  a.join();
  b.join();
  EXPECT_TRUE(sent) << "the source could not send";
  EXPECT_EQ(refusals(), 1) << "the stranger's recorder did not say once that its key was refused";
  EXPECT_EQ(allowed.error, "");
  ASSERT_EQ(allowed.summary.subjects.size(), 1u);
  EXPECT_EQ(allowed.summary.subjects[0].frames, 20u);
  EXPECT_EQ(allowed.summary.stopped_by, "--frames");
  EXPECT_TRUE(std::filesystem::exists(k.dir + "/allowed.rsrec"));
  // Nothing reached the stranger, so it has no file to write.
  EXPECT_NE(stranger.error.find("nothing recorded"), std::string::npos) << stranger.error;
  EXPECT_NE(stranger.error.find("the refusal of this client's CURVE key"), std::string::npos)
      << stranger.error;
  EXPECT_FALSE(std::filesystem::exists(k.dir + "/stranger.rsrec"));
}

// Half the CURVE options is bad usage, and the recorder leaves no folder.
TEST(CurveStream, ARecorderWithHalfItsCurveOptionsLeavesNothing) {
  const std::string dir = test::temp_dir("curve-half");
  replay::RecordOptions o;
  o.sub_endpoint = "tcp://127.0.0.1:1";
  o.output = dir + "/out/";
  o.curve.server_key_file = dir + "/restyled.key.pub";
  EXPECT_THROW(replay::Recorder r(o), replay::UsageError);
  EXPECT_FALSE(std::filesystem::exists(dir + "/out"));
}

// restyle-replay play with --curve-secret and --curve-clients is a CURVE
// source for a daemon started with --input-curve-*: the daemon's input key
// is let in and every frame comes out restyled; a subscriber whose key is
// not in the folder gets nothing and is counted as refused.
TEST(CurveStream, ReplayPlaysIntoACurveInputAndLetsInOnlyItsClients) {
  const Keys k = make_keys("curve-play");  // client = the daemon's input key pair
  const io::CurveKeyPair player_keys = io::write_key_pair(k.dir + "/player.key");
  const std::string clip = k.dir + "/alice.bvh";
  const Motion m = walk(2, 0, 1.0, 11);
  io::write_bvh(clip, m);
  replay::PlayOptions po;
  po.files = {clip};
  po.pub_endpoint = "tcp://127.0.0.1:*";
  po.rate_hz = 0;  // the clip's own rate
  po.speed = 0;    // flat out, as fast as the daemon takes
  po.curve_secret = k.dir + "/player.key";
  po.curve_clients = k.clients;
  replay::Player player(po);

  zmq::context_t ctx(1);
  zmq::socket_t stranger(ctx, zmq::socket_type::sub);
  stranger.set(zmq::sockopt::linger, 0);
  set_curve_client(stranger, player_keys.public_z85, k.stranger);
  stranger.set(zmq::sockopt::subscribe, "");
  stranger.connect(player.endpoint());

  daemon::DaemonConfig c = loopback_config(write_walk_library("curve-play"), {player.endpoint()});
  c.input_curve_secret = k.dir + "/console.key";
  c.input_curve_server = k.dir + "/player.key.pub";
  RunningDaemon d(c);
  zmq::socket_t sink(ctx, zmq::socket_type::sub);
  sink.set(zmq::sockopt::linger, 0);
  sink.set(zmq::sockopt::subscribe, "frame/alice");
  sink.set(zmq::sockopt::subscribe, "skeleton/alice");
  sink.connect(d->pub_endpoint());
  // The whole path is up once a skeleton announced by the player comes out
  // of the daemon: only then are frames played (flat out, none may be lost).
  bool up = false;
  for (const auto deadline = Clock::now() + 10s; !up && Clock::now() < deadline;) {
    player.announce();
    const auto msg = receive(sink, 100ms);
    up = msg && msg->topic == "skeleton/alice";
  }
  ASSERT_TRUE(up) << "no skeleton came through the CURVE player and the daemon";

  // Stopped after 10 s should the daemon never be let in (the player would
  // wait for its subscriptions for ever).
  volatile std::sig_atomic_t stop = 0;
  std::atomic<bool> done{false};
  std::thread watchdog([&] {
    for (int i = 0; i < 100 && !done.load(); ++i) std::this_thread::sleep_for(100ms);
    stop = 1;
  });
  const replay::PlaySummary played = player.run(stop);
  done = true;
  watchdog.join();
  EXPECT_FALSE(played.never_started) << "the daemon's input key was not let in";
  EXPECT_EQ(played.frames_sent, static_cast<std::uint64_t>(m.frame_count()));
  int frames = 0;
  while (const auto msg = receive(sink, 1s)) frames += msg->topic == "frame/alice";
  EXPECT_EQ(frames, m.frame_count()) << "frames lost between the CURVE player and the daemon";
  EXPECT_FALSE(receive(stranger, 100ms).has_value()) << "a subscriber with another key got data";
  EXPECT_GE(played.subscribers_refused, 1u);
  EXPECT_NE(replay::format_summary(played).find("CURVE handshake(s) refused"), std::string::npos)
      << replay::format_summary(played);
}

}  // namespace
}  // namespace restyle
