// vbl-calibrate's modes as library functions. Each reads the captures (a folder laid out as
// vbl-fixture and vbl-capture write them: dark/, flat/, checkerboard/, ball/), writes one JSON
// file atomically and returns a report that the tool prints with a verdict.
//   sensors   -> rig.json   black level, gain, read noise, saturation, exposure ratios
//   register  -> rig.json   each sensor's homography to the reference (updates the file)
//   probe     -> probe.json the ball's centre and radius, camera model, rig pose
//   color     -> color.json the probe -> plate colour transform (Ceres)
#pragma once

#include <nlohmann/json.hpp>

#include <string>

#include "calibrate/color_fit.h"
#include "core/cli.h"
#include "core/track_options.h"

namespace vbl::calibrate {

struct CaptureFolder {
  std::string dir;  // holds dark/, flat/, checkerboard/, ball/
  int sensors = 0;  // found on disk (dark/sensor<k>.0001.exr)
};
CaptureFolder OpenCaptureFolder(const std::string& dir);

nlohmann::json RunSensors(const CaptureFolder& captures, const std::string& rig_out);

struct RegisterOptions {
  int cols = 9, rows = 6;  // inner corners
};
nlohmann::json RunRegister(const CaptureFolder& captures, const std::string& rig_file,
                           const RegisterOptions& options);

struct ProbeOptions {
  std::string camera = "orthographic";
  double distance_radii = 0;
  double yaw_deg = 0, pitch_deg = 0;  // probe camera frame -> world
  double reflectance = 0;  // required: the ball's spec sheet
  int reference_sensor = 0;
};
nlohmann::json RunProbe(const CaptureFolder& captures, const std::string& rig_file,
                        const std::string& probe_out, const ProbeOptions& options);

struct ColorOptions {
  std::string env;     // lat-long sequence without a colour transform
  std::string plate;   // plate sequence
  // The plate's colour space (core/color_space.h InputColorSpace: empty, each frame's own
  // oiio:ColorSpace, else the working space): converted to the working space, which the fit
  // then targets.
  std::string plate_space;
  std::string camera;  // plate camera (vbl.camera/1): the lens, and the pose without a track
  TrackOptions camera_track;  // a moving camera: each frame's pose
  FrameOptions frames;
  CorrespondenceOptions correspondences;
  ColorFitOptions fit;
  // More correspondences than this are thinned evenly (every k-th): past ~10^5 the fit gains
  // nothing but time (60 demo frames give ~4 million).
  std::size_t max_correspondences = 200000;
};
// Writes color_out (vbl.color/1) and, beside it, color.clf (calibrate/color_clf.h).
nlohmann::json RunColor(const ColorOptions& options, const std::string& color_out);

}  // namespace vbl::calibrate
