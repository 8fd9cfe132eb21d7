#include "core/color_space.h"

#include <OpenColorIO/OpenColorIO.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <mutex>

#include "core/error.h"
#include "core/tool_paths.h"

namespace OCIO = OCIO_NAMESPACE;

namespace vbl {
namespace {

std::mutex settings_mutex;
ColorSettings& Settings() {
  static ColorSettings s;
  return s;
}

// The known linear spaces, by what their conversion to ACES2065-1 does.
enum class Known { kRec709, kAp1, kAp0, kData, kOther };

// Linear Rec.709 -> ACES2065-1 by OCIO's built-in transforms (Bradford, D65 to the ACES white).
OCIO::TransformRcPtr Rec709ToAp0() {
  auto g = OCIO::GroupTransform::Create();
  auto to_ap1 = OCIO::BuiltinTransform::Create();
  to_ap1->setStyle("UTILITY - ACES-AP1_to_LINEAR-REC709_BFD");
  to_ap1->setDirection(OCIO::TRANSFORM_DIR_INVERSE);
  auto to_ap0 = OCIO::BuiltinTransform::Create();
  to_ap0->setStyle("ACEScg_to_ACES2065-1");
  g->appendTransform(to_ap1);
  g->appendTransform(to_ap0);
  return g;
}

OCIO::TransformRcPtr SrgbDecode() {
  auto e = OCIO::ExponentWithLinearTransform::Create();
  e->setGamma({2.4, 2.4, 2.4, 1.0});
  e->setOffset({0.055, 0.055, 0.055, 0.0});
  return e;
}

Chromaticities TableChromaticities(Known k) {
  switch (k) {
    case Known::kRec709: return {{0.64f, 0.33f}, {0.30f, 0.60f}, {0.15f, 0.06f}, {0.3127f, 0.3290f}};
    case Known::kAp1: return {{0.713f, 0.293f}, {0.165f, 0.830f}, {0.128f, 0.044f}, {0.32168f, 0.33767f}};
    default: return {{0.7347f, 0.2653f}, {0.0f, 1.0f}, {0.0001f, -0.0770f}, {0.32168f, 0.33767f}};
  }
}

// Whether two processors agree on a few test colours (linear spaces: a matrix is settled by them).
bool SameOn(const OCIO::ConstCPUProcessorRcPtr& a, const OCIO::ConstCPUProcessorRcPtr& b, float tolerance) {
  const float tests[][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0.18f, 0.18f, 0.18f}, {4, 2, 0.5f}, {0.01f, 0.5f, 2}};
  for (const auto& t : tests) {
    float pa[3] = {t[0], t[1], t[2]}, pb[3] = {t[0], t[1], t[2]};
    a->applyRGB(pa);
    b->applyRGB(pb);
    for (int c = 0; c < 3; ++c)
      if (!(std::fabs(pa[c] - pb[c]) <= tolerance * (1 + std::fabs(pb[c])))) return false;
  }
  return true;
}

bool IsIdentityOn(const OCIO::ConstCPUProcessorRcPtr& p) {
  const float tests[][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0.18f, 0.18f, 0.18f}, {4, 2, 0.5f}, {0.01f, 0.5f, 2}, {0, 0, 0}};
  for (const auto& t : tests) {
    float v[3] = {t[0], t[1], t[2]};
    p->applyRGB(v);
    for (int c = 0; c < 3; ++c)
      if (!(std::fabs(v[c] - t[c]) <= 1e-6f * (1 + std::fabs(t[c])))) return false;
  }
  return true;
}

}  // namespace

void SetColorSettings(const ColorSettings& settings) {
  std::lock_guard<std::mutex> lock(settings_mutex);
  Settings() = settings;
}

const ColorSettings& CurrentColorSettings() { return Settings(); }

void ColorConversion::Apply(float* rgb) const {
  if (cpu_) static_cast<const OCIO::CPUProcessor*>(cpu_.get())->applyRGB(rgb);
}

void ColorConversion::Apply(ImageView<float> image) const {
  if (!cpu_ || image.channels() < 3) return;
  const auto* p = static_cast<const OCIO::CPUProcessor*>(cpu_.get());
  for (int y = 0; y < image.height(); ++y) {
    // OCIO applies a packed row with the image's channel stride (alpha and extra channels kept).
    OCIO::PackedImageDesc row(image.Row(y), image.width(), 1, image.channels());
    p->apply(row);
  }
}

std::optional<std::array<float, 9>> ColorConversion::Matrix() const {
  std::array<float, 9> m{1, 0, 0, 0, 1, 0, 0, 0, 1};
  if (!cpu_) return m;
  for (int j = 0; j < 3; ++j) {
    float v[3] = {0, 0, 0};
    v[j] = 1;
    Apply(v);
    for (int i = 0; i < 3; ++i) m[std::size_t(3 * i + j)] = v[i];
  }
  // Linear: the matrix predicts other colours, scaled and mixed.
  const float tests[][3] = {{0.18f, 0.5f, 2}, {4, 0.01f, 0.7f}, {0.02f, 0.02f, 0.02f}};
  for (const auto& t : tests) {
    float v[3] = {t[0], t[1], t[2]};
    Apply(v);
    for (int i = 0; i < 3; ++i) {
      const float predicted = m[std::size_t(3 * i)] * t[0] + m[std::size_t(3 * i + 1)] * t[1] + m[std::size_t(3 * i + 2)] * t[2];
      if (!(std::fabs(predicted - v[i]) <= 1e-4f * (1 + std::fabs(v[i])))) return std::nullopt;
    }
  }
  return m;
}

std::string InputColorSpace(const std::string& given, bool exr, const std::string& file_space) {
  const ColorConfig& config = ColorConfig::Current();
  if (!given.empty()) return config.Resolve(given);
  if (exr && !file_space.empty()) {
    try {
      return config.Resolve(file_space);
    } catch (const Error&) {
      // A name outside this config ("plate camera native"): taken as the working space.
    }
  }
  return exr ? config.working() : std::string(kLinearRec709);
}

struct ColorConfig::Impl {
  OCIO::ConstConfigRcPtr config;
  std::mutex mutex;
  std::map<std::string, Known> known;  // by resolved name

  OCIO::ConstCPUProcessorRcPtr Cpu(const OCIO::ConstTransformRcPtr& t) const {
    return config->getProcessor(t)->getOptimizedCPUProcessor(OCIO::OPTIMIZATION_DEFAULT);
  }
  bool HasAcesInterchange() const { return config->getColorSpace("aces_interchange") != nullptr; }
  // A transform from `from` to `to`: config names, or kLinearRec709 / kSrgbRec709 (through
  // ACES2065-1 by the built-in transforms, and the config's aces_interchange role).
  OCIO::TransformRcPtr From(const std::string& from, const std::string& to) const {
    const bool builtin_from = from == kLinearRec709 || from == kSrgbRec709;
    const bool builtin_to = to == kLinearRec709 || to == kSrgbRec709;
    if (!builtin_from && !builtin_to) {
      auto t = OCIO::ColorSpaceTransform::Create();
      t->setSrc(from.c_str());
      t->setDst(to.c_str());
      return t;
    }
    if (!HasAcesInterchange()) {
      Fail("{}: the OCIO config has no aces_interchange role, so {} images cannot be converted", config->getName(),
           builtin_from ? from : to);
    }
    auto g = OCIO::GroupTransform::Create();
    if (from == kSrgbRec709) g->appendTransform(SrgbDecode());
    if (builtin_from) {
      g->appendTransform(Rec709ToAp0());
    } else {
      auto out = OCIO::ColorSpaceTransform::Create();
      out->setSrc(from.c_str());
      out->setDst("aces_interchange");
      g->appendTransform(out);
    }
    if (builtin_to) {
      auto back = Rec709ToAp0();
      back->setDirection(OCIO::TRANSFORM_DIR_INVERSE);
      g->appendTransform(back);
      if (to == kSrgbRec709) {
        auto encode = SrgbDecode();
        encode->setDirection(OCIO::TRANSFORM_DIR_INVERSE);
        g->appendTransform(encode);
      }
    } else {
      auto into = OCIO::ColorSpaceTransform::Create();
      into->setSrc("aces_interchange");
      into->setDst(to.c_str());
      g->appendTransform(into);
    }
    return g;
  }
  Known Identify(const std::string& space) {
    std::lock_guard<std::mutex> lock(mutex);
    if (const auto it = known.find(space); it != known.end()) return it->second;
    Known k = Known::kOther;
    const OCIO::ConstColorSpaceRcPtr cs = config->getColorSpace(space.c_str());
    if (cs && cs->isData()) {
      k = Known::kData;
    } else if (cs && HasAcesInterchange()) {
      try {
        auto t = OCIO::ColorSpaceTransform::Create();
        t->setSrc(space.c_str());
        t->setDst("aces_interchange");
        const auto to_ap0 = Cpu(t);
        const auto identity = Cpu(OCIO::MatrixTransform::Create());
        if (SameOn(to_ap0, identity, 1e-4f)) {
          k = Known::kAp0;
        } else {
          auto ap1 = OCIO::BuiltinTransform::Create();
          ap1->setStyle("ACEScg_to_ACES2065-1");
          if (SameOn(to_ap0, Cpu(ap1), 1e-3f)) k = Known::kAp1;
          else if (SameOn(to_ap0, Cpu(Rec709ToAp0()), 1e-3f)) k = Known::kRec709;
        }
      } catch (const OCIO::Exception& e) {
        // A space whose transform needs a file that is not there (vbl - camera native before
        // vbl-calibrate color wrote calib/color.clf): named, not identified.
        spdlog::debug("{}: cannot identify '{}': {}", config->getName(), space, e.what());
      }
    }
    known[space] = k;
    return k;
  }
};

std::string ShippedOcioConfig() {
  namespace fs = std::filesystem;
  const fs::path beside = ToolFolder().parent_path() / "share" / "vbl" / "ocio" / "config.ocio";
  std::error_code ec;
  if (fs::exists(beside, ec)) return beside.string();
#ifdef VBL_SOURCE_DIR
  const fs::path source = fs::path(VBL_SOURCE_DIR) / "core" / "ocio" / "config.ocio";
  if (fs::exists(source, ec)) return source.string();
#endif
  return beside.string();
}

const ColorConfig& ColorConfig::Current() {
  static const ColorConfig config = [] {
    ColorSettings s;
    {
      std::lock_guard<std::mutex> lock(settings_mutex);
      s = Settings();
    }
    if (s.working.empty()) {
      const char* env = std::getenv("VBL_WORKING_SPACE");  // a parent run's --working-space
      if (env) s.working = env;
    }
    return ColorConfig(s.config, s.working);
  }();
  return config;
}

ColorConfig::ColorConfig(const std::string& path, const std::string& working) : impl_(std::make_unique<Impl>()) {
  source_ = path;
  if (source_.empty()) {
    const char* env = std::getenv("OCIO");
    source_ = env && *env ? env : ShippedOcioConfig();
  }
  try {
    impl_->config = OCIO::Config::CreateFromFile(source_.c_str());
    impl_->config->validate();
  } catch (const OCIO::Exception& e) {
    Fail("{}: cannot use this OCIO config: {}", source_, e.what());
  }
  working_ = Resolve(working.empty() ? std::string("scene_linear") : working, "working space");
  if (IsData(working_)) Fail("{}: the working space '{}' is data, not colour", source_, working_);
}

ColorConfig::~ColorConfig() = default;

std::string ColorConfig::Resolve(const std::string& name, const std::string& what) const {
  if (name == kLinearRec709 || name == kSrgbRec709) return name;
  if (const OCIO::ConstColorSpaceRcPtr cs = impl_->config->getColorSpace(name.c_str())) return cs->getName();
  std::string names;
  for (const std::string& s : Spaces()) names += (names.empty() ? "" : ", ") + s;
  Fail("{}: no {} '{}' in this OCIO config (it has: {})", source_, what, name, names);
}

bool ColorConfig::IsData(const std::string& space) const {
  const OCIO::ConstColorSpaceRcPtr cs = impl_->config->getColorSpace(space.c_str());
  return cs && cs->isData();
}

std::vector<std::string> ColorConfig::Spaces() const {
  std::vector<std::string> out;
  for (int i = 0; i < impl_->config->getNumColorSpaces(); ++i) out.push_back(impl_->config->getColorSpaceNameByIndex(i));
  return out;
}

ColorConversion ColorConfig::Conversion(const std::string& from, const std::string& to) const {
  const std::string a = Resolve(from), b = Resolve(to);
  ColorConversion c;
  if (a == b || IsData(a) || IsData(b)) return c;
  try {
    auto cpu = impl_->Cpu(impl_->From(a, b));
    if (IsIdentityOn(cpu)) return c;  // e.g. linear Rec.709 into a working space that is it
    c.cpu_ = cpu;  // OCIO's RcPtr is a std::shared_ptr; Apply casts it back
  } catch (const OCIO::Exception& e) {
    Fail("{}: cannot convert '{}' to '{}': {}", source_, a, b, e.what());
  }
  return c;
}

std::string ColorConfig::DefaultDisplay() const { return impl_->config->getDefaultDisplay(); }
std::string ColorConfig::DefaultView(const std::string& display) const { return impl_->config->getDefaultView(display.c_str()); }

ColorConversion ColorConfig::ToDisplay(const std::string& from, const std::string& display_in, const std::string& view_in) const {
  const ColorSettings& s = CurrentColorSettings();
  const std::string display = !display_in.empty() ? display_in : !s.display.empty() ? s.display : DefaultDisplay();
  const std::string view = !view_in.empty() ? view_in : !s.view.empty() ? s.view : DefaultView(display);
  bool found = false;
  for (int i = 0; i < impl_->config->getNumDisplays(); ++i) found = found || display == impl_->config->getDisplay(i);
  if (!found) Fail("{}: no display '{}' in this OCIO config", source_, display);
  found = false;
  for (int i = 0; i < impl_->config->getNumViews(display.c_str()); ++i) found = found || view == impl_->config->getView(display.c_str(), i);
  if (!found) Fail("{}: display '{}' has no view '{}'", source_, display, view);
  const std::string a = Resolve(from);
  ColorConversion c;
  try {
    auto g = OCIO::GroupTransform::Create();
    std::string src = a;
    if (a == kLinearRec709 || a == kSrgbRec709) {
      g->appendTransform(impl_->From(a, working_));
      src = working_;
    }
    auto dv = OCIO::DisplayViewTransform::Create();
    dv->setSrc(src.c_str());
    dv->setDisplay(display.c_str());
    dv->setView(view.c_str());
    g->appendTransform(dv);
    auto cpu = impl_->Cpu(g);
    c.cpu_ = cpu;
  } catch (const OCIO::Exception& e) {
    Fail("{}: cannot show '{}' on display '{}' view '{}': {}", source_, a, display, view, e.what());
  }
  return c;
}

std::optional<Chromaticities> ColorConfig::ChromaticitiesOf(const std::string& space) const {
  if (space == kLinearRec709) return TableChromaticities(Known::kRec709);
  const std::string s = Resolve(space);
  const Known k = impl_->Identify(s);
  if (k == Known::kData) return std::nullopt;
  if (k != Known::kOther) return TableChromaticities(k);
  if (!impl_->HasAcesInterchange()) return std::nullopt;
  // Another linear space: its primaries and white through ACES2065-1 to CIE XYZ (D65-adapted,
  // as the built-in transform adapts).
  try {
    auto g = OCIO::GroupTransform::Create();
    auto t = OCIO::ColorSpaceTransform::Create();
    t->setSrc(s.c_str());
    t->setDst("aces_interchange");
    auto xyz = OCIO::BuiltinTransform::Create();
    xyz->setStyle("UTILITY - ACES-AP0_to_CIE-XYZ-D65_BFD");
    g->appendTransform(t);
    g->appendTransform(xyz);
    const auto cpu = impl_->Cpu(g);
    auto xy = [&](float r, float gg, float b) {
      float v[3] = {r, gg, b};
      cpu->applyRGB(v);
      const float sum = v[0] + v[1] + v[2];
      return std::array<float, 2>{sum != 0 ? v[0] / sum : 0.0f, sum != 0 ? v[1] / sum : 0.0f};
    };
    return Chromaticities{xy(1, 0, 0), xy(0, 1, 0), xy(0, 0, 1), xy(1, 1, 1)};
  } catch (const OCIO::Exception& e) {
    spdlog::debug("{}: no chromaticities for '{}': {}", source_, s, e.what());
    return std::nullopt;
  }
}

std::string ColorConfig::InteropId(const std::string& space) const {
  if (space == kLinearRec709) return "lin_rec709_scene";
  switch (impl_->Identify(Resolve(space))) {
    case Known::kRec709: return "lin_rec709_scene";
    case Known::kAp1: return "lin_ap1_scene";
    case Known::kAp0: return "lin_ap0_scene";
    case Known::kData: return "data";
    case Known::kOther: break;
  }
  return "";
}

}  // namespace vbl
