#include "capture/v4l2_camera.h"

#include <fcntl.h>
#include <libv4l-plugin.h>
#include <libv4lconvert.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>

#include "core/error.h"

namespace vbl::capture {
namespace {

class SystemOps : public V4l2Ops {
 public:
  int Open(const std::string& path) override { return ::open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC); }
  void Close(int fd) override { ::close(fd); }
  int Ioctl(int fd, unsigned long request, void* arg) override {
    int r;
    do {
      r = ::ioctl(fd, request, arg);
    } while (r == -1 && errno == EINTR);
    return r;
  }
  void* Mmap(std::size_t length, int fd, off_t offset) override {
    void* p = ::mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_SHARED, fd, offset);
    return p == MAP_FAILED ? nullptr : p;
  }
  void Munmap(void* address, std::size_t length) override { ::munmap(address, length); }
  int Poll(int fd, int timeout_ms) override {
    pollfd p{fd, POLLIN, 0};
    return ::poll(&p, 1, timeout_ms);
  }
};

// libv4lconvert asks the device about its formats through these, so it talks to the same ops.
int OpsIoctl(void* priv, int fd, unsigned long request, void* arg) {
  return static_cast<V4l2Ops*>(priv)->Ioctl(fd, request, arg);
}
ssize_t OpsRead(void*, int, void*, size_t) {
  errno = ENOSYS;
  return -1;
}
ssize_t OpsWrite(void*, int, const void*, size_t) {
  errno = ENOSYS;
  return -1;
}
const libv4l_dev_ops kDevOps = {nullptr, nullptr, &OpsIoctl, &OpsRead, &OpsWrite, nullptr, nullptr, nullptr, nullptr, nullptr, nullptr, nullptr};

// Formats kept as they are (the samples the merge wants), with their bytes per sample.
int RawBytes(std::uint32_t f) {
  switch (f) {
    case V4L2_PIX_FMT_GREY:
    case V4L2_PIX_FMT_SRGGB8:
    case V4L2_PIX_FMT_SBGGR8:
    case V4L2_PIX_FMT_SGRBG8:
    case V4L2_PIX_FMT_SGBRG8:
      return 1;
    case V4L2_PIX_FMT_Y16:
    case V4L2_PIX_FMT_SRGGB12:
    case V4L2_PIX_FMT_SBGGR12:
    case V4L2_PIX_FMT_SGRBG12:
    case V4L2_PIX_FMT_SGBRG12:
    case V4L2_PIX_FMT_SRGGB16:
    case V4L2_PIX_FMT_SBGGR16:
    case V4L2_PIX_FMT_SGRBG16:
    case V4L2_PIX_FMT_SGBRG16:
      return 2;
    default:
      return 0;
  }
}

}  // namespace

std::shared_ptr<V4l2Ops> SystemV4l2Ops() { return std::make_shared<SystemOps>(); }

RawFormat V4l2Camera::RawFormatOfFourcc(std::uint32_t f) {
  switch (f) {
    case V4L2_PIX_FMT_SRGGB8: return {"RGGB", 8};
    case V4L2_PIX_FMT_SBGGR8: return {"BGGR", 8};
    case V4L2_PIX_FMT_SGRBG8: return {"GRBG", 8};
    case V4L2_PIX_FMT_SGBRG8: return {"GBRG", 8};
    case V4L2_PIX_FMT_SRGGB12: return {"RGGB", 12};
    case V4L2_PIX_FMT_SBGGR12: return {"BGGR", 12};
    case V4L2_PIX_FMT_SGRBG12: return {"GRBG", 12};
    case V4L2_PIX_FMT_SGBRG12: return {"GBRG", 12};
    case V4L2_PIX_FMT_SRGGB16: return {"RGGB", 16};
    case V4L2_PIX_FMT_SBGGR16: return {"BGGR", 16};
    case V4L2_PIX_FMT_SGRBG16: return {"GRBG", 16};
    case V4L2_PIX_FMT_SGBRG16: return {"GBRG", 16};
    case V4L2_PIX_FMT_GREY: return {"", 8};
    case V4L2_PIX_FMT_Y16: return {"", 16};
    default: return {};  // converted (YUYV, MJPEG): no mosaic to speak of
  }
}

std::string V4l2Camera::FourccName(std::uint32_t f) {
  std::string s;
  for (int i = 0; i < 4; ++i) s += char((f >> (8 * i)) & 0xff);
  return s;
}

V4l2Camera::V4l2Camera(std::shared_ptr<V4l2Ops> ops, const std::string& path, const V4l2Request& req)
    : ops_(std::move(ops)), path_(path) {
  fd_ = ops_->Open(path);
  if (fd_ < 0) Fail("v4l2:{}: cannot open: {}", path, std::strerror(errno));
  try {
    v4l2_capability cap{};
    if (ops_->Ioctl(fd_, VIDIOC_QUERYCAP, &cap) < 0) Fail("v4l2:{}: not a V4L2 device ({})", path, std::strerror(errno));
    const std::uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
    if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) Fail("v4l2:{}: not a video capture device", path);
    if (!(caps & V4L2_CAP_STREAMING)) Fail("v4l2:{}: does not stream (no mmap I/O)", path);
    ApplyCrop(req);
    v4l2_format fmt{};
    fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (ops_->Ioctl(fd_, VIDIOC_G_FMT, &fmt) < 0) Fail("v4l2:{}: VIDIOC_G_FMT: {}", path, std::strerror(errno));
    if (req.width > 0) fmt.fmt.pix.width = std::uint32_t(req.width);
    if (req.height > 0) fmt.fmt.pix.height = std::uint32_t(req.height);
    if (req.fourcc) fmt.fmt.pix.pixelformat = req.fourcc;
    fmt.fmt.pix.field = V4L2_FIELD_NONE;
    if (ops_->Ioctl(fd_, VIDIOC_S_FMT, &fmt) < 0) Fail("v4l2:{}: VIDIOC_S_FMT: {}", path, std::strerror(errno));
    // The driver answers with what it can do: that is the format from now on.
    width_ = int(fmt.fmt.pix.width);
    height_ = int(fmt.fmt.pix.height);
    fourcc_ = fmt.fmt.pix.pixelformat;
    bytes_per_line_ = fmt.fmt.pix.bytesperline;
    image_size_ = fmt.fmt.pix.sizeimage;
    if ((req.width > 0 && req.width != width_) || (req.height > 0 && req.height != height_) ||
        (req.fourcc && req.fourcc != fourcc_)) {
      spdlog::warn("v4l2:{}: asked {}x{} {}, the device gives {}x{} {}", path, req.width, req.height, FourccName(req.fourcc),
                   width_, height_, FourccName(fourcc_));
    }
    ApplyControls(req);
    convert_ = RawBytes(fourcc_) == 0;
    if (convert_) {
      converter_ = v4lconvert_create_with_dev_ops(fd_, ops_.get(), &kDevOps);
      if (!converter_) Fail("v4l2:{}: libv4lconvert cannot handle {}", path, FourccName(fourcc_));
      rgb_.resize(std::size_t(width_) * std::size_t(height_) * 3);
    }
    v4l2_requestbuffers rb{};
    rb.count = std::uint32_t(std::max(2, req.buffers));
    rb.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    rb.memory = V4L2_MEMORY_MMAP;
    if (ops_->Ioctl(fd_, VIDIOC_REQBUFS, &rb) < 0) Fail("v4l2:{}: VIDIOC_REQBUFS: {}", path, std::strerror(errno));
    if (rb.count < 2) Fail("v4l2:{}: only {} buffer(s) granted; streaming needs 2", path, rb.count);
    for (std::uint32_t i = 0; i < rb.count; ++i) {
      v4l2_buffer b{};
      b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b.memory = V4L2_MEMORY_MMAP;
      b.index = i;
      if (ops_->Ioctl(fd_, VIDIOC_QUERYBUF, &b) < 0) Fail("v4l2:{}: VIDIOC_QUERYBUF {}: {}", path, i, std::strerror(errno));
      void* p = ops_->Mmap(b.length, fd_, off_t(b.m.offset));
      if (!p) Fail("v4l2:{}: cannot map buffer {}: {}", path, i, std::strerror(errno));
      buffers_.push_back({p, b.length});
    }
  } catch (...) {
    for (auto& b : buffers_) ops_->Munmap(b.start, b.length);
    if (converter_) v4lconvert_destroy(converter_);
    ops_->Close(fd_);
    throw;
  }
}

void V4l2Camera::ApplyCrop(const V4l2Request& req) {
  if (req.left == 0 && req.top == 0) return;
  if (req.left < 0 || req.top < 0) Fail("v4l2:{}: roi offset ({}, {}) is negative", path_, req.left, req.top);
  if (req.width <= 0 || req.height <= 0) {
    Fail("v4l2:{}: roi offset ({}, {}) needs the roi's width and height too", path_, req.left, req.top);
  }
  v4l2_selection sel{};
  sel.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  sel.target = V4L2_SEL_TGT_CROP;
  sel.r = {req.left, req.top, std::uint32_t(req.width), std::uint32_t(req.height)};
  if (ops_->Ioctl(fd_, VIDIOC_S_SELECTION, &sel) < 0) {
    Fail("v4l2:{}: roi offset ({}, {}): the device cannot crop (VIDIOC_S_SELECTION: {}); set roi to 0, 0, w, h", path_,
         req.left, req.top, std::strerror(errno));
  }
  // The driver answers with the rectangle it took: anything else than asked is refused.
  if (sel.r.left != req.left || sel.r.top != req.top || int(sel.r.width) != req.width || int(sel.r.height) != req.height) {
    Fail("v4l2:{}: roi ({}, {}, {}, {}): the device crops ({}, {}, {}, {}) instead", path_, req.left, req.top, req.width,
         req.height, sel.r.left, sel.r.top, sel.r.width, sel.r.height);
  }
}

void V4l2Camera::SetControl(std::uint32_t id, std::int64_t value, const char* what) {
  v4l2_queryctrl q{};
  q.id = id;
  if (ops_->Ioctl(fd_, VIDIOC_QUERYCTRL, &q) < 0 || (q.flags & V4L2_CTRL_FLAG_DISABLED)) {
    Fail("v4l2:{}: the device has no control for {} (set it to the rig file's 'as the camera is' value)", path_, what);
  }
  if (value < q.minimum || value > q.maximum) {
    Fail("v4l2:{}: {} {} is outside the device's range [{}, {}]", path_, what, value, q.minimum, q.maximum);
  }
  v4l2_control c{id, std::int32_t(value)};
  if (ops_->Ioctl(fd_, VIDIOC_S_CTRL, &c) < 0) Fail("v4l2:{}: cannot set {} to {}: {}", path_, what, value, std::strerror(errno));
  v4l2_control back{id, 0};
  if (ops_->Ioctl(fd_, VIDIOC_G_CTRL, &back) < 0) Fail("v4l2:{}: cannot read {} back: {}", path_, what, std::strerror(errno));
  if (back.value != c.value) Fail("v4l2:{}: {} set to {}, the device reports {}", path_, what, value, back.value);
}

void V4l2Camera::ApplyControls(const V4l2Request& req) {
  if (req.exposure_us > 0) {
    // EXPOSURE_ABSOLUTE counts 100 us; auto exposure off first, or the driver ignores it.
    const std::int64_t units = std::llround(req.exposure_us / 100.0);
    if (units < 1) Fail("v4l2:{}: exposure_us {} is below the V4L2 unit of 100 us", path_, req.exposure_us);
    SetControl(V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL, "exposure_us (manual exposure mode)");
    SetControl(V4L2_CID_EXPOSURE_ABSOLUTE, units, "exposure_us");
    exposure_us_ = double(units) * 100.0;
    if (std::abs(exposure_us_ - req.exposure_us) > 1e-6 * req.exposure_us) {
      spdlog::warn("v4l2:{}: exposure_us {} rounded to the V4L2 step: {} us", path_, req.exposure_us, exposure_us_);
    }
  }
  if (req.gain >= 0) {
    const std::int64_t g = std::llround(req.gain);
    if (std::abs(double(g) - req.gain) > 1e-9) Fail("v4l2:{}: gain {} is not an integer (V4L2_CID_GAIN is)", path_, req.gain);
    SetControl(V4L2_CID_GAIN, g, "gain");
  }
}

V4l2Camera::~V4l2Camera() {
  Stop();
  for (auto& b : buffers_) ops_->Munmap(b.start, b.length);
  if (converter_) v4lconvert_destroy(converter_);
  if (fd_ >= 0) ops_->Close(fd_);
}

void V4l2Camera::Start() {
  for (std::uint32_t i = 0; i < buffers_.size(); ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (ops_->Ioctl(fd_, VIDIOC_QBUF, &b) < 0) Fail("v4l2:{}: VIDIOC_QBUF: {}", path_, std::strerror(errno));
  }
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (ops_->Ioctl(fd_, VIDIOC_STREAMON, &type) < 0) Fail("v4l2:{}: VIDIOC_STREAMON: {}", path_, std::strerror(errno));
  streaming_ = true;
}

bool V4l2Camera::Next(V4l2Frame* out, int timeout_ms) {
  if (!streaming_ || ops_->Poll(fd_, timeout_ms) <= 0) return false;
  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.memory = V4L2_MEMORY_MMAP;
  if (ops_->Ioctl(fd_, VIDIOC_DQBUF, &b) < 0) {
    if (errno == EAGAIN) return false;
    if (errno == ENODEV) {  // unplugged: a loss the recorder reports, not an error to throw
      gone_ = true;
      streaming_ = false;
      return false;
    }
    Fail("v4l2:{}: VIDIOC_DQBUF: {}", path_, std::strerror(errno));
  }
  if (b.index >= buffers_.size()) Fail("v4l2:{}: the device returned buffer {} of {}", path_, b.index, buffers_.size());
  const auto* data = static_cast<const std::uint8_t*>(buffers_[b.index].start);
  out->sequence = b.sequence;
  out->timestamp_ns = std::uint64_t(b.timestamp.tv_sec) * 1000000000ull + std::uint64_t(b.timestamp.tv_usec) * 1000ull;
  out->complete = !(b.flags & V4L2_BUF_FLAG_ERROR);
  if (convert_) {
    v4l2_format src{}, dst{};
    src.type = dst.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    src.fmt.pix.width = dst.fmt.pix.width = std::uint32_t(width_);
    src.fmt.pix.height = dst.fmt.pix.height = std::uint32_t(height_);
    src.fmt.pix.pixelformat = fourcc_;
    src.fmt.pix.bytesperline = bytes_per_line_;
    src.fmt.pix.sizeimage = image_size_;
    src.fmt.pix.field = dst.fmt.pix.field = V4L2_FIELD_NONE;
    dst.fmt.pix.pixelformat = V4L2_PIX_FMT_RGB24;
    dst.fmt.pix.bytesperline = std::uint32_t(width_) * 3;
    dst.fmt.pix.sizeimage = std::uint32_t(rgb_.size());
    const int n = v4lconvert_convert(converter_, &src, &dst, const_cast<std::uint8_t*>(data), int(b.bytesused), rgb_.data(),
                                     int(rgb_.size()));
    out->pixels = ImageU32(width_, height_, 3, 0u);
    if (n < int(rgb_.size())) {
      spdlog::warn("v4l2:{}: frame {}: conversion failed: {}", path_, b.sequence, v4lconvert_get_error_message(converter_));
      out->complete = false;
    } else {
      std::uint32_t* px = out->pixels.pixels().data();
      for (std::size_t i = 0; i < rgb_.size(); ++i) px[i] = rgb_[i];
    }
  } else {
    const int bpp = RawBytes(fourcc_);
    out->pixels = ImageU32(width_, height_, 1, 0u);
    const std::size_t stride = bytes_per_line_ ? bytes_per_line_ : std::size_t(width_) * std::size_t(bpp);
    if (std::size_t(b.bytesused) < stride * std::size_t(height_)) out->complete = false;
    for (int y = 0; y < height_ && out->complete; ++y)
      for (int x = 0; x < width_; ++x) {
        const std::uint8_t* p = data + std::size_t(y) * stride + std::size_t(x) * std::size_t(bpp);
        out->pixels(x, y, 0) = bpp == 1 ? p[0] : std::uint32_t(p[0]) | (std::uint32_t(p[1]) << 8);
      }
  }
  if (ops_->Ioctl(fd_, VIDIOC_QBUF, &b) < 0) {
    if (errno != ENODEV) Fail("v4l2:{}: VIDIOC_QBUF: {}", path_, std::strerror(errno));
    gone_ = true;  // this frame arrived whole; the next Next() reports nothing more
    streaming_ = false;
  }
  return true;
}

void V4l2Camera::Stop() {
  if (!streaming_) return;
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  ops_->Ioctl(fd_, VIDIOC_STREAMOFF, &type);
  streaming_ = false;
}

}  // namespace vbl::capture
