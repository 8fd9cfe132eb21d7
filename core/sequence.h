// Frame sequences, as the VFX tools spell them:
//   name.####.exr   each '#' is one digit of padding (Nuke's convention; PIPELINE.md)
//   name.@@@@.exr   each '@' is one digit too (oiiotool)
//   name.%04d.exr   printf style; %d means no padding
// A frame wider than the padding is printed in full (frame 12345 of #### -> 12345). A path
// without a placeholder is a single file. The placeholder must be in the file name, once.
//
// Frame ranges: "7", "1-100", "1-100x2" (every 2nd), "3,5,10-20", combined freely; the result
// is sorted and without repeats. Frame numbers are kept from input to output.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace vbl {

class SequencePattern {
 public:
  SequencePattern() = default;
  // Throws vbl::Error naming the pattern for malformed placeholders.
  static SequencePattern Parse(const std::string& text);

  bool is_sequence() const { return has_placeholder_; }
  const std::string& text() const { return text_; }
  int padding() const { return padding_; }

  // The path of `frame` (>= 0). For a single file, the file itself.
  std::string PathFor(int frame) const;
  // The frame number if `path` (a full path or just the file name) belongs to this sequence.
  std::optional<int> FrameOf(const std::string& path) const;
  // Frames present on disk, ascending.
  std::vector<int> FramesOnDisk() const;
  // The same sequence in `folder` (keeps the file name pattern): used to map inputs to outputs.
  SequencePattern InFolder(const std::string& folder) const;

 private:
  std::string text_;
  std::string folder_;  // may be empty
  std::string prefix_;  // file name before the placeholder
  std::string suffix_;  // file name after it
  int padding_ = 0;
  bool has_placeholder_ = false;
};

// Parses a frame range; throws vbl::Error naming the text and the position at fault.
std::vector<int> ParseFrameRange(std::string_view text);
// "1-5,7,9-13x2" for a sorted list: the inverse of ParseFrameRange, for messages and logs.
std::string FormatFrameRange(const std::vector<int>& frames);

// What to do when an input frame is not on disk (--missing).
enum class MissingPolicy { kError, kSkip, kHold };
MissingPolicy ParseMissingPolicy(std::string_view text);

struct FrameSource {
  int frame = 0;         // the output frame number
  int source_frame = 0;  // the input frame read for it (differs when held)
  std::string path;      // the input file
  bool held = false;     // source_frame != frame because the input was missing
};

struct FramePlan {
  std::vector<FrameSource> frames;
  std::vector<int> missing;  // frames not on disk (skipped or held)
};

// Resolves `frames` of `input` against the disk with `policy`. kError throws naming the first
// missing frame and its path; kHold uses the nearest earlier frame (or the nearest later one at
// the start); kSkip leaves the frame out.
FramePlan PlanFrames(const SequencePattern& input, const std::vector<int>& frames,
                     MissingPolicy policy);

}  // namespace vbl
