// A V4L2 (UVC) capture device: format negotiation, mmap streaming with a ring of buffers
// (QBUF / DQBUF), and conversion through libv4lconvert of whatever the camera sends (YUYV,
// MJPEG, ...) to RGB24 — or, for raw formats the merge can use (GREY, Y16, 8/16-bit Bayer), the
// samples as they are. Every system call goes through V4l2Ops, so tests stand in for a device
// (this machine has none) and libv4lconvert talks to the same stand-in.
#pragma once

#include <sys/types.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/image.h"
#include "core/raw_format.h"

struct v4lconvert_data;  // libv4lconvert's converter (global namespace)

namespace vbl::capture {

class V4l2Ops {
 public:
  virtual ~V4l2Ops() = default;
  virtual int Open(const std::string& path) = 0;  // fd, or -1 with errno set
  virtual void Close(int fd) = 0;
  virtual int Ioctl(int fd, unsigned long request, void* arg) = 0;  // -1 with errno set
  virtual void* Mmap(std::size_t length, int fd, off_t offset) = 0;  // nullptr on failure
  virtual void Munmap(void* address, std::size_t length) = 0;
  virtual int Poll(int fd, int timeout_ms) = 0;  // > 0: a buffer is ready
};

// The real system calls.
std::shared_ptr<V4l2Ops> SystemV4l2Ops();

// What the rig file asks of the device. Each setting is applied through the V4L2 API (the
// selection API for the crop offset, controls for exposure and gain) and read back; a setting the
// device lacks, or a value outside its range, is an error naming the setting — a take is never
// recorded with a setting silently dropped.
struct V4l2Request {
  int width = 0, height = 0;  // 0: the device's current size
  std::uint32_t fourcc = 0;   // 0: the device's current format
  int buffers = 4;
  int left = 0, top = 0;      // crop offset on the sensor (VIDIOC_S_SELECTION, V4L2_SEL_TGT_CROP); 0, 0: not set
  double exposure_us = 0;     // > 0: manual exposure (V4L2_CID_EXPOSURE_AUTO = manual, EXPOSURE_ABSOLUTE in 100 us)
  double gain = -1;           // >= 0: V4L2_CID_GAIN, in the device's own units
};

struct V4l2Frame {
  ImageU32 pixels;            // 1 channel (raw formats) or 3 (converted RGB)
  std::uint32_t sequence = 0;
  std::uint64_t timestamp_ns = 0;
  bool complete = true;       // V4L2_BUF_FLAG_ERROR clear
};

class V4l2Camera {
 public:
  V4l2Camera(std::shared_ptr<V4l2Ops> ops, const std::string& path, const V4l2Request& request);
  ~V4l2Camera();
  V4l2Camera(const V4l2Camera&) = delete;
  V4l2Camera& operator=(const V4l2Camera&) = delete;

  void Start();
  // The next frame within timeout_ms; false on a timeout.
  bool Next(V4l2Frame* frame, int timeout_ms);
  void Stop();

  int width() const { return width_; }
  int height() const { return height_; }
  std::uint32_t fourcc() const { return fourcc_; }
  bool converted() const { return convert_; }  // through libv4lconvert to RGB24
  int buffer_count() const { return int(buffers_.size()); }
  // The exposure the device took, in microseconds (0 where none was asked).
  double exposure_us() const { return exposure_us_; }
  // True once the device went away (ENODEV: unplugged, driver unbound): no frame will come.
  bool gone() const { return gone_; }
  static std::string FourccName(std::uint32_t fourcc);
  // The CFA and bit depth a raw fourcc states (SRGGB12: RGGB, 12 bits); empty for converted ones.
  static RawFormat RawFormatOfFourcc(std::uint32_t fourcc);

 private:
  std::shared_ptr<V4l2Ops> ops_;
  std::string path_;
  int fd_ = -1;
  int width_ = 0, height_ = 0;
  std::uint32_t fourcc_ = 0, bytes_per_line_ = 0, image_size_ = 0;
  bool convert_ = false, streaming_ = false, gone_ = false;
  double exposure_us_ = 0;
  void ApplyCrop(const V4l2Request& request);
  void ApplyControls(const V4l2Request& request);
  // Sets an integer control within its range and reads it back; `what` names the rig field.
  void SetControl(std::uint32_t id, std::int64_t value, const char* what);
  struct Buffer {
    void* start = nullptr;
    std::size_t length = 0;
  };
  std::vector<Buffer> buffers_;
  ::v4lconvert_data* converter_ = nullptr;
  std::vector<std::uint8_t> rgb_;
};

}  // namespace vbl::capture
