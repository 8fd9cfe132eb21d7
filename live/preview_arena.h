// Where vbl live's preview work runs: threads that yield to the recorder's. The preview's two
// stage threads and the TBB workers that help them are lowered to nice 10, so on a machine
// the cameras and the writers already fill (2 cores, four 1024² sensors at 30 frames/s:
// bench/live's record-only rows) the acquisition and the writers run first and the preview
// takes what is left, dropping frames as it must. Each stage's parallel work is bounded to
// its share of the cores (on 2 cores, one thread each: no TBB worker is lowered while it holds
// work the recorder's writers wait for), so the two stages run side by side.
#pragma once

#include <algorithm>
#include <utility>

#include <tbb/task_arena.h>
#include <tbb/task_scheduler_observer.h>

namespace vbl::live {

// Lowers the calling thread's scheduling priority to `nice` (Linux: a thread's own nice value).
void LowerThisThread(int nice);
// Back to nice 0, where permitted (silently not, otherwise).
void RestoreThisThread();

class PreviewArena {
 public:
  // `threads`: the most threads the stage's parallel loops use (the calling one included);
  // `nice`: their priority (0: the recorder's own; 10, vbl live's default: a tenth of its share
  // of a busy core). The calling thread is lowered too.
  PreviewArena(int threads, int nice);
  ~PreviewArena();
  // Runs f in the arena, on the calling (lowered) thread and the arena's (lowered) workers.
  template <class F>
  auto Run(F&& f) -> decltype(f()) {
    return arena_.execute(std::forward<F>(f));
  }

 private:
  class Lowering : public tbb::task_scheduler_observer {
   public:
    Lowering(tbb::task_arena& arena, int nice) : tbb::task_scheduler_observer(arena), nice_(nice) { observe(true); }
    void on_scheduler_entry(bool worker) override {
      if (worker && nice_ > 0) LowerThisThread(nice_);
    }
    // A worker leaving goes back to the recorder's priority where it may (raising a priority
    // needs CAP_SYS_NICE; without it the worker stays lowered).
    void on_scheduler_exit(bool worker) override {
      if (worker && nice_ > 0) RestoreThisThread();
    }

   private:
    int nice_;
  };
  tbb::task_arena arena_;
  Lowering lowering_;
};

}  // namespace vbl::live
