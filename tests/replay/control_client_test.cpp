// SPDX-License-Identifier: MIT
// What `restyle-replay control stats` prints: every counter the daemon
// sends. The fields are walked by reflection, so a counter added to
// v1::Stats and not printed fails here.
#include "restyle/replay/control_client.hpp"

#include <gtest/gtest.h>

#include <string>

namespace restyle::replay {
namespace {

using google::protobuf::FieldDescriptor;

TEST(ControlStats, EveryCounterOfTheReplyIsPrinted) {
  v1::ControlReply reply;
  v1::Stats* stats = reply.mutable_stats();
  const google::protobuf::Descriptor* d = stats->GetDescriptor();
  const google::protobuf::Reflection* r = stats->GetReflection();
  int counters = 0;
  for (int i = 0; i < d->field_count(); ++i) {
    const FieldDescriptor* f = d->field(i);
    // Distinct values, none of them a prefix of another's digits.
    const auto value = static_cast<std::uint64_t>(7000 + 11 * i);
    if (f->is_repeated() || f->cpp_type() == FieldDescriptor::CPPTYPE_MESSAGE) continue;
    if (f->cpp_type() == FieldDescriptor::CPPTYPE_UINT64) {
      r->SetUInt64(stats, f, value);
      ++counters;
    } else if (f->cpp_type() == FieldDescriptor::CPPTYPE_DOUBLE) {
      r->SetDouble(stats, f, static_cast<double>(value));
      ++counters;
    } else {
      ADD_FAILURE() << "a Stats field of a kind this test does not fill: " << f->name();
    }
  }
  ASSERT_GE(counters, 20);
  const std::string out = format_stats(reply);
  for (int i = 0; i < d->field_count(); ++i) {
    const FieldDescriptor* f = d->field(i);
    if (f->is_repeated() || f->cpp_type() == FieldDescriptor::CPPTYPE_MESSAGE) continue;
    const std::string v = std::to_string(7000 + 11 * i);
    const std::string expect =
        f->name() + " " + (f->cpp_type() == FieldDescriptor::CPPTYPE_DOUBLE ? v + ".0" : v) + "\n";
    EXPECT_NE(out.find(expect), std::string::npos) << "missing \"" << expect << "\" in\n" << out;
  }
}

TEST(ControlStats, ASubjectsMismatchIsPrinted) {
  v1::ControlReply reply;
  v1::SubjectStatus* s = reply.add_subjects();
  s->set_subject("alice");
  s->set_skeleton_matches(false);
  s->set_mismatch("joint LeftFoot is not in the model's skeleton");
  const std::string out = format_stats(reply);
  EXPECT_NE(out.find("subject alice "), std::string::npos) << out;
  EXPECT_NE(out.find(" skeleton_matches=no"), std::string::npos) << out;
  EXPECT_NE(out.find(" mismatch=joint LeftFoot is not in the model's skeleton\n"),
            std::string::npos)
      << out;
  // A subject that matches has no mismatch to print.
  s->set_skeleton_matches(true);
  s->clear_mismatch();
  EXPECT_EQ(format_stats(reply).find("mismatch"), std::string::npos);
}

}  // namespace
}  // namespace restyle::replay
