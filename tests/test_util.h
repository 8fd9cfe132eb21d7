// Helpers shared by the test suites: scratch folders and the shared-data location.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <string>

#include "core/error.h"
#include "core/mat3.h"

namespace vbl::test {

// The largest difference between two matrices' entries.
inline double MaxAbsDiff(const Mat3& a, const Mat3& b) {
  double d = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) d = std::max(d, std::fabs(a.m[i][j] - b.m[i][j]));
  return d;
}

// A fresh folder for one test, removed at the end of it.
class ScratchDir {
 public:
  // Named after the running test; `name` for suite-wide folders (no test is running then).
  explicit ScratchDir(const std::string& name = "") {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    const std::string label = !name.empty() ? name
                              : info ? std::string(info->test_suite_name()) + "-" + info->name()
                                     : std::string("suite");
    path_ = std::filesystem::temp_directory_path() /
            ("vbl-test-" + label + "-" + std::to_string(::getpid()));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  std::string operator/(const std::string& name) const { return (path_ / name).string(); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

// The message of the vbl::Error that fn throws, or "" when it throws none.
inline std::string ErrorOf(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const vbl::Error& e) {
    return e.what();
  }
  return "";
}

// ../shared/data beside the checkout, or "" when it is absent: tests then skip on a developer's
// machine and fail under CI (CI set), where a missing shared/ must not pass unnoticed.
inline std::string SharedData(const std::string& relative) {
  const std::filesystem::path p = std::filesystem::path(VBL_SHARED_DATA) / relative;
  return std::filesystem::exists(p) ? p.string() : std::string();
}

inline bool UnderCi() {
  const char* ci = std::getenv("CI");
  return ci && *ci && std::string(ci) != "false" && std::string(ci) != "0";
}

#define VBL_REQUIRE_SHARED(var, relative)                                                         \
  const std::string var = ::vbl::test::SharedData(relative);                                      \
  if (var.empty() && ::vbl::test::UnderCi()) FAIL() << "../shared/data/" << relative << " is absent under CI"; \
  if (var.empty()) GTEST_SKIP() << "../shared/data/" << relative << " is absent; skipped"

}  // namespace vbl::test
