vbl_add_test(vbl_capture_tests SOURCES merge_test.cc opencv_bayer_test.cc record_test.cc v4l2_test.cc
  DEPS vbl_capture vbl_fixtures opencv_core opencv_imgproc)
