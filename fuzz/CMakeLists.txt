# libFuzzer targets (clang only: cmake -DCMAKE_CXX_COMPILER=clang++ -DVBL_FUZZ=ON; scripts/fuzz
# builds and runs them). Everything here, vbl_core and vbl_pipeline included, is built with AddressSanitizer and
# UndefinedBehaviorSanitizer; the targets link libFuzzer's main.
add_library(vbl_fuzz_render STATIC ../render/asset_materials.cc ../render/mesh_import.cc ../render/scene.cc
            ../render/surface.cc ../render/texture.cc)
target_include_directories(vbl_fuzz_render PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(vbl_fuzz_render PUBLIC vbl_core PkgConfig::ASSIMP TBB::tbb)

foreach(target exr config mesh)
  add_executable(${target}_fuzz ${target}_fuzz.cc)
  target_link_libraries(${target}_fuzz PRIVATE vbl_fuzz_render vbl_pipeline vbl_core)
  target_link_options(${target}_fuzz PRIVATE -fsanitize=fuzzer)
endforeach()
