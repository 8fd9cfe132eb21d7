// Where the vbl executables are: all in one folder (build/bin, or the install prefix's bin), found
// from the running executable's own path, so `vbl <stage>` works wherever the toolkit sits.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace vbl {

struct StageInfo {
  std::string name;     // "capture": the executable is vbl-capture
  std::string summary;  // one line for `vbl help`
};

// The stages in pipeline order.
const std::vector<StageInfo>& KnownStages();

// Remembers argv[0] as a fallback where /proc/self/exe is unavailable.
void SetSelfPath(const char* argv0);
// The folder holding the running executable.
std::filesystem::path ToolFolder();
// vbl-<stage> beside the running executable, if it exists and is executable.
std::optional<std::filesystem::path> StageExecutable(const std::string& stage);

// A program on PATH (sbatch, blender, ...), if there is one.
std::optional<std::filesystem::path> FindOnPath(const std::string& name);

// Runs a program with arguments, waits, returns its exit code (128 + signal if killed).
// With `discard_stdout` its standard output goes to /dev/null (sbatch --parsable's job id).
int RunProcess(const std::filesystem::path& program, const std::vector<std::string>& args,
               bool discard_stdout = false);

}  // namespace vbl
