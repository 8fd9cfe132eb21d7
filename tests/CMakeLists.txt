add_subdirectory(core)
add_subdirectory(fixtures)
add_subdirectory(preprocess)
add_subdirectory(e2e)
