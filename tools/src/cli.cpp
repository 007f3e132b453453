// SPDX-License-Identifier: MIT
#include "restyle/tools/cli.hpp"

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <stdexcept>

#include "restyle/core/restyle.hpp"
#include "restyle/core/score.hpp"
#include "restyle/core/synth.hpp"
#include "restyle/core/train.hpp"
#include "restyle/io/bvh.hpp"
#include "restyle/io/command_line.hpp"
#include "restyle/io/errors.hpp"
#include "restyle/io/model_file.hpp"
#include "restyle/tools/eval.hpp"
#include "restyle/tools/live_apply.hpp"

namespace restyle::tools {
namespace {

using io::kFinite;
using io::kNonNegative;
using io::kPositive;
using io::usage_exit;

// "elderly", "elderly:0.5" or "elderly:0.5+feminine:0.3"; `weight` is the
// weight of a style given without one.
std::vector<StyleWeight> parse_mix(const std::string& text, double weight) {
  std::vector<StyleWeight> out;
  if (!text.empty() && text.back() == '+')
    throw CLI::ValidationError("--style", "empty style name in '" + text + "'");
  std::stringstream ss(text);
  std::string part;
  while (std::getline(ss, part, '+')) {
    StyleWeight w;
    const size_t colon = part.find(':');
    w.style = part.substr(0, colon);
    w.weight = weight;
    if (colon != std::string::npos) {
      // The whole text after the colon: stod alone took "0.5,active:0.5" as 0.5.
      const std::string text_w = part.substr(colon + 1);
      std::size_t used = 0;
      try {
        w.weight = std::stod(text_w, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used == 0 || used != text_w.size() || !std::isfinite(w.weight))
        throw CLI::ValidationError("--style", "weight '" + text_w + "' is not a number");
    }
    if (w.style.empty())
      throw CLI::ValidationError("--style", "empty style name in '" + text + "'");
    out.push_back(w);
  }
  return out;
}

// "1,3,5": take numbers, at least one, each a whole number from 1 to 999
// (the file names hold three digits).
std::vector<int> parse_takes(const std::string& option, const std::string& text) {
  std::vector<int> out;
  std::stringstream ss(text);
  std::string part;
  const auto bad = [&]() {
    return UsageError(option + " '" + text + "' is not a list of take numbers 1..999, e.g. 1,3,5");
  };
  while (std::getline(ss, part, ',')) {
    if (part.empty() || part.size() > 3 || part.find_first_not_of("0123456789") != part.npos)
      throw bad();
    const int take = std::stoi(part);
    if (take < 1) throw bad();
    out.push_back(take);
  }
  if (out.empty() || text.back() == ',') throw bad();
  return out;
}

struct TrainArgs {
  std::string action = "walk", from = "normal", to, out;
  std::vector<std::string> base, target, mask;
  double cutoff_harmonics = TrainOptions{}.cutoff_harmonics, cutoff_hz = 0;
  int steps = 2, samples = 32;
  bool steps_given = false, samples_given = false;
};

TrainOptions train_options(const TrainArgs& a) {
  TrainOptions o;
  o.steps_per_cycle = a.steps;
  o.samples_per_step = a.samples;
  o.cutoff_harmonics = a.cutoff_harmonics;
  o.cutoff_hz = a.cutoff_hz;
  o.mask_joints = a.mask;
  o.base_names = a.base;
  o.target_names = a.target;
  return o;
}

int do_train(const TrainArgs& a) {
  std::vector<Motion> base, target;
  for (const auto& p : a.base) base.push_back(io::read_bvh(p));
  for (const auto& p : a.target) target.push_back(io::read_bvh(p));
  for (size_t i = 0; i < base.size(); ++i)
    if (base[i].skeleton.layout_id() != base[0].skeleton.layout_id())
      throw io::FileError(a.base[i], 0, "skeleton differs from " + a.base[0]);
  for (size_t i = 0; i < target.size(); ++i)
    if (target[i].skeleton.layout_id() != base[0].skeleton.layout_id())
      throw io::FileError(a.target[i], 0, "skeleton differs from " + a.base[0]);
  StyleLibrary lib;
  if (std::filesystem::exists(a.out)) {
    lib = io::load_library(a.out);
    io::check_skeleton_matches(lib, base[0].skeleton, a.base[0]);
  } else {
    lib.skeleton = base[0].skeleton;
  }
  std::vector<const Motion*> bp, tp;
  for (const Motion& m : base) bp.push_back(&m);
  for (const Motion& m : target) tp.push_back(&m);
  const TrainOptions o = train_options(a);
  ActionModel* model = lib.find_action(a.action);
  if (model && model->base_style != a.from)
    throw std::runtime_error("library's action '" + a.action + "' has base style '" +
                             model->base_style + "', not '" + a.from + "'");
  // An existing action keeps its model, so offsets trained earlier keep
  // their meaning: asking for another K or N would be ignored.
  if (model && a.steps_given && a.steps != model->steps_per_cycle)
    throw UsageError("--steps " + std::to_string(a.steps) + ": the library's action '" + a.action +
                     "' has " + std::to_string(model->steps_per_cycle) +
                     " steps a cycle, which an existing action keeps (train it into a new "
                     "library, or leave --steps out)");
  if (model && a.samples_given && a.samples != model->samples_per_step)
    throw UsageError("--samples " + std::to_string(a.samples) + ": the library's action '" +
                     a.action + "' has " + std::to_string(model->samples_per_step) +
                     " samples a step, which an existing action keeps (train it into a new "
                     "library, or leave --samples out)");
  if (!model) {
    // A new action: its base model comes from these base clips.
    lib.actions.push_back(build_action_model(a.action, a.from, bp, o));
    model = &lib.actions.back();
  }
  StyleOffset off = train_offset(*model, bp, tp, a.to, o);
  bool replaced = false;
  for (StyleOffset& existing : model->offsets)
    if (existing.to_style == a.to) {
      existing = off;
      replaced = true;
    }
  if (!replaced) model->offsets.push_back(off);
  io::save_library(a.out, lib);
  std::printf("trained %s %s -> %s from %d base and %d target cycles; %s %s\n", a.action.c_str(),
              a.from.c_str(), a.to.c_str(), off.base_cycles, off.target_cycles,
              replaced ? "replaced in" : "written to", a.out.c_str());
  return 0;
}

struct ApplyArgs {
  std::string model, style, action, mode = "offline", method = "gamma", in, out;
  double weight = 1.0;
  bool weight_given = false;
  LiveOptions live;
};

// True when `out` names the file `other` is (both exist, one file).
bool same_file(const std::string& out, const std::string& other) {
  std::error_code ec;
  return std::filesystem::equivalent(out, other, ec) && !ec;
}

// Farther than this from an action's base cycle (degrees, action_distances)
// a clip is said to be perhaps another action. On the Bandai takes a base
// take of walk or run is 1.0-2.5 deg from its own action's base cycle and
// 18-19.5 from the other's; takes of the other styles 6-17 from their own.
constexpr double kFarFromBaseDeg = 10.0;

int do_apply(const ApplyArgs& a) {
  // One slip of the shell would replace the take or the trained library.
  if (same_file(a.out, a.in))
    throw UsageError("-o " + a.out + " is the input take; give another output file");
  if (same_file(a.out, a.model))
    throw UsageError("-o " + a.out + " is the style library (--model); give another output file");
  const StyleLibrary lib = io::load_library(a.model);
  const Motion clip = io::read_bvh(a.in);
  io::check_skeleton_matches(lib, clip.skeleton, a.in);
  const std::vector<StyleWeight> mix = parse_mix(a.style, a.weight);
  if (a.weight_given && a.style.find(':') != std::string::npos) {
    // elderly:0.5 --weight 0.2 gave 0.5: --weight weighs only the styles
    // without a weight of their own, and here there may be none.
    std::size_t unweighted = 0;
    std::stringstream ss(a.style);
    for (std::string part; std::getline(ss, part, '+');)
      unweighted += part.find(':') == std::string::npos ? 1 : 0;
    if (unweighted == 0)
      throw UsageError("--weight applies to no style: every style in --style '" + a.style +
                       "' has a weight of its own");
  }
  // How near the clip's mean cycle is to each action's base cycle: the
  // nearest is the one recognised, whatever its distance, so a run given to
  // a library of walks would be restyled as a walk without a word.
  const std::vector<double> distances = action_distances(lib, clip);
  std::string action = a.action;
  if (action.empty()) {
    action = recognise_action(lib, distances);
    if (action.empty() && a.mode != "live")
      throw io::FileError(a.in, 0, "no gait cycle of any action in the library was found");
  }
  const ActionModel* model = action.empty() ? nullptr : lib.find_action(action);
  if (!model && !action.empty()) {
    throw std::invalid_argument(
        a.model + " has no action '" + action + "'" +
        it_has(lib.actions, [](const ActionModel& m) -> const std::string& { return m.name; }));
  }
  // "its cycle 1.3 deg from walk's normal cycle", and a warning when far.
  std::string near = "no complete cycle to compare with the library's actions";
  if (model) {
    const double distance = distances[static_cast<size_t>(model - lib.actions.data())];
    const std::string& base = model->base_style;
    char b[200];
    if (std::isfinite(distance))
      std::snprintf(b, sizeof b, "its cycle %.1f deg from %s's %s cycle", distance, action.c_str(),
                    base.c_str());
    else
      std::snprintf(b, sizeof b, "no complete cycle to compare with %s's %s cycle", action.c_str(),
                    base.c_str());
    near = b;
    if (std::isfinite(distance) && distance > kFarFromBaseDeg) {
      const std::string hint = !a.action.empty()        ? ""
                               : lib.actions.size() > 1 ? " (--action names the action)"
                                                        : " (the library has no other action)";
      std::fprintf(stderr,
                   "restyle: %s: warning: its cycle is %.1f deg from %s's %s cycle, where a %s %s "
                   "take is a few degrees from it: it may be another action, or not %s%s\n",
                   a.in.c_str(), distance, action.c_str(), base.c_str(), base.c_str(),
                   action.c_str(), base.c_str(), hint.c_str());
    }
  }
  if (a.mode == "live") {
    const Motion out = restyle_live(lib, clip, mix, a.action, a.live);
    io::write_bvh(a.out, out);
    std::printf("restyled %s (live; %s) -> %s\n", a.in.c_str(), near.c_str(), a.out.c_str());
    return 0;
  }
  ApplyOptions o;
  o.method = a.method == "interpolate" ? Method::kInterpolate : Method::kGamma;
  ApplyReport rep;
  Motion out;
  try {
    out = restyle_offline(*model, clip, mix, o, &rep);
  } catch (const std::runtime_error& e) {
    throw io::FileError(a.in, 0, e.what());  // "no gait cycle found ...": which clip
  }
  io::write_bvh(a.out, out);
  std::printf("restyled %s as %s (%d cycle%s, %d boundaries, max offset %.1f deg; %s) -> %s\n",
              a.in.c_str(), action.c_str(), rep.cycles, rep.cycles == 1 ? "" : "s", rep.boundaries,
              rep.max_offset_deg, near.c_str(), a.out.c_str());
  return 0;
}

// apply and eval: an option that only the other mode reads would be ignored
// without a word.
void check_mode_options(const CLI::App& sub, const std::string& mode, const std::string& method) {
  if (mode == "live" && method == "interpolate")
    throw UsageError(
        "--method interpolate is offline only (the live filter adds the offset, eq. 13); "
        "drop it or use --mode offline");
  for (const char* live_only : {"--offset-cutoff", "--match-hz"})
    if (mode == "offline" && sub.get_option(live_only)->count() > 0)
      throw UsageError(std::string(live_only) +
                       " applies to --mode live only; this run is offline");
}

struct SynthArgs {
  std::string action = "walk", style = "normal", out, dataset;
  double heading = 0, duration = 10, fps = 30, tempo = 1, noise = 0, phase = 0;
  int takes = 6;
  std::uint64_t seed = 1;
};

int do_synth(const SynthArgs& a) {
  if (!a.dataset.empty()) {
    // A Bandai-like data set: every preset, walk and run, `takes` takes; odd
    // takes face one way and even takes the other, tempo and phase vary.
    std::filesystem::create_directories(a.dataset);
    int n = 0;
    for (const std::string action : {"walk", "run"}) {
      for (const std::string& style : style_preset_names()) {
        for (int take = 1; take <= a.takes; ++take) {
          SynthOptions o;
          o.action = action;
          o.style = style_preset(style);
          o.style.tempo *= 1.0 + 0.04 * ((take * 7) % 5 - 2);
          o.heading_deg = take % 2 ? 0.0 : 180.0;
          o.duration_s = action == std::string("walk") ? 8.0 : 4.0;
          o.fps = a.fps;
          o.start_phase = 0.13 * take;
          o.noise_deg = a.noise;
          o.seed = a.seed * 1000 + static_cast<std::uint64_t>(take);
          io::write_bvh((std::filesystem::path(a.dataset) /
                         fill_pattern(EvalConfig{}.pattern, action, style, take))
                            .string(),
                        synthesize_gait(o));
          ++n;
        }
      }
    }
    std::printf("wrote %d synthetic clips to %s\n", n, a.dataset.c_str());
    return 0;
  }
  if (a.out.empty()) throw UsageError("synth: give -o FILE (or --dataset DIR)");
  SynthOptions o;
  o.action = a.action;
  o.style = style_preset(a.style);
  o.style.tempo *= a.tempo;
  o.heading_deg = a.heading;
  o.duration_s = a.duration;
  o.fps = a.fps;
  o.start_phase = a.phase;
  o.noise_deg = a.noise;
  o.seed = a.seed;
  const Motion m = synthesize_gait(o);
  io::write_bvh(a.out, m);
  std::printf("wrote %s: %s %s, %d frames at %.0f fps\n", a.out.c_str(), a.action.c_str(),
              a.style.c_str(), m.frame_count(), m.fps());
  return 0;
}

struct EvalArgs {
  EvalConfig config;
  std::string train_takes = "1,3,5", test_takes = "2,4,6", actions = "walk,run", styles,
              mode = "offline", method = "gamma";
  double cutoff_harmonics = TrainOptions{}.cutoff_harmonics;
  std::vector<std::string> mask;
  // One clip, as eval/stylescore.py takes it.
  std::string base_ref, input, output, truth, truth_other;
  bool json = false;
  // Any one-clip option given: the clip is scored as given, not the protocol.
  bool one_clip() const {
    return !input.empty() || !base_ref.empty() || !output.empty() || !truth.empty() ||
           !truth_other.empty();
  }
};

// score_restyle's error with its roles ("input: ...", "... from base_ref",
// the reference's "too few steps") replaced by the files given for them, as
// eval/stylescore.py words it.
std::string name_clips(std::string message, const EvalArgs& a) {
  const std::pair<std::string, const std::string*> roles[] = {{"truth_other", &a.truth_other},
                                                              {"input", &a.input},
                                                              {"output", &a.output},
                                                              {"truth", &a.truth}};
  for (const auto& [role, path] : roles)
    if (message.rfind(role + ": ", 0) == 0) {
      message.replace(0, role.size(), *path);
      break;
    }
  const std::string ref = "base_ref", from_ref = "from " + ref;
  if (message.size() >= from_ref.size() &&
      message.compare(message.size() - from_ref.size(), from_ref.size(), from_ref) == 0)
    message.replace(message.size() - ref.size(), ref.size(), a.base_ref);
  if (message == "too few steps for a reference") message = a.base_ref + ": " + message;
  return message;
}

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string p;
  while (std::getline(ss, p, ','))
    if (!p.empty()) out.push_back(p);
  return out;
}

int do_eval(EvalArgs& a) {
  if (a.one_clip()) {
    std::string missing;
    for (const auto& [name, value] :
         {std::pair<const char*, const std::string*>{"--base-ref", &a.base_ref},
          {"--input", &a.input},
          {"--output", &a.output},
          {"--truth", &a.truth}})
      if (value->empty()) missing += (missing.empty() ? "" : ", ") + std::string(name);
    if (!missing.empty())
      throw UsageError(
          "eval of one clip needs --base-ref, --input, --output and --truth; missing: " + missing);
    const Motion ref = io::read_bvh(a.base_ref), in = io::read_bvh(a.input),
                 out = io::read_bvh(a.output), tru = io::read_bvh(a.truth);
    Motion other;
    if (!a.truth_other.empty()) other = io::read_bvh(a.truth_other);
    StyleScore s;
    try {
      s = score_restyle(ref, in, out, tru, a.truth_other.empty() ? nullptr : &other);
    } catch (const std::runtime_error& e) {
      throw std::runtime_error(name_clips(e.what(), a));
    }
    std::fputs(format_score_report(s, a.json).c_str(), stdout);
    return 0;
  }
  EvalConfig& c = a.config;
  if (c.data_dir.empty()) throw UsageError("eval: give --data DIR or --input ...");
  if (a.json) throw UsageError("eval --json reports one clip: give it with --input ...");
  if (!std::filesystem::is_directory(c.data_dir))
    throw std::invalid_argument("eval: " + c.data_dir + " is not a folder");
  c.train_takes = parse_takes("--train-takes", a.train_takes);
  c.test_takes = parse_takes("--test-takes", a.test_takes);
  c.actions = split(a.actions);
  c.styles = split(a.styles);
  if (c.actions.empty()) throw UsageError("--actions '" + a.actions + "' names no action");
  c.live = a.mode == "live";
  c.apply.method = a.method == "interpolate" ? Method::kInterpolate : Method::kGamma;
  c.train.cutoff_harmonics = a.cutoff_harmonics;
  c.train.mask_joints = a.mask;
  const bool tty = isatty(STDERR_FILENO);
  const auto cases = run_eval(c, [tty](const EvalCase& e, int done, int total) {
    if (tty)
      std::fprintf(stderr, "\r[%d/%d] %s %s %03d   ", done, total, e.action.c_str(),
                   e.style.c_str(), e.test_take);
    if (tty && done == total) std::fprintf(stderr, "\n");
  });
  if (cases.empty())
    // An empty table and exit 0 read as a protocol that passed.
    throw std::runtime_error("eval: no clip in " + c.data_dir + " matches --pattern " + c.pattern +
                             " for --actions " + a.actions +
                             (a.styles.empty() ? std::string() : " and --styles " + a.styles) +
                             " (with --base-style " + c.base_style + ")");
  std::fputs(format_eval_table(cases).c_str(), stdout);
  for (const EvalCase& e : cases)
    if (!e.ok) return 1;
  return 0;
}

}  // namespace

int run_cli(int argc, char** argv) {
  CLI::App app{
      "restyle: train style models from motion capture, restyle BVH clips, score them.\n"
      "The method: Etemad & Arya, with the robustness of DESIGN.md (angle unwrap, heading,\n"
      "cycles at minima of joint speed)."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "restyle 0.1.0");

  TrainArgs ta;
  CLI::App* train = app.add_subcommand(
      "train", "learn the style offset Γ for (action, from, to); LIB is created or extended");
  train->add_option("--action", ta.action, "action name (walk, run, jump, ...)")
      ->capture_default_str();
  train->add_option("--from", ta.from, "base style of the --base clips")->capture_default_str();
  train->add_option("--to", ta.to, "target style of the --target clips")->required();
  train->add_option("--base", ta.base, "base-style BVH clips")
      ->required()
      ->check(CLI::ExistingFile);
  train->add_option("--target", ta.target, "target-style BVH clips")
      ->required()
      ->check(CLI::ExistingFile);
  train
      ->add_option(
          "-o,--output", ta.out,
          "style library file (created, or extended; an existing (action, from, to) is replaced)")
      ->required();
  train
      ->add_option("--cutoff", ta.cutoff_harmonics,
                   "Γ low-pass cutoff in harmonics of the cycle (0 = no low-pass)")
      ->capture_default_str()
      ->check(kNonNegative);
  train
      ->add_option("--cutoff-hz", ta.cutoff_hz,
                   "Γ low-pass cutoff in Hz of the base style's mean cycle (overrides --cutoff; "
                   "0 = use --cutoff)")
      ->check(kNonNegative);
  train->add_option("--steps", ta.steps, "steps per cycle K (2 for walk and run, 1 for a jump)")
      ->capture_default_str()
      ->check(CLI::Range(1, 8));
  train->add_option("--samples", ta.samples, "canonical samples per step N")
      ->capture_default_str()
      ->check(CLI::Range(4, 1024));
  train
      ->add_option("--mask", ta.mask,
                   "joints to offset, comma separated; `default` (spine, arms, legs, head) or "
                   "`paper` (without the head)")
      ->delimiter(',');

  ApplyArgs aa;
  CLI::App* apply = app.add_subcommand("apply", "restyle a BVH clip with a trained library");
  apply->add_option("--model", aa.model, "style library file")->required();
  apply->add_option("--style", aa.style, "target style, or a mix: elderly:0.5+feminine:0.5")
      ->required();
  apply
      ->add_option("--weight", aa.weight,
                   "weight w of the offset (negative and above 1 allowed); of every style of a "
                   "mix that has no weight of its own")
      ->capture_default_str()
      ->check(kFinite);
  apply->add_option("--action", aa.action, "action (default: recognised from the clip)");
  apply
      ->add_option("--mode", aa.mode,
                   "offline (whole clip) or live (frame by frame, as the daemon)")
      ->check(CLI::IsMember({"offline", "live"}))
      ->capture_default_str();
  apply
      ->add_option("--method", aa.method,
                   "gamma (eq. 13) or interpolate (eq. 14-15, the baseline; offline only)")
      ->check(CLI::IsMember({"gamma", "interpolate"}))
      ->capture_default_str();
  apply
      ->add_option("--offset-cutoff", aa.live.offset_cutoff_hz,
                   "live: causal low-pass cutoff on the offset, Hz")
      ->capture_default_str()
      ->check(kPositive);
  apply
      ->add_option("--match-hz", aa.live.match_hz,
                   "live: pose matching about this often a subject, Hz (0 = every frame)")
      ->capture_default_str()
      ->check(kNonNegative);
  apply->add_option("input", aa.in, "input BVH")->required();
  apply->add_option("-o,--output", aa.out, "output BVH (input's hierarchy, frame count and time)")
      ->required();

  SynthArgs sa;
  CLI::App* synth = app.add_subcommand(
      "synth", "write a synthetic walker or runner (the test oracle and the demo's data)");
  synth->add_option("--action", sa.action, "walk or run")
      ->check(CLI::IsMember({"walk", "run"}))
      ->capture_default_str();
  synth->add_option("--style", sa.style, "style preset")->capture_default_str();
  synth->add_option("--heading", sa.heading, "heading in degrees about the up axis")
      ->capture_default_str();
  synth->add_option("--tempo", sa.tempo, "step-rate multiplier")->capture_default_str();
  synth->add_option("--duration", sa.duration, "seconds")->capture_default_str();
  synth->add_option("--fps", sa.fps, "frames per second")->capture_default_str();
  synth->add_option("--phase", sa.phase, "gait phase of the first frame, in cycles")
      ->capture_default_str();
  synth->add_option("--noise", sa.noise, "smooth noise, degrees")->capture_default_str();
  synth->add_option("--seed", sa.seed, "noise seed")->capture_default_str();
  synth->add_option("-o,--output", sa.out, "output BVH");
  synth->add_option("--dataset", sa.dataset,
                    "write a Bandai-like data set (every preset, walk and run) into DIR");
  synth->add_option("--takes", sa.takes, "takes per action and style with --dataset")
      ->capture_default_str();

  EvalArgs ea;
  CLI::App* eval = app.add_subcommand("eval",
                                      "score restyles as eval/stylescore.py does: a whole protocol "
                                      "(--data) or one clip (--input ...)");
  eval->add_option("--data", ea.config.data_dir, "folder of clips named by --pattern");
  eval->add_option("--pattern", ea.config.pattern, "file names; {action} {style} {take}")
      ->capture_default_str();
  eval->add_option("--base-style", ea.config.base_style, "base style")->capture_default_str();
  eval->add_option("--actions", ea.actions, "actions, comma separated")->capture_default_str();
  eval->add_option("--styles", ea.styles, "styles, comma separated (default: all found)");
  eval->add_option("--train-takes", ea.train_takes, "takes trained on together")
      ->capture_default_str();
  eval->add_option("--test-takes", ea.test_takes, "base takes restyled and scored")
      ->capture_default_str();
  eval->add_option("--other-take", ea.config.other_take, "the other real take of the target style")
      ->capture_default_str();
  eval->add_option("--ref-take", ea.config.ref_take, "the base take the scorer uses as reference")
      ->capture_default_str();
  eval->add_option("--mode", ea.mode, "offline or live")
      ->check(CLI::IsMember({"offline", "live"}))
      ->capture_default_str();
  eval->add_option("--method", ea.method, "gamma or interpolate (offline only)")
      ->check(CLI::IsMember({"gamma", "interpolate"}))
      ->capture_default_str();
  eval->add_option("--cutoff", ea.cutoff_harmonics, "Γ cutoff, harmonics of the cycle (0 = none)")
      ->capture_default_str()
      ->check(kNonNegative);
  eval->add_option("--offset-cutoff", ea.config.live_options.offset_cutoff_hz,
                   "live: causal low-pass cutoff on the offset, Hz")
      ->capture_default_str()
      ->check(kPositive);
  eval->add_option("--match-hz", ea.config.live_options.match_hz,
                   "live: pose matching about this often a subject, Hz (0 = every frame)")
      ->capture_default_str()
      ->check(kNonNegative);
  eval->add_option("--mask", ea.mask, "joints to offset: default, paper, or joint names")
      ->delimiter(',');
  eval->add_option("--out-dir", ea.config.out_dir, "write every restyled clip here");
  eval->add_option("--base-ref", ea.base_ref, "one clip: base reference");
  eval->add_option("--input", ea.input, "one clip: the untouched input");
  eval->add_option("--output", ea.output, "one clip: the restyled output");
  eval->add_option("--truth", ea.truth, "one clip: a real take of the target style");
  eval->add_option("--truth-other", ea.truth_other,
                   "one clip: another real take of the target style");
  eval->add_flag("--json", ea.json, "one clip: the report as one JSON object, as stylescore.py's");

  std::string inspect_path;
  CLI::App* inspect = app.add_subcommand("inspect", "describe a style library");
  inspect->add_option("library", inspect_path, "style library file")->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return usage_exit(app, e);
  }
  try {
    if (*train) {
      ta.steps_given = train->get_option("--steps")->count() > 0;
      ta.samples_given = train->get_option("--samples")->count() > 0;
      return do_train(ta);
    }
    if (*apply) {
      check_mode_options(*apply, aa.mode, aa.method);
      aa.weight_given = apply->get_option("--weight")->count() > 0;
      return do_apply(aa);
    }
    if (*synth) return do_synth(sa);
    if (*eval) {
      // One clip is scored as given: the protocol's options would be ignored.
      for (const char* name :
           {"--data", "--pattern", "--base-style", "--actions", "--styles", "--train-takes",
            "--test-takes", "--other-take", "--ref-take", "--mode", "--method", "--cutoff",
            "--offset-cutoff", "--match-hz", "--mask", "--out-dir"})
        if (ea.one_clip() && eval->get_option(name)->count() > 0)
          throw UsageError(std::string("eval --input scores one clip as given; ") + name +
                           " belongs to the protocol (eval --data DIR)");
      check_mode_options(*eval, ea.mode, ea.method);
      return do_eval(ea);
    }
    if (*inspect) {
      std::fputs(io::describe_library(io::load_library(inspect_path)).c_str(), stdout);
      return 0;
    }
  } catch (const NotAvailable& e) {
    std::fprintf(stderr, "restyle: %s\n", e.what());
    return 2;
  } catch (const UsageError& e) {
    std::fprintf(stderr, "restyle: %s\n", e.what());
    return 2;
  } catch (const CLI::Error& e) {
    return usage_exit(app, e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "restyle: %s\n", e.what());
    return 1;
  }
  return 2;
}

}  // namespace restyle::tools
