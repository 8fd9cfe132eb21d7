# vbl-calibrate: sensor noise, registration, mirror ball, colour to the plate (the Ceres user).
vbl_add_library(vbl_calibrate
  SOURCES calibrate.cc chessboard.cc color_clf.cc color_fit.cc exposure_ratio.cc photon_transfer.cc ground_albedo.cc plate_camera_fit.cc registration.cc rig_rotation.cc
  DEPS vbl_core Ceres::ceres Eigen3::Eigen opencv_core opencv_imgproc opencv_calib3d)
vbl_add_tool(vbl-calibrate SOURCES tools/calibrate_main.cc DEPS vbl_calibrate)
