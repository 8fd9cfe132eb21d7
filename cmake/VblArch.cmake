include_guard(GLOBAL)
# The x86-64 microarchitecture level everything is compiled for (-march). x86-64-v3 (AVX2, FMA,
# BMI2: every x86 server CPU since 2013-2015) made the renderer 2-4% faster than the
# architecture's 2003 baseline (README, render benchmark); the remap and the merge also carry
# AVX2/AVX-512 clones chosen at load time. The default is x86-64-v3 where the build machine
# runs it (the tests run here), else the baseline. Every executable refuses, in one line, to run
# on a CPU below its level (core/cpu_level_check.cc) instead of dying of an illegal instruction.
set(VBL_X86_LEVEL "" CACHE STRING
    "x86-64 level to compile for: x86-64, x86-64-v2, x86-64-v3 or x86-64-v4 (empty: x86-64-v3 where this machine runs it)")
set(VBL_ARCH_LEVEL "")
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  set(VBL_ARCH_LEVEL "${VBL_X86_LEVEL}")
  if(VBL_ARCH_LEVEL STREQUAL "")
    try_run(vbl_level_runs vbl_level_compiles ${CMAKE_BINARY_DIR}/vbl_x86_level_probe
            ${CMAKE_CURRENT_LIST_DIR}/x86_level_probe.cc
            COMPILE_DEFINITIONS "-DVBL_PROBE_LEVEL=\"x86-64-v3\"")
    if(vbl_level_compiles AND vbl_level_runs EQUAL 0)
      set(VBL_ARCH_LEVEL x86-64-v3)
    else()
      set(VBL_ARCH_LEVEL x86-64)
      message(STATUS "vbl: this machine does not run x86-64-v3 code; compiling for the x86-64 baseline")
    endif()
  endif()
  if(NOT VBL_ARCH_LEVEL MATCHES "^x86-64(-v[234])?$")
    message(FATAL_ERROR "VBL_X86_LEVEL '${VBL_X86_LEVEL}': must be x86-64, x86-64-v2, x86-64-v3 or x86-64-v4")
  endif()
  message(STATUS "vbl: compiling for ${VBL_ARCH_LEVEL}")
  add_compile_options(-march=${VBL_ARCH_LEVEL})
  # Below v3 GCC notes every inline function that takes or returns a 32-byte vector (the Sobol
  # points' eight lanes) "changes the ABI" against AVX code (-Wpsabi): that only matters between
  # objects built with different flags, and every object of a build gets this one -march.
  if(NOT VBL_ARCH_LEVEL MATCHES "v[34]$")
    add_compile_options(-Wno-psabi)
  endif()
endif()
