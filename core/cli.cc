#include "core/cli.h"

#include <OpenEXR/ImfThreading.h>
#include <spdlog/spdlog.h>
#include <tbb/global_control.h>
#include <tbb/info.h>

#include <cstdio>
#include <cstdlib>
#include <iostream>

#include "core/color_space.h"
#include "core/error.h"
#include "core/log.h"
#include "core/version.h"

namespace vbl {
namespace {
std::string& ToolNameStorage() {
  static std::string name = "vbl";
  return name;
}
}  // namespace

const std::string& ToolName() { return ToolNameStorage(); }

std::vector<int> FrameOptions::Resolve(const SequencePattern& input) const {
  if (!frames.empty()) return ParseFrameRange(frames);
  if (!input.is_sequence()) return {0};
  std::vector<int> on_disk = input.FramesOnDisk();
  if (on_disk.empty()) Fail("{}: no frames of this sequence are on disk", input.text());
  return on_disk;
}

ExrWriteOptions OutputOptions::ExrOptions(Imf::Compression stage_default) const {
  ExrWriteOptions o;
  o.compression = compression.empty() ? stage_default : ParseCompression(compression);
  if (pixel_type == "auto") o.pixel_type = ExrPixelType::kAuto;
  else if (pixel_type == "half") o.pixel_type = ExrPixelType::kHalf;
  else if (pixel_type == "float") o.pixel_type = ExrPixelType::kFloat;
  else Fail("unknown --pixel-type '{}' (allowed: auto, half, float)", pixel_type);
  return o;
}

void SetupTool(CLI::App& app, CommonOptions& common, const std::vector<std::string>& examples) {
  std::string footer = "Examples:\n";
  for (const auto& e : examples) footer += "  " + e + "\n";
  footer += "\nvbl " + std::string(kVersion) + " — the video based lighting toolkit.";
  app.footer(footer);
  app.set_version_flag("--version", std::string(app.get_name()) + " (vbl) " + kVersion);
  app.fallthrough();  // subcommands accept the common options too
  app.add_option("--threads", common.threads, "worker threads (0 = every core)")
      ->check(CLI::Range(0, 1024))
      ->capture_default_str();
  app.add_option("--log-level", common.log_level, "trace|debug|info|warn|error|off")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}))
      ->capture_default_str();
  app.add_option("--ocio-config", common.ocio_config,
                 "OpenColorIO config (default: $OCIO, else vbl's own: linear Rec.709, ACEScg, ACES2065-1, camera log spaces)");
  app.add_option("--working-space", common.working_space,
                 "the colour space maps and renders are in (default: the config's scene_linear role; vbl's: lin_rec709)");
  app.add_option("--display", common.display, "previews' OCIO display (default: the config's first; vbl's: sRGB)");
  app.add_option("--view", common.view, "previews' OCIO view (default: the display's first; vbl's: Standard, also ACES)");
}

void AddFrameOptions(CLI::App& app, FrameOptions& options) {
  app.add_option("--frames", options.frames,
                 "frames to process: 1-100, 1-100x2, 3,5,10-20 (default: all on disk)");
  app.add_option("--missing", options.missing, "a missing input frame is an error, or skip|hold")
      ->check(CLI::IsMember({"error", "skip", "hold"}))
      ->capture_default_str();
}

void AddOutputOptions(CLI::App& app, OutputOptions& options) {
  std::vector<std::string> names = CompressionNames();
  app.add_option("--compression", options.compression,
                 "EXR compression: none|rle|zips|zip|piz|pxr24|b44|b44a|dwaa|dwab "
                 "(default: the stage's measured choice)")
      ->check(CLI::IsMember(names));
  app.add_option("--pixel-type", options.pixel_type,
                 "auto (HALF, FLOAT where values exceed 65504), half or float")
      ->check(CLI::IsMember({"auto", "half", "float"}))
      ->capture_default_str();
  app.add_flag("--force", options.force, "redo frames that are already up to date");
}

std::shared_ptr<void> ApplyCommonOptions(const CommonOptions& common) {
  SetLogLevel(common.log_level);
  // Colour settings: the options, else the variables a parent run exported.
  auto pick = [](const std::string& option, const char* variable) {
    if (!option.empty()) {
      ::setenv(variable, option.c_str(), 1);
      return option;
    }
    const char* v = std::getenv(variable);
    return std::string(v ? v : "");
  };
  ColorSettings color;
  color.config = pick(common.ocio_config, "OCIO");
  color.working = pick(common.working_space, "VBL_WORKING_SPACE");
  color.display = pick(common.display, "VBL_DISPLAY");
  color.view = pick(common.view, "VBL_VIEW");
  SetColorSettings(color);
  const int threads = common.threads > 0 ? common.threads : tbb::info::default_concurrency();
  Imf::setGlobalThreadCount(threads);
  return std::make_shared<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                               std::size_t(threads));
}

int RunTool(CLI::App& app, const CommonOptions& common, int argc, char** argv,
            const std::function<int()>& run) {
  ToolNameStorage() = app.get_name();
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "%s: %s (see --help)\n", ToolName().c_str(), e.what());
    return 2;
  }
  try {
    auto threads = ApplyCommonOptions(common);
    return run();
  } catch (const Error& e) {
    std::fprintf(stderr, "%s: %s\n", ToolName().c_str(), e.what());
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "%s: out of memory\n", ToolName().c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: internal error: %s\n", ToolName().c_str(), e.what());
  }
  return 1;
}

}  // namespace vbl
