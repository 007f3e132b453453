// SPDX-License-Identifier: MIT
#include "restyle/tools/eval.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <regex>
#include <set>
#include <sstream>

#include "restyle/io/bvh.hpp"
#include "restyle/tools/live_apply.hpp"

namespace restyle::tools {
namespace {

std::string take3(int take) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%03d", take);
  return buf;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0 / 0.0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

std::vector<std::string> styles_in(const EvalConfig& c, const std::string& action) {
  // Turn the pattern into a regex with a capture for {style}.
  std::string p = fill_pattern(c.pattern, action, "\x01", 1);
  const std::string take = take3(1);
  std::string rx;
  for (char ch : p) {
    if (ch == '\x01')
      rx += "(.+)";
    else if (std::string("\\^$.|?*+()[]{}").find(ch) != std::string::npos)
      rx += std::string("\\") + ch;
    else
      rx += ch;
  }
  std::set<std::string> out;
  std::regex re(rx);
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(c.data_dir, ec)) {
    std::smatch m;
    const std::string name = e.path().filename().string();
    if (std::regex_match(name, m, re) && m[1] != c.base_style) out.insert(m[1]);
  }
  return {out.begin(), out.end()};
}

}  // namespace

namespace {
// A finite double as Python's repr writes it where it matters to a reader of
// the JSON: the shortest text that reads back as the same double, and a
// float always (1.0, not 1).
std::string python_float(double v) {
  char b[64];
  const auto r = std::to_chars(b, b + sizeof b, v);
  std::string t(b, r.ptr);
  if (t.find_first_of(".e") == std::string::npos) t += ".0";
  return t;
}
}  // namespace

std::string format_score_report(const StyleScore& s, bool json) {
  // One entry a key; a number with is_float false is written as an integer,
  // an empty one (gap_closed undefined) as None or null.
  struct Entry {
    const char* key;
    bool defined;
    double value;
    bool is_float;
  };
  std::vector<Entry> e = {{"input_dist", true, s.input_dist, true},
                          {"output_dist", true, s.output_dist, true},
                          {"cycles_input", true, double(s.cycles_input), false},
                          {"cycles_output", true, double(s.cycles_output), false},
                          {"cycles_truth", true, double(s.cycles_truth), false}};
  if (s.has_floor) {
    e.push_back({"floor_dist", true, s.floor_dist, true});
    e.push_back({"gap_closed", s.gap_defined, s.gap_closed, true});
  }
  e.push_back({"jerk_input", true, s.jerk_input, true});
  e.push_back({"jerk_truth", true, s.jerk_truth, true});
  e.push_back({"jerk_output", true, s.jerk_output, true});
  e.push_back({"jerk_ratio", true, s.jerk_ratio, true});
  if (s.has_foot_skate) {
    e.push_back({"foot_skate_input", true, s.foot_skate_input, true});
    e.push_back({"foot_skate_output", true, s.foot_skate_output, true});
    e.push_back({"foot_skate_ratio", true, s.foot_skate_ratio, true});
  }
  e.push_back({"frames_input", true, double(s.frames_input), false});
  e.push_back({"frames_output", true, double(s.frames_output), false});
  e.push_back({"frame_time_input", true, s.frame_time_input_s, true});
  e.push_back({"frame_time_output", true, s.frame_time_output_s, true});
  if (s.has_root_translation_change)
    e.push_back({"root_translation_change", true, s.root_translation_change, true});

  std::string o = json ? "{" : "";
  char buf[512];  // a double in %.4f is at most 309 digits before the point
  for (size_t i = 0; i < e.size(); ++i) {
    const Entry& x = e[i];
    if (json) {
      // The shortest text that reads back as the same double; JSON has no NaN or infinity.
      if (!x.defined || !std::isfinite(x.value))
        std::snprintf(buf, sizeof buf, "%s\"%s\": null", i ? ", " : "", x.key);
      else if (x.is_float)
        std::snprintf(buf, sizeof buf, "%s\"%s\": %s", i ? ", " : "", x.key,
                      python_float(x.value).c_str());
      else
        std::snprintf(buf, sizeof buf, "%s\"%s\": %.0f", i ? ", " : "", x.key, x.value);
    } else if (!x.defined) {
      std::snprintf(buf, sizeof buf, "%-24s None\n", x.key);
    } else if (x.is_float) {
      std::snprintf(buf, sizeof buf, "%-24s %.4f\n", x.key, x.value);
    } else {
      std::snprintf(buf, sizeof buf, "%-24s %.0f\n", x.key, x.value);
    }
    o += buf;
  }
  if (json) o += "}\n";
  return o;
}

std::string fill_pattern(const std::string& pattern, const std::string& action,
                         const std::string& style, int take) {
  std::string s = pattern;
  auto rep = [&s](const std::string& key, const std::string& v) {
    for (size_t i; (i = s.find(key)) != std::string::npos;) s.replace(i, key.size(), v);
  };
  rep("{action}", action);
  rep("{style}", style);
  rep("{take}", take3(take));
  return s;
}

std::vector<EvalCase> run_eval(const EvalConfig& c,
                               const std::function<void(const EvalCase&, int, int)>& progress) {
  if (c.train_takes.empty() || c.test_takes.empty())
    throw std::invalid_argument("eval: the train and test take lists must not be empty");
  std::vector<EvalCase> cases;
  struct Plan {
    std::string action, style;
  };
  std::vector<Plan> plan;
  for (const std::string& action : c.actions)
    for (const std::string& style : c.styles.empty() ? styles_in(c, action) : c.styles)
      plan.push_back({action, style});
  const int total = static_cast<int>(plan.size() * c.test_takes.size());
  auto path = [&c](const std::string& a, const std::string& s, int t) {
    return (std::filesystem::path(c.data_dir) / fill_pattern(c.pattern, a, s, t)).string();
  };
  std::map<std::string, Motion> cache;
  auto load = [&cache](const std::string& p) -> const Motion& {
    auto it = cache.find(p);
    if (it == cache.end()) it = cache.emplace(p, io::read_bvh(p)).first;
    return it->second;
  };
  for (const Plan& pl : plan) {
    std::vector<const Motion*> base, target;
    StyleLibrary lib;
    std::string train_error;
    TrainOptions train = c.train;  // its errors name the clips' files
    for (int t : c.train_takes) {
      train.base_names.push_back(path(pl.action, c.base_style, t));
      train.target_names.push_back(path(pl.action, pl.style, t));
    }
    try {
      for (const std::string& p : train.base_names) base.push_back(&load(p));
      for (const std::string& p : train.target_names) target.push_back(&load(p));
      lib.skeleton = base.front()->skeleton;
      lib.actions.push_back(build_action_model(pl.action, c.base_style, base, train));
      lib.actions.back().offsets.push_back(
          train_offset(lib.actions.back(), base, target, pl.style, train));
    } catch (const std::exception& e) {
      train_error = std::string("training: ") + e.what();
    }
    for (int take : c.test_takes) {
      EvalCase ec;
      ec.action = pl.action;
      ec.style = pl.style;
      ec.test_take = take;
      ec.input_path = path(pl.action, c.base_style, take);
      ec.truth_path = path(pl.action, pl.style, take);
      ec.other_path = path(pl.action, pl.style, c.other_take);
      ec.ref_path = path(pl.action, c.base_style, c.ref_take);
      try {
        if (!train_error.empty()) throw std::runtime_error(train_error);
        const Motion& in = load(ec.input_path);
        const std::vector<StyleWeight> mix = {{pl.style, 1.0}};
        const Motion out = c.live ? restyle_live(lib, in, mix, pl.action, c.live_options)
                                  : restyle_offline(lib.actions.front(), in, mix, c.apply);
        if (!c.out_dir.empty()) {
          std::filesystem::create_directories(c.out_dir);
          ec.output_path = (std::filesystem::path(c.out_dir) /
                            (pl.action + "_" + pl.style + "_" + take3(take) + ".bvh"))
                               .string();
          io::write_bvh(ec.output_path, out);
        }
        ec.score =
            score_restyle(load(ec.ref_path), in, out, load(ec.truth_path), &load(ec.other_path));
        ec.ok = true;
      } catch (const std::exception& e) {
        ec.error = e.what();
      }
      cases.push_back(ec);
      if (progress) progress(cases.back(), static_cast<int>(cases.size()), total);
    }
  }
  return cases;
}

std::string format_eval_table(const std::vector<EvalCase>& cases) {
  std::ostringstream o;
  char line[256];
  o << "action  style       take  input_dist  output_dist  floor_dist  gap_closed  jerk_ratio"
       "  foot_skate\n";
  std::vector<std::string> undefined;
  for (const EvalCase& c : cases) {
    if (!c.ok) {
      o << c.action << "  " << c.style << "  " << take3(c.test_take) << "  ERROR " << c.error
        << "\n";
      continue;
    }
    const StyleScore& s = c.score;
    char gap[32];
    if (s.gap_defined)
      std::snprintf(gap, sizeof gap, "%10.3f", s.gap_closed);
    else
      std::snprintf(gap, sizeof gap, "%10s", "undefined");
    std::snprintf(
        line, sizeof line, "%-6s  %-10s  %4s  %10.3f  %11.3f  %10.3f  %s  %10.3f  %10.3f\n",
        c.action.c_str(), c.style.c_str(), take3(c.test_take).c_str(), s.input_dist, s.output_dist,
        s.floor_dist, gap, s.jerk_ratio, s.has_foot_skate ? s.foot_skate_ratio : 0.0 / 0.0);
    o << line;
    if (!s.gap_defined) undefined.push_back(c.action + " " + c.style + " " + take3(c.test_take));
  }
  o << "\nper action and style (medians)\n";
  std::map<std::pair<std::string, std::string>, std::vector<const EvalCase*>> by;
  std::map<std::string, std::vector<const EvalCase*>> by_action;
  for (const EvalCase& c : cases) {
    if (!c.ok) continue;
    by[{c.action, c.style}].push_back(&c);
    by_action[c.action].push_back(&c);
  }
  for (const auto& [key, v] : by) {
    std::vector<double> g, j;
    for (const EvalCase* c : v) {
      if (c->score.gap_defined) g.push_back(c->score.gap_closed);
      j.push_back(c->score.jerk_ratio);
    }
    std::snprintf(line, sizeof line, "%-6s  %-10s  gap_closed %7.3f  jerk_ratio %6.3f\n",
                  key.first.c_str(), key.second.c_str(), median(g), median(j));
    o << line;
  }
  o << "\nper action\n";
  for (const auto& [action, v] : by_action) {
    std::vector<double> g, j;
    for (const EvalCase* c : v) {
      if (c->score.gap_defined) g.push_back(c->score.gap_closed);
      j.push_back(c->score.jerk_ratio);
    }
    std::snprintf(line, sizeof line,
                  "%-6s  cases %2zu  gap_closed median %.3f min %.3f  jerk_ratio median %.3f max "
                  "%.3f\n",
                  action.c_str(), v.size(), median(g),
                  g.empty() ? 0.0 / 0.0 : *std::min_element(g.begin(), g.end()), median(j),
                  j.empty() ? 0.0 / 0.0 : *std::max_element(j.begin(), j.end()));
    o << line;
  }
  if (!undefined.empty()) {
    o << "\ngap_closed undefined (input already as close as the other take; left out of the "
         "medians):";
    for (const std::string& u : undefined) o << " [" << u << "]";
    o << "\n";
  }
  int failed = 0;
  for (const EvalCase& c : cases) failed += c.ok ? 0 : 1;
  if (failed) o << "\n" << failed << " case(s) failed; see ERROR rows\n";
  return o.str();
}

}  // namespace restyle::tools
