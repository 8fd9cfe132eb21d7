cmake_minimum_required(VERSION 3.25)
project(vbl VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "video based lighting: HDR light probe video to lit, composited renders")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# Every executable lands in one folder so that `vbl <stage>` finds `vbl-<stage>` beside itself.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

option(VBL_BUILD_TESTS "Build the GoogleTest suites" ON)
option(VBL_BUILD_BENCH "Build the benchmark programs in bench/" ON)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_SOURCE_DIR}/cmake)
include(VblDependencies)
include(VblHelpers)
include(VblArch)

add_compile_options(-Wall -Wextra -Wno-unused-parameter)

# The fuzz build (scripts/fuzz): core and the mesh and scene readers under ASan and UBSan, and
# the libFuzzer targets of fuzz/; nothing else.
option(VBL_FUZZ "Build only the libFuzzer targets (clang)" OFF)
if(VBL_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "VBL_FUZZ needs clang: cmake -DCMAKE_CXX_COMPILER=clang++ -DVBL_FUZZ=ON")
  endif()
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fsanitize=fuzzer-no-link -g -O1)
  add_link_options(-fsanitize=address,undefined)
  add_compile_options(-fno-math-errno)
  add_subdirectory(core)
  add_subdirectory(pipeline)
  add_subdirectory(fuzz)
  return()
endif()
# No code reads errno after a math call, so sqrt and its kin compile to one instruction instead
# of one plus a branch to libm for the errno of a negative argument (the results are the same).
add_compile_options(-fno-math-errno)

add_subdirectory(core)
add_subdirectory(capture)
add_subdirectory(calibrate)
add_subdirectory(preprocess)
add_subdirectory(render)
add_subdirectory(live)
add_subdirectory(fixtures)
add_subdirectory(pipeline)
if(VBL_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(VBL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
