#include "render/asset_materials.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>

#include <tbb/parallel_for.h>

#include "core/color_space.h"
#include "core/error.h"
#include "core/image_io.h"

namespace fs = std::filesystem;

namespace vbl::render {
namespace {

// The extensions whose meaning vbl renders (or that change nothing it draws).
bool Implemented(const std::string& e) {
  return e == "KHR_materials_emissive_strength" || e == "KHR_mesh_quantization";
}
// Required extensions without which the geometry cannot be read at all.
bool ChangesGeometry(const std::string& e) {
  return e == "EXT_meshopt_compression" || e == "KHR_draco_mesh_compression" || e == "KHR_meshopt_compression";
}

// The JSON part of a .gltf or .glb file; null where the file is neither.
nlohmann::json GltfJson(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return nullptr;
  std::string bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  std::string text;
  if (bytes.size() >= 20 && bytes.compare(0, 4, "glTF") == 0) {
    std::uint32_t length = 0, type = 0;
    std::memcpy(&length, bytes.data() + 12, 4);
    std::memcpy(&type, bytes.data() + 16, 4);
    if (type != 0x4E4F534Au || length > bytes.size() - 20) return nullptr;  // "JSON"
    text = bytes.substr(20, length);
  } else {
    std::string ext = fs::path(path).extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
    if (ext != ".gltf") return nullptr;
    text = std::move(bytes);
  }
  return nlohmann::json::parse(text, nullptr, false);
}

TextureWrap WrapOf(int mode) {
  return mode == 1 ? TextureWrap::kClamp : mode == 3 ? TextureWrap::kMirror : TextureWrap::kRepeat;
}

TextureSampler SamplerOf(const ImportedTexture& t) {
  TextureSampler s;
  s.wrap_s = WrapOf(t.wrap_s);
  s.wrap_t = WrapOf(t.wrap_t);
  if (t.mag_filter == 9728) s.linear_mag = false;  // NEAREST
  // 9728 NEAREST, 9729 LINEAR: one level; 9984 / 9986: nearest within a level.
  if (t.min_filter == 9728 || t.min_filter == 9729) s.mipmaps = false;
  if (t.min_filter == 9728 || t.min_filter == 9984 || t.min_filter == 9986) s.linear_min = false;
  return s;
}

// The asset's textures: every (image, encoding) the materials name, each read and mip-mapped
// once, all in parallel (the helmet's five 2048^2 JPEGs took 3.8 s one after another).
class TextureLoader {
 public:
  TextureLoader(const std::string& mesh_path, const ImportedMesh& mesh, std::vector<std::string>* notes)
      : mesh_path_(mesh_path), folder_(fs::path(mesh_path).parent_path()), mesh_(mesh), notes_(notes) {}

  // Registers a texture of `target`, loaded by LoadAll.
  void Request(const ImportedTexture& t, TextureEncoding encoding, const std::string& material, const char* role,
               TextureRef* target) {
    if (!t.present()) return;
    if (t.uv_set != 0) {
      Note(fmt::format("material '{}': the {} texture uses TEXCOORD_{} (only TEXCOORD_0 is read); its factor is used",
                       material, role, t.uv_set));
      return;
    }
    target->sampler = SamplerOf(t);
    const std::string key = fmt::format("{}|{}", t.embedded >= 0 ? "*" + std::to_string(t.embedded) : t.path, int(encoding));
    auto [it, added] = index_.try_emplace(key, jobs_.size());
    if (added) jobs_.push_back({t, encoding, material, role, {}, {}, {}});
    jobs_[it->second].targets.push_back(target);
  }

  void LoadAll() {
    tbb::parallel_for(std::size_t(0), jobs_.size(), [&](std::size_t i) {
      Job& j = jobs_[i];
      try {
        j.texture = Load(j.texture_info, j.encoding);
      } catch (const Error& e) {
        j.error = e.what();
      }
    });
    for (Job& j : jobs_) {
      if (!j.error.empty()) {
        Note(fmt::format("material '{}': {} texture '{}': {}; its factor is used", j.material, j.role, j.texture_info.path, j.error));
      }
      for (TextureRef* t : j.targets) t->texture = j.texture;
    }
  }

  void Note(const std::string& line) {
    const std::string full = fmt::format("{}: {}", mesh_path_, line);
    spdlog::warn("{}", full);
    notes_->push_back(full);
  }

 private:
  struct Job {
    ImportedTexture texture_info;
    TextureEncoding encoding;
    std::string material, role;
    std::vector<TextureRef*> targets;
    std::shared_ptr<const Texture> texture;
    std::string error;
  };

  std::shared_ptr<const Texture> Load(const ImportedTexture& t, TextureEncoding encoding) const {
    StoredImage image;
    std::string name;
    if (t.embedded >= 0) {
      if (std::size_t(t.embedded) >= mesh_.embedded.size()) Fail("embedded image {} does not exist", t.embedded);
      const EmbeddedImage& e = mesh_.embedded[std::size_t(t.embedded)];
      name = fmt::format("{}[image {}]", mesh_path_, t.embedded);
      if (e.height > 0) Fail("{}: decoded embedded images are not supported", name);
      image = LoadStoredImageFromMemory(name + "." + (e.format_hint.empty() ? "png" : e.format_hint), e.bytes);
    } else {
      std::string uri;  // glTF's URIs are percent-encoded
      for (std::size_t i = 0; i < t.path.size(); ++i) {
        if (t.path[i] == '%' && i + 2 < t.path.size() && std::isxdigit(t.path[i + 1]) && std::isxdigit(t.path[i + 2])) {
          uri.push_back(char(std::stoi(t.path.substr(i + 1, 2), nullptr, 16)));
          i += 2;
        } else {
          uri.push_back(t.path[i]);
        }
      }
      const fs::path file = fs::path(uri).is_absolute() ? fs::path(uri) : folder_ / uri;
      name = file.string();
      if (!fs::is_regular_file(file)) Fail("the file is missing");
      image = LoadStoredImage(name);
    }
    return std::make_shared<const Texture>(image.pixels.view(), encoding, image.bits <= 8, name);
  }

  std::string mesh_path_;
  fs::path folder_;
  const ImportedMesh& mesh_;
  std::vector<std::string>* notes_;
  std::map<std::string, std::size_t> index_;
  std::vector<Job> jobs_;
};

}  // namespace

std::vector<std::string> CheckGltfExtensions(const std::string& path) {
  const nlohmann::json j = GltfJson(path);
  std::vector<std::string> lines;
  if (!j.is_object()) return lines;
  std::vector<std::string> required;
  if (j.contains("extensionsRequired") && j["extensionsRequired"].is_array()) {
    for (const auto& e : j["extensionsRequired"])
      if (e.is_string()) required.push_back(e.get<std::string>());
  }
  for (const std::string& e : required) {
    if (ChangesGeometry(e)) Fail("{}: the file requires {}, which vbl cannot read (decompress it first, e.g. gltf-transform)", path, e);
  }
  if (j.contains("extensionsUsed") && j["extensionsUsed"].is_array()) {
    for (const auto& e : j["extensionsUsed"]) {
      if (!e.is_string() || Implemented(e.get<std::string>())) continue;
      const std::string name = e.get<std::string>();
      const bool req = std::find(required.begin(), required.end(), name) != required.end();
      lines.push_back(fmt::format("{}: uses {}{}, which vbl does not implement: rendered without it", path, name,
                                  req ? " (required)" : ""));
    }
  }
  return lines;
}

AssetMaterials LoadAssetMaterials(const std::string& mesh_path, const ImportedMesh& mesh) {
  AssetMaterials out;
  const bool any_pbr = std::any_of(mesh.materials.begin(), mesh.materials.end(), [](const ImportedMaterial& m) { return m.pbr; });
  if (!any_pbr) return out;
  for (const std::string& line : CheckGltfExtensions(mesh_path)) {
    spdlog::warn("{}", line);
    out.notes.push_back(line);
  }
  TextureLoader loader(mesh_path, mesh, &out.notes);
  const bool has_uvs = !mesh.uvs.empty();
  // glTF's colours are Rec.709 (linear factors, sRGB-coded textures decoded to linear).
  const ColorConfig& colour = ColorConfig::Current();
  const ColorConversion to_working = colour.Conversion(kLinearRec709, colour.working());
  const std::optional<std::array<float, 9>> matrix = to_working.Matrix();
  if (!matrix) Fail("{}: the working space '{}' is not linear", mesh_path, colour.working());
  for (std::size_t k = 0; k < mesh.materials.size(); ++k) {
    const ImportedMaterial& in = mesh.materials[k];
    SurfaceMaterial s;
    s.name = in.name.empty() ? fmt::format("material {}", k) : in.name;
    s.base_color = {in.base_color[0], in.base_color[1], in.base_color[2]};
    s.metallic = std::clamp(in.metallic, 0.0f, 1.0f);
    s.roughness = std::clamp(in.roughness, 0.0f, 1.0f);
    s.emissive = Vec3{in.emissive[0], in.emissive[1], in.emissive[2]} * std::max(0.0f, in.emissive_strength);
    s.normal_scale = in.normal_scale;
    s.occlusion_strength = std::clamp(in.occlusion_strength, 0.0f, 1.0f);
    s.convert_color = !to_working.identity();
    s.to_working = *matrix;
    if (in.alpha_mode != "OPAQUE") {
      loader.Note(fmt::format("material '{}': alphaMode {} is rendered opaque", s.name, in.alpha_mode));
    }
    const bool any_texture = in.base_color_texture.present() || in.metallic_roughness_texture.present() ||
                             in.normal_texture.present() || in.emissive_texture.present() || in.occlusion_texture.present();
    if (any_texture && !has_uvs) {
      loader.Note(fmt::format("material '{}': textures but no texture coordinates; its factors are used", s.name));
    }
    out.materials.push_back(std::move(s));
  }
  // The textures, once the materials sit where they stay (the loader fills them in place).
  for (std::size_t k = 0; k < mesh.materials.size(); ++k) {
    const ImportedMaterial& in = mesh.materials[k];
    SurfaceMaterial& s = out.materials[k];
    const bool any_texture = in.base_color_texture.present() || in.metallic_roughness_texture.present() ||
                             in.normal_texture.present() || in.emissive_texture.present() || in.occlusion_texture.present();
    if (!any_texture || !has_uvs) continue;
    loader.Request(in.base_color_texture, TextureEncoding::kSrgb, s.name, "base colour", &s.base_color_map);
    loader.Request(in.metallic_roughness_texture, TextureEncoding::kLinear, s.name, "metallic-roughness", &s.metallic_roughness_map);
    loader.Request(in.normal_texture, TextureEncoding::kLinear, s.name, "normal", &s.normal_map);
    loader.Request(in.emissive_texture, TextureEncoding::kSrgb, s.name, "emissive", &s.emissive_map);
    loader.Request(in.occlusion_texture, TextureEncoding::kLinear, s.name, "occlusion", &s.occlusion_map);
  }
  loader.LoadAll();
  return out;
}

}  // namespace vbl::render
