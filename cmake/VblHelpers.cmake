include_guard(GLOBAL)
# vbl_add_library(NAME SOURCES... [DEPS targets...]): a stage library rooted at the repository,
# so that includes read "core/sequence.h".
function(vbl_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_library(${name} STATIC ${ARG_SOURCES})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PUBLIC ${ARG_DEPS})
  set_target_properties(${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
endfunction()

# vbl_add_tool(NAME SOURCES... DEPS ...): a thin executable.
function(vbl_add_tool name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} vbl_cpu_check)
endfunction()

# vbl_add_test(NAME SOURCES... DEPS ...): one GoogleTest binary, each case its own CTest test.
function(vbl_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} vbl_cpu_check GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    VBL_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data"
    VBL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    VBL_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  include(GoogleTest)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)
endfunction()
