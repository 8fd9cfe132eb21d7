// Linked into every executable (cmake/VblHelpers.cmake) and compiled for the x86-64 baseline
// whatever VBL_X86_LEVEL is: on a CPU below the level the rest was compiled for, the program
// stops with one line naming what is missing, before any code of that level can run (a
// constructor of the highest priority runs before every other static initialiser here).
#include <unistd.h>

#include <cstdio>

#if defined(VBL_CPU_LEVEL)
namespace {

[[gnu::constructor(101)]] void RefuseAnOlderCpu() {
  __builtin_cpu_init();
  if (!__builtin_cpu_supports(VBL_CPU_LEVEL)) {
    std::fputs("vbl: this build needs an " VBL_CPU_LEVEL " CPU, and this one is older; rebuild with "
               "cmake -DVBL_X86_LEVEL=x86-64\n",
               stderr);
    _exit(1);
  }
}

}  // namespace
#endif
