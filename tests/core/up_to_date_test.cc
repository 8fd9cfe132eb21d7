#include <gtest/gtest.h>

#include <fstream>

#include "core/content_hash.h"
#include "core/error.h"
#include "core/exr_write.h"
#include "core/up_to_date.h"
#include "tests/test_util.h"

namespace vbl {
namespace {

TEST(UpToDate, SkipsOnlyWhenParamsAndInputsMatch) {
  test::ScratchDir dir;
  std::ofstream(dir / "in.txt") << "input frame";
  const nlohmann::json inputs = HashInputs({dir / "in.txt"});
  const nlohmann::json params = {{"size", 64}, {"filter", "jacobian"}};
  const std::string out = dir / "out.exr";

  EXPECT_EQ(CheckOutput(out, params, inputs), OutputState::kMissing);
  EXPECT_TRUE(NeedsWrite(out, params, inputs, false));

  Metadata m;
  m.params = params;
  m.inputs = inputs;
  ImageF img(4, 4, 3, 1.0f);
  WriteExr(out, img.view(), m);
  EXPECT_EQ(CheckOutput(out, params, inputs), OutputState::kUpToDate);
  EXPECT_FALSE(NeedsWrite(out, params, inputs, false));
  EXPECT_TRUE(NeedsWrite(out, params, inputs, true)) << "--force redoes it";

  // A changed option, or a changed input, makes it stale.
  nlohmann::json other = params;
  other["size"] = 128;
  EXPECT_EQ(CheckOutput(out, other, inputs), OutputState::kStale);
  std::ofstream(dir / "in.txt") << "changed input frame";
  EXPECT_EQ(CheckOutput(out, params, HashInputs({dir / "in.txt"})), OutputState::kStale);

  // A truncated file (from a crash of an older tool) is redone, not trusted.
  std::ofstream(dir / "broken.exr") << "v/1";
  EXPECT_EQ(CheckOutput(dir / "broken.exr", params, inputs), OutputState::kUnreadable);
}

TEST(ContentHash, DependsOnBytesOnly) {
  test::ScratchDir dir;
  std::ofstream(dir / "a") << "same";
  std::ofstream(dir / "b") << "same";
  std::ofstream(dir / "c") << "diff";
  EXPECT_EQ(HashFile(dir / "a"), HashFile(dir / "b"));
  EXPECT_NE(HashFile(dir / "a"), HashFile(dir / "c"));
  EXPECT_EQ(HashFile(dir / "a"), HashBytes("same"));
  EXPECT_EQ(HashFile(dir / "a").rfind("xxh3:", 0), 0u);
  EXPECT_THROW(HashFile(dir / "absent"), Error);
}

}  // namespace
}  // namespace vbl
