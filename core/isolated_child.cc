#include "core/isolated_child.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <poll.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <new>

#include "core/error.h"

namespace vbl {
namespace {

// The child's message to the parent: a status word, then the payload's or the error's bytes.
constexpr std::uint32_t kOk = 0x4d455348, kFailed = 0x4641494c;  // "MESH", "FAIL"

bool WriteAll(int fd, const void* data, std::size_t n) {
  const char* p = static_cast<const char*>(data);
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return false;
    p += w;
    n -= std::size_t(w);
  }
  return true;
}

[[noreturn]] void RunChild(const std::function<std::string(std::string*)>& work, const std::string& what, int fd,
                           std::uint64_t memory_ceiling) {
  rlimit as{memory_ceiling, memory_ceiling};
  setrlimit(RLIMIT_AS, &as);
  // The default action for a crash: a handler inherited from the parent (libFuzzer's, a
  // sanitizer's) would report the child's crash as the parent's.
  for (const int sig : {SIGSEGV, SIGABRT, SIGBUS, SIGFPE, SIGILL}) ::signal(sig, SIG_DFL);
  // Assimp prints its assertion failures itself; the parent says what happened, in one line.
  if (const int null = ::open("/dev/null", O_WRONLY); null >= 0) ::dup2(null, STDERR_FILENO);
  std::string payload, why;
  try {
    why = work(&payload);
  } catch (const std::bad_alloc&) {
    why = fmt::format("the {} needs more than the {} MiB it may take", what, memory_ceiling >> 20);
  } catch (const std::exception& e) {
    why = fmt::format("the {} failed: {}", what, e.what());
  }
  const std::string& body = why.empty() ? payload : why;
  const std::uint64_t n = body.size();
  const bool ok = WriteAll(fd, why.empty() ? &kOk : &kFailed, 4) && WriteAll(fd, &n, 8) && WriteAll(fd, body.data(), n);
  ::_exit(ok ? 0 : 3);
}

// The parent's address space now (bytes), from /proc/self/statm.
std::uint64_t OwnAddressSpace() {
  std::ifstream statm("/proc/self/statm");
  std::uint64_t pages = 0;
  statm >> pages;
  return pages * std::uint64_t(::sysconf(_SC_PAGESIZE));
}

}  // namespace

std::string RunInChild(const std::string& path, const std::string& what, const ChildLimits& limits,
                       const std::function<std::string(std::string*)>& work) {
  std::error_code ec;
  const std::uint64_t file_size = std::filesystem::file_size(path, ec);
  if (ec) Fail("{}: no such file", path);
  std::uint64_t budget = limits.memory_bytes;
  if (budget == 0) budget = std::min<std::uint64_t>(std::max<std::uint64_t>(2ull << 30, 64 * file_size), 16ull << 30);
  const std::uint64_t ceiling = OwnAddressSpace() + budget;
  const double seconds = limits.seconds > 0 ? limits.seconds : 5.0 + 2.0 * double(file_size) / double(1 << 20);

  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) Fail("{}: cannot make a pipe for the {}: {}", path, what, std::strerror(errno));
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    Fail("{}: cannot start the {}: {}", path, what, std::strerror(errno));
  }
  if (pid == 0) {
    ::close(fds[0]);
    RunChild(work, what, fds[1], ceiling);
  }
  ::close(fds[1]);
  // Read until the child closes its end (or the time is up): a full pipe would block it.
  std::string bytes;
  char buf[1 << 16];
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  bool timed_out = false;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) {
      timed_out = true;
      break;
    }
    pollfd p{fds[0], POLLIN, 0};
    const int r = ::poll(&p, 1, int(std::min<std::int64_t>(left.count(), 1000)));
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) continue;
    const ssize_t n = ::read(fds[0], buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    bytes.append(buf, std::size_t(n));
  }
  ::close(fds[0]);
  if (timed_out) ::kill(pid, SIGKILL);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (timed_out) Fail("{}: the {} took more than {:.3g} s; stopped (a damaged file?)", path, what, seconds);
  if (WIFSIGNALED(status)) {
    Fail("{}: the {} crashed on this file ({}): it is damaged or of a kind it cannot read", path, what,
         ::strsignal(WTERMSIG(status)));
  }
  ByteReader in(bytes);
  std::uint32_t tag = 0;
  std::uint64_t n = 0;
  if (!in.Take(&tag)) Fail("{}: the {} ended without an answer (exit {})", path, what, WEXITSTATUS(status));
  if ((tag != kOk && tag != kFailed) || !in.Take(&n) || n != in.left()) Fail("{}: the {}'s answer is garbled", path, what);
  std::string body = bytes.substr(bytes.size() - n);
  if (tag == kFailed) Fail("{}: {}", path, body.empty() ? fmt::format("the {} failed", what) : body);
  return body;
}

}  // namespace vbl
