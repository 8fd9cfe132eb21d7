// What every vbl executable shares on its command line (CLI11):
//   --help (with examples), --version, --threads N, --log-level LEVEL,
//   --ocio-config FILE, --working-space NAME, --display NAME, --view NAME
// and the optional groups a stage adds: frames/missing for inputs, compression/force for outputs.
// RunTool wraps main: parse, apply the common options, run, and turn every failure into one line
// "tool: message" on stderr and a non-zero exit (1 for failures, 2 for bad command lines).
#pragma once

#include <CLI/CLI.hpp>

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <OpenEXR/ImfCompression.h>

#include "core/exr_write.h"
#include "core/sequence.h"

namespace vbl {

struct CommonOptions {
  int threads = 0;  // 0: every core
  std::string log_level = "info";
  // Colour (core/color_space.h): the OCIO config, working space, previews' display and view.
  // Given, they are also exported ($OCIO, $VBL_WORKING_SPACE, $VBL_DISPLAY, $VBL_VIEW) to the
  // stages a run starts; empty, those variables decide, else the config's defaults.
  std::string ocio_config, working_space, display, view;
};

// Input-frame options: --frames RANGE (default: the frames on disk), --missing error|skip|hold.
struct FrameOptions {
  std::string frames;
  std::string missing = "error";

  // The frames to process for `input`: the parsed --frames, or every frame on disk.
  std::vector<int> Resolve(const SequencePattern& input) const;
  MissingPolicy policy() const { return ParseMissingPolicy(missing); }
};

// Output options: --compression NAME, --pixel-type auto|half|float, --force.
struct OutputOptions {
  std::string compression;  // empty: the stage's default
  std::string pixel_type = "auto";
  bool force = false;

  ExrWriteOptions ExrOptions(Imf::Compression stage_default = kDefaultExrCompression) const;
};

// Sets up the app: description, the examples in the --help footer, --version, the common options.
void SetupTool(CLI::App& app, CommonOptions& common, const std::vector<std::string>& examples);
void AddFrameOptions(CLI::App& app, FrameOptions& options);
void AddOutputOptions(CLI::App& app, OutputOptions& options);

// Applies --threads to TBB and OpenEXR and --log-level to spdlog. Keep the returned handle alive
// for the run (it holds TBB's limit).
std::shared_ptr<void> ApplyCommonOptions(const CommonOptions& common);

// Parses argv, applies the common options and calls run(); returns the exit code.
int RunTool(CLI::App& app, const CommonOptions& common, int argc, char** argv,
            const std::function<int()>& run);

// The name the process was started as ("vbl-info"), for messages.
const std::string& ToolName();

}  // namespace vbl
