#include "core/exr_metadata.h"

#include "core/color_space.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <OpenEXR/ImfBoxAttribute.h>
#include <OpenEXR/ImfChannelListAttribute.h>
#include <OpenEXR/ImfChromaticitiesAttribute.h>
#include <OpenEXR/ImfCompressionAttribute.h>
#include <OpenEXR/ImfDoubleAttribute.h>
#include <OpenEXR/ImfFramesPerSecond.h>
#include <OpenEXR/ImfEnvmapAttribute.h>
#include <OpenEXR/ImfFloatAttribute.h>
#include <OpenEXR/ImfFloatVectorAttribute.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfIntAttribute.h>
#include <OpenEXR/ImfLineOrderAttribute.h>
#include <OpenEXR/ImfMatrixAttribute.h>
#include <OpenEXR/ImfRationalAttribute.h>
#include <OpenEXR/ImfStandardAttributes.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <OpenEXR/ImfStringVectorAttribute.h>
#include <OpenEXR/ImfTileDescriptionAttribute.h>
#include <OpenEXR/ImfTimeCodeAttribute.h>
#include <OpenEXR/ImfVecAttribute.h>

#include <cmath>
#include <cstdio>

#include "core/error.h"
#include "core/exr_compression.h"
#include "core/version.h"

namespace vbl {
namespace {

Imf::Rational FpsRational(double fps) {
  // NTSC rates as the exact ratios OpenEXR defines; others as n/1000.
  if (std::abs(fps - 23.976) < 1e-3) return Imf::fps_23_976();
  if (std::abs(fps - 29.97) < 1e-3) return Imf::fps_29_97();
  if (std::abs(fps - 59.94) < 1e-3) return Imf::fps_59_94();
  if (std::abs(fps - std::round(fps)) < 1e-9) return Imf::Rational(int(std::round(fps)), 1);
  return Imf::Rational(int(std::round(fps * 1000.0)), 1000);
}

Imf::TimeCode FrameTimeCode(int frame, double fps) {
  const int rate = std::max(1, int(std::round(fps)));
  const int f = std::max(0, frame);
  const int seconds_total = f / rate;
  return Imf::TimeCode((seconds_total / 3600) % 24, (seconds_total / 60) % 60, seconds_total % 60,
                       f % rate);
}

std::string BoxText(const Imath::Box2i& b) {
  return fmt::format("({}, {}) - ({}, {})", b.min.x, b.min.y, b.max.x, b.max.y);
}

// The colour space's attributes: its name always; chromaticities and the interop ID where the
// config knows the space (a name outside the config is written as given).
void AddColorSpace(const std::string& name, Imf::Header& header) {
  const ColorConfig& config = ColorConfig::Current();
  std::string space = name.empty() ? config.working() : name;
  bool known = true;
  try {
    space = config.Resolve(space);
  } catch (const Error&) {
    known = false;
  }
  header.insert("oiio:ColorSpace", Imf::StringAttribute(space));
  if (!known) return;
  if (const std::string id = config.InteropId(space); !id.empty()) header.insert("colorInteropID", Imf::StringAttribute(id));
  if (const std::optional<Chromaticities> c = config.ChromaticitiesOf(space)) {
    Imf::addChromaticities(header, Imf::Chromaticities(Imath::V2f(c->red[0], c->red[1]), Imath::V2f(c->green[0], c->green[1]),
                                                       Imath::V2f(c->blue[0], c->blue[1]), Imath::V2f(c->white[0], c->white[1])));
  }
}

}  // namespace

void AddMetadata(const Metadata& meta, Imf::Header& header) {
  AddColorSpace(meta.color_space, header);
  if (meta.envmap) {
    if (*meta.envmap == "latlong") {
      Imf::addEnvmap(header, Imf::ENVMAP_LATLONG);
    } else if (*meta.envmap == "cube") {
      Imf::addEnvmap(header, Imf::ENVMAP_CUBE);
    } else {
      Fail("unknown envmap kind '{}' (allowed: latlong, cube)", *meta.envmap);
    }
  }
  if (meta.frames_per_second) {
    Imf::addFramesPerSecond(header, FpsRational(*meta.frames_per_second));
    if (meta.timecode_frame && !meta.timecode) {
      Imf::addTimeCode(header, FrameTimeCode(*meta.timecode_frame, *meta.frames_per_second));
    }
  }
  if (meta.timecode) {
    int h = 0, m = 0, s = 0, f = 0;
    if (std::sscanf(meta.timecode->c_str(), "%d:%d:%d:%d", &h, &m, &s, &f) != 4 || h < 0 || h > 23 || m < 0 || m > 59 ||
        s < 0 || s > 59 || f < 0 || f > 59) {
      Fail("timecode '{}': expected HH:MM:SS:FF", *meta.timecode);
    }
    Imf::addTimeCode(header, Imf::TimeCode(h, m, s, f));
  }
  if (meta.pixel_aspect_ratio) header.pixelAspectRatio() = *meta.pixel_aspect_ratio;
  if (meta.capture_date) Imf::addCapDate(header, *meta.capture_date);
  if (meta.exposure_time_s) Imf::addExpTime(header, *meta.exposure_time_s);
  // OpenEXR 3.1 has no helper for this one (3.2 adds it); the attribute on disk is the same.
  if (meta.camera_serial_number) {
    header.insert("cameraSerialNumber", Imf::StringAttribute(*meta.camera_serial_number));
  }
  if (!meta.stage.empty()) header.insert("vbl:stage", Imf::StringAttribute(meta.stage));
  header.insert("vbl:version", Imf::StringAttribute(kVersion));
  header.insert("vbl:params", Imf::StringAttribute(meta.params.dump()));
  header.insert("vbl:inputs", Imf::StringAttribute(meta.inputs.dump()));
  for (const auto& [name, value] : meta.extra) header.insert(name, Imf::StringAttribute(value));
}

std::optional<std::string> FindStringAttribute(const Imf::Header& header,
                                               const std::string& name) {
  if (const auto* a = header.findTypedAttribute<Imf::StringAttribute>(name)) return a->value();
  return std::nullopt;
}

std::vector<AttributeText> DescribeAttributes(const Imf::Header& header) {
  std::vector<AttributeText> out;
  for (auto it = header.begin(); it != header.end(); ++it) {
    const Imf::Attribute& a = it.attribute();
    AttributeText t{it.name(), a.typeName(), ""};
    if (const auto* s = dynamic_cast<const Imf::StringAttribute*>(&a)) {
      t.value = s->value();
      if (t.name == "vbl:params" || t.name == "vbl:inputs") {
        // Pretty-print JSON; keep the raw text if it does not parse.
        const auto j = nlohmann::json::parse(t.value, nullptr, false);
        if (!j.is_discarded()) t.value = j.dump(2);
      }
    } else if (const auto* i = dynamic_cast<const Imf::IntAttribute*>(&a)) {
      t.value = std::to_string(i->value());
    } else if (const auto* f = dynamic_cast<const Imf::FloatAttribute*>(&a)) {
      t.value = fmt::format("{}", f->value());
    } else if (const auto* d = dynamic_cast<const Imf::DoubleAttribute*>(&a)) {
      t.value = fmt::format("{}", d->value());
    } else if (const auto* b = dynamic_cast<const Imf::Box2iAttribute*>(&a)) {
      t.value = BoxText(b->value());
    } else if (const auto* v2 = dynamic_cast<const Imf::V2fAttribute*>(&a)) {
      t.value = fmt::format("({}, {})", v2->value().x, v2->value().y);
    } else if (const auto* c = dynamic_cast<const Imf::CompressionAttribute*>(&a)) {
      t.value = CompressionName(c->value());
    } else if (const auto* e = dynamic_cast<const Imf::EnvmapAttribute*>(&a)) {
      t.value = e->value() == Imf::ENVMAP_LATLONG ? "latlong" : "cube";
    } else if (const auto* r = dynamic_cast<const Imf::RationalAttribute*>(&a)) {
      t.value = fmt::format("{}/{}", r->value().n, r->value().d);
    } else if (const auto* ch = dynamic_cast<const Imf::ChromaticitiesAttribute*>(&a)) {
      const auto& v = ch->value();
      t.value = fmt::format("red ({}, {}) green ({}, {}) blue ({}, {}) white ({}, {})", v.red.x,
                            v.red.y, v.green.x, v.green.y, v.blue.x, v.blue.y, v.white.x,
                            v.white.y);
    } else if (const auto* tc = dynamic_cast<const Imf::TimeCodeAttribute*>(&a)) {
      const auto& v = tc->value();
      t.value = fmt::format("{:02}:{:02}:{:02}:{:02}", v.hours(), v.minutes(), v.seconds(),
                            v.frame());
    } else if (const auto* lo = dynamic_cast<const Imf::LineOrderAttribute*>(&a)) {
      t.value = lo->value() == Imf::INCREASING_Y   ? "increasing y"
                : lo->value() == Imf::DECREASING_Y ? "decreasing y"
                                                   : "random y";
    } else if (const auto* td = dynamic_cast<const Imf::TileDescriptionAttribute*>(&a)) {
      const auto& v = td->value();
      t.value = fmt::format("{}x{} {}", v.xSize, v.ySize,
                            v.mode == Imf::ONE_LEVEL      ? "one level"
                            : v.mode == Imf::MIPMAP_LEVELS ? "mip-map"
                                                           : "rip-map");
    } else if (const auto* cl = dynamic_cast<const Imf::ChannelListAttribute*>(&a)) {
      std::vector<std::string> names;
      for (auto c2 = cl->value().begin(); c2 != cl->value().end(); ++c2) names.push_back(c2.name());
      t.value = fmt::format("{}", fmt::join(names, ", "));
    } else if (const auto* sv = dynamic_cast<const Imf::StringVectorAttribute*>(&a)) {
      t.value = fmt::format("[{}]", fmt::join(sv->value(), ", "));
    } else if (const auto* m = dynamic_cast<const Imf::M44fAttribute*>(&a)) {
      const auto& v = m->value();
      t.value = fmt::format("[{} {} {} {} | {} {} {} {} | {} {} {} {} | {} {} {} {}]", v[0][0],
                            v[0][1], v[0][2], v[0][3], v[1][0], v[1][1], v[1][2], v[1][3], v[2][0],
                            v[2][1], v[2][2], v[2][3], v[3][0], v[3][1], v[3][2], v[3][3]);
    } else {
      t.value = "(not shown)";
    }
    out.push_back(std::move(t));
  }
  return out;
}

}  // namespace vbl
