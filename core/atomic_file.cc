#include "core/atomic_file.h"

#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>

#include "core/error.h"

namespace fs = std::filesystem;

namespace vbl {
namespace {
constexpr const char* kTmpTag = ".vbl-tmp-";
}

fs::path TemporaryPathFor(const fs::path& target) {
  // Keep the extension last so that libraries that pick a format by extension still work.
  // (appended, not "." + ...: GCC 12 warns falsely of overlapping copies there, bug 105329)
  std::string tmp = ".";
  tmp.append(target.stem().string()).append(kTmpTag).append(std::to_string(getpid())).append(target.extension().string());
  return target.parent_path() / tmp;
}

void WriteAtomically(const fs::path& target,
                     const std::function<void(const std::string&)>& write) {
  if (target.has_parent_path()) {
    std::error_code ec;
    fs::create_directories(target.parent_path(), ec);
    if (ec) Fail("{}: cannot create folder: {}", target.parent_path().string(), ec.message());
  }
  const fs::path tmp = TemporaryPathFor(target);
  try {
    write(tmp.string());
  } catch (...) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw;
  }
  if (std::rename(tmp.c_str(), target.c_str()) != 0) {
    const int err = errno;
    std::error_code ignored;
    fs::remove(tmp, ignored);
    Fail("{}: cannot rename the finished file into place: {}", target.string(), std::strerror(err));
  }
}

void WriteTextAtomically(const fs::path& target, const std::string& text) {
  WriteAtomically(target, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    out << text;
    out.close();
    if (!out) Fail("{}: cannot write", target.string());
  });
}

namespace {

// Whether a writer process still runs: a zombie (killed, not yet reaped — common in containers
// whose init does not reap) has written its last byte.
bool ProcessAlive(pid_t pid) {
  if (kill(pid, 0) != 0 && errno != EPERM) return false;
  std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
  std::string line;
  if (!std::getline(stat, line)) return true;  // no /proc: trust kill()
  const auto close = line.rfind(')');
  if (close == std::string::npos || close + 2 >= line.size()) return true;
  const char state = line[close + 2];
  return state != 'Z' && state != 'X';
}

}  // namespace

int RemoveStaleTemporaries(const fs::path& folder) {
  int removed = 0;
  std::error_code ec;
  for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    const auto tag = name.find(kTmpTag);
    if (name.empty() || name[0] != '.' || tag == std::string::npos) continue;
    const pid_t pid = pid_t(std::atoi(name.c_str() + tag + std::strlen(kTmpTag)));
    if (pid <= 0 || pid == getpid()) continue;
    if (ProcessAlive(pid)) continue;  // that writer is still at work
    std::error_code ignored;
    if (fs::remove(it->path(), ignored)) ++removed;
  }
  return removed;
}

}  // namespace vbl
