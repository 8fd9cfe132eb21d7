#include "capture/frame_source.h"

#include <arv.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <mutex>
#include <thread>

#include "capture/fake_camera_buffer.h"
#include "capture/v4l2_camera.h"
#include "core/error.h"
#include "core/exr_read.h"
#include "core/sequence.h"

namespace vbl::capture {
namespace {

// ---- replay ----

class ReplaySource : public FrameSource {
 public:
  ReplaySource(const std::string& pattern, int sensor, double fps, bool real_time)
      : pattern_(SequencePattern::Parse(pattern)), sensor_(sensor), fps_(fps), real_time_(real_time) {
    frames_ = pattern_.FramesOnDisk();
    if (frames_.empty()) Fail("sensor {}: replay:{}: no frames on disk", sensor, pattern);
  }
  void Start() override { start_ = std::chrono::steady_clock::now(); }
  bool Next(SensorFrame* out, int timeout_ms) override {
    if (next_ >= frames_.size()) return false;
    const int f = frames_[next_];
    const double t = (f - frames_.front()) / fps_;
    if (real_time_) {
      const auto due = start_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(t));
      if (due - std::chrono::steady_clock::now() > std::chrono::milliseconds(timeout_ms)) {
        std::this_thread::sleep_for(std::chrono::milliseconds(timeout_ms));
        return false;
      }
      std::this_thread::sleep_until(due);
    }
    // One UINT channel, the size of the first frame replayed: checked before decoding.
    const std::string path = pattern_.PathFor(f);
    ExrReadOptions ro;
    ro.threads = 0;  // one thread a sensor already
    ro.check_header = [&](const ExrPartInfo& p) {
      if (p.channels.size() != 1 || p.channels[0].type != Imf::UINT) Fail("{}: frame {}: not a raw (one UINT channel) frame", path, f);
      if (width_ == 0) width_ = p.width(), height_ = p.height();
      if (p.width() != width_ || p.height() != height_) {
        Fail("{}: frame {}: {}x{}, but the replay's first frame is {}x{}", path, f, p.width(), p.height(), width_, height_);
      }
      out->format = RawFormatOf(p, path);  // the recorded frame's own, passed on
    };
    ExrImage img = ReadExr(path, ro);
    out->sensor = sensor_;
    out->frame_id = std::uint64_t(f);
    out->timestamp_ns = std::uint64_t(t * 1e9);
    out->complete = true;
    out->pixels = std::move(img.uint_pixels);
    ++next_;
    return true;
  }
  void Stop() override {}
  bool ended() const override { return next_ >= frames_.size(); }
  // At the rig's fps a replay rehearses the cameras: paced by its clock alone, so writers that
  // cannot keep up drop (and count) groups as they would on set. At full speed nothing is lost
  // by waiting, so the recorder paces it to the other sensors and to the writers.
  bool paced_by_reader() const override { return !real_time_; }
  bool held_in_step() const override { return true; }
  std::string description() const override { return "replay:" + pattern_.text(); }

 private:
  SequencePattern pattern_;
  int sensor_;
  double fps_;
  bool real_time_;
  std::vector<int> frames_;
  std::size_t next_ = 0;
  int width_ = 0, height_ = 0;
  std::chrono::steady_clock::time_point start_;
};

// ---- Aravis ----

std::mutex g_fill_mutex;
FakeCameraFill g_fill;

std::string Message(GError* e) {
  std::string m = e && e->message ? e->message : "unknown error";
  if (e) g_error_free(e);
  return m;
}

class AravisSource : public FrameSource {
 public:
  AravisSource(const std::string& id, const SensorAcquisition& q, int sensor, double fps) : id_(id), sensor_(sensor) {
    if (id.rfind("Fake", 0) == 0) arv_enable_interface("Fake");
    GError* err = nullptr;
    camera_ = arv_camera_new(id.c_str(), &err);
    if (!camera_) Fail("sensor {}: aravis:{}: cannot open the camera: {}", sensor, id, Message(err));
    ArvDevice* device = arv_camera_get_device(camera_);
    {
      const std::lock_guard<std::mutex> lock(g_fill_mutex);
      if (g_fill && ARV_IS_FAKE_DEVICE(device)) {
        fill_ = g_fill;
        arv_fake_camera_set_fill_pattern(arv_fake_device_get_fake_camera(ARV_FAKE_DEVICE(device)), &AravisSource::Fill, this);
      }
    }
    auto check = [&](const char* what) {
      if (err) Fail("sensor {}: aravis:{}: {}: {}", sensor, id, what, Message(err));
      err = nullptr;
    };
    arv_camera_set_pixel_format_from_string(camera_, q.pixel_format.c_str(), &err);
    check(("pixel format " + q.pixel_format).c_str());
    format_ = arv_camera_get_pixel_format(camera_, &err);
    check("pixel format");
    // The CFA and bit depth as the camera names its PixelFormat (BayerRG12: RGGB, 12 bits).
    if (const char* name = arv_camera_get_pixel_format_as_string(camera_, &err)) raw_format_ = RawFormatOfPixelFormat(name);
    check("pixel format name");
    if (q.roi[2] > 0 && q.roi[3] > 0) {
      arv_camera_set_region(camera_, q.roi[0], q.roi[1], q.roi[2], q.roi[3], &err);
      check("region of interest");
    }
    // Feature names vary by vendor (SFNC vs older GenICam): try each.
    if (q.exposure_us > 0) {
      const char* name = Available(device, "ExposureTime") ? "ExposureTime" : "ExposureTimeAbs";
      arv_device_set_float_feature_value(device, name, q.exposure_us, &err);
      check("exposure");
    }
    if (q.gain >= 0) {
      if (Available(device, "Gain")) {
        arv_device_set_float_feature_value(device, "Gain", q.gain, &err);
      } else {
        arv_device_set_integer_feature_value(device, "GainRaw", gint64(q.gain), &err);
      }
      check("gain");
    }
    software_trigger_ = q.trigger == "software";
    if (software_trigger_) {
      arv_camera_set_trigger(camera_, "Software", &err);
      check("software trigger");
    } else {
      arv_camera_set_frame_rate(camera_, fps, &err);
      if (err) spdlog::warn("sensor {}: aravis:{}: frame rate {}: {}", sensor, id, fps, Message(err));
      err = nullptr;
    }
    if (arv_camera_is_gv_device(camera_)) {
      // Works on loopback too: no packet socket; the rig's packet size (1400 unless jumbo).
      arv_camera_gv_set_stream_options(camera_, ARV_GV_STREAM_OPTION_PACKET_SOCKET_DISABLED);
      arv_camera_gv_set_packet_size(camera_, q.packet_size, &err);
      if (err) spdlog::warn("sensor {}: aravis:{}: packet size: {}", sensor, id, Message(err));
      err = nullptr;
    }
    g_signal_connect(device, "control-lost", G_CALLBACK(&AravisSource::OnControlLost), this);
    stream_ = arv_camera_create_stream(camera_, nullptr, nullptr, &err);
    if (!stream_) Fail("sensor {}: aravis:{}: cannot create the stream: {}", sensor, id, Message(err));
    if (ARV_IS_GV_STREAM(stream_)) {
      // A socket buffer of the payload's size: a busy host then loses fewer packets.
      g_object_set(stream_, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_AUTO, nullptr);
    }
    const guint payload = arv_camera_get_payload(camera_, &err);
    check("payload");
    for (int i = 0; i < 16; ++i) arv_stream_push_buffer(stream_, arv_buffer_new_allocate(payload));
  }
  ~AravisSource() override { Release(); }

  void Start() override {
    GError* err = nullptr;
    arv_camera_set_acquisition_mode(camera_, ARV_ACQUISITION_MODE_CONTINUOUS, &err);
    if (err) Fail("sensor {}: aravis:{}: acquisition mode: {}", sensor_, id_, Message(err));
    arv_camera_start_acquisition(camera_, &err);
    if (err) Fail("sensor {}: aravis:{}: cannot start acquisition: {}", sensor_, id_, Message(err));
  }

  bool Next(SensorFrame* out, int timeout_ms) override {
    if (lost_) return false;
    if (software_trigger_) {
      GError* err = nullptr;
      arv_camera_software_trigger(camera_, &err);
      if (err) Message(err);
    }
    ArvBuffer* buf = arv_stream_timeout_pop_buffer(stream_, guint64(timeout_ms) * 1000);
    if (!buf) return false;
    out->sensor = sensor_;
    out->frame_id = arv_buffer_get_frame_id(buf);
    out->timestamp_ns = arv_buffer_get_timestamp(buf);
    out->complete = arv_buffer_get_status(buf) == ARV_BUFFER_STATUS_SUCCESS;
    out->format = raw_format_;
    // A failed buffer has no image part to ask about: it is kept as an empty, incomplete frame.
    const int w = out->complete ? arv_buffer_get_image_width(buf) : 0;
    const int h = out->complete ? arv_buffer_get_image_height(buf) : 0;
    size_t size = 0;
    const auto* data = static_cast<const std::uint8_t*>(arv_buffer_get_data(buf, &size));
    // (A buffer filled by a custom fake-camera pattern reports size 0: the image size decides.)
    const int bpp = BytesPerPixel(format_);
    out->pixels = ImageU32(std::max(w, 0), std::max(h, 0), 1, 0u);
    if (out->complete && data && w > 0 && h > 0) {
      const std::size_t n = std::size_t(w) * std::size_t(h);
      std::uint32_t* px = out->pixels.pixels().data();
      if (bpp == 1) {
        for (std::size_t i = 0; i < n; ++i) px[i] = data[i];
      } else {
        for (std::size_t i = 0; i < n; ++i) px[i] = std::uint32_t(data[2 * i]) | (std::uint32_t(data[2 * i + 1]) << 8);
      }
    }
    arv_stream_push_buffer(stream_, buf);
    return true;
  }

  void Stop() override { Release(); }
  bool lost() const override { return lost_; }
  std::string lost_reason() const override { return lost_ ? "control lost (the camera stopped answering)" : ""; }
  std::string description() const override { return "aravis:" + id_; }

 private:
  static bool Available(ArvDevice* d, const char* feature) {
    GError* err = nullptr;
    const bool ok = arv_device_is_feature_available(d, feature, &err);
    if (err) g_error_free(err);
    return ok;
  }
  static void OnControlLost(ArvDevice*, gpointer self) { static_cast<AravisSource*>(self)->lost_ = true; }
  // The fake camera's fill pattern: the test's image for this frame, as 8 or 16-bit pixels.
  static void Fill(ArvBuffer* buffer, void* self_ptr, guint32, guint32, ArvPixelFormat format) {
    auto* self = static_cast<AravisSource*>(self_ptr);
    WriteRawToBuffer(buffer, 0, self->fill_(self->filled_++), format);
  }
  void Release() {
    if (camera_) {
      GError* err = nullptr;
      if (!lost_) arv_camera_stop_acquisition(camera_, &err);
      if (err) g_error_free(err);
    }
    if (stream_) g_object_unref(stream_);
    if (camera_) g_object_unref(camera_);
    stream_ = nullptr;
    camera_ = nullptr;
  }

  std::string id_;
  int sensor_;
  ArvCamera* camera_ = nullptr;
  ArvStream* stream_ = nullptr;
  ArvPixelFormat format_ = 0;
  RawFormat raw_format_;
  bool software_trigger_ = false;
  std::atomic<bool> lost_{false};
  FakeCameraFill fill_;
  std::uint64_t filled_ = 0;
};

// ---- V4L2 ----

class V4l2Source : public FrameSource {
 public:
  V4l2Source(const std::string& path, const SensorAcquisition& q, int sensor) : sensor_(sensor) {
    // V4L2 has no standard trigger control: a software-triggered rig cannot be honoured.
    if (q.trigger != "free") {
      Fail("v4l2:{}: trigger '{}': V4L2 devices have no trigger control; set the sensor's trigger to free", path, q.trigger);
    }
    V4l2Request r;
    r.left = q.roi[0];
    r.top = q.roi[1];
    r.width = q.roi[2];
    r.height = q.roi[3];
    r.exposure_us = q.exposure_us;
    r.gain = q.gain;
    if (q.pixel_format.size() == 4) {
      r.fourcc = std::uint32_t(q.pixel_format[0]) | (std::uint32_t(q.pixel_format[1]) << 8) |
                 (std::uint32_t(q.pixel_format[2]) << 16) | (std::uint32_t(q.pixel_format[3]) << 24);
    }
    camera_ = std::make_unique<V4l2Camera>(SystemV4l2Ops(), path, r);
    description_ = "v4l2:" + path;
  }
  void Start() override { camera_->Start(); }
  bool Next(SensorFrame* out, int timeout_ms) override {
    V4l2Frame f;
    if (!camera_->Next(&f, timeout_ms)) return false;
    out->sensor = sensor_;
    out->frame_id = f.sequence;
    out->timestamp_ns = f.timestamp_ns;
    out->complete = f.complete;
    out->pixels = std::move(f.pixels);
    out->format = V4l2Camera::RawFormatOfFourcc(camera_->fourcc());
    return true;
  }
  void Stop() override { camera_->Stop(); }
  bool lost() const override { return camera_->gone(); }
  std::string lost_reason() const override { return camera_->gone() ? "the device went away (ENODEV)" : ""; }
  std::string description() const override { return description_; }

 private:
  int sensor_;
  std::unique_ptr<V4l2Camera> camera_;
  std::string description_;
};

}  // namespace

void SetFakeCameraFill(FakeCameraFill fill) {
  const std::lock_guard<std::mutex> lock(g_fill_mutex);
  g_fill = std::move(fill);
}

std::unique_ptr<FrameSource> OpenReplaySource(const std::string& pattern, int sensor, double fps, bool real_time) {
  return std::make_unique<ReplaySource>(pattern, sensor, fps, real_time);
}

std::unique_ptr<FrameSource> OpenSource(const RigCalibration& rig, int k, bool real_time) {
  const SensorCalibration& s = rig.sensors[std::size_t(k)];
  const std::string& src = s.acquisition.source;
  if (src.empty()) Fail("sensor {} ({}): no acquisition source in the rig file", k, s.id);
  if (src.rfind("replay:", 0) == 0) return OpenReplaySource(src.substr(7), k, rig.fps, real_time);
  if (src.rfind("aravis:", 0) == 0) return std::make_unique<AravisSource>(src.substr(7), s.acquisition, k, rig.fps);
  if (src.rfind("v4l2:", 0) == 0) {
    try {
      return std::make_unique<V4l2Source>(src.substr(5), s.acquisition, k);
    } catch (const Error& e) {
      Fail("sensor {} ({}): {}", k, s.id, e.what());
    }
  }
  Fail("sensor {} ({}): unknown source '{}'", k, s.id, src);
}

}  // namespace vbl::capture
