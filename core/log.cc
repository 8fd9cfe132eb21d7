#include "core/log.h"

#include <spdlog/sinks/stdout_color_sinks.h>

#include "core/error.h"

namespace vbl {

void SetLogLevel(const std::string& level) {
  static const bool configured = [] {
    auto logger = spdlog::stderr_color_mt("vbl");
    logger->set_pattern("%^%l%$: %v");
    spdlog::set_default_logger(logger);
    return true;
  }();
  (void)configured;
  const auto parsed = spdlog::level::from_str(level);
  if (parsed == spdlog::level::off && level != "off") {
    Fail("unknown log level '{}' (allowed: trace, debug, info, warn, error, off)", level);
  }
  spdlog::set_level(parsed);
}

}  // namespace vbl
