#include "core/up_to_date.h"

#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfMultiPartInputFile.h>

#include <spdlog/spdlog.h>

#include <filesystem>
#include <mutex>
#include <set>

#include "core/atomic_file.h"

#include "core/content_hash.h"
#include "core/exr_metadata.h"

namespace vbl {

const char* OutputStateName(OutputState state) {
  switch (state) {
    case OutputState::kMissing: return "missing";
    case OutputState::kUpToDate: return "up to date";
    case OutputState::kStale: return "stale";
    case OutputState::kUnreadable: return "unreadable";
  }
  return "?";
}

OutputState CheckOutput(const std::string& path, const nlohmann::json& params,
                        const nlohmann::json& inputs) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return OutputState::kMissing;
  try {
    Imf::MultiPartInputFile file(path.c_str());
    const Imf::Header& header = file.header(0);
    const auto recorded_params = FindStringAttribute(header, "vbl:params");
    const auto recorded_inputs = FindStringAttribute(header, "vbl:inputs");
    if (!recorded_params || !recorded_inputs) return OutputState::kStale;
    return (*recorded_params == params.dump() && *recorded_inputs == inputs.dump())
               ? OutputState::kUpToDate
               : OutputState::kStale;
  } catch (const std::exception&) {
    return OutputState::kUnreadable;
  }
}

namespace {

// The first time a run looks at an output folder it removes the temporaries that writers killed
// before their rename left there (a kill -9 leaves one per writer), so a resumed run ends clean.
void CleanFolderOnce(const std::filesystem::path& folder) {
  static std::mutex mutex;
  static std::set<std::string> cleaned;
  const std::lock_guard<std::mutex> lock(mutex);
  if (!cleaned.insert(folder.string()).second) return;
  if (const int n = RemoveStaleTemporaries(folder); n > 0) {
    spdlog::info("{}: removed {} temporary file(s) left by an interrupted run", folder.string(), n);
  }
}

}  // namespace

bool NeedsWrite(const std::string& path, const nlohmann::json& params, const nlohmann::json& inputs,
                bool force) {
  CleanFolderOnce(std::filesystem::path(path).parent_path().empty() ? std::filesystem::path(".")
                                                                    : std::filesystem::path(path).parent_path());
  return force || CheckOutput(path, params, inputs) != OutputState::kUpToDate;
}

nlohmann::json HashInputs(const std::vector<std::string>& paths) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& p : paths) j[p] = HashFile(p);
  return j;
}

}  // namespace vbl
