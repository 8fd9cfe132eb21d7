#include "core/up_to_date.h"

#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfMultiPartInputFile.h>

#include <filesystem>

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

bool NeedsWrite(const std::string& path, const nlohmann::json& params, const nlohmann::json& inputs,
                bool force) {
  return force || CheckOutput(path, params, inputs) != OutputState::kUpToDate;
}

nlohmann::json HashInputs(const std::vector<std::string>& paths) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& p : paths) j[p] = HashFile(p);
  return j;
}

}  // namespace vbl
