// "Skip what a scene doesn't need": a stage skips an output frame whose recorded vbl:params and
// vbl:inputs equal what it would write now. --force redoes it. A frame that is missing, cannot
// be read (a truncated file from an older crash) or differs in either attribute is redone.
#pragma once

#include <nlohmann/json.hpp>

#include <string>

namespace vbl {

enum class OutputState { kMissing, kUpToDate, kStale, kUnreadable };
const char* OutputStateName(OutputState state);

// Reads only the header of `path`.
OutputState CheckOutput(const std::string& path, const nlohmann::json& params,
                        const nlohmann::json& inputs);

// True when the frame must be (re)written: force, or CheckOutput says anything but kUpToDate.
bool NeedsWrite(const std::string& path, const nlohmann::json& params, const nlohmann::json& inputs,
                bool force);

// {path: HashFile(path)} for the given inputs; the paths are recorded as given.
nlohmann::json HashInputs(const std::vector<std::string>& paths);

}  // namespace vbl
