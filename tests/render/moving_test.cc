// Moving takes (issue 28's tests): tracks in two formats give the same cameras; a frame of a
// moving take is a still render at that frame's pose; the object stays fixed in the world
// under a tracker's noisy solve.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "core/atomic_file.h"
#include "core/calibration_files.h"
#include "core/camera_track.h"
#include "core/exr_read.h"
#include "core/exr_write.h"
#include "fixtures/fixture.h"
#include "fixtures/track_files.h"
#include "render/cpu/render_frame.h"
#include "render/render_sequence.h"
#include "tests/test_util.h"

namespace vbl::render {
namespace {

fixtures::Fixture MovingFixture() {
  return fixtures::Fixture(fixtures::FromJson(fixtures::PresetJson("tiny-moving"), "test"));
}

TEST(MovingTake, ChanAndGltfTracksOfTheSameMoveGiveTheSameCameras) {
  test::ScratchDir dir;
  const fixtures::Fixture f = MovingFixture();
  const CameraTrack truth = fixtures::TruePlateTrack(f);
  WriteTextAtomically(dir / "plate.chan", ChanText(truth, RotationOrder::kZXY));
  fixtures::WriteGltfCameraTrack(dir / "plate.gltf", truth, f.params().fps, f.params().first_frame, f.plate_camera().camera());
  TrackReadOptions o;
  const CameraTrack chan = LoadCameraTrack(dir / "plate.chan", o);
  o.fps = f.params().fps;
  o.start_frame = f.params().first_frame;
  const CameraTrack gltf = LoadCameraTrack(dir / "plate.gltf", o);
  ASSERT_EQ(chan.frames.size(), truth.frames.size());
  ASSERT_EQ(gltf.frames.size(), truth.frames.size());
  for (const auto& [frame, pose] : truth.frames) {
    SCOPED_TRACE(frame);
    for (const CameraTrack* t : {&chan, &gltf}) {
      EXPECT_LT(test::MaxAbsDiff(t->At(frame).camera_to_world, pose.camera_to_world), 1e-6);  // float buffers
      for (int i = 0; i < 3; ++i) EXPECT_NEAR(t->At(frame).position_m[i], pose.position_m[i], 1e-6);
    }
  }
  // The camera between two keys is interpolated (the glTF's LINEAR samplers): asking the file
  // at twice the frame rate gives every second pose halfway, still a rotation.
  o.fps = 2 * f.params().fps;
  const CameraTrack doubled = LoadCameraTrack(dir / "plate.gltf", o);
  ASSERT_EQ(doubled.frames.size(), 2 * truth.frames.size() - 1);
  const CameraPose& mid = doubled.At(o.start_frame + 1);
  const CameraPose &a = truth.At(1), &b = truth.At(2);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(mid.position_m[i], 0.5 * (a.position_m[i] + b.position_m[i]), 1e-6);
  EXPECT_NEAR(Determinant(mid.camera_to_world), 1, 1e-6);
  // A frame outside the animation is an error naming it.
  EXPECT_NE(test::ErrorOf([&] { gltf.At(99); }).find("no camera for frame 99"), std::string::npos);
}

// The tiny-moving shot's scene: its plate camera on the true track, a sphere rolling across
// the ground (keyframes), and the ground.
Scene MovingScene(const fixtures::Fixture& f) {
  Scene s;
  s.camera = f.plate_camera().camera();
  s.track = fixtures::TruePlateTrack(f);
  s.ground = Ground{0, {0.35f, 0.33f, 0.30f}};
  const Vec3 foot{float(s.camera.position_m[0]), 0, float(s.camera.position_m[2])};
  Vec3 forward = s.camera.camera_to_world * Vec3{0, 0, -1};
  forward.y = 0;
  forward = Normalize(forward);
  Mesh sphere = MakeSphere({0, 0, 0}, 0.5f, 96);
  sphere.material.kd = {0.7f, 0.7f, 0.7f};
  sphere.rest_positions = sphere.positions;
  sphere.rest_normals = sphere.normals;
  Keyframe k1, k5;
  k1.frame = 1;
  k1.transform.translate = foot + forward * 4.0f + Vec3{0, 0.5f, 0};
  k5.frame = 5;
  k5.transform.translate = k1.transform.translate + Vec3{0.8f, 0, 0};
  k5.transform.rotation = RotationZ(-1.6);  // rolled 0.8 m: 1.6 rad about -Z
  sphere.keys = {k1, k5};
  s.meshes.push_back(std::move(sphere));
  s.PoseMeshes(1);
  return s;
}


void WriteMaps(const fixtures::Fixture& f, const std::string& pattern, int frames) {
  const SequencePattern p = SequencePattern::Parse(pattern);
  const ImageF env = f.TruthEnv(0);
  Metadata m;
  m.envmap = "latlong";
  for (int k = 1; k <= frames; ++k) WriteExr(p.PathFor(k), env.view(), m);
}

ImageF Beauty(const Scene& scene, const std::string& env, const std::string& out, const std::string& frames,
              std::uint64_t seed, int frame) {
  RenderSequenceOptions o;
  o.scene = scene;
  o.scene_hash = "test";
  o.env = env;
  o.out = out;
  o.previews = false;
  o.frames.frames = frames;
  o.render.seed = seed;
  RenderSequence(o);
  return ReadExr(out + fmt::format("/beauty.{:04d}.exr", frame)).pixels;
}

TEST(MovingTake, AFrameOfAMovingTakeIsAStillRenderAtThatFramesPose) {
  test::ScratchDir dir;
  const fixtures::Fixture f = MovingFixture();
  WriteMaps(f, dir / "env.####.exr", 3);
  const Scene moving = MovingScene(f);
  // Frames 1-3 in one run (the camera moved twice, the BVH refitted twice), against frame 3 alone
  // with everything still where it is at frame 3.
  const ImageF a = Beauty(moving, dir / "env.####.exr", dir / "moving", "1-3", 1, 3);
  const ImageF same_seed = Beauty(StillSceneAt(moving, 3), dir / "env.####.exr", dir / "still", "3", 1, 3);
  const ImageF other_seed = Beauty(StillSceneAt(moving, 3), dir / "env.####.exr", dir / "still2", "3", 2, 3);
  // Coverage: the same geometry seen by the same camera (refit and fresh BVH may differ at a
  // silhouette pixel's last bit).
  int covered = 0, coverage_diff = 0;
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x) {
      covered += a(x, y, 3) > 0;
      coverage_diff += std::fabs(a(x, y, 3) - same_seed(x, y, 3)) > 1e-6f;
    }
  ASSERT_GT(covered, 500);
  EXPECT_LE(coverage_diff, covered / 200);
  // The same seed: the same estimates (to rounding); another seed: the same mean radiance over
  // the object within 4 standard errors of the difference.
  double max_same = 0, sum = 0, sum2 = 0;
  int n = 0;
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x) {
      if (!(a(x, y, 3) == 1 && other_seed(x, y, 3) == 1)) continue;
      max_same = std::max(max_same, double(std::fabs(a(x, y, 1) - same_seed(x, y, 1))) / std::max(1e-3f, same_seed(x, y, 1)));
      const double d = double(a(x, y, 1)) - other_seed(x, y, 1);
      sum += d;
      sum2 += d * d;
      ++n;
    }
  EXPECT_LT(max_same, 1e-3);
  const double mean = sum / n, sd = std::sqrt(std::max(0.0, sum2 / n - mean * mean));
  EXPECT_LT(std::fabs(mean), 4 * sd / std::sqrt(double(n))) << "mean difference " << mean << ", sd " << sd;
  // And it is not the first frame's pose: the sphere moved in the image.
  const ImageF first = Beauty(StillSceneAt(moving, 1), dir / "env.####.exr", dir / "first", "3", 1, 3);
  int moved = 0;
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x) moved += std::fabs(a(x, y, 3) - first(x, y, 3)) > 0.5f;
  EXPECT_GT(moved, covered / 10);
}

// The alpha-weighted centroid of the objects' layer.
vbl::Point2 Centroid(const ImageF& rgba) {
  double sx = 0, sy = 0, s = 0;
  for (int y = 0; y < rgba.height(); ++y)
    for (int x = 0; x < rgba.width(); ++x) {
      sx += rgba(x, y, 3) * (x + 0.5);
      sy += rgba(x, y, 3) * (y + 0.5);
      s += rgba(x, y, 3);
    }
  return {sx / s, sy / s};
}

TEST(MovingTake, TheObjectStaysFixedInTheWorldUnderTheTrackersSolve) {
  const fixtures::Fixture f = MovingFixture();
  Scene solved = MovingScene(f), truth = MovingScene(f);
  solved.track = fixtures::TrackerSolve(f);
  const ImageF env = f.TruthEnv(0);
  EnvTables tables;
  tables.Build(env.view());
  RenderOptions o;
  o.estimator = Estimator::kBsdf;
  o.mis.bsdf = 1;
  o.samples_per_axis = 4;  // coverage to a sixteenth of a pixel
  auto centroid = [&](const Scene& moving, int frame) {
    const Scene still = StillSceneAt(moving, frame);
    const EmbreeScene rt(still);
    return Centroid(RenderFrame(still, rt, EnvFrame{env.view(), tables.sampling(), {}}, {}, o, frame).object);
  };
  Scene unmoved = MovingScene(f);  // a solve 0.5 degrees off in pan, to show the test can fail
  for (auto& [frame, pose] : unmoved.track->frames) pose.camera_to_world = RotationY(0.5 * kPi / 180) * pose.camera_to_world;
  double worst = 0, worst_unmoved = 0;
  for (int frame = 1; frame <= f.frame_count(); ++frame) {
    const vbl::Point2 a = centroid(solved, frame), b = centroid(truth, frame), c = centroid(unmoved, frame);
    worst = std::max(worst, std::hypot(a.x - b.x, a.y - b.y));
    worst_unmoved = std::max(worst_unmoved, std::hypot(c.x - b.x, c.y - b.y));
  }
  EXPECT_LT(worst, 0.5);
  // 0.5 degrees of pan is 2 px at this plate's 247 px focal length.
  EXPECT_GT(worst_unmoved, 1.5);
}

// SMC along the moving take: with the points followed, the ground's camera samples carry their
// particles from frame to frame, and the estimate of the last frame agrees with MIS at that pose;
// without following, every point starts afresh.
TEST(MovingTake, SmcParticlesFollowTheSurfacePointsTheySaw) {
  const fixtures::Fixture f = MovingFixture();
  const Scene moving = MovingScene(f);
  const ImageF env = f.TruthEnv(0);
  EnvTables tables;
  tables.Build(env.view());
  const EnvFrame frame_env{env.view(), tables.sampling(), env.view()};
  for (bool follow : {true, false}) {
    SCOPED_TRACE(follow);
    RenderOptions o;
    o.estimator = Estimator::kSmc;
    o.smc.source = CandidateSource::kMix;
    o.smc_follow_points = follow;
    SmcField field;
    Scene posed = moving;
    posed.camera = moving.CameraAt(1);
    EmbreeScene rt(posed);
    FrameLayers last;
    std::int64_t carried = 0, shaded = 0;
    for (int frame = 1; frame <= f.frame_count(); ++frame) {
      posed.camera = moving.CameraAt(frame);
      if (posed.PoseMeshes(frame)) rt.Update();
      last = RenderFrame(posed, rt, frame == 1 ? EnvFrame{env.view(), tables.sampling(), {}} : frame_env, {}, o, frame, &field);
      if (frame > 1) {
        carried += last.smc.carried;
        shaded += last.smc.carried + last.smc.lost;
      }
    }
    if (!follow) {
      EXPECT_EQ(carried, 0);  // the camera moved: no sample saw the same point twice
      continue;
    }
    // The ground's samples carry theirs; the rolling sphere's points turn 23 degrees a frame,
    // past what particles bridge, and start afresh (they would bias SMC 16% low in four frames).
    EXPECT_GT(double(carried) / double(shaded), 0.75) << carried << " of " << shaded;
    // Against MIS at frame 5's pose (many samples): the mean over the sphere within 4 standard
    // errors of the pixel differences.
    const Scene still = StillSceneAt(moving, f.frame_count());
    const EmbreeScene rt_still(still);
    RenderOptions ref;
    ref.mis.bsdf = ref.mis.light = 64;
    const FrameLayers r = RenderFrame(still, rt_still, EnvFrame{env.view(), tables.sampling(), {}}, {}, ref, 7);
    double sum = 0, sum2 = 0, mean_ref = 0;
    int n = 0;
    for (int y = 0; y < r.object.height(); ++y)
      for (int x = 0; x < r.object.width(); ++x) {
        if (!(r.object(x, y, 3) == 1 && last.object(x, y, 3) == 1)) continue;
        const double d = double(last.object(x, y, 1)) - r.object(x, y, 1);
        sum += d;
        sum2 += d * d;
        mean_ref += r.object(x, y, 1);
        ++n;
      }
    ASSERT_GT(n, 500);
    const double mean = sum / n, sd = std::sqrt(std::max(0.0, sum2 / n - mean * mean));
    EXPECT_LT(std::fabs(mean), 4 * sd / std::sqrt(double(n))) << "SMC " << mean << " off MIS's " << mean_ref / n;
  }
}

TEST(MovingTake, AFrameTheTrackLacksFailsTheRunBeforeAnyFrameIsWritten) {
  test::ScratchDir dir;
  const fixtures::Fixture f = MovingFixture();
  WriteMaps(f, dir / "env.####.exr", 6);
  const Scene moving = MovingScene(f);  // its track has frames 1-5
  RenderSequenceOptions o;
  o.scene = moving;
  o.env = dir / "env.####.exr";
  o.out = dir / "out";
  o.previews = false;
  EXPECT_NE(test::ErrorOf([&] { RenderSequence(o); }).find("no camera for frame 6 (the track has frames 1-5"),
            std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(dir / "out/beauty.0001.exr"));
}

}  // namespace
}  // namespace vbl::render

namespace vbl::render {
namespace {

// A glTF file with a tetrahedron on node "Body" (at rest 1 m up) whose animation moves it 2 m
// along +X and turns it 90 degrees about +Y over one second.
void WriteAnimatedTetrahedron(const std::string& dir) {
  const float positions[] = {1, 0, 0, 0, 0, 1, -1, 0, 0, 0, 1, 0};
  const std::uint16_t indices[] = {0, 1, 2, 0, 1, 3, 1, 2, 3, 2, 0, 3};
  const float times[] = {0, 1};
  const float translations[] = {0, 1, 0, 2, 1, 0};
  const float s = float(std::sqrt(0.5));
  const float rotations[] = {0, 0, 0, 1, 0, s, 0, s};  // x y z w: identity, then 90 degrees about +Y
  std::string bin;
  auto add = [&](const void* p, std::size_t n) {
    const std::size_t at = bin.size();
    bin.append(static_cast<const char*>(p), n);
    while (bin.size() % 4) bin.push_back('\0');
    return at;
  };
  const std::size_t p_at = add(positions, sizeof positions), i_at = add(indices, sizeof indices),
                    t_at = add(times, sizeof times), tr_at = add(translations, sizeof translations),
                    r_at = add(rotations, sizeof rotations);
  WriteTextAtomically(dir + "/tet.bin", bin);
  const nlohmann::json gltf = {
      {"asset", {{"version", "2.0"}}},
      {"scene", 0},
      {"scenes", {{{"nodes", {0}}}}},
      {"nodes", {{{"name", "Body"}, {"mesh", 0}, {"translation", {0, 1, 0}}}}},
      {"meshes", {{{"primitives", {{{"attributes", {{"POSITION", 0}}}, {"indices", 1}}}}}}},
      {"buffers", {{{"uri", "tet.bin"}, {"byteLength", bin.size()}}}},
      {"bufferViews",
       {{{"buffer", 0}, {"byteOffset", p_at}, {"byteLength", sizeof positions}},
        {{"buffer", 0}, {"byteOffset", i_at}, {"byteLength", sizeof indices}},
        {{"buffer", 0}, {"byteOffset", t_at}, {"byteLength", sizeof times}},
        {{"buffer", 0}, {"byteOffset", tr_at}, {"byteLength", sizeof translations}},
        {{"buffer", 0}, {"byteOffset", r_at}, {"byteLength", sizeof rotations}}}},
      {"accessors",
       {{{"bufferView", 0}, {"componentType", 5126}, {"count", 4}, {"type", "VEC3"}, {"min", {-1, 0, 0}}, {"max", {1, 1, 1}}},
        {{"bufferView", 1}, {"componentType", 5123}, {"count", 12}, {"type", "SCALAR"}},
        {{"bufferView", 2}, {"componentType", 5126}, {"count", 2}, {"type", "SCALAR"}, {"min", {0}}, {"max", {1}}},
        {{"bufferView", 3}, {"componentType", 5126}, {"count", 2}, {"type", "VEC3"}},
        {{"bufferView", 4}, {"componentType", 5126}, {"count", 2}, {"type", "VEC4"}}}},
      {"animations",
       {{{"samplers", {{{"input", 2}, {"output", 3}, {"interpolation", "LINEAR"}}, {{"input", 2}, {"output", 4}, {"interpolation", "LINEAR"}}}},
         {"channels",
          {{{"sampler", 0}, {"target", {{"node", 0}, {"path", "translation"}}}},
           {{"sampler", 1}, {"target", {{"node", 0}, {"path", "rotation"}}}}}}}}}};
  WriteTextAtomically(dir + "/tet.gltf", gltf.dump(1));
}

TEST(MovingTake, AnObjectAnimatedInItsGltfFileMovesWithItsNode) {
  test::ScratchDir dir;
  WriteAnimatedTetrahedron(dir.path().string());
  const fixtures::Fixture f = MovingFixture();
  SaveCameraCalibration(dir / "camera.json", f.plate_camera().camera());
  WriteTextAtomically(dir / "scene.json", R"({"schema": "vbl.scene/1", "camera": "camera.json",
    "objects": [{"mesh": "tet.gltf", "translate": [0, 0, -5], "animation": {"fps": 4}}]})");
  Scene scene = LoadScene(dir / "scene.json");
  ASSERT_EQ(scene.meshes.size(), 1u);
  ASSERT_TRUE(scene.meshes[0].animated());
  EXPECT_EQ(scene.meshes[0].keys.front().frame, 1);
  EXPECT_EQ(scene.meshes[0].keys.back().frame, 5);  // 1 s at 4 frames/s, from frame 1
  // The vertex at (1, 0, 0) of the node: at rest 1 m up; at frame 3 (0.5 s) 1 m along +X and
  // turned 45 degrees about +Y; then placed 5 m along -Z.
  auto vertex_near = [&](Vec3 want) {
    double best = 1e9;
    for (const Vec3& p : scene.meshes[0].positions) best = std::min(best, double(Length(p - want)));
    return best;
  };
  scene.PoseMeshes(1);
  EXPECT_LT(vertex_near({1, 1, -5}), 1e-5);
  scene.PoseMeshes(3);
  const float c = float(std::sqrt(0.5));
  EXPECT_LT(vertex_near({1 + c, 1, -5 - c}), 1e-4);
  scene.PoseMeshes(9);  // held after the last key: 2 m along +X, turned 90 degrees
  EXPECT_LT(vertex_near({2, 1, -6}), 1e-4);
  // A node that does not exist, and the built-in sphere, are named.
  WriteTextAtomically(dir / "bad.json", R"({"schema": "vbl.scene/1", "camera": "camera.json",
    "objects": [{"mesh": "tet.gltf", "animation": {"fps": 4, "node": "Wheel"}}]})");
  EXPECT_NE(test::ErrorOf([&] { LoadScene(dir / "bad.json"); }).find("tet.gltf: no node named 'Wheel'"), std::string::npos);
  WriteTextAtomically(dir / "sphere.json", R"({"schema": "vbl.scene/1", "camera": "camera.json",
    "objects": [{"mesh": "sphere", "animation": {"fps": 4}}]})");
  EXPECT_NE(test::ErrorOf([&] { LoadScene(dir / "sphere.json"); }).find("/objects/0/animation"), std::string::npos);
}

}  // namespace
}  // namespace vbl::render
