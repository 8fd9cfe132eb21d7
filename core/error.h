// The one exception type for recoverable failures: bad input, missing files, bad options.
// Its message is a complete sentence for the user, naming the file, frame and field at fault;
// a tool's main prints it as "tool: message" and exits non-zero.
#pragma once

#include <fmt/format.h>

#include <stdexcept>
#include <string>

namespace vbl {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

// Throws vbl::Error with a fmt-formatted message.
template <class... Args>
[[noreturn]] void Fail(fmt::format_string<Args...> format, Args&&... args) {
  throw Error(fmt::format(format, std::forward<Args>(args)...));
}

}  // namespace vbl
