// V4L2 capture through a stand-in device (this machine has no /dev/video*): format negotiation,
// mmap buffer cycling, conversion of YUYV through libv4lconvert (which talks to the same
// stand-in), raw formats kept as they are, and the errors of absent or unsuitable devices.
#include <gtest/gtest.h>
#include <linux/videodev2.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <deque>
#include <map>

#include "capture/v4l2_camera.h"
#include "tests/test_util.h"

namespace vbl::capture {
namespace {

// A UVC-like camera that can only do 320x240 in one format, grants 3 buffers, fills each
// dequeued buffer with a flat colour that changes per frame, and numbers its frames.
class FakeUvc : public V4l2Ops {
 public:
  explicit FakeUvc(std::uint32_t fourcc = V4L2_PIX_FMT_YUYV, bool streaming = true)
      : fourcc_(fourcc), streaming_cap_(streaming) {}
  int Open(const std::string& path) override {
    if (path != "/dev/video0") {
      errno = ENOENT;
      return -1;
    }
    return 7;
  }
  void Close(int) override { closed = true; }
  void* Mmap(std::size_t length, int, off_t offset) override {
    const std::size_t i = std::size_t(offset) / 1000000;
    if (i >= memory_.size() || length != memory_[i].size()) return nullptr;
    ++mapped;
    return memory_[i].data();
  }
  void Munmap(void*, std::size_t) override { --mapped; }
  int Poll(int, int) override { return queue_.empty() || !on_ ? 0 : 1; }
  int Ioctl(int, unsigned long request, void* arg) override {
    switch (request) {
      case VIDIOC_QUERYCAP: {
        auto* c = static_cast<v4l2_capability*>(arg);
        std::memset(c, 0, sizeof(*c));
        std::strcpy(reinterpret_cast<char*>(c->driver), "fakeuvc");
        std::strcpy(reinterpret_cast<char*>(c->card), "Fake UVC");
        c->capabilities = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_DEVICE_CAPS | (streaming_cap_ ? V4L2_CAP_STREAMING : 0);
        c->device_caps = c->capabilities & ~V4L2_CAP_DEVICE_CAPS;
        return 0;
      }
      case VIDIOC_ENUM_FMT: {
        auto* f = static_cast<v4l2_fmtdesc*>(arg);
        if (f->index != 0 || f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return Error(EINVAL);
        f->pixelformat = fourcc_;
        f->flags = 0;
        return 0;
      }
      case VIDIOC_ENUM_FRAMESIZES: {
        auto* s = static_cast<v4l2_frmsizeenum*>(arg);
        if (s->index != 0 || s->pixel_format != fourcc_) return Error(EINVAL);
        s->type = V4L2_FRMSIZE_TYPE_DISCRETE;
        s->discrete = {320, 240};
        return 0;
      }
      case VIDIOC_G_FMT:
      case VIDIOC_S_FMT:
      case VIDIOC_TRY_FMT: {
        auto* f = static_cast<v4l2_format*>(arg);
        if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return Error(EINVAL);
        f->fmt.pix.width = 320;  // whatever was asked
        f->fmt.pix.height = 240;
        f->fmt.pix.pixelformat = fourcc_;
        f->fmt.pix.field = V4L2_FIELD_NONE;
        f->fmt.pix.bytesperline = fourcc_ == V4L2_PIX_FMT_Y16 ? 640 : 640;  // YUYV and Y16: 2 bytes a pixel
        f->fmt.pix.sizeimage = 640 * 240;
        return 0;
      }
      case VIDIOC_REQBUFS: {
        auto* r = static_cast<v4l2_requestbuffers*>(arg);
        if (r->memory != V4L2_MEMORY_MMAP) return Error(EINVAL);
        r->count = std::min<std::uint32_t>(r->count, 3);
        memory_.assign(r->count, std::vector<std::uint8_t>(640 * 240));
        return 0;
      }
      case VIDIOC_QUERYBUF: {
        auto* b = static_cast<v4l2_buffer*>(arg);
        if (b->index >= memory_.size()) return Error(EINVAL);
        b->length = std::uint32_t(memory_[b->index].size());
        b->m.offset = b->index * 1000000;
        return 0;
      }
      case VIDIOC_QBUF: {
        auto* b = static_cast<v4l2_buffer*>(arg);
        if (b->index >= memory_.size()) return Error(EINVAL);
        queue_.push_back(b->index);
        ++queued;
        return 0;
      }
      case VIDIOC_QUERYCTRL: {
        auto* q = static_cast<v4l2_queryctrl*>(arg);
        const auto c = controls.find(q->id);
        if (c == controls.end()) return Error(EINVAL);
        q->minimum = c->second.minimum;
        q->maximum = c->second.maximum;
        q->step = 1;
        q->flags = 0;
        return 0;
      }
      case VIDIOC_S_CTRL:
      case VIDIOC_G_CTRL: {
        auto* v = static_cast<v4l2_control*>(arg);
        const auto c = controls.find(v->id);
        if (c == controls.end()) return Error(EINVAL);
        if (request == VIDIOC_G_CTRL) {
          v->value = c->second.value;
        } else {
          c->second.value = clamp_writes ? std::min(v->value, c->second.maximum - 1) : v->value;
        }
        return 0;
      }
      case VIDIOC_S_SELECTION: {
        auto* sel = static_cast<v4l2_selection*>(arg);
        if (!crop_step) return Error(ENOTTY);
        sel->r.left -= sel->r.left % crop_step;  // a sensor that crops on a grid
        sel->r.top -= sel->r.top % crop_step;
        crop = sel->r;
        return 0;
      }
      case VIDIOC_DQBUF: {
        if (unplugged) return Error(ENODEV);
        if (queue_.empty() || !on_) return Error(EAGAIN);
        auto* b = static_cast<v4l2_buffer*>(arg);
        b->index = queue_.front();
        queue_.pop_front();
        Fill(memory_[b->index]);
        b->bytesused = std::uint32_t(memory_[b->index].size());
        b->sequence = sequence_++;
        b->timestamp.tv_sec = long(b->sequence / 30);
        b->timestamp.tv_usec = long((b->sequence % 30) * 33333);
        b->flags = 0;
        dequeued.push_back(b->index);
        return 0;
      }
      case VIDIOC_STREAMON:
        on_ = true;
        return 0;
      case VIDIOC_STREAMOFF:
        on_ = false;
        return 0;
      default:
        return Error(ENOTTY);  // controls, parameters: this camera has none
    }
  }

  // Frame n: Y = 40 + 20 n, U and V either neutral (grey) or V high (reddish) on odd frames.
  void Fill(std::vector<std::uint8_t>& m) const {
    const std::uint8_t y = std::uint8_t(40 + 20 * (sequence_ % 8));
    if (fourcc_ == V4L2_PIX_FMT_Y16) {
      for (std::size_t i = 0; i + 1 < m.size(); i += 2) {
        const std::uint16_t v = std::uint16_t(1000 + sequence_ * 7 + (i / 2) % 320);
        m[i] = std::uint8_t(v & 0xff);
        m[i + 1] = std::uint8_t(v >> 8);
      }
      return;
    }
    const std::uint8_t v = sequence_ % 2 ? 200 : 128;
    for (std::size_t i = 0; i + 3 < m.size(); i += 4) {
      m[i] = y;
      m[i + 1] = 128;
      m[i + 2] = y;
      m[i + 3] = v;
    }
  }

  bool closed = false;
  int mapped = 0, queued = 0;
  std::vector<std::uint32_t> dequeued;
  // Controls this camera offers (none unless a test adds them), and how it crops.
  struct Control {
    std::int32_t minimum, maximum, value;
  };
  std::map<std::uint32_t, Control> controls;
  bool clamp_writes = false;  // a driver that quietly takes less than asked
  int crop_step = 0;          // 0: no cropping; n: offsets rounded down to multiples of n
  v4l2_rect crop{};
  bool unplugged = false;

 private:
  static int Error(int e) {
    errno = e;
    return -1;
  }
  std::uint32_t fourcc_;
  bool streaming_cap_;
  bool on_ = false;
  std::uint32_t sequence_ = 0;
  std::vector<std::vector<std::uint8_t>> memory_;
  std::deque<std::uint32_t> queue_;
};

TEST(V4l2, NegotiatesCyclesBuffersAndConvertsYuyv) {
  auto dev = std::make_shared<FakeUvc>();
  V4l2Request req;
  req.width = 1280;  // more than it can do: the device's answer wins
  req.height = 720;
  req.fourcc = V4L2_PIX_FMT_MJPEG;
  req.buffers = 4;
  {
    V4l2Camera cam(dev, "/dev/video0", req);
    EXPECT_EQ(cam.width(), 320);
    EXPECT_EQ(cam.height(), 240);
    EXPECT_EQ(V4l2Camera::FourccName(cam.fourcc()), "YUYV");
    EXPECT_TRUE(cam.converted());
    EXPECT_EQ(cam.buffer_count(), 3);  // granted 3 of the 4 asked
    EXPECT_EQ(dev->mapped, 3);
    cam.Start();
    for (int n = 0; n < 7; ++n) {
      V4l2Frame f;
      ASSERT_TRUE(cam.Next(&f, 100)) << n;
      EXPECT_EQ(f.sequence, std::uint32_t(n));
      EXPECT_TRUE(f.complete);
      ASSERT_EQ(f.pixels.channels(), 3);
      // BT.601 full range from Y, U = 128 and V: R = Y + 1.402 (V - 128), G = Y - 0.714 (V - 128),
      // B = Y. Grey frames (even n, V = 128) are exact. libv4lconvert's integer formula takes
      // 3/2 and 3/4 for 1.402 and 0.714: up to 0.1 |V - 128| + 1 apart, the tolerance here.
      const double y = 40 + 20 * n, dv = n % 2 ? 200 - 128 : 0;
      const double tol = 0.1 * dv + 1;
      EXPECT_NEAR(double(f.pixels(100, 100, 0)), std::min(255.0, y + 1.402 * dv), tol) << n;
      EXPECT_NEAR(double(f.pixels(100, 100, 1)), std::max(0.0, y - 0.714 * dv), tol) << n;
      EXPECT_NEAR(double(f.pixels(100, 100, 2)), y, 1) << n;
    }
    cam.Stop();
  }
  // The ring: buffers came back in the order they were queued, each requeued after use.
  const std::vector<std::uint32_t> expected = {0, 1, 2, 0, 1, 2, 0};
  EXPECT_EQ(dev->dequeued, expected);
  EXPECT_EQ(dev->queued, 3 + 7);
  EXPECT_EQ(dev->mapped, 0);
  EXPECT_TRUE(dev->closed);
}

TEST(V4l2, RawFormatsAreKeptAsTheyAre) {
  auto dev = std::make_shared<FakeUvc>(V4L2_PIX_FMT_Y16);
  V4l2Camera cam(dev, "/dev/video0", {});
  EXPECT_FALSE(cam.converted());
  cam.Start();
  V4l2Frame f;
  ASSERT_TRUE(cam.Next(&f, 100));
  ASSERT_EQ(f.pixels.channels(), 1);
  EXPECT_EQ(f.pixels(5, 3, 0), 1000u + 5u);
  ASSERT_TRUE(cam.Next(&f, 100));
  EXPECT_EQ(f.pixels(5, 3, 0), 1000u + 7u + 5u);
}

// What the negotiated fourcc says of the mosaic and its depth, for the recorder to write.
TEST(V4l2, RawFourccsStateTheirCfaAndBits) {
  EXPECT_EQ(V4l2Camera::RawFormatOfFourcc(V4L2_PIX_FMT_SRGGB12).cfa, "RGGB");
  EXPECT_EQ(V4l2Camera::RawFormatOfFourcc(V4L2_PIX_FMT_SRGGB12).bits, 12);
  EXPECT_EQ(V4l2Camera::RawFormatOfFourcc(V4L2_PIX_FMT_SGBRG8).cfa, "GBRG");
  EXPECT_EQ(V4l2Camera::RawFormatOfFourcc(V4L2_PIX_FMT_SBGGR16).cfa, "BGGR");
  EXPECT_EQ(V4l2Camera::RawFormatOfFourcc(V4L2_PIX_FMT_Y16).cfa, "");
  EXPECT_EQ(V4l2Camera::RawFormatOfFourcc(V4L2_PIX_FMT_Y16).bits, 16);
  EXPECT_EQ(V4l2Camera::RawFormatOfFourcc(V4L2_PIX_FMT_YUYV).bits, 0);
}

TEST(V4l2, AbsentAndUnsuitableDevicesAreNamed) {
  auto dev = std::make_shared<FakeUvc>();
  EXPECT_NE(test::ErrorOf([&] { V4l2Camera(dev, "/dev/video5", {}); }).find("v4l2:/dev/video5: cannot open: No such file"),
            std::string::npos);
  auto no_stream = std::make_shared<FakeUvc>(V4L2_PIX_FMT_YUYV, false);
  EXPECT_NE(test::ErrorOf([&] { V4l2Camera(no_stream, "/dev/video0", {}); }).find("does not stream"), std::string::npos);
  EXPECT_TRUE(no_stream->closed);
  // The real system calls, on a device this machine does not have.
  EXPECT_NE(test::ErrorOf([&] { V4l2Camera(SystemV4l2Ops(), "/dev/video99", {}); }).find("v4l2:/dev/video99: cannot open"),
            std::string::npos);
}

// The rig file's exposure, gain and crop offset go to the device's controls and selection, and
// are read back; a device without the control, a value outside its range, a driver that takes
// another value, or a crop it moves are each refused with the setting named.
TEST(V4l2, RigSettingsAreAppliedOrRefused) {
  auto dev = std::make_shared<FakeUvc>(V4L2_PIX_FMT_Y16);
  V4l2Request req;
  req.exposure_us = 2000;
  EXPECT_NE(test::ErrorOf([&] { V4l2Camera(dev, "/dev/video0", req); }).find("no control for exposure_us"), std::string::npos);
  dev->controls[V4L2_CID_EXPOSURE_AUTO] = {0, 3, V4L2_EXPOSURE_APERTURE_PRIORITY};
  dev->controls[V4L2_CID_EXPOSURE_ABSOLUTE] = {1, 10000, 156};
  dev->controls[V4L2_CID_GAIN] = {0, 255, 32};
  req.gain = 64;
  {
    V4l2Camera cam(dev, "/dev/video0", req);
    EXPECT_EQ(dev->controls[V4L2_CID_EXPOSURE_AUTO].value, V4L2_EXPOSURE_MANUAL);
    EXPECT_EQ(dev->controls[V4L2_CID_EXPOSURE_ABSOLUTE].value, 20);  // 100 us units
    EXPECT_EQ(dev->controls[V4L2_CID_GAIN].value, 64);
    EXPECT_DOUBLE_EQ(cam.exposure_us(), 2000);
  }
  req.gain = 300;
  EXPECT_NE(test::ErrorOf([&] { V4l2Camera(dev, "/dev/video0", req); }).find("gain 300 is outside the device's range [0, 255]"),
            std::string::npos);
  req.gain = 255;
  dev->clamp_writes = true;
  EXPECT_NE(test::ErrorOf([&] { V4l2Camera(dev, "/dev/video0", req); }).find("gain set to 255, the device reports 254"),
            std::string::npos);
  dev->clamp_writes = false;
  req.gain = 1.5;
  EXPECT_NE(test::ErrorOf([&] { V4l2Camera(dev, "/dev/video0", req); }).find("gain 1.5 is not an integer"), std::string::npos);

  V4l2Request crop;
  crop.left = 16;
  crop.top = 8;
  crop.width = 320;
  crop.height = 240;
  EXPECT_NE(test::ErrorOf([&] { V4l2Camera(dev, "/dev/video0", crop); }).find("the device cannot crop"), std::string::npos);
  dev->crop_step = 8;
  {
    V4l2Camera cam(dev, "/dev/video0", crop);
    EXPECT_EQ(dev->crop.left, 16);
    EXPECT_EQ(dev->crop.top, 8);
  }
  crop.left = 20;
  EXPECT_NE(test::ErrorOf([&] { V4l2Camera(dev, "/dev/video0", crop); }).find("the device crops (16, 8, 320, 240) instead"),
            std::string::npos);
  EXPECT_EQ(dev->mapped, 0);  // every refused open released what it had mapped
}

// An unplugged device (ENODEV on dequeue) is gone, not an exception: the recorder reports it
// as that sensor's loss and keeps the others.
TEST(V4l2, AnUnpluggedDeviceIsGone) {
  auto dev = std::make_shared<FakeUvc>(V4L2_PIX_FMT_Y16);
  V4l2Camera cam(dev, "/dev/video0", {});
  cam.Start();
  V4l2Frame f;
  ASSERT_TRUE(cam.Next(&f, 100));
  EXPECT_FALSE(cam.gone());
  dev->unplugged = true;
  EXPECT_FALSE(cam.Next(&f, 100));
  EXPECT_TRUE(cam.gone());
  EXPECT_FALSE(cam.Next(&f, 100));
}

}  // namespace
}  // namespace vbl::capture
