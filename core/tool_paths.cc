#include "core/tool_paths.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include "core/error.h"

extern char** environ;

namespace fs = std::filesystem;

namespace vbl {
namespace {
std::string& SelfPathStorage() {
  static std::string path;
  return path;
}
}  // namespace

const std::vector<StageInfo>& KnownStages() {
  static const std::vector<StageInfo> stages = {
      {"fixture", "generate a synthetic shot with known answers"},
      {"capture", "record camera streams and merge them to HDR"},
      {"calibrate", "sensor noise, registration, mirror ball, colour to the plate"},
      {"preprocess", "stabilise, mirror ball to lat-long, blur the hidden region, colour"},
      {"render", "render CG objects lit by the maps, composited into the plate"},
  };
  return stages;
}

void SetSelfPath(const char* argv0) { SelfPathStorage() = argv0 ? argv0 : ""; }

fs::path ToolFolder() {
  std::error_code ec;
  fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (ec || self.empty()) self = fs::absolute(SelfPathStorage(), ec);
  return self.parent_path();
}

std::optional<fs::path> StageExecutable(const std::string& stage) {
  if (stage.empty() || stage.find('/') != std::string::npos) return std::nullopt;
  const fs::path exe = ToolFolder() / ("vbl-" + stage);
  if (access(exe.c_str(), X_OK) == 0) return exe;
  return std::nullopt;
}

std::optional<fs::path> FindOnPath(const std::string& name) {
  const char* path = std::getenv("PATH");
  std::string dirs = path ? path : "/usr/bin:/bin";
  for (std::size_t start = 0; start <= dirs.size();) {
    const std::size_t end = std::min(dirs.find(':', start), dirs.size());
    const fs::path candidate = fs::path(dirs.substr(start, end - start)) / name;
    if (end > start && access(candidate.c_str(), X_OK) == 0) return candidate;
    start = end + 1;
  }
  return std::nullopt;
}

int RunProcess(const fs::path& program, const std::vector<std::string>& args, bool discard_stdout) {
  std::vector<std::string> storage;
  storage.push_back(program.string());
  storage.insert(storage.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& s : storage) argv.push_back(s.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  if (discard_stdout) posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  const int spawned = posix_spawn(&pid, program.c_str(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (spawned != 0) Fail("{}: cannot start", program.string());
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) Fail("{}: wait failed", program.string());
  }
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return 1;
}

}  // namespace vbl
