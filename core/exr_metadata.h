// What a vbl stage records in each EXR it writes: the standard OpenEXR attributes where they exist
// (ImfStandardAttributes.h) and vbl's own provenance attributes:
//   vbl:stage   the tool that wrote the file ("preprocess")
//   vbl:version the vbl version
//   vbl:params  JSON of the options that shaped the pixels (sorted keys: byte-stable)
//   vbl:inputs  JSON {path: content hash} of the inputs
// and the colour space's attributes (see Metadata::color_space).
// vbl:params and vbl:inputs are what the up-to-date check compares (core/up_to_date.h).
#pragma once

#include <nlohmann/json.hpp>

#include <map>
#include <optional>
#include <string>
#include <vector>

#include <OpenEXR/ImfForward.h>

namespace vbl {

struct Metadata {
  // OpenEXR envmap attribute: "latlong" or "cube"; absent for plain images.
  std::optional<std::string> envmap;
  // The OCIO colour space of the pixels (core/color_space.h). Empty: the working space, written
  // as `chromaticities` (OpenEXR's standard attribute), `oiio:ColorSpace` (the config's name, as
  // OpenImageIO reads it) and `colorInteropID` (the Color Interop Forum's ID, where it has one).
  // Another name is written as oiio:ColorSpace (with the rest where the config knows the space):
  // camera-native and raw data say so ("vbl - camera native", "raw").
  std::string color_space;
  std::optional<double> frames_per_second;
  // Frame number for the SMPTE timeCode attribute (needs frames_per_second).
  std::optional<int> timecode_frame;
  std::optional<std::string> capture_date;  // "YYYY:MM:DD hh:mm:ss", as OpenEXR's capDate
  std::optional<float> exposure_time_s;
  std::optional<std::string> camera_serial_number;
  // Carried from a plate into what is made of it (the composites): its own timecode
  // ("HH:MM:SS:FF", as `vbl info` shows it; it takes the place of timecode_frame's) and pixel
  // aspect ratio.
  std::optional<std::string> timecode;
  std::optional<float> pixel_aspect_ratio;
  std::string stage;
  nlohmann::json params = nlohmann::json::object();
  nlohmann::json inputs = nlohmann::json::object();
  std::map<std::string, std::string> extra;  // further string attributes ("vbl:sensor", ...)
};

// Adds every attribute of `meta` to `header` (vbl:version is filled in here).
void AddMetadata(const Metadata& meta, Imf::Header& header);

// One attribute of a header as text, for `vbl info`.
struct AttributeText {
  std::string name;
  std::string type;
  std::string value;
};
std::vector<AttributeText> DescribeAttributes(const Imf::Header& header);

// The string attribute `name` of header, if present.
std::optional<std::string> FindStringAttribute(const Imf::Header& header, const std::string& name);

}  // namespace vbl
