vbl_add_test(vbl_render_tests SOURCES batch_math_test.cc cdf_search_test.cc sampling_test.cc sample_points_test.cc smc_test.cc render_test.cc cosine_tables_test.cc DEPS vbl_render)
vbl_add_test(vbl_material_tests SOURCES gltf_material_test.cc DEPS vbl_render)
vbl_add_test(vbl_moving_tests SOURCES moving_test.cc DEPS vbl_render vbl_fixtures)
