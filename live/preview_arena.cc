#include "live/preview_arena.h"

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

#include <atomic>
#include <cerrno>
#include <cstring>

namespace vbl::live {

void LowerThisThread(int nice) {
  const auto tid = static_cast<id_t>(syscall(SYS_gettid));
  if (setpriority(PRIO_PROCESS, tid, nice) != 0) {
    static std::atomic<bool> warned{false};
    if (!warned.exchange(true)) spdlog::warn("cannot lower the preview's priority: {}", std::strerror(errno));
  }
}

void RestoreThisThread() { setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), 0); }

PreviewArena::PreviewArena(int threads, int nice) : arena_(std::max(1, threads), 1), lowering_(arena_, nice) {
  arena_.initialize();
  if (nice > 0) LowerThisThread(nice);
}

PreviewArena::~PreviewArena() { lowering_.observe(false); }

}  // namespace vbl::live
