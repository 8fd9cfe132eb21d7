// libFuzzer target: every configuration file reader — rig, probe, colour, camera, scene and
// shot files, and the camera track's channel file — on the same bytes. Only vbl::Error may come out.
#include <cstddef>
#include <cstdint>

#include "core/calibration_files.h"
#include "core/camera_track.h"
#include "core/error.h"
#include "pipeline/shot_run.h"
#include "fuzz/fuzz_input_file.h"
#include "render/scene.h"

namespace {

template <class F>
void Try(F&& f) {
  try {
    f();
  } catch (const vbl::Error&) {
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = vbl::fuzz::WriteInput(data, size, ".json");
  Try([&] { vbl::LoadRigCalibration(path); });
  Try([&] { vbl::LoadProbeCalibration(path); });
  Try([&] { vbl::LoadColorTransform(path); });
  Try([&] {
    // The lens model over the frame, with whatever the file's intrinsics and distortion are.
    const vbl::CameraCalibration c = vbl::LoadCameraCalibration(path);
    const vbl::PixelDirections directions(c);
    for (double t : {0.0, 0.5, 1.0}) (void)directions(t * c.width, t * c.height);
  });
  Try([&] { vbl::LoadGroundCalibration(path); });
  Try([&] {
    // A channel file, and its poses written back and read again.
    const std::string text(reinterpret_cast<const char*>(data), size);
    const vbl::CameraTrack t = vbl::ParseChan(text, "fuzz", vbl::RotationOrder::kZXY);
    (void)vbl::ParseChan(vbl::ChanText(t, vbl::RotationOrder::kYXZ), "fuzz", vbl::RotationOrder::kYXZ);
  });
  Try([&] { vbl::render::LoadScene(path); });
  Try([&] {
    vbl::ShotRunOptions o;
    o.shot_file = path;
    vbl::PlanShot(o);
  });
  return 0;
}
