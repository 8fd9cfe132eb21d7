#include "core/sequence.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <filesystem>
#include <set>

#include "core/error.h"

namespace fs = std::filesystem;

namespace vbl {
namespace {

// More frames than any shot; stops "1-999999999" from allocating gigabytes.
constexpr long long kMaxFramesInRange = 10'000'000;

bool AllDigits(std::string_view s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

}  // namespace

SequencePattern SequencePattern::Parse(const std::string& text) {
  if (text.empty()) Fail("empty file pattern");
  SequencePattern p;
  p.text_ = text;
  const fs::path path(text);
  p.folder_ = path.parent_path().string();
  const std::string name = path.filename().string();
  if (name.empty()) Fail("{}: the pattern names a folder, not files", text);
  if (p.folder_.find_first_of("#@") != std::string::npos ||
      p.folder_.find('%') != std::string::npos) {
    Fail("{}: frame placeholders are allowed in the file name only", text);
  }
  std::size_t start = std::string::npos, end = 0;
  int groups = 0;
  for (std::size_t i = 0; i < name.size();) {
    const char c = name[i];
    if (c == '#' || c == '@') {
      std::size_t j = i;
      while (j < name.size() && name[j] == c) ++j;
      if (groups++ == 0) {
        start = i;
        end = j;
        p.padding_ = int(j - i);
      }
      i = j;
    } else if (c == '%') {
      std::size_t j = i + 1;
      while (j < name.size() && std::isdigit(static_cast<unsigned char>(name[j]))) ++j;
      if (j >= name.size() || name[j] != 'd') {
        Fail("{}: malformed printf placeholder (expected %d or %0Nd)", text);
      }
      const std::string_view digits(name.data() + i + 1, j - i - 1);
      if (!digits.empty() && digits[0] != '0') {
        Fail("{}: printf placeholder must be %d or %0Nd (zero padded)", text);
      }
      int pad = 0;
      if (digits.size() > 1) std::from_chars(digits.data() + 1, digits.data() + digits.size(), pad);
      if (pad > 9) Fail("{}: padding {} is more than 9 digits", text, pad);
      if (groups++ == 0) {
        start = i;
        end = j + 1;
        p.padding_ = pad;
      }
      i = j + 1;
    } else {
      ++i;
    }
  }
  if (groups > 1) Fail("{}: more than one frame placeholder in the file name", text);
  if (groups == 1) {
    if (p.padding_ > 9) Fail("{}: padding {} is more than 9 digits", text, p.padding_);
    p.has_placeholder_ = true;
    p.prefix_ = name.substr(0, start);
    p.suffix_ = name.substr(end);
  } else {
    p.prefix_ = name;
  }
  return p;
}

std::string SequencePattern::PathFor(int frame) const {
  if (!has_placeholder_) return text_;
  if (frame < 0) Fail("{}: negative frame number {}", text_, frame);
  const std::string name = prefix_ + fmt::format("{:0{}d}", frame, padding_) + suffix_;
  return folder_.empty() ? name : (fs::path(folder_) / name).string();
}

std::optional<int> SequencePattern::FrameOf(const std::string& path) const {
  if (!has_placeholder_) return std::nullopt;
  const std::string name = fs::path(path).filename().string();
  if (name.size() <= prefix_.size() + suffix_.size()) return std::nullopt;
  if (name.compare(0, prefix_.size(), prefix_) != 0) return std::nullopt;
  if (name.compare(name.size() - suffix_.size(), suffix_.size(), suffix_) != 0) return std::nullopt;
  const std::string_view digits(name.data() + prefix_.size(),
                                name.size() - prefix_.size() - suffix_.size());
  if (!AllDigits(digits) || digits.size() > 9) return std::nullopt;
  // Exactly the padding, or wider without a leading zero: one spelling per frame.
  if (int(digits.size()) < padding_) return std::nullopt;
  if (int(digits.size()) > std::max(padding_, 1) && digits[0] == '0') return std::nullopt;
  int frame = 0;
  std::from_chars(digits.data(), digits.data() + digits.size(), frame);
  return frame;
}

std::vector<int> SequencePattern::FramesOnDisk() const {
  std::vector<int> frames;
  if (!has_placeholder_) return frames;
  const fs::path folder = folder_.empty() ? fs::path(".") : fs::path(folder_);
  std::error_code ec;
  for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
    if (!it->is_regular_file(ec)) continue;
    if (auto f = FrameOf(it->path().filename().string())) frames.push_back(*f);
  }
  std::sort(frames.begin(), frames.end());
  return frames;
}

SequencePattern SequencePattern::InFolder(const std::string& folder) const {
  return Parse((fs::path(folder) / fs::path(text_).filename()).string());
}

std::vector<int> ParseFrameRange(std::string_view text) {
  std::set<int> frames;
  std::size_t pos = 0;
  auto fail = [&](const char* what) -> void {
    Fail("bad frame range '{}': {} at character {}", text, what, pos + 1);
  };
  auto skip_spaces = [&] {
    while (pos < text.size() && text[pos] == ' ') ++pos;
  };
  auto number = [&](const char* what) -> long long {
    skip_spaces();
    if (pos < text.size() && text[pos] == '-') fail("negative frame numbers are not supported");
    long long value = 0;
    const auto [ptr, ec] = std::from_chars(text.data() + pos, text.data() + text.size(), value);
    if (ec != std::errc() || ptr == text.data() + pos) fail(what);
    if (value > 999'999'999) fail("frame number too large");
    pos = std::size_t(ptr - text.data());
    skip_spaces();
    return value;
  };
  if (text.find_first_not_of(' ') == std::string_view::npos) fail("empty range");
  while (true) {
    const long long first = number("expected a frame number");
    long long last = first, step = 1;
    if (pos < text.size() && text[pos] == '-') {
      ++pos;
      last = number("expected a frame number after '-'");
      if (pos < text.size() && text[pos] == 'x') {
        ++pos;
        step = number("expected a step after 'x'");
        if (step < 1) fail("the step must be at least 1");
      }
      if (last < first) fail("the range ends before it starts");
    }
    if ((last - first) / step + 1 + (long long)frames.size() > kMaxFramesInRange) {
      fail("more than 10,000,000 frames");
    }
    for (long long f = first; f <= last; f += step) frames.insert(int(f));
    if (pos == text.size()) break;
    if (text[pos] != ',') fail("expected ',' or the end");
    ++pos;
  }
  return {frames.begin(), frames.end()};
}

std::string FormatFrameRange(const std::vector<int>& frames) {
  std::string out;
  std::size_t i = 0;
  while (i < frames.size()) {
    std::size_t j = i;
    // Longest run with one step.
    const int step = (i + 1 < frames.size()) ? frames[i + 1] - frames[i] : 1;
    while (j + 1 < frames.size() && frames[j + 1] - frames[j] == step) ++j;
    if (!out.empty()) out += ',';
    if (j == i || (j == i + 1 && step != 1)) {
      out += std::to_string(frames[i]);
      j = i;
    } else if (step == 1) {
      out += fmt::format("{}-{}", frames[i], frames[j]);
    } else {
      out += fmt::format("{}-{}x{}", frames[i], frames[j], step);
    }
    i = j + 1;
  }
  return out;
}

MissingPolicy ParseMissingPolicy(std::string_view text) {
  if (text == "error") return MissingPolicy::kError;
  if (text == "skip") return MissingPolicy::kSkip;
  if (text == "hold") return MissingPolicy::kHold;
  Fail("unknown --missing policy '{}' (allowed: error, skip, hold)", text);
}

FramePlan PlanFrames(const SequencePattern& input, const std::vector<int>& frames,
                     MissingPolicy policy) {
  FramePlan plan;
  std::vector<int> present;
  for (int f : frames) {
    const std::string path = input.PathFor(f);
    std::error_code ec;
    if (fs::is_regular_file(path, ec)) {
      present.push_back(f);
      continue;
    }
    if (policy == MissingPolicy::kError) {
      Fail("{}: frame {} is missing ({}); use --missing skip or --missing hold to go on",
           input.text(), f, path);
    }
    plan.missing.push_back(f);
  }
  if (present.empty() && !frames.empty()) {
    Fail("{}: none of the frames {} is on disk", input.text(), FormatFrameRange(frames));
  }
  for (int f : frames) {
    const bool here = std::binary_search(present.begin(), present.end(), f);
    if (here) {
      plan.frames.push_back({f, f, input.PathFor(f), false});
    } else if (policy == MissingPolicy::kHold) {
      auto it = std::lower_bound(present.begin(), present.end(), f);
      const int source = (it == present.begin()) ? *it : *std::prev(it);
      plan.frames.push_back({f, source, input.PathFor(source), true});
    }
  }
  return plan;
}

}  // namespace vbl
