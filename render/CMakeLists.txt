# vbl_render: environment-map sampling, materials and estimators, header-only so a CUDA back end
# can compile them unchanged. The Embree renderer and vbl-render come with the render issue.
add_library(vbl_render INTERFACE)
target_link_libraries(vbl_render INTERFACE vbl_core)
