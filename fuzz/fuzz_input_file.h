// The fuzzers' bytes as a file: every reader here takes a path (as the stages do), so each input
// is written to one scratch file per process, in memory where /dev/shm exists.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

namespace vbl::fuzz {

inline std::string WriteInput(const std::uint8_t* data, std::size_t size, const std::string& extension) {
  static const std::string dir = std::filesystem::exists("/dev/shm") ? "/dev/shm" : std::filesystem::temp_directory_path().string();
  const std::string path = dir + "/vbl-fuzz-" + std::to_string(::getpid()) + extension;
  std::ofstream(path, std::ios::binary | std::ios::trunc).write(reinterpret_cast<const char*>(data), std::streamsize(size));
  return path;
}

}  // namespace vbl::fuzz
