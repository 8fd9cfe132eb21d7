vbl_add_test(vbl_render_tests SOURCES cdf_search_test.cc sampling_test.cc sample_points_test.cc smc_test.cc render_test.cc DEPS vbl_render)
