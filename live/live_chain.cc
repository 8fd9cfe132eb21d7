#include "live/live_chain.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <exception>
#include <filesystem>
#include <thread>

#include "capture/frame_source.h"
#include "capture/frame_sync.h"
#include "capture/hdr_merge.h"
#include "capture/recorder.h"
#include "core/ball_finder.h"
#include "core/calibration_files.h"
#include "core/error.h"
#include "core/rgb_frame.h"
#include "core/sequence.h"
#include "live/handoff.h"
#include "live/preview_arena.h"
#include "preprocess/hidden_region.h"
#include "preprocess/latlong_remap.h"
#include "render/cpu/embree_scene.h"
#include "render/env_cosine_tables.h"
#include "render/envmap_sampling.h"
#include "render/render_sequence.h"
#include "render/scene.h"

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace vbl::live {
namespace {

double MsSince(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

// The plate camera at the preview's width: intrinsics scaled (the principal point in OpenCV's
// convention, pixel centres at integers), the lens' normalised distortion unchanged.
CameraCalibration PreviewCamera(const CameraCalibration& full, int width) {
  CameraCalibration c = full.Resolved();
  const double s = double(width) / double(c.width);
  c.width = width;
  c.height = std::max(1, int(std::lround(c.height * s)));
  c.fx *= s, c.fy *= s;
  c.cx = (c.cx + 0.5) * s - 0.5;
  c.cy = (c.cy + 0.5) * s - 0.5;
  return c;
}

// A box-filtered copy of `in` at w x h (each output pixel the mean of the input pixels it covers).
ImageF Downsample(const ImageF& in, int w, int h) {
  if (in.width() == w && in.height() == h) return in;
  ImageF out(w, h, in.channels(), 0.0f);
  const double sx = double(in.width()) / w, sy = double(in.height()) / h;
  for (int y = 0; y < h; ++y) {
    const int y0 = int(y * sy), y1 = std::max(y0 + 1, int((y + 1) * sy));
    for (int x = 0; x < w; ++x) {
      const int x0 = int(x * sx), x1 = std::max(x0 + 1, int((x + 1) * sx));
      float* o = out.view().Pixel(x, y);
      int n = 0;
      for (int yy = y0; yy < std::min(y1, in.height()); ++yy)
        for (int xx = x0; xx < std::min(x1, in.width()); ++xx, ++n)
          for (int c = 0; c < in.channels(); ++c) o[c] += in.view().Pixel(xx, yy)[c];
      for (int c = 0; c < in.channels(); ++c) o[c] /= float(std::max(n, 1));
    }
  }
  return out;
}

struct Group {
  std::vector<ImageU32> raws;  // by sensor
  std::int64_t frame = 0;
  Clock::time_point arrived;
};

struct MapFrame {
  ImageF map;
  std::int64_t frame = 0;
  Clock::time_point arrived;
};

}  // namespace

struct LiveChain::Impl {
  LiveOptions o;
  RigCalibration rig;
  ProbeCalibration probe;
  ColorTransform color;
  std::optional<SequencePattern> plate;
  render::Scene scene;  // at the preview's size
  CameraCalibration plate_camera;  // the full-size plate camera
  mutable std::mutex images_mutex;
  LiveImages images;
};

LiveChain::LiveChain(const LiveOptions& o) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.o = o;
  const std::string calib = !o.replay.empty() ? o.replay + "/calib" : o.calib;
  if (calib.empty()) Fail("vbl live: give --replay SHOT, or --rig with --calib");
  const std::string rig_file = !o.rig.empty() ? o.rig : calib + "/rig.json";
  m.rig = LoadRigCalibration(rig_file);
  m.probe = LoadProbeCalibration(calib + "/probe.json");
  if (fs::exists(calib + "/color.json")) {
    m.color = LoadColorTransform(calib + "/color.json");
  } else {
    spdlog::warn("{}/color.json: not there: the maps stay in the probe camera's colours", calib);
  }
  const std::string plate = !o.plate.empty() ? o.plate : !o.replay.empty() ? o.replay + "/plate/plate.####.exr" : "";
  if (!plate.empty()) m.plate = SequencePattern::Parse(plate);
  const std::string shot = fs::path(calib).parent_path().string();
  m.scene = o.scene.empty() ? render::ShotScene(shot.empty() ? "." : shot) : render::LoadScene(o.scene);
  m.plate_camera = m.scene.camera.Resolved();
  m.scene.camera = PreviewCamera(m.plate_camera, o.preview_width);
  if (o.fps > 0) m.rig.fps = o.fps;
  if (!o.replay.empty()) {  // the take's raw frames as each sensor's source
    for (SensorCalibration& s : m.rig.sensors) s.acquisition.source = "replay:" + o.replay + "/raw/" + s.id + ".####.exr";
  }
  stats_ = std::make_unique<LiveStats>(m.rig);
}

LiveChain::~LiveChain() = default;

LiveImages LiveChain::Images() const {
  std::lock_guard<std::mutex> lock(impl_->images_mutex);
  return impl_->images;
}

void LiveChain::Run(const std::function<void(const ImageF&, std::int64_t)>& on_composite) {
  Impl& m = *impl_;
  const LiveOptions& o = m.o;
  const int sensors = int(m.rig.sensors.size());
  Handoff<Group> groups(o.lossless);
  Handoff<MapFrame> maps(o.lossless);
  std::mutex error_mutex;
  std::exception_ptr error;
  auto fail = [&](std::exception_ptr e) {
    std::lock_guard<std::mutex> lock(error_mutex);
    if (!error) error = e;
    stop_ = true;
    groups.Close();
    maps.Close();
  };
  const Clock::time_point start = Clock::now();
  auto out_of_time = [&] { return o.seconds > 0 && std::chrono::duration<double>(Clock::now() - start).count() > o.seconds; };

  // Acquisition: a thread a sensor; groups across sensors as they complete.
  capture::FrameSync sync(sensors, 0, m.rig.sensors.empty() ? 65535 : 65535);
  std::mutex sync_mutex;
  std::atomic<int> streaming{sensors};
  // A group's frame number: a replay's file number, else the recorder's (1 + the group's index).
  auto frame_of = [&](const capture::FrameGroup& g) {
    return o.replay.empty() ? 1 + g.index : std::int64_t(g.frames[0].frame_id);
  };
  auto hand_on = [&](std::vector<capture::FrameGroup> done) {
    for (capture::FrameGroup& g : done) {
      if (!g.complete) {
        stats_->GroupIncomplete();
        continue;
      }
      Group out;
      out.frame = frame_of(g);
      out.arrived = Clock::now();
      for (capture::SensorFrame& f : g.frames) out.raws.push_back(std::move(f.pixels));
      if (!groups.Put(std::move(out))) return;
    }
  };
  std::vector<std::thread> acquisition;
  std::vector<std::unique_ptr<capture::FrameSource>> sources;
  capture::RecordResult recorded;
  if (!o.record.empty()) {
    // The recorder acquires and writes; the preview gets a copy of each group it queued.
    capture::RecordOptions ro;
    ro.out = o.record;
    ro.compression = o.record_compression;
    ro.rig_calibration = m.rig;
    ro.real_time = !o.lossless;
    ro.seconds = o.seconds;
    ro.status_every_s = 5;
    ro.cancel = &stop_;
    ro.on_group = [&](const capture::FrameGroup& g) {
      Group out;
      out.frame = frame_of(g);
      out.arrived = Clock::now();
      for (int k = 0; k < sensors; ++k) {
        const capture::SensorFrame& f = g.frames[std::size_t(k)];
        stats_->SensorFrame(k, MeasureExposure(f.pixels.view(), m.rig.sensors[std::size_t(k)], m.rig.bits));
        out.raws.push_back(f.pixels);
      }
      groups.Put(std::move(out));
    };
    ro.on_lost = [&](int k, const std::string& why) { stats_->SensorLost(k, why); };
    ro.on_incomplete = [&](std::int64_t, const std::string&) { stats_->GroupIncomplete(); };
    ro.on_dropped = [&](std::int64_t) { stats_->RecordDrop(); };
    acquisition.emplace_back([&, ro] {
      try {
        recorded = capture::RunRecord(ro);
      } catch (...) {
        fail(std::current_exception());
      }
      groups.Close();
    });
  }
  for (int k = 0; k < sensors && o.record.empty(); ++k) sources.push_back(capture::OpenSource(m.rig, k, !o.lossless));
  for (int k = 0; k < sensors && o.record.empty(); ++k) {
    acquisition.emplace_back([&, k] {
      capture::FrameSource& source = *sources[std::size_t(k)];
      try {
        source.Start();
        while (!stop_ && !out_of_time()) {
          // A replay waits for its slowest sensor (as the recorder does).
          if (source.held_in_step()) {
            std::unique_lock<std::mutex> lock(sync_mutex);
            if (sync.Lead(k) >= sync.window() - 2) {
              lock.unlock();
              std::this_thread::sleep_for(std::chrono::milliseconds(1));
              continue;
            }
          }
          capture::SensorFrame f;
          if (!source.Next(&f, 200)) {
            if (source.ended() || source.lost()) break;
            continue;
          }
          stats_->SensorFrame(k, MeasureExposure(f.pixels.view(), m.rig.sensors[std::size_t(k)], m.rig.bits));
          std::vector<capture::FrameGroup> done;
          {
            std::lock_guard<std::mutex> lock(sync_mutex);
            done = sync.Push(std::move(f));
          }
          hand_on(std::move(done));
        }
        if (source.lost()) stats_->SensorLost(k, source.lost_reason());
      } catch (const Error& e) {
        stats_->SensorLost(k, e.what());  // a dead sensor: the others go on
        spdlog::warn("sensor {}: lost: {}", m.rig.sensors[std::size_t(k)].id, e.what());
      } catch (...) {
        fail(std::current_exception());
      }
      try {
        source.Stop();
      } catch (...) {
      }
      std::vector<capture::FrameGroup> done;
      {
        std::lock_guard<std::mutex> lock(sync_mutex);
        done = sync.EndOfStream(k);
        if (--streaming == 0) {
          auto rest = sync.Flush();
          done.insert(done.end(), std::make_move_iterator(rest.begin()), std::make_move_iterator(rest.end()));
        }
      }
      hand_on(std::move(done));
      if (streaming == 0) groups.Close();
    });
  }

  // The preview's stages yield to the acquisition and the writers (live/preview_arena.h): the
  // renderer may use half the cores, the mapper a quarter (the rest are the cameras' and the
  // writers'; on 2 cores, one thread each).
  const int cores = std::max(1, tbb::this_task_arena::max_concurrency());

  // Merge, track, remap, colour.
  std::thread mapper([&] {
    try {
      PreviewArena arena(std::max(1, cores / 4), o.preview_nice);
      const capture::HdrMerger merger(m.rig);
      TrackerOptions tracker;
      tracker.demosaiced_cfa = m.rig.cfa;  // the ml merge fills the planes bilinearly
      tracker.edge_model = o.edge_model;
      MirrorBall guess = m.probe.ball;
      const int height = o.map_height > 0 ? o.map_height : std::max(8, int(std::lround(2 * m.probe.ball.radius)));
      const preprocess::LatLongRemap remap(m.probe, 2 * height, height);
      const preprocess::HiddenRegionOptions hidden;
      ImageF hdr;
      while (!stop_) {
        std::optional<Group> g = groups.Take(std::chrono::milliseconds(100));
        if (!g) {
          if (groups.closed()) break;
          continue;
        }
        auto t0 = Clock::now();
        std::vector<const ImageU32*> raws;
        for (const ImageU32& r : g->raws) raws.push_back(&r);
        capture::MergeStats ms;
        arena.Run([&] { merger.Merge(raws, &hdr, &ms); });
        stats_->StageTime("merge", MsSince(t0));
        t0 = Clock::now();
        const BallFit fit = arena.Run([&] { return FindBall(hdr.view(), guess, tracker); });
        if (fit.found) guess.cx = fit.cx, guess.cy = fit.cy;
        stats_->SetBall(guess.cx, guess.cy, fit.found ? fit.radius : guess.radius, fit.found);
        stats_->StageTime("track", MsSince(t0));
        t0 = Clock::now();
        MapFrame out;
        out.frame = g->frame;
        out.arrived = g->arrived;
        out.map = ImageF(2 * height, height, 3);
        arena.Run([&] {
          remap.Apply(hdr.view(), guess.cx, guess.cy, out.map.view());
          preprocess::BlurHiddenRegion(out.map.view(), m.probe, hidden);
        });
        if (!m.color.identity())
          for (std::size_t p = 0; p < out.map.pixel_count(); ++p) m.color.Apply(out.map.data() + 3 * p);
        stats_->StageTime("remap", MsSince(t0));
        {
          std::lock_guard<std::mutex> lock(m.images_mutex);
          m.images.probe = hdr;
          m.images.map = out.map;
          m.images.ball_cx = guess.cx, m.images.ball_cy = guess.cy, m.images.ball_radius = guess.radius;
        }
        if (!maps.Put(std::move(out))) break;
      }
    } catch (...) {
      fail(std::current_exception());
    }
    maps.Close();
  });

  // Render and composite.
  std::thread renderer([&] {
    try {
      PreviewArena arena(std::max(1, cores / 2), o.preview_nice);
      const render::EmbreeScene rt(m.scene);
      render::EnvCdfSampler sampler;
      render::EnvCosineTables cosine;
      render::SmcField smc;
      render::CameraHitsCache camera_hits;  // the preview camera's, traced once for the take
      const CameraCalibration& preview = m.scene.camera;
      while (!stop_) {
        std::optional<MapFrame> f = maps.Take(std::chrono::milliseconds(100));
        if (!f) {
          if (maps.closed()) break;
          continue;
        }
        auto t0 = Clock::now();
        arena.Run([&] {
          sampler.Build(f->map.view());
          cosine.Build(f->map.view(), &sampler.texel_weights());
        });
        ImageF plate;
        if (m.plate) {
          const std::string path = m.plate->PathFor(int(f->frame));
          if (fs::exists(path)) {
            RgbFrame p = ReadRgbFrame(path, int(f->frame), [&](int w, int h, bool rgb) {
              if (w != m.plate_camera.width || h != m.plate_camera.height || !rgb) {
                Fail("{}: frame {}: the plate is {}x{}, the camera {}x{}", path, f->frame, w, h, m.plate_camera.width,
                     m.plate_camera.height);
              }
            });
            plate = Downsample(p.pixels, preview.width, preview.height);
          }
        }
        stats_->StageTime("plate", MsSince(t0));
        t0 = Clock::now();
        const render::FrameLayers layers = arena.Run([&] {
          return render::RenderFrame(m.scene, rt, render::EnvFrame{f->map.view(), &sampler, {}, &cosine},
                                     plate.empty() ? ImageView<const float>() : plate.view(), o.render, int(f->frame), &smc,
                                     &camera_hits);
        });
        ImageF composite = layers.composite;
        if (composite.empty()) {  // no plate: the object over black
          composite = ImageF(preview.width, preview.height, 3, 0.0f);
          for (int y = 0; y < preview.height; ++y)
            for (int x = 0; x < preview.width; ++x)
              for (int c = 0; c < 3; ++c) composite(x, y, c) = layers.object(x, y, c);
        }
        stats_->StageTime("render", MsSince(t0));
        stats_->Composite(MsSince(f->arrived), f->frame);
        stats_->SetDrops(groups.dropped() + maps.dropped());
        {
          std::lock_guard<std::mutex> lock(m.images_mutex);
          m.images.composite = composite;
          m.images.frame = f->frame;
        }
        if (on_composite) on_composite(composite, f->frame);
        if (o.frames > 0 && stats_->composites() >= o.frames) stop_ = true;
        if (out_of_time()) stop_ = true;
      }
    } catch (...) {
      fail(std::current_exception());
    }
  });

  renderer.join();
  stop_ = true;
  groups.Close();
  maps.Close();
  mapper.join();
  for (std::thread& t : acquisition) t.join();
  stats_->SetDrops(groups.dropped() + maps.dropped());
  record_drops_ = recorded.dropped;
  recorded_ = recorded.summary.written;
  record_incomplete_ = recorded.summary.failed;
  if (error) std::rethrow_exception(error);
}

}  // namespace vbl::live
