vbl_add_test(vbl_capture_tests SOURCES merge_test.cc record_test.cc v4l2_test.cc DEPS vbl_capture vbl_fixtures)
