// Logging: spdlog to stderr, one format for every tool ("[vbl-capture] warning: ...").
#pragma once

#include <spdlog/spdlog.h>

#include <string>

namespace vbl {

// "trace|debug|info|warn|error|off"; anything else throws vbl::Error.
void SetLogLevel(const std::string& level);

}  // namespace vbl
