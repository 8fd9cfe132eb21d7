add_subdirectory(core)
add_subdirectory(e2e)
