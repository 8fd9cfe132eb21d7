#include <gtest/gtest.h>

#include <fstream>

#include "core/error.h"
#include "core/sequence.h"
#include "tests/test_util.h"

namespace vbl {
namespace {

TEST(SequencePattern, HashesAtsAndPrintf) {
  EXPECT_EQ(SequencePattern::Parse("env/env.####.exr").PathFor(7), "env/env.0007.exr");
  EXPECT_EQ(SequencePattern::Parse("env.@@@.exr").PathFor(7), "env.007.exr");
  EXPECT_EQ(SequencePattern::Parse("env.%04d.exr").PathFor(12), "env.0012.exr");
  EXPECT_EQ(SequencePattern::Parse("env.%d.exr").PathFor(12), "env.12.exr");
  EXPECT_EQ(SequencePattern::Parse("env.#.exr").PathFor(12), "env.12.exr");
  // Wider than the padding: printed in full.
  EXPECT_EQ(SequencePattern::Parse("env.####.exr").PathFor(12345), "env.12345.exr");
  const auto single = SequencePattern::Parse("plate.exr");
  EXPECT_FALSE(single.is_sequence());
  EXPECT_EQ(single.PathFor(3), "plate.exr");
}

TEST(SequencePattern, FrameOfIsTheInverse) {
  const auto p = SequencePattern::Parse("out/probe.####.exr");
  EXPECT_EQ(p.FrameOf("probe.0042.exr"), 42);
  EXPECT_EQ(p.FrameOf("/x/y/probe.12345.exr"), 12345);
  EXPECT_EQ(p.FrameOf("probe.042.exr"), std::nullopt);   // too short
  EXPECT_EQ(p.FrameOf("probe.00042.exr"), std::nullopt);  // ambiguous spelling
  EXPECT_EQ(p.FrameOf("probe.00a2.exr"), std::nullopt);
  EXPECT_EQ(p.FrameOf("probe.0042.exr.tmp"), std::nullopt);
  EXPECT_EQ(p.FrameOf("other.0042.exr"), std::nullopt);
}

TEST(SequencePattern, MalformedPatternsAreErrors) {
  EXPECT_THROW(SequencePattern::Parse(""), Error);
  EXPECT_THROW(SequencePattern::Parse("a.##.b.##.exr"), Error);
  EXPECT_THROW(SequencePattern::Parse("a.%4d.exr"), Error);
  EXPECT_THROW(SequencePattern::Parse("a.%04x.exr"), Error);
  EXPECT_THROW(SequencePattern::Parse("a.%0.exr"), Error);
  EXPECT_THROW(SequencePattern::Parse("shot##/a.exr"), Error);
  EXPECT_THROW(SequencePattern::Parse("a.############.exr"), Error);
  EXPECT_THROW(SequencePattern::Parse("a.####.exr").PathFor(-1), Error);
}

TEST(SequencePattern, DiscoversFramesOnDisk) {
  test::ScratchDir dir;
  for (int f : {3, 1, 10, 2}) std::ofstream(dir / ("a." + std::string(f < 10 ? "000" : "00") +
                                                   std::to_string(f) + ".exr"));
  std::ofstream(dir / "a.0004.exr.tmp");
  std::ofstream(dir / "b.0005.exr");
  const auto p = SequencePattern::Parse(dir / "a.####.exr");
  EXPECT_EQ(p.FramesOnDisk(), (std::vector<int>{1, 2, 3, 10}));
  EXPECT_EQ(SequencePattern::Parse(dir / "none.####.exr").FramesOnDisk(), std::vector<int>{});
}

TEST(FrameRange, Forms) {
  EXPECT_EQ(ParseFrameRange("7"), std::vector<int>{7});
  EXPECT_EQ(ParseFrameRange("1-5"), (std::vector<int>{1, 2, 3, 4, 5}));
  EXPECT_EQ(ParseFrameRange("1-10x3"), (std::vector<int>{1, 4, 7, 10}));
  EXPECT_EQ(ParseFrameRange("3,5,10-12"), (std::vector<int>{3, 5, 10, 11, 12}));
  EXPECT_EQ(ParseFrameRange("5,3,3-4"), (std::vector<int>{3, 4, 5}));
  EXPECT_EQ(ParseFrameRange(" 1 - 3 , 9 "), (std::vector<int>{1, 2, 3, 9}));
  EXPECT_EQ(ParseFrameRange("0"), std::vector<int>{0});
}

TEST(FrameRange, MalformedIsAnErrorNamingThePosition) {
  for (const char* bad : {"", " ", "a", "1-", "-3", "1-2x", "1-2x0", "5-1", "1,,2", "1;2", "1-2-3",
                          "1x2", "1-999999999", "99999999999"}) {
    SCOPED_TRACE(bad);
    try {
      ParseFrameRange(bad);
      ADD_FAILURE() << "accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("frame range"), std::string::npos) << e.what();
    }
  }
}

TEST(FrameRange, FormatIsTheInverse) {
  for (const char* text : {"1-5", "1-9x2", "3,5,10-20", "7", "1-3,8-20x4,30"}) {
    const auto frames = ParseFrameRange(text);
    EXPECT_EQ(ParseFrameRange(FormatFrameRange(frames)), frames) << text;
  }
  EXPECT_EQ(FormatFrameRange({1, 2, 3, 4}), "1-4");
}

TEST(FramePlan, MissingPolicies) {
  test::ScratchDir dir;
  for (int f : {1, 2, 4}) std::ofstream(dir / ("s.000" + std::to_string(f) + ".exr"));
  const auto p = SequencePattern::Parse(dir / "s.####.exr");
  const std::vector<int> frames = {1, 2, 3, 4, 5};
  try {
    PlanFrames(p, frames, MissingPolicy::kError);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("frame 3"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("s.0003.exr"), std::string::npos) << e.what();
  }
  const FramePlan skip = PlanFrames(p, frames, MissingPolicy::kSkip);
  ASSERT_EQ(skip.frames.size(), 3u);
  EXPECT_EQ(skip.missing, (std::vector<int>{3, 5}));
  const FramePlan hold = PlanFrames(p, frames, MissingPolicy::kHold);
  ASSERT_EQ(hold.frames.size(), 5u);
  EXPECT_EQ(hold.frames[2].frame, 3);
  EXPECT_EQ(hold.frames[2].source_frame, 2);
  EXPECT_TRUE(hold.frames[2].held);
  EXPECT_EQ(hold.frames[4].source_frame, 4);
  // Holding at the start uses the first frame after.
  const FramePlan early = PlanFrames(p, {0, 1}, MissingPolicy::kHold);
  EXPECT_EQ(early.frames[0].source_frame, 1);
  EXPECT_THROW(PlanFrames(p, {7, 8}, MissingPolicy::kHold), Error);
  EXPECT_THROW(ParseMissingPolicy("ignore"), Error);
}

}  // namespace
}  // namespace vbl
