// Every file in ../shared/data: the good ones read with the expected size and channels, the
// damaged ones rejected with a clear error — never a crash, a hang or unbounded memory. Each
// damaged file is read in a child process under a time and memory limit, so a crash is seen as
// a failure of this test rather than of the test binary.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <thread>

#include "core/error.h"
#include "core/exr_read.h"
#include "core/image_io.h"
#include "core/info.h"
#include "tests/test_util.h"

namespace vbl {
namespace {

struct GoodFile {
  const char* path;
  int width, height, channels;
};

class SharedGoodFile : public ::testing::TestWithParam<GoodFile> {};

TEST_P(SharedGoodFile, ReadsWithExpectedShape) {
  const GoodFile f = GetParam();
  VBL_REQUIRE_SHARED(path, f.path);
  const LoadedImage img = LoadImage(path);
  EXPECT_EQ(img.pixels.width(), f.width);
  EXPECT_EQ(img.pixels.height(), f.height);
  EXPECT_EQ(img.pixels.channels(), f.channels);
  // `vbl info` describes it without error.
  InfoOptions o;
  o.target = path;
  std::FILE* sink = std::fopen("/dev/null", "w");
  EXPECT_EQ(PrintInfo(o, sink), 0);
  std::fclose(sink);
}

INSTANTIATE_TEST_SUITE_P(
    Files, SharedGoodFile,
    ::testing::Values(GoodFile{"openexr/Beachball_multipart.0001.exr", 877, 876, 4},
                      GoodFile{"openexr/DisplayWindow_t07.exr", 400, 300, 3},
                      GoodFile{"openexr/DisplayWindow_t08.exr", 400, 300, 3},
                      GoodFile{"openexr/LuminanceChroma_Garden.exr", 874, 493, 1},
                      GoodFile{"openexr/MultiResolution_OrientationLatLong.exr", 1024, 512, 4},
                      GoodFile{"openexr/ScanLines_Carrots.exr", 600, 400, 4},
                      GoodFile{"openexr/TestImages_AllHalfValues.exr", 256, 256, 3},
                      GoodFile{"openexr/TestImages_BrightRingsNanInf.exr", 800, 800, 3},
                      GoodFile{"openexr/TestImages_WideFloatRange.exr", 500, 500, 1},
                      GoodFile{"openexr/TestImages_stripes.exr", 100, 50, 4},
                      GoodFile{"envmaps/StageEnvLatLong.exr", 1000, 500, 3},
                      GoodFile{"envmaps/pedestrian_overpass_1k.hdr", 1024, 512, 3},
                      GoodFile{"envmaps/royal_esplanade_1k.hdr", 1024, 512, 3},
                      GoodFile{"envmaps/spot1Lux.hdr", 1024, 512, 3}),
    [](const ::testing::TestParamInfo<GoodFile>& info) {
      std::string name = std::filesystem::path(info.param.path).stem().string();
      for (char& c : name) {
        if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
      }
      return name;
    });

TEST(SharedData, EveryMultiPartPartReads) {
  VBL_REQUIRE_SHARED(path, "openexr/Beachball_multipart.0001.exr");
  const ExrFileInfo info = ReadExrInfo(path);
  ASSERT_EQ(info.parts.size(), 10u);
  for (const auto& p : info.parts) {
    ExrReadOptions o;
    o.part_index = p.index;
    const ExrImage img = ReadExr(path, o);
    EXPECT_EQ(img.pixels.width(), p.width()) << p.name;
  }
}

// Result of reading one file in a child: 0 clean vbl::Error, 3 read "successfully", 4 another
// exception type, 128+N killed by signal N, -1 timed out.
int ReadInChild(const std::string& path, std::string* message) {
  int pipefd[2];
  if (pipe(pipefd) != 0) return -2;
  const pid_t pid = fork();
  if (pid == 0) {
    close(pipefd[0]);
    rlimit mem{std::size_t(4) << 30, std::size_t(4) << 30};  // 4 GiB: "never without bound"
    setrlimit(RLIMIT_AS, &mem);
    int code = 3;
    std::string what;
    try {
      LoadImage(path);
      InfoOptions o;
      o.target = path;
      std::FILE* sink = std::fopen("/dev/null", "w");
      PrintInfo(o, sink);
    } catch (const Error& e) {
      code = 0;
      what = e.what();
    } catch (const std::exception& e) {
      code = 4;
      what = e.what();
    }
    (void)!write(pipefd[1], what.data(), what.size());
    _exit(code);
  }
  close(pipefd[1]);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  int status = 0;
  while (waitpid(pid, &status, WNOHANG) == 0) {
    if (std::chrono::steady_clock::now() > deadline) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      close(pipefd[0]);
      return -1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  char buf[4096];
  ssize_t n = 0;
  while ((n = read(pipefd[0], buf, sizeof buf)) > 0) message->append(buf, std::size_t(n));
  close(pipefd[0]);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return WEXITSTATUS(status);
}

TEST(SharedData, DamagedFilesAreRejectedCleanly) {
  VBL_REQUIRE_SHARED(folder, "openexr/damaged");
  int checked = 0;
  for (const auto& entry : std::filesystem::directory_iterator(folder)) {
    if (entry.path().extension() == ".rst") continue;  // the folder's README
    std::string message;
    const int code = ReadInChild(entry.path().string(), &message);
    SCOPED_TRACE(entry.path().filename().string());
    EXPECT_EQ(code, 0) << "expected a clean vbl::Error; got code " << code << ": " << message;
    // One clear line naming the file.
    EXPECT_NE(message.find(entry.path().filename().string()), std::string::npos) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    ++checked;
  }
  EXPECT_EQ(checked, 5);
}

}  // namespace
}  // namespace vbl
