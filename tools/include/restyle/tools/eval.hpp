// SPDX-License-Identifier: MIT
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "restyle/core/live_filter.hpp"
#include "restyle/core/restyle.hpp"
#include "restyle/core/score.hpp"
#include "restyle/core/train.hpp"

namespace restyle::tools {

// The evaluation protocol of docs/QUALITY.md: for each action and style,
// train base -> style on `train_takes` together, restyle every base take of
// `test_takes`, and score each against the style take of the same number,
// with style take `other_take` as the other real take and base take
// `ref_take` as the scorer's base reference.
struct EvalConfig {
  std::string data_dir;
  // File name pattern; {action}, {style} and {take} (three digits) are filled in.
  std::string pattern = "dataset-2_{action}_{style}_{take}.bvh";
  std::string base_style = "normal";
  std::vector<std::string> actions = {"walk", "run"};
  std::vector<std::string> styles;  // empty: every style found in data_dir
  std::vector<int> train_takes = {1, 3, 5};
  std::vector<int> test_takes = {2, 4, 6};
  int other_take = 1;
  int ref_take = 1;
  bool live = false;  // restyle through the live filter, frame by frame
  LiveOptions live_options;
  TrainOptions train;
  ApplyOptions apply;
  std::string out_dir;  // when set, every restyled clip is written there
};

struct EvalCase {
  std::string action, style;
  int test_take = 0;
  std::string input_path, truth_path, other_path, ref_path, output_path;
  bool ok = false;
  std::string error;
  StyleScore score;
};

// Runs the protocol; `progress` (may be empty) is told of each finished case.
std::vector<EvalCase> run_eval(const EvalConfig& config,
                               const std::function<void(const EvalCase&, int, int)>& progress);

// The table `restyle eval` prints: one row per case, then per action and
// style the medians, then per action the medians and minimum of gap_closed
// (cases where it is undefined are listed and left out) and the median
// jerk_ratio.
std::string format_eval_table(const std::vector<EvalCase>& cases);

// One clip's report, key by key as eval/stylescore.py prints it: the same
// keys in the same order, present under the same conditions, as a table
// ("key  value", floats to 4 decimals, an undefined gap_closed as None) or,
// with `json`, as one JSON object (null for an undefined gap_closed).
std::string format_score_report(const StyleScore& s, bool json);

std::string fill_pattern(const std::string& pattern, const std::string& action,
                         const std::string& style, int take);

}  // namespace restyle::tools
