// SPDX-License-Identifier: MIT
#include "restyle/core/skeleton.hpp"

#include <stdexcept>
#include <string>

namespace restyle {

const char* channel_name(Channel c) {
  switch (c) {
    case Channel::kXposition:
      return "Xposition";
    case Channel::kYposition:
      return "Yposition";
    case Channel::kZposition:
      return "Zposition";
    case Channel::kXrotation:
      return "Xrotation";
    case Channel::kYrotation:
      return "Yrotation";
    case Channel::kZrotation:
      return "Zrotation";
  }
  return "?";
}

int Skeleton::channel_count() const {
  int n = 0;
  for (const Joint& j : joints) n += static_cast<int>(j.channels.size());
  return n;
}

int Skeleton::find_joint(const std::string& name) const {
  for (size_t i = 0; i < joints.size(); ++i)
    if (joints[i].name == name) return static_cast<int>(i);
  return -1;
}

std::vector<std::string> Skeleton::channel_names() const {
  std::vector<std::string> out;
  for (const Joint& j : joints)
    for (Channel c : j.channels) out.push_back(j.name + "." + channel_name(c));
  return out;
}

int Skeleton::joint_of_channel(int c) const {
  for (size_t i = 0; i < joints.size(); ++i) {
    const Joint& j = joints[i];
    if (c >= j.first_channel && c < j.first_channel + static_cast<int>(j.channels.size()))
      return static_cast<int>(i);
  }
  return -1;
}

Channel Skeleton::channel_at(int c) const {
  const int joint = joint_of_channel(c);
  if (joint < 0)
    throw std::out_of_range("channel " + std::to_string(c) + " is not one of the skeleton's " +
                            std::to_string(channel_count()) + " channels");
  const Joint& j = joints[static_cast<size_t>(joint)];
  return j.channels[static_cast<size_t>(c - j.first_channel)];
}

std::uint64_t Skeleton::layout_id() const {
  std::uint64_t h = 1469598103934665603ull;
  auto mix = [&h](unsigned char b) {
    h ^= b;
    h *= 1099511628211ull;
  };
  for (const Joint& j : joints) {
    for (char ch : j.name) mix(static_cast<unsigned char>(ch));
    mix(0);
    int p = j.parent + 1;
    for (int k = 0; k < 4; ++k) mix(static_cast<unsigned char>((p >> (8 * k)) & 0xff));
    for (Channel c : j.channels) mix(static_cast<unsigned char>(c));
    mix(0xff);
  }
  return h;
}

}  // namespace restyle
