// SPDX-License-Identifier: MIT
#include "restyle/core/style_model.hpp"

namespace restyle {

const StyleOffset* ActionModel::find_offset(const std::string& to_style) const {
  for (const StyleOffset& o : offsets)
    if (o.to_style == to_style) return &o;
  return nullptr;
}

const ActionModel* StyleLibrary::find_action(const std::string& name) const {
  for (const ActionModel& a : actions)
    if (a.name == name) return &a;
  return nullptr;
}

ActionModel* StyleLibrary::find_action(const std::string& name) {
  for (ActionModel& a : actions)
    if (a.name == name) return &a;
  return nullptr;
}

}  // namespace restyle
