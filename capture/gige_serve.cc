#include "capture/gige_serve.h"

#include <arv.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>
#include <unistd.h>
#include <vector>

#include "capture/fake_camera_buffer.h"
#include "core/error.h"
#include "core/exr_read.h"
#include "core/raw_format.h"
#include "core/sequence.h"

namespace vbl::capture {
namespace {

struct Format {
  const char* name;
  ArvPixelFormat value;
};

// The integer formats a recorded take can have. Aravis's fake camera declares only the 8-bit
// ones and Mono16, so the others are added to its GenICam description (the pixel format is a
// plain register; the fill pattern writes the pixels).
constexpr Format kFormats[] = {
    {"Mono8", ARV_PIXEL_FORMAT_MONO_8},          {"Mono10", ARV_PIXEL_FORMAT_MONO_10},
    {"Mono12", ARV_PIXEL_FORMAT_MONO_12},        {"Mono14", ARV_PIXEL_FORMAT_MONO_14},
    {"Mono16", ARV_PIXEL_FORMAT_MONO_16},        {"BayerRG8", ARV_PIXEL_FORMAT_BAYER_RG_8},
    {"BayerGR8", ARV_PIXEL_FORMAT_BAYER_GR_8},   {"BayerGB8", ARV_PIXEL_FORMAT_BAYER_GB_8},
    {"BayerBG8", ARV_PIXEL_FORMAT_BAYER_BG_8},   {"BayerRG10", ARV_PIXEL_FORMAT_BAYER_RG_10},
    {"BayerGR10", ARV_PIXEL_FORMAT_BAYER_GR_10}, {"BayerGB10", ARV_PIXEL_FORMAT_BAYER_GB_10},
    {"BayerBG10", ARV_PIXEL_FORMAT_BAYER_BG_10}, {"BayerRG12", ARV_PIXEL_FORMAT_BAYER_RG_12},
    {"BayerGR12", ARV_PIXEL_FORMAT_BAYER_GR_12}, {"BayerGB12", ARV_PIXEL_FORMAT_BAYER_GB_12},
    {"BayerBG12", ARV_PIXEL_FORMAT_BAYER_BG_12}, {"BayerRG16", ARV_PIXEL_FORMAT_BAYER_RG_16},
    {"BayerGR16", ARV_PIXEL_FORMAT_BAYER_GR_16}, {"BayerGB16", ARV_PIXEL_FORMAT_BAYER_GB_16},
    {"BayerBG16", ARV_PIXEL_FORMAT_BAYER_BG_16},
};

std::string FormatName(const RawFormat& f, const std::string& path) {
  const int bits = f.bits == 0 ? 16 : f.bits;
  std::string name;
  if (f.cfa.empty()) {
    name = fmt::format("Mono{}", bits);
  } else {
    // RGGB -> BayerRG: GenICam names a Bayer format by its first two sites.
    name = fmt::format("Bayer{}{}", f.cfa.substr(0, 2), bits);
  }
  for (const Format& k : kFormats)
    if (name == k.name) return name;
  Fail("{}: {}-bit {} frames have no GigE Vision pixel format served here", path, bits, f.cfa.empty() ? "mono" : f.cfa);
}

ArvPixelFormat FormatValue(const std::string& name) {
  for (const Format& k : kFormats)
    if (name == k.name) return k.value;
  return ARV_PIXEL_FORMAT_MONO_16;
}

// The fake camera's own GenICam description with every format of kFormats in its PixelFormat
// enumeration, written to a file the GigE fake camera loads.
std::string WriteGenicam() {
  ArvFakeCamera* probe = arv_fake_camera_new("vbl-genicam");
  std::size_t size = 0;
  const char* xml = arv_fake_camera_get_genicam_xml(probe, &size);
  std::string text(xml, size);
  g_object_unref(probe);
  const std::size_t enumeration = text.find("<Enumeration Name=\"PixelFormat\"");
  const std::size_t end = enumeration == std::string::npos ? enumeration : text.find("<pValue>", enumeration);
  if (end == std::string::npos) Fail("Aravis's fake camera describes no PixelFormat enumeration: cannot serve raw formats");
  std::string entries;
  for (const Format& k : kFormats) {
    if (text.find(fmt::format("<EnumEntry Name=\"{}\"", k.name), enumeration) < end) continue;
    entries += fmt::format("<EnumEntry Name=\"{}\" NameSpace=\"Standard\"><Value>{}</Value></EnumEntry>\n\t\t", k.name,
                           std::uint32_t(k.value));
  }
  text.insert(end, entries);
  const std::string path = (std::filesystem::temp_directory_path() / fmt::format("vbl-genicam-{}.xml", getpid())).string();
  std::ofstream(path) << text;
  return path;
}

struct Take {
  std::vector<ImageU32> frames;
  RawFormat format;
  std::string path;
};

Take LoadTake(const std::string& raw) {
  const SequencePattern pattern = SequencePattern::Parse(raw);
  const std::vector<int> numbers = pattern.FramesOnDisk();
  if (numbers.empty()) Fail("{}: no frames on disk", raw);
  Take t;
  t.path = raw;
  for (int f : numbers) {
    const std::string path = pattern.PathFor(f);
    ExrReadOptions ro;
    ro.check_header = [&](const ExrPartInfo& p) {
      if (p.channels.size() != 1 || p.channels[0].type != Imf::UINT) Fail("{}: frame {}: not a raw (one UINT channel) frame", path, f);
      if (t.frames.empty()) t.format = RawFormatOf(p, path);
    };
    ExrImage img = ReadExr(path, ro);
    if (!t.frames.empty() && (img.uint_pixels.width() != t.frames[0].width() || img.uint_pixels.height() != t.frames[0].height())) {
      Fail("{}: frame {}: {}x{}, but the first frame is {}x{}", path, f, img.uint_pixels.width(), img.uint_pixels.height(),
           t.frames[0].width(), t.frames[0].height());
    }
    t.frames.push_back(std::move(img.uint_pixels));
  }
  return t;
}

struct Served {
  const Take* take;
  std::uint64_t next = 0;  // frames streamed since the server started
};

void Fill(ArvBuffer* buffer, void* data, guint32, guint32, ArvPixelFormat format) {
  auto* s = static_cast<Served*>(data);
  const ImageU32& img = s->take->frames[s->next++ % s->take->frames.size()];
  const std::size_t bytes = std::size_t(img.width()) * std::size_t(img.height()) * std::size_t(BytesPerPixel(format));
  WriteRawToBuffer(buffer, bytes, img, format);
}

}  // namespace

std::string ServedPixelFormat(const GigeServeOptions& o) {
  const SequencePattern pattern = SequencePattern::Parse(o.raw);
  const std::vector<int> numbers = pattern.FramesOnDisk();
  if (numbers.empty()) Fail("{}: no frames on disk", o.raw);
  const std::string first = pattern.PathFor(numbers[0]);
  const ExrFileInfo info = ReadExrInfo(first);
  if (info.parts.empty()) Fail("{}: no image part", first);
  return FormatName(RawFormatOf(info.parts[0], first), first);
}

void ServeGige(const GigeServeOptions& o, const std::atomic<bool>& stop) {
  if (o.address.empty() || o.serial.empty()) Fail("serve-gige needs an address and a serial");
  const Take take = LoadTake(o.raw);
  const std::string format = FormatName(take.format, o.raw);
  const std::string genicam = WriteGenicam();
  ArvGvFakeCamera* gv = arv_gv_fake_camera_new_full(o.address.c_str(), o.serial.c_str(), genicam.c_str());
  std::filesystem::remove(genicam);  // read once, when the camera was made
  if (!gv || !arv_gv_fake_camera_is_running(gv)) {
    if (gv) g_object_unref(gv);
    Fail("{}: cannot serve a GigE Vision camera there (no such address, or another camera holds it)", o.address);
  }
  ArvFakeCamera* camera = arv_gv_fake_camera_get_fake_camera(gv);
  const int w = take.frames[0].width(), h = take.frames[0].height();
  // The simulated sensor is the recorded frame; the client's region of interest picks it whole.
  arv_fake_camera_write_register(camera, ARV_FAKE_CAMERA_REGISTER_SENSOR_WIDTH, guint32(w));
  arv_fake_camera_write_register(camera, ARV_FAKE_CAMERA_REGISTER_SENSOR_HEIGHT, guint32(h));
  arv_fake_camera_write_register(camera, ARV_FAKE_CAMERA_REGISTER_WIDTH, guint32(w));
  arv_fake_camera_write_register(camera, ARV_FAKE_CAMERA_REGISTER_HEIGHT, guint32(h));
  arv_fake_camera_write_register(camera, ARV_FAKE_CAMERA_REGISTER_PIXEL_FORMAT, guint32(FormatValue(format)));
  Served served{&take};
  arv_fake_camera_set_fill_pattern(camera, &Fill, &served);
  spdlog::info("serving {} ({} frames, {}x{} {}) as aravis:Aravis-Fake-{} on {}", o.raw, take.frames.size(), w, h, format,
               o.serial, o.address);
  while (!stop) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  g_object_unref(gv);
}

}  // namespace vbl::capture
