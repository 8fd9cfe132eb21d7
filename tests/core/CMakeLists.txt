vbl_add_test(vbl_core_tests
  SOURCES
    calibration_files_test.cc camera_model_test.cc color_space_test.cc camera_track_test.cc config_test.cc envmap_test.cc exr_damage_test.cc exr_io_test.cc sequence_test.cc shared_data_test.cc
    up_to_date_test.cc
  DEPS vbl_core)
